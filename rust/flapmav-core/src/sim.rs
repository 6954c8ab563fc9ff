//! Time integration of one vehicle: segment-aligned fixed-step RK4.
//!
//! Each wing runs its own chain of cycles at phase rate ω0 (1 + u). The
//! integrator stops at every segment boundary of either wing (where μ̇ jumps),
//! splits each interval between boundaries into equal RK4 steps no longer than
//! one `steps_per_beat`-th of the faster wing's period, and evaluates each
//! wing's loads with the formulas of the segment the interval lies in, so
//! one-sided limits are used at the ends. A wing takes the latest inputs set
//! for it at the start of each of its cycles (λ = 0) and holds them for the
//! whole cycle.

use std::f64::consts::TAU;

use crate::aero::{AeroCoeffs, Loads, stroke_sign, wing_loads_at, wing_loads_dir};
use crate::averaging::cycle_average_closed_form;
use crate::dynamics::{
    RigidBody, State, attitude_sin_cos, state_derivative, state_derivative_with,
};
use crate::error::{CoreError, CoreResult};
use crate::frame;
use crate::impulse::{
    Impulses, RULE3, SplitStep, impulse_state, near_attitude, split_rate_end, split_rk4_step,
};
use crate::params::VehicleParams;
use crate::real::{Real, SMALL_EACH_MAX, build, sin_cos_small_each};
use crate::trig::{rotate, sin_cos_near};
use crate::wingbeat::{CycleShape, PatchTrig, StrokeRule, Wing, WingInputs};

/// Which load model drives the flight equations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Fidelity {
    /// Instantaneous blade-element loads (the truth model, Ch. 2 / Sec. 5.1).
    #[default]
    BladeElement,
    /// Closed-form cycle-averaged loads of each wing's current cycle (the
    /// nonlinear control design model, Eq. 5.3); patches are ignored (ε = 0 forms).
    Averaged,
}

/// Time-stepping scheme (both segment-aligned, fixed step).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Integrator {
    /// RK4 on the state minus the exactly integrated load impulse
    /// ([`crate::impulse`]): each wing's loads at 3 Gauss nodes (6 wing-load
    /// evaluations) and 4 load-free right-hand sides per step. Default, with [`IMPULSE_STEPS_PER_BEAT`] steps.
    #[default]
    ImpulseRk4,
    /// Classic RK4 on the full flight equations (loads at the stage times):
    /// 2 load evaluations and 4 right-hand sides per step; needs
    /// [`RK4_STEPS_PER_BEAT`] steps for the same accuracy.
    Rk4,
    /// Translation and angular momentum integrated in the step-start body
    /// frame ([`crate::frame`]): 5 load nodes per step, ≤ 1e-6 off the symmetry
    /// plane too at [`FRAME_STEPS_PER_BEAT`] steps; one vehicle at a time.
    FrameSplit,
}

/// Longest flight an episode, a mission or one batch call may ask for (s): 1e4 s
/// is 2.4 M wingbeats, far beyond any task, and keeps step counts and times exact.
pub const MAX_FLIGHT_S: f64 = 1.0e4;

/// Default steps per wingbeat of [`Integrator::ImpulseRk4`].
pub const IMPULSE_STEPS_PER_BEAT: u32 = 20;
/// Steps per wingbeat at which [`Integrator::Rk4`] meets the same 1e-6 accuracy.
pub const RK4_STEPS_PER_BEAT: u32 = 80;
/// Steps per wingbeat at which [`Integrator::FrameSplit`] meets it (planar and 3-D).
pub const FRAME_STEPS_PER_BEAT: u32 = 6;

/// Integrator and model options shared by every vehicle of a batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Minimum steps per wingbeat (of the faster wing). Default
    /// [`IMPULSE_STEPS_PER_BEAT`], which keeps the relative position error after
    /// 0.25 s of hover below 1e-6 (see tests).
    pub steps_per_beat: u32,
    /// Time-stepping scheme.
    pub integrator: Integrator,
    /// How the stroke form is chosen in each segment.
    pub stroke_rule: StrokeRule,
    /// Load model.
    pub fidelity: Fidelity,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            steps_per_beat: IMPULSE_STEPS_PER_BEAT,
            integrator: Integrator::ImpulseRk4,
            stroke_rule: StrokeRule::Physical,
            fidelity: Fidelity::BladeElement,
        }
    }
}

impl SimConfig {
    /// Check the options.
    pub fn validate(&self) -> CoreResult<()> {
        if !(4..=65_536).contains(&self.steps_per_beat) {
            return Err(CoreError::config(
                "steps_per_beat",
                format!(
                    "must be an integer in [4, 65536], got {}",
                    self.steps_per_beat
                ),
            ));
        }
        Ok(())
    }
}

/// Why a vehicle stopped being integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Divergence {
    /// A state component became NaN or infinite.
    NonFinite,
    /// A state component grew beyond ±[`STATE_MAX`] (a runaway that would
    /// overflow next).
    Runaway,
    /// The pitch reached the Euler-angle singularity of Eq. 5.3: |cos θ| < 1e-6
    /// at an interval end, or cos θ changed sign inside an interval while φ or ψ
    /// turned by more than [`CROSSING_TURN_MAX_RAD`] (docs/model.md, "Frames").
    GimbalLock,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct WingState {
    /// Phase λ in [0, 2π) of the current cycle (rad).
    phase_rad: f64,
    /// Inputs of the current cycle.
    active: WingInputs,
    /// Latest inputs set; taken at the next cycle start.
    pending: WingInputs,
    shape: CycleShape,
    /// Cycle-averaged loads of the current cycle (averaged fidelity).
    averaged: Loads,
    /// Completed cycles since construction or the last reset.
    cycles: u64,
    /// Phase rate ω0 (1 + u) of the current cycle (rad/s), its inverse (s/rad)
    /// and the cycle period 2π/ω (s): set with the inputs or the carrier, so
    /// planning an interval divides nothing.
    omega_rad_s: f64,
    inv_omega_s: f64,
    period_s: f64,
    stats: CycleStats,
    /// (sin, cos)(λ − shift) at `phase_rad` in segment `seg`, carried by the
    /// impulse split's rotors from the last interval (so a wing inside its
    /// segment needs no library sine/cosine at the next interval start).
    carried: Option<(f64, usize, (f64, f64))>,
}

/// Per-wing cycle bookkeeping for beat-mean measurements.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct CycleStats {
    /// ∫ state dt since the current cycle started, and its duration.
    running_integral: State,
    running_duration_s: f64,
    /// The same over the last completed cycle.
    last_integral: State,
    last_duration_s: f64,
    /// State at the start of the current cycle and of the last completed one.
    start_state: State,
    last_start_state: State,
}

/// Largest |u| an input may have. The forcing needs |u| < 1 (the phase rate
/// ω0 (1 + u) must stay positive); near u = −1 one right-wing cycle takes
/// 1/(1 + u) beats of work (at u = −1 + 1e-16 a call never returns), so the
/// slowest allowed wing beats at 1/1000 of the carrier.
pub const PHASE_RATE_MAX: f64 = 0.999;

/// Validate one vehicle's six inputs [uRW, uLW, aRW1, aLW1, aRW2, aLW2].
pub fn validate_inputs(vehicle: usize, inputs: &[f64; 6]) -> CoreResult<()> {
    const NAMES: [&str; 6] = ["uRW", "uLW", "aRW1", "aLW1", "aRW2", "aLW2"];
    for (k, (&v, name)) in inputs.iter().zip(NAMES).enumerate() {
        let (ok, allowed) = if k < 2 {
            (
                (-PHASE_RATE_MAX..=PHASE_RATE_MAX).contains(&v),
                "[-0.999, 0.999] (|u| <= 0.999)",
            )
        } else {
            ((0.0..=1.0).contains(&v), "[0, 1] rad")
        };
        if !ok || !v.is_finite() {
            return Err(CoreError::InvalidInput {
                field: name.to_string(),
                vehicle,
                value: v,
                allowed,
            });
        }
    }
    Ok(())
}

/// Split an input vector into the right and left wings' triples.
pub fn wing_inputs(inputs: &[f64; 6]) -> [WingInputs; 2] {
    [
        WingInputs {
            a1: inputs[2],
            a2: inputs[4],
            u: inputs[0],
        },
        WingInputs {
            a1: inputs[3],
            a2: inputs[5],
            u: inputs[1],
        },
    ]
}

