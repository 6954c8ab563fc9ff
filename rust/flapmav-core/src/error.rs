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
    /// An allocation the caller asked for (e.g. a batch's vehicles) failed, or
    /// would need more than the memory the system has available.
    #[error("not enough memory for `{field}`: {} requested{}", show_bytes(*.bytes as u64), available_note(*.available))]
    OutOfMemory {
        /// The option that sized the allocation.
        field: String,
        /// The bytes requested.
        bytes: usize,
        /// The memory available when it was refused, if that was the reason.
        available: Option<u64>,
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

fn available_note(available: Option<u64>) -> String {
    available.map_or_else(String::new, |a| format!(", {} available", show_bytes(a)))
}

/// A byte count for a message, with its size in MiB or GiB when large.
fn show_bytes(b: u64) -> String {
    const MIB: f64 = (1u64 << 20) as f64;
    let x = b as f64;
    if x >= 1024.0 * MIB {
        format!("{b} bytes ({:.1} GiB)", x / (1024.0 * MIB))
    } else if x >= MIB {
        format!("{b} bytes ({:.1} MiB)", x / MIB)
    } else {
        format!("{b} bytes")
    }
}

/// Result alias of the core.
pub type CoreResult<T> = Result<T, CoreError>;

/// An empty vector with room for `n` items, or [`CoreError::OutOfMemory`]
/// naming `field` (instead of aborting the process, as `Vec` growth would).
pub fn try_vec<T>(n: usize, field: &str) -> CoreResult<Vec<T>> {
    let bytes = n.saturating_mul(std::mem::size_of::<T>());
    ensure_memory(bytes, field)?;
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| CoreError::OutOfMemory {
        field: field.to_string(),
        bytes,
        available: None,
    })?;
    Ok(v)
}

/// Requests below this size are never checked against the available memory
/// (reading it costs a file read; small buffers cannot exhaust a machine).
pub const MEMORY_CHECK_FROM_BYTES: usize = 64 << 20;

/// The memory the system can give now without swapping, or None where unknown.
/// Linux: `MemAvailable` of `/proc/meminfo`, or less if the process's memory
/// cgroup (a container's limit) leaves less.
pub fn available_memory_bytes() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    let system = kib.checked_mul(1024)?;
    Some(cgroup_available_bytes().map_or(system, |c| c.min(system)))
}

/// The cgroup's limit less its working set (usage less the inactive file
/// cache, which the kernel reclaims first), cgroup v2 or v1; None without a
/// numeric limit.
fn cgroup_available_bytes() -> Option<u64> {
    let read = |p: &str| std::fs::read_to_string(p).ok();
    let number = |p: &str| read(p)?.trim().parse::<u64>().ok();
    let stat = |p: &str, key: &str| {
        read(p)
            .and_then(|s| {
                s.lines()
                    .find_map(|l| l.strip_prefix(key)?.trim().parse::<u64>().ok())
            })
            .unwrap_or(0)
    };
    let (limit, usage, inactive) = match number("/sys/fs/cgroup/memory.max") {
        Some(limit) => (
            limit,
            number("/sys/fs/cgroup/memory.current")?,
            stat("/sys/fs/cgroup/memory.stat", "inactive_file "),
        ),
        None => (
            number("/sys/fs/cgroup/memory/memory.limit_in_bytes")?,
            number("/sys/fs/cgroup/memory/memory.usage_in_bytes")?,
            stat("/sys/fs/cgroup/memory/memory.stat", "total_inactive_file "),
        ),
    };
    Some(limit.saturating_sub(usage.saturating_sub(inactive)))
}

/// Refuse `bytes` (sized by `field`) when they exceed the available memory.
///
/// Why: Linux grants a reservation larger than the free memory (overcommit)
/// and then kills the process as the pages are first written, so a recording
/// or batch too large for the machine would end the interpreter instead of
/// raising. Requests below [`MEMORY_CHECK_FROM_BYTES`] pass unchecked.
pub fn ensure_memory(bytes: usize, field: &str) -> CoreResult<()> {
    if bytes < MEMORY_CHECK_FROM_BYTES {
        return Ok(());
    }
    check_fits(bytes, available_memory_bytes(), field)
}

/// [`ensure_memory`]'s decision for a known availability (None: no check).
fn check_fits(bytes: usize, available: Option<u64>, field: &str) -> CoreResult<()> {
    match available {
        Some(a) if bytes as u64 > a => Err(CoreError::OutOfMemory {
            field: field.to_string(),
            bytes,
            available: Some(a),
        }),
        _ => Ok(()),
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_above_the_available_memory_is_refused_naming_both() {
        let e = check_fits(3 << 30, Some(2 << 30), "samples").unwrap_err();
        assert_eq!(
            e.to_string(),
            "not enough memory for `samples`: 3221225472 bytes (3.0 GiB) requested, \
             2147483648 bytes (2.0 GiB) available"
        );
        assert!(check_fits(2 << 30, Some(2 << 30), "samples").is_ok());
        assert!(check_fits(usize::MAX, None, "samples").is_ok());
        // Small requests never read the system's figure.
        assert!(ensure_memory(MEMORY_CHECK_FROM_BYTES - 1, "samples").is_ok());
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn the_available_memory_is_read_on_linux() {
        let a = available_memory_bytes().expect("MemAvailable");
        assert!(a > 1 << 20, "{a}");
        let e = ensure_memory(usize::MAX, "num_vehicles").unwrap_err();
        assert!(
            matches!(
                e,
                CoreError::OutOfMemory {
                    available: Some(_),
                    ..
                }
            ),
            "{e}"
        );
    }
}
