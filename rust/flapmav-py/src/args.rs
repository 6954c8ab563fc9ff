//! Integer arguments: a Python `int` or NumPy integer within a stated range.
//! PyO3's own conversion would raise a bare `TypeError` for `2.5` and an
//! `OverflowError` (not a `ValueError`) for `-1` into an unsigned count; these
//! raise the package's errors, naming the argument and its allowed range.

use pyo3::exceptions::PyOverflowError;
use pyo3::prelude::*;

use crate::errors::{Kind, error, is_bool, type_name};
use crate::params::PyVehicleParams;

/// `obj` as an integer in `[lo, hi]`; `field` names it in the error.
pub fn int_in(obj: &Bound<'_, PyAny>, field: &str, lo: i64, hi: i64) -> PyResult<i64> {
    let wrong_type = || {
        error(
            Kind::DType,
            format!(
                "`{field}` must be an integer in [{lo}, {hi}], got {}",
                type_name(obj)
            ),
        )
    };
    // `True` would convert to 1: almost certainly a mistake for a count.
    if is_bool(obj) {
        return Err(wrong_type());
    }
    let out_of_range = |shown: String| {
        error(
            Kind::InvalidConfig,
            format!("`{field}` must be in [{lo}, {hi}], got {shown}"),
        )
    };
    match obj.extract::<i64>() {
        Ok(v) if (lo..=hi).contains(&v) => Ok(v),
        Ok(v) => Err(out_of_range(v.to_string())),
        Err(e) if e.is_instance_of::<PyOverflowError>(obj.py()) => Err(out_of_range(
            obj.str().map(|s| s.to_string()).unwrap_or_default(),
        )),
        Err(_) => Err(wrong_type()),
    }
}

