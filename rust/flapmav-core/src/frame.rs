//! The frame split: one step of the flight equations (5.1)–(5.3) with the
//! translation and the angular momentum integrated in the body frame frozen at
//! the step start.
//!
//! Over a step [0, h] let B₀ be the body frame at τ = 0 (an inertial frame for
//! the step) and Q(τ) the rotation taking body(τ) coordinates to B₀ ones,
//! Q̇ = Q \[ω\]×, Q(τ) = exp(\[δ(τ)\]×). In B₀ the flight equations lose their
//! transport terms: the velocity V = Q v and the angular momentum H = Q J ω obey
//!
//! V̇ = Q a_v + R₀ g_I,   Ḣ = Q M,   ṗ = R₀ᵀ V,
//!
//! so gravity is constant, ω × v and ω × Jω vanish, and position, velocity and
//! angular momentum are quadratures of the loads rotated by Q (the loads
//! depend on time only, Eq. 2.1–2.10). The rotation vector follows
//! δ̇ = ω + ½ δ × ω + (1/12) δ × (δ × ω) + O(|δ|⁴ |ω|) (the inverse derivative
//! of the exponential map); δ at the step's Gauss nodes comes from a few
//! collocation sweeps (ω at the nodes from H, δ from ω), starting from the
//! rate impulses. The attitude at the step end is R = Q(h)ᵀ R₀, read back as
//! Euler angles and their sines and cosines.
//!
//! Measured against classic RK4 at 2048 steps per wingbeat (tests/truth_model.rs):
//! ≤ 1e-6 relative position error after 0.25 s at 6 steps per beat in the planar
//! hover of the accuracy test, a 3-D hover and a 34 rad/s tumble, where
//! [`crate::impulse`]'s scheme needs 20 (planar) to 24 (3-D) steps. Its step
//! costs more (five load nodes per wing, K² sums), so it is offered for accuracy,
//! not as the default.

// (Index loops mirror the node-matrix sums Σⱼ a[i][j] fⱼ of the equations.)
#![allow(clippy::needless_range_loop)]

use crate::dynamics::{KinematicMaps, RigidBody, State};
use crate::real::build;

/// Gauss–Legendre nodes per step.
pub const NODES: usize = 5;

/// Collocation sweeps for δ at the nodes of a full step (2: converged in the
/// tumble test, a third changes the attitude by < 3e-9 rad; 1 leaves ~2e-6 rad
/// there). A short step that turns the body by < 1e-3 rad needs one.
pub const SWEEPS: usize = 2;

type V3 = [f64; 3];

/// The 5-point Gauss–Legendre rule on [0, 1] with its integration matrices:
/// for node values fᵢ of a function f, `Σⱼ a[i][j] fⱼ` = ∫₀^{cᵢ} p and
/// `Σⱼ b[i][j] fⱼ` = ∫₀^{cᵢ} (cᵢ − s) p(s) ds, p the degree-4 interpolant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeRule {
    /// Nodes cᵢ.
    pub nodes: [f64; NODES],
    /// Weights wᵢ (Σ = 1).
    pub weights: [f64; NODES],
    /// ∫₀^{cᵢ} Lⱼ.
    pub a: [[f64; NODES]; NODES],
    /// ∫₀^{cᵢ} (cᵢ − s) Lⱼ(s) ds.
    pub b: [[f64; NODES]; NODES],
}

