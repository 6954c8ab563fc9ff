//! `EnvCore` and `ControllerBank`: the RL task and the thesis controller as a
//! policy, batched, with NumPy in and out and the GIL released while stepping.

use flapmav_core::control::{ControllerConfig, ControllerDesign, InputLimits};
use flapmav_core::env::{ControllerBank, EnvConfig, EnvCore, OBS_DIM, SlotReport};
use flapmav_core::mission::Schedule;
use flapmav_core::{State, VehicleParams};
use numpy::ndarray::{Array1, Array2};
use numpy::{
    IntoPyArray, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::{Mutex, MutexGuard};

use crate::args::{self, command, index_list, usize_in};
use crate::arrays;
use crate::choices;
use crate::errors::{Kind, core_err, error, guarded, lock};
use crate::interrupt::interruptible;
use crate::mission::{measurement, prefilter, timing, y_law};
use crate::params::PyVehicleParams;

/// Reports as a dict of arrays (one row per env).
fn reports_dict<'py>(py: Python<'py>, r: &[SlotReport]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = r.len();
    let obs: Vec<f32> = r.iter().flat_map(|s| s.obs).collect();
    let obs =
        Array2::from_shape_vec((n, OBS_DIM), obs).unwrap_or_else(|_| Array2::zeros((n, OBS_DIM)));
    d.set_item("obs", obs.into_pyarray(py))?;
    d.set_item(
        "reward",
        Array1::from_iter(r.iter().map(|s| s.reward)).into_pyarray(py),
    )?;
    d.set_item(
        "reward_terms",
        arrays::matrix(r.iter().map(|s| s.reward_terms)).into_pyarray(py),
    )?;
    d.set_item(
        "terminated",
        Array1::from_iter(r.iter().map(|s| s.termination.is_some())).into_pyarray(py),
    )?;
    let reasons: Vec<Option<&'static str>> =
        r.iter().map(|s| s.termination.map(|t| t.name())).collect();
    d.set_item("termination_reason", reasons)?;
    d.set_item(
        "time_up",
        Array1::from_iter(r.iter().map(|s| s.time_up)).into_pyarray(py),
    )?;
    d.set_item(
        "state",
        arrays::matrix(r.iter().map(|s| s.state)).into_pyarray(py),
    )?;
    d.set_item(
        "measured_state",
        arrays::matrix(r.iter().map(|s| s.measured)).into_pyarray(py),
    )?;
    d.set_item(
        "reference",
        arrays::matrix(r.iter().map(|s| s.reference)).into_pyarray(py),
    )?;
    d.set_item(
        "command",
        arrays::matrix(r.iter().map(|s| s.command)).into_pyarray(py),
    )?;
    d.set_item(
        "inputs",
        arrays::matrix(r.iter().map(|s| s.inputs)).into_pyarray(py),
    )?;
    d.set_item(
        "lqi_inputs",
        arrays::matrix(r.iter().map(|s| s.base_inputs)).into_pyarray(py),
    )?;
    d.set_item(
        "saturated",
        Array1::from_iter(r.iter().map(|s| s.saturated)).into_pyarray(py),
    )?;
    d.set_item(
        "time_s",
        Array1::from_iter(r.iter().map(|s| s.time_s)).into_pyarray(py),
    )?;
    Ok(d)
}

fn design_from(
    design: Option<PyVehicleParams>,
    prefilter_name: &str,
    measurement_name: &str,
    y_law_name: &str,
) -> PyResult<ControllerDesign> {
    let design = design.map_or_else(VehicleParams::nominal, |p| p.0);
    let cfg = ControllerConfig {
        prefilter: prefilter(prefilter_name)?,
        measurement: measurement(measurement_name)?,
        y_law: y_law(y_law_name)?,
        limits: InputLimits::default(),
        ..ControllerConfig::default()
    };
    guarded(|| ControllerDesign::new(&design, &VehicleParams::nominal(), cfg))?.map_err(core_err)
}

