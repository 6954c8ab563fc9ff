//! Profiling probe: the 120-s thesis mission with the LQI, `reps` times.
//!
//!     mission_probe [reps] [impulse|frame|rk4] [steps_per_beat]
use flapmav_core::mission::fly;
use flapmav_core::sim::Integrator;

#[path = "../benches/common/mod.rs"]
mod common;

fn main() {
    let mut args = std::env::args().skip(1);
    let reps: usize = args.next().map_or(5, |s| s.parse().expect("count"));
    let mut spec = common::thesis_mission();
    if let Some(name) = args.next() {
        let (integrator, steps) = match name.as_str() {
            "impulse" => (
                Integrator::ImpulseRk4,
                flapmav_core::sim::IMPULSE_STEPS_PER_BEAT,
            ),
            "frame" => (
                Integrator::FrameSplit,
                flapmav_core::sim::FRAME_STEPS_PER_BEAT,
            ),
            "rk4" => (Integrator::Rk4, flapmav_core::sim::RK4_STEPS_PER_BEAT),
            other => panic!("integrator {other:?}: impulse, frame or rk4"),
        };
        spec.sim.integrator = integrator;
        spec.sim.steps_per_beat = args.next().map_or(steps, |s| s.parse().expect("steps"));
    }
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = std::time::Instant::now();
        let r = fly(&spec).expect("flight");
        best = best.min(t.elapsed().as_secs_f64());
        assert!(r.metrics.lost_at_s.is_none());
    }
    println!(
        "120-s mission ({:?}, {} steps/beat): {best:.4} s (best of {reps})",
        spec.sim.integrator, spec.sim.steps_per_beat
    );
}
