//! Analytic cases, convergence and determinism of the truth model.

use flapmav_core::aero::AeroCoeffs;
use flapmav_core::averaging::cycle_average_numeric;
use flapmav_core::limit_cycle::hover_limit_cycle;
use flapmav_core::sim::{FRAME_STEPS_PER_BEAT, RK4_STEPS_PER_BEAT};
use flapmav_core::{
    Batch, Integrator, SimConfig, State, StrokeRule, Until, Vehicle, VehicleParams, Wing,
    WingInputs,
};

const TRIM: [f64; 6] = [0.0, 0.0, 0.5, 0.5, 0.5, 0.5];

#[test]
fn hover_trim_balances_weight_at_eps_zero() {
    for p in [VehicleParams::nominal(), VehicleParams::perturbed()] {
        let p = VehicleParams {
            patch_width_rad: 0.0,
            ..p
        };
        let c = AeroCoeffs::new(&p);
        let w = p.omega_star_rad_s();
        let r = cycle_average_numeric(
            &c,
            Wing::Right,
            WingInputs::TRIM,
            0.0,
            w,
            StrokeRule::Physical,
        );
        let l = cycle_average_numeric(
            &c,
            Wing::Left,
            WingInputs::TRIM,
            0.0,
            w,
            StrokeRule::Physical,
        );
        let fx = r[0] + l[0];
        assert!(
            // ω* is defined by this balance (Eq. 5.8): round-off only.
            (fx - p.weight_n()).abs() <= 1e-13 * p.weight_n(),
            "Fx {fx} vs mg {}",
            p.weight_n()
        );
        // Eq. (3.29): each wing's mean y-force vanishes.
        assert!(r[1].abs() <= 1e-12 * fx && l[1].abs() <= 1e-12 * fx);
        // Mirror-symmetric inputs: the net roll and yaw moments cancel.
        let m_scale = r[5].abs();
        assert!(m_scale > 0.0);
        assert!((r[3] + l[3]).abs() <= 1e-12 * m_scale, "Mx {}", r[3] + l[3]);
        assert!((r[5] + l[5]).abs() <= 1e-12 * m_scale, "Mz {}", r[5] + l[5]);
    }
}

/// 0.25 s of open-loop flight from rest under `inputs`, in `stops` equal
/// advances: the end state and the largest |θ| at the stops.
fn from_rest(
    inputs: [f64; 6],
    integrator: Integrator,
    steps_per_beat: u32,
    stops: u32,
) -> (State, f64) {
    let cfg = SimConfig {
        steps_per_beat,
        integrator,
        ..SimConfig::default()
    };
    let mut v = Vehicle::new(VehicleParams::nominal(), [0.0; 12]).expect("vehicle");
    v.set_inputs(&inputs).expect("inputs");
    let mut max_theta: f64 = 0.0;
    for k in 1..=stops {
        v.advance(
            &cfg,
            Until::Time(0.25 * f64::from(k) / f64::from(stops)),
            None,
        );
        max_theta = max_theta.max(v.state()[4].abs());
    }
    (*v.state(), max_theta)
}

/// Position after 0.25 s of open-loop hover from rest at trim, ε = 0.1.
fn hover_from_rest(integrator: Integrator, steps_per_beat: u32) -> [f64; 3] {
    let x = from_rest(TRIM, integrator, steps_per_beat, 1).0;
    [x[0], x[1], x[2]]
}