/// Join two wing triples into [uRW, uLW, aRW1, aLW1, aRW2, aLW2].
pub fn input_vector(w: &[WingInputs; 2]) -> [f64; 6] {
    [w[0].u, w[1].u, w[0].a1, w[1].a1, w[0].a2, w[1].a2]
}

/// When an advance stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Until {
    /// After the right wing has completed this many more cycles.
    RightCycles(u64),
    /// At this absolute time (s).
    Time(f64),
    /// As soon as either wing completes a cycle.
    NextCycleStart,
}

impl WingState {
    /// Cache the phase rate dλ/dt = ω0 (1 + u) of the active inputs (Eq. 2.18, 2.25),
    /// its inverse and the period.
    fn set_rate(&mut self, carrier_rad_s: f64) {
        self.omega_rad_s = carrier_rad_s * (1.0 + self.active.u);
        self.inv_omega_s = 1.0 / self.omega_rad_s;
        self.period_s = TAU * self.inv_omega_s;
    }
}

/// One simulated vehicle: parameters, flight state, both wings' cycle state.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    params: VehicleParams,
    coeffs: AeroCoeffs,
    body: RigidBody,
    /// The patch width's trigonometry (derived from the parameters).
    patch: PatchTrig,
    state: State,
    /// (sin, cos) of the state's φ, θ, ψ: exact (library) when the state is set
    /// and at each cycle end of either wing, carried from step to step by angle
    /// addition in between (saves three library calls per interval).
    attitude_sc: [(f64, f64); 3],
    time_s: f64,
    carrier_rad_s: f64,
    wings: [WingState; 2],
    divergence: Option<Divergence>,
    /// Which wings completed a cycle in the last advance.
    last_wrapped: [bool; 2],
}

impl Vehicle {
    /// A vehicle at `state`, time 0, both wings at λ = 0 with trim inputs, carrier ω* of `params`.
    pub fn new(params: VehicleParams, state: State) -> CoreResult<Self> {
        params.validate()?;
        let mut v = Self {
            coeffs: AeroCoeffs::new(&params),
            body: RigidBody::new(&params),
            patch: PatchTrig::new(params.patch_width_rad),
            carrier_rad_s: params.omega_star_rad_s(),
            params,
            state,
            attitude_sc: attitude_sin_cos(&state),
            time_s: 0.0,
            wings: [Self::fresh_wing(&params); 2],
            divergence: None,
            last_wrapped: [false; 2],
        };
        v.refresh_rates();
        v.reset(state)?;
        Ok(v)
    }

    fn fresh_wing(p: &VehicleParams) -> WingState {
        let t = WingInputs::TRIM;
        WingState {
            phase_rad: 0.0,
            active: t,
            pending: t,
            shape: CycleShape::new(t.a1, t.a2, p.patch_width_rad),
            averaged: [0.0; 6],
            cycles: 0,
            omega_rad_s: 0.0,
            inv_omega_s: 0.0,
            period_s: 0.0,
            stats: CycleStats::default(),
            carried: None,
        }
    }

    /// Refresh the wings' cached phase rates from the carrier and active inputs,
    /// and the closed-form averages of a cycle under way (Eq. 3.24–3.47), so that
    /// the averaged fidelity, like the blade-element loads, flies the new carrier
    /// or coefficients from the change on. (A wing at λ = 0 re-latches anyway;
    /// the averages are read only at averaged fidelity, so blade-element flights
    /// only pay this off the hot path.)
    fn refresh_rates(&mut self) {
        for (w, ws) in self.wings.iter_mut().enumerate() {
            ws.set_rate(self.carrier_rad_s);
            if ws.phase_rad != 0.0 {
                ws.averaged = cycle_average_closed_form(
                    &self.coeffs,
                    Wing::BOTH[w],
                    ws.active,
                    self.carrier_rad_s,
                );
            }
        }
    }

    /// Put the vehicle at `state`, time 0, both wings at λ = 0; keeps inputs and carrier.
    pub fn reset(&mut self, state: State) -> CoreResult<()> {
        check_state(0, &state)?;
        self.state = state;
        self.attitude_sc = attitude_sin_cos(&state);
        self.time_s = 0.0;
        for w in &mut self.wings {
            w.phase_rad = 0.0;
            w.cycles = 0;
            w.carried = None;
            w.stats = CycleStats {
                start_state: state,
                last_start_state: state,
                ..CycleStats::default()
            };
        }
        self.divergence = None;
        self.last_wrapped = [false; 2];
        Ok(())
    }

    /// Replace the parameters (rebuilds the derived constants).
    pub fn set_params(&mut self, params: VehicleParams) -> CoreResult<()> {
        params.validate()?;
        self.params = params;
        self.coeffs = AeroCoeffs::new(&params);
        self.body = RigidBody::new(&params);
        self.patch = PatchTrig::new(params.patch_width_rad);
        for w in &mut self.wings {
            w.shape = CycleShape::with_trig(w.active.a1, w.active.a2, &self.patch);
            w.carried = None; // (its shift belonged to the old shape)
        }
        self.refresh_rates(); // (the averages of a cycle under way use the new coefficients)
        Ok(())
    }

    /// Parameters of this vehicle.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }
    /// Current state.
    pub fn state(&self) -> &State {
        &self.state
    }
    /// Current time (s).
    pub fn time_s(&self) -> f64 {
        self.time_s
    }
    /// Carrier frequency ω0 (rad/s).
    pub fn carrier_rad_s(&self) -> f64 {
        self.carrier_rad_s
    }
    /// Each wing's phase λ (rad), [right, left].
    pub fn wing_phases_rad(&self) -> [f64; 2] {
        [self.wings[0].phase_rad, self.wings[1].phase_rad]
    }
    /// Completed cycles of [right, left] wing since the last reset.
    pub fn wing_cycles(&self) -> [u64; 2] {
        [self.wings[0].cycles, self.wings[1].cycles]
    }
    /// The latest inputs set (taken by each wing at its next cycle start).
    pub fn pending_inputs(&self) -> [f64; 6] {
        input_vector(&[self.wings[0].pending, self.wings[1].pending])
    }
    /// Inputs of each wing's current cycle.
    pub fn active_inputs(&self) -> [f64; 6] {
        input_vector(&[self.wings[0].active, self.wings[1].active])
    }
    /// Why the vehicle stopped, if it diverged.
    pub fn divergence(&self) -> Option<Divergence> {
        self.divergence
    }
    /// Mean of the state over the last completed cycle of `wing` (exact for the
    /// RK4 solution: the integral is integrated as extra ODE components).
    /// `None` before that wing's first completed cycle, and for a cycle that ended in
    /// a diverged interval.
    pub fn last_cycle_mean(&self, wing: Wing) -> Option<State> {
        let st = &self.wings[wing.index()].stats;
        // A cycle that ended in a diverged interval may hold NaN: no mean then.
        (st.last_duration_s > 0.0)
            .then(|| st.last_integral.map(|v| v / st.last_duration_s))
            .filter(|m| m.iter().all(|v| v.is_finite()))
    }

    /// State at the start of the last completed cycle of `wing` (the current
    /// state if none has completed yet).
    pub fn last_cycle_start_state(&self, wing: Wing) -> State {
        self.wings[wing.index()].stats.last_start_state
    }

    /// Which wings completed a cycle during the last call to [`Vehicle::advance`].
    pub fn last_wrapped(&self) -> [bool; 2] {
        self.last_wrapped
    }

    /// Set the inputs for the wings' next cycles (validated).
    pub fn set_inputs(&mut self, inputs: &[f64; 6]) -> CoreResult<()> {
        validate_inputs(0, inputs)?;
        self.set_validated_inputs(inputs);
        Ok(())
    }

    /// [`Vehicle::set_inputs`] for inputs [`validate_inputs`] has accepted.
    pub(crate) fn set_validated_inputs(&mut self, inputs: &[f64; 6]) {
        let [r, l] = wing_inputs(inputs);
        self.wings[0].pending = r;
        self.wings[1].pending = l;
    }

