//! Closed-loop flights of the thesis controller: reference schedules (the
//! chapter-7 mission and user waypoints), measurement, the per-vehicle loop, and
//! tracking metrics. Each flight is independent, so a batch of flights runs in
//! parallel and bit-identically for any thread count.

use crate::cancel::{Cancel, NEVER};
use crate::control::{
    Command, ControlOutput, ControllerDesign, ControllerState, Measurement, Timing,
};
use crate::dynamics::State;
use crate::error::{CoreError, CoreResult, ensure_memory, try_vec};
use crate::limit_cycle::checked_hover_limit_cycle;
use crate::params::VehicleParams;
use crate::sim::{SimConfig, Until, Vehicle};
use crate::wingbeat::Wing;

/// Largest command magnitude a [`Schedule`] accepts (m for positions, rad for
/// the heading): far beyond any flight, small enough that errors stay finite.
pub const COMMAND_MAX: f64 = 1.0e6;

/// Piecewise-constant commands into the prefilters: `(t_s, [x_d, y_d, z_d, φ_d])`,
/// each held from its time until the next.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    points: Vec<(f64, Command)>,
}

/// The reconstructed chapter-7 mission (model-notes; Figs. 7.1–7.3), 120 s.
pub const THESIS_MISSION: [(f64, Command); 7] = [
    (0.0, [0.0, 0.0, 0.0, 0.0]),
    (5.0, [0.0, 0.0, 0.0, -0.3]),
    (20.0, [1.0, 0.0, 0.0, -0.3]),
    (40.0, [1.0, 1.0, 0.0, 0.0]),
    (60.0, [1.0, 2.0, 0.5, 0.15]),
    (80.0, [1.0, 2.0, 0.5, -0.2]),
    (90.0, [0.0, 2.0, 0.5, -0.2]),
];

/// Duration of the thesis mission (s).
pub const THESIS_MISSION_DURATION_S: f64 = 120.0;

impl Schedule {
    /// A schedule from points sorted by time, the first at t = 0; all finite,
    /// commands within ±[`COMMAND_MAX`].
    pub fn new(points: Vec<(f64, Command)>) -> CoreResult<Self> {
        if points.is_empty() || points[0].0 != 0.0 {
            return Err(CoreError::config(
                "schedule",
                "needs at least one point and the first at t = 0",
            ));
        }
        for (i, (t, c)) in points.iter().enumerate() {
            if !t.is_finite() || c.iter().any(|&v| !crate::sim::within(v, COMMAND_MAX)) {
                return Err(CoreError::config(
                    "schedule",
                    format!(
                        "point {i} must be finite with |x_d|, |y_d|, |z_d| (m) and |phi_d| (rad) <= {COMMAND_MAX:e}"
                    ),
                ));
            }
            if i > 0 && *t <= points[i - 1].0 {
                return Err(CoreError::config(
                    "schedule",
                    format!("times must increase (point {i})"),
                ));
            }
            if c[3].abs() > 1.5 {
                return Err(CoreError::config(
                    "schedule",
                    format!("point {i}: |phi_d| must be <= 1.5 rad"),
                ));
            }
        }
        Ok(Self { points })
    }

    /// The thesis mission.
    pub fn thesis_mission() -> Self {
        Self {
            points: THESIS_MISSION.to_vec(),
        }
    }

    /// The command active at time `t_s`.
    pub fn command_at(&self, t_s: f64) -> Command {
        let mut cmd = self.points[0].1;
        for (t, c) in &self.points {
            if *t <= t_s {
                cmd = *c;
            } else {
                break;
            }
        }
        cmd
    }

    /// The points.
    pub fn points(&self) -> &[(f64, Command)] {
        &self.points
    }
}

/// The state the controller sees at an update of `wing`'s cycle start; `None`
/// for a beat-mean measurement before the first completed beat (the controller
/// then holds trim inputs for that beat rather than react to the within-beat
/// limit cycle).
pub fn measure(vehicle: &Vehicle, wing: Wing, mode: Measurement) -> Option<State> {
    let now = *vehicle.state();
    match (mode, vehicle.last_cycle_mean(wing)) {
        (Measurement::Instantaneous, _) => Some(now),
        (_, None) => None,
        (Measurement::BeatMean, Some(mean)) => Some(mean),
        (Measurement::LagCompensated, Some(mean)) => {
            // The beat mean lags the cycle start by half a beat: add half the
            // state increment over that beat.
            let start = vehicle.last_cycle_start_state(wing);
            Some(std::array::from_fn(|k| mean[k] + 0.5 * (now[k] - start[k])))
        }
    }
}

