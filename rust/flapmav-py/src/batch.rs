//! `Batch`: N vehicles stepped together. Arguments are extracted while holding
//! the GIL; the stepping itself runs in `py.detach` (GIL released), in parallel.

use flapmav_core::error::{ensure_memory, try_vec};
use flapmav_core::limit_cycle::checked_hover_limit_cycle;
use flapmav_core::sim::{FRAME_STEPS_PER_BEAT, IMPULSE_STEPS_PER_BEAT, RK4_STEPS_PER_BEAT};
use flapmav_core::{Batch, Divergence, Integrator, SimConfig, State, StrokeRule};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::exceptions::PyMemoryError;
use pyo3::prelude::*;
use pyo3::types::PySequence;
use std::sync::{Mutex, MutexGuard};

use crate::args;
use crate::arrays;
use crate::choices;
use crate::errors::{Kind, core_err, error, guarded, lock};
use crate::params::PyVehicleParams;

/// Parse a stroke-rule name.
pub fn stroke_rule(name: &str) -> PyResult<StrokeRule> {
    choices::STROKE_RULE.parse(name)
}

/// The simulator options shared by `Batch`, `EnvCore` and `fly_missions`:
/// `steps_per_beat` (None: the integrator's default), `integrator`
/// ('impulse_rk4', 'rk4' or 'frame_split'), `stroke_rule`, `fidelity`.
pub fn sim_config(
    steps_per_beat: Option<i64>,
    integrator: &str,
    stroke_rule: &str,
    fidelity: &str,
) -> PyResult<SimConfig> {
    let integrator = choices::INTEGRATOR.parse(integrator)?;
    let default_steps = match integrator {
        Integrator::ImpulseRk4 => IMPULSE_STEPS_PER_BEAT,
        Integrator::Rk4 => RK4_STEPS_PER_BEAT,
        Integrator::FrameSplit => FRAME_STEPS_PER_BEAT,
    };
    let steps = match steps_per_beat {
        None => default_steps,
        Some(n) => u32::try_from(n).map_err(|_| {
            error(
                Kind::InvalidConfig,
                format!("`steps_per_beat` must be in [4, 65536], got {n}"),
            )
        })?,
    };
    let cfg = SimConfig {
        steps_per_beat: steps,
        integrator,
        stroke_rule: self::stroke_rule(stroke_rule)?,
        fidelity: choices::FIDELITY.parse(fidelity)?,
    };
    cfg.validate().map_err(core_err)?;
    Ok(cfg)
}

/// Name of an integrator.
pub fn integrator_name(i: Integrator) -> &'static str {
    choices::INTEGRATOR.name(i)
}

fn divergence_name(d: Divergence) -> &'static str {
    match d {
        Divergence::NonFinite => "non_finite",
        Divergence::Runaway => "runaway",
        Divergence::GimbalLock => "gimbal_lock",
    }
}

/// Parameters argument: one `VehicleParams` (replicated) or a sequence of them.
fn param_list(
    obj: &Bound<'_, PyAny>,
    num_vehicles: Option<usize>,
) -> PyResult<Vec<flapmav_core::VehicleParams>> {
    if let Ok(p) = obj.extract::<PyVehicleParams>() {
        let n = num_vehicles.unwrap_or(1);
        if n == 0 || n > 10_000_000 {
            return Err(error(
                Kind::InvalidConfig,
                format!("`num_vehicles` must be in [1, 10000000], got {n}"),
            ));
        }
        let mut out = try_vec(n, "num_vehicles").map_err(core_err)?;
        out.resize(n, p.0);
        return Ok(out);
    }
    let seq = obj.cast::<PySequence>().map_err(|_| {
        error(
            Kind::DType,
            "`params` must be a VehicleParams or a sequence of VehicleParams",
        )
    })?;
    let out: Vec<flapmav_core::VehicleParams> =
        args::params_items(seq)?.into_iter().map(|p| p.0).collect();
    if let Some(n) = num_vehicles {
        if n != out.len() {
            return Err(error(
                Kind::InvalidConfig,
                format!(
                    "`num_vehicles` = {n} disagrees with len(params) = {}",
                    out.len()
                ),
            ));
        }
    }
    Ok(out)
}

/// Sample times (N, M) and states (N, M, 12) of a recorded step.
type Recording<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray3<f64>>);