    /// Set the carrier frequency ω0 (rad/s).
    pub fn set_carrier(&mut self, carrier_rad_s: f64) -> CoreResult<()> {
        check_carrier(0, carrier_rad_s)?;
        self.carrier_rad_s = carrier_rad_s;
        self.refresh_rates();
        Ok(())
    }

    /// An upper bound (s) on the time the right wing takes to complete `k` more
    /// cycles: the rest of its current cycle and `k` cycles at the slower of its
    /// active and pending phase rates.
    pub fn right_cycles_time_bound_s(&self, k: u64) -> f64 {
        let ws = &self.wings[0];
        let pending_s = TAU / (self.carrier_rad_s * (1.0 + ws.pending.u));
        ws.period_s.max(pending_s) * (k as f64 + 1.0)
    }

    /// Overwrite the flight state (time and wing phases unchanged).
    pub fn set_state(&mut self, state: State) -> CoreResult<()> {
        check_state(0, &state)?;
        self.state = state;
        self.attitude_sc = attitude_sin_cos(&state);
        self.divergence = None;
        Ok(())
    }

    /// Start wing `w`'s cycle: take the pending a1(k), a2(k), u and hold them for the
    /// cycle (Sec. 2.3), with phase rate ω0 (1 + u) (Eq. 2.18, 2.25–2.26) and the cycle's
    /// shape and Δa(k) (Eq. 2.33–2.35); at averaged fidelity also its closed-form
    /// averages (Eq. 3.24–3.47).
    fn latch(&mut self, w: usize, cfg: &SimConfig) {
        let ws = &mut self.wings[w];
        ws.active = ws.pending;
        ws.set_rate(self.carrier_rad_s);
        ws.shape = CycleShape::with_trig(ws.active.a1, ws.active.a2, &self.patch);
        if cfg.fidelity == Fidelity::Averaged {
            let wing = Wing::BOTH[w];
            ws.averaged =
                cycle_average_closed_form(&self.coeffs, wing, ws.active, self.carrier_rad_s);
        }
    }

    /// Integrate until `until`; returns the (time, state) samples taken at
    /// `samples_per_beat` equally spaced right-wing phases if asked.
    pub fn advance(
        &mut self,
        cfg: &SimConfig,
        until: Until,
        samples_per_beat: Option<u32>,
    ) -> Vec<(f64, State)> {
        let mut record = Vec::new();
        self.advance_into(cfg, until, samples_per_beat, &mut record);
        record
    }

    /// [`Vehicle::advance`], appending the samples to `record` (whose capacity
    /// the caller may have reserved).
    pub fn advance_into(
        &mut self,
        cfg: &SimConfig,
        until: Until,
        samples_per_beat: Option<u32>,
        record: &mut Vec<(f64, State)>,
    ) {
        let start = self.begin_advance();
        let sample_dphi = samples_per_beat.map(|s| TAU / f64::from(s.max(1)));
        while let Some(iv) = self.plan_interval(cfg, until, start) {
            let sample_taus = match sample_dphi {
                Some(d) => self.sample_offsets(&iv, d),
                None => Vec::new(),
            };
            let t_start = self.time_s;
            let end = self.integrate_interval(cfg, &iv, &sample_taus);
            if self.finish_interval(&iv, end.x, end.sc, &end.integral, end.wing_sc, until) {
                record.extend(end.samples.into_iter().map(|(tau, x)| (t_start + tau, x)));
            }
        }
    }

    /// Mass properties (derived from the parameters).
    pub(crate) fn body(&self) -> &RigidBody {
        &self.body
    }

    /// (sin, cos) of the state's Euler angles (carried; see the field).
    pub(crate) fn attitude_sc(&self) -> [(f64, f64); 3] {
        self.attitude_sc
    }

    /// Load-formula constants (derived from the parameters).
    pub(crate) fn coeffs(&self) -> &AeroCoeffs {
        &self.coeffs
    }

    /// Both wings' load nodes in interval `iv`, at `offsets_s[i] + j·stride_s` (s).
    #[inline(always)]
    pub(crate) fn wing_nodes<const K: usize>(
        &self,
        cfg: &SimConfig,
        iv: &Interval,
        offsets_s: [f64; K],
        stride_s: f64,
    ) -> [WingNodes<f64, K>; 2] {
        const { assert!(2 * (K + 1) <= SMALL_EACH_MAX) };
        // The stride and the node offsets are short angles: their sin/cos by the
        // series, both wings' at once in SIMD lanes (each lane is the scalar
        // function's exact arithmetic).
        let per_wing = K + 1;
        let mut angles = [0.0; SMALL_EACH_MAX];
        for w in 0..2 {
            let a = &mut angles[w * per_wing..(w + 1) * per_wing];
            a[0] = stride_s * iv.omega[w];
            for (ai, o) in a[1..].iter_mut().zip(offsets_s) {
                *ai = iv.omega[w] * o;
            }
        }
        let sc = sin_cos_small_each(&angles, 2 * per_wing);
        // (An array literal: `std::array::from_fn`'s closure was not inlined.)
        [
            WingNodes::new(self, cfg, iv, 0, &sc[..per_wing]),
            WingNodes::new(self, cfg, iv, 1, &sc[per_wing..2 * per_wing]),
        ]
    }

    /// Whether wing `w` starts its segment in `iv` (otherwise it goes on in the
    /// segment of the last interval, with the same segment values).
    #[inline(always)]
    pub(crate) fn wing_starts_segment(&self, w: usize, iv: &Interval) -> bool {
        let ws = &self.wings[w];
        ws.phase_rad == ws.shape.bounds[iv.seg[w]]
    }

    /// Start an advance: clears the wrap flags; returns the right wing's cycle count.
    pub(crate) fn begin_advance(&mut self) -> u64 {
        self.last_wrapped = [false; 2];
        self.wings[0].cycles
    }

    /// The next interval to integrate (latching new cycles' inputs), or `None`
    /// if `until` is reached (counted from `start_cycles`) or the vehicle diverged.
    #[inline(always)]
    pub(crate) fn plan_interval(
        &mut self,
        cfg: &SimConfig,
        until: Until,
        start_cycles: u64,
    ) -> Option<Interval> {
        if self.divergence.is_some() {
            return None;
        }
        match until {
            Until::RightCycles(k) if self.wings[0].cycles - start_cycles >= k => return None,
            Until::Time(t_end) if self.time_s >= t_end => return None,
            Until::NextCycleStart if self.last_wrapped.iter().any(|&w| w) => return None,
            _ => {}
        }
        for w in 0..2 {
            if self.wings[w].phase_rad == 0.0 {
                self.latch(w, cfg);
            }
        }
        // Next stop of each wing: its next segment boundary.
        let mut seg = [0usize; 2];
        let mut next = [0.0f64; 2];
        let mut dt_w = [0.0f64; 2];
        let mut omega = [0.0f64; 2];
        let mut period_s = [0.0f64; 2];
        for w in 0..2 {
            let ws = &self.wings[w];
            omega[w] = ws.omega_rad_s;
            period_s[w] = ws.period_s;
            seg[w] = ws.shape.segment_of(ws.phase_rad);
            next[w] = ws.shape.bounds[seg[w] + 1];
            dt_w[w] = (next[w] - ws.phase_rad) * ws.inv_omega_s;
        }
        let mut dt = dt_w[0].min(dt_w[1]);
        // Each wing's phase lies strictly before its next boundary, so every
        // interval advances time; if a bug broke that, fail loudly (a panic
        // becomes `SimulationError` in Python) instead of looping forever.
        assert!(
            dt > 0.0,
            "interval planning made no progress: phases {:?}, segments {seg:?}, next boundaries {next:?}",
            self.wings.map(|w| w.phase_rad)
        );
        let mut hits_end = false;
        if let Until::Time(t_end) = until {
            if t_end - self.time_s <= dt {
                dt = t_end - self.time_s;
                hits_end = true;
            }
        }
        // Steps of at most one `steps_per_beat`-th of the faster wing's period.
        let steps_per_s = f64::from(cfg.steps_per_beat) * omega[0].max(omega[1]) * (1.0 / TAU);
        let n = ceil_at_least_one(dt.mul_add(steps_per_s, -1e-9));
        Some(Interval {
            seg,
            omega,
            period_s,
            next,
            dt_w,
            dt,
            hits_end,
            n,
            frame_split: cfg.integrator == Integrator::FrameSplit,
        })
    }

