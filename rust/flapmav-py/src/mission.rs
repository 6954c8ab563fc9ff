//! The thesis controller and closed-loop missions: options parsed from Python
//! keyword dicts, flights run in parallel with the GIL released.

use flapmav_core::control::{
    ControllerConfig, ControllerDesign, InputLimits, LqiGains, Measurement, PrefilterParams,
    Timing, YLaw, climb_spectral_abscissa, critical_climb_speed,
};
use flapmav_core::error::ensure_memory;
use flapmav_core::mission::{
    FlightResult, FlightSpec, LossCriteria, Schedule, THESIS_MISSION_DURATION_S, fly_each_on,
};
use flapmav_core::normal_form::normal_form;
use flapmav_core::workers::Workers;
use flapmav_core::{CoreError, VehicleParams};
use numpy::IntoPyArray;
use numpy::ndarray::Array1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PySequence, PyString};

use crate::args;
use crate::choices;
use crate::errors::{Kind, core_err, error, guarded};
use crate::interrupt::interruptible;
use crate::params::PyVehicleParams;

const OPTIONS: &[&str] = &[
    "case",
    "plant",
    "design",
    "fidelity",
    "eps",
    "prefilter",
    "measurement",
    "timing",
    "y_law",
    "steps_per_beat",
    "integrator",
    "stroke_rule",
    "duration_s",
    "schedule",
    "initial_state",
    "record",
    "phase_rate_max",
];

fn bad(field: &str, msg: impl Into<String>) -> PyErr {
    error(Kind::InvalidConfig, format!("`{field}`: {}", msg.into()))
}

/// Parse a prefilter name.
pub fn prefilter(name: &str) -> PyResult<PrefilterParams> {
    choices::PREFILTER.parse(name)
}

/// Parse a measurement name.
pub fn measurement(name: &str) -> PyResult<Measurement> {
    choices::MEASUREMENT.parse(name)
}

/// Parse a timing name.
pub fn timing(name: &str) -> PyResult<Timing> {
    choices::TIMING.parse(name)
}

/// Parse a y-law name.
pub fn y_law(name: &str) -> PyResult<YLaw> {
    choices::Y_LAW.parse(name)
}

/// Plant and design model of a named case: 'nominal' (both nominal) or
/// 'perturbed' (nominal plant, controller designed on m − 30 %, α − 20 %, Sec. 7.2).
pub fn case_models(name: &str) -> PyResult<(VehicleParams, VehicleParams)> {
    match name {
        "nominal" => Ok((VehicleParams::nominal(), VehicleParams::nominal())),
        "perturbed" => Ok((VehicleParams::nominal(), VehicleParams::perturbed())),
        o => Err(error(
            Kind::InvalidConfig,
            format!("`case` must be 'nominal' or 'perturbed', got {o:?}"),
        )),
    }
}

fn get<'py, T: pyo3::conversion::FromPyObjectOwned<'py>>(
    d: &Bound<'py, PyDict>,
    key: &str,
) -> PyResult<Option<T>> {
    match d.get_item(key)? {
        None => Ok(None),
        Some(v) if v.is_none() => Ok(None),
        Some(v) => v.extract::<T>().map(Some).map_err(|_| {
            error(
                Kind::DType,
                format!(
                    "`{key}` has the wrong type ({})",
                    crate::errors::type_name(&v)
                ),
            )
        }),
    }
}

/// `d[key]` as a real number (`True` refused), None when absent or None.
fn get_real(d: &Bound<'_, PyDict>, key: &str) -> PyResult<Option<f64>> {
    match d.get_item(key)? {
        Some(v) if !v.is_none() => args::real(&v, key).map(Some),
        _ => Ok(None),
    }
}