/// `extract(obj)` for an optional argument (`None` stays `None`).
fn optional<T>(
    obj: &Bound<'_, PyAny>,
    extract: impl FnOnce(&Bound<'_, PyAny>) -> PyResult<T>,
) -> PyResult<Option<T>> {
    if obj.is_none() {
        Ok(None)
    } else {
        extract(obj).map(Some)
    }
}

/// As [`int_in`], for a count or index in `[lo, hi]` (both non-negative), as
/// any unsigned type that holds `hi`.
pub fn unsigned_in<U: TryFrom<i64> + Copy>(
    obj: &Bound<'_, PyAny>,
    field: &str,
    lo: U,
    hi: U,
) -> PyResult<U>
where
    i64: TryFrom<U>,
{
    let to_i = |u: U| i64::try_from(u).unwrap_or(i64::MAX);
    let v = int_in(obj, field, to_i(lo), to_i(hi))?;
    // In range and non-negative, so the conversion cannot fail.
    Ok(U::try_from(v).unwrap_or(lo))
}

/// [`unsigned_in`] for `usize`.
pub fn usize_in(obj: &Bound<'_, PyAny>, field: &str, lo: usize, hi: usize) -> PyResult<usize> {
    unsigned_in(obj, field, lo, hi)
}

/// A sequence of distinct indices into `n` items (each in `[0, n)`), e.g. the
/// `indices` of a reset (a repeated one would silently keep only its last row).
pub fn index_list(obj: &Bound<'_, PyAny>, field: &str, n: usize) -> PyResult<Vec<usize>> {
    let hi = n.saturating_sub(1);
    let items = obj.try_iter().map_err(|_| {
        error(
            Kind::DType,
            format!("`{field}` must be a sequence of integers in [0, {hi}]"),
        )
    })?;
    let mut first = vec![usize::MAX; n];
    items
        .enumerate()
        .map(|(k, item)| {
            let i = usize_in(&item?, &format!("{field}[{k}]"), 0, hi)?;
            if first[i] != usize::MAX {
                return Err(error(
                    Kind::InvalidInput,
                    format!(
                        "`{field}[{k}]` = {i} repeats `{field}[{}]`: each index may appear once",
                        first[i]
                    ),
                ));
            }
            first[i] = k;
            Ok(i)
        })
        .collect()
}

/// A sequence of real numbers (each as [`real`], named `field[k]`).
pub fn reals(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<Vec<f64>> {
    // A str is iterable but never meant as numbers.
    let items = (!obj.is_instance_of::<pyo3::types::PyString>())
        .then(|| obj.try_iter().ok())
        .flatten()
        .ok_or_else(|| {
            error(
                Kind::DType,
                format!(
                    "`{field}` must be a sequence of real numbers, got {}",
                    type_name(obj)
                ),
            )
        })?;
    items
        .enumerate()
        .map(|(k, item)| real_or(&item?, &format!("{field}[{k}]"), Kind::InvalidInput))
        .collect()
}

/// A command [x_d, y_d, z_d, φ_d] (m, m, m, rad) from any sequence of 4 numbers.
pub fn command(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<[f64; 4]> {
    let v = reals(obj, field)?;
    let len = v.len();
    v.try_into().map_err(|_| {
        error(
            Kind::Shape,
            format!("`{field}` must have 4 entries [x_d, y_d, z_d, phi_d], got {len}"),
        )
    })
}

/// One schedule: (time_s, [x_d, y_d, z_d, φ_d]) points.
pub type Points = Vec<(f64, [f64; 4])>;

/// One schedule: a sequence of (time_s, [x_d, y_d, z_d, φ_d]) points, each point
/// any 2-sequence (a tuple, or a list as JSON gives it). Errors name the point.
pub fn schedule(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<Points> {
    let points = obj.try_iter().map_err(|_| {
        error(
            Kind::DType,
            format!(
                "`{field}` must be a list of (time_s, [x_d, y_d, z_d, phi_d]) points, got {}",
                crate::errors::type_name(obj)
            ),
        )
    })?;
    points
        .enumerate()
        .map(|(j, point)| {
            let point = point?;
            let at = format!("{field}[{j}]");
            let pair: Vec<Bound<'_, PyAny>> = point
                .extract()
                .ok()
                .filter(|v: &Vec<_>| v.len() == 2)
                .ok_or_else(|| {
                    error(
                        Kind::DType,
                        format!(
                            "`{at}` must be a pair (time_s, [x_d, y_d, z_d, phi_d]), got {}",
                            crate::errors::type_name(&point)
                        ),
                    )
                })?;
            let t = real(&pair[0], &format!("{at} time_s"))?;
            Ok((t, command(&pair[1], &format!("{at} command"))?))
        })
        .collect()
}

/// Schedules: per index, a sequence of (time_s, command) pairs.
pub fn schedules(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<Vec<Points>> {
    let outer = obj.try_iter().map_err(|_| {
        error(
            Kind::DType,
            format!(
                "`{field}` must be a list (one per index) of lists of (time_s, [x_d, y_d, z_d, phi_d])"
            ),
        )
    })?;
    outer
        .enumerate()
        .map(|(i, sched)| schedule(&sched?, &format!("{field}[{i}]")))
        .collect()
}

// Named extractors for `#[pyo3(from_py_with = ...)]`, so that signatures keep their
// types and defaults (an optional argument's `None` arrives here too).

/// `num_envs` in [1, 1 000 000].
pub fn num_envs(obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    usize_in(obj, "num_envs", 1, 1_000_000)
}

/// `num_vehicles` in [1, 10 000 000], or None.
pub fn num_vehicles(obj: &Bound<'_, PyAny>) -> PyResult<Option<usize>> {
    optional(obj, |o| usize_in(o, "num_vehicles", 1, 10_000_000))
}

/// `num_threads` in [1, 256], or None.
pub fn num_threads(obj: &Bound<'_, PyAny>) -> PyResult<Option<usize>> {
    optional(obj, |o| usize_in(o, "num_threads", 1, 256))
}

/// `steps_per_beat` in [4, 65 536], or None.
pub fn steps_per_beat(obj: &Bound<'_, PyAny>) -> PyResult<Option<i64>> {
    optional(obj, |o| int_in(o, "steps_per_beat", 4, 65_536))
}

/// `wingbeats_per_step` in [1, 10 000].
pub fn wingbeats_per_step(obj: &Bound<'_, PyAny>) -> PyResult<i64> {
    int_in(obj, "wingbeats_per_step", 1, 10_000)
}

/// `num_beats` of `Batch.step`, in [0, 1 000 000].
pub fn num_beats(obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    unsigned_in(obj, "num_beats", 0, 1_000_000)
}

/// `num_beats` of `Batch.step_recorded`, in [1, 100 000].
pub fn recorded_beats(obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    unsigned_in(obj, "num_beats", 1, 100_000)
}

/// `samples_per_beat` in [1, 4096].
pub fn samples_per_beat(obj: &Bound<'_, PyAny>) -> PyResult<u32> {
    unsigned_in(obj, "samples_per_beat", 1, 4096)
}

/// A `VehicleParams` argument named `field` (PyO3's own conversion raises a
/// bare `TypeError` that names the argument only in a note).
fn vehicle_params(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<PyVehicleParams> {
    obj.extract::<PyVehicleParams>().map_err(|_| {
        error(
            Kind::DType,
            format!(
                "`{field}` must be a VehicleParams (e.g. VehicleParams.nominal()), got {}",
                type_name(obj)
            ),
        )
    })
}

/// `params`: a `VehicleParams`.
pub fn params(obj: &Bound<'_, PyAny>) -> PyResult<PyVehicleParams> {
    vehicle_params(obj, "params")
}

/// `params`: a `VehicleParams`, or None.
pub fn params_or_none(obj: &Bound<'_, PyAny>) -> PyResult<Option<PyVehicleParams>> {
    optional(obj, |o| vehicle_params(o, "params"))
}

/// `design`: a `VehicleParams`, or None.
pub fn design_or_none(obj: &Bound<'_, PyAny>) -> PyResult<Option<PyVehicleParams>> {
    optional(obj, |o| vehicle_params(o, "design"))
}

/// `params`: a sequence of `VehicleParams` (one per slot).
pub fn params_seq(obj: &Bound<'_, PyAny>) -> PyResult<Vec<PyVehicleParams>> {
    let seq = obj
        .cast::<pyo3::types::PySequence>()
        .map_err(|_| error(Kind::DType, "`params` must be a sequence of VehicleParams"))?;
    params_items(seq)
}

/// The items of the sequence `params`, each a `VehicleParams` (named `params[i]`).
pub fn params_items(seq: &Bound<'_, pyo3::types::PySequence>) -> PyResult<Vec<PyVehicleParams>> {
    seq.try_iter()?
        .enumerate()
        .map(|(i, item)| vehicle_params(&item?, &format!("params[{i}]")))
        .collect()
}

/// `obj` as a real number (a Python or NumPy float or int, not a bool); the
/// range is checked where the value is used.
pub fn real(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<f64> {
    real_or(obj, field, Kind::InvalidConfig)
}

/// As [`real`], with `too_large` the error kind of an int beyond the float range.
fn real_or(obj: &Bound<'_, PyAny>, field: &str, too_large: Kind) -> PyResult<f64> {
    let wrong_type = || {
        error(
            Kind::DType,
            format!("`{field}` must be a real number, got {}", type_name(obj)),
        )
    };
    if is_bool(obj) {
        return Err(wrong_type());
    }
    obj.extract::<f64>().map_err(|e| {
        if e.is_instance_of::<PyOverflowError>(obj.py()) {
            // An int beyond the float range (10**400).
            error(
                too_large,
                format!("`{field}` is out of range: an integer too large for a float"),
            )
        } else {
            wrong_type()
        }
    })
}

/// `duration_s` (s), a real number.
pub fn duration_s(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    real(obj, "duration_s")
}

/// `max_position_error_m` (m), a real number.
pub fn max_position_error_m(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    real(obj, "max_position_error_m")
}

/// `residual_scale`: one number or a sequence of 6 (counts are checked where it is used).
pub fn residual_scale(obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    if let Ok(v) = real(obj, "residual_scale") {
        return Ok(vec![v]);
    }
    let items = obj.try_iter().map_err(|_| {
        error(
            Kind::DType,
            format!(
                "`residual_scale` must be a number or 6 numbers, got {}",
                type_name(obj)
            ),
        )
    })?;
    items
        .enumerate()
        .map(|(k, item)| real(&item?, &format!("residual_scale[{k}]")))
        .collect()
}

/// `residual_scale` as [`residual_scale`], or None (the defaults).
pub fn residual_scale_or_none(obj: &Bound<'_, PyAny>) -> PyResult<Option<Vec<f64>>> {
    optional(obj, residual_scale)
}

/// `reward`: a dict of reward-weight names to numbers, or None.
pub fn reward(obj: &Bound<'_, PyAny>) -> PyResult<Option<std::collections::BTreeMap<String, f64>>> {
    optional(obj, |o| {
        let d = o.cast::<pyo3::types::PyDict>().map_err(|_| {
            error(
                Kind::DType,
                format!(
                    "`reward` must be a dict of weight names to numbers, got {}",
                    type_name(o)
                ),
            )
        })?;
        d.iter()
            .map(|(k, v)| {
                let name: String = k.extract().map_err(|_| {
                    error(
                        Kind::DType,
                        format!("`reward` keys must be str, got {}", type_name(&k)),
                    )
                })?;
                let value = real(&v, &format!("reward[{name:?}]"))?;
                Ok((name, value))
            })
            .collect()
    })
}

/// Named extractors of plain real-number arguments (`True` refused, the
/// argument named), for `#[pyo3(from_py_with = ...)]`.
pub mod named {
    use super::{optional, real_or, reals};
    use crate::errors::Kind;
    use pyo3::prelude::*;

    macro_rules! real_args {
        ($($name:ident),* $(,)?) => {$(
            #[doc = concat!("`", stringify!($name), "`, a real number (an input: a huge int is an input error).")]
            pub fn $name(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
                real_or(obj, stringify!($name), Kind::InvalidInput)
            }
        )*};
    }
    real_args!(lambda_rad, a1, a2, u, a, carrier_rad_s);

    /// `carrier_rad_s`, a real number or None (the vehicle's ω*).
    pub fn carrier_rad_s_or_none(obj: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
        optional(obj, carrier_rad_s)
    }

    /// `speeds`, a sequence of real numbers (m/s).
    pub fn speeds(obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        reals(obj, "speeds")
    }
}
