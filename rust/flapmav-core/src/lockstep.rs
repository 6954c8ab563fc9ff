//! Several vehicles integrated in lockstep, one per SIMD lane.
//!
//! Each lane follows its own vehicle's interval plan (its own segment
//! boundaries, step count and step length): the planning and bookkeeping
//! between intervals are the scalar [`Vehicle`] methods, and the steps of all
//! lanes run together through the impulse-split step on [`Lanes`]. A lane whose
//! interval ends is finished and re-planned while the others go on; a lane with
//! nothing left idles with h = 0 and no motion (its arithmetic is discarded).
//!
//! Every lane performs exactly the scalar path's operations (see
//! [`crate::real`]), so a vehicle's trajectory is bit-identical whether it is
//! integrated alone, in any lane of any group, on any thread.

use std::borrow::BorrowMut;

use crate::aero::AeroCoeffs;
use crate::dynamics::{RigidBody, State};
use crate::real::{Lanes, Real};
use crate::sim::{
    Fidelity, Integrator, Interval, SimConfig, Until, Vehicle, WingNodes, split_step,
    wing_node_loads,
};

/// Vehicles per lockstep group (8 × f64: one AVX-512 register). With AVX2
/// alone a group runs as two groups of 4 (`AVX2_LANES`).
pub const LANES: usize = 8;

/// Lanes per group of the AVX2 code (4 × f64, one register): on an AVX2-only
/// CPU (AMD Zen 3) 8–12 % faster than 8 lanes in two registers (measured).
const AVX2_LANES: usize = 4;

/// Vehicles per parallel task for `n` vehicles: whole lockstep groups, or for
/// fewer than two groups' worth, halves (so both cores of a small batch work).
pub fn task_size(n: usize) -> usize {
    if n >= 2 * LANES {
        LANES
    } else {
        n.div_ceil(2).max(1)
    }
}

/// Smallest group worth running in lockstep: idle lanes cost as much as busy
/// ones, and a group step costs about three scalar steps (measured), so fewer
/// vehicles go one by one.
pub const MIN_GROUP: usize = 4;

/// The per-lane integration state of one group of `L` lanes.
struct Group<const L: usize> {
    x: [Lanes<L>; 12],
    sc: [(Lanes<L>, Lanes<L>); 3],
    integral: [Lanes<L>; 12],
    wings: [WingNodes<Lanes<L>, 3>; 2],
    h: Lanes<L>,
}

impl<const L: usize> Group<L> {
    fn new() -> Self {
        let z = Lanes::<L>::default();
        let wing = WingNodes {
            dir: Lanes::splat(1.0),
            offset: z,
            amp: z,
            amp_omega: z,
            nodes: [(z, Lanes::splat(1.0)); 3],
            stride: (z, Lanes::splat(1.0)),
            back: (z, Lanes::splat(1.0)),
        };
        Self {
            x: [z; 12],
            sc: [(z, Lanes::splat(1.0)); 3],
            integral: [z; 12],
            wings: [wing; 2],
            h: z,
        }
    }

    /// Lane `i` starts interval `iv` of vehicle `v` (the scalar path's setup);
    /// `first`: the lane's first interval of this call (it holds idle values).
    #[inline(always)]
    fn start(&mut self, i: usize, v: &Vehicle, cfg: &SimConfig, iv: &Interval, first: bool) {
        let h = iv.step_s();
        // The lane holds the vehicle's state already: `idle` put it there before
        // the first interval, and `finish_interval` took the lane's end state
        // (a vehicle that diverged stops instead). Its attitude trig may have
        // been re-anchored, so that is written.
        debug_assert_eq!(&self.lane_x(i), v.state());
        for (lsc, (s, c)) in self.sc.iter_mut().zip(v.attitude_sc()) {
            (lsc.0.0[i], lsc.1.0[i]) = (s, c);
        }
        for li in &mut self.integral {
            li.0[i] = 0.0;
        }
        self.h.0[i] = h;
        let nodes = v.wing_nodes(cfg, iv, crate::impulse::RULE3.nodes.map(|c| c * h), h);
        for (k, (lw, w)) in self.wings.iter_mut().zip(&nodes).enumerate() {
            // A wing that goes on in its segment keeps its segment's values
            // (fewer one-lane stores, which hold up the step's vector loads).
            if first || v.wing_starts_segment(k, iv) {
                lw.dir.0[i] = w.dir;
                lw.offset.0[i] = w.offset;
                lw.amp.0[i] = w.amp;
                lw.amp_omega.0[i] = w.amp_omega;
            }
            debug_assert_eq!(
                (lw.dir.0[i], lw.offset.0[i], lw.amp.0[i], lw.amp_omega.0[i]),
                (w.dir, w.offset, w.amp, w.amp_omega)
            );
            (lw.back.0.0[i], lw.back.1.0[i]) = w.back;
            (lw.stride.0.0[i], lw.stride.1.0[i]) = w.stride;
            for (ln, n) in lw.nodes.iter_mut().zip(&w.nodes) {
                (ln.0.0[i], ln.1.0[i]) = *n;
            }
        }
    }

