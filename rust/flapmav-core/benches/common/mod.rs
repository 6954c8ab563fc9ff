//! The benchmark workloads shared by the criterion benches and the developer
//! probes (`examples/`); each target uses part of them.

use flapmav_core::VehicleParams;
use flapmav_core::control::{ControllerConfig, ControllerDesign};
use flapmav_core::mission::{FlightSpec, LossCriteria, Schedule, THESIS_MISSION_DURATION_S};

/// Inputs of vehicle i at wingbeat k: small per-vehicle, per-beat changes (both
/// wings' rates and amplitudes differ, so their segment boundaries interleave).
#[allow(dead_code)]
pub fn inputs(n: usize, k: usize) -> Vec<[f64; 6]> {
    (0..n)
        .map(|i| {
            let s = ((i * 7 + k * 3) as f64 * 0.37).sin();
            [
                0.01 * s,
                -0.01 * s,
                0.5 + 0.01 * s,
                0.5 - 0.01 * s,
                0.5,
                0.5,
            ]
        })
        .collect()
}

/// `flapmav bench`'s workload with unequal phase rates: four input sets, used
/// in turn (set k % 4 at wingbeat k), with amplitudes 0.5 + 0.01 N(0, 1) (each
/// of the four its own) and uRW = −uLW ~ 0.01 N(0, 1). The wings' cycles drift
/// apart without bound, so their boundaries interleave at every relative phase
/// (unlike [`inputs`], whose rates average out), and which wing ends an
/// interval is unpredictable.
#[allow(dead_code)]
pub fn drifting_inputs(n: usize, k: usize) -> Vec<[f64; 6]> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64((k % 4) as u64);
    // Box–Muller: a standard normal from two uniforms.
    let mut normal = move || {
        let (a, b): (f64, f64) = (rng.random(), rng.random());
        (-2.0 * (1.0 - a).ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    (0..n)
        .map(|_| {
            let u = 0.01 * normal();
            let a: [f64; 4] = std::array::from_fn(|_| 0.5 + 0.01 * normal());
            [u, -u, a[0], a[1], a[2], a[3]]
        })
        .collect()
}

/// The 120-s thesis mission with the LQI on the nominal vehicle (default
/// simulator settings, nothing recorded).
#[allow(dead_code)]
pub fn thesis_mission() -> FlightSpec {
    let p = VehicleParams::nominal();
    FlightSpec {
        plant: p,
        controller: ControllerDesign::new(&p, &p, ControllerConfig::default()).expect("design"),
        sim: flapmav_core::SimConfig::default(),
        schedule: Schedule::thesis_mission(),
        duration_s: THESIS_MISSION_DURATION_S,
        initial_state: None,
        loss: LossCriteria::default(),
        record: false,
    }
}
