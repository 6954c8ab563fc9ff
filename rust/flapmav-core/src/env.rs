//! The reinforcement-learning task on top of the simulator: one implementation
//! of action mapping, LQI base (residual mode), tracking-error observation,
//! reward and termination, shared by the single env, the Gymnasium vector env
//! and the SB3 VecEnv (all of which are thin Python layers over [`EnvCore`]).
//!
//! Each slot is one episode: a vehicle, its command schedule and the tracking
//! task's state (the thesis prefilters and integrators, which are also the
//! LQI controller's state, so the residual base is exactly the thesis controller).

use std::borrow::{Borrow, BorrowMut};

use crate::cancel::Cancel;
use crate::cdm::TRIM_INPUTS;
use crate::control::{
    ControlOutput, ControllerDesign, ControllerState, ErrorCoords, Measurement, PREFILTER_STEP_S,
    PrefilterState, Timing,
};
use crate::dynamics::State;
use crate::error::{CoreError, CoreResult, try_vec};
use crate::lockstep::{LANES, advance_vehicles, task_size};
use crate::mission::{COMMAND_MAX, Schedule, measure};
use crate::params::VehicleParams;
use crate::sim::{SimConfig, Until, Vehicle};
use crate::wingbeat::Wing;

/// Observation size: 20 error coordinates and reference derivatives, measured
/// attitude (3), body velocity (3), body rates (3), last inputs minus trim (6).
pub const OBS_DIM: usize = 35;

/// Longest gap between two updates of one controller a `ControllerBank` accepts (s).
pub const MAX_UPDATE_GAP_S: f64 = 1.0e4;

/// Default residual scales (see [`EnvConfig::residual_scale`]).
pub const DEFAULT_RESIDUAL_SCALE: [f64; 6] = [0.5, 2.0, 0.5, 2.0, 0.005, 0.005];

/// How actions in [−1, 1]⁶ become inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlMode {
    /// input = center + half_range ⊙ action (the whole physical range).
    Direct,
    /// input = LQI(thesis) + G1⁺ (s_v ⊙ a[0..4]) + G2 (s_n ⊙ a[4..6]), clipped:
    /// the residual acts through the thesis allocation as corrections of the four
    /// virtual inputs Λ1…Λ4 and the two null-space inputs (Eq. 6.11).
    Residual,
}

/// Reward weights (see `flapmav_env.envs` docs for the formula).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardWeights {
    /// Length scale of the tracking kernel exp(−(|e_pos|/s)²) (m).
    pub position_scale_m: f64,
    /// Weight of the heading kernel.
    pub heading_weight: f64,
    /// Angle scale of the heading kernel (rad).
    pub heading_scale_rad: f64,
    /// Weight of the attitude penalty (θ² + ψ²)/s².
    pub attitude_weight: f64,
    /// Angle scale of the attitude penalty (rad).
    pub attitude_scale_rad: f64,
    /// Weight of the effort penalty mean(action²).
    pub effort_weight: f64,
    /// Weight of the smoothness penalty mean((action − previous)²).
    pub smoothness_weight: f64,
    /// Penalty on termination by crash or divergence.
    pub crash_penalty: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        Self {
            position_scale_m: 0.01,
            heading_weight: 0.2,
            heading_scale_rad: 0.05,
            attitude_weight: 0.1,
            attitude_scale_rad: 0.1,
            effort_weight: 0.02,
            smoothness_weight: 0.02,
            crash_penalty: 10.0,
        }
    }
}

impl RewardWeights {
    /// Names of the weights, as accepted by [`RewardWeights::set`].
    pub const NAMES: [&'static str; 8] = [
        "position_scale_m",
        "heading_weight",
        "heading_scale_rad",
        "attitude_weight",
        "attitude_scale_rad",
        "effort_weight",
        "smoothness_weight",
        "crash_penalty",
    ];