    /// Offsets in (0, dt] of the right wing's sample phases j·`dphi` inside `iv`.
    fn sample_offsets(&self, iv: &Interval, dphi: f64) -> Vec<f64> {
        let mut taus = Vec::new();
        let phase0 = self.wings[0].phase_rad;
        let omega = iv.omega[0];
        let mut j = (phase0 / dphi).floor() + 1.0;
        // The same tolerance as `finish_interval`'s snap of a wing to its stop: a
        // sample that close past the end is taken here, or the snap would skip it.
        let past_end = 1e-12 * iv.period_s[0];
        loop {
            let tau = (j * dphi - phase0) / omega;
            if tau - iv.dt > past_end {
                break;
            }
            // A sample on the interval start was taken as the previous interval's end.
            if tau > 1e-12 * TAU / omega {
                taus.push(tau.min(iv.dt));
            }
            j += 1.0;
        }
        taus
    }

    /// Take the interval's end state `x_end` and state integral: cycle
    /// bookkeeping, phases, time, divergence check (a diverged vehicle keeps its
    /// flight state from before the interval; time, phases and cycle statistics
    /// advance as for any interval). Returns false if it diverged.
    #[inline(always)]
    pub(crate) fn finish_interval(
        &mut self,
        iv: &Interval,
        x_end: State,
        sc_end: [(f64, f64); 3],
        integral: &State,
        wing_sc: Option<[(f64, f64); 2]>,
        until: Until,
    ) -> bool {
        // A diverged vehicle keeps its state from before the interval, so the
        // test comes first (no copy of the old state to restore).
        // The frame split integrates the rotation itself and reads the angles back
        // on the continuing branch; the others integrate the Euler angles (Eq. 5.3),
        // which a crossing of the singularity can leave meaningless.
        let cos_start = if iv.frame_split {
            sc_end[1].1
        } else {
            self.attitude_sc[1].1
        };
        let why = diverged(&x_end, &self.state, cos_start, sc_end[1].1);
        if why.is_none() {
            self.state = x_end;
            self.attitude_sc = sc_end;
        }
        let dt = iv.dt;
        // (A diverged interval's integral may hold NaN: `last_cycle_mean` reports
        // no mean then. Tested here, the hot loop ran 3-5 % slower.)
        for ws in &mut self.wings {
            for (r, i) in ws.stats.running_integral.iter_mut().zip(integral) {
                *r += i;
            }
            ws.stats.running_duration_s += dt;
        }
        // Advance phases; snap a wing that reached its stop to the exact value.
        for w in 0..2 {
            let ws = &mut self.wings[w];
            if iv.dt_w[w] - dt <= 1e-12 * iv.period_s[w] {
                if iv.next[w] >= TAU {
                    ws.phase_rad = 0.0;
                    ws.cycles += 1;
                    self.last_wrapped[w] = true;
                    let st = &mut ws.stats;
                    st.last_integral = st.running_integral;
                    st.last_duration_s = st.running_duration_s;
                    st.running_integral = [0.0; 12];
                    st.running_duration_s = 0.0;
                    st.last_start_state = st.start_state;
                    st.start_state = x_end;
                    // Bound the carried trigonometry's round-off drift (a few
                    // ulp per cycle, as a random walk) to 8 right-wing cycles.
                    if w == 0 && ws.cycles % 8 == 0 && why.is_none() {
                        self.attitude_sc = attitude_sin_cos(&self.state);
                    }
                } else {
                    ws.phase_rad = iv.next[w];
                }
                ws.carried = None;
            } else {
                ws.phase_rad += iv.omega[w] * dt;
                ws.carried = wing_sc.map(|sc| (ws.phase_rad, iv.seg[w], sc[w]));
            }
        }
        self.time_s = match until {
            Until::Time(t_end) if iv.hits_end => t_end,
            _ => self.time_s + dt,
        };
        if let Some(reason) = why {
            self.divergence = Some(reason);
            return false;
        }
        true
    }

