//! The one error type of the core. Every user-reachable failure is a value of
//! [`CoreError`]; nothing in the core panics on user input.

use thiserror::Error;

/// Errors returned by the core. The binding crate maps each variant to one
/// Python exception class (see `flapmav_env/errors.py`).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CoreError {
    /// A vehicle parameter or configuration value is outside its allowed range.
    #[error("invalid parameter `{field}` = {}: allowed {allowed}", show(*.value))]
    InvalidParameter {
        /// Name of the offending field (as spelled in the API).
        field: String,
        /// The rejected value.
        value: f64,
        /// Human-readable allowed range, e.g. `"(0, 90) deg"`.
        allowed: &'static str,
    },
    /// A control input (amplitude, phase rate, carrier) is outside its range.
    #[error("invalid input `{field}` of vehicle {vehicle} = {}: allowed {allowed}", show(*.value))]
    InvalidInput {
        /// Name of the input, e.g. `aRW1`.
        field: String,
        /// Index of the vehicle in the batch.
        vehicle: usize,
        /// The rejected value.
        value: f64,
        /// Human-readable allowed range.
        allowed: &'static str,
    },
    /// A configuration choice (enum-like string, count, size) is invalid.
    #[error("invalid config `{field}`: {message}")]
    InvalidConfig {
        /// Name of the offending option.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// An allocation the caller asked for (e.g. a batch's vehicles) failed.
    #[error("not enough memory for `{field}`: {bytes} bytes requested")]
    OutOfMemory {
        /// The option that sized the allocation.
        field: String,
        /// The bytes requested.
        bytes: usize,
    },
}

/// A rejected value for a message: plain when short, in exponent form when it
/// would print many digits (1e300 instead of 301 of them).
pub fn show(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Result alias of the core.
pub type CoreResult<T> = Result<T, CoreError>;

/// An empty vector with room for `n` items, or [`CoreError::OutOfMemory`]
/// naming `field` (instead of aborting the process, as `Vec` growth would).
pub fn try_vec<T>(n: usize, field: &str) -> CoreResult<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| CoreError::OutOfMemory {
        field: field.to_string(),
        bytes: n.saturating_mul(std::mem::size_of::<T>()),
    })?;
    Ok(v)
}

impl CoreError {
    /// Shorthand constructor for [`CoreError::InvalidConfig`].
    pub fn config(field: &str, message: impl Into<String>) -> Self {
        CoreError::InvalidConfig {
            field: field.to_string(),
            message: message.into(),
        }
    }
}
