//! The one error type of the core. Every user-reachable failure is a value of
//! [`CoreError`]; nothing in the core panics on user input.

use std::path::{Path, PathBuf};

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
    /// The work was asked to stop ([`crate::cancel::Cancel`]) before it finished;
    /// nothing it would have changed was changed.
    #[error("cancelled before the work finished")]
    Cancelled,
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
    if b >= usize::MAX as u64 {
        "more than can be addressed".to_string()
    } else if x >= 1024.0 * MIB {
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

/// What the process's memory cgroups (a container's, a job's or a systemd
/// unit's limit) leave: the least of each limit less its group's working set
/// (usage less the inactive file cache, which the kernel reclaims first), for
/// cgroup v2 (the group and its parents) and v1 (the hierarchical limit).
/// None without a numeric limit.
fn cgroup_available_bytes() -> Option<u64> {
    let groups = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let mut least: Option<u64> = None;
    for line in groups.lines() {
        let mut fields = line.splitn(3, ':');
        let (Some(_), Some(controllers), Some(path)) =
            (fields.next(), fields.next(), fields.next())
        else {
            continue;
        };
        let left = if controllers.is_empty() {
            let unified = Path::new("/sys/fs/cgroup/unified");
            let mount = if unified.is_dir() {
                unified
            } else {
                Path::new("/sys/fs/cgroup")
            };
            cgroup_v2_available(mount, path)
        } else if controllers.split(',').any(|c| c == "memory") {
            cgroup_v1_available(Path::new("/sys/fs/cgroup/memory"), path)
        } else {
            None
        };
        least = match (least, left) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
    }
    least
}

fn read_number(p: &Path) -> Option<u64> {
    std::fs::read_to_string(p).ok()?.trim().parse().ok()
}

/// The value of `key` in a cgroup's `memory.stat`.
fn read_stat(dir: &Path, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(dir.join("memory.stat")).ok()?;
    text.lines().find_map(|l| {
        let (k, v) = l.split_once(' ')?;
        if k == key {
            v.trim().parse().ok()
        } else {
            None
        }
    })
}

/// The directory of the group at `path` under `mount`, or the mount itself
/// where the path is not visible (a container sees its own group as the root).
fn group_dir(mount: &Path, path: &str) -> PathBuf {
    let dir = mount.join(path.trim_start_matches('/'));
    if dir.is_dir() {
        dir
    } else {
        mount.to_path_buf()
    }
}

/// cgroup v2 under `mount`: the group at `path` and its parents.
fn cgroup_v2_available(mount: &Path, path: &str) -> Option<u64> {
    let mut least: Option<u64> = None;
    let mut dir = group_dir(mount, path);
    loop {
        if let (Some(limit), Some(usage)) = (
            read_number(&dir.join("memory.max")),
            read_number(&dir.join("memory.current")),
        ) {
            let working = usage.saturating_sub(read_stat(&dir, "inactive_file").unwrap_or(0));
            let left = limit.saturating_sub(working);
            least = Some(least.map_or(left, |l| l.min(left)));
        }
        if dir.as_path() == mount || !dir.pop() {
            return least;
        }
    }
}

/// cgroup v1's memory hierarchy under `mount`: the group at `path` (its
/// `hierarchical_memory_limit` includes its parents' limits).
fn cgroup_v1_available(mount: &Path, path: &str) -> Option<u64> {
    let dir = group_dir(mount, path);
    let limit = read_stat(&dir, "hierarchical_memory_limit")
        .or_else(|| read_number(&dir.join("memory.limit_in_bytes")))?;
    let usage = read_number(&dir.join("memory.usage_in_bytes"))?;
    let working = usage.saturating_sub(read_stat(&dir, "total_inactive_file").unwrap_or(0));
    Some(limit.saturating_sub(working))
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
        // (Less a margin: the rest of the process needs memory too.)
        Some(a) if bytes as u64 > a.saturating_sub(MEMORY_CHECK_FROM_BYTES as u64) => {
            Err(CoreError::OutOfMemory {
                field: field.to_string(),
                bytes,
                available: Some(a),
            })
        }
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
        // (A margin of 64 MiB stays for the rest of the process.)
        assert!(check_fits((2 << 30) - (64 << 20), Some(2 << 30), "samples").is_ok());
        assert!(check_fits((2 << 30) - (64 << 20) + 1, Some(2 << 30), "samples").is_err());
        assert!(check_fits(usize::MAX, None, "samples").is_ok());
        // Small requests never read the system's figure.
        assert!(ensure_memory(MEMORY_CHECK_FROM_BYTES - 1, "samples").is_ok());
    }

    /// A scratch cgroup tree: `files` as (relative path, contents).
    fn tree(name: &str, files: &[(&str, &str)]) -> PathBuf {
        let root =
            std::env::temp_dir().join(format!("flapmav-cgroup-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        for (rel, text) in files {
            let p = root.join(rel);
            std::fs::create_dir_all(p.parent().expect("parent")).expect("dir");
            std::fs::write(p, text).expect("write");
        }
        root
    }

    #[test]
    fn cgroup_limits_are_read_for_the_group_and_its_parents() {
        // v2: the job's own limit is "max"; its parent's 8 GiB, of which 5 GiB are
        // used, 1 GiB of it inactive file cache: 4 GiB left.
        let v2 = tree(
            "v2",
            &[
                ("slice/memory.max", "8589934592\n"),
                ("slice/memory.current", "5368709120\n"),
                (
                    "slice/memory.stat",
                    "active_file 7\ninactive_file 1073741824\n",
                ),
                ("slice/job/memory.max", "max\n"),
                ("slice/job/memory.current", "1048576\n"),
            ],
        );
        assert_eq!(cgroup_v2_available(&v2, "/slice/job"), Some(4 << 30));
        // A path the mount does not show (a container's namespace) reads the root.
        assert_eq!(cgroup_v2_available(&v2, "/elsewhere"), None);
        // v1: the hierarchical limit, usage less inactive file cache.
        let v1 = tree(
            "v1",
            &[
                (
                    "a/b/memory.stat",
                    "hierarchical_memory_limit 3221225472\ntotal_inactive_file 1073741824\n",
                ),
                ("a/b/memory.limit_in_bytes", "9223372036854771712\n"),
                ("a/b/memory.usage_in_bytes", "2147483648\n"),
            ],
        );
        assert_eq!(cgroup_v1_available(&v1, "/a/b"), Some(2 << 30));
        assert_eq!(cgroup_v1_available(&v1, "/a"), None);
        for root in [v2, v1] {
            let _ = std::fs::remove_dir_all(root);
        }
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