    /// The interval's `n` steps (no wing crosses a segment boundary inside it).
    /// Returns the end state, ∫ state dt over the interval (exact for the
    /// discrete solution) and the states at the offsets `sample_taus`
    /// (ascending, in (0, dt]) by interpolation inside each step, so sampling
    /// never changes the trajectory.
    ///
    /// Compiled twice: for the build's baseline target and, on x86-64, with
    /// AVX2 + FMA (the 12-component state updates run 4 f64 wide instead of 2,
    /// and `mul_add` is one instruction instead of a library call), chosen at
    /// run time. Both give the same bits (see [`crate::real`]). (AVX-512 made
    /// the one-vehicle path slower: the 120-s mission 0.185 s against 0.14 s.)
    fn integrate_interval(
        &self,
        cfg: &SimConfig,
        iv: &Interval,
        sample_taus: &[f64],
    ) -> IntervalEnd {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: `integrate_interval_avx2` enables only AVX2 and FMA (and
            // the AVX they imply), which the CPU was just found to have.
            #[allow(unsafe_code)]
            return unsafe { self.integrate_interval_avx2(cfg, iv, sample_taus) };
        }
        self.integrate_interval_any(cfg, iv, sample_taus)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn integrate_interval_avx2(
        &self,
        cfg: &SimConfig,
        iv: &Interval,
        sample_taus: &[f64],
    ) -> IntervalEnd {
        self.integrate_interval_any(cfg, iv, sample_taus)
    }

    #[inline(always)]
    fn integrate_interval_any(
        &self,
        cfg: &SimConfig,
        iv: &Interval,
        sample_taus: &[f64],
    ) -> IntervalEnd {
        match cfg.integrator {
            Integrator::Rk4 => self.integrate_interval_rk4(cfg, iv, sample_taus),
            Integrator::ImpulseRk4 => self.integrate_interval_split(cfg, iv, sample_taus),
            Integrator::FrameSplit => self.integrate_interval_frame(cfg, iv, sample_taus),
        }
    }

    /// [`Integrator::FrameSplit`] over one interval (see [`crate::frame`]).
    /// Samples: a step of the same scheme from the step start to the sample
    /// (its own Gauss nodes), so sampling never changes the trajectory.
    #[inline(always)]
    fn integrate_interval_frame(
        &self,
        cfg: &SimConfig,
        iv: &Interval,
        sample_taus: &[f64],
    ) -> IntervalEnd {
        let mut samples = Samples::new(sample_taus);
        let (dt, n, h) = (iv.dt, iv.n, iv.step_s());
        let rule = &frame::GAUSS5;
        // One collocation sweep where a short step turns the body by < 1e-3 rad
        // (patches and slivers at flight rates, about half the 120-s mission's
        // steps): it changes the trajectory by < 1e-12 relative.
        let w = &self.state[9..12];
        let turn = (w[0].abs() + w[1].abs() + w[2].abs()) * dt;
        let sweeps = if iv.is_short() && turn < 1e-3 {
            1
        } else {
            frame::SWEEPS
        };
        let mut node = NodeLoads::new(self, cfg, iv, rule.nodes.map(|c| c * h), h);
        let mut x = self.state;
        let mut integral = [0.0; 12];
        let mut sc = self.attitude_sc;
        for i in 0..n {
            let t0 = f64::from(i) * h;
            let acc = node.next(&self.coeffs).map(|l| self.body.accelerations(&l));
            let (x_old, sc_old) = (x, sc);
            let step = frame::frame_step(&self.body, &x, &sc, h, sweeps, &acc);
            (x, sc) = (step.x_end, step.sc_end);
            for (a, v) in integral.iter_mut().zip(&step.integral) {
                *a += v;
            }
            let t1 = if i + 1 == n { dt } else { t0 + h };
            if samples.due(t1) {
                samples.take(t1, &x, |tau| {
                    let hs = tau - t0;
                    let acc_s = rule.nodes.map(|c| {
                        self.body
                            .accelerations(&self.loads_at(cfg, iv, t0 + c * hs))
                    });
                    frame::frame_step(&self.body, &x_old, &sc_old, hs, sweeps, &acc_s).x_end
                });
            }
        }
        IntervalEnd {
            x,
            sc,
            integral,
            samples: samples.out,
            wing_sc: None,
        }
    }

    /// [`Integrator::ImpulseRk4`] over one interval (see [`crate::impulse`]).
    /// Samples: cubic Hermite on the smooth y = x − S, plus S(τ) from its own
    /// Gauss quadrature over [0, τ].
    #[inline(always)]
    fn integrate_interval_split(
        &self,
        cfg: &SimConfig,
        iv: &Interval,
        sample_taus: &[f64],
    ) -> IntervalEnd {
        let mut samples = Samples::new(sample_taus);
        let (dt, n, h) = (iv.dt, iv.n, iv.step_s());
        let mut node = NodeLoads::new(self, cfg, iv, RULE3.nodes.map(|c| c * h), h);
        let mut x = self.state;
        let mut integral = [0.0; 12];
        let mut sc = self.attitude_sc;
        for i in 0..n {
            let t0 = f64::from(i) * h;
            let loads = node.next(&self.coeffs);
            let x_old = x;
            let (step, imp) = split_step(&self.body, &loads, h, &mut x, &mut sc, &mut integral);
            let t1 = if i + 1 == n { dt } else { t0 + h };
            if samples.due(t1) {
                let s_end = impulse_state(&step.maps, &imp.z_end, &imp.w_end);
                let y_end: State = std::array::from_fn(|j| x[j] - s_end[j]);
                let f1 = split_rate_end(&self.body, &x, &sc, &step.maps, &imp);
                samples.take(t1, &x, |tau| {
                    let y = hermite(&x_old, &step.y_rate_start, &y_end, &f1, h, (tau - t0) / h);
                    let (z, w) = self.impulses_between(cfg, iv, t0, tau);
                    let s_tau = impulse_state(&step.maps, &z, &w);
                    std::array::from_fn(|j| y[j] + s_tau[j])
                });
            }
        }
        IntervalEnd {
            x,
            sc,
            integral,
            samples: samples.out,
            wing_sc: node.base_sin_cos(),
        }
    }

    /// Z and W of the loads from offset `t0` to `t1` of the current interval
    /// (for dense output), by 3-point Gauss on each of 4 equal pieces.
    fn impulses_between(
        &self,
        cfg: &SimConfig,
        iv: &Interval,
        t0: f64,
        t1: f64,
    ) -> ([f64; 6], [f64; 6]) {
        const PIECES: u32 = 4;
        let piece = (t1 - t0) / f64::from(PIECES);
        let mut z = [0.0; 6];
        let mut w = [0.0; 6];
        for j in 0..PIECES {
            let a = t0 + f64::from(j) * piece;
            let mut dz = [0.0; 6];
            let mut dw = [0.0; 6];
            for (c, wt) in RULE3.nodes.iter().zip(RULE3.weights) {
                let l = self.loads_at(cfg, iv, a + c * piece);
                let acc = self.body.accelerations(&l);
                for k in 0..6 {
                    dz[k] += wt * acc[k];
                    dw[k] += wt * (1.0 - c) * acc[k];
                }
            }
            for k in 0..6 {
                w[k] += piece * z[k] + piece * piece * dw[k];
                z[k] += piece * dz[k];
            }
        }
        (z, w)
    }

    /// Both wings' cycle-averaged loads summed (averaged fidelity).
    fn averaged_total(&self) -> Loads {
        let (a, b) = (&self.wings[0].averaged, &self.wings[1].averaged);
        std::array::from_fn(|k| a[k] + b[k])
    }

    /// Summed loads at offset `tau` (s) of the current interval, from the formulas
    /// of segments `seg` (library trigonometry; off the hot path).
    fn loads_at(&self, cfg: &SimConfig, iv: &Interval, tau: f64) -> Loads {
        let (seg, omega) = (&iv.seg, &iv.omega);
        if cfg.fidelity == Fidelity::Averaged {
            return self.averaged_total();
        }
        let mut total = [0.0; 6];
        for w in 0..2 {
            let ws = &self.wings[w];
            let lambda = ws.phase_rad + omega[w] * tau;
            let l = wing_loads_at(
                &self.coeffs,
                Wing::BOTH[w],
                &ws.shape,
                seg[w],
                lambda,
                omega[w],
                cfg.stroke_rule,
            );
            for k in 0..6 {
                total[k] += l[k];
            }
        }
        total
    }

    /// [`Integrator::Rk4`] over one interval: `n` classic RK4 steps; ∫ state dt
    /// integrated as 12 extra ODE components; samples by cubic Hermite.
    #[inline(always)]
    fn integrate_interval_rk4(
        &self,
        cfg: &SimConfig,
        iv: &Interval,
        sample_taus: &[f64],
    ) -> IntervalEnd {
        let mut samples = Samples::new(sample_taus);
        let (dt, n, h) = (iv.dt, iv.n, iv.step_s());
        let mut x = self.state;
        let mut integral = [0.0; 12];
        // Loads at the 2n + 1 nodes τ = j·h/2. For the blade-element model each
        // wing's phase advances linearly inside the interval, so sin/cos of
        // (λ − shift) follow by rotation (`trig::rotate`), and sin/cos μ by the
        // small-argument series (|μ| ≤ 1).
        let mut node = NodeLoads::new(self, cfg, iv, [0.0], 0.5 * h);
        let [mut loads_start] = node.next(&self.coeffs);
        // Attitude trig exactly at the interval start, then carried from node to
        // node by angle addition (the attitude moves ~1e-5 rad per step).
        let mut sc = self.attitude_sc;
        for i in 0..n {
            let t0 = f64::from(i) * h;
            let [loads_mid] = node.next(&self.coeffs);
            let [loads_end] = node.next(&self.coeffs);
            // Stage attitude trig from the step start's. (Not through a closure: once
            // the compiler left one out of line, it was built without FMA and called
            // the library's fused multiply–add, and RK4 ran at half speed.)
            let k1 = state_derivative_with(&self.body, &x, &loads_start, &sc);
            let x2: State = build(|j| x[j] + 0.5 * h * k1[j]);
            let k2 =
                state_derivative_with(&self.body, &x2, &loads_mid, &near_attitude(&sc, &x, &x2));
            let x3: State = build(|j| x[j] + 0.5 * h * k2[j]);
            let k3 =
                state_derivative_with(&self.body, &x3, &loads_mid, &near_attitude(&sc, &x, &x3));
            let x4: State = build(|j| x[j] + h * k3[j]);
            let k4 =
                state_derivative_with(&self.body, &x4, &loads_end, &near_attitude(&sc, &x, &x4));
            let x_old = x;
            for j in 0..12 {
                // RK4 for the augmented component ∫x: its stage derivatives are the stage states.
                integral[j] += h / 6.0 * (x[j] + 2.0 * x2[j] + 2.0 * x3[j] + x4[j]);
                x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
            sc = build(|k| sin_cos_near(sc[k].0, sc[k].1, x_old[3 + k], x[3 + k] - x_old[3 + k]));
            let t1 = if i + 1 == n { dt } else { t0 + h };
            if samples.due(t1) {
                let f1 = state_derivative(&self.body, &x, &loads_end);
                samples.take(t1, &x, |tau| {
                    hermite(&x_old, &k1, &x, &f1, h, (tau - t0) / h)
                });
            }
            loads_start = loads_end;
        }
        IntervalEnd {
            x,
            sc,
            integral,
            samples: samples.out,
            wing_sc: None,
        }
    }
}

/// What integrating one interval produced.
pub(crate) struct IntervalEnd {
    /// State at the interval end.
    x: State,
    /// (sin, cos) of its Euler angles, carried by angle addition.
    sc: [(f64, f64); 3],
    /// ∫ state dt over the interval.
    integral: State,
    /// The requested samples (offset in the interval (s), state).
    samples: Vec<(f64, State)>,
    /// Each wing's (sin, cos)(λ − shift) at the interval end (impulse split).
    wing_sc: Option<[(f64, f64); 2]>,
}

/// One interval between consecutive segment boundaries of either wing
/// (planned by [`Vehicle::plan_interval`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Interval {
    /// Each wing's segment.
    seg: [usize; 2],
    /// Each wing's phase rate ω0 (1 + u) (rad/s).
    omega: [f64; 2],
    /// Each wing's cycle period 2π/ω (s).
    period_s: [f64; 2],
    /// Each wing's next boundary phase (rad).
    next: [f64; 2],
    /// Time each wing needs to reach it (s).
    dt_w: [f64; 2],
    /// Interval length (s).
    pub(crate) dt: f64,
    /// Whether the interval ends at an `Until::Time` stop.
    hits_end: bool,
    /// Steps.
    pub(crate) n: u32,
    /// Whether the frame split integrates it (the rotation, not the Euler angles).
    frame_split: bool,
}

impl Interval {
    /// Step length dt / n (s); the one definition the scalar and lockstep paths share.
    #[inline]
    pub(crate) fn step_s(&self) -> f64 {
        self.dt / f64::from(self.n)
    }