    /// Set the weight `name` to `value` (scales in [1e-6, 1e6], weights in [0, 1e6]).
    pub fn set(&mut self, name: &str, value: f64) -> CoreResult<()> {
        let is_scale = name.ends_with("_m") || name.ends_with("_rad");
        // (A scale's square divides: below 1e-6 it could underflow to 0 and the reward
        // become −inf or NaN.)
        let ok = value.is_finite()
            && value <= 1e6
            && if is_scale {
                value >= 1e-6
            } else {
                value >= 0.0
            };
        let slot = match name {
            "position_scale_m" => &mut self.position_scale_m,
            "heading_weight" => &mut self.heading_weight,
            "heading_scale_rad" => &mut self.heading_scale_rad,
            "attitude_weight" => &mut self.attitude_weight,
            "attitude_scale_rad" => &mut self.attitude_scale_rad,
            "effort_weight" => &mut self.effort_weight,
            "smoothness_weight" => &mut self.smoothness_weight,
            "crash_penalty" => &mut self.crash_penalty,
            other => {
                return Err(CoreError::config(
                    "reward",
                    format!(
                        "unknown weight {other:?}; known: {}",
                        Self::NAMES.join(", ")
                    ),
                ));
            }
        };
        if !ok {
            let range = if is_scale { "[1e-6, 1e6]" } else { "[0, 1e6]" };
            return Err(CoreError::config(
                &format!("reward.{name}"),
                format!("must be in {range}, got {}", crate::error::show(value)),
            ));
        }
        *slot = value;
        Ok(())
    }
}

/// When an episode terminates (crash bounds on the true state).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerminationLimits {
    /// |position − reference| (m).
    pub max_position_error_m: f64,
    /// |θ| and |ψ| (rad).
    pub max_tilt_rad: f64,
    /// |p|, |q|, |r| (rad/s).
    pub max_rate_rad_s: f64,
}

impl Default for TerminationLimits {
    fn default() -> Self {
        Self {
            max_position_error_m: 1.0,
            max_tilt_rad: 1.0,
            max_rate_rad_s: 100.0,
        }
    }
}

/// Task options shared by all slots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvConfig {
    /// Action semantics.
    pub mode: ControlMode,
    /// Direct mode: centre of each input's range.
    pub direct_center: [f64; 6],
    /// Direct mode: half-width of each input's range.
    pub direct_half_range: [f64; 6],
    /// Residual mode: per unit action, [ΔΛ1 (m/s²), ΔΛ2 (rad/s²), ΔΛ3 (m/s²),
    /// ΔΛ4 (rad/s²), null-space 1, null-space 2 (input units)].
    pub residual_scale: [f64; 6],
    /// Wingbeats (right-wing cycles) per env step.
    pub wingbeats_per_step: u32,
    /// Measurement the observation and the LQI base use.
    pub measurement: Measurement,
    /// When the controller updates: once per right-wing cycle (the default; the
    /// left wing takes the latest inputs at its own cycle start) or also at each
    /// left-wing cycle start inside it (the mission runner's default, which
    /// holds the heading tighter; `docs/model.md`). The action is held either way.
    pub timing: Timing,
    /// Reward weights.
    pub reward: RewardWeights,
    /// Crash bounds.
    pub limits: TerminationLimits,
    /// Episode length (s): `time_up` is set when reached.
    pub duration_s: f64,
}

impl EnvConfig {
    /// Defaults for `mode`: direct ranges u ∈ [−0.9, 0.9], a ∈ [0, 1]; residual
    /// scales [0.5 m/s², 2 rad/s², 0.5 m/s², 2 rad/s², 0.005, 0.005].
    pub fn new(mode: ControlMode, duration_s: f64) -> Self {
        Self {
            mode,
            direct_center: TRIM_INPUTS,
            direct_half_range: [0.9, 0.9, 0.5, 0.5, 0.5, 0.5],
            residual_scale: DEFAULT_RESIDUAL_SCALE,
            wingbeats_per_step: 1,
            measurement: Measurement::LagCompensated,
            timing: Timing::RightWing,
            reward: RewardWeights::default(),
            limits: TerminationLimits::default(),
            duration_s,
        }
    }

