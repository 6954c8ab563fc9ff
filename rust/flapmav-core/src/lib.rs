//! # flapmav-core
//!
//! A pure-Rust simulator of the insect-scale flapping-wing micro air vehicle of
//! Vernekar (2012, Ohio State MS thesis): two independently driven triangular
//! wings with a split-cycle wingbeat (different up/down-stroke amplitudes, a
//! continuity patch, a phase-rate input per wing), instantaneous blade-element
//! aerodynamics, and 6-DOF rigid-body flight.
//!
//! Frames, units and every deviation from the thesis text are documented in
//! `docs/model.md`. All quantities are SI; equation numbers refer to the thesis.
//!
//! Modules, bottom-up:
//! - [`params`]: vehicle parameters and derived constants (Eq. 2.2, 2.3, 5.8);
//! - [`wingbeat`]: the split-cycle forcing μ(λ) (Eq. 2.15–2.37);
//! - [`aero`]: instantaneous wing loads (Eq. 2.1–2.14);
//! - [`dynamics`]: the flight equations (Eq. 5.1–5.3);
//! - [`quadrature`], [`averaging`]: cycle averages (Ch. 3);
//! - [`cdm`]: control derivatives, B_A, nonlinear and linear CDMs (Ch. 4–5);
//! - [`normal_form`]: output selection and normal form (Sec. 6.1–6.2);
//! - [`limit_cycle`]: the periodic hover orbit;
//! - [`riccati`], [`control`]: the LQI controller of Sec. 6.3; [`mission`]: closed-loop flights (Ch. 7);
//! - [`env`](mod@env): the RL task (actions, LQI base, observation, reward, termination);
//! - [`impulse`]: the impulse-split RK4 step (the default integrator);
//! - [`real`]: the number type that runs that step on one vehicle or on several in SIMD lockstep;
//! - [`sim`]: segment-aligned time stepping of one vehicle; [`lockstep`]: several in SIMD
//!   lanes; [`batch`]: many in parallel.

pub mod aero;
pub mod averaging;
pub mod batch;
pub mod cancel;
pub mod cdm;
pub mod control;
pub mod dynamics;
pub mod env;
pub mod error;
pub mod frame;
pub mod impulse;
pub mod limit_cycle;
pub mod lockstep;
pub mod mission;
pub mod normal_form;
pub mod params;
pub mod quadrature;
pub mod real;
pub mod riccati;
pub mod sim;
pub mod trig;
pub mod wingbeat;
pub mod workers;

pub use batch::Batch;
pub use dynamics::State;
pub use error::{CoreError, CoreResult};
pub use params::VehicleParams;
pub use sim::{Divergence, Fidelity, Integrator, SimConfig, Until, Vehicle};
pub use wingbeat::{Stroke, StrokeRule, Wing, WingInputs};