    /// One step of at most a twentieth of the faster wing's period (a patch,
    /// or a sliver between the two wings' boundaries).
    pub(crate) fn is_short(&self) -> bool {
        self.n == 1 && self.dt * self.omega[0].max(self.omega[1]) <= TAU / 20.0
    }
}

/// One impulse-split step of an interval from the summed `loads` at the rule's
/// nodes: advances `x`, the attitude trig `sc` (angle addition) and the state
/// integral. The same arithmetic for one vehicle (`T = f64`) and for several in
/// lockstep (`T = Lanes`). Returns the step (for dense output) and its impulses.
#[inline(always)]
pub(crate) fn split_step<T: Real>(
    body: &RigidBody<T>,
    loads: &[[T; 6]; 3],
    h: T,
    x: &mut [T; 12],
    sc: &mut [(T, T); 3],
    integral: &mut [T; 12],
) -> (SplitStep<T>, Impulses<T>) {
    // (An array literal, not `build`: that closure was not inlined.)
    let acc = [
        body.accelerations(&loads[0]),
        body.accelerations(&loads[1]),
        body.accelerations(&loads[2]),
    ];
    let imp = Impulses::from_nodes(&RULE3, h, &acc);
    let step = split_rk4_step(body, x, sc, h, &imp);
    let x_old = *x;
    *x = step.x_end;
    for (acc, v) in integral.iter_mut().zip(&step.integral) {
        *acc += *v;
    }
    *sc = near_attitude(sc, &x_old, x);
    (step, imp)
}

/// Generator of the summed loads at K node offsets of successive strides of an
/// interval (RK4: one node per half step; impulse split: the Gauss nodes of
/// each step).
enum NodeLoads<const K: usize> {
    /// Averaged fidelity: the cycle-averaged loads at every node.
    Averaged(Loads),
    /// Blade-element loads of both wings.
    Wings([WingNodes<f64, K>; 2]),
}

/// One wing's load nodes inside an interval: μ = offset + amp·sin(λ − shift)
/// with sin/cos (λ − shift) carried by rotors. A wing without motion in its
/// segment has amp = 0 and contributes exactly zero loads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct WingNodes<T, const K: usize> {
    /// Stroke form sign (+1 down, −1 up).
    pub(crate) dir: T,
    /// Segment offset of μ (rad).
    pub(crate) offset: T,
    /// Segment amplitude of μ (rad).
    pub(crate) amp: T,
    /// amp · ω0 (1 + u) (rad/s).
    pub(crate) amp_omega: T,
    /// sin/cos (λ − shift) at each node.
    pub(crate) nodes: [(T, T); K],
    /// sin/cos of the stride angle ω·stride, by which every node advances
    /// (held once, not per node: fewer lane values to write and to load).
    pub(crate) stride: (T, T),
    /// sin/cos of the first node's offset angle: rotating the first node back
    /// by it gives sin/cos (λ − shift) at the current stride's start, so the
    /// next interval starts without a library call.
    pub(crate) back: (T, T),
}

impl<T: Real, const K: usize> WingNodes<T, K> {
    /// sin/cos (λ − shift) at the current stride's start: the first node
    /// rotated back by its node offset.
    #[inline(always)]
    pub(crate) fn stride_start(&self) -> (T, T) {
        let ((s, c), (so, co)) = (self.nodes[0], self.back);
        (s.mul_add(co, -(c * so)), c.mul_add(co, s * so))
    }

    /// Every node advances by one stride.
    #[inline(always)]
    pub(crate) fn advance(&mut self) {
        // (The stride read once, before the loop: read inside it, the lane
        // code was 3 % slower.)
        let stride = self.stride;
        for n in &mut self.nodes {
            *n = rotate(*n, stride);
        }
    }
}

impl<const K: usize> WingNodes<f64, K> {
    /// Wing `w` of `v` in interval `iv`, nodes at `offsets_s[i] + j·stride_s` (s),
    /// given (sin, cos) of ω·stride_s followed by those of ω·offsets_s\[i\] in `small`.
    #[inline(always)]
    fn new(v: &Vehicle, cfg: &SimConfig, iv: &Interval, w: usize, small: &[(f64, f64)]) -> Self {
        let ws = &v.wings[w];
        let omega = iv.omega[w];
        let seg = iv.seg[w];
        let (offset, amp, shift) = ws.shape.segment_coeffs(seg);
        debug_assert_eq!(small.len(), K + 1);
        let (dir, amp) = match ws.shape.stroke_in(seg, cfg.stroke_rule) {
            Some(stroke) => (stroke_sign(stroke), amp),
            None => (1.0, 0.0),
        };
        // At most one library sin/cos per wing: a wing starting its segment
        // takes the cached value of that same call. The node offsets and the
        // stride are short angles, rotated in by angle addition.
        let (sb, cb) = if ws.phase_rad == ws.shape.bounds[seg] {
            v.patch.segment_start_sin_cos(seg)
        } else {
            match ws.carried {
                Some((phase, s, sc)) if phase == ws.phase_rad && s == seg => sc,
                _ => (ws.phase_rad - shift).sin_cos(),
            }
        };
        let mut nodes = [(0.0, 1.0); K];
        for (n, &(so, co)) in nodes.iter_mut().zip(&small[1..]) {
            *n = (sb * co + cb * so, cb * co - sb * so);
        }
        Self {
            dir,
            offset,
            amp,
            amp_omega: amp * omega,
            nodes,
            stride: small[0],
            back: small[1],
        }
    }
}

/// Both wings' summed loads at the current stride's K nodes; then every node
/// steps to the next stride. Eq. (2.34)–(2.37) with (2.1)–(2.10).
#[inline(always)]
pub(crate) fn wing_node_loads<T: Real, const K: usize>(
    coeffs: &AeroCoeffs<T>,
    wings: &mut [WingNodes<T, K>; 2],
) -> [[T; 6]; K] {
    let mut total = [[T::splat(0.0); 6]; K];
    for (wn, wing) in wings.iter_mut().zip(Wing::BOTH) {
        for (&(sin, cos), tot) in wn.nodes.iter().zip(total.iter_mut()) {
            let mu = wn.offset + wn.amp * sin;
            let mu_dot = wn.amp_omega * cos;
            let (s, c) = mu.sin_cos_small();
            let l = wing_loads_dir(coeffs, wing, wn.dir, s, c, mu_dot);
            for k in 0..6 {
                tot[k] += l[k];
            }
        }
        wn.advance();
    }
    total
}

/// [`wing_node_loads`] for one vehicle: its 2K values of μ first, their sines
/// side by side in SIMD lanes (each lane the scalar series, so the same bits),
/// then the loads node by node in the same order. (For lanes of vehicles the
/// interleaved order of [`wing_node_loads`] is faster.)
#[inline(always)]
fn wing_node_loads_one<const K: usize>(
    coeffs: &AeroCoeffs,
    wings: &mut [WingNodes<f64, K>; 2],
) -> [Loads; K] {
    const { assert!(2 * K <= SMALL_EACH_MAX) };
    let mut mu = [0.0; SMALL_EACH_MAX];
    for (m, wn) in mu.chunks_mut(K).zip(wings.iter()) {
        for (m, &(sin, _)) in m.iter_mut().zip(&wn.nodes) {
            *m = wn.offset + wn.amp * sin;
        }
    }
    let sc = sin_cos_small_each(&mu, 2 * K);
    let mut total = [[0.0; 6]; K];
    for ((wn, wing), sc) in wings.iter_mut().zip(Wing::BOTH).zip(sc.chunks(K)) {
        for ((&(_, cos), tot), &(s, c)) in wn.nodes.iter().zip(total.iter_mut()).zip(sc) {
            let l = wing_loads_dir(coeffs, wing, wn.dir, s, c, wn.amp_omega * cos);
            for k in 0..6 {
                tot[k] += l[k];
            }
        }
        wn.advance();
    }
    total
}