/// Extract actions (N, 6) as float64 or float32; NaN/inf rejected, values clipped to [−1, 1].
fn actions(obj: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<[f64; 6]>> {
    let rows: Vec<[f64; 6]> = if let Ok(a) = obj.cast::<PyArrayDyn<f32>>() {
        let ro = a.readonly();
        let v = ro.as_array();
        if v.shape() != [n, 6] {
            return Err(error(
                Kind::Shape,
                format!("`actions` must have shape ({n}, 6); got {:?}", v.shape()),
            ));
        }
        v.outer_iter()
            .map(|r| std::array::from_fn(|k| f64::from(r[k])))
            .collect()
    } else if obj.cast::<PyArrayDyn<f64>>().is_ok() {
        arrays::rows::<6>(obj, "actions", n)?
    } else {
        let what = obj
            .cast::<PyUntypedArray>()
            .map(|a| format!("array of dtype {}", a.dtype()))
            .unwrap_or_else(|_| "a non-array object".to_string());
        return Err(error(
            Kind::DType,
            format!("`actions` must be a float32 or float64 array of shape ({n}, 6); got {what}"),
        ));
    };
    let mut out = rows;
    for (i, r) in out.iter_mut().enumerate() {
        for (k, v) in r.iter_mut().enumerate() {
            if !v.is_finite() {
                return Err(error(
                    Kind::InvalidInput,
                    format!("`actions`[{i}, {k}] = {v}: must be finite (in [-1, 1])"),
                ));
            }
            *v = v.clamp(-1.0, 1.0);
        }
    }
    Ok(out)
}

/// The RL task over N episodes (see `flapmav_env.envs`).
#[pyclass(frozen, name = "EnvCore", module = "flapmav_env._core")]
pub struct PyEnvCore {
    // (Behind a lock, as `Batch`: a second thread's call while `step` runs with the
    // GIL released gets an error that says so.)
    inner: Mutex<EnvSlots>,
}

/// Two NumPy vectors.
type VectorPair<'py> = (
    Bound<'py, numpy::PyArray1<f64>>,
    Bound<'py, numpy::PyArray1<f64>>,
);

/// The env core and which slots have an episode.
struct EnvSlots {
    env: EnvCore,
    /// Whether each slot has had an episode started (`step` needs all of them:
    /// before, a slot would fly the default vehicle without a schedule).
    started: Vec<bool>,
}

impl PyEnvCore {
    /// The env core, if no other thread's call holds it.
    fn core(&self) -> PyResult<MutexGuard<'_, EnvSlots>> {
        lock(&self.inner, "EnvCore")
    }
}