    /// Lane `i` idles at `x`: no step length, no wing motion. Its results are
    /// never read (lanes are independent), so its attitude trig need not match
    /// `x`: zero angles save three library calls.
    fn idle(&mut self, i: usize, x: &State) {
        for ((lx, li), &v) in self.x.iter_mut().zip(&mut self.integral).zip(x) {
            lx.0[i] = v;
            li.0[i] = 0.0;
        }
        for lsc in &mut self.sc {
            (lsc.0.0[i], lsc.1.0[i]) = (0.0, 1.0);
        }
        self.h.0[i] = 0.0;
        for w in &mut self.wings {
            w.amp.0[i] = 0.0;
            w.amp_omega.0[i] = 0.0;
        }
    }

    fn lane_x(&self, i: usize) -> State {
        std::array::from_fn(|j| self.x[j].0[i])
    }

    fn lane_sc(&self, i: usize) -> [(f64, f64); 3] {
        std::array::from_fn(|k| (self.sc[k].0.0[i], self.sc[k].1.0[i]))
    }

    /// Lane `i`'s wings' (sin, cos)(λ − shift) at the current stride's start
    /// (the scalar form of [`WingNodes::stride_start`] on the lane's values:
    /// calling it on the whole lanes and picking lane `i` was 1.5 % slower).
    #[inline(always)]
    fn lane_wing_sc(&self, i: usize) -> [(f64, f64); 2] {
        let one = |w: &WingNodes<Lanes<L>, 3>| {
            let (s, c) = (w.nodes[0].0.0[i], w.nodes[0].1.0[i]);
            let (so, co) = (w.back.0.0[i], w.back.1.0[i]);
            (s.mul_add(co, -(c * so)), c.mul_add(co, s * so))
        };
        [one(&self.wings[0]), one(&self.wings[1])]
    }

    fn lane_integral(&self, i: usize) -> State {
        std::array::from_fn(|j| self.integral[j].0[i])
    }
}

/// Whether `cfg` runs in lockstep: the impulse-split integrator with
/// blade-element loads (the default; the others go one vehicle at a time).
pub fn lockstep_applies(cfg: &SimConfig) -> bool {
    cfg.integrator == Integrator::ImpulseRk4 && cfg.fidelity == Fidelity::BladeElement
}

/// Advance vehicle i of `vehicles` until `until(i, vehicle)`, in lockstep
/// groups of [`LANES`] where [`lockstep_applies`] (groups of fewer than
/// [`MIN_GROUP`] and other integrators one by one); either way the result
/// equals [`Vehicle::advance`] on each, bit for bit.
pub fn advance_vehicles<B: BorrowMut<Vehicle>>(
    vehicles: &mut [B],
    cfg: &SimConfig,
    until: impl Fn(usize, &Vehicle) -> Until,
) {
    for (k, group) in vehicles.chunks_mut(LANES).enumerate() {
        if lockstep_applies(cfg) && group.len() >= MIN_GROUP {
            advance_group(group, cfg, |i, v| until(k * LANES + i, v));
        } else {
            for (i, b) in group.iter_mut().enumerate() {
                let v = b.borrow_mut();
                let u = until(k * LANES + i, v);
                v.advance(cfg, u, None);
            }
        }
    }
}

/// The compiled versions of the lane code (see [`advance_group`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
enum LaneCode {
    Avx512,
    Avx2,
    Baseline,
}

impl LaneCode {
    /// The widest version this CPU runs.
    fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f") && has!("fma") {
                return Self::Avx512;
            }
            if has!("avx2") && has!("fma") {
                return Self::Avx2;
            }
        }
        Self::Baseline
    }
}

/// Which compiled version of the lane code [`advance_vehicles`] runs on this
/// CPU, and its lanes per group (for benchmark reports).
pub fn lane_code() -> &'static str {
    match LaneCode::detect() {
        LaneCode::Avx512 => "AVX-512F + FMA, 8 lanes",
        LaneCode::Avx2 => "AVX2 + FMA, 4 lanes",
        LaneCode::Baseline => "baseline, 8 lanes",
    }
}