/// The 5-point rule (40-digit values rounded to 17 digits; `rule_is_exact_on_polynomials` checks them).
#[allow(clippy::excessive_precision)] // (17 significant digits, as computed)
pub const GAUSS5: NodeRule = NodeRule {
    nodes: [
        0.046_910_077_030_668_004,
        0.230_765_344_947_158_45,
        0.5,
        0.769_234_655_052_841_55,
        0.953_089_922_969_332,
    ],
    weights: [
        0.118_463_442_528_094_54,
        0.239_314_335_249_683_23,
        0.284_444_444_444_444_44,
        0.239_314_335_249_683_23,
        0.118_463_442_528_094_54,
    ],
    a: [
        [
            0.059_231_721_264_047_272,
            -0.019_570_364_359_076_037,
            0.011_254_400_818_642_956,
            -0.005_593_793_660_812_184_9,
            0.001_588_112_967_865_998_5,
        ],
        [
            0.128_151_005_670_045_28,
            0.119_657_167_624_841_62,
            -0.024_592_114_619_642_2,
            0.010_318_280_670_683_357,
            -0.002_768_994_398_769_603,
        ],
        [
            0.113_776_288_004_224_6,
            0.260_004_651_680_641_52,
            0.142_222_222_222_222_22,
            -0.020_690_316_430_958_285,
            0.004_687_154_523_869_941_2,
        ],
        [
            0.121_232_436_926_864_15,
            0.228_996_054_578_999_88,
            0.309_036_559_064_086_64,
            0.119_657_167_624_841_62,
            -0.009_687_563_141_950_739_7,
        ],
        [
            0.116_875_329_560_228_55,
            0.244_908_128_910_495_42,
            0.273_190_043_625_801_49,
            0.258_884_699_608_759_27,
            0.059_231_721_264_047_272,
        ],
    ],
    b: [
        [
            0.001_490_317_390_121_493_3,
            -0.000_622_596_797_603_699_23,
            0.000_361_532_379_902_009_86,
            -0.000_180_176_734_475_689_24,
            0.000_051_201_425_567_488_263,
        ],
        [
            0.021_471_935_143_877_698,
            0.005_917_090_017_285_914_1,
            -0.001_034_525_863_220_189_3,
            0.000_361_012_543_066_241_66,
            -0.000_089_189_626_719_149_141,
        ],
        [
            0.053_825_160_539_102_301,
            0.063_561_325_069_173_427,
            0.008_333_333_333_333_333_3,
            -0.000_870_387_430_975_116_78,
            0.000_150_568_489_366_055_82,
        ],
        [
            0.085_479_866_508_440_749,
            0.129_224_437_543_363_33,
            0.075_547_776_018_476_961,
            0.005_917_090_017_285_914_1,
            -0.000_308_192_820_434_893_53,
        ],
        [
            0.107_400_385_525_039_98,
            0.172_682_449_489_408_72,
            0.129_240_443_802_289_78,
            0.043_376_604_425_983_626,
            0.001_490_317_390_121_493_3,
        ],
    ],
};

/// The result of one frame-split step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameStep {
    /// State at the step end.
    pub x_end: State,
    /// (sin, cos) of the end attitude's φ, θ, ψ (from R, no library trigonometry).
    pub sc_end: [(f64, f64); 3],
    /// ∫₀^h x dτ (position from the same rotated-load quadrature as p; the rest by the Gauss rule at the nodes).
    pub integral: State,
}

#[inline(always)]
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Rodrigues coefficients (sin |δ| / |δ|, (1 − cos |δ|) / |δ|²) of exp(\[δ\]×).
#[inline(always)]
fn rodrigues(d: V3) -> (f64, f64) {
    let n2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if n2 < 1e-2 {
        // Taylor series in |δ|² to |δ|⁸ (remainder < 3e-18 for |δ| < 0.1; a
        // step turns by ~1e-3 rad at hover), reciprocal factorials as constants:
        // the divisions were the step's longest dependency chain.
        const A: [f64; 5] = [1.0, -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362_880.0];
        const B: [f64; 5] = [
            0.5,
            -1.0 / 24.0,
            1.0 / 720.0,
            -1.0 / 40_320.0,
            1.0 / 3_628_800.0,
        ];
        #[inline(always)]
        fn horner(c: &[f64; 5], x: f64) -> f64 {
            (((c[4] * x + c[3]) * x + c[2]) * x + c[1]) * x + c[0]
        }
        (horner(&A, n2), horner(&B, n2))
    } else {
        // Half-angle forms: 1 − cos |δ| would cancel.
        let n = n2.sqrt();
        let (s, c) = (0.5 * n).sin_cos();
        (2.0 * s * c / n, 2.0 * s * s / n2)
    }
}

/// exp(\[δ\]×) v (or its transpose, exp(−\[δ\]×) v) with Rodrigues coefficients `ab`.
#[inline(always)]
fn rotate(d: V3, ab: (f64, f64), v: V3, transpose: bool) -> V3 {
    let d = if transpose { [-d[0], -d[1], -d[2]] } else { d };
    let c1 = cross(d, v);
    let c2 = cross(d, c1);
    [
        v[0] + ab.0 * c1[0] + ab.1 * c2[0],
        v[1] + ab.0 * c1[1] + ab.1 * c2[1],
        v[2] + ab.0 * c1[2] + ab.1 * c2[2],
    ]
}

