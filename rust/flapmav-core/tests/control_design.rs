//! Control-design models (Ch. 3–6.2) against the thesis's numbers and against
//! the truth model.

use flapmav_core::aero::{AeroCoeffs, wing_loads_at};
use flapmav_core::averaging::{
    cycle_average_closed_form, cycle_average_numeric, d1, f1, g1, i1, i5, k1,
};
use flapmav_core::cdm::{
    TRIM_INPUTS, averaged_loads, control_effectiveness, control_jacobian, linear_cdm,
    nonlinear_cdm, printed_b_entries,
};
use flapmav_core::normal_form::{THESIS_CASES, b5_closed_form, normal_form, output_selection};
use flapmav_core::{StrokeRule, VehicleParams, Wing, WingInputs};
use rand::{RngExt, SeedableRng, rngs::StdRng};
use serde_json::Value;

fn vectors() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/fixtures/vectors.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect("fixture")).expect("json")
}

fn round_to(x: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (x * s).round() / s
}

#[test]
fn averaging_constants_to_printed_digits() {
    assert_eq!(round_to(k1(), 4), 0.3201, "k1 = {}", k1());
    assert_eq!(round_to(d1(), 4), 1.5222, "d1 = {}", d1());
    assert_eq!(round_to(f1(), 4), -0.1923, "f1 = {}", f1());
    assert_eq!(round_to(g1(), 4), 1.4741, "g1 = {}", g1());
    let v = vectors();
    for (name, got) in [("k1", k1()), ("d1", d1()), ("f1", f1()), ("g1", g1())] {
        let want = v["constants"][name].as_f64().expect("constant");
        assert!(
            (got - want).abs() <= 1e-12 * want.abs(),
            "{name}: {got} vs {want}"
        );
    }
    // I5 = I46 = π J1(a)/a; I1 is nearly linear (the fit of Eq. 3.9).
    for a in [0.1, 0.3, 0.5, 0.9] {
        assert!((i5(a) - std::f64::consts::PI * libm::j1(a) / a).abs() < 1e-15);
        assert!(
            (i1(a) - k1() * a).abs() < 0.01,
            "I1({a}) = {} vs k1 a",
            i1(a)
        );
    }
}

#[test]
fn closed_forms_equal_numerical_averages_at_eps_zero() {
    let mut rng = StdRng::seed_from_u64(11);
    for case in 0..40 {
        // The nominal root first, then random root offsets (Δz ≠ 0 enters the
        // moments through terms the nominal Δz = 0 never exercises).
        let mut p = VehicleParams {
            patch_width_rad: 0.0,
            ..VehicleParams::nominal()
        };
        if case >= 20 {
            p.root_dx_right_m = rng.random_range(-0.008..-0.002);
            p.root_dx_left_m = rng.random_range(-0.008..-0.002);
            p.root_dz_right_m = rng.random_range(-0.002..0.002);
            p.root_dz_left_m = rng.random_range(-0.002..0.002);
        }
        let c = AeroCoeffs::new(&p);
        let wi = WingInputs {
            a1: rng.random_range(0.3..0.7),
            a2: rng.random_range(0.3..0.7),
            u: rng.random_range(-0.1..0.1),
        };
        let w0 = p.omega_star_rad_s() * rng.random_range(0.9..1.1);
        for wing in Wing::BOTH {
            let n = cycle_average_numeric(&c, wing, wi, 0.0, w0, StrokeRule::Physical);
            let f = cycle_average_closed_form(&c, wing, wi, w0);
            for k in 0..6 {
                // Relative to the component (Fy is exactly 0 in the closed form:
                // compare it against the force scale instead).
                let scale = if k == 1 { n[0].abs() } else { n[k].abs() };
                assert!(
                    (n[k] - f[k]).abs() <= 1e-12 * scale, // measured ~1e-13
                    "{wing:?} {wi:?} component {k}: {} vs {}",
                    n[k],
                    f[k]
                );
            }
        }
    }
}