/// Build a flight from an option dict (see `flapmav_env.mission.fly_mission`).
fn flight_spec(d: &Bound<'_, PyDict>) -> PyResult<FlightSpec> {
    for (k, _) in d.iter() {
        let k: String = k.extract()?;
        if !OPTIONS.contains(&k.as_str()) {
            return Err(bad(
                &k,
                format!("unknown option; known: {}", OPTIONS.join(", ")),
            ));
        }
    }
    let (mut plant, mut design) =
        case_models(&get::<String>(d, "case")?.unwrap_or_else(|| "nominal".into()))?;
    if let Some(p) = get::<PyVehicleParams>(d, "plant")? {
        plant = p.0;
    }
    if let Some(p) = get::<PyVehicleParams>(d, "design")? {
        design = p.0;
    }
    if let Some(eps) = get_real(d, "eps")? {
        plant = VehicleParams {
            patch_width_rad: eps,
            ..plant
        };
        plant.validate().map_err(core_err)?;
    }
    let limits = InputLimits {
        phase_rate_max: get_real(d, "phase_rate_max")?
            .unwrap_or(InputLimits::default().phase_rate_max),
        ..InputLimits::default()
    };
    let cfg = ControllerConfig {
        prefilter: prefilter(
            get::<String>(d, "prefilter")?
                .as_deref()
                .unwrap_or("gentle"),
        )?,
        measurement: measurement(
            get::<String>(d, "measurement")?
                .as_deref()
                .unwrap_or("lag_compensated"),
        )?,
        timing: timing(get::<String>(d, "timing")?.as_deref().unwrap_or("per_wing"))?,
        y_law: y_law(get::<String>(d, "y_law")?.as_deref().unwrap_or("printed"))?,
        limits,
    };
    let controller = guarded(|| ControllerDesign::new(&design, &VehicleParams::nominal(), cfg))?
        .map_err(core_err)?;
    let sim = crate::batch::sim_config(
        match d.get_item("steps_per_beat")? {
            Some(v) => crate::args::steps_per_beat(&v)?,
            None => None,
        },
        get::<String>(d, "integrator")?
            .as_deref()
            .unwrap_or("impulse_rk4"),
        get::<String>(d, "stroke_rule")?
            .as_deref()
            .unwrap_or("physical"),
        get::<String>(d, "fidelity")?
            .as_deref()
            .unwrap_or("blade_element"),
    )?;
    let schedule = match d.get_item("schedule")? {
        Some(v) if !v.is_none() => {
            Schedule::new(args::schedule(&v, "schedule")?).map_err(core_err)?
        }
        _ => Schedule::thesis_mission(),
    };
    let initial_state = match d.get_item("initial_state")? {
        Some(v) if !v.is_none() => Some(
            <[f64; 12]>::try_from(args::reals(&v, "initial_state")?)
                .map_err(|_| error(Kind::Shape, "`initial_state` must have 12 components"))?,
        ),
        _ => None,
    };
    Ok(FlightSpec {
        plant,
        controller,
        sim,
        schedule,
        duration_s: get_real(d, "duration_s")?.unwrap_or(THESIS_MISSION_DURATION_S),
        initial_state,
        loss: LossCriteria::default(),
        record: get::<bool>(d, "record")?.unwrap_or(true),
    })
}

fn result_dict<'py>(
    py: Python<'py>,
    spec: &FlightSpec,
    r: &FlightResult,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let m = &r.metrics;
    // A flight that ended before its first controller update (shorter than the
    // first beat of a beat-mean measurement, or diverged at once) has no
    // errors or inputs to report: None, not the accumulators' zeros.
    let some = |v: f64| (m.updates > 0).then_some(v);
    let axes = ["x", "y", "z", "phi"];
    let max_e = PyDict::new(py);
    let rms_e = PyDict::new(py);
    for (k, a) in axes.iter().enumerate() {
        max_e.set_item(a, some(m.max_abs_error[k]))?;
        rms_e.set_item(a, some(m.rms_error[k]))?;
    }
    d.set_item("max_abs_error", max_e)?;
    d.set_item("rms_error", rms_e)?;
    d.set_item("max_abs_pitch_rad", some(m.max_abs_pitch_rad))?;
    d.set_item("lost", m.lost_at_s.is_some())?;
    d.set_item("lost_at_s", m.lost_at_s)?;
    d.set_item("lost_reason", m.lost_reason)?;
    let inputs = |v: &[f64; 6]| (m.updates > 0).then(|| v.to_vec());
    d.set_item("input_min", inputs(&m.input_min))?;
    d.set_item("input_max", inputs(&m.input_max))?;
    d.set_item("input_mean", inputs(&m.input_mean))?;
    d.set_item("saturation_fraction", some(m.saturation_fraction))?;
    d.set_item("updates", m.updates)?;
    d.set_item("flown_s", m.flown_s)?;
    d.set_item(
        "carrier_hz",
        spec.controller.carrier_rad_s / std::f64::consts::TAU,
    )?;
    if let Some(log) = &r.log {
        let l = PyDict::new(py);
        l.set_item("time_s", Array1::from(log.time_s.clone()).into_pyarray(py))?;
        l.set_item(
            "state",
            crate::arrays::matrix(log.state.iter().copied()).into_pyarray(py),
        )?;
        l.set_item(
            "measured",
            crate::arrays::matrix(log.measured.iter().copied()).into_pyarray(py),
        )?;
        l.set_item(
            "command",
            crate::arrays::matrix(log.command.iter().copied()).into_pyarray(py),
        )?;
        l.set_item(
            "reference",
            crate::arrays::matrix(log.output.iter().map(|o| o.reference)).into_pyarray(py),
        )?;
        l.set_item(
            "errors",
            crate::arrays::matrix(log.output.iter().map(|o| o.errors)).into_pyarray(py),
        )?;
        l.set_item(
            "inputs",
            crate::arrays::matrix(log.output.iter().map(|o| o.inputs)).into_pyarray(py),
        )?;
        l.set_item(
            "raw_inputs",
            crate::arrays::matrix(log.output.iter().map(|o| o.raw_inputs)).into_pyarray(py),
        )?;
        l.set_item(
            "virtual_inputs",
            crate::arrays::matrix(log.output.iter().map(|o| o.virtual_inputs)).into_pyarray(py),
        )?;
        l.set_item(
            "saturated",
            Array1::from_iter(log.output.iter().map(|o| o.saturated)).into_pyarray(py),
        )?;
        d.set_item("log", l)?;
    }
    Ok(d)
}