fn rel_err(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    d / (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt()
}

/// Relative position error at `steps_per_beat` against classic RK4 at 2048
/// steps/beat (itself ~1e-12 from the reference vectors' adaptive solution;
/// computed once).
fn error_at(integrator: Integrator, steps_per_beat: u32) -> f64 {
    static REFERENCE: std::sync::OnceLock<[f64; 3]> = std::sync::OnceLock::new();
    let reference = *REFERENCE.get_or_init(|| hover_from_rest(Integrator::Rk4, 2048));
    rel_err(hover_from_rest(integrator, steps_per_beat), reference)
}

/// Errors at 16, 32, 64, 128 steps/beat, with the observed orders between
/// successive counts.
fn convergence(integrator: Integrator) -> (Vec<f64>, Vec<f64>) {
    let ns = [16u32, 32, 64, 128];
    let errs: Vec<f64> = ns.iter().map(|&n| error_at(integrator, n)).collect();
    for (n, e) in ns.iter().zip(&errs) {
        eprintln!("{integrator:?} steps/beat {n:5}: relative position error {e:.3e}");
    }
    let orders = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    (errs, orders)
}

#[test]
fn classic_rk4_is_fourth_order_and_meets_1e_minus_6_at_80_steps() {
    let (errs, orders) = convergence(Integrator::Rk4);
    assert!(
        orders.iter().all(|o| (3.5..4.6).contains(o)),
        "orders {orders:?}"
    );
    // Measured: 1.8e-4, 1.1e-5, 9.4e-7, 5.9e-8.
    assert!(
        errs[2] > 5e-7,
        "RK4 at 64 steps/beat unexpectedly accurate: {:e}",
        errs[2]
    );
    let e80 = error_at(Integrator::Rk4, RK4_STEPS_PER_BEAT);
    eprintln!("Rk4 at {RK4_STEPS_PER_BEAT}: {e80:.3e}");
    assert!(e80 <= 1e-6, "RK4 default error {e80:e}");
}

#[test]
fn impulse_split_rk4_is_fourth_order_and_default_meets_1e_minus_6() {
    let (errs, orders) = convergence(Integrator::ImpulseRk4);
    assert!(
        orders.iter().all(|o| (3.5..5.2).contains(o)),
        "orders {orders:?}"
    );
    // The split removes the fast forcing from what RK4 sees: at equal step
    // counts it is ≥ 100× more accurate than classic RK4 (measured 1.0e-6 vs
    // 1.8e-4 at 16 steps/beat).
    let (rk4, _) = convergence(Integrator::Rk4);
    for (s, r) in errs.iter().zip(&rk4) {
        assert!(s * 100.0 < *r, "split {s:e} vs rk4 {r:e}");
    }
    let cfg = SimConfig::default();
    assert_eq!(cfg.integrator, Integrator::ImpulseRk4);
    let e = error_at(cfg.integrator, cfg.steps_per_beat);
    eprintln!("default ({} steps/beat): {e:.3e}", cfg.steps_per_beat);
    assert!(e <= 1e-6, "default error {e:e}");
}

/// Position after 0.25 s of a mild 3-D hover: small roll, pitch and yaw with
/// rates of 0.1 rad/s, and phase rates u = ±0.001 (so the wings' cycles drift apart).
fn mild_3d_hover(integrator: Integrator, steps_per_beat: u32) -> [f64; 3] {
    let cfg = SimConfig {
        steps_per_beat,
        integrator,
        ..SimConfig::default()
    };
    let x0 = [
        0.0, 0.0, 0.0, 0.02, 0.01, -0.01, 0.0, 0.0, 0.0, 0.1, -0.1, 0.1,
    ];
    let mut v = Vehicle::new(VehicleParams::nominal(), x0).expect("vehicle");
    v.set_inputs(&[0.001, -0.001, 0.5, 0.5, 0.5, 0.5])
        .expect("inputs");
    v.advance(&cfg, Until::Time(0.25), None);
    let x = v.state();
    [x[0], x[1], x[2]]
}

/// The accuracy test above is the planar hover; off the symmetry plane the
/// default is 4th order too but slightly above 1e-6 (docs/model.md,
/// "Integration": the attitude and rate equations and ω × v set it). Pinned so
/// that a change of scheme has to update the documented figures.
#[test]
fn impulse_split_in_a_mild_3d_hover_is_fourth_order_with_the_documented_error() {
    let reference = mild_3d_hover(Integrator::Rk4, 2048);
    let ns = [16u32, 20, 24, 32];
    let errs: Vec<f64> = ns
        .iter()
        .map(|&n| rel_err(mild_3d_hover(Integrator::ImpulseRk4, n), reference))
        .collect();
    for (n, e) in ns.iter().zip(&errs) {
        eprintln!("mild 3-D hover, steps/beat {n}: relative position error {e:.3e}");
    }
    for k in 0..3 {
        let order = (errs[k] / errs[k + 1]).ln() / (f64::from(ns[k + 1]) / f64::from(ns[k])).ln();
        assert!(
            (3.5..4.6).contains(&order),
            "order {order} between {} and {}",
            ns[k],
            ns[k + 1]
        );
    }
    // Measured 1.19e-6 at the default 20 steps/beat, 5.7e-7 at 24.
    assert_eq!(SimConfig::default().steps_per_beat, 20);
    assert!((1.0e-6..1.4e-6).contains(&errs[1]), "default {:e}", errs[1]);
    assert!(errs[2] <= 1e-6, "24 steps/beat {:e}", errs[2]);
}

/// Position and attitude after 0.25 s of a tumble from a tilted, spinning start
/// under strongly asymmetric inputs (rates reach ~34 rad/s).
fn tumble(integrator: Integrator, steps_per_beat: u32) -> State {
    let cfg = SimConfig {
        steps_per_beat,
        integrator,
        ..SimConfig::default()
    };
    let x0 = [
        0.0, 0.0, 0.0, 0.05, -0.03, 0.1, 0.02, -0.01, 0.03, 2.0, -1.0, 3.0,
    ];
    let mut v = Vehicle::new(VehicleParams::nominal(), x0).expect("vehicle");
    v.set_inputs(&[0.02, -0.015, 0.55, 0.47, 0.45, 0.52])
        .expect("inputs");
    v.advance(&cfg, Until::Time(0.25), None);
    *v.state()
}

/// The frame split meets 1e-6 at its default 6 steps per beat in all three
/// cases, where the impulse split needs 20 (planar) to 24 (3-D) steps.
#[test]
fn frame_split_meets_1e_minus_6_at_6_steps_per_beat_in_plane_3d_and_tumble() {
    let n = FRAME_STEPS_PER_BEAT;
    assert_eq!(n, 6);
    let planar = error_at(Integrator::FrameSplit, n);
    let mild = rel_err(
        mild_3d_hover(Integrator::FrameSplit, n),
        mild_3d_hover(Integrator::Rk4, 2048),
    );
    let reference = tumble(Integrator::Rk4, 2048);
    let got = tumble(Integrator::FrameSplit, n);
    let wild = rel_err(
        [got[0], got[1], got[2]],
        [reference[0], reference[1], reference[2]],
    );
    let attitude = (3..6)
        .map(|k| (got[k] - reference[k]).abs())
        .fold(0.0, f64::max);
    let impulse_wild = {
        let x = tumble(Integrator::ImpulseRk4, 20);
        rel_err(
            [x[0], x[1], x[2]],
            [reference[0], reference[1], reference[2]],
        )
    };
    eprintln!(
        "frame split at {n} steps/beat: planar {planar:.2e}, 3-D {mild:.2e}, tumble {wild:.2e} \
         (attitude {attitude:.1e} rad; impulse split at 20: {impulse_wild:.2e})"
    );
    // Measured 3.4e-7, 1.3e-7, 4.7e-9 (6.9e-8 rad).
    assert!(
        planar <= 1e-6 && mild <= 1e-6 && wild <= 1e-7,
        "{planar:e} {mild:e} {wild:e}"
    );
    assert!(attitude <= 1e-6, "tumble attitude error {attitude:e}");
    // Converges fast: at 12 steps/beat the planar error is ≥ 1000× smaller.
    let planar12 = error_at(Integrator::FrameSplit, 12);
    assert!(planar12 * 1000.0 < planar, "{planar12:e} vs {planar:e}");
}

/// The frame split's beat means (its own quadrature at the Gauss nodes) in the
/// tumble, and a pitch-over through θ = π/2 (Euler angles read back from R must
/// continue on RK4's branch, θ > π/2, not jump to (φ ± π, π − θ, ψ ± π)).
#[test]
fn frame_split_beat_means_in_a_tumble_and_pitch_over_follow_rk4() {
    let run = |integrator: Integrator, steps_per_beat: u32, x0: State, inputs: [f64; 6], t: f64| {
        let cfg = SimConfig {
            steps_per_beat,
            integrator,
            ..SimConfig::default()
        };
        let mut v = Vehicle::new(VehicleParams::nominal(), x0).expect("vehicle");
        v.set_inputs(&inputs).expect("inputs");
        v.advance(&cfg, Until::Time(t), None);
        v
    };
    let x0 = [
        0.0, 0.0, 0.0, 0.05, -0.03, 0.1, 0.02, -0.01, 0.03, 2.0, -1.0, 3.0,
    ];
    let tumbling = [0.02, -0.015, 0.55, 0.47, 0.45, 0.52];
    let reference = run(Integrator::Rk4, 2048, x0, tumbling, 0.25);
    let got = run(
        Integrator::FrameSplit,
        FRAME_STEPS_PER_BEAT,
        x0,
        tumbling,
        0.25,
    );
    let (m_ref, m) = (
        reference.last_cycle_mean(Wing::Right).expect("mean"),
        got.last_cycle_mean(Wing::Right).expect("mean"),
    );
    // Per component group, relative to the group's size (rates reach ~34 rad/s).
    for (k0, name) in [
        (0, "position"),
        (3, "attitude"),
        (6, "velocity"),
        (9, "rates"),
    ] {
        let scale = (k0..k0 + 3).map(|k| m_ref[k].abs()).fold(1e-3, f64::max);
        let err = (k0..k0 + 3)
            .map(|k| (m[k] - m_ref[k]).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "tumble beat mean, {name}: {:.1e} of {scale:.2e}",
            err / scale
        );
        assert!(err <= 1e-6 * scale, "{name}: {err:e} of {scale:e}");
    }
    // Pitch-over at trim: θ0 = 1.45 rad, q = 30 rad/s; θ passes π/2 within 5 ms.
    let mut x1 = [0.0; 12];
    x1[4] = 1.45;
    x1[10] = 30.0;
    let reference = run(Integrator::Rk4, 2048, x1, TRIM, 0.005);
    let got = run(
        Integrator::FrameSplit,
        FRAME_STEPS_PER_BEAT,
        x1,
        TRIM,
        0.005,
    );
    let (r, g) = (reference.state(), got.state());
    assert!(r[4] > std::f64::consts::FRAC_PI_2, "reference θ {}", r[4]);
    for k in 3..6 {
        assert!(
            (g[k] - r[k]).abs() < 1e-6,
            "angle {k}: {} vs {}",
            g[k],
            r[k]
        );
    }
}

#[test]
fn limit_cycle_start_stays_near_hover_while_rest_start_tumbles() {
    let cfg = SimConfig::default();
    let drift = |x: &[f64; 12]| (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
    for (eps, max_drift_m, max_pitch_rad) in [(0.0, 3e-3, 2e-3), (0.1, 2e-2, 2.5e-2)] {
        let p = VehicleParams {
            patch_width_rad: eps,
            ..VehicleParams::nominal()
        };
        let x0 = hover_limit_cycle(&p, p.omega_star_rad_s(), StrokeRule::Physical);
        let mut on = Vehicle::new(p, x0).expect("vehicle");
        let mut rest = Vehicle::new(p, [0.0; 12]).expect("vehicle");
        on.advance(&cfg, Until::Time(1.0), None);
        rest.advance(&cfg, Until::Time(1.0), None);
        // On the orbit: at eps = 0 only the second-order drift of the periodic
        // forcing remains (millimetres per second); at eps = 0.1 the patches add
        // a small mean My and Fz, so pitch and z drift slowly.
        assert!(
            drift(on.state()) < max_drift_m,
            "eps {eps}: on-orbit drift {}",
            drift(on.state())
        );
        assert!(
            on.state()[4].abs() < max_pitch_rad,
            "eps {eps}: on-orbit pitch {}",
            on.state()[4]
        );
        // From rest, the missing pitch-rate offset of the orbit (q(0) = -0.23 rad/s)
        // becomes a mean pitch rate: the vehicle tumbles.
        assert!(
            rest.state()[4].abs() > 0.2,
            "eps {eps}: rest pitch {}",
            rest.state()[4]
        );
        assert!(
            drift(rest.state()) > 0.3,
            "eps {eps}: rest drift {}",
            drift(rest.state())
        );
    }
}

fn mixed_batch(n: usize, threads: Option<usize>) -> Batch {
    let params: Vec<VehicleParams> = (0..n)
        .map(|i| VehicleParams {
            mass_kg: 9e-5 * (1.0 + 0.2 * ((i as f64) * 0.37).sin()),
            alpha_deg: 45.0 + 5.0 * ((i as f64) * 0.11).cos(),
            ..VehicleParams::nominal()
        })
        .collect();
    let mut b = Batch::new(&params, [0.0; 12], SimConfig::default(), threads).expect("batch");
    let inputs: Vec<[f64; 6]> = (0..n)
        .map(|i| {
            let s = (i as f64 * 0.7).sin();
            [
                0.02 * s,
                -0.015 * s,
                0.5 + 0.03 * s,
                0.5 - 0.02 * s,
                0.49,
                0.51,
            ]
        })
        .collect();
    b.set_inputs(&inputs).expect("inputs");
    b
}

fn states_of(b: &Batch) -> Vec<f64> {
    let mut out = vec![0.0; 12 * b.len()];
    b.write_states(&mut out);
    out
}

#[test]
fn bit_identical_for_any_thread_count_and_batch_position() {
    let n = 1000;
    let mut one = mixed_batch(n, Some(1));
    let mut three = mixed_batch(n, Some(3));
    let mut global = mixed_batch(n, None);
    for b in [&mut one, &mut three, &mut global] {
        b.step(3);
    }
    let (s1, s3, sg) = (states_of(&one), states_of(&three), states_of(&global));
    assert!(s1.iter().zip(&s3).all(|(a, b)| a.to_bits() == b.to_bits()));
    assert!(s1.iter().zip(&sg).all(|(a, b)| a.to_bits() == b.to_bits()));
    // Vehicle 537 alone equals vehicle 537 inside the batch of 1000.
    let i = 537;
    let p = *one.vehicle(i).expect("vehicle").params();
    let mut alone = Batch::new(&[p], [0.0; 12], SimConfig::default(), Some(2)).expect("batch");
    let s = (i as f64 * 0.7).sin();
    alone
        .set_inputs(&[[
            0.02 * s,
            -0.015 * s,
            0.5 + 0.03 * s,
            0.5 - 0.02 * s,
            0.49,
            0.51,
        ]])
        .expect("inputs");
    alone.step(3);
    let a = states_of(&alone);
    assert!(
        a.iter()
            .zip(&s1[12 * i..12 * i + 12])
            .all(|(x, y)| x.to_bits() == y.to_bits())
    );
}

#[test]
fn diverged_vehicle_is_flagged_and_isolated() {
    // A vehicle with absurdly small inertia spins up and goes non-finite or
    // hits the Euler singularity; its neighbour is untouched.
    let bad = VehicleParams {
        inertia_yy_kg_m2: 1e-16,
        ..VehicleParams::nominal()
    };
    let good = VehicleParams::nominal();
    let mut b = Batch::new(&[good, bad], [0.0; 12], SimConfig::default(), Some(2)).expect("batch");
    b.set_inputs(&[TRIM, [0.0, 0.0, 0.9, 0.9, 0.1, 0.1]])
        .expect("inputs");
    b.step(200);
    let div = b.divergences();
    assert!(div[0].is_none());
    assert!(div[1].is_some(), "{div:?}");
    let s = states_of(&b);
    assert!(
        s.iter().all(|v| v.is_finite()),
        "a flagged vehicle keeps its last finite state"
    );
    let mut ref_b = Batch::new(&[good], [0.0; 12], SimConfig::default(), Some(1)).expect("batch");
    ref_b.set_inputs(&[TRIM]).expect("inputs");
    ref_b.step(200);
    assert_eq!(states_of(&ref_b), s[..12].to_vec());
}

#[test]
fn inputs_are_validated_before_any_row_applies() {
    let mut b = mixed_batch(3, Some(1));
    let before: Vec<[f64; 6]> = b.vehicles().iter().map(|v| v.pending_inputs()).collect();
    let err = b
        .set_inputs(&[TRIM, [0.0, 1.0, 0.5, 0.5, 0.5, 0.5], TRIM])
        .expect_err("u = 1 is out of range");
    let msg = err.to_string();
    assert!(
        msg.contains("uLW") && msg.contains("vehicle 1") && msg.contains("[-0.999, 0.999]"),
        "{msg}"
    );
    let after: Vec<[f64; 6]> = b.vehicles().iter().map(|v| v.pending_inputs()).collect();
    assert_eq!(before, after);
    let err = b
        .set_inputs(&[TRIM, TRIM, [0.0, 0.0, 1.2, 0.5, 0.5, 0.5]])
        .expect_err("a > 1");
    assert!(err.to_string().contains("aRW1"));
    let err = b
        .set_inputs(&[TRIM, TRIM, [0.0, 0.0, f64::NAN, 0.5, 0.5, 0.5]])
        .expect_err("NaN");
    assert!(err.to_string().contains("aRW1"));
}

/// The remaining cells of `docs/model.md`'s accuracy tables ("Integration"),
/// printed and pinned to ±10 % (relative position error after 0.25 s against
/// classic RK4 at 2048 steps per beat).
#[test]
fn documented_accuracy_table_cells() {
    let mild_ref = mild_3d_hover(Integrator::Rk4, 2048);
    let tumble_ref = tumble(Integrator::Rk4, 2048);
    let mild = |i, n| rel_err(mild_3d_hover(i, n), mild_ref);
    let tumble_err = |i, n| {
        let x = tumble(i, n);
        rel_err(
            [x[0], x[1], x[2]],
            [tumble_ref[0], tumble_ref[1], tumble_ref[2]],
        )
    };
    use Integrator::{FrameSplit, ImpulseRk4, Rk4};
    let cells: [(&str, f64, f64); 11] = [
        ("impulse 24 planar", error_at(ImpulseRk4, 24), 1.3e-7),
        ("impulse 24 tumble", tumble_err(ImpulseRk4, 24), 7.2e-8),
        ("impulse 80 planar", error_at(ImpulseRk4, 80), 8.3e-10),
        ("rk4 20 planar", error_at(Rk4, 20), 7.4e-5),
        ("frame 8 planar", error_at(FrameSplit, 8), 2.3e-9),
        ("frame 8 mild 3-D", mild(FrameSplit, 8), 1.1e-9),
        ("frame 8 tumble", tumble_err(FrameSplit, 8), 8.1e-11),
        ("frame 12 planar", error_at(FrameSplit, 12), 5.1e-11),
        ("frame 12 mild 3-D", mild(FrameSplit, 12), 1.9e-11),
        ("frame 12 tumble", tumble_err(FrameSplit, 12), 1.0e-11),
        ("rk4 64 planar", error_at(Rk4, 64), 9.4e-7),
    ];
    for (name, got, doc) in cells {
        eprintln!("{name}: {got:.3e} (docs {doc:.1e})");
        assert!(
            (got / doc - 1.0).abs() <= 0.1,
            "{name}: {got:e} vs documented {doc:e}"
        );
    }
}

/// A roll-up from rest through |θ| ≈ 87.5° (right wing alone split): the
/// split's frozen kinematic maps (E₀ holds 1/cos θ) are poor near the Euler
/// singularity, classic RK4 less so, the frame split not at all (it leaves on
/// the other branch of the same attitude). Pins the figures of docs/model.md
/// ("Near the Euler-angle singularity") to ±10 %.
#[test]
fn impulse_split_loses_its_accuracy_near_the_euler_singularity() {
    let run = |integrator, steps_per_beat, stops| {
        from_rest(
            [0.0, 0.0, 0.55, 0.5, 0.45, 0.5],
            integrator,
            steps_per_beat,
            stops,
        )
    };
    // (Stops every millisecond for the reference's max |θ| only: stops change
    // the step grid of the coarse runs.)
    let (reference, max_theta) = run(Integrator::Rk4, 2048, 250);
    assert!(
        (1.5..std::f64::consts::FRAC_PI_2).contains(&max_theta),
        "max |θ| {max_theta}"
    );
    assert!(reference[9].abs() > 100.0, "roll rate {}", reference[9]);
    let pos = |x: &State| [x[0], x[1], x[2]];
    let cells = [
        ("impulse 20", Integrator::ImpulseRk4, 20, 1.1e-3),
        ("impulse 32", Integrator::ImpulseRk4, 32, 4.1e-4),
        ("impulse 64", Integrator::ImpulseRk4, 64, 5.7e-6),
        ("rk4 80", Integrator::Rk4, RK4_STEPS_PER_BEAT, 4.7e-6),
        ("rk4 160", Integrator::Rk4, 160, 1.1e-7),
        (
            "frame 6",
            Integrator::FrameSplit,
            FRAME_STEPS_PER_BEAT,
            1.5e-8,
        ),
    ];
    for (name, integrator, n, doc) in cells {
        let got = rel_err(pos(&run(integrator, n, 1).0), pos(&reference));
        eprintln!("{name}: {got:.3e} (docs {doc:.1e})");
        assert!(
            (got / doc - 1.0).abs() <= 0.1,
            "{name}: {got:e} vs documented {doc:e}"
        );
    }
    // The same split on both wings (no roll): the patches alone are harmless.
    let symmetric = |integrator, steps_per_beat| {
        pos(&from_rest(
            [0.0, 0.0, 0.55, 0.55, 0.45, 0.45],
            integrator,
            steps_per_beat,
            1,
        )
        .0)
    };
    let e = rel_err(
        symmetric(Integrator::ImpulseRk4, 20),
        symmetric(Integrator::Rk4, 2048),
    );
    eprintln!("symmetric split, impulse 20: {e:.3e} (docs 2.6e-8)");
    assert!((e / 2.6e-8 - 1.0).abs() <= 0.1, "symmetric split {e:e}");
    let pi = std::f64::consts::PI;
    let frame = run(Integrator::FrameSplit, 12, 1).0;
    let other_branch = [reference[3] - pi, -pi - reference[4], reference[5] - pi];
    for k in 0..3 {
        assert!(
            (frame[3 + k] - other_branch[k]).abs() < 1e-9,
            "angle {k}: {} vs {}",
            frame[3 + k],
            other_branch[k]
        );
    }
}

/// A pitch driven through θ = π/2 within an interval (q = 400 rad/s, with a yaw rate)
/// is carried one of two ways by the Euler-angle integrators: onto the continuing
/// branch θ > π/2 with φ, ψ nearly unchanged (the same attitude as the flipped
/// representation (φ ± π, π − θ, ψ ± π) the frame split reads back), or, when a step
/// lands near the singularity, with φ and ψ also wound round by φ̇, ψ̇ ∝ 1/cos θ:
/// both at once is a wrong attitude (it ran off to hundreds of radians unflagged),
/// flagged `GimbalLock` with the state from before the crossing interval kept.
#[test]
fn a_pitch_through_the_euler_singularity_is_carried_or_flagged_as_gimbal_lock() {
    let fly = |theta0: f64, r: f64, integrator: Integrator, steps_per_beat: u32| {
        let mut x0 = [0.0; 12];
        x0[4] = theta0;
        x0[10] = 400.0;
        x0[11] = r;
        let cfg = SimConfig {
            steps_per_beat,
            integrator,
            ..SimConfig::default()
        };
        let mut v = Vehicle::new(VehicleParams::nominal(), x0).expect("vehicle");
        v.set_inputs(&TRIM).expect("inputs");
        v.advance(&cfg, Until::RightCycles(1), None);
        (*v.state(), v.divergence())
    };
    // Carried: the continuing branch, within 0.02 rad of the frame split's attitude.
    let (x, why) = fly(1.4, 20.0, Integrator::ImpulseRk4, 20);
    let (f, f_why) = fly(1.4, 20.0, Integrator::FrameSplit, 4096);
    assert_eq!((why, f_why), (None, None));
    let pi = std::f64::consts::PI;
    let flipped = [x[3] - pi, pi - x[4], x[5] + pi];
    eprintln!("carried {:?}, frame split {:?}", &x[3..6], &f[3..6]);
    assert!(x[4] > std::f64::consts::FRAC_PI_2);
    for k in 0..3 {
        assert!(
            (flipped[k] - f[3 + k]).abs() < 0.02,
            "angle {k}: {flipped:?} vs {f:?}"
        );
    }
    // Wound and crossed: flagged, the state before the crossing interval kept (here
    // the initial state: θ reaches π/2 within the first interval).
    let (x, why) = fly(1.4075, 40.0, Integrator::ImpulseRk4, 20);
    assert_eq!(why, Some(flapmav_core::Divergence::GimbalLock));
    assert_eq!((x[3], x[4], x[5]), (0.0, 1.4075, 0.0));
    // The frame split integrates the rotation itself and flies on, at its default
    // setting as at 4096 steps per beat (the same attitude, on either Euler branch).
    let (f, f_why) = fly(1.4075, 40.0, Integrator::FrameSplit, FRAME_STEPS_PER_BEAT);
    let (g, g_why) = fly(1.4075, 40.0, Integrator::FrameSplit, 4096);
    assert_eq!((f_why, g_why), (None, None));
    let angles = if f[4].cos() * g[4].cos() < 0.0 {
        [f[3] + pi, pi - f[4], f[5] + pi]
    } else {
        [f[3], f[4], f[5]]
    };
    for k in 0..3 {
        let d = angles[k] - g[3 + k];
        let wrapped = d - (d / (2.0 * pi)).round() * 2.0 * pi;
        assert!(wrapped.abs() < 1e-4, "angle {k}: {f:?} vs {g:?}");
    }
    for k in 0..3 {
        assert!((f[k] - g[k]).abs() < 1e-9, "position {k}: {f:?} vs {g:?}");
        assert!(
            (f[6 + k] - g[6 + k]).abs() < 1e-5,
            "velocity {k}: {f:?} vs {g:?}"
        );
        assert!(
            (f[9 + k] - g[9 + k]).abs() < 0.05,
            "rate {k}: {f:?} vs {g:?}"
        );
    }
}

/// `advance_time_piece` repeated (what `Batch.advance` does between checks for
/// Ctrl-C) flies bit for bit the flight of one `advance_time`, with wings at
/// unequal rates, vehicles starting mid-cycle, and pieces of 1 and 3 cycles.
#[test]
fn an_advance_in_pieces_equals_one_advance_bit_for_bit() {
    for cycles in [1, 3] {
        let mut one = mixed_batch(13, Some(2));
        let mut pieces = mixed_batch(13, Some(2));
        for b in [&mut one, &mut pieces] {
            b.step(2);
            b.advance_time(0.0017).expect("advance");
        }
        one.advance_time(0.031).expect("advance");
        let t_end = pieces.end_times(0.031).expect("end times");
        let mut calls = 0;
        while !pieces.advance_time_piece(&t_end, cycles).expect("piece") {
            calls += 1;
        }
        assert!(calls >= 7 / cycles as usize, "{calls} pieces of {cycles}");
        let (a, b) = (states_of(&one), states_of(&pieces));
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
        for i in 0..13 {
            let (ta, tb) = (
                one.vehicle(i).expect("v").time_s(),
                pieces.vehicle(i).expect("v").time_s(),
            );
            assert_eq!(ta.to_bits(), tb.to_bits(), "vehicle {i}");
        }
    }
}

/// The samples of `k` recorded beats laid out as the binding lays them out:
/// per vehicle `k · s` (time, state) slots, NaN where no sample came; recorded
/// in pieces of `pieces` beats (as a long `Batch.step_recorded` is).
fn recording_in(b: &mut Batch, pieces: &[u64], s: u32) -> Vec<u64> {
    let k: u64 = pieces.iter().sum();
    let m = (k * u64::from(s)) as usize;
    let mut out = vec![f64::NAN.to_bits(); b.len() * m * 13];
    let mut filled = vec![0; b.len()];
    for &kp in pieces {
        let rec = b.step_recorded(kp, s).expect("recording");
        for ((i, samples), f) in rec.iter().enumerate().zip(&mut filled) {
            let room = m - *f;
            for (j, (t, x)) in samples.iter().take(room).enumerate() {
                let at = (i * m + *f + j) * 13;
                out[at] = t.to_bits();
                for (o, v) in out[at + 1..at + 13].iter_mut().zip(x) {
                    *o = v.to_bits();
                }
            }
            *f += samples.len().min(room);
        }
    }
    out.extend(states_of(b).iter().map(|v| v.to_bits()));
    out
}

#[test]
fn recording_in_pieces_is_one_recording() {
    // Unequal phase rates (the wings' cycles drift apart), a vehicle that
    // diverges midway, and a start mid-cycle: the pieces' samples, laid end to
    // end, and the end states are one call's, bit for bit.
    let bad = VehicleParams {
        inertia_yy_kg_m2: 1e-16,
        ..VehicleParams::nominal()
    };
    let batch = || {
        let mut b = mixed_batch(9, Some(2));
        let mut both = Batch::new(
            &[VehicleParams::nominal(), bad],
            [0.0; 12],
            SimConfig::default(),
            Some(2),
        )
        .expect("batch");
        both.set_inputs(&[TRIM, [0.0, 0.0, 0.9, 0.9, 0.1, 0.1]])
            .expect("inputs");
        b.step(1);
        // (0.7 of a beat: the first piece starts mid-cycle, so it has fewer samples.)
        b.advance_time(2.9e-3).expect("advance");
        (b, both)
    };
    for s in [1, 7, 32] {
        let (mut a, mut a2) = batch();
        let (mut p, mut p2) = batch();
        let one = recording_in(&mut a, &[30], s);
        // (Started 0.7 beat into a cycle, vehicle 0 has fewer than 30 · s samples:
        // its last slot is empty.)
        let m = 30 * s as usize;
        assert!(s == 1 || one[(m - 1) * 13] == f64::NAN.to_bits());
        assert_eq!(one, recording_in(&mut p, &[11, 1, 18], s));
        let whole = recording_in(&mut a2, &[200], s);
        assert!(a2.divergences()[1].is_some() && whole.contains(&f64::NAN.to_bits()));
        assert_eq!(whole, recording_in(&mut p2, &[70, 130], s));
    }
}