/// Leading-order patch corrections of model-notes finding 3, per wing:
/// ΔFx ≈ kL W² (a1 − a2)² / (π ε), ΔFz ≈ −kD W² |a1 − a2| (sin a1 − sin a2) / (π ε).
fn leading_patch_terms(c: &AeroCoeffs, wi: WingInputs, w0: f64, eps: f64) -> (f64, f64) {
    let w2 = (w0 * (1.0 + wi.u)).powi(2);
    let d = wi.a1 - wi.a2;
    let pi = std::f64::consts::PI;
    (
        c.k_lift * w2 * d * d / (pi * eps),
        -c.k_drag * w2 * d.abs() * (wi.a1.sin() - wi.a2.sin()) / (pi * eps),
    )
}

#[test]
fn patch_corrections_approach_leading_order_terms() {
    let p = VehicleParams::nominal();
    let c = AeroCoeffs::new(&p);
    let w0 = p.omega_star_rad_s();
    for wi in [
        WingInputs {
            a1: 0.6,
            a2: 0.5,
            u: 0.0,
        },
        WingInputs {
            a1: 0.45,
            a2: 0.55,
            u: 0.05,
        },
    ] {
        let mut prev = (f64::INFINITY, f64::INFINITY);
        for eps in [0.02, 0.01, 0.005, 0.0025] {
            let num = cycle_average_numeric(&c, Wing::Right, wi, eps, w0, StrokeRule::Physical);
            let cf = cycle_average_closed_form(&c, Wing::Right, wi, w0);
            let (lx, lz) = leading_patch_terms(&c, wi, w0, eps);
            let rx = (num[0] - cf[0]) / lx;
            let rz = (num[2] - cf[2]) / lz;
            eprintln!("{wi:?} eps {eps}: ratio Fx {rx:.5}, Fz {rz:.5}");
            // The ratios converge to 1 with error O(ε²): measured 1.0020, 1.0005,
            // 1.00012, 1.00003 (and 0.9978 … 0.99997) as ε halves.
            assert!(
                (rx - 1.0).abs() < prev.0 && (rz - 1.0).abs() < prev.1,
                "not converging at eps {eps}"
            );
            prev = ((rx - 1.0).abs(), (rz - 1.0).abs());
        }
        assert!(
            prev.0 < 1e-4 && prev.1 < 1e-4,
            "ratio error at eps 0.0025: {prev:?}"
        );
    }
}

/// `jac` against central finite differences (h = 1e-6) of the averaged loads at
/// `op`, to 1e-6 of each row's largest entry (a vanishing row must vanish).
fn assert_matches_finite_differences(
    c: &AeroCoeffs,
    op: &[f64; 6],
    w0: f64,
    jac: &flapmav_core::cdm::Matrix6,
) {
    let h = 1e-6;
    for j in 0..6 {
        let (mut up, mut dn) = (*op, *op);
        up[j] += h;
        dn[j] -= h;
        let (lu, ld) = (averaged_loads(c, &up, w0), averaged_loads(c, &dn, w0));
        for i in 0..6 {
            let fd = (lu[i] - ld[i]) / (2.0 * h);
            let row_scale = jac.row(i).amax();
            if row_scale == 0.0 {
                assert!(fd.abs() < 1e-15, "row {i} should vanish");
                continue;
            }
            assert!(
                (fd - jac[(i, j)]).abs() <= 1e-8 * row_scale, // central differences: ~1e-10
                "J[{i}][{j}] {} vs fd {fd}",
                jac[(i, j)]
            );
        }
    }
}

#[test]
fn control_jacobian_off_hover_equals_finite_differences() {
    // Away from trim (u ≠ 0, split amplitudes, offset roots) every term of the general
    // derivatives of Eq. (4.4)–(4.34) counts, e.g. the (1 + u) of ∂ω²/∂u.
    let p = VehicleParams {
        root_dz_right_m: 2e-4,
        root_dx_left_m: -1e-4,
        ..VehicleParams::nominal()
    };
    let w0 = p.omega_star_rad_s();
    let c = AeroCoeffs::new(&p);
    let op = [0.12, -0.08, 0.61, 0.44, 0.38, 0.55];
    assert_matches_finite_differences(&c, &op, w0, &control_jacobian(&c, &op, w0));
}