/// A batch of vehicles, each with its own parameters, inputs, carrier and state.
///
/// `Batch(params, *, num_vehicles=None, initial_state=None, steps_per_beat=None,
/// integrator="impulse_rk4", stroke_rule="physical", fidelity="blade_element",
/// num_threads=None)`: `params` is one `VehicleParams` for all (then `num_vehicles`,
/// default 1) or a sequence of one per vehicle; `initial_state` (12,) float64 starts
/// every vehicle there (default zeros: at rest; `reset` sets per-vehicle states);
/// `steps_per_beat` the integrator's accuracy setting (None: its default, 20 / 80 / 6
/// for impulse_rk4 / rk4 / frame_split); `stroke_rule` "physical" (by the sign of μ̇)
/// or "thesis" (by segment); `fidelity` "blade_element" (the truth model) or
/// "averaged" (cycle-averaged loads); `num_threads` None for one per core. Inputs
/// start at trim [0, 0, 0.5, 0.5, 0.5, 0.5] (`set_inputs`), carriers at each
/// vehicle's ω* (`set_carriers`).
#[pyclass(frozen, name = "Batch", module = "flapmav_env._core")]
pub struct PyBatch {
    // (Behind a lock, not PyO3's borrow flag: a second thread's call while one runs
    // with the GIL released gets an error that says so, not "Already borrowed".)
    inner: Mutex<Batch>,
}

impl PyBatch {
    /// The batch, if no other thread's call holds it.
    fn core(&self) -> PyResult<MutexGuard<'_, Batch>> {
        lock(&self.inner, "Batch")
    }
}

/// Wingbeats per uninterrupted piece of a long call: ~1e7 vehicle-steps and
/// recorded samples (a fraction of a second), so that Ctrl-C is seen soon.
fn piece_beats(b: &Batch, samples_per_beat: u32) -> u64 {
    let per_vehicle = u64::from(b.config().steps_per_beat) + u64::from(samples_per_beat);
    let per_beat = (b.len() as u64).saturating_mul(per_vehicle);
    (10_000_000 / per_beat.max(1)).max(1)
}