/// Fly closed-loop flights of the thesis controller, one per option dict, in
/// parallel (GIL released). Returns one result dict per flight.
#[pyfunction]
#[pyo3(signature = (flights, num_threads=None))]
pub fn fly_missions<'py>(
    py: Python<'py>,
    flights: &Bound<'py, PyAny>,
    #[pyo3(from_py_with = crate::args::num_threads)] num_threads: Option<usize>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    // (A str is a sequence too, of one-letter strs.)
    let seq = match flights.cast::<PySequence>() {
        Ok(seq) if !flights.is_instance_of::<PyString>() => seq,
        _ => {
            return Err(error(
                Kind::DType,
                "`flights` must be a sequence of option dicts",
            ));
        }
    };
    let mut specs = Vec::new();
    for (i, item) in seq.try_iter()?.enumerate() {
        let item = item?;
        let d = item.cast::<PyDict>().map_err(|_| {
            error(
                Kind::DType,
                format!(
                    "`flights[{i}]` must be a dict of options, got {}",
                    crate::errors::type_name(&item)
                ),
            )
        })?;
        specs.push(flight_spec(d).map_err(|e| in_flight(py, i, e))?);
    }
    let workers = Workers::new(num_threads).map_err(core_err)?;
    let pieces = pieces(&specs, workers.threads());
    // The NumPy copies of every log, and one piece's logs while they are copied.
    let log_bytes = |s: &[FlightSpec]| {
        s.iter()
            .fold(0usize, |b, f| b.saturating_add(f.expected_log_bytes()))
    };
    let largest = pieces.iter().map(|p| log_bytes(p)).max().unwrap_or(0);
    ensure_memory(log_bytes(&specs).saturating_add(largest), "record").map_err(core_err)?;
    let mut out = Vec::with_capacity(specs.len());
    for piece in pieces {
        let results =
            interruptible(py, |cancel| fly_each_on(&workers, piece, cancel))?.map_err(core_err)?;
        for (s, r) in piece.iter().zip(results) {
            let i = out.len();
            out.push(result_dict(
                py,
                s,
                &r.map_err(|e| in_flight(py, i, core_err(e)))?,
            )?);
        }
        py.check_signals()?;
    }
    Ok(out)
}

/// Flight time per thread in a piece of [`fly_missions`] (~1 s of work on a
/// 2-core machine). Only one piece's logs exist twice at a time (in Rust and
/// as their NumPy copies). Ctrl-C stops a piece's flights at their next
/// wingbeat ([`interruptible`]). The flights are independent, so the pieces
/// change no result.
const PIECE_FLIGHT_S_PER_THREAD: f64 = 600.0;

/// `specs` cut into consecutive pieces of about [`PIECE_FLIGHT_S_PER_THREAD`]
/// of flight time per thread, each of at least `threads` flights (or the rest).
fn pieces(specs: &[FlightSpec], threads: usize) -> Vec<&[FlightSpec]> {
    let budget = PIECE_FLIGHT_S_PER_THREAD * threads as f64;
    let mut out = Vec::new();
    let (mut start, mut flown) = (0, 0.0);
    for (i, s) in specs.iter().enumerate() {
        // (An invalid duration, which its flight refuses, counts as 0 s.)
        if s.duration_s.is_finite() {
            flown += s.duration_s.clamp(0.0, flapmav_core::sim::MAX_FLIGHT_S);
        }
        if flown >= budget && i + 1 - start >= threads {
            out.push(&specs[start..=i]);
            (start, flown) = (i + 1, 0.0);
        }
    }
    if start < specs.len() {
        out.push(&specs[start..]);
    }
    out
}