/// When a flight counts as lost (besides a simulator divergence).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossCriteria {
    /// |position − reference| above this (m).
    pub max_position_error_m: f64,
    /// |θ| above this (rad).
    pub max_pitch_rad: f64,
}

impl Default for LossCriteria {
    fn default() -> Self {
        Self {
            max_position_error_m: 2.0,
            max_pitch_rad: 1.0,
        }
    }
}

/// One closed-loop flight.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightSpec {
    /// The true vehicle.
    pub plant: VehicleParams,
    /// The controller (its own design model, carrier and gains).
    pub controller: ControllerDesign,
    /// Integrator and load model.
    pub sim: SimConfig,
    /// Commands.
    pub schedule: Schedule,
    /// Flight time (s).
    pub duration_s: f64,
    /// Initial state; `None` = the plant's hover limit cycle at its own ω*.
    pub initial_state: Option<State>,
    /// Loss criteria.
    pub loss: LossCriteria,
    /// Keep the per-update time histories.
    pub record: bool,
}

impl FlightSpec {
    /// Controller updates the flight is expected to make: one per right-wing
    /// cycle (right-wing timing) or per cycle of either wing (per-wing). The
    /// wings beat near the plant's hover frequency whatever the controller's
    /// carrier (its phase rates make up the difference), so the faster of the
    /// two sets the count, with 10 % for the manoeuvres.
    pub fn expected_updates(&self) -> usize {
        let per_cycle = match self.controller.config.timing {
            Timing::RightWing => 1.0,
            Timing::PerWing => 2.0,
        };
        // (A duration that `fly` refuses counts as no updates.)
        if !(self.duration_s > 0.0 && self.duration_s <= crate::sim::MAX_FLIGHT_S) {
            return 0;
        }
        let rate_rad_s = self
            .controller
            .carrier_rad_s
            .max(self.plant.omega_star_rad_s());
        let cycles = self.duration_s * rate_rad_s / std::f64::consts::TAU;
        // (A float-to-integer cast saturates.)
        ((1.1 * per_cycle * cycles).ceil() as usize).saturating_add(2)
    }

    /// Bytes of the time histories the flight is expected to keep (0 if not recorded).
    pub fn expected_log_bytes(&self) -> usize {
        if self.record {
            self.expected_updates()
                .saturating_mul(FlightLog::ENTRY_BYTES)
        } else {
            0
        }
    }
}

/// Per-update time histories of a flight.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FlightLog {
    /// Update times (s).
    pub time_s: Vec<f64>,
    /// True state at each update (cycle start).
    pub state: Vec<State>,
    /// The state the controller measured.
    pub measured: Vec<State>,
    /// Commands into the prefilters.
    pub command: Vec<Command>,
    /// Controller outputs (inputs, errors, references, virtual inputs).
    pub output: Vec<ControlOutput>,
}

impl FlightLog {
    /// Bytes one update adds to the log.
    pub const ENTRY_BYTES: usize = std::mem::size_of::<f64>()
        + 2 * std::mem::size_of::<State>()
        + std::mem::size_of::<Command>()
        + std::mem::size_of::<ControlOutput>();

    /// An empty log with room for `updates` entries, or `OutOfMemory` (not an
    /// abort of the process as the log grows). [`FlightSpec::expected_updates`]
    /// covers the flights measured; one whose phase rates sit near their limits
    /// can beat up to ~2× faster, and its log then grows as a `Vec` does.
    fn with_room(updates: usize) -> CoreResult<Self> {
        ensure_memory(updates.saturating_mul(Self::ENTRY_BYTES), "record")?;
        Ok(Self {
            time_s: try_vec(updates, "record")?,
            state: try_vec(updates, "record")?,
            measured: try_vec(updates, "record")?,
            command: try_vec(updates, "record")?,
            output: try_vec(updates, "record")?,
        })
    }
}

