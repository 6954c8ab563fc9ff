//! Free functions over single wings: instantaneous and cycle-averaged loads.

use flapmav_core::aero::{AeroCoeffs, wing_loads_at};
use flapmav_core::averaging::{cycle_average_closed_form, cycle_average_numeric};
use flapmav_core::sim::{check_carrier, validate_inputs};
use flapmav_core::wingbeat::CycleShape;
use flapmav_core::{Wing, WingInputs};
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;

use crate::args;
use crate::batch::stroke_rule;
use crate::choices;
use crate::errors::{Kind, core_err, error, guarded, single_input_err};
use crate::params::PyVehicleParams;

fn wing(name: &str) -> PyResult<Wing> {
    choices::WING.parse(name)
}

fn checked_inputs(a1: f64, a2: f64, u: f64) -> PyResult<WingInputs> {
    // Reuse the batch validation (right-wing slots) so ranges and messages agree.
    // (Checked as a right wing's slots; named as this function's arguments.)
    validate_inputs(0, &[u, 0.0, a1, 0.5, a2, 0.5]).map_err(|e| {
        single_input_err(e, |f| {
            match f {
                "uRW" => "u",
                "aRW1" => "a1",
                "aRW2" => "a2",
                other => other,
            }
            .to_string()
        })
    })?;
    Ok(WingInputs { a1, a2, u })
}

/// Instantaneous loads of one wing at phase `lambda_rad` of a cycle with inputs
/// (a1, a2, u), patch width from `params`, carrier ω0. Returns
/// (loads [Fx Fy Fz Mx My Mz] (6,), μ (rad), μ̇ (rad/s), segment index).
#[pyfunction]
#[pyo3(signature = (params, wing, lambda_rad, a1, a2, u, carrier_rad_s, stroke_rule="physical"))]
#[allow(clippy::too_many_arguments)]
pub fn wing_loads<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = args::params)] params: PyVehicleParams,
    #[pyo3(from_py_with = choices::wing)] wing: &str,
    #[pyo3(from_py_with = args::named::lambda_rad)] lambda_rad: f64,
    #[pyo3(from_py_with = args::named::a1)] a1: f64,
    #[pyo3(from_py_with = args::named::a2)] a2: f64,
    #[pyo3(from_py_with = args::named::u)] u: f64,
    #[pyo3(from_py_with = args::named::carrier_rad_s)] carrier_rad_s: f64,
    #[pyo3(from_py_with = choices::stroke_rule)] stroke_rule: &str,
) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, f64, usize)> {
    let w = self::wing(wing)?;
    let rule = self::stroke_rule(stroke_rule)?;
    let inp = checked_inputs(a1, a2, u)?;
    check_carrier(0, carrier_rad_s).map_err(core_err)?;
    if !(lambda_rad.is_finite() && (0.0..std::f64::consts::TAU).contains(&lambda_rad)) {
        return Err(error(
            Kind::InvalidInput,
            format!("`lambda_rad` = {lambda_rad}: allowed [0, 2*pi)"),
        ));
    }
    let c = AeroCoeffs::new(&params.0);
    let shape = CycleShape::new(inp.a1, inp.a2, params.0.patch_width_rad);
    let seg = shape.segment_of(lambda_rad);
    let omega_w = carrier_rad_s * (1.0 + inp.u);
    let (mu, slope) = shape.mu_and_slope_in(seg, lambda_rad);
    let loads = guarded(|| wing_loads_at(&c, w, &shape, seg, lambda_rad, omega_w, rule))?;
    Ok((
        Array1::from(loads.to_vec()).into_pyarray(py),
        mu,
        slope * omega_w,
        seg,
    ))
}

/// One-cycle average of one wing's loads (6,) with constant inputs:
/// `method` = 'numeric' (quadrature of the blade-element loads, patch width from
/// `params`) or 'closed_form' (Eq. 3.24–3.47, exact at ε = 0).
#[pyfunction]
#[pyo3(signature = (params, wing, a1, a2, u, carrier_rad_s, method="numeric", stroke_rule="physical"))]
#[allow(clippy::too_many_arguments)]
pub fn cycle_average<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = args::params)] params: PyVehicleParams,
    #[pyo3(from_py_with = choices::wing)] wing: &str,
    #[pyo3(from_py_with = args::named::a1)] a1: f64,
    #[pyo3(from_py_with = args::named::a2)] a2: f64,
    #[pyo3(from_py_with = args::named::u)] u: f64,
    #[pyo3(from_py_with = args::named::carrier_rad_s)] carrier_rad_s: f64,
    method: &str,
    #[pyo3(from_py_with = choices::stroke_rule)] stroke_rule: &str,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let w = self::wing(wing)?;
    let rule = self::stroke_rule(stroke_rule)?;
    let inp = checked_inputs(a1, a2, u)?;
    check_carrier(0, carrier_rad_s).map_err(core_err)?;
    let c = AeroCoeffs::new(&params.0);
    let loads = match method {
        "numeric" => guarded(|| {
            cycle_average_numeric(&c, w, inp, params.0.patch_width_rad, carrier_rad_s, rule)
        })?,
        "closed_form" => guarded(|| cycle_average_closed_form(&c, w, inp, carrier_rad_s))?,
        other => {
            return Err(error(
                Kind::InvalidConfig,
                format!("`method` must be 'numeric' or 'closed_form', got {other:?}"),
            ));
        }
    };
    Ok(Array1::from(loads.to_vec()).into_pyarray(py))
}