    fn validate(&self) -> CoreResult<()> {
        if !(1..=10_000).contains(&self.wingbeats_per_step) {
            return Err(CoreError::config(
                "wingbeats_per_step",
                format!("must be in [1, 10000], got {}", self.wingbeats_per_step),
            ));
        }
        if self
            .residual_scale
            .iter()
            .any(|s| !(s.is_finite() && (0.0..=100.0).contains(s)))
        {
            return Err(CoreError::config(
                "residual_scale",
                "each entry must be in [0, 100]",
            ));
        }
        if !(self.duration_s.is_finite()
            && self.duration_s > 0.0
            && self.duration_s <= crate::sim::MAX_FLIGHT_S)
        {
            return Err(CoreError::config(
                "duration_s",
                format!(
                    "must be finite and in (0, 1e4] s, got {}",
                    crate::error::show(self.duration_s)
                ),
            ));
        }
        Ok(())
    }
}

/// Why an episode ended early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Termination {
    /// Non-finite state or Euler singularity (simulator divergence).
    Diverged,
    /// Position error beyond the limit.
    PositionError,
    /// |θ| or |ψ| beyond the limit.
    Tilt,
    /// A body rate beyond the limit.
    Rate,
}

impl Termination {
    /// Snake-case name.
    pub fn name(self) -> &'static str {
        match self {
            Termination::Diverged => "diverged",
            Termination::PositionError => "position_error",
            Termination::Tilt => "tilt",
            Termination::Rate => "rate",
        }
    }
}

/// Everything one slot reports after a reset or step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlotReport {
    /// Observation.
    pub obs: [f32; OBS_DIM],
    /// Reward of the step (0 after a reset).
    pub reward: f64,
    /// Reward terms [tracking, heading, attitude, effort, smoothness, crash].
    pub reward_terms: [f64; 6],
    /// Ended early, and why.
    pub termination: Option<Termination>,
    /// Episode time reached `duration_s`.
    pub time_up: bool,
    /// True state at the end of the step.
    pub state: State,
    /// Measured state (what the observation is built from).
    pub measured: State,
    /// Reference [x, y, z, φ] at the end of the step.
    pub reference: [f64; 4],
    /// Command [x_d, y_d, z_d, φ_d] in force at the end of the step.
    pub command: [f64; 4],
    /// Inputs applied during the last beat of the step.
    pub inputs: [f64; 6],
    /// The LQI base inputs of the last beat (what the thesis controller commanded).
    pub base_inputs: [f64; 6],
    /// Whether the applied inputs were clipped in any beat of the step.
    pub saturated: bool,
    /// Episode time (s).
    pub time_s: f64,
}

#[derive(Debug, Clone)]
struct Slot {
    vehicle: Vehicle,
    schedule: Schedule,
    ctrl: ControllerState,
    coords: ErrorCoords,
    measured: State,
    last_action: [f64; 6],
    last_inputs: [f64; 6],
    base: ControlOutput,
    report: SlotReport,
}

/// N episodes of the task, stepped in parallel.
#[derive(Debug)]
pub struct EnvCore {
    slots: Vec<Slot>,
    design: ControllerDesign,
    sim: SimConfig,
    cfg: EnvConfig,
    workers: crate::workers::Workers,
}

fn observation(c: &ErrorCoords, m: &State, last_inputs: &[f64; 6]) -> [f32; OBS_DIM] {
    let mut o = [0.0f32; OBS_DIM];
    for (dst, v) in o.iter_mut().zip(c.flat()) {
        *dst = v as f32;
    }
    for k in 0..9 {
        o[20 + k] = m[3 + k] as f32;
    }
    for k in 0..6 {
        o[29 + k] = (last_inputs[k] - TRIM_INPUTS[k]) as f32;
    }
    o
}