/// `e` (the same exception class) with its message prefixed by `flights[i]`.
fn in_flight(py: Python<'_>, i: usize, e: PyErr) -> PyErr {
    let message = e.value(py).str().map(|s| s.to_string()).unwrap_or_default();
    PyErr::from_type(e.get_type(py), format!("flights[{i}]: {message}"))
}

/// The LQI gains, b5 and g of `params` (nominal if None), with a failure naming them.
fn gains_of(params: Option<PyVehicleParams>) -> PyResult<(LqiGains, f64, f64)> {
    let p = params.map_or_else(VehicleParams::nominal, |p| p.0);
    let nf = guarded(|| normal_form(&p, p.omega_star_rad_s()))?;
    nf.check("params").map_err(core_err)?;
    let (b5, g) = (nf.b5, p.gravity_m_s2);
    let k = guarded(|| LqiGains::design(g, b5))?.map_err(|e| match e {
        // The Riccati solve fails only for a b5 or g it cannot stabilise: name them.
        CoreError::InvalidConfig { message, .. } => error(
            Kind::InvalidParameter,
            format!(
                "no LQI gains for these parameters (b5 = {b5:e} 1/m, g = {g} m/s^2): {message}"
            ),
        ),
        e => core_err(e),
    })?;
    Ok((k, b5, g))
}

/// The LQI gains (Eq. 6.36, 6.49, 6.60, 6.71) for a model (default nominal):
/// dict with Kx, Ky, Kz, Kphi, b5, g and the closed-loop eigenvalues of each loop.
#[pyfunction]
#[pyo3(signature = (params=None))]
pub fn lqi_gains(
    py: Python<'_>,
    #[pyo3(from_py_with = args::params_or_none)] params: Option<PyVehicleParams>,
) -> PyResult<Bound<'_, PyDict>> {
    let (k, b5, g) = gains_of(params)?;
    let d = PyDict::new(py);
    d.set_item("Kx", k.kx.to_vec())?;
    d.set_item("Ky", k.ky.to_vec())?;
    d.set_item("Kz", k.kz.to_vec())?;
    d.set_item("Kphi", k.kphi.to_vec())?;
    d.set_item("b5", b5)?;
    d.set_item("g", g)?;
    d.set_item(
        "closed_loop_eigenvalues",
        k.closed_loop_eigenvalues(g, b5).to_vec(),
    )?;
    Ok(d)
}

/// Largest climb speed `climb_stability` accepts (m/s; the vehicle climbs at < 1).
const CLIMB_SPEED_MAX_M_S: f64 = 100.0;

/// Climb-speed effect on the z–θ loop (see `docs/model.md`): returns
/// (critical climb speed in m/s or None, spectral abscissa at each of `speeds`).
#[pyfunction]
#[pyo3(signature = (speeds, params=None))]
pub fn climb_stability(
    #[pyo3(from_py_with = args::named::speeds)] speeds: Vec<f64>,
    #[pyo3(from_py_with = args::params_or_none)] params: Option<PyVehicleParams>,
) -> PyResult<(Option<f64>, Vec<f64>)> {
    // (A non-finite entry would stall the eigenvalue iteration.)
    if let Some((i, u)) = speeds
        .iter()
        .enumerate()
        .find(|(_, u)| u.is_nan() || u.abs() > CLIMB_SPEED_MAX_M_S)
    {
        return Err(error(
            Kind::InvalidInput,
            format!(
                "invalid input `speeds[{i}]` = {u:e}: allowed finite, |u0| <= {CLIMB_SPEED_MAX_M_S} m/s"
            ),
        ));
    }
    let (k, b5, g) = gains_of(params)?;
    guarded(|| {
        (
            critical_climb_speed(&k.kz, b5, g),
            speeds
                .iter()
                .map(|&u| climb_spectral_abscissa(&k.kz, b5, g, u))
                .collect(),
        )
    })
}

/// The reconstructed chapter-7 mission: [(t_s, [x_d, y_d, z_d, phi_d]), ...].
#[pyfunction]
pub fn thesis_mission_schedule() -> Vec<(f64, [f64; 4])> {
    Schedule::thesis_mission().points().to_vec()
}