/// dexp⁻¹ to third order: the rate of δ for body rate ω.
#[inline(always)]
fn delta_rate(d: V3, w: V3) -> V3 {
    let c1 = cross(d, w);
    let c2 = cross(d, c1);
    [
        w[0] + 0.5 * c1[0] + c2[0] * (1.0 / 12.0),
        w[1] + 0.5 * c1[1] + c2[1] * (1.0 / 12.0),
        w[2] + 0.5 * c1[2] + c2[2] * (1.0 / 12.0),
    ]
}

#[inline(always)]
fn mat_vec(m: &[[f64; 3]; 3], a: V3) -> V3 {
    [
        m[0][0] * a[0] + m[0][1] * a[1] + m[0][2] * a[2],
        m[1][0] * a[0] + m[1][1] * a[1] + m[1][2] * a[2],
        m[2][0] * a[0] + m[2][1] * a[1] + m[2][2] * a[2],
    ]
}

/// Angle increment from (sin, cos) at the start to (sin, cos) at the end.
#[inline(always)]
fn angle_increment(s1: f64, c1: f64, s0: f64, c0: f64) -> f64 {
    let sd = s1 * c0 - c1 * s0;
    let cd = c1 * c0 + s1 * s0;
    if sd.abs() < 0.02 && cd > 0.0 {
        // asin series (remainder < 1e-20 for |x| < 0.02).
        let x2 = sd * sd;
        sd * (1.0
            + x2 * (1.0 / 6.0 + x2 * (3.0 / 40.0 + x2 * (5.0 / 112.0 + x2 * (35.0 / 1152.0)))))
    } else {
        sd.atan2(cd)
    }
}

/// Euler angles (continuing from `x0`'s) and their (sin, cos) of the attitude
/// R = Q(δ)ᵀ R₀, R₀ᵀ = `rt0`.
#[inline(always)]
fn attitude_of(
    rt0: &[[f64; 3]; 3],
    d: V3,
    ab: (f64, f64),
    x0: &State,
    sc0: &[(f64, f64); 3],
) -> ([f64; 3], [(f64, f64); 3]) {
    // Columns of R are Qᵀ times the columns of R₀ (the rows of R₀ᵀ).
    let c0 = rotate(d, ab, rt0[0], true);
    let c1 = rotate(d, ab, rt0[1], true);
    let c2 = rotate(d, ab, rt0[2], true);
    // Eq. (5.2): R[2][0] = sin θ, R[2][1] = −cos θ sin φ, R[2][2] = cos θ cos φ,
    // R[1][0] = −sin ψ cos θ, R[0][0] = cos ψ cos θ.
    // R fixes (φ, θ, ψ) up to the branch (φ ± π, π − θ, ψ ± π), i.e. the sign of
    // cos θ. Keep the start's branch away from the singularity; near it take the
    // branch with the smaller change, so a pitch through ±π/2 continues as θ > π/2
    // (as RK4 on the Euler rates does) instead of jumping.
    let st = c0[2];
    let ct_abs = (c0[0] * c0[0] + c0[1] * c0[1]).sqrt(); // (a unit vector's: no overflow)
    let branch = |ct: f64| {
        let inv_ct = 1.0 / ct;
        let sc = [
            (-c1[2] * inv_ct, c2[2] * inv_ct),
            (st, ct),
            (-c0[1] * inv_ct, c0[0] * inv_ct),
        ];
        let dang: [f64; 3] = build(|k| angle_increment(sc[k].0, sc[k].1, sc0[k].0, sc0[k].1));
        (dang, sc)
    };
    let (dang, sc) = if ct_abs > 0.3 {
        branch(ct_abs.copysign(sc0[1].1))
    } else {
        let (a, b) = (branch(ct_abs), branch(-ct_abs));
        let size = |d: &[f64; 3]| d[0].abs() + d[1].abs() + d[2].abs();
        if size(&b.0) < size(&a.0) { b } else { a }
    };
    (build(|k| x0[3 + k] + dang[k]), sc)
}