impl EnvCore {
    /// `num_envs` slots (each must be reset before stepping).
    pub fn new(
        num_envs: usize,
        design: ControllerDesign,
        sim: SimConfig,
        cfg: EnvConfig,
        threads: Option<usize>,
    ) -> CoreResult<Self> {
        sim.validate()?;
        cfg.validate()?;
        if !(1..=1_000_000).contains(&num_envs) {
            return Err(CoreError::config(
                "num_envs",
                format!("must be in [1, 1000000], got {num_envs}"),
            ));
        }
        let workers = crate::workers::Workers::new(threads)?;
        let p = VehicleParams::nominal();
        let x0 = [0.0; 12];
        let schedule = Schedule::new(vec![(0.0, [0.0; 4])])?;
        let zero = ErrorCoords::default();
        let mut template = Slot {
            vehicle: Vehicle::new(p, x0)?,
            schedule,
            ctrl: ControllerState::default(),
            coords: zero,
            measured: x0,
            last_action: [0.0; 6],
            last_inputs: TRIM_INPUTS,
            base: design.allocate(&zero),
            report: SlotReport {
                obs: [0.0; OBS_DIM],
                reward: 0.0,
                reward_terms: [0.0; 6],
                termination: None,
                time_up: false,
                state: x0,
                measured: x0,
                reference: [0.0; 4],
                command: [0.0; 4],
                inputs: TRIM_INPUTS,
                base_inputs: TRIM_INPUTS,
                saturated: false,
                time_s: 0.0,
            },
        };
        template.vehicle.set_carrier(design.carrier_rad_s)?;
        let mut slots = try_vec(num_envs, "num_envs")?;
        slots.resize(num_envs, template);
        Ok(Self {
            slots,
            design,
            sim,
            cfg,
            workers,
        })
    }

    /// Number of slots.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Always false.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The task options.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// The controller design (the residual base and the LQI policy use it).
    pub fn design(&self) -> &ControllerDesign {
        &self.design
    }

    /// The latest report of every slot.
    pub fn reports(&self) -> Vec<SlotReport> {
        self.slots.iter().map(|s| s.report).collect()
    }

    /// Start a new episode in slot `i`: vehicle `params` at `x0`, commands
    /// `schedule`. One trim wingbeat is flown first so that the beat-mean
    /// measurement exists; the returned report is the first observation.
    pub fn reset_slot(
        &mut self,
        i: usize,
        params: VehicleParams,
        x0: State,
        schedule: Schedule,
    ) -> CoreResult<SlotReport> {
        let n = self.slots.len();
        let design = self.design;
        let sim = self.sim;
        let cfg = self.cfg;
        let slot = self.slots.get_mut(i).ok_or_else(|| {
            CoreError::config("index", format!("env index {i} out of range [0, {n})"))
        })?;
        slot.vehicle.set_params(params)?;
        slot.vehicle.reset(x0)?;
        slot.vehicle.set_carrier(design.carrier_rad_s)?;
        slot.vehicle.set_inputs(&TRIM_INPUTS)?;
        slot.vehicle.advance(&sim, Until::RightCycles(1), None);
        slot.schedule = schedule;
        let cmd0 = slot.schedule.command_at(0.0);
        slot.ctrl = ControllerState {
            prefilter: PrefilterState::at_rest(&cmd0),
            ..ControllerState::default()
        };
        slot.last_action = [0.0; 6];
        slot.last_inputs = TRIM_INPUTS;
        let t = slot.vehicle.time_s();
        let measured =
            measure(&slot.vehicle, Wing::Right, cfg.measurement).unwrap_or(*slot.vehicle.state());
        let cmd = slot.schedule.command_at(t);
        slot.coords = design.track(&mut slot.ctrl, &measured, &cmd, t);
        slot.measured = measured;
        slot.base = design.allocate(&slot.coords);
        let state = *slot.vehicle.state();
        let termination = slot.vehicle.divergence().map(|_| Termination::Diverged);
        slot.report = SlotReport {
            obs: observation(&slot.coords, &measured, &slot.last_inputs),
            reward: 0.0,
            reward_terms: [0.0; 6],
            termination,
            time_up: false,
            state,
            measured,
            reference: slot.coords.reference,
            command: cmd,
            inputs: TRIM_INPUTS,
            base_inputs: slot.base.inputs,
            saturated: false,
            time_s: t,
        };
        Ok(slot.report)
    }

    /// Step every slot with its action (each component in [−1, 1]; callers
    /// validate). Slots whose episode ended are stepped too (callers reset them).
    pub fn step(&mut self, actions: &[[f64; 6]]) -> CoreResult<()> {
        if actions.len() != self.slots.len() {
            return Err(CoreError::config(
                "actions",
                format!("expected {} rows, got {}", self.slots.len(), actions.len()),
            ));
        }
        let (design, sim, cfg) = (self.design, self.sim, self.cfg);
        let slots = &mut self.slots;
        let size = task_size(slots.len());
        self.workers.for_each_chunk(slots, size, |k, group| {
            let acts = &actions[k * size..k * size + group.len()];
            step_group(group, acts, &design, &sim, &cfg);
        });
        Ok(())
    }
}