#[pymethods]
impl PyEnvCore {
    #[new]
    #[pyo3(signature = (num_envs, *, control="residual", duration_s=10.0, wingbeats_per_step=1, residual_scale=None, prefilter="gentle", measurement="lag_compensated", timing="right_wing", y_law="printed", design=None, fidelity="blade_element", steps_per_beat=None, integrator="impulse_rk4", stroke_rule="physical", max_position_error_m=1.0, reward=None, num_threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        #[pyo3(from_py_with = args::num_envs)] num_envs: usize,
        #[pyo3(from_py_with = choices::control)] control: &str,
        #[pyo3(from_py_with = args::duration_s)] duration_s: f64,
        #[pyo3(from_py_with = args::wingbeats_per_step)] wingbeats_per_step: i64,
        #[pyo3(from_py_with = args::residual_scale_or_none)] residual_scale: Option<Vec<f64>>,
        #[pyo3(from_py_with = choices::prefilter)] prefilter: &str,
        #[pyo3(from_py_with = choices::measurement)] measurement: &str,
        #[pyo3(from_py_with = choices::timing)] timing: &str,
        #[pyo3(from_py_with = choices::y_law)] y_law: &str,
        #[pyo3(from_py_with = args::design_or_none)] design: Option<PyVehicleParams>,
        #[pyo3(from_py_with = choices::fidelity)] fidelity: &str,
        #[pyo3(from_py_with = args::steps_per_beat)] steps_per_beat: Option<i64>,
        #[pyo3(from_py_with = choices::integrator)] integrator: &str,
        #[pyo3(from_py_with = choices::stroke_rule)] stroke_rule: &str,
        #[pyo3(from_py_with = args::max_position_error_m)] max_position_error_m: f64,
        #[pyo3(from_py_with = args::reward)] reward: Option<
            std::collections::BTreeMap<String, f64>,
        >,
        #[pyo3(from_py_with = args::num_threads)] num_threads: Option<usize>,
    ) -> PyResult<Self> {
        let mode = choices::CONTROL.parse(control)?;
        let sim = crate::batch::sim_config(steps_per_beat, integrator, stroke_rule, fidelity)?;
        let design = design_from(design, prefilter, measurement, y_law)?;
        let mut cfg = EnvConfig::new(mode, duration_s);
        cfg.wingbeats_per_step = u32::try_from(wingbeats_per_step).map_err(|_| {
            error(
                Kind::InvalidConfig,
                format!("`wingbeats_per_step` must be in [1, 10000], got {wingbeats_per_step}"),
            )
        })?;
        // None: the documented defaults (0.5, 2.0, 0.5, 2.0, 0.005, 0.005).
        let residual_scale =
            residual_scale.unwrap_or_else(|| flapmav_core::env::DEFAULT_RESIDUAL_SCALE.to_vec());
        let scale: [f64; 6] = match residual_scale.len() {
            1 => [residual_scale[0]; 6],
            6 => std::array::from_fn(|k| residual_scale[k]),
            n => {
                return Err(error(
                    Kind::InvalidConfig,
                    format!("`residual_scale` must be a number or 6 numbers, got {n}"),
                ));
            }
        };
        if scale
            .iter()
            .any(|v| !(v.is_finite() && (0.0..=100.0).contains(v)))
        {
            return Err(error(
                Kind::InvalidConfig,
                format!("`residual_scale` entries must be in [0, 100], got {scale:?}"),
            ));
        }
        cfg.residual_scale = scale;
        cfg.measurement = design.config.measurement;
        cfg.timing = self::timing(timing)?;
        if !(max_position_error_m.is_finite() && max_position_error_m > 0.0) {
            return Err(error(
                Kind::InvalidConfig,
                format!("`max_position_error_m` must be positive, got {max_position_error_m}"),
            ));
        }
        cfg.limits.max_position_error_m = max_position_error_m;
        for (name, value) in reward.unwrap_or_default() {
            cfg.reward.set(&name, value).map_err(core_err)?;
        }
        let inner =
            guarded(|| EnvCore::new(num_envs, design, sim, cfg, num_threads))?.map_err(core_err)?;
        Ok(Self {
            inner: Mutex::new(EnvSlots {
                env: inner,
                started: vec![false; num_envs],
            }),
        })
    }

    /// Number of episodes (envs).
    #[getter]
    fn num_envs(&self) -> PyResult<usize> {
        let core = self.core()?;
        Ok(core.env.len())
    }

    /// Observation size.
    #[getter]
    fn obs_dim(&self) -> usize {
        OBS_DIM
    }

    /// Controller carrier ω0 (rad/s).
    #[getter]
    fn carrier_rad_s(&self) -> PyResult<f64> {
        let core = self.core()?;
        Ok(core.env.design().carrier_rad_s)
    }

    /// Direct-mode centre and half-range of each input (6,), (6,).
    #[getter]
    fn direct_map<'py>(&self, py: Python<'py>) -> PyResult<VectorPair<'py>> {
        let core = self.core()?;
        let c = core.env.config();
        Ok((
            Array1::from(c.direct_center.to_vec()).into_pyarray(py),
            Array1::from(c.direct_half_range.to_vec()).into_pyarray(py),
        ))
    }

    /// Start new episodes in slots `indices` (vehicle params, initial states
    /// (M, 12), schedules); returns the reports of those slots.
    fn reset<'py>(
        &self,
        py: Python<'py>,
        indices: &Bound<'py, PyAny>,
        #[pyo3(from_py_with = args::params_seq)] params: Vec<PyVehicleParams>,
        initial_states: &Bound<'py, PyAny>,
        schedules: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut core = self.core()?;
        let indices = index_list(indices, "indices", core.env.len())?;
        let schedules = args::schedules(schedules, "schedules")?;
        let m = indices.len();
        if params.len() != m || schedules.len() != m {
            return Err(error(
                Kind::Shape,
                format!("reset needs one params and schedule per index ({m})"),
            ));
        }
        let x0 = arrays::rows::<12>(initial_states, "initial_states", m)?;
        let scheds: Vec<Schedule> = schedules
            .into_iter()
            .map(|s| Schedule::new(s).map_err(core_err))
            .collect::<PyResult<_>>()?;
        // Every row is checked before any slot is reset: a bad row leaves all as they were.
        for (&i, x) in indices.iter().zip(&x0) {
            flapmav_core::sim::check_state(i, x).map_err(core_err)?;
        }
        let mut reps = Vec::with_capacity(m);
        for (k, ((i, p), s)) in indices.into_iter().zip(params).zip(scheds).enumerate() {
            let inner = &mut core.env;
            let x: State = x0[k];
            reps.push(guarded(|| inner.reset_slot(i, p.0, x, s))?.map_err(core_err)?);
            core.started[i] = true;
        }
        reports_dict(py, &reps)
    }

    /// Step every env with actions (N, 6) in [−1, 1] (float32 or float64);
    /// returns the reports of all envs.
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut core = self.core()?;
        if let Some(i) = core.started.iter().position(|&s| !s) {
            return Err(error(
                Kind::InvalidConfig,
                format!("env {i} has no episode yet: reset() every slot before step()"),
            ));
        }
        let a = actions(action, core.env.len())?;
        let inner = &mut core.env;
        py.detach(|| guarded(|| inner.step(&a)))?
            .map_err(core_err)?;
        reports_dict(py, &core.env.reports())
    }

    /// Latest reports of all envs.
    fn reports<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let core = self.core()?;
        reports_dict(py, &core.env.reports())
    }
}

