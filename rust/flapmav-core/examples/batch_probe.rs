//! Profiling probe: a batch of nominal vehicles on the hover orbit, inputs
//! changing every wingbeat (the `flapmav bench` workload), on a fixed number
//! of threads. Prints wingbeats per second (best of the repetitions).
//!
//! `cargo run --release -p flapmav-core --example batch_probe -- [vehicles] [beats] [threads] [reps] [inputs]`
//! (defaults 1024, 120, 1, 5, `sine`; `drifting` is `flapmav bench`'s unequal-rate
//! workload, see `common::drifting_inputs`); `benchmarks/profile.py` runs it under `perf`.

use flapmav_core::limit_cycle::hover_limit_cycle;
use flapmav_core::{Batch, SimConfig, StrokeRule, VehicleParams};

#[path = "../benches/common/mod.rs"]
mod common;

fn arg(i: usize, default: usize) -> usize {
    std::env::args()
        .nth(i)
        .map_or(default, |s| s.parse().expect("a positive integer"))
}

fn main() {
    let (n, beats, threads, reps) = (arg(1, 1024), arg(2, 120), arg(3, 1), arg(4, 5));
    let drifting = match std::env::args().nth(5).as_deref() {
        None | Some("sine") => false,
        Some("drifting") => true,
        Some(other) => panic!("inputs must be `sine` or `drifting`, got {other:?}"),
    };
    let sets: Vec<Vec<[f64; 6]>> = (0..4).map(|k| common::drifting_inputs(n, k)).collect();
    let p = VehicleParams::nominal();
    let x0 = hover_limit_cycle(&p, p.omega_star_rad_s(), StrokeRule::Physical);
    let mut batch =
        Batch::new(&vec![p; n], x0, SimConfig::default(), Some(threads)).expect("batch");
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = std::time::Instant::now();
        for k in 0..beats {
            if drifting {
                batch.set_inputs(&sets[k % 4]).expect("inputs");
            } else {
                batch.set_inputs(&common::inputs(n, k)).expect("inputs");
            }
            batch.step(1);
        }
        best = best.min(t.elapsed().as_secs_f64());
        for i in 0..n {
            batch.reset_vehicle(i, x0).expect("state");
        }
    }
    println!(
        "{n} vehicles, {threads} thread(s): {:.0} wingbeats/s",
        (n * beats) as f64 / best
    );
}
