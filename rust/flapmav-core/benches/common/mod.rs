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
