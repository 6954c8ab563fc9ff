//! A batch of independent vehicles stepped together, in parallel over
//! vehicles ([`crate::workers`]), and (`step`, `advance_time` with the default
//! integrator) in SIMD lockstep groups of up to 8 vehicles (4 on AVX2-only
//! CPUs; [`crate::lockstep`]; recorded steps go one vehicle at a time). Each
//! vehicle is integrated by exactly the same sequential arithmetic whatever the
//! batch size, grouping or thread count, so results are bit-identical for a
//! vehicle alone, inside any batch, on any number of threads.

use crate::dynamics::State;
use crate::error::{CoreError, CoreResult, try_vec};
use crate::lockstep::{MIN_GROUP, advance_vehicles, task_size};
use crate::params::VehicleParams;
use crate::sim::{
    Divergence, SimConfig, Until, Vehicle, check_carrier, check_state, validate_inputs,
};
use crate::workers::Workers;

/// Many vehicles, each with its own parameters, inputs, carrier and state.
#[derive(Debug)]
pub struct Batch {
    vehicles: Vec<Vehicle>,
    cfg: SimConfig,
    workers: Workers,
}

impl Batch {
    /// A batch with one vehicle per parameter set, all at `initial` state.
    /// `threads`: `Some(1)` = the calling thread, `Some(n)` = the caller and
    /// n − 1 helpers, `None` = one thread per core ([`Workers`]).
    pub fn new(
        params: &[VehicleParams],
        initial: State,
        cfg: SimConfig,
        threads: Option<usize>,
    ) -> CoreResult<Self> {
        cfg.validate()?;
        if params.is_empty() {
            return Err(CoreError::config(
                "num_vehicles",
                "a batch needs at least one vehicle",
            ));
        }
        let mut vehicles = try_vec(params.len(), "num_vehicles")?;
        for p in params {
            vehicles.push(Vehicle::new(*p, initial)?);
        }
        let workers = Workers::new(threads)?;
        Ok(Self {
            vehicles,
            cfg,
            workers,
        })
    }

    /// Number of vehicles.
    pub fn len(&self) -> usize {
        self.vehicles.len()
    }

    /// Always false: a batch has at least one vehicle.
    pub fn is_empty(&self) -> bool {
        self.vehicles.is_empty()
    }

    /// The options every vehicle is integrated with.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// The vehicles (read-only).
    pub fn vehicles(&self) -> &[Vehicle] {
        &self.vehicles
    }

    /// One vehicle (read-only).
    pub fn vehicle(&self, i: usize) -> Option<&Vehicle> {
        self.vehicles.get(i)
    }

    fn check_len(&self, field: &str, n: usize) -> CoreResult<()> {
        if n == self.vehicles.len() {
            Ok(())
        } else {
            Err(CoreError::config(
                field,
                format!(
                    "expected {} rows (one per vehicle), got {n}",
                    self.vehicles.len()
                ),
            ))
        }
    }

    /// Set every vehicle's inputs [uRW, uLW, aRW1, aLW1, aRW2, aLW2]; all rows are
    /// validated before any is applied, so a bad row changes nothing.
    pub fn set_inputs(&mut self, inputs: &[[f64; 6]]) -> CoreResult<()> {
        self.check_len("inputs", inputs.len())?;
        for (i, row) in inputs.iter().enumerate() {
            validate_inputs(i, row)?;
        }
        // Each vehicle's struct is a cache miss in a large batch: spread them over
        // the threads, in the groups the next step gives each thread.
        let size = task_size(self.vehicles.len());
        self.workers
            .for_each_chunk(&mut self.vehicles, size, |k, group| {
                for (v, row) in group.iter_mut().zip(&inputs[k * size..]) {
                    v.set_validated_inputs(row);
                }
            });
        Ok(())
    }

