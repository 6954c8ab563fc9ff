//! Criterion benches: one wingbeat of one vehicle, a batch step for several
//! batch sizes (inputs changing every wingbeat), and the 120-s thesis mission.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use flapmav_core::limit_cycle::hover_limit_cycle;
use flapmav_core::mission::fly;
use flapmav_core::{Batch, SimConfig, StrokeRule, Until, Vehicle, VehicleParams};

mod common;
use common::inputs;

fn one_wingbeat(c: &mut Criterion) {
    let p = VehicleParams::nominal();
    let x0 = hover_limit_cycle(&p, p.omega_star_rad_s(), StrokeRule::Physical);
    let cfg = SimConfig::default();
    let mut v = Vehicle::new(p, x0).expect("vehicle");
    let mut g = c.benchmark_group("single");
    g.throughput(Throughput::Elements(1));
    g.bench_function("one_wingbeat", |b| {
        b.iter(|| {
            v.set_inputs(&[0.0, 0.0, 0.5, 0.5, 0.5, 0.5])
                .expect("inputs");
            v.advance(&cfg, Until::RightCycles(1), None);
            if v.time_s() > 1.0 {
                v.reset(x0).expect("reset");
            }
        });
    });
    g.finish();
}

fn batch_step(c: &mut Criterion) {
    let p = VehicleParams::nominal();
    let x0 = hover_limit_cycle(&p, p.omega_star_rad_s(), StrokeRule::Physical);
    let mut g = c.benchmark_group("batch_step");
    for n in [1usize, 64, 1024, 16384] {
        let mut b = Batch::new(&vec![p; n], x0, SimConfig::default(), None).expect("batch");
        let us: Vec<Vec<[f64; 6]>> = (0..4).map(|k| inputs(n, k)).collect();
        let mut k = 0;
        g.throughput(Throughput::Elements(n as u64));
        g.sample_size(10);
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |bench, _| {
            bench.iter(|| {
                b.set_inputs(&us[k % 4]).expect("inputs");
                b.step(1);
                k += 1;
                // Open-loop flight drifts off hover: restart on the orbit before any
                // vehicle can diverge (a diverged vehicle is no longer stepped).
                if k % 120 == 0 {
                    for i in 0..n {
                        b.reset_vehicle(i, x0).expect("reset");
                    }
                }
            });
        });
    }
    g.finish();
}

fn mission(c: &mut Criterion) {
    let spec = common::thesis_mission();
    let mut g = c.benchmark_group("mission");
    g.sample_size(10);
    g.bench_function("thesis_mission_120s", |b| {
        b.iter(|| fly(&spec).expect("flight"))
    });
    g.finish();
}

criterion_group!(benches, one_wingbeat, batch_step, mission);
criterion_main!(benches);