#[pymethods]
impl PyBatch {
    #[new]
    #[pyo3(signature = (params, *, num_vehicles=None, initial_state=None, steps_per_beat=None, integrator="impulse_rk4", stroke_rule="physical", fidelity="blade_element", num_threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        params: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = args::num_vehicles)] num_vehicles: Option<usize>,
        initial_state: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = args::steps_per_beat)] steps_per_beat: Option<i64>,
        #[pyo3(from_py_with = choices::integrator)] integrator: &str,
        #[pyo3(from_py_with = choices::stroke_rule)] stroke_rule: &str,
        #[pyo3(from_py_with = choices::fidelity)] fidelity: &str,
        #[pyo3(from_py_with = args::num_threads)] num_threads: Option<usize>,
    ) -> PyResult<Self> {
        let params = param_list(params, num_vehicles)?;
        let x0: State = match initial_state {
            None => [0.0; 12],
            Some(obj) => {
                let v = arrays::vector(obj, "initial_state", 12)?;
                v.try_into().unwrap_or([0.0; 12])
            }
        };
        let cfg = sim_config(steps_per_beat, integrator, stroke_rule, fidelity)?;
        let inner = guarded(|| Batch::new(&params, x0, cfg, num_threads))?.map_err(core_err)?;
        Ok(Self {
            inner: Mutex::new(inner),
        })
    }

    /// Number of vehicles.
    #[getter]
    fn num_vehicles(&self) -> PyResult<usize> {
        let core = self.core()?;
        Ok(core.len())
    }

    fn __len__(&self) -> PyResult<usize> {
        let core = self.core()?;
        Ok(core.len())
    }

    /// Minimum integration steps per wingbeat.
    #[getter]
    fn steps_per_beat(&self) -> PyResult<u32> {
        let core = self.core()?;
        Ok(core.config().steps_per_beat)
    }

    /// Time-stepping scheme: 'impulse_rk4', 'rk4' or 'frame_split'.
    #[getter]
    fn integrator(&self) -> PyResult<&'static str> {
        let core = self.core()?;
        Ok(integrator_name(core.config().integrator))
    }

    /// Load model: 'blade_element' or 'averaged'.
    #[getter]
    fn fidelity(&self) -> PyResult<&'static str> {
        let core = self.core()?;
        Ok(choices::FIDELITY.name(core.config().fidelity))
    }

    /// Stroke-form rule: 'physical' or 'thesis'.
    #[getter]
    fn stroke_rule(&self) -> PyResult<&'static str> {
        let core = self.core()?;
        Ok(choices::STROKE_RULE.name(core.config().stroke_rule))
    }

    /// Parameters of every vehicle.
    #[getter]
    fn params(&self) -> PyResult<Vec<PyVehicleParams>> {
        let core = self.core()?;
        Ok(core
            .vehicles()
            .iter()
            .map(|v| PyVehicleParams(*v.params()))
            .collect())
    }

    /// Set the inputs (N, 6) [uRW, uLW, aRW1, aLW1, aRW2, aLW2]; each wing takes
    /// them at its next cycle start. All rows are validated before any applies.
    fn set_inputs(&self, inputs: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut core = self.core()?;
        let rows = arrays::rows::<6>(inputs, "inputs", core.len())?;
        // (Written on the batch's threads.)
        let batch: &mut Batch = &mut core;
        guarded(|| batch.set_inputs(&rows))?.map_err(core_err)
    }

    /// The latest inputs set (N, 6).
    #[getter]
    fn inputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let core = self.core()?;
        Ok(arrays::matrix(core.vehicles().iter().map(|v| v.pending_inputs())).into_pyarray(py))
    }

    /// Inputs of each wing's current cycle (N, 6).
    #[getter]
    fn active_inputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let core = self.core()?;
        Ok(arrays::matrix(core.vehicles().iter().map(|v| v.active_inputs())).into_pyarray(py))
    }

    /// Set the carrier frequencies ω0 (N,) in rad/s.
    fn set_carriers(&self, carriers_rad_s: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut core = self.core()?;
        let v = arrays::vector(carriers_rad_s, "carriers_rad_s", core.len())?;
        core.set_carriers(&v).map_err(core_err)
    }

    /// Carrier frequencies ω0 (N,) in rad/s.
    #[getter]
    fn carriers_rad_s<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let core = self.core()?;
        let v: Vec<f64> = core.vehicles().iter().map(|v| v.carrier_rad_s()).collect();
        Ok(Array1::from(v).into_pyarray(py))
    }

    /// States (N, 12) [x y z φ θ ψ u v w p q r] (a copy).
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let core = self.core()?;
        let mut flat = vec![0.0; 12 * core.len()];
        core.write_states(&mut flat);
        let n = core.len();
        Ok(Array2::from_shape_vec((n, 12), flat)
            .unwrap_or_else(|_| Array2::zeros((n, 12)))
            .into_pyarray(py))
    }

    /// Overwrite the states (N, 12); time and wing phases are unchanged.
    fn set_states(&self, states: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut core = self.core()?;
        let rows = arrays::rows::<12>(states, "states", core.len())?;
        core.set_states(&rows).map_err(core_err)
    }

    /// Reset vehicles to `states` (N, 12) at time 0 with both wings at λ = 0.
    /// `indices` (optional) selects which vehicles; then `states` has one row per index.
    #[pyo3(signature = (states, indices=None))]
    fn reset(&self, states: &Bound<'_, PyAny>, indices: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let mut core = self.core()?;
        let n = core.len();
        let idx: Vec<usize> = match indices.filter(|i| !i.is_none()) {
            None => (0..n).collect(),
            Some(list) => args::index_list(list, "indices", n)?,
        };
        let rows = arrays::rows::<12>(states, "states", idx.len())?;
        for (k, x) in rows.iter().enumerate() {
            flapmav_core::sim::check_state(idx[k], x).map_err(core_err)?;
        }
        for (i, x) in idx.iter().zip(rows) {
            core.reset_vehicle(*i, x).map_err(core_err)?;
        }
        Ok(())
    }

    /// Replace the parameters of vehicle `index`.
    fn set_vehicle_params(
        &self,
        index: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = args::params)] params: PyVehicleParams,
    ) -> PyResult<()> {
        let mut core = self.core()?;
        let index = args::usize_in(index, "index", 0, core.len().saturating_sub(1))?;
        core.set_vehicle_params(index, params.0).map_err(core_err)
    }

    /// Advance every vehicle by `num_beats` cycles of its right wing (GIL released;
    /// a long call checks for Ctrl-C between pieces of ~1e7 vehicle-steps).
    #[pyo3(signature = (num_beats=1))]
    fn step(
        &self,
        py: Python<'_>,
        #[pyo3(from_py_with = args::num_beats)] num_beats: u64,
    ) -> PyResult<()> {
        let mut core = self.core()?;
        let piece = piece_beats(&core, 0);
        let mut left = num_beats;
        loop {
            let k = left.min(piece);
            let inner: &mut Batch = &mut core;
            py.detach(|| guarded(|| inner.step(k)))?;
            left -= k;
            if left == 0 {
                return Ok(());
            }
            // (Pieces ending at right-wing cycle ends fly the same bits as one call.)
            py.check_signals()?;
        }
    }

    /// Advance every vehicle by `duration_s` seconds (GIL released; a long call
    /// checks for Ctrl-C between pieces, as `step`).
    fn advance(
        &self,
        py: Python<'_>,
        #[pyo3(from_py_with = args::duration_s)] duration_s: f64,
    ) -> PyResult<()> {
        let mut core = self.core()?;
        let t_end = core.end_times(duration_s).map_err(core_err)?;
        let piece = piece_beats(&core, 0);
        loop {
            let inner: &mut Batch = &mut core;
            let done = py
                .detach(|| guarded(|| inner.advance_time_piece(&t_end, piece)))?
                .map_err(core_err)?;
            if done {
                return Ok(());
            }
            py.check_signals()?;
        }
    }

    /// Advance by `num_beats` right-wing cycles, sampling `samples_per_beat`
    /// equally spaced right-wing phases per cycle. Returns (times (N, M),
    /// states (N, M, 12)) with M = num_beats · samples_per_beat; samples a
    /// diverged vehicle did not reach are NaN (see `diverged`). A long call
    /// checks for Ctrl-C between pieces, as `step`: KeyboardInterrupt leaves
    /// each vehicle at the right-wing cycle end of the last finished piece, and
    /// the samples taken are lost.
    #[pyo3(signature = (num_beats, samples_per_beat=32))]
    fn step_recorded<'py>(
        &self,
        py: Python<'py>,
        #[pyo3(from_py_with = args::recorded_beats)] num_beats: u64,
        #[pyo3(from_py_with = args::samples_per_beat)] samples_per_beat: u32,
    ) -> PyResult<Recording<'py>> {
        let mut core = self.core()?;
        let (k, s) = (num_beats, samples_per_beat);
        // The output arrays are reserved first (as the core reserves its
        // buffers): too large a recording raises MemoryError before any step.
        // (A later piece's buffers can still be refused if the free memory
        // shrinks meanwhile; the vehicles then stand at a cycle end, as after
        // Ctrl-C.)
        let n = core.len();
        let m = usize::try_from(k).unwrap_or(0) * s as usize;
        let nan_filled = |len: Option<usize>| -> PyResult<Vec<f64>> {
            let len = len.ok_or_else(|| PyMemoryError::new_err("recording size overflows"))?;
            let mut v = try_vec(len, "samples").map_err(core_err)?;
            v.resize(len, f64::NAN);
            Ok(v)
        };
        // A long recording runs in pieces (of ~1e7 vehicle-steps and samples),
        // with Ctrl-C checked between them as in `step`. The samples of
        // consecutive whole cycles are those of one call (the core's
        // `recording_in_pieces_is_one_recording`).
        let piece = piece_beats(&core, s);
        let per_piece = usize::try_from(piece.min(k)).unwrap_or(usize::MAX) * s as usize;
        // The output arrays and one piece's core buffers are alive together (and
        // per vehicle a few buffer headers and a fill count).
        let sample_bytes = 13 * std::mem::size_of::<f64>();
        let both = n
            .saturating_mul(m)
            .saturating_add(n.saturating_mul(per_piece.saturating_add(1)))
            .saturating_mul(sample_bytes)
            .saturating_add(n.saturating_mul(64));
        ensure_memory(both, "samples").map_err(core_err)?;
        let mut times = nan_filled(n.checked_mul(m))?;
        let mut states = nan_filled(n.checked_mul(m).and_then(|l| l.checked_mul(12)))?;
        // Each vehicle's samples follow on from its last piece's: a piece ends at
        // a right-wing cycle end, but a call that starts mid-cycle (after
        // `advance`) has fewer samples in its first piece.
        let mut filled = vec![0usize; n];
        let mut done = 0u64;
        while done < k {
            let kp = (k - done).min(piece);
            let inner: &mut Batch = &mut core;
            let rec = py
                .detach(|| guarded(|| inner.step_recorded(kp, s)))?
                .map_err(core_err)?;
            for ((i, samples), f) in rec.iter().enumerate().zip(&mut filled) {
                let room = m - *f;
                for (j, (t, x)) in samples.iter().take(room).enumerate() {
                    let at = i * m + *f + j;
                    times[at] = *t;
                    states[at * 12..(at + 1) * 12].copy_from_slice(x);
                }
                *f += samples.len().min(room);
            }
            done += kp;
            if done < k {
                py.check_signals()?;
            }
        }
        let shape_err = |e: numpy::ndarray::ShapeError| error(Kind::Internal, e.to_string());
        let times = Array2::from_shape_vec((n, m), times).map_err(shape_err)?;
        let states = Array3::from_shape_vec((n, m, 12), states).map_err(shape_err)?;
        Ok((times.into_pyarray(py), states.into_pyarray(py)))
    }

    /// Time of each vehicle (N,) in seconds.
    #[getter]
    fn time_s<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let core = self.core()?;
        Ok(Array1::from_iter(core.vehicles().iter().map(|v| v.time_s())).into_pyarray(py))
    }

    /// Wing phases λ (N, 2) [right, left] in rad.
    #[getter]
    fn wing_phases_rad<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let core = self.core()?;
        Ok(arrays::matrix(core.vehicles().iter().map(|v| v.wing_phases_rad())).into_pyarray(py))
    }

    /// Completed cycles (N, 2) [right, left] since the last reset.
    #[getter]
    fn wing_cycles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u64>>> {
        let core = self.core()?;
        Ok(arrays::matrix(core.vehicles().iter().map(|v| v.wing_cycles())).into_pyarray(py))
    }

    /// Per vehicle: has it diverged (non-finite state or Euler singularity)?
    /// A diverged vehicle keeps its last finite state and is no longer stepped.
    #[getter]
    fn diverged<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let core = self.core()?;
        Ok(
            Array1::from_iter(core.vehicles().iter().map(|v| v.divergence().is_some()))
                .into_pyarray(py),
        )
    }

    /// Per vehicle: None, 'non_finite', 'runaway' or 'gimbal_lock'.
    #[getter]
    fn divergence_reasons(&self) -> PyResult<Vec<Option<&'static str>>> {
        let core = self.core()?;
        Ok(core
            .divergences()
            .into_iter()
            .map(|d| d.map(divergence_name))
            .collect())
    }

    /// Mean state over each vehicle's last completed right-wing cycle (N, 12),
    /// exact for the integrated solution; NaN before the first completed cycle.
    #[getter]
    fn last_beat_mean<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let core = self.core()?;
        let rows: Vec<[f64; 12]> = core
            .vehicles()
            .iter()
            .map(|v| {
                v.last_cycle_mean(flapmav_core::Wing::Right)
                    .unwrap_or([f64::NAN; 12])
            })
            .collect();
        Ok(arrays::matrix(rows.into_iter()).into_pyarray(py))
    }

    fn __repr__(&self) -> PyResult<String> {
        let core = self.core()?;
        let cfg = core.config();
        Ok(format!(
            "Batch(num_vehicles={}, fidelity={:?}, integrator={:?}, steps_per_beat={}, stroke_rule={:?})",
            core.len(),
            choices::FIDELITY.name(cfg.fidelity),
            integrator_name(cfg.integrator),
            cfg.steps_per_beat,
            choices::STROKE_RULE.name(cfg.stroke_rule)
        ))
    }
}

/// State at λ = 0 of the hover limit cycle (12,) for trim inputs at carrier
/// `carrier_rad_s` (default ω* of `params`).
#[pyfunction(name = "hover_limit_cycle")]
#[pyo3(signature = (params, carrier_rad_s=None, stroke_rule="physical"))]
pub fn py_hover_limit_cycle<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = args::params)] params: PyVehicleParams,
    #[pyo3(from_py_with = args::named::carrier_rad_s_or_none)] carrier_rad_s: Option<f64>,
    #[pyo3(from_py_with = choices::stroke_rule)] stroke_rule: &str,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let rule = self::stroke_rule(stroke_rule)?;
    let w = carrier_rad_s.unwrap_or_else(|| params.0.omega_star_rad_s());
    flapmav_core::sim::check_carrier(0, w).map_err(core_err)?;
    let x = guarded(|| checked_hover_limit_cycle(&params.0, w, rule))?.map_err(core_err)?;
    Ok(Array1::from(x.to_vec()).into_pyarray(py))
}