/// N thesis controllers used as a policy (see `flapmav_env.policies.LQIPolicy`).
#[pyclass(frozen, name = "ControllerBank", module = "flapmav_env._core")]
pub struct PyControllerBank {
    // (Behind a lock, as `EnvCore`: `act` runs with the GIL released.)
    inner: Mutex<ControllerBank>,
}

impl PyControllerBank {
    fn core(&self) -> PyResult<MutexGuard<'_, ControllerBank>> {
        lock(&self.inner, "ControllerBank")
    }
}

/// Prefilter steps above which [`PyControllerBank::act`] runs interruptibly
/// (~50 ms of work here, against the ~20–50 µs a worker thread costs).
const INTERRUPTIBLE_GAP_STEPS: f64 = 1.0e6;

#[pymethods]
impl PyControllerBank {
    #[new]
    #[pyo3(signature = (num_envs, *, prefilter="gentle", measurement="lag_compensated", y_law="printed", design=None))]
    fn new(
        #[pyo3(from_py_with = args::num_envs)] num_envs: usize,
        #[pyo3(from_py_with = choices::prefilter)] prefilter: &str,
        #[pyo3(from_py_with = choices::measurement)] measurement: &str,
        #[pyo3(from_py_with = choices::y_law)] y_law: &str,
        #[pyo3(from_py_with = args::design_or_none)] design: Option<PyVehicleParams>,
    ) -> PyResult<Self> {
        let d = design_from(design, prefilter, measurement, y_law)?;
        Ok(Self {
            inner: Mutex::new(ControllerBank::new(d, num_envs)),
        })
    }

    /// Restart controller `index` at rest at the episode's first command (x_d, y_d, z_d, φ_d).
    fn reset(&self, index: &Bound<'_, PyAny>, first_command: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut bank = self.core()?;
        let index = usize_in(index, "index", 0, bank.len().saturating_sub(1))?;
        let c = command(first_command, "first_command")?;
        bank.reset(index, &c).map_err(core_err)
    }

    /// One update of every controller: measured states (N, 12), commands (N, 4),
    /// times (N,) → inputs (N, 6) [uRW uLW aRW1 aLW1 aRW2 aLW2] (GIL released:
    /// the prefilters integrate over the time since each controller's last update;
    /// a long gap stops at Ctrl-C with KeyboardInterrupt, changing no controller).
    fn act<'py>(
        &self,
        py: Python<'py>,
        measured: &Bound<'py, PyAny>,
        commands: &Bound<'py, PyAny>,
        times: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mut core = self.core()?;
        let n = core.len();
        let x = arrays::rows::<12>(measured, "measured", n)?;
        let c = arrays::rows::<4>(commands, "commands", n)?;
        let t = arrays::vector(times, "times", n)?;
        let bank: &mut ControllerBank = &mut core;
        // A long gap (up to 1e4 s of prefilter steps per controller) can take
        // minutes for a large bank: that work stops at Ctrl-C, changing nothing.
        // The update is applied only if no signal came (`interruptible` raises
        // then), however late in the call.
        let out = if bank.gap_steps(&t) > INTERRUPTIBLE_GAP_STEPS {
            let shared: &ControllerBank = bank;
            let update = interruptible(py, |cancel| shared.next_update(&x, &c, &t, cancel))?
                .map_err(core_err)?;
            bank.apply(update)
        } else {
            py.detach(|| guarded(|| bank.act(&x, &c, &t)))?
                .map_err(core_err)?
        };
        Ok(arrays::matrix(out.iter().map(|o| o.inputs)).into_pyarray(py))
    }
}
