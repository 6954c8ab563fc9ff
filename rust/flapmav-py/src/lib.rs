//! PyO3 bindings of `flapmav-core`, built by maturin into the private module
//! `flapmav_env._core`. This crate only converts arguments, releases the GIL
//! around the pure-Rust work and maps errors; all physics lives in the core.

mod args;
mod arrays;
mod batch;
mod cdm;
mod choices;
mod env;
mod errors;
mod functions;
mod interrupt;
mod mission;
mod params;

use pyo3::prelude::*;

/// Bytes of simulator state per vehicle (one `Vehicle`, heap-free).
#[pyfunction]
fn vehicle_size_bytes() -> usize {
    std::mem::size_of::<flapmav_core::Vehicle>()
}

/// The lockstep lane code this CPU runs (instruction set, lanes per group).
#[pyfunction]
fn lane_code() -> &'static str {
    flapmav_core::lockstep::lane_code()
}

/// Native core of flapmav_env (private: import from `flapmav_env`).
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<params::PyVehicleParams>()?;
    m.add_class::<batch::PyBatch>()?;
    m.add_class::<env::PyEnvCore>()?;
    m.add_class::<env::PyControllerBank>()?;
    m.add_function(wrap_pyfunction!(batch::py_hover_limit_cycle, m)?)?;
    m.add_function(wrap_pyfunction!(functions::wing_loads, m)?)?;
    m.add_function(wrap_pyfunction!(functions::cycle_average, m)?)?;
    m.add_function(wrap_pyfunction!(cdm::averaging_constants, m)?)?;
    m.add_function(wrap_pyfunction!(cdm::bessel_integrals, m)?)?;
    m.add_function(wrap_pyfunction!(cdm::control_effectiveness, m)?)?;
    m.add_function(wrap_pyfunction!(cdm::control_jacobian, m)?)?;
    m.add_function(wrap_pyfunction!(cdm::linear_cdm, m)?)?;
    m.add_function(wrap_pyfunction!(cdm::nonlinear_cdm, m)?)?;
    m.add_function(wrap_pyfunction!(cdm::output_selection, m)?)?;
    m.add_function(wrap_pyfunction!(cdm::thesis_output_cases, m)?)?;
    m.add_function(wrap_pyfunction!(cdm::normal_form, m)?)?;
    m.add_function(wrap_pyfunction!(mission::fly_missions, m)?)?;
    m.add_function(wrap_pyfunction!(mission::lqi_gains, m)?)?;
    m.add_function(wrap_pyfunction!(mission::climb_stability, m)?)?;
    m.add_function(wrap_pyfunction!(mission::thesis_mission_schedule, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle_size_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(lane_code, m)?)?;
    m.add("STATE_NAMES", flapmav_core::dynamics::STATE_NAMES.to_vec())?;
    m.add(
        "INPUT_NAMES",
        vec!["uRW", "uLW", "aRW1", "aLW1", "aRW2", "aLW2"],
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