    /// Set every vehicle's carrier frequency ω0 (rad/s); validated first.
    pub fn set_carriers(&mut self, carriers_rad_s: &[f64]) -> CoreResult<()> {
        self.check_len("carrier_rad_s", carriers_rad_s.len())?;
        for (i, &w) in carriers_rad_s.iter().enumerate() {
            check_carrier(i, w)?;
        }
        for (v, &w) in self.vehicles.iter_mut().zip(carriers_rad_s) {
            v.set_carrier(w)?;
        }
        Ok(())
    }

    /// Overwrite every vehicle's state (time and phases unchanged); validated first.
    pub fn set_states(&mut self, states: &[State]) -> CoreResult<()> {
        self.check_len("states", states.len())?;
        for (i, x) in states.iter().enumerate() {
            check_state(i, x)?;
        }
        for (v, x) in self.vehicles.iter_mut().zip(states) {
            v.set_state(*x)?;
        }
        Ok(())
    }

    /// Reset vehicle `i` to `state` at time 0 with both wings at λ = 0.
    pub fn reset_vehicle(&mut self, i: usize, state: State) -> CoreResult<()> {
        let n = self.vehicles.len();
        let v = self.vehicles.get_mut(i).ok_or_else(|| {
            CoreError::config("index", format!("vehicle index {i} out of range [0, {n})"))
        })?;
        check_state(i, &state)?;
        v.reset(state)
    }

    /// Replace vehicle `i`'s parameters.
    pub fn set_vehicle_params(&mut self, i: usize, params: VehicleParams) -> CoreResult<()> {
        let n = self.vehicles.len();
        let v = self.vehicles.get_mut(i).ok_or_else(|| {
            CoreError::config("index", format!("vehicle index {i} out of range [0, {n})"))
        })?;
        v.set_params(params)
    }

    /// Advance every vehicle until `until(vehicle)`, in parallel over groups
    /// of up to [`crate::lockstep::LANES`] (each a lockstep group where the
    /// integrator allows).
    fn advance_all<U: Fn(&Vehicle) -> Until + Sync + Send>(&mut self, until: U) {
        self.advance_each(|_, v| until(v));
    }

    /// As [`Batch::advance_all`], `until(i, vehicle)` with the vehicle's index.
    fn advance_each<U: Fn(usize, &Vehicle) -> Until + Sync + Send>(&mut self, until: U) {
        let cfg = self.cfg;
        let vehicles = &mut self.vehicles;
        // A few vehicles' work is not worth waking a pool for (same arithmetic).
        if vehicles.len() < MIN_GROUP {
            advance_vehicles(vehicles, &cfg, until);
            return;
        }
        let size = task_size(vehicles.len());
        self.workers.for_each_chunk(vehicles, size, |k, group| {
            advance_vehicles(group, &cfg, |i, v| until(k * size + i, v));
        });
    }

    /// One piece of an advance to per-vehicle end times `t_end_s` (s): a vehicle
    /// more than `cycles` + 1 right-wing cycles from its end time flies `cycles`
    /// of them, the others fly to their end time. Returns true once every
    /// vehicle has been sent to its end time, i.e. the advance is complete.
    /// Pieces repeated until then give bit for bit the flight of one
    /// `Until::Time` advance, since a piece ends at a right-wing cycle end, which
    /// that flight passes as an interval end too (tested). Lets a caller check
    /// for interrupts between pieces of a long advance.
    pub fn advance_time_piece(&mut self, t_end_s: &[f64], cycles: u64) -> CoreResult<bool> {
        if t_end_s.len() != self.vehicles.len() {
            return Err(CoreError::config(
                "t_end_s",
                format!(
                    "expected {} end times (one per vehicle), got {}",
                    self.vehicles.len(),
                    t_end_s.len()
                ),
            ));
        }
        let far = |i: usize, v: &Vehicle| {
            v.divergence().is_none()
                && t_end_s[i] - v.time_s() > v.right_cycles_time_bound_s(cycles)
        };
        let done = !self.vehicles.iter().enumerate().any(|(i, v)| far(i, v));
        self.advance_each(|i, v| {
            if far(i, v) {
                Until::RightCycles(cycles)
            } else {
                Until::Time(t_end_s[i])
            }
        });
        Ok(done)
    }

