//! Profiling probe: the 120-s thesis mission with the LQI, `reps` times.
use flapmav_core::mission::fly;

#[path = "../benches/common/mod.rs"]
mod common;

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .map_or(5, |s| s.parse().expect("count"));
    let spec = common::thesis_mission();
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = std::time::Instant::now();
        let r = fly(&spec).expect("flight");
        best = best.min(t.elapsed().as_secs_f64());
        assert!(r.metrics.lost_at_s.is_none());
    }
    println!("120-s mission: {best:.4} s (best of {reps})");
}