#[test]
fn control_effectiveness_matches_reference_printed_forms_and_finite_differences() {
    let p = VehicleParams::nominal();
    let w0 = p.omega_star_rad_s();
    let ba = control_effectiveness(&p, w0);
    // Reference vectors (closed form of Eq. 4.37-4.38).
    let v = vectors();
    let rows = v["constants"]["B_A"].as_array().expect("B_A");
    for (i, row) in rows.iter().enumerate() {
        let want: Vec<f64> = row
            .as_array()
            .expect("row")
            .iter()
            .map(|x| x.as_f64().expect("num"))
            .collect();
        let scale = want.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for j in 0..6 {
            let tol = 1e-12 * scale.max(1e-30);
            assert!(
                (ba[(i, j)] - want[j]).abs() <= tol,
                "B_A[{i}][{j}] {} vs {}",
                ba[(i, j)],
                want[j]
            );
        }
    }
    // Eq. (4.38) as printed.
    let [b43, b53, b61, b63] = printed_b_entries(&p, w0);
    for (got, want) in [
        (ba[(3, 2)], b43),
        (ba[(4, 2)], b53),
        (ba[(5, 0)], b61),
        (ba[(5, 2)], b63),
    ] {
        assert!((got - want).abs() <= 1e-12 * want.abs(), "{got} vs {want}");
    }
    // Central finite differences of the averaged loads.
    assert_matches_finite_differences(&AeroCoeffs::new(&p), &TRIM_INPUTS, w0, &ba);
    // Rank 4: two singular values vanish.
    let mut sv: Vec<f64> = ba.singular_values().iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    eprintln!("B_A singular values: {sv:?}");
    assert!(
        sv[3] > 1e-8 * sv[0] && sv[4] < 1e-14 * sv[0] && sv[5] < 1e-14 * sv[0],
        "{sv:?}"
    );
}

#[test]
fn linear_cdm_equals_numerical_jacobian_of_nonlinear_cdm() {
    for p in [VehicleParams::nominal(), VehicleParams::perturbed()] {
        let w0 = p.omega_star_rad_s();
        let (a, b) = linear_cdm(&p, w0);
        let x0 = [0.0; 12];
        let f0 = nonlinear_cdm(&p, w0, &x0, &TRIM_INPUTS);
        assert!(
            f0.iter().all(|v| v.abs() < 1e-12),
            "hover is an equilibrium of the CDM: {f0:?}"
        );
        let h = 1e-6;
        for j in 0..12 {
            let (mut up, mut dn) = (x0, x0);
            up[j] += h;
            dn[j] -= h;
            let (fu, fd) = (
                nonlinear_cdm(&p, w0, &up, &TRIM_INPUTS),
                nonlinear_cdm(&p, w0, &dn, &TRIM_INPUTS),
            );
            for i in 0..12 {
                let d = (fu[i] - fd[i]) / (2.0 * h);
                assert!(
                    (d - a[(i, j)]).abs() <= 1e-8 * (1.0 + a[(i, j)].abs()),
                    "A[{i}][{j}] {} vs {d}",
                    a[(i, j)]
                );
            }
        }
        for j in 0..6 {
            let (mut up, mut dn) = (TRIM_INPUTS, TRIM_INPUTS);
            up[j] += h;
            dn[j] -= h;
            let (fu, fd) = (
                nonlinear_cdm(&p, w0, &x0, &up),
                nonlinear_cdm(&p, w0, &x0, &dn),
            );
            for i in 0..12 {
                let d = (fu[i] - fd[i]) / (2.0 * h);
                let scale = b.row(i).amax().max(1e-30);
                assert!(
                    (d - b[(i, j)]).abs() <= 1e-6 * scale,
                    "B[{i}][{j}] {} vs {d}",
                    b[(i, j)]
                );
            }
        }
    }
}

