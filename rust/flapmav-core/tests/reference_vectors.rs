//! The truth model against the independent high-accuracy reference numbers of
//! `tests/fixtures/vectors.json` (copied from `shared/reference/`), at the
//! tolerances its README suggests.

use flapmav_core::aero::{AeroCoeffs, wing_loads_at};
use flapmav_core::averaging::cycle_average_numeric;
use flapmav_core::limit_cycle::hover_limit_cycle;
use flapmav_core::sim::{IMPULSE_STEPS_PER_BEAT, RK4_STEPS_PER_BEAT};
use flapmav_core::wingbeat::{CycleShape, Stroke};
use flapmav_core::{
    Integrator, SimConfig, StrokeRule, Until, Vehicle, VehicleParams, Wing, WingInputs,
};
use serde_json::Value;

fn vectors() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/fixtures/vectors.json"
    );
    let text = std::fs::read_to_string(path).expect("fixture vectors.json");
    serde_json::from_str(&text).expect("valid JSON")
}

fn f(v: &Value) -> f64 {
    v.as_f64().expect("number")
}

fn arr(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(f).collect()
}

fn state(v: &Value) -> [f64; 12] {
    arr(v).try_into().expect("12 components")
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn with_eps(eps: f64) -> VehicleParams {
    VehicleParams {
        patch_width_rad: eps,
        ..VehicleParams::nominal()
    }
}

fn wing_of(s: &Value) -> Wing {
    if s.as_str() == Some("R") {
        Wing::Right
    } else {
        Wing::Left
    }
}

#[test]
fn constants() {
    let v = vectors();
    let c = &v["constants"];
    let p = VehicleParams::nominal();
    let q = VehicleParams::perturbed();
    let checks = [
        ("omega_star_rad_s_nominal", p.omega_star_rad_s()),
        ("omega_star_rad_s_perturbed", q.omega_star_rad_s()),
        ("omega_star_hz_nominal", p.omega_star_hz()),
        ("omega_star_hz_perturbed", q.omega_star_hz()),
        ("b5", flapmav_core::normal_form::b5_closed_form(&p)),
        ("CL", p.lift_coefficient()),
        ("CD", p.drag_coefficient()),
        ("kL", p.k_lift()),
        ("kD", p.k_drag()),
        ("I_A", p.area_moment_m4()),
        ("x_cp", p.x_cp_m()),
        ("y_cp", p.y_cp_m()),
    ];
    for (key, got) in checks {
        assert!(rel(got, f(&c[key])) <= 1e-12, "{key}: {got} vs {}", c[key]);
    }
    // The inertia (principal axes).
    let j = &c["J"];
    for (r, got) in p.inertia_diag().iter().enumerate() {
        for k in 0..3 {
            let want = f(&j[r][k]);
            if r == k {
                assert!(rel(*got, want) <= 1e-12, "J[{r}][{k}]: {got} vs {want}");
            } else {
                assert_eq!(want, 0.0, "J[{r}][{k}]");
            }
        }
    }
    // The thesis's printed trim frequencies: both 1.05e-5 below them, the same ratio
    // (rounding elsewhere in the thesis, docs/model-notes.md).
    for (got, printed) in [(p.omega_star_hz(), 240.9937), (q.omega_star_hz(), 207.4485)] {
        let ratio = got / printed - 1.0;
        assert!(
            (ratio + 1.05e-5).abs() < 1e-6,
            "{got} vs {printed}: {ratio:e}"
        );
    }
    // Table 7.1: I_A = 1395 mm^4.
    assert!(rel(p.area_moment_m4(), 1395e-12) < 1e-12);
}

#[test]
fn wing_loads() {
    let v = vectors();
    for (i, case) in v["wing_loads"]
        .as_array()
        .expect("cases")
        .iter()
        .enumerate()
    {
        let inp = &case["inputs"];
        let (a1, a2, u, eps, omega) = (
            f(&inp["a1"]),
            f(&inp["a2"]),
            f(&inp["u"]),
            f(&inp["eps"]),
            f(&inp["omega"]),
        );
        let lambda = f(&inp["lambda"]);
        let wing = wing_of(&inp["wing"]);
        let coeffs = AeroCoeffs::new(&with_eps(eps));
        let shape = CycleShape::new(a1, a2, eps);
        let seg = shape.segment_of(lambda);
        assert_eq!(
            seg as u64,
            case["segment"].as_u64().expect("segment"),
            "case {i}"
        );
        if let Some(da) = case["da"].as_f64() {
            assert!(
                (shape.delta_a - da).abs() <= 1e-12 * da.abs(),
                "case {i} da {} vs {da}",
                shape.delta_a
            );
        }
        let want_form = if case["stroke_form"].as_str() == Some("downstroke") {
            Stroke::Down
        } else {
            Stroke::Up
        };
        assert_eq!(
            shape.stroke_in(seg, StrokeRule::Physical),
            Some(want_form),
            "case {i}"
        );
        let out = &case["outputs"];
        let omega_w = omega * (1.0 + u);
        let (mu, slope) = shape.mu_and_slope_in(seg, lambda);
        assert!(
            rel(mu, f(&out["mu"])) <= 1e-12,
            "case {i} mu {mu} vs {}",
            out["mu"]
        );
        assert!(
            rel(slope * omega_w, f(&out["mu_dot"])) <= 1e-12,
            "case {i} mu_dot"
        );
        let loads = wing_loads_at(
            &coeffs,
            wing,
            &shape,
            seg,
            lambda,
            omega_w,
            StrokeRule::Physical,
        );
        for (part, range) in [("force_body", 0..3), ("moment_body", 3..6)] {
            let want = arr(&out[part]);
            let scale = want.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for (k, idx) in range.enumerate() {
                assert!(
                    (loads[idx] - want[k]).abs() <= 1e-12 * scale,
                    "case {i} {part}[{k}]: {} vs {}",
                    loads[idx],
                    want[k]
                );
            }
        }
    }
}

#[test]
fn cycle_averages() {
    let v = vectors();
    for (i, case) in v["cycle_average"]
        .as_array()
        .expect("cases")
        .iter()
        .enumerate()
    {
        let inp = &case["inputs"];
        let eps = f(&inp["eps"]);
        let coeffs = AeroCoeffs::new(&with_eps(eps));
        let wi = WingInputs {
            a1: f(&inp["a1"]),
            a2: f(&inp["a2"]),
            u: f(&inp["u"]),
        };
        let got = cycle_average_numeric(
            &coeffs,
            wing_of(&inp["wing"]),
            wi,
            eps,
            f(&inp["omega"]),
            StrokeRule::Physical,
        );
        for (part, range) in [("force", 0..3), ("moment", 3..6)] {
            let want = arr(&case["outputs"][part]);
            let scale = want.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for (k, idx) in range.enumerate() {
                assert!(
                    (got[idx] - want[k]).abs() <= 1e-10 * scale,
                    "case {i} {part}[{k}]: {} vs {}",
                    got[idx],
                    want[k]
                );
            }
        }
    }
}

#[test]
fn hover_limit_cycle_matches() {
    let v = vectors();
    for case in v["hover_limit_cycle"]["cases"].as_array().expect("cases") {
        let eps = f(&case["eps"]);
        let p = with_eps(eps);
        let got = hover_limit_cycle(&p, f(&case["omega0"]), StrokeRule::Physical);
        let want = state(&case["state"]);
        let scale = state(&case["amplitude_scale"]);
        for k in 0..12 {
            assert!(
                (got[k] - want[k]).abs() <= 1e-10 * scale[k],
                "eps {eps} component {k}: {} vs {}",
                got[k],
                want[k]
            );
        }
    }
}

fn run_trajectory(case: &Value, integrator: Integrator, steps_per_beat: u32) -> f64 {
    let p = with_eps(f(&case["eps"]));
    let cfg = SimConfig {
        steps_per_beat,
        integrator,
        ..SimConfig::default()
    };
    let mut veh = Vehicle::new(p, state(&case["x0"])).expect("vehicle");
    veh.set_carrier(f(&case["omega0"])).expect("carrier");
    let scale = state(&case["state_scale"]);
    let mut worst = 0.0f64;
    let inputs = case["inputs"].as_array().expect("inputs");
    let states = case["states_after_each_beat"].as_array().expect("states");
    for (inp, want) in inputs.iter().zip(states) {
        let u: [f64; 6] = arr(inp).try_into().expect("6 inputs");
        veh.set_inputs(&u).expect("inputs");
        veh.advance(&cfg, Until::RightCycles(1), None);
        let want = state(want);
        for k in 0..12 {
            worst = worst.max((veh.state()[k] - want[k]).abs() / scale[k]);
        }
    }
    worst
}

#[test]
fn open_loop_trajectories() {
    let v = vectors();
    for case in v["trajectories"].as_array().expect("cases") {
        // Measured at 256 steps/beat: impulse split 3–4e-12, classic RK4 0.5–1.6e-9;
        // at the defaults 1.0e-7 (split, 20) and 0.5–1.5e-7 (RK4, 80).
        for (integrator, default_steps, tol_256) in [
            (Integrator::ImpulseRk4, IMPULSE_STEPS_PER_BEAT, 1e-10),
            (Integrator::Rk4, RK4_STEPS_PER_BEAT, 1e-8),
        ] {
            let err = run_trajectory(case, integrator, 256);
            // The default setting is far closer than the tumbling motion itself.
            let err_default = run_trajectory(case, integrator, default_steps);
            eprintln!(
                "eps {} {integrator:?}: 256 steps/beat {err:.2e}, {default_steps}: {err_default:.2e} x state_scale",
                case["eps"]
            );
            assert!(err <= tol_256, "eps {}: error {err:e}", case["eps"]);
            assert!(err_default <= 2e-7, "default steps: {err_default:e}");
        }
    }
}

#[test]
fn asynchronous_trajectory() {
    let v = vectors();
    let case = &v["async_trajectory"][0];
    let p = with_eps(f(&case["eps"]));
    let cfg = SimConfig {
        steps_per_beat: 256,
        ..SimConfig::default()
    };
    let mut veh = Vehicle::new(p, state(&case["x0"])).expect("vehicle");
    let omega0 = f(&case["omega0"]);
    veh.set_carrier(omega0).expect("carrier");
    let u: [f64; 6] = arr(&case["inputs"]).try_into().expect("6 inputs");
    veh.set_inputs(&u).expect("inputs");
    let scale = state(&case["state_scale"]);
    let times = arr(&case["times"]);
    let phases = case["wing_phase_at_times"].as_array().expect("phases");
    for ((t, want), ph) in times
        .iter()
        .zip(case["states"].as_array().expect("states"))
        .zip(phases)
    {
        veh.advance(&cfg, Until::Time(*t), None);
        let want = state(want);
        for k in 0..12 {
            let e = (veh.state()[k] - want[k]).abs() / scale[k];
            assert!(e <= 1e-8, "t = {t}: component {k} error {e:e}");
        }
        let ph = arr(ph);
        let got = veh.wing_phases_rad();
        assert!(
            (got[0] - ph[0]).abs() < 1e-9 && (got[1] - ph[1]).abs() < 1e-9,
            "{got:?} vs {ph:?}"
        );
    }
}