    /// Advance every vehicle by `k` cycles of its right wing.
    pub fn step(&mut self, k: u64) {
        self.advance_all(|_| Until::RightCycles(k));
    }

    /// Advance every vehicle by `duration_s` seconds of flight.
    pub fn advance_time(&mut self, duration_s: f64) -> CoreResult<()> {
        let t_end = self.end_times(duration_s)?;
        self.advance_each(|i, _| Until::Time(t_end[i]));
        Ok(())
    }

    /// Each vehicle's time (s) after an advance by `duration_s` seconds.
    pub fn end_times(&self, duration_s: f64) -> CoreResult<Vec<f64>> {
        if !(duration_s.is_finite() && (0.0..=crate::sim::MAX_FLIGHT_S).contains(&duration_s)) {
            return Err(CoreError::config(
                "duration_s",
                format!(
                    "must be finite and in [0, 1e4] s, got {}",
                    crate::error::show(duration_s)
                ),
            ));
        }
        Ok(self
            .vehicles
            .iter()
            .map(|v| v.time_s() + duration_s)
            .collect())
    }

    /// Advance every vehicle by `k` right-wing cycles, sampling the state at
    /// `samples_per_beat` equally spaced right-wing phases of every cycle.
    /// Returns per vehicle the (time, state) samples, interpolated inside the
    /// RK4 steps (cubic Hermite), so the trajectory itself is bit-identical to
    /// [`Batch::step`].
    pub fn step_recorded(
        &mut self,
        k: u64,
        samples_per_beat: u32,
    ) -> CoreResult<Vec<Vec<(f64, State)>>> {
        if !(1..=4096).contains(&samples_per_beat) {
            return Err(CoreError::config(
                "samples_per_beat",
                format!("must be in [1, 4096], got {samples_per_beat}"),
            ));
        }
        let cfg = self.cfg;
        // Every buffer is reserved before any vehicle moves: a recording too large
        // for memory is an error that leaves the batch as it was, not an abort.
        let per_vehicle = usize::try_from(k)
            .ok()
            .and_then(|k| k.checked_mul(samples_per_beat as usize))
            .and_then(|m| m.checked_add(1))
            .ok_or_else(|| CoreError::OutOfMemory {
                field: "samples".to_string(),
                bytes: usize::MAX,
                available: None,
            })?;
        // (Each vehicle's buffer is small; together they may not be.)
        let sample = std::mem::size_of::<(f64, State)>();
        crate::error::ensure_memory(
            per_vehicle
                .saturating_mul(sample)
                .saturating_mul(self.vehicles.len()),
            "samples",
        )?;
        let mut out: Vec<Vec<(f64, State)>> = try_vec(self.vehicles.len(), "samples")?;
        for _ in 0..self.vehicles.len() {
            out.push(try_vec(per_vehicle, "samples")?);
        }
        let mut pairs: Vec<_> = self.vehicles.iter_mut().zip(out.iter_mut()).collect();
        self.workers.for_each_chunk(&mut pairs, 1, |_, pair| {
            for (v, o) in pair {
                v.advance_into(&cfg, Until::RightCycles(k), Some(samples_per_beat), o);
            }
        });
        Ok(out)
    }

    /// Copy all states into `out` (row-major N×12).
    pub fn write_states(&self, out: &mut [f64]) {
        for (row, v) in out.chunks_exact_mut(12).zip(&self.vehicles) {
            row.copy_from_slice(v.state());
        }
    }

    /// Per vehicle, the divergence reason if it stopped.
    pub fn divergences(&self) -> Vec<Option<Divergence>> {
        self.vehicles.iter().map(|v| v.divergence()).collect()
    }
}