#[test]
fn output_selection_table_matches_sec_6_1() {
    let p = VehicleParams::nominal();
    let (a, b) = linear_cdm(&p, p.omega_star_rad_s());
    let expected: [(Option<[usize; 4]>, usize, Option<usize>); 6] = [
        (Some([2, 4, 2, 2]), 4, Some(2)), // x y z φ
        (Some([2, 4, 2, 2]), 3, None),    // x y z θ
        (Some([2, 4, 2, 2]), 3, None),    // x y z ψ
        (Some([2, 2, 2, 2]), 4, Some(4)), // x φ θ ψ
        (Some([4, 2, 2, 2]), 3, None),    // y φ θ ψ
        (Some([2, 2, 2, 2]), 3, None),    // z φ θ ψ
    ];
    for (case, (rd, rank, internal)) in THESIS_CASES.iter().zip(expected) {
        let sel = output_selection(&a, &b, *case);
        eprintln!(
            "{:?}: r = {:?}, rank {}, internal {:?}",
            sel.names(),
            sel.relative_degrees,
            sel.rank,
            sel.internal_dim
        );
        assert_eq!(
            sel.relative_degrees.map(|r| r.unwrap_or(0)),
            rd.unwrap_or([0; 4]),
            "{:?}",
            sel.names()
        );
        assert_eq!(
            sel.rank,
            rank,
            "{:?}: singular values {:?}",
            sel.names(),
            sel.singular_values
        );
        assert_eq!(sel.internal_dim, internal, "{:?}", sel.names());
    }
}

#[test]
fn normal_form_reproduces_eq_6_14_to_6_20() {
    let p = VehicleParams::nominal();
    let nf = normal_form(&p, p.omega_star_rad_s());
    // b5 = 77.3034 is not an independent check of the model: J_yy was chosen to
    // give it (model-notes). What this tests is that the numerical normal form
    // (B5 from B_A and G1+) equals the closed form b5 = −(m/J_yy)(Δx + …x_cp).
    assert!((nf.b5 - 77.3034).abs() <= 1e-4 * 77.3034, "b5 = {}", nf.b5);
    assert!((nf.b5 - b5_closed_form(&p)).abs() <= 1e-10 * nf.b5);
    // The perturbed vehicle's α = 36° (sin α ≠ cos α, unlike the nominal 45°): an
    // independent reimplementation of the closed form gives 56.19129636484586.
    let q = VehicleParams::perturbed();
    let nq = normal_form(&q, q.omega_star_rad_s());
    for b5 in [nq.b5, b5_closed_form(&q)] {
        assert!(
            (b5 - 56.191_296_364_845_86).abs() <= 1e-10 * 56.19,
            "b5 = {b5}"
        );
    }
    assert!(
        (nf.b5_b3_pinv - nf.b5).abs() <= 1e-10 * nf.b5,
        "B5 B3+ = {}",
        nf.b5_b3_pinv
    );
    // B_i G1+ are the unit rows; B5 G1+ = [0 0 b5 0].
    for i in 0..4 {
        for j in 0..4 {
            let want = if i == j { 1.0 } else { 0.0 };
            assert!(
                (nf.products[(i, j)] - want).abs() < 1e-10,
                "row {i}: {:?}",
                nf.products.row(i)
            );
        }
    }
    for j in [0, 1, 3] {
        assert!(nf.products[(4, j)].abs() < 1e-9 * nf.b5);
    }
    // G1 G2 = 0 and G2 has orthonormal columns.
    let g1g2 = nf.g1 * nf.g2;
    assert!(g1g2.amax() < 1e-12 * nf.g1.amax(), "G1 G2 = {g1g2}");
    let gram = nf.g2.transpose() * nf.g2;
    assert!((gram - nalgebra::Matrix2::identity()).amax() < 1e-12);
    // Zero dynamics eigenvalues ±sqrt(b5 g) = ±27.5521 (Eq. 6.20).
    let [(l1, i1), (l2, i2)] = nf.zero_eigenvalues;
    assert!(i1 == 0.0 && i2 == 0.0);
    assert_eq!(
        (round_to(l1, 4), round_to(l2, 4)),
        (27.5521, -27.5521),
        "{l1}, {l2}"
    );
}