impl Borrow<Vehicle> for Slot {
    fn borrow(&self) -> &Vehicle {
        &self.vehicle
    }
}

impl BorrowMut<Vehicle> for Slot {
    fn borrow_mut(&mut self) -> &mut Vehicle {
        &mut self.vehicle
    }
}

/// What one env step accumulates over its wingbeats.
#[derive(Debug, Clone, Copy)]
struct StepAcc {
    terms: [f64; 6],
    termination: Option<Termination>,
    saturated: bool,
    beats: u32,
    inputs: [f64; 6],
}

/// One env step of a group of slots: each wingbeat, every running slot sets
/// its inputs, the group's vehicles fly the beat together (in lockstep, see
/// [`advance_vehicles`]), then each slot's controller and reward take it.
fn step_group(
    group: &mut [Slot],
    acts: &[[f64; 6]],
    design: &ControllerDesign,
    sim: &SimConfig,
    cfg: &EnvConfig,
) {
    // Fixed-size per-group scratch: no allocation in the step.
    let mut accs = [StepAcc {
        terms: [0.0; 6],
        termination: None,
        saturated: false,
        beats: 0,
        inputs: [0.0; 6],
    }; LANES];
    for (acc, s) in accs.iter_mut().zip(group.iter()) {
        acc.inputs = s.last_inputs;
        // A vehicle lost in its reset's warm-up beat ends the episode at its first
        // step (a reset cannot end it), with the crash penalty.
        acc.termination = s.vehicle.divergence().map(|_| Termination::Diverged);
    }
    let mut fly = [false; LANES];
    for _ in 0..cfg.wingbeats_per_step {
        for (i, s) in group.iter_mut().enumerate() {
            // A step stops at the episode's end: termination or the duration.
            fly[i] = accs[i].termination.is_none()
                && !time_up(s.vehicle.time_s(), cfg)
                && begin_beat(s, &acts[i], design, cfg, &mut accs[i]);
        }
        if !fly[..group.len()].iter().any(|&f| f) {
            break;
        }
        match cfg.timing {
            Timing::RightWing => {
                advance_vehicles(group, sim, |i, _| Until::RightCycles(u64::from(fly[i])));
            }
            Timing::PerWing => fly_beat_per_wing(group, acts, design, sim, cfg, &fly, &mut accs),
        }
        for (i, s) in group.iter_mut().enumerate() {
            // (A slot whose inputs could not be set inside the beat has ended.)
            if fly[i] && accs[i].termination.is_none() {
                end_beat(s, design, cfg, &mut accs[i]);
            }
        }
    }
    for ((s, a), acc) in group.iter_mut().zip(acts).zip(&accs[..]) {
        finish_step(s, a, cfg, acc);
    }
}

/// One right-wing cycle of the slots in `fly` with [`Timing::PerWing`]: the group
/// flies to the next cycle start of either wing; where it is the left wing's,
/// the controller updates from the left wing's measurement and the held action
/// is applied to the new base (as the mission runner's per-wing timing does),
/// until the right wing's cycle ends.
fn fly_beat_per_wing(
    group: &mut [Slot],
    acts: &[[f64; 6]],
    design: &ControllerDesign,
    sim: &SimConfig,
    cfg: &EnvConfig,
    fly: &[bool; LANES],
    accs: &mut [StepAcc; LANES],
) {
    let mut open = *fly;
    // Each pass ends at least one wing cycle of every open slot, so the loop ends
    // within (faster wing's cycles per right-wing cycle) passes.
    while open[..group.len()].iter().any(|&o| o) {
        advance_vehicles(group, sim, |i, _| {
            if open[i] {
                Until::NextCycleStart
            } else {
                Until::RightCycles(0)
            }
        });
        for (i, s) in group.iter_mut().enumerate() {
            if !open[i] {
                continue;
            }
            if s.vehicle.divergence().is_some() || s.vehicle.last_wrapped()[0] {
                open[i] = false; // the beat is over (end_beat takes it)
                continue;
            }
            update_controller(s, Wing::Left, design, cfg);
            // The right wing keeps the beat's inputs (the next beat's are set
            // before its cycle ends); the left wing takes these at its cycle start now.
            let right = accs[i].inputs;
            open[i] = begin_beat(s, &acts[i], design, cfg, &mut accs[i]);
            for k in [0, 2, 4] {
                accs[i].inputs[k] = right[k];
            }
        }
    }
}

