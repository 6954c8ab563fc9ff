//! Development check: FNV-1a hashes of the exact bits of standard trajectories,
//! one line per integrator path. An optimisation that claims to leave the
//! arithmetic unchanged must leave every line unchanged; one that changes it
//! legitimately prints the largest relative deviation with `--against FILE`
//! (a previous run's output saved with `--dump FILE`).
//!
//! `cargo run --release -p flapmav-core --example fingerprints [-- --dump F | --against F]`

use flapmav_core::limit_cycle::hover_limit_cycle;
use flapmav_core::mission::fly;
use flapmav_core::{
    Batch, Fidelity, Integrator, SimConfig, StrokeRule, Until, Vehicle, VehicleParams,
};

#[path = "../benches/common/mod.rs"]
mod common;

fn fnv(values: &[f64]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// 24 vehicles (three lockstep groups) for 240 beats of the bench inputs.
fn batch_run(cfg: SimConfig, threads: usize) -> Vec<f64> {
    let n = 24;
    let p = VehicleParams::nominal();
    let x0 = hover_limit_cycle(&p, p.omega_star_rad_s(), cfg.stroke_rule);
    let mut batch = Batch::new(&vec![p; n], x0, cfg, Some(threads)).expect("batch");
    for k in 0..240 {
        batch.set_inputs(&common::inputs(n, k)).expect("inputs");
        batch.step(1);
    }
    let mut out = vec![0.0; 12 * n];
    batch.write_states(&mut out);
    out
}

/// One vehicle alone, stopped at times that cut through segments.
fn time_stops(cfg: SimConfig) -> Vec<f64> {
    let p = VehicleParams::nominal();
    let x0 = hover_limit_cycle(&p, p.omega_star_rad_s(), cfg.stroke_rule);
    let mut v = Vehicle::new(p, x0).expect("vehicle");
    let mut out = Vec::new();
    for k in 0..100 {
        v.set_inputs(&common::inputs(1, k)[0]).expect("inputs");
        v.advance(&cfg, Until::Time(v.time_s() + 0.0013), None);
        out.extend_from_slice(v.state());
    }
    out
}

fn mission() -> Vec<f64> {
    let spec = common::thesis_mission();
    let m = fly(&spec).expect("flight").metrics;
    let mut out = m.max_abs_error.to_vec();
    out.extend_from_slice(&m.rms_error);
    out.push(m.max_abs_pitch_rad);
    out
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let def = SimConfig::default();
    let runs: Vec<(&str, Vec<f64>)> = vec![
        ("impulse_rk4 lanes, 2 threads", batch_run(def, 2)),
        ("impulse_rk4 lanes, 1 thread", batch_run(def, 1)),
        (
            "rk4",
            batch_run(
                SimConfig {
                    integrator: Integrator::Rk4,
                    steps_per_beat: 80,
                    ..def
                },
                2,
            ),
        ),
        (
            "frame_split",
            batch_run(
                SimConfig {
                    integrator: Integrator::FrameSplit,
                    steps_per_beat: 6,
                    ..def
                },
                2,
            ),
        ),
        (
            "averaged",
            batch_run(
                SimConfig {
                    fidelity: Fidelity::Averaged,
                    ..def
                },
                2,
            ),
        ),
        (
            "thesis stroke rule",
            batch_run(
                SimConfig {
                    stroke_rule: StrokeRule::Thesis,
                    ..def
                },
                2,
            ),
        ),
        ("one vehicle, time stops", time_stops(def)),
        ("mission metrics", mission()),
    ];
    for (name, v) in &runs {
        println!("{:016x}  {name}", fnv(v));
    }
    if let Some(i) = args.iter().position(|a| a == "--dump") {
        let text: Vec<String> = runs
            .iter()
            .map(|(_, v)| {
                v.iter()
                    .map(|x| format!("{:016x}", x.to_bits()))
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .collect();
        std::fs::write(&args[i + 1], text.join("\n")).expect("dump");
    }
    if let Some(i) = args.iter().position(|a| a == "--against") {
        let text = std::fs::read_to_string(&args[i + 1]).expect("read");
        for ((name, v), line) in runs.iter().zip(text.lines()) {
            let old: Vec<f64> = line
                .split(' ')
                .map(|s| f64::from_bits(u64::from_str_radix(s, 16).expect("hex")))
                .collect();
            let scale = old.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let dev = v
                .iter()
                .zip(&old)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            println!(
                "{name}: max |Δ| {dev:.3e} of max |x| {scale:.3e} ({:.3e})",
                dev / scale
            );
        }
    }
}