/// Summary of a flight.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightMetrics {
    /// Max |error| of [x, y, z, φ] (true state − reference) over the flight.
    pub max_abs_error: [f64; 4],
    /// RMS error of [x, y, z, φ].
    pub rms_error: [f64; 4],
    /// Max |θ| (rad).
    pub max_abs_pitch_rad: f64,
    /// Time the flight was lost, if it was (s).
    pub lost_at_s: Option<f64>,
    /// Why: "diverged", "position_error", "pitch".
    pub lost_reason: Option<&'static str>,
    /// Min and max of each applied input.
    pub input_min: [f64; 6],
    /// Max of each applied input.
    pub input_max: [f64; 6],
    /// Mean of each applied input over the flight.
    pub input_mean: [f64; 6],
    /// Fraction of updates with a clipped input.
    pub saturation_fraction: f64,
    /// Number of controller updates.
    pub updates: usize,
    /// Flight time actually flown (s).
    pub flown_s: f64,
}

/// Result of a flight.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightResult {
    /// Summary.
    pub metrics: FlightMetrics,
    /// Time histories (if recorded).
    pub log: Option<FlightLog>,
}

/// Fly one closed-loop flight.
pub fn fly(spec: &FlightSpec) -> CoreResult<FlightResult> {
    fly_with(spec, &NEVER)
}