impl<const K: usize> NodeLoads<K> {
    /// Nodes at `offsets_s[i] + j·stride_s` (s) from the interval start, j = 0, 1, ….
    #[inline(always)]
    fn new(
        v: &Vehicle,
        cfg: &SimConfig,
        iv: &Interval,
        offsets_s: [f64; K],
        stride_s: f64,
    ) -> Self {
        match cfg.fidelity {
            Fidelity::Averaged => Self::Averaged(v.averaged_total()),
            Fidelity::BladeElement => Self::Wings(v.wing_nodes(cfg, iv, offsets_s, stride_s)),
        }
    }

    /// Each wing's (sin, cos)(λ − shift) at the current stride's start.
    #[inline(always)]
    fn base_sin_cos(&self) -> Option<[(f64, f64); 2]> {
        match self {
            Self::Averaged(_) => None,
            Self::Wings(w) => Some(w.map(|wn| wn.stride_start())),
        }
    }

    /// Loads at the current stride's K nodes, then step to the next stride.
    #[inline(always)]
    fn next(&mut self, coeffs: &AeroCoeffs) -> [Loads; K] {
        match self {
            Self::Averaged(l) => [*l; K],
            Self::Wings(w) => wing_node_loads_one(coeffs, w),
        }
    }
}

/// `x.ceil().max(1.0) as u32` for every x (saturating at u32::MAX; NaN and
/// x ≤ 0 give 1). (`f64::ceil` is a
/// library call on the baseline x86-64 target, which lacks SSE4.1's `roundsd`.)
#[inline]
fn ceil_at_least_one(x: f64) -> u32 {
    let t = x as u32; // truncates towards zero; saturates; NaN -> 0
    let c = if f64::from(t) < x {
        t.saturating_add(1)
    } else {
        t
    };
    c.max(1)
}

/// The states requested at offsets `taus` (ascending) of an interval, filled
/// step by step.
struct Samples<'a> {
    taus: &'a [f64],
    next: usize,
    out: Vec<(f64, State)>,
}

impl<'a> Samples<'a> {
    fn new(taus: &'a [f64]) -> Self {
        Self {
            taus,
            next: 0,
            out: Vec::with_capacity(taus.len()),
        }
    }

    /// Whether a requested offset falls at or before `t1` (the step's end).
    fn due(&self, t1: f64) -> bool {
        self.next < self.taus.len() && self.taus[self.next] <= t1
    }

    /// Take every requested offset up to `t1`: `x_end` at the end itself, else `inside(τ)`.
    fn take(&mut self, t1: f64, x_end: &State, mut inside: impl FnMut(f64) -> State) {
        while self.due(t1) {
            let tau = self.taus[self.next];
            let xs = if tau >= t1 { *x_end } else { inside(tau) };
            self.out.push((tau, xs));
            self.next += 1;
        }
    }
}

/// Cubic Hermite interpolation at fraction `s` of a step of length `h`
/// between (x0, f0) and (x1, f1).
fn hermite(x0: &State, f0: &State, x1: &State, f1: &State, h: f64, s: f64) -> State {
    let s2 = s * s;
    let s3 = s2 * s;
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    std::array::from_fn(|j| h00 * x0[j] + h10 * h * f0[j] + h01 * x1[j] + h11 * h * f1[j])
}

/// Whether the interval from `x0` (pitch cosine `cos_start`) to `x` (`cos_end`) diverged.
#[inline(always)]
fn diverged(x: &State, x0: &State, cos_start: f64, cos_end: f64) -> Option<Divergence> {
    // The common case first, branch-free (one vector compare for all twelve
    // components; NaN fails it too): every component in range, |θ| < 1.5 and
    // no change of sign of cos θ.
    let in_range = x.iter().fold(true, |ok, &v| ok & within(v, STATE_MAX));
    if in_range & (x[4].abs() < 1.5) & (cos_start * cos_end > 0.0) {
        None
    } else {
        diverged_why(x, x0, cos_start, cos_end)
    }
}

/// Largest turn (rad) of φ or ψ in an interval that crosses θ = π/2 + kπ. A
/// crossing carries the attitude onto the continuing branch θ > π/2 with φ, ψ
/// nearly unchanged; one that also wound φ and ψ round (a step near the
/// singularity, where φ̇, ψ̇ ∝ 1/cos θ) has counted the flip twice: a wrong
/// attitude, [`Divergence::GimbalLock`].
pub const CROSSING_TURN_MAX_RAD: f64 = 0.5;

/// Why `x` counts as diverged, if it does ([`diverged`] outside its fast path).
#[cold]
#[inline(never)]
fn diverged_why(x: &State, x0: &State, cos_start: f64, cos_end: f64) -> Option<Divergence> {
    let crossed = (cos_start * cos_end).partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater);
    if x.iter().any(|&v| !within(v, STATE_MAX)) {
        Some(if x.iter().all(|v| v.is_finite()) {
            Divergence::Runaway
        } else {
            Divergence::NonFinite
        })
    } else if x[4].cos().abs() < 1e-6
        || (crossed
            && ((x[3] - x0[3]).abs() > CROSSING_TURN_MAX_RAD
                || (x[5] - x0[5]).abs() > CROSSING_TURN_MAX_RAD))
    {
        // At the singularity, or across it with φ, ψ wound round as well (see
        // CROSSING_TURN_MAX_RAD): the angles are not the attitude any more.
        Some(Divergence::GimbalLock)
    } else {
        None
    }
}

/// |v| ≤ max, false for NaN.
#[inline(always)]
pub(crate) fn within(v: f64, max: f64) -> bool {
    v.abs() <= max
}

/// Largest magnitude of any state component (m, rad, m/s, rad/s) a state may
/// have: beyond it a vehicle counts as diverged ([`Divergence::Runaway`]).
pub const STATE_MAX: f64 = 1.0e9;

/// Check that a state is finite, within ±[`STATE_MAX`] and away from the
/// Euler-angle singularity.
pub fn check_state(vehicle: usize, x: &State) -> CoreResult<()> {
    for (k, &v) in x.iter().enumerate() {
        if !within(v, STATE_MAX) {
            return Err(CoreError::InvalidInput {
                field: format!("state[{k}] ({})", crate::dynamics::STATE_NAMES[k]),
                vehicle,
                value: v,
                allowed: "finite, |value| <= 1e9",
            });
        }
    }
    // The divergence test's own limit at a state, so that any state the simulator
    // flies on can be set again (its other gimbal-lock test needs an interval).
    if x[4].abs() >= 1.5 && x[4].cos().abs() < 1e-6 {
        return Err(CoreError::InvalidInput {
            field: "state[4] (theta)".to_string(),
            vehicle,
            value: x[4],
            allowed: "|cos theta| >= 1e-6 (Euler kinematics are singular at theta = pi/2 + k pi)",
        });
    }
    Ok(())
}