/// Rodrigues coefficients, the rotated moments Q M and the body rates
/// ω = J⁻¹ Qᵀ (J ω₀ + ∫ Q M) at the nodes, for the rotations `d` there.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn node_rates(
    ha: &[[f64; NODES]; NODES],
    inv_j: V3,
    h0: V3,
    moments: &[V3; NODES],
    d: &[V3; NODES],
) -> ([(f64, f64); NODES], [V3; NODES], [V3; NODES]) {
    let ab: [(f64, f64); NODES] = build(|i| rodrigues(d[i]));
    let qm: [V3; NODES] = build(|i| rotate(d[i], ab[i], moments[i], false));
    let mut om = [[0.0; 3]; NODES];
    for i in 0..NODES {
        let mut hb = h0;
        for m in 0..NODES {
            for k in 0..3 {
                hb[k] += ha[i][m] * qm[m][k];
            }
        }
        let hb = rotate(d[i], ab[i], hb, true);
        om[i] = [hb[0] * inv_j[0], hb[1] * inv_j[1], hb[2] * inv_j[2]];
    }
    (ab, qm, om)
}

/// One frame-split step of length `h` from `x0` (attitude trig `sc0`) under the
/// body accelerations `acc` = [F/m, J⁻¹M] at the rule's nodes, with `sweeps`
/// collocation sweeps for the rotation ([`SWEEPS`] on full steps). Eq. (5.1)–(5.3).
#[inline(always)]
pub fn frame_step(
    body: &RigidBody,
    x0: &State,
    sc0: &[(f64, f64); 3],
    h: f64,
    sweeps: usize,
    acc: &[[f64; 6]; NODES],
) -> FrameStep {
    let rule = &GAUSS5;
    let j = body.inertia_kg_m2;
    let inv_j = j.map(|v| 1.0 / v);
    // h · (integration matrix), shared by every sweep.
    let mut ha = [[0.0; NODES]; NODES];
    for (row, a) in ha.iter_mut().zip(&rule.a) {
        *row = a.map(|v| h * v);
    }
    let omega0 = [x0[9], x0[10], x0[11]];
    let h0 = [j[0] * omega0[0], j[1] * omega0[1], j[2] * omega0[2]];
    let moments: [V3; NODES] = build(|i| [j[0] * acc[i][3], j[1] * acc[i][4], j[2] * acc[i][5]]);
    // Predictor: δ(τ) ≈ ω₀ τ + ω̇₀ τ²/2 + W_ω(τ) (gyroscopic ω̇₀, rate impulse W_ω).
    let gyro = cross(omega0, h0);
    let omega_dot = [
        -gyro[0] * inv_j[0],
        -gyro[1] * inv_j[1],
        -gyro[2] * inv_j[2],
    ];
    let mut d: [V3; NODES] = build(|i| {
        let tau = h * rule.nodes[i];
        build(|k| {
            let w: f64 = (0..NODES).map(|m| rule.b[i][m] * acc[m][3 + k]).sum();
            omega0[k] * tau + omega_dot[k] * (0.5 * tau * tau) + h * h * w
        })
    });
    // ω at the nodes from H = J ω₀ + ∫ Q M in B₀, for the current δ.
    for _ in 0..sweeps {
        let (_, _, om) = node_rates(&ha, inv_j, h0, &moments, &d);
        let rate: [V3; NODES] = build(|i| delta_rate(d[i], om[i]));
        let mut nd = [[0.0; 3]; NODES];
        for i in 0..NODES {
            for m in 0..NODES {
                for k in 0..3 {
                    nd[i][k] += ha[i][m] * rate[m][k];
                }
            }
        }
        d = nd;
    }
    let (ab, qm, om) = node_rates(&ha, inv_j, h0, &moments, &d);
    let qa: [V3; NODES] = build(|i| rotate(d[i], ab[i], [acc[i][0], acc[i][1], acc[i][2]], false));

    // Step-end rotation, angular momentum, velocity and position in B₀.
    let mut d_end = [0.0; 3];
    let mut h_end = h0;
    let mut dv = [0.0; 3];
    let mut dp = [0.0; 3];
    let mut dpi = [0.0; 3];
    for i in 0..NODES {
        let w = h * rule.weights[i];
        let r = 1.0 - rule.nodes[i];
        let rate = delta_rate(d[i], om[i]);
        for k in 0..3 {
            d_end[k] += w * rate[k];
            h_end[k] += w * qm[i][k];
            dv[k] += w * qa[i][k];
            dp[k] += w * h * r * qa[i][k];
            dpi[k] += w * h * h * 0.5 * r * r * qa[i][k];
        }
    }
    let ab_end = rodrigues(d_end);
    let hb = rotate(d_end, ab_end, h_end, true);
    let maps0 = KinematicMaps::new(sc0);
    let rt0 = maps0.rt;
    let g_i = [-body.gravity_m_s2, 0.0, 0.0];
    let v0 = [x0[6], x0[7], x0[8]];
    let v0_i = mat_vec(&rt0, v0);
    let dp_i = mat_vec(&rt0, dp);
    let dpi_i = mat_vec(&rt0, dpi);
    let (ang, sc_end) = attitude_of(&rt0, d_end, ab_end, x0, sc0);
    // v = R V = Qᵀ (R₀ V), and R₀ V = v₀ + ∫ Q a_v + R₀ g_I h is the B₀ velocity.
    let g_b0: V3 = build(|k| rt0[0][k] * g_i[0]);
    let v_b0: V3 = build(|k| v0[k] + dv[k] + g_b0[k] * h);
    let v_end = rotate(d_end, ab_end, v_b0, true);
    let mut x_end = [0.0; 12];
    for k in 0..3 {
        x_end[k] = x0[k] + v0_i[k] * h + g_i[k] * (0.5 * h * h) + dp_i[k];
        x_end[3 + k] = ang[k];
        x_end[6 + k] = v_end[k];
        x_end[9 + k] = hb[k] * inv_j[k];
    }

    // ∫x: position from the rotated-load quadrature (third impulse); attitude, velocity and rates by the Gauss rule at the
    // nodes (attitude read back from R at each node; v = Qᵀ V_B₀).
    let mut integral = [0.0; 12];
    for k in 0..3 {
        integral[k] = x0[k] * h + v0_i[k] * (0.5 * h * h) + g_i[k] * (h * h * h / 6.0) + dpi_i[k];
    }
    for i in 0..NODES {
        let w = h * rule.weights[i];
        let tau = h * rule.nodes[i];
        let (ang_i, _) = attitude_of(&rt0, d[i], ab[i], x0, sc0);
        let vb: V3 = build(|k| {
            v0[k] + g_b0[k] * tau + h * (0..NODES).map(|m| rule.a[i][m] * qa[m][k]).sum::<f64>()
        });
        let v_i = rotate(d[i], ab[i], vb, true);
        for k in 0..3 {
            integral[3 + k] += w * ang_i[k];
            integral[6 + k] += w * v_i[k];
            integral[9 + k] += w * om[i][k];
        }
    }
    FrameStep {
        x_end,
        sc_end,
        integral,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The series branch of [`rodrigues`] equals the closed form to round-off
    /// on both sides of its switch-over, and is exact at δ = 0.
    #[test]
    fn rodrigues_series_matches_closed_form() {
        assert_eq!(rodrigues([0.0; 3]), (1.0, 0.5));
        for n in [1e-4, 1e-3, 0.01, 0.05, 0.0999, 0.1001, 0.3] {
            let d = [0.6 * n, -0.8 * n, 0.0];
            let (a, b) = rodrigues(d);
            let (sa, sb) = (n.sin() / n, 2.0 * (0.5 * n).sin().powi(2) / (n * n));
            assert!(
                (a - sa).abs() < 4e-16 && (b - sb).abs() < 4e-16,
                "|δ| = {n}: {a} {b} vs {sa} {sb}"
            );
        }
    }

    /// One collocation sweep where a step turns the body by < 1e-3 rad (the
    /// short steps of `Vehicle`'s frame split) agrees with the full two to
    /// round-off: hover-like rates and loads, a step of 1/20 of a beat.
    #[test]
    fn one_sweep_suffices_on_short_slow_steps() {
        use crate::dynamics::attitude_sin_cos;
        use crate::params::VehicleParams;
        let body = RigidBody::new(&VehicleParams::nominal());
        let x0: State = [
            0.01, 0.0, 0.0, 0.02, 0.01, -0.01, 0.05, 0.01, -0.02, 1.0, -0.95, 0.8,
        ];
        let sc0 = attitude_sin_cos(&x0);
        let h = 1.0 / (241.0 * 20.0);
        let acc: [[f64; 6]; NODES] = build(|i| {
            let c = GAUSS5.nodes[i];
            [
                9.8 + 3.0 * c,
                0.4 - c,
                2.0 * c * c,
                50.0 * c,
                -300.0 + 600.0 * c,
                80.0 * c * c,
            ]
        });
        let one = frame_step(&body, &x0, &sc0, h, 1, &acc);
        let two = frame_step(&body, &x0, &sc0, h, SWEEPS, &acc);
        // End state to round-off (1e-14); the step mean (from the node values, which
        // converge one order later than the end) to < 1e-13.
        for k in 0..12 {
            let scale = x0[k].abs().max(1.0);
            let de = (one.x_end[k] - two.x_end[k]).abs() / scale;
            let di = (one.integral[k] - two.integral[k]).abs() / (scale * h);
            assert!(
                de <= 1e-14 && di <= 1e-13,
                "component {k}: end {de:e}, mean {di:e}"
            );
        }
        // (while on a full step of a fast tumble, ~0.03 rad, one sweep is
        // 2e-10 off: the reason full steps keep two)
        let mut fast = x0;
        fast[9..12].copy_from_slice(&[30.0, -20.0, 25.0]);
        let (h6, sc) = (1.0 / (241.0 * 6.0), attitude_sin_cos(&fast));
        let one = frame_step(&body, &fast, &sc, h6, 1, &acc);
        let two = frame_step(&body, &fast, &sc, h6, SWEEPS, &acc);
        let gap = (0..6)
            .map(|k| (one.x_end[3 + k] - two.x_end[3 + k]).abs())
            .fold(0.0, f64::max);
        assert!(gap > 1e-11, "{gap:e}");
    }

    /// The weights and matrices integrate polynomials of the stated degrees exactly.
    #[test]
    fn rule_is_exact_on_polynomials() {
        let r = &GAUSS5;
        for p in 0..=9i32 {
            let q = f64::from(p);
            let sum: f64 = (0..NODES).map(|i| r.weights[i] * r.nodes[i].powi(p)).sum();
            assert!((sum - 1.0 / (q + 1.0)).abs() < 2e-16, "weights, degree {p}");
        }
        for p in 0..=4i32 {
            let q = f64::from(p);
            for i in 0..NODES {
                let c = r.nodes[i];
                let a: f64 = (0..NODES).map(|m| r.a[i][m] * r.nodes[m].powi(p)).sum();
                let b: f64 = (0..NODES).map(|m| r.b[i][m] * r.nodes[m].powi(p)).sum();
                assert!(
                    (a - c.powi(p + 1) / (q + 1.0)).abs() < 5e-16,
                    "a, node {i}, degree {p}"
                );
                let want_b = c.powi(p + 2) / ((q + 1.0) * (q + 2.0));
                assert!((b - want_b).abs() < 5e-16, "b, node {i}, degree {p}");
            }
        }
    }

    /// Free rigid body without gravity's effect on rotation: a torque-free spin
    /// about a principal axis stays a spin with constant rate and the angle grows
    /// linearly; the velocity is carried without change of its inertial direction.
    #[test]
    fn torque_free_spin_and_free_fall_are_exact() {
        use crate::dynamics::attitude_sin_cos;
        use crate::params::VehicleParams;
        let body = RigidBody::new(&VehicleParams::nominal());
        let x0: State = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 3.0, 0.0, 0.0];
        let sc0 = attitude_sin_cos(&x0);
        let h = 1e-3;
        let s = frame_step(&body, &x0, &sc0, h, SWEEPS, &[[0.0; 6]; NODES]);
        // Roll spin: φ = 3 h, rates unchanged; u along body x = inertial x, free fall.
        assert!((s.x_end[3] - 3.0 * h).abs() < 1e-16);
        assert!((s.x_end[9] - 3.0).abs() < 1e-15 && s.x_end[10] == 0.0 && s.x_end[11] == 0.0);
        let g = body.gravity_m_s2;
        assert!((s.x_end[0] - (0.1 * h - 0.5 * g * h * h)).abs() < 1e-18);
        assert!((s.x_end[6] - (0.1 - g * h)).abs() < 1e-16);
        assert!(s.x_end[7].abs() < 1e-18 && s.x_end[8].abs() < 1e-18);
        assert!((s.sc_end[0].0 - (3.0 * h).sin()).abs() < 1e-16);
    }
}