/// Advance each of `vehicles` (1 to [`LANES`]; impulse-split integrator,
/// blade-element loads) until its own `until(i, vehicle)`.
///
/// The lane arithmetic is compiled three times: for the build's baseline
/// target and, on x86-64, with AVX2 + FMA (4 f64 per instruction; the group
/// as two groups of [`AVX2_LANES`]) and with AVX-512F + FMA (the group's 8
/// lanes in one register), the widest the CPU has chosen at run time. Every
/// multiply–add that fuses is written as `mul_add` (IEEE fused, the same bits
/// in hardware and in the baseline's library call) and nothing else fuses, so
/// all three give the same bits.
fn advance_group<B: BorrowMut<Vehicle>>(
    vehicles: &mut [B],
    cfg: &SimConfig,
    until: impl Fn(usize, &Vehicle) -> Until,
) {
    match LaneCode::detect() {
        // SAFETY: the function enables only AVX-512F and FMA (and the AVX2 and
        // AVX they imply), which `detect` just found the CPU to have.
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        LaneCode::Avx512 => unsafe { advance_group_avx512(vehicles, cfg, until) },
        // SAFETY: the function enables only AVX2 and FMA (and the AVX they
        // imply), which `detect` just found the CPU to have.
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        LaneCode::Avx2 => unsafe { advance_group_avx2(vehicles, cfg, until) },
        _ => advance_group_lanes::<LANES, B>(vehicles, cfg, until),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn advance_group_avx512<B: BorrowMut<Vehicle>>(
    vehicles: &mut [B],
    cfg: &SimConfig,
    until: impl Fn(usize, &Vehicle) -> Until,
) {
    advance_group_lanes::<LANES, B>(vehicles, cfg, until);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn advance_group_avx2<B: BorrowMut<Vehicle>>(
    vehicles: &mut [B],
    cfg: &SimConfig,
    until: impl Fn(usize, &Vehicle) -> Until,
) {
    for (k, sub) in vehicles.chunks_mut(AVX2_LANES).enumerate() {
        advance_group_lanes::<AVX2_LANES, B>(sub, cfg, |i, v| until(k * AVX2_LANES + i, v));
    }
}

#[inline(always)]
fn advance_group_lanes<const L: usize, B: BorrowMut<Vehicle>>(
    vehicles: &mut [B],
    cfg: &SimConfig,
    until: impl Fn(usize, &Vehicle) -> Until,
) {
    let n = vehicles.len();
    assert!((1..=L).contains(&n), "a group holds 1 to {L} vehicles");
    prefetch_vehicles(vehicles);
    let lane = |i: usize| vehicles[i.min(n - 1)].borrow();
    let body = RigidBody::<Lanes<L>>::from_lanes(|i| *lane(i).body());
    let coeffs = AeroCoeffs::<Lanes<L>>::from_lanes(|i| *lane(i).coeffs());
    let mut g = Group::<L>::new();
    let mut untils = [Until::RightCycles(0); L];
    let mut starts = [0u64; L];
    let mut plans: [Option<Interval>; L] = [None; L];
    let mut left = [0u32; L];
    // Lanes that have not started an interval yet (they hold idle values).
    let mut fresh = [true; L];
    // Lanes beyond the group's vehicles idle throughout.
    let mut done: [bool; L] = std::array::from_fn(|i| i >= n);
    for i in 0..L {
        g.idle(i, lane(i).state());
    }
    for (i, b) in vehicles.iter_mut().enumerate() {
        let v = b.borrow_mut();
        untils[i] = until(i, v);
        starts[i] = v.begin_advance();
    }
    loop {
        // The lanes whose interval ended, as a bit mask (one branch per lane
        // that has work, not one per lane and step).
        let mut due = (0..n).fold(0u32, |m, i| m | (u32::from(!done[i] & (left[i] == 0)) << i));
        while due != 0 {
            let i = due.trailing_zeros() as usize;
            due &= due - 1;
            let v = vehicles[i].borrow_mut();
            if let Some(iv) = plans[i].take() {
                v.finish_interval(
                    &iv,
                    g.lane_x(i),
                    g.lane_sc(i),
                    &g.lane_integral(i),
                    Some(g.lane_wing_sc(i)),
                    untils[i],
                );
            }
            match v.plan_interval(cfg, untils[i], starts[i]) {
                Some(iv) => {
                    g.start(i, v, cfg, &iv, fresh[i]);
                    fresh[i] = false;
                    left[i] = iv.n;
                    plans[i] = Some(iv);
                }
                None => {
                    g.idle(i, v.state());
                    done[i] = true;
                }
            }
        }
        if done.iter().all(|&d| d) {
            break;
        }
        let loads = wing_node_loads(&coeffs, &mut g.wings);
        split_step(&body, &loads, g.h, &mut g.x, &mut g.sc, &mut g.integral);
        for l in &mut left {
            *l = l.saturating_sub(1);
        }
    }
}

/// Ask for every cache line of the group's vehicles at once, so that in a
/// batch larger than the caches their misses overlap instead of coming one
/// by one as the bookkeeping first touches each field.
#[inline(always)]
fn prefetch_vehicles<B: BorrowMut<Vehicle>>(vehicles: &[B]) {
    #[cfg(not(target_arch = "x86_64"))]
    let _ = vehicles;
    #[cfg(target_arch = "x86_64")]
    for b in vehicles {
        let v: &Vehicle = b.borrow();
        let p = std::ptr::from_ref(v).cast::<i8>();
        for off in (0..std::mem::size_of::<Vehicle>()).step_by(64) {
            // SAFETY: a prefetch is a hint that never faults and reads nothing
            // into the program; the address is inside `v`.
            #[allow(unsafe_code)]
            unsafe {
                std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.add(off));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::limit_cycle::hover_limit_cycle;
    use crate::params::VehicleParams;
    use crate::wingbeat::StrokeRule;

    /// Lockstep groups of every size reproduce the scalar path bit for bit,
    /// with different parameters, patch widths and inputs per lane (so the
    /// lanes' segment boundaries and step counts differ), for both stops.
    #[test]
    fn groups_equal_scalar_bit_for_bit() {
        let base = VehicleParams::nominal();
        let x0 = hover_limit_cycle(&base, base.omega_star_rad_s(), StrokeRule::Physical);
        let cfg = SimConfig::default();
        let make = |i: usize| {
            let mut p = base;
            p.mass_kg *= 1.0 + 0.03 * i as f64;
            p.patch_width_rad = [0.0, 0.05, 0.1, 0.2][i % 4];
            let mut v = Vehicle::new(p, x0).expect("vehicle");
            let s = (i as f64 * 0.7).sin();
            v.set_inputs(&[0.05 * s, -0.04 * s, 0.5 + 0.2 * s, 0.5, 0.45, 0.5 - 0.1 * s])
                .expect("inputs");
            v
        };
        // Every compiled version of the lane code this CPU can run: baseline,
        // and on x86-64 AVX2 + FMA and AVX-512F + FMA.
        type Runner = fn(&mut [Vehicle], &SimConfig, &dyn Fn(usize, &Vehicle) -> Until);
        // (and the run-time dispatcher, which picks one of them).
        let mut runners: Vec<(&str, Runner)> = vec![
            ("dispatch", |g, c, u| advance_group(g, c, u)),
            ("baseline", |g, c, u| {
                advance_group_lanes::<LANES, _>(g, c, u)
            }),
        ];
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            #[allow(unsafe_code)]
            if has!("avx2") && has!("fma") {
                // SAFETY: the CPU has the features the function enables.
                runners.push(("avx2", |g, c, u| unsafe { advance_group_avx2(g, c, u) }));
            }
            #[allow(unsafe_code)]
            if has!("avx512f") && has!("fma") {
                // SAFETY: as above.
                runners.push(("avx512", |g, c, u| unsafe { advance_group_avx512(g, c, u) }));
            }
        }
        for n in [1, 3, 5, LANES] {
            let mut alone: Vec<Vehicle> = (0..n).map(make).collect();
            let mut groups: Vec<Vec<Vehicle>> =
                runners.iter().map(|_| (0..n).map(make).collect()).collect();
            for round in 0..4 {
                // Whole cycles, then a time stop inside a segment.
                let until = |v: &Vehicle| {
                    if round % 2 == 0 {
                        Until::RightCycles(2)
                    } else {
                        Until::Time(v.time_s() + 0.0057)
                    }
                };
                for ((_, run), group) in runners.iter().zip(&mut groups) {
                    run(group, &cfg, &|_, v| until(v));
                }
                for v in &mut alone {
                    let u = until(v);
                    v.advance(&cfg, u, None);
                }
                for ((name, _), group) in runners.iter().zip(&groups) {
                    for (a, b) in group.iter().zip(&alone) {
                        assert_eq!(a, b, "{name} lanes, group of {n}, round {round}");
                    }
                }
            }
        }
        eprintln!(
            "lane code versions checked: {:?}",
            runners.iter().map(|r| r.0).collect::<Vec<_>>()
        );
    }
}
