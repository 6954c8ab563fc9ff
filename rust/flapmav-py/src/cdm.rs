//! Control-design models (Ch. 3–6.2) exposed as functions returning NumPy arrays.

use flapmav_core::cdm;
use flapmav_core::dynamics::STATE_NAMES;
use flapmav_core::normal_form::{self as nform, THESIS_CASES};
use flapmav_core::sim::{check_carrier, check_state, validate_inputs};
use flapmav_core::{CoreError, State, averaging};
use nalgebra::{Dim, Matrix, RawStorage};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::args;
use crate::arrays;
use crate::errors::{Kind, core_err, error, guarded, single_input_err};
use crate::params::PyVehicleParams;

fn to_numpy<'py, R: Dim, C: Dim, S: RawStorage<f64, R, C>>(
    py: Python<'py>,
    m: &Matrix<f64, R, C, S>,
) -> Bound<'py, PyArray2<f64>> {
    let (r, c) = m.shape();
    Array2::from_shape_fn((r, c), |(i, j)| m[(i, j)]).into_pyarray(py)
}

fn carrier(params: &PyVehicleParams, carrier_rad_s: Option<f64>) -> PyResult<f64> {
    let w = carrier_rad_s.unwrap_or_else(|| params.0.omega_star_rad_s());
    check_carrier(0, w).map_err(core_err)?;
    Ok(w)
}

fn inputs6(obj: &Bound<'_, PyAny>) -> PyResult<[f64; 6]> {
    let v = arrays::vector(obj, "inputs", 6)?;
    let u: [f64; 6] = v.try_into().unwrap_or([0.0; 6]);
    validate_inputs(0, &u).map_err(|e| single_input_err(e, |f| format!("inputs ({f})")))?;
    Ok(u)
}

/// The averaging constants k1, d1, f1, g1 (Eq. 3.9, 4.11, 4.12).
#[pyfunction]
pub fn averaging_constants(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("k1", averaging::k1())?;
    d.set_item("d1", averaging::d1())?;
    d.set_item("f1", averaging::f1())?;
    d.set_item("g1", averaging::g1())?;
    Ok(d)
}

/// The averaging integrals at amplitude `a`: I1 (Eq. 3.8, quadrature), I5 = I46
/// = π J1(a)/a (Eq. 3.15, 3.20) and dI5/da = −π J2(a)/a.
#[pyfunction]
pub fn bessel_integrals(
    py: Python<'_>,
    #[pyo3(from_py_with = args::named::a)] a: f64,
) -> PyResult<Bound<'_, PyDict>> {
    if !(a.is_finite() && (0.0..=1.0).contains(&a)) {
        return Err(error(
            Kind::InvalidInput,
            format!("`a` = {a}: allowed [0, 1] rad"),
        ));
    }
    let d = PyDict::new(py);
    d.set_item("I1", averaging::i1(a))?;
    d.set_item("I5", averaging::i5(a))?;
    d.set_item("I46", averaging::i5(a))?;
    d.set_item("dI5_da", averaging::di5_da(a))?;
    Ok(d)
}

/// Control effectiveness matrix B_A (6, 6) at hover (Eq. 4.37): rows
/// [Fx Fy Fz Mx My Mz], columns [uRW uLW aRW1 aLW1 aRW2 aLW2]; carrier default ω*.
#[pyfunction]
#[pyo3(signature = (params, carrier_rad_s=None))]
pub fn control_effectiveness<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = args::params)] params: PyVehicleParams,
    #[pyo3(from_py_with = args::named::carrier_rad_s_or_none)] carrier_rad_s: Option<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let w = carrier(&params, carrier_rad_s)?;
    let m = guarded(|| cdm::control_effectiveness(&params.0, w))?;
    Ok(to_numpy(py, &m))
}

/// Analytic Jacobian (6, 6) of the summed averaged loads w.r.t. the inputs at
/// operating point `inputs` (6,) (Eq. 4.4–4.34 off hover).
#[pyfunction]
#[pyo3(signature = (params, inputs, carrier_rad_s=None))]
pub fn control_jacobian<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = args::params)] params: PyVehicleParams,
    inputs: &Bound<'py, PyAny>,
    #[pyo3(from_py_with = args::named::carrier_rad_s_or_none)] carrier_rad_s: Option<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let w = carrier(&params, carrier_rad_s)?;
    let u = inputs6(inputs)?;
    let c = flapmav_core::aero::AeroCoeffs::new(&params.0);
    let m = guarded(|| cdm::control_jacobian(&c, &u, w))?;
    Ok(to_numpy(py, &m))
}

/// Two NumPy matrices.
type MatrixPair<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

/// Linear CDM about hover (Eq. 5.21–5.25): (A (12, 12), B (12, 6)).
#[pyfunction]
#[pyo3(signature = (params, carrier_rad_s=None))]
pub fn linear_cdm<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = args::params)] params: PyVehicleParams,
    #[pyo3(from_py_with = args::named::carrier_rad_s_or_none)] carrier_rad_s: Option<f64>,
) -> PyResult<MatrixPair<'py>> {
    let w = carrier(&params, carrier_rad_s)?;
    let (a, b) = guarded(|| cdm::linear_cdm(&params.0, w))?;
    Ok((to_numpy(py, &a), to_numpy(py, &b)))
}