/// Rows of `docs/model.md`'s patch table ("How wrong the averaged model is"):
/// both wings, a1 = 0.5 + d/2, a2 = 0.5 − d/2, u = 0, ω0 = ω*, ε = 0.1; the
/// blade-element average minus the closed form, to the table's two figures.
#[test]
fn patch_table_rows() {
    let p = VehicleParams::nominal();
    let c = AeroCoeffs::new(&p);
    let w0 = p.omega_star_rad_s();
    let mg = p.mass_kg * p.gravity_m_s2;
    // (a1 − a2, closed-form F̄z/mg, ΔF̄x/mg, ΔF̄z/mg, closed-form M̄y, ΔM̄y N·m)
    let rows = [
        (0.02, 0.0354, 1.3e-2, -1.0e-2, 2.01e-7, -5.9e-8),
        (0.1, 0.1771, 2.7e-1, -2.2e-1, 1.01e-6, -1.25e-6),
        (-0.05, -0.0886, 5.7e-2, 4.8e-2, -5.03e-7, 2.7e-7),
    ];
    for (d, fz, dfx, dfz, my, dmy) in rows {
        let wi = WingInputs {
            a1: 0.5 + d / 2.0,
            a2: 0.5 - d / 2.0,
            u: 0.0,
        };
        let (mut cf, mut num) = ([0.0; 6], [0.0; 6]);
        for wing in Wing::BOTH {
            let a = cycle_average_closed_form(&c, wing, wi, w0);
            let b = cycle_average_numeric(&c, wing, wi, 0.1, w0, StrokeRule::Physical);
            for k in 0..6 {
                cf[k] += a[k];
                num[k] += b[k];
            }
        }
        let got = [
            cf[2] / mg,
            (num[0] - cf[0]) / mg,
            (num[2] - cf[2]) / mg,
            cf[4],
            num[4] - cf[4],
        ];
        for (g, want) in got.iter().zip([fz, dfx, dfz, my, dmy]) {
            // Two significant figures (three for the closed forms).
            assert!((g / want - 1.0).abs() <= 0.05, "d = {d}: {got:?}");
        }
    }
}

/// The left wing is the mirror image (y → −y) of the right wing: a vehicle
/// with the roots swapped between the wings has, at every phase, left-wing
/// loads equal to the other's right-wing loads with Fy, Mx, Mz negated. Each
/// wing's root enters only its own loads (so asymmetric roots are needed).
#[test]
fn left_wing_loads_mirror_the_right_wing_with_swapped_roots() {
    let p = VehicleParams {
        root_dx_right_m: -0.002,
        root_dx_left_m: -0.006,
        root_dz_right_m: 0.0015,
        root_dz_left_m: -0.001,
        ..VehicleParams::nominal()
    };
    let q = VehicleParams {
        root_dx_right_m: p.root_dx_left_m,
        root_dx_left_m: p.root_dx_right_m,
        root_dz_right_m: p.root_dz_left_m,
        root_dz_left_m: p.root_dz_right_m,
        ..p
    };
    let (cp, cq) = (AeroCoeffs::new(&p), AeroCoeffs::new(&q));
    let w0 = p.omega_star_rad_s();
    let mirror = [1.0, -1.0, 1.0, -1.0, 1.0, -1.0];
    let wi = WingInputs {
        a1: 0.62,
        a2: 0.41,
        u: 0.05,
    };
    let shape = flapmav_core::wingbeat::CycleShape::new(wi.a1, wi.a2, 0.1);
    let w = w0 * (1.0 + wi.u);
    for j in 0..97 {
        let lambda = std::f64::consts::TAU * (j as f64 + 0.3) / 97.0;
        let seg = shape.segment_of(lambda);
        let rule = StrokeRule::Physical;
        let left = wing_loads_at(&cp, Wing::Left, &shape, seg, lambda, w, rule);
        let right = wing_loads_at(&cq, Wing::Right, &shape, seg, lambda, w, rule);
        for k in 0..6 {
            let scale = if k < 3 { 1e-3 } else { 1e-5 };
            assert!(
                (left[k] - mirror[k] * right[k]).abs() <= 1e-15 * scale,
                "λ = {lambda}, component {k}: {} vs {}",
                left[k],
                mirror[k] * right[k]
            );
        }
    }
    for eps in [0.0, 0.1] {
        let left = cycle_average_numeric(&cp, Wing::Left, wi, eps, w0, StrokeRule::Physical);
        let right = cycle_average_numeric(&cq, Wing::Right, wi, eps, w0, StrokeRule::Physical);
        let cf_left = cycle_average_closed_form(&cp, Wing::Left, wi, w0);
        let cf_right = cycle_average_closed_form(&cq, Wing::Right, wi, w0);
        for k in 0..6 {
            let scale = if k < 3 { 1e-3 } else { 1e-5 };
            assert!((left[k] - mirror[k] * right[k]).abs() <= 1e-15 * scale);
            assert!((cf_left[k] - mirror[k] * cf_right[k]).abs() <= 1e-15 * scale);
        }
    }
}