/// [`fly`], stopping with [`CoreError::Cancelled`] at the first wingbeat after
/// `cancel` is set.
pub fn fly_with(spec: &FlightSpec, cancel: &Cancel) -> CoreResult<FlightResult> {
    cancel.check()?;
    spec.sim.validate()?;
    if !(spec.duration_s.is_finite()
        && spec.duration_s > 0.0
        && spec.duration_s <= crate::sim::MAX_FLIGHT_S)
    {
        return Err(CoreError::config(
            "duration_s",
            format!(
                "must be finite and in (0, 1e4] s, got {}",
                crate::error::show(spec.duration_s)
            ),
        ));
    }
    let x0 = match spec.initial_state {
        Some(x) => x,
        None => checked_hover_limit_cycle(
            &spec.plant,
            spec.plant.omega_star_rad_s(),
            spec.sim.stroke_rule,
        )?,
    };
    let mut vehicle = Vehicle::new(spec.plant, x0)?;
    let ctrl = &spec.controller;
    vehicle.set_carrier(ctrl.carrier_rad_s)?;
    let mut st = ControllerState::default();
    let first_cmd = spec.schedule.command_at(0.0);
    st.prefilter = crate::control::PrefilterState::at_rest(&first_cmd);
    let mut log = match spec.record {
        true => Some(FlightLog::with_room(spec.expected_updates())?),
        false => None,
    };
    let mut acc = Accumulator::default();
    let mut lost: Option<(f64, &'static str)> = None;
    let mut wing = Wing::Right;
    loop {
        let t = vehicle.time_s();
        if t >= spec.duration_s - 1e-12 {
            break;
        }
        cancel.check()?;
        let cmd = spec.schedule.command_at(t);
        let truth = *vehicle.state();
        let Some(measured) = measure(&vehicle, wing, ctrl.config.measurement) else {
            // First beat of a beat-mean measurement: fly trim, collect the mean.
            vehicle.set_inputs(&crate::cdm::TRIM_INPUTS)?;
            vehicle.advance(&spec.sim, Until::RightCycles(1), None);
            // (A diverged vehicle no longer advances: without this check the
            // loop would wait forever for its first mean.)
            if vehicle.divergence().is_some() {
                lost = Some((vehicle.time_s(), "diverged"));
                break;
            }
            continue;
        };
        let out = ctrl.update(&mut st, &measured, &cmd, t);
        acc.add(&truth, &out);
        if let Some(l) = log.as_mut() {
            l.time_s.push(t);
            l.state.push(truth);
            l.measured.push(measured);
            l.command.push(cmd);
            l.output.push(out);
        }
        let pos_err = acc.last_position_error;
        if pos_err > spec.loss.max_position_error_m {
            lost = Some((t, "position_error"));
            break;
        }
        if truth[4].abs() > spec.loss.max_pitch_rad {
            lost = Some((t, "pitch"));
            break;
        }
        vehicle.set_inputs(&out.inputs)?;
        let until = match ctrl.config.timing {
            Timing::RightWing => Until::RightCycles(1),
            Timing::PerWing => Until::NextCycleStart,
        };
        vehicle.advance(&spec.sim, until, None);
        if vehicle.divergence().is_some() {
            lost = Some((vehicle.time_s(), "diverged"));
            break;
        }
        let wrapped = vehicle.last_wrapped();
        wing = if wrapped[0] || !wrapped[1] {
            Wing::Right
        } else {
            Wing::Left
        };
    }
    Ok(FlightResult {
        metrics: acc.finish(lost, vehicle.time_s()),
        log,
    })
}

/// Fly many flights in parallel (`threads` as for [`crate::workers::Workers`]).
pub fn fly_all(specs: &[FlightSpec], threads: Option<usize>) -> CoreResult<Vec<FlightResult>> {
    fly_each(specs, threads)?.into_iter().collect()
}

/// [`fly_all`], with each flight's own outcome (so a caller can say which failed).
/// Refuses flights whose logs together would not fit in the available memory
/// (`OutOfMemory` naming `record`) before flying any.
pub fn fly_each(
    specs: &[FlightSpec],
    threads: Option<usize>,
) -> CoreResult<Vec<CoreResult<FlightResult>>> {
    let workers = crate::workers::Workers::new(threads)?;
    fly_each_on(&workers, specs, &NEVER)
}

/// [`fly_each`] on the given workers (a caller flying many pieces keeps one
/// pool). Once `cancel` is set, the flights stop at their next wingbeat and
/// this returns [`CoreError::Cancelled`].
pub fn fly_each_on(
    workers: &crate::workers::Workers,
    specs: &[FlightSpec],
    cancel: &Cancel,
) -> CoreResult<Vec<CoreResult<FlightResult>>> {
    let log_bytes = specs
        .iter()
        .fold(0usize, |b, s| b.saturating_add(s.expected_log_bytes()));
    ensure_memory(log_bytes, "record")?;
    let results = workers.map(specs, |s| fly_with(s, cancel));
    cancel.check()?;
    Ok(results)
}

#[derive(Default)]
struct Accumulator {
    n: usize,
    max_abs: [f64; 4],
    sum_sq: [f64; 4],
    max_pitch: f64,
    input_min: [f64; 6],
    input_max: [f64; 6],
    input_sum: [f64; 6],
    saturated: usize,
    last_position_error: f64,
}

impl Accumulator {
    fn add(&mut self, truth: &State, out: &ControlOutput) {
        let err = [
            truth[0] - out.reference[0],
            truth[1] - out.reference[1],
            truth[2] - out.reference[2],
            truth[3] - out.reference[3],
        ];
        if self.n == 0 {
            self.input_min = out.inputs;
            self.input_max = out.inputs;
        }
        for ((m, s), e) in self.max_abs.iter_mut().zip(&mut self.sum_sq).zip(err) {
            *m = m.max(e.abs());
            *s += e * e;
        }
        for k in 0..6 {
            self.input_min[k] = self.input_min[k].min(out.inputs[k]);
            self.input_max[k] = self.input_max[k].max(out.inputs[k]);
            self.input_sum[k] += out.inputs[k];
        }
        self.max_pitch = self.max_pitch.max(truth[4].abs());
        self.saturated += usize::from(out.saturated);
        self.last_position_error = (err[0] * err[0] + err[1] * err[1] + err[2] * err[2]).sqrt();
        self.n += 1;
    }

    fn finish(self, lost: Option<(f64, &'static str)>, flown_s: f64) -> FlightMetrics {
        let n = self.n.max(1) as f64;
        FlightMetrics {
            max_abs_error: self.max_abs,
            rms_error: self.sum_sq.map(|s| (s / n).sqrt()),
            max_abs_pitch_rad: self.max_pitch,
            lost_at_s: lost.map(|l| l.0),
            lost_reason: lost.map(|l| l.1),
            input_min: self.input_min,
            input_max: self.input_max,
            input_mean: self.input_sum.map(|s| s / n),
            saturation_fraction: self.saturated as f64 / n,
            updates: self.n,
            flown_s,
        }
    }
}
