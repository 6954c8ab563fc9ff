//! `VehicleParams`: the Python mirror of the core parameter set. Keyword-only
//! construction, validation in the core, derived quantities as methods.

use flapmav_core::VehicleParams as CoreParams;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::errors::{Kind, core_err, error};

/// One vehicle's physical parameters (SI units; see `docs/model.md`).
#[pyclass(
    name = "VehicleParams",
    module = "flapmav_env._core",
    frozen,
    eq,
    from_py_object
)]
#[derive(Clone, Copy, PartialEq)]
pub struct PyVehicleParams(pub CoreParams);

fn apply_kwargs(mut p: CoreParams, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<CoreParams> {
    if let Some(kw) = kwargs {
        for (k, v) in kw.iter() {
            let name: String = k.extract()?;
            // (A bool would extract as 0 or 1: refused like any other non-number.)
            let number = if crate::errors::is_bool(&v) {
                Err(())
            } else {
                v.extract::<f64>().map_err(|_| ())
            };
            let value: f64 = number.map_err(|()| {
                error(
                    Kind::DType,
                    format!(
                        "parameter `{name}` must be a real number, got {}",
                        crate::errors::type_name(&v)
                    ),
                )
            })?;
            if !p.set_field(&name, value) {
                return Err(error(
                    Kind::InvalidParameter,
                    format!(
                        "unknown parameter `{name}`; known parameters: {}",
                        CoreParams::FIELD_NAMES.join(", ")
                    ),
                ));
            }
        }
    }
    p.validate().map_err(core_err)?;
    Ok(p)
}

fn params_dict<'py>(py: Python<'py>, p: &CoreParams) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for name in CoreParams::FIELD_NAMES {
        d.set_item(*name, p.get_field(name))?;
    }
    Ok(d)
}

/// One `#[pymethods]` block: a getter per field, then the other methods.
macro_rules! pymethods_with_getters {
    ([$($field:ident),* $(,)?], { $($rest:tt)* }) => {
        #[pymethods]
        impl PyVehicleParams {
            $(
                #[getter]
                fn $field(&self) -> f64 {
                    self.0.$field
                }
            )*
            $($rest)*
        }
    };
}

flapmav_core::with_vehicle_param_fields!(pymethods_with_getters, {
    /// Nominal vehicle, with any field overridden by keyword.
    #[new]
    #[pyo3(signature = (**kwargs))]
    fn new(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(Self(apply_kwargs(CoreParams::nominal(), kwargs)?))
    }

    /// The nominal vehicle.
    #[staticmethod]
    fn nominal() -> Self {
        Self(CoreParams::nominal())
    }

    /// The controller's design model of the thesis's perturbed case (Sec. 7.2):
    /// m0 = 0.7 m, α0 = 0.8 α (the thesis flies it on the nominal plant).
    #[staticmethod]
    fn perturbed() -> Self {
        Self(CoreParams::perturbed())
    }

    /// Field names in order.
    #[staticmethod]
    fn field_names() -> Vec<&'static str> {
        CoreParams::FIELD_NAMES.to_vec()
    }

    /// A copy with some fields replaced (validated).
    #[pyo3(signature = (**kwargs))]
    fn replace(&self, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(Self(apply_kwargs(self.0, kwargs)?))
    }

    /// All fields as a dict.
    #[pyo3(name = "to_dict")]
    fn fields_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        params_dict(py, &self.0)
    }

    /// Consistent with `==` (field by field; 0.0 and -0.0 hash alike, and no field
    /// can be NaN), so parameter sets can key dicts and caches.
    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for name in CoreParams::FIELD_NAMES {
            let v = self.0.get_field(name).unwrap_or(0.0);
            (if v == 0.0 { 0.0_f64 } else { v }).to_bits().hash(&mut h);
        }
        h.finish()
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        // Pickle as VehicleParams(**fields) through a helper that accepts a dict.
        let py = slf.py();
        let rebuild = py
            .import("flapmav_env._params_pickle")?
            .getattr("rebuild")?;
        let d = params_dict(py, &slf.get().0)?;
        Ok((rebuild, PyTuple::new(py, [d])?))
    }

    fn __repr__(&self) -> String {
        let fields: Vec<String> = CoreParams::FIELD_NAMES
            .iter()
            .map(|n| format!("{n}={:?}", self.0.get_field(n).unwrap_or(f64::NAN)))
            .collect();
        format!("VehicleParams({})", fields.join(", "))
    }

    /// Lift coefficient CL(α)·cl_scale, Eq. (2.3).
    fn lift_coefficient(&self) -> f64 {
        self.0.lift_coefficient()
    }
    /// Drag coefficient CD(α)·cd_scale, Eq. (2.3).
    fn drag_coefficient(&self) -> f64 {
        self.0.drag_coefficient()
    }
    /// Lift constant kL (kg·m), Eq. (2.2).
    fn k_lift(&self) -> f64 {
        self.0.k_lift()
    }
    /// Drag constant kD (kg·m), Eq. (2.2).
    fn k_drag(&self) -> f64 {
        self.0.k_drag()
    }
    /// Planform area moment I_A (m⁴).
    fn area_moment_m4(&self) -> f64 {
        self.0.area_moment_m4()
    }
    /// Chordwise centre of pressure x_cp (m), negative behind the spar.
    fn x_cp_m(&self) -> f64 {
        self.0.x_cp_m()
    }
    /// Spanwise centre of pressure y_cp (m).
    fn y_cp_m(&self) -> f64 {
        self.0.y_cp_m()
    }
    /// Hover frequency ω* (rad/s), Eq. (5.8).
    fn omega_star_rad_s(&self) -> f64 {
        self.0.omega_star_rad_s()
    }
    /// Hover frequency ω* (Hz).
    fn omega_star_hz(&self) -> f64 {
        self.0.omega_star_hz()
    }
    /// Weight m·g (N).
    fn weight_n(&self) -> f64 {
        self.0.weight_n()
    }
});