/// The beat's inputs (LQI base + residual, or direct), clipped and set.
/// Returns false (and ends the episode) if they cannot be set.
fn begin_beat(
    s: &mut Slot,
    a: &[f64; 6],
    design: &ControllerDesign,
    cfg: &EnvConfig,
    acc: &mut StepAcc,
) -> bool {
    let mut u = match cfg.mode {
        ControlMode::Residual => {
            let sc = &cfg.residual_scale;
            let v = [sc[0] * a[0], sc[1] * a[1], sc[2] * a[2], sc[3] * a[3]];
            let du = design.input_correction(&v, &[sc[4] * a[4], sc[5] * a[5]]);
            std::array::from_fn(|k| s.base.inputs[k] + du[k])
        }
        ControlMode::Direct => {
            std::array::from_fn(|k| cfg.direct_center[k] + cfg.direct_half_range[k] * a[k])
        }
    };
    acc.saturated |= design.config.limits.clip(&mut u) | s.base.saturated;
    acc.inputs = u;
    if s.vehicle.set_inputs(&u).is_err() {
        acc.termination = Some(Termination::Diverged);
        return false;
    }
    true
}

/// The thesis controller's update at `wing`'s cycle start: its measurement, the
/// command now, the error coordinates and the new LQI base.
fn update_controller(s: &mut Slot, wing: Wing, design: &ControllerDesign, cfg: &EnvConfig) {
    let t = s.vehicle.time_s();
    let cmd = s.schedule.command_at(t);
    let measured = measure(&s.vehicle, wing, cfg.measurement).unwrap_or(*s.vehicle.state());
    s.coords = design.track(&mut s.ctrl, &measured, &cmd, t);
    s.measured = measured;
    s.base = design.allocate(&s.coords);
}

/// After a flown beat: the controller update, the beat's reward terms, termination.
fn end_beat(s: &mut Slot, design: &ControllerDesign, cfg: &EnvConfig, acc: &mut StepAcc) {
    let w = &cfg.reward;
    acc.beats += 1;
    if s.vehicle.divergence().is_some() {
        acc.termination = Some(Termination::Diverged);
        return;
    }
    update_controller(s, Wing::Right, design, cfg);
    // Reward terms of this beat on the true state.
    let x = s.vehicle.state();
    let r = s.coords.reference;
    let e = [x[0] - r[0], x[1] - r[1], x[2] - r[2]];
    let e_pos = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
    let e_phi = x[3] - r[3];
    let terms = &mut acc.terms;
    terms[0] += (-(e_pos / w.position_scale_m).powi(2)).exp();
    terms[1] += w.heading_weight * (-(e_phi / w.heading_scale_rad).powi(2)).exp();
    // Each angle counts up to the tilt limit only: beyond it the beat ends the
    // episode, and a tumble's angles would otherwise make one step's reward
    // unbounded (the crash penalty is what prices it).
    let lim = &cfg.limits;
    let tilt2 = lim.max_tilt_rad * lim.max_tilt_rad;
    terms[2] -= w.attitude_weight * ((x[4] * x[4]).min(tilt2) + (x[5] * x[5]).min(tilt2))
        / (w.attitude_scale_rad * w.attitude_scale_rad);
    acc.termination = if !x.iter().all(|v| v.is_finite()) {
        Some(Termination::Diverged)
    } else if e_pos > lim.max_position_error_m {
        Some(Termination::PositionError)
    } else if x[4].abs() > lim.max_tilt_rad || x[5].abs() > lim.max_tilt_rad {
        Some(Termination::Tilt)
    } else if x[9..].iter().any(|v| v.abs() > lim.max_rate_rad_s) {
        Some(Termination::Rate)
    } else {
        None
    };
}

/// Whether an episode at time `t_s` has reached its duration (to 1 ns, the
/// rounding of summed wingbeat periods).
fn time_up(t_s: f64, cfg: &EnvConfig) -> bool {
    t_s >= cfg.duration_s - 1e-9
}

