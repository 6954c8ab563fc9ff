//! A request, from another thread, that long work stop early.
//!
//! Long calls (missions of up to 1e4 s, a controller bank integrating long
//! gaps) check it between units of work (a wingbeat, a controller) and return
//! [`CoreError::Cancelled`]. The Python binding sets it on Ctrl-C, so a call
//! stops within one unit instead of running to its end. Units are
//! independent, so checking changes no result.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::{CoreError, CoreResult};

/// Set once to ask the work that checks it to stop.
#[derive(Debug, Default)]
pub struct Cancel(AtomicBool);

impl Cancel {
    /// A flag that is not set.
    pub const fn new() -> Self {
        Self(AtomicBool::new(false))
    }

    /// Ask the work to stop.
    pub fn set(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether stopping was asked for.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// `Err(Cancelled)` once stopping was asked for.
    pub fn check(&self) -> CoreResult<()> {
        match self.is_set() {
            true => Err(CoreError::Cancelled),
            false => Ok(()),
        }
    }
}

/// A flag nobody sets (for callers that never cancel).
pub static NEVER: Cancel = Cancel::new();

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_flag_cancels_and_a_fresh_one_does_not() {
        let c = Cancel::new();
        assert!(c.check().is_ok());
        c.set();
        assert!(matches!(c.check(), Err(CoreError::Cancelled)));
        assert!(NEVER.check().is_ok());
    }
}