/// An independently computed (mutation-audit) left-wing M̄y at an offset left
/// root, Δx_L = −6 mm (Δx_R −5 mm), ε = 0, a1 = 0.6, a2 = 0.4, u = 0, ω*:
/// M̄y = −(kD Δx + (kL cos α + kD sin α) x_cp)/(2π) · (I5(a1) a1² − I5(a2) a2²) ω*².
#[test]
fn left_wing_pitch_moment_at_an_offset_root_equals_the_independent_value() {
    let p = VehicleParams {
        root_dx_left_m: -0.006,
        ..VehicleParams::nominal()
    };
    let c = AeroCoeffs::new(&p);
    let wi = WingInputs {
        a1: 0.6,
        a2: 0.4,
        u: 0.0,
    };
    let want = 1.160_389_280_087_672_6e-6;
    let w0 = p.omega_star_rad_s();
    let cf = cycle_average_closed_form(&c, Wing::Left, wi, w0)[4];
    let num = cycle_average_numeric(&c, Wing::Left, wi, 0.0, w0, StrokeRule::Physical)[4];
    for got in [cf, num] {
        assert!((got - want).abs() <= 1e-12 * want, "{got} vs {want}");
    }
}

/// `stroke_rule = "thesis"` labels the segments S0…S4 [Down, Down, Up, Down,
/// Down] whatever the sign of μ̇; with a2 > a1 the patches move the wing the
/// other way, so the two rules differ there. Right wing, a1 = 0.3, a2 = 0.6,
/// ε = 0.1, u = 0, ω*: the thesis rule's cycle averages (mutation-audit
/// values), and the physical rule's F̄z of the opposite sign.
#[test]
fn thesis_stroke_rule_cycle_averages() {
    let p = VehicleParams::nominal();
    let c = AeroCoeffs::new(&p);
    let wi = WingInputs {
        a1: 0.3,
        a2: 0.6,
        u: 0.0,
    };
    let w0 = p.omega_star_rad_s();
    let thesis = cycle_average_numeric(&c, Wing::Right, wi, 0.1, w0, StrokeRule::Thesis);
    let physical = cycle_average_numeric(&c, Wing::Right, wi, 0.1, w0, StrokeRule::Physical);
    for (k, want) in [
        (2, -1.054_047_354_594_369_3e-3),
        (3, -1.474_471_821_983_7e-5),
        (4, -6.775_282_933_770_366e-6),
    ] {
        assert!(
            (thesis[k] - want).abs() <= 1e-11 * want.abs(),
            "component {k}: {} vs {want}",
            thesis[k]
        );
    }
    let want = 6.286_177_698_085e-4;
    assert!(
        (physical[2] - want).abs() <= 1e-11 * want,
        "{}",
        physical[2]
    );
    // With equal amplitudes the patches are still (Δa = 0): the rules agree.
    let even = WingInputs { a2: 0.3, ..wi };
    let a = cycle_average_numeric(&c, Wing::Right, even, 0.1, w0, StrokeRule::Thesis);
    let b = cycle_average_numeric(&c, Wing::Right, even, 0.1, w0, StrokeRule::Physical);
    assert_eq!(a, b);
}
