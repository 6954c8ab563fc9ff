//! The averaged model (nonlinear CDM, Eq. 5.3) as a fidelity of the batch
//! simulator, against the cycle mean of the truth model.

use flapmav_core::limit_cycle::periodic_offset;
use flapmav_core::sim::wing_inputs;
use flapmav_core::{Fidelity, SimConfig, StrokeRule, Until, Vehicle, VehicleParams};

const TRIM: [f64; 6] = [0.0, 0.0, 0.5, 0.5, 0.5, 0.5];

fn averaged_cfg() -> SimConfig {
    SimConfig {
        fidelity: Fidelity::Averaged,
        ..SimConfig::default()
    }
}

#[test]
fn averaged_model_hovers_at_trim_without_drift() {
    for p in [VehicleParams::nominal(), VehicleParams::perturbed()] {
        let mut v = Vehicle::new(p, [0.0; 12]).expect("vehicle");
        v.set_inputs(&TRIM).expect("inputs");
        v.advance(&averaged_cfg(), Until::Time(1.0), None);
        let x = v.state();
        assert!(x.iter().all(|c| c.abs() < 1e-12), "drift {x:?}");
    }
}

/// Max position difference (m) over `beats` between the beat means of the truth
/// model started on the periodic orbit of the (mirror-symmetric) inputs (the
/// hover limit cycle at trim) and of the averaged model started at the orbit's
/// mean (the origin), under constant inputs.
fn beat_mean_gap(inputs: [f64; 6], beats: u64) -> (f64, [f64; 12], [f64; 12]) {
    let p = VehicleParams {
        patch_width_rad: 0.0,
        ..VehicleParams::nominal()
    };
    let x0 = periodic_offset(
        &p,
        wing_inputs(&inputs)[0],
        p.omega_star_rad_s(),
        StrokeRule::Physical,
    );
    let mut truth = Vehicle::new(p, x0).expect("vehicle");
    let mut avg = Vehicle::new(p, [0.0; 12]).expect("vehicle");
    truth.set_inputs(&inputs).expect("inputs");
    avg.set_inputs(&inputs).expect("inputs");
    let mut worst = 0.0f64;
    let (mut mt, mut ma) = ([0.0; 12], [0.0; 12]);
    for _ in 0..beats {
        truth.advance(&SimConfig::default(), Until::RightCycles(1), None);
        avg.advance(&averaged_cfg(), Until::RightCycles(1), None);
        mt = truth
            .last_cycle_mean(flapmav_core::Wing::Right)
            .expect("mean");
        ma = avg
            .last_cycle_mean(flapmav_core::Wing::Right)
            .expect("mean");
        let d =
            ((mt[0] - ma[0]).powi(2) + (mt[1] - ma[1]).powi(2) + (mt[2] - ma[2]).powi(2)).sqrt();
        worst = worst.max(d);
    }
    (worst, mt, ma)
}

#[test]
fn averaged_model_tracks_truth_cycle_mean_over_one_second() {
    // 241 beats ≈ 1 s. Hover trim, a symmetric climb, and a faster wingbeat
    // with a slight down-stroke deficit (pitches the vehicle by ~0.1 rad in 1 s).
    for (inputs, tol_m) in [
        // Measured 1.99, 2.15 and 1.99 mm.
        (TRIM, 2.2e-3),
        ([0.0, 0.0, 0.51, 0.51, 0.51, 0.51], 2.3e-3),
        ([0.01, 0.01, 0.5, 0.5, 0.4998, 0.4998], 2.2e-3),
    ] {
        let (gap, mt, ma) = beat_mean_gap(inputs, 241);
        eprintln!("inputs {inputs:?}: max beat-mean position gap {gap:.3e} m");
        eprintln!("  truth mean  {:?}", &mt[..6]);
        eprintln!("  averaged    {:?}", &ma[..6]);
        assert!(gap < tol_m, "gap {gap}");
    }
}