/// Right-hand side (12,) of the nonlinear CDM (Eq. 5.3) at `state` (12,) and `inputs` (6,).
#[pyfunction]
#[pyo3(signature = (params, state, inputs, carrier_rad_s=None))]
pub fn nonlinear_cdm<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = args::params)] params: PyVehicleParams,
    state: &Bound<'py, PyAny>,
    inputs: &Bound<'py, PyAny>,
    #[pyo3(from_py_with = args::named::carrier_rad_s_or_none)] carrier_rad_s: Option<f64>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let w = carrier(&params, carrier_rad_s)?;
    let x: State = arrays::vector(state, "state", 12)?
        .try_into()
        .unwrap_or([0.0; 12]);
    check_state(0, &x).map_err(core_err)?;
    let u = inputs6(inputs)?;
    let dx = guarded(|| cdm::nonlinear_cdm(&params.0, w, &x, &u))?;
    Ok(Array1::from(dx.to_vec()).into_pyarray(py))
}

fn state_index(name: &str) -> PyResult<usize> {
    STATE_NAMES.iter().position(|n| *n == name).ok_or_else(|| {
        error(
            Kind::InvalidConfig,
            format!(
                "unknown output {name:?}; allowed: {}",
                STATE_NAMES.join(", ")
            ),
        )
    })
}

/// Relative degrees, decoupling matrix, rank and internal-dynamics dimension for
/// four outputs named by state (e.g. ["x", "y", "z", "phi"]) (Sec. 6.1).
#[pyfunction]
#[pyo3(signature = (params, outputs, carrier_rad_s=None))]
pub fn output_selection<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = args::params)] params: PyVehicleParams,
    outputs: Vec<String>,
    #[pyo3(from_py_with = args::named::carrier_rad_s_or_none)] carrier_rad_s: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    if outputs.len() != 4 {
        return Err(error(
            Kind::InvalidConfig,
            format!("`outputs` must name 4 states, got {}", outputs.len()),
        ));
    }
    let idx: Vec<usize> = outputs
        .iter()
        .map(|n| state_index(n))
        .collect::<PyResult<_>>()?;
    if let Some(k) = (1..4).find(|&k| idx[..k].contains(&idx[k])) {
        return Err(error(
            Kind::InvalidConfig,
            format!(
                "`outputs` must name 4 different states, got {:?} twice",
                outputs[k]
            ),
        ));
    }
    let w = carrier(&params, carrier_rad_s)?;
    let sel = guarded(|| {
        let (a, b) = cdm::linear_cdm(&params.0, w);
        nform::output_selection(&a, &b, [idx[0], idx[1], idx[2], idx[3]])
    })?;
    let d = PyDict::new(py);
    d.set_item("outputs", sel.names().to_vec())?;
    d.set_item("relative_degrees", sel.relative_degrees.to_vec())?;
    d.set_item("decoupling", to_numpy(py, &sel.decoupling))?;
    d.set_item("singular_values", sel.singular_values.to_vec())?;
    d.set_item("rank", sel.rank)?;
    d.set_item("internal_dim", sel.internal_dim)?;
    Ok(d)
}

/// The thesis's six output choices of Sec. 6.1 (lists of state names).
#[pyfunction]
pub fn thesis_output_cases() -> Vec<Vec<&'static str>> {
    THESIS_CASES
        .iter()
        .map(|c| c.iter().map(|&k| STATE_NAMES[k]).collect())
        .collect()
}

/// The normal form of Sec. 6.2 for outputs (x, y, z, φ): G1, G1⁺, G2, the products
/// of Eq. 6.14, b5, B5 B3⁺, the zero-dynamics matrix and its eigenvalues.
#[pyfunction]
#[pyo3(signature = (params, carrier_rad_s=None))]
pub fn normal_form<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = args::params)] params: PyVehicleParams,
    #[pyo3(from_py_with = args::named::carrier_rad_s_or_none)] carrier_rad_s: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let w = carrier(&params, carrier_rad_s)?;
    let nf = guarded(|| nform::normal_form(&params.0, w))?;
    nf.check("params").map_err(|e| match e {
        CoreError::InvalidConfig { message, .. } => error(Kind::InvalidParameter, message),
        e => core_err(e),
    })?;
    let d = PyDict::new(py);
    d.set_item("G1", to_numpy(py, &nf.g1))?;
    d.set_item("G1_pinv", to_numpy(py, &nf.g1_pinv))?;
    d.set_item("G2", to_numpy(py, &nf.g2))?;
    d.set_item("products", to_numpy(py, &nf.products))?;
    d.set_item("b5", nf.b5)?;
    d.set_item("b5_b3_pinv", nf.b5_b3_pinv)?;
    d.set_item("A_zero", to_numpy(py, &nf.a_zero))?;
    let eig: Vec<(f64, f64)> = nf.zero_eigenvalues.to_vec();
    d.set_item("zero_eigenvalues", eig)?;
    Ok(d)
}