/// The step's reward (beat means, effort, smoothness, crash) and report.
fn finish_step(s: &mut Slot, a: &[f64; 6], cfg: &EnvConfig, acc: &StepAcc) {
    let w = &cfg.reward;
    let mut terms = acc.terms;
    let termination = acc.termination;
    let inputs = acc.inputs;
    let nb = f64::from(acc.beats.max(1));
    for t in &mut terms[..3] {
        *t /= nb;
    }
    terms[3] = -w.effort_weight * a.iter().map(|v| v * v).sum::<f64>() / 6.0;
    terms[4] = -w.smoothness_weight
        * a.iter()
            .zip(&s.last_action)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
        / 6.0;
    terms[5] = if termination.is_some() {
        -w.crash_penalty
    } else {
        0.0
    };
    s.last_action = *a;
    s.last_inputs = inputs;
    let t = s.vehicle.time_s();
    s.report = SlotReport {
        obs: observation(&s.coords, &s.measured, &s.last_inputs),
        reward: terms.iter().sum(),
        reward_terms: terms,
        termination,
        time_up: time_up(t, cfg),
        state: *s.vehicle.state(),
        measured: s.measured,
        reference: s.coords.reference,
        command: s.schedule.command_at(t),
        inputs,
        base_inputs: s.base.inputs,
        saturated: acc.saturated,
        time_s: t,
    };
}

/// A command [x_d, y_d, z_d, φ_d] within a schedule's ranges ([`Schedule::new`]).
fn check_command(field: &str, i: usize, c: &[f64; 4]) -> CoreResult<()> {
    let bad = |value: f64, allowed: &'static str| CoreError::InvalidInput {
        field: field.to_string(),
        vehicle: i,
        value,
        allowed,
    };
    if let Some(&v) = c[..3]
        .iter()
        .find(|v| !crate::sim::within(**v, COMMAND_MAX))
    {
        return Err(bad(v, "finite, |x_d|, |y_d|, |z_d| <= 1e6 m"));
    }
    if !crate::sim::within(c[3], 1.5) {
        return Err(bad(c[3], "finite, |phi_d| <= 1.5 rad"));
    }
    Ok(())
}

/// The controller states and outputs of one [`ControllerBank`] update, not yet
/// made ([`ControllerBank::next_update`]).
#[derive(Debug, Clone)]
pub struct BankUpdate {
    states: Vec<ControllerState>,
    outputs: Vec<ControlOutput>,
}

/// N independent thesis controllers (prefilters, integrators) for use as a
/// policy outside the env: fed with the same measurement, command and time as
/// the env's residual base, they compute bit-identical inputs.
#[derive(Debug, Clone)]
pub struct ControllerBank {
    design: ControllerDesign,
    states: Vec<ControllerState>,
}

impl ControllerBank {
    /// `n` controllers of one design.
    pub fn new(design: ControllerDesign, n: usize) -> Self {
        Self {
            design,
            states: vec![ControllerState::default(); n],
        }
    }

    /// Number of controllers.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Always false for n ≥ 1.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// Restart controller `i` at rest at the first command of its episode.
    pub fn reset(&mut self, i: usize, first_command: &[f64; 4]) -> CoreResult<()> {
        let n = self.states.len();
        check_command("first_command", i, first_command)?;
        let st = self.states.get_mut(i).ok_or_else(|| {
            CoreError::config("index", format!("index {i} out of range [0, {n})"))
        })?;
        *st = ControllerState {
            prefilter: PrefilterState::at_rest(first_command),
            ..ControllerState::default()
        };
        Ok(())
    }

    /// One update of every controller. Every value must be finite (checked
    /// before any controller moves): a NaN would otherwise enter the
    /// prefilter and integrator states and silently disable that controller
    /// until its next reset.
    pub fn act(
        &mut self,
        measured: &[State],
        commands: &[[f64; 4]],
        times: &[f64],
    ) -> CoreResult<Vec<ControlOutput>> {
        self.check_act(measured, commands, times)?;
        let design = self.design;
        self.states
            .iter_mut()
            .zip(measured.iter().zip(commands.iter().zip(times)))
            .map(|(st, (x, (c, t)))| Ok(design.update(st, x, c, *t)))
            .collect()
    }