/// Check a carrier frequency ω0 (rad/s).
pub fn check_carrier(vehicle: usize, omega: f64) -> CoreResult<()> {
    // (The same range as the hover rate ω* a vehicle may have: far below it the
    // wingbeat no longer carries the vehicle and the limit-cycle offsets overflow.)
    if (1.0..=1.0e5).contains(&omega) {
        Ok(())
    } else {
        Err(CoreError::InvalidInput {
            field: "carrier_rad_s".to_string(),
            vehicle,
            value: omega,
            allowed: "[1, 1e5] rad/s",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every interval's load-node rotors equal those built from library sin/cos
    /// of the wing phase (the construction before the segment-start cache and
    /// the carried trig): bit for bit where a wing starts its segment (cached)
    /// or has no carried value, to a few ulp where it carries the last
    /// interval's rotor inside its segment; with interleaved wings, stops at set
    /// times, ε = 0 and a change of ε mid-cycle (which drops the carried values).
    #[test]
    fn node_rotors_equal_library_construction() {
        use crate::limit_cycle::hover_limit_cycle;
        use crate::trig::sin_cos_small;
        let p = VehicleParams::nominal();
        let x0 = hover_limit_cycle(&p, p.omega_star_rad_s(), StrokeRule::Physical);
        let cfg = SimConfig::default();
        let (mut cached, mut carried, mut fresh) = (0, 0, 0);
        for eps in [0.0, 0.1] {
            let mut q = p;
            q.patch_width_rad = eps;
            let mut v = Vehicle::new(q, x0).expect("vehicle");
            v.set_inputs(&[0.04, -0.03, 0.6, 0.45, 0.5, 0.55])
                .expect("inputs");
            for k in 0..120 {
                if k == 61 {
                    q.patch_width_rad = 0.2;
                    v.set_params(q).expect("params");
                }
                let until = Until::Time(v.time_s() + 0.0011);
                let start = v.begin_advance();
                while let Some(iv) = v.plan_interval(&cfg, until, start) {
                    let h = iv.step_s();
                    let nodes = v.wing_nodes(&cfg, &iv, RULE3.nodes.map(|c| c * h), h);
                    for (w, wn) in nodes.iter().enumerate() {
                        let ws = &v.wings[w];
                        let (_, _, shift) = ws.shape.segment_coeffs(iv.seg[w]);
                        let exact = if ws.phase_rad == ws.shape.bounds[iv.seg[w]] {
                            cached += 1;
                            true
                        } else if ws.carried.is_some_and(|(phase, seg, _)| {
                            phase == ws.phase_rad && seg == iv.seg[w]
                        }) {
                            carried += 1;
                            false
                        } else {
                            fresh += 1;
                            true
                        };
                        let (sb, cb) = (ws.phase_rad - shift).sin_cos();
                        let step = sin_cos_small(h * iv.omega[w]);
                        for (&(sin, cos), c) in wn.nodes.iter().zip(RULE3.nodes) {
                            let (so, co) = sin_cos_small(iv.omega[w] * (c * h));
                            let want = (sb * co + cb * so, cb * co - sb * so);
                            if exact {
                                assert_eq!((sin, cos), want, "eps {eps}, beat {k}, wing {w}");
                            } else {
                                let off = (sin - want.0).abs().max((cos - want.1).abs());
                                assert!(off <= 1e-14, "eps {eps}, beat {k}, wing {w}: {off:e}");
                            }
                        }
                        assert_eq!(wn.stride, step);
                    }
                    let end = v.integrate_interval(&cfg, &iv, &[]);
                    v.finish_interval(&iv, end.x, end.sc, &end.integral, end.wing_sc, until);
                }
            }
        }
        assert!(
            cached > 100 && carried > 100 && fresh > 0,
            "cached {cached}, carried {carried}, fresh {fresh}"
        );
    }

    /// One vehicle's node loads (μ's sines side by side in lanes) equal the
    /// node-by-node generic function bit for bit, stride after stride, in every
    /// interval of two beats with unequal wings (so both strokes, the patch and
    /// motionless wings occur), for each integrator's nodes: the split's 3 Gauss
    /// nodes, the frame split's 5, classic RK4's half steps (1).
    #[test]
    fn one_vehicle_node_loads_equal_node_by_node() {
        fn check<const K: usize>(offsets: impl Fn(f64) -> ([f64; K], f64)) -> usize {
            use crate::limit_cycle::hover_limit_cycle;
            let p = VehicleParams::nominal();
            let x0 = hover_limit_cycle(&p, p.omega_star_rad_s(), StrokeRule::Physical);
            let cfg = SimConfig::default();
            let mut v = Vehicle::new(p, x0).expect("vehicle");
            v.set_inputs(&[0.04, -0.03, 0.7, 0.35, 0.5, 0.6])
                .expect("inputs");
            let until = Until::RightCycles(2);
            let start = v.begin_advance();
            let mut compared = 0;
            while let Some(iv) = v.plan_interval(&cfg, until, start) {
                let (offsets_s, stride_s) = offsets(iv.step_s());
                let mut one = v.wing_nodes(&cfg, &iv, offsets_s, stride_s);
                let mut generic = one;
                for _ in 0..iv.n {
                    let got = wing_node_loads_one(v.coeffs(), &mut one);
                    let want = wing_node_loads(v.coeffs(), &mut generic);
                    assert_eq!(
                        got.map(|l| l.map(f64::to_bits)),
                        want.map(|l| l.map(f64::to_bits)),
                        "K = {K}"
                    );
                    assert_eq!(one, generic);
                    compared += 1;
                }
                let end = v.integrate_interval(&cfg, &iv, &[]);
                v.finish_interval(&iv, end.x, end.sc, &end.integral, end.wing_sc, until);
            }
            compared
        }
        let split = check(|h| (RULE3.nodes.map(|c| c * h), h));
        let frame = check(|h| (frame::GAUSS5.nodes.map(|c| c * h), h));
        let rk4 = check(|h| ([0.0], 0.5 * h));
        assert!(
            split > 40 && frame > 40 && rk4 > 40,
            "{split} / {frame} / {rk4} strides"
        );
    }

    /// The step count equals the library ceiling it replaces, at and around integers.
    #[test]
    fn step_count_equals_library_ceiling() {
        let library = |x: f64| x.ceil().max(1.0) as u32;
        let max = f64::from(u32::MAX);
        let mut xs = vec![
            f64::NAN,
            -1.0,
            -0.0,
            0.0,
            1e-300,
            0.5,
            4e9,
            5e9,
            f64::INFINITY,
        ];
        xs.extend([max - 0.5, max, max + 0.5, max.next_up(), f64::NEG_INFINITY]);
        for k in 0..70_000_u32 {
            let x = f64::from(k);
            xs.extend([x, x - 1e-9, x + 1e-9, x.next_up(), x.next_down(), x + 0.5]);
        }
        for x in xs {
            assert_eq!(ceil_at_least_one(x), library(x), "x = {x:e}");
        }
    }
    /// At averaged fidelity a carrier or coefficient change in the middle of a
    /// cycle acts at once, as it does on the blade-element loads: the rest of
    /// the cycle flies the new closed-form averages (before, it kept the
    /// averages latched at the cycle start until the next one). From rest at
    /// trim, half a beat, then 1.2 ω* or 1.1 × C_L: the body's vertical
    /// velocity grows at (ΣF̄x/m − g) of the new averages (to 1e-6, the
    /// attitude having moved by < 1e-6 rad).
    #[test]
    fn averaged_fidelity_takes_a_mid_cycle_carrier_or_params_change_at_once() {
        let p = VehicleParams::nominal();
        let cfg = SimConfig {
            fidelity: Fidelity::Averaged,
            ..SimConfig::default()
        };
        let trim = [0.0, 0.0, 0.5, 0.5, 0.5, 0.5];
        let period_s = TAU / p.omega_star_rad_s();
        for change in ["carrier", "params"] {
            let mut v = Vehicle::new(p, [0.0; 12]).expect("vehicle");
            v.set_inputs(&trim).expect("inputs");
            v.advance(&cfg, Until::Time(0.5 * period_s), None);
            let (t0, u0) = (v.time_s(), v.state()[6]);
            assert!(u0.abs() < 1e-8, "at trim: u = {u0:e}");
            let mut q = p;
            let mut carrier = p.omega_star_rad_s();
            match change {
                "carrier" => {
                    carrier *= 1.2;
                    v.set_carrier(carrier).expect("carrier");
                }
                _ => {
                    q.cl_scale = 1.1;
                    v.set_params(q).expect("params");
                }
            }
            v.advance(&cfg, Until::RightCycles(1), None);
            let dt = v.time_s() - t0;
            let c = AeroCoeffs::new(&q);
            let w = wing_inputs(&trim);
            let fx: f64 = Wing::BOTH
                .iter()
                .zip(w)
                .map(|(&wing, wi)| cycle_average_closed_form(&c, wing, wi, carrier)[0])
                .sum();
            let expected = (fx / q.mass_kg - q.gravity_m_s2) * dt;
            let du = v.state()[6] - u0;
            assert!(
                expected > 1e-4,
                "{change}: the change must lift ({expected:e})"
            );
            assert!(
                (du - expected).abs() <= 1e-6 * expected,
                "{change}: du = {du:e} m/s, expected {expected:e}"
            );
        }
    }
}