    /// The update [`Self::act`] would make, without making it (apply it with
    /// [`Self::apply`]), stopping with [`CoreError::Cancelled`] at the first
    /// controller after `cancel` is set. A caller that cancels on a signal
    /// applies the update only if no signal came, so an interrupted call changes
    /// no controller however late the signal arrives.
    pub fn next_update(
        &self,
        measured: &[State],
        commands: &[[f64; 4]],
        times: &[f64],
        cancel: &Cancel,
    ) -> CoreResult<BankUpdate> {
        self.check_act(measured, commands, times)?;
        let design = self.design;
        let mut states = try_vec(self.states.len(), "num_envs")?;
        states.extend_from_slice(&self.states);
        let outputs = states
            .iter_mut()
            .zip(measured.iter().zip(commands.iter().zip(times)))
            .map(|(st, (x, (c, t)))| {
                cancel.check()?;
                Ok(design.update(st, x, c, *t))
            })
            .collect::<CoreResult<Vec<_>>>()?;
        Ok(BankUpdate { states, outputs })
    }

    /// Make an update of [`Self::next_update`] (of this bank, unchanged since);
    /// returns its outputs.
    pub fn apply(&mut self, update: BankUpdate) -> Vec<ControlOutput> {
        debug_assert_eq!(update.states.len(), self.states.len());
        self.states = update.states;
        update.outputs
    }

    /// The prefilter steps ([`PREFILTER_STEP_S`] or shorter) an [`Self::act`] at `times` would
    /// integrate: a measure of its work, for a caller choosing how to run it
    /// (times it would refuse count as no gap).
    pub fn gap_steps(&self, times: &[f64]) -> f64 {
        self.states
            .iter()
            .zip(times)
            .map(|(st, t)| {
                let gap = st.last_time_s.map_or(0.0, |t0| t - t0);
                match (0.0..=MAX_UPDATE_GAP_S).contains(&gap) {
                    true => (gap / PREFILTER_STEP_S).ceil(),
                    false => 0.0,
                }
            })
            .sum()
    }

    /// The checks of [`Self::act`], before any controller moves.
    fn check_act(
        &self,
        measured: &[State],
        commands: &[[f64; 4]],
        times: &[f64],
    ) -> CoreResult<()> {
        let n = self.states.len();
        for (field, len) in [
            ("measured", measured.len()),
            ("commands", commands.len()),
            ("times", times.len()),
        ] {
            if len != n {
                return Err(CoreError::config(
                    field,
                    format!("expected {n} rows (one per controller), got {len}"),
                ));
            }
        }
        for (i, ((x, c), t)) in measured.iter().zip(commands).zip(times).enumerate() {
            // The simulator's own ranges: a state beyond them (or a NaN) would enter
            // the prefilter and integrator states and pin that controller's inputs
            // at their limits until its next reset.
            if let Some(&v) = x
                .iter()
                .find(|v| !crate::sim::within(**v, crate::sim::STATE_MAX))
            {
                return Err(CoreError::InvalidInput {
                    field: "measured".to_string(),
                    vehicle: i,
                    value: v,
                    allowed: "finite, |value| <= 1e9 (m, rad, m/s, rad/s)",
                });
            }
            check_command("commands", i, c)?;
            if !t.is_finite() {
                return Err(CoreError::InvalidInput {
                    field: "times".to_string(),
                    vehicle: i,
                    value: *t,
                    allowed: "finite values",
                });
            }
            // The prefilters integrate across the gap in <= 10 ms steps: a gap that
            // runs backwards, or one of years, is a caller's mistake, not a wait.
            let gap = self.states[i].last_time_s.map_or(0.0, |t0| t - t0);
            if !(0.0..=MAX_UPDATE_GAP_S).contains(&gap) {
                return Err(CoreError::InvalidInput {
                    field: "times (gap since the controller's last update, s)".to_string(),
                    vehicle: i,
                    value: gap,
                    allowed: "[0, 1e4] s: times must not decrease, nor jump by more than 1e4 s",
                });
            }
        }
        Ok(())
    }
}
