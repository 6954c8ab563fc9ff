//! Instantaneous blade-element loads of one wing in the body frame
//! (Sec. 2.2, Eq. 2.1–2.14).
//!
//! Geometry (see `docs/model.md`): the spar unit vector is e_s = [0, ±cos μ, sin μ]
//! (+ right, − left), its tangent t = ∂e_s/∂μ, and the direction of motion is
//! m = +t on the downstroke form, −t on the upstroke form. Then
//! F = L·x̂ − D·m (Eq. 2.6), r_cp = root + y_cp e_s + x_cp (sin α x̂ + cos α m)
//! (Eq. 2.9) and M = r_cp × F (Eq. 2.10).

use crate::params::VehicleParams;
use crate::real::{Lanes, Real};
use crate::wingbeat::{CycleShape, Stroke, StrokeRule, Wing};

/// Load vector [Fx, Fy, Fz, Mx, My, Mz] in body axes (N, N·m; moments about the CG).
pub type Loads = [f64; 6];

/// The per-vehicle constants the load formulas need, computed once from
/// [`VehicleParams`] (a cache for the hot loop, rebuilt whenever parameters
/// change; `T` = [`Lanes`] holds several vehicles' for the lockstep integrator).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AeroCoeffs<T = f64> {
    /// kL (kg·m), Eq. (2.2).
    pub k_lift: T,
    /// kD (kg·m), Eq. (2.2).
    pub k_drag: T,
    /// Chordwise centre of pressure x_cp (m).
    pub x_cp_m: T,
    /// Spanwise centre of pressure y_cp (m).
    pub y_cp_m: T,
    /// sin α.
    pub sin_alpha: T,
    /// cos α.
    pub cos_alpha: T,
    /// Wing roots relative to the CG, [right, left] (m).
    pub roots_m: [[T; 3]; 2],
}

impl<const L: usize> AeroCoeffs<Lanes<L>> {
    /// Lane i holds `coeffs(i)`.
    pub fn from_lanes(coeffs: impl Fn(usize) -> AeroCoeffs) -> Self {
        let c: [AeroCoeffs; L] = std::array::from_fn(coeffs);
        let root = |w: usize, k: usize| Lanes::gather(&c, |c| c.roots_m[w][k]);
        Self {
            k_lift: Lanes::gather(&c, |c| c.k_lift),
            k_drag: Lanes::gather(&c, |c| c.k_drag),
            x_cp_m: Lanes::gather(&c, |c| c.x_cp_m),
            y_cp_m: Lanes::gather(&c, |c| c.y_cp_m),
            sin_alpha: Lanes::gather(&c, |c| c.sin_alpha),
            cos_alpha: Lanes::gather(&c, |c| c.cos_alpha),
            roots_m: std::array::from_fn(|w| std::array::from_fn(|k| root(w, k))),
        }
    }
}

impl AeroCoeffs {
    /// Evaluate the derived constants of `p`.
    pub fn new(p: &VehicleParams) -> Self {
        let (sin_alpha, cos_alpha) = p.alpha_rad().sin_cos();
        Self {
            k_lift: p.k_lift(),
            k_drag: p.k_drag(),
            x_cp_m: p.x_cp_m(),
            y_cp_m: p.y_cp_m(),
            sin_alpha,
            cos_alpha,
            roots_m: [p.root_right_m(), p.root_left_m()],
        }
    }
}

#[inline(always)]
fn cross<T: Real>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Loads of one wing at wing position μ (rad) and rate μ̇ (rad/s) with the given
/// force form. Lift and drag L = kL μ̇², D = kD μ̇² (Eq. 2.1), force Eq. (2.6),
/// centre of pressure Eq. (2.9), moment r_cp × F (Eq. 2.10).
#[inline]
pub fn wing_loads(c: &AeroCoeffs, wing: Wing, stroke: Stroke, mu: f64, mu_dot: f64) -> Loads {
    let (s, co) = mu.sin_cos();
    wing_loads_sc(c, wing, stroke, s, co, mu_dot)
}

/// [`wing_loads`] with sin μ and cos μ supplied by the caller.
#[inline]
pub fn wing_loads_sc(
    c: &AeroCoeffs,
    wing: Wing,
    stroke: Stroke,
    sin_mu: f64,
    cos_mu: f64,
    mu_dot: f64,
) -> Loads {
    wing_loads_dir(c, wing, stroke_sign(stroke), sin_mu, cos_mu, mu_dot)
}

/// +1 for the downstroke form, −1 for the upstroke form.
#[inline]
pub fn stroke_sign(stroke: Stroke) -> f64 {
    match stroke {
        Stroke::Down => 1.0,
        Stroke::Up => -1.0,
    }
}

/// [`wing_loads_sc`] with the stroke form given by its sign `dir` (±1), for
/// any [`Real`] (several vehicles' wings at once with [`Lanes`]).
/// Eq. (2.1), (2.6), (2.9), (2.10).
#[inline(always)]
pub fn wing_loads_dir<T: Real>(
    c: &AeroCoeffs<T>,
    wing: Wing,
    dir: T,
    sin_mu: T,
    cos_mu: T,
    mu_dot: T,
) -> [T; 6] {
    let q = mu_dot * mu_dot;
    let lift = c.k_lift * q;
    let drag = c.k_drag * q;
    let side = match wing {
        Wing::Right => 1.0,
        Wing::Left => -1.0,
    };
    // Spar e_s and direction of motion m = dir * t (t = de_s/dmu); their x
    // components are 0 and do not enter.
    let e_s = [cos_mu * side, sin_mu];
    let m = [-dir * side * sin_mu, dir * cos_mu];
    let f = [lift, -drag * m[0], -drag * m[1]];
    let root = c.roots_m[wing.index()];
    let r = [
        root[0] + c.x_cp_m * c.sin_alpha,
        root[1] + c.y_cp_m * e_s[0] + c.x_cp_m * c.cos_alpha * m[0],
        root[2] + c.y_cp_m * e_s[1] + c.x_cp_m * c.cos_alpha * m[1],
    ];
    let mo = cross(r, f);
    [f[0], f[1], f[2], mo[0], mo[1], mo[2]]
}

/// Loads of one wing at phase λ of a cycle of shape `shape`, evaluated with the
/// formulas of segment `seg` (so the value at a segment boundary is that
/// segment's one-sided limit). `omega_wing_rad_s` = ω0 (1 + u) is the wing's
/// phase rate, so μ̇ = dμ/dλ · ω0 (1 + u) (Eq. 2.36/2.37).
#[inline]
pub fn wing_loads_at(
    c: &AeroCoeffs,
    wing: Wing,
    shape: &CycleShape,
    seg: usize,
    lambda: f64,
    omega_wing_rad_s: f64,
    rule: StrokeRule,
) -> Loads {
    match shape.stroke_in(seg, rule) {
        None => [0.0; 6],
        Some(stroke) => {
            let (mu, slope) = shape.mu_and_slope_in(seg, lambda);
            wing_loads(c, wing, stroke, mu, slope * omega_wing_rad_s)
        }
    }
}

/// The thesis's expanded moment formulas Eq. (2.11)–(2.14), kept as an
/// independent cross-check of [`wing_loads`] (the simulator uses the cross product).
pub fn expanded_moments(
    c: &AeroCoeffs,
    wing: Wing,
    stroke: Stroke,
    mu: f64,
    mu_dot: f64,
) -> [f64; 3] {
    let (s, co) = mu.sin_cos();
    let lift = c.k_lift * mu_dot * mu_dot;
    let drag = c.k_drag * mu_dot * mu_dot;
    let (ycp, xcp, ca, sa) = (c.y_cp_m, c.x_cp_m, c.cos_alpha, c.sin_alpha);
    let root = c.roots_m[wing.index()];
    let (dx, dz) = (root[0], root[2]);
    let half_w = root[1].abs();
    let lcd = (lift * ca + drag * sa) * xcp;
    match (wing, stroke) {
        // Eq. (2.11)
        (Wing::Right, Stroke::Up) => [
            drag * (ycp + half_w * co + dz * s),
            lift * (ycp * s + dz) - drag * dx * co - lcd * co,
            -drag * dx * s - lift * (half_w + ycp * co) - lcd * s,
        ],
        // Eq. (2.12)
        (Wing::Right, Stroke::Down) => [
            -drag * (ycp + half_w * co + dz * s),
            lift * (ycp * s + dz) + drag * dx * co + lcd * co,
            drag * dx * s - lift * (half_w + ycp * co) + lcd * s,
        ],
        // Eq. (2.13)
        (Wing::Left, Stroke::Up) => [
            drag * (-ycp - half_w * co - dz * s),
            lift * (ycp * s + dz) - drag * dx * co - lcd * co,
            drag * dx * s + lift * (half_w + ycp * co) + lcd * s,
        ],
        // Eq. (2.14)
        (Wing::Left, Stroke::Down) => [
            drag * (ycp + half_w * co + dz * s),
            lift * (ycp * s + dz) + drag * dx * co + lcd * co,
            -drag * dx * s + lift * (half_w + ycp * co) - lcd * s,
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng, rngs::StdRng};

    #[test]
    fn cross_product_equals_expanded_eq_2_11_to_2_14() {
        let mut rng = StdRng::seed_from_u64(7);
        for _ in 0..200 {
            let p = VehicleParams {
                root_dz_right_m: rng.random_range(-0.002..0.002),
                root_dz_left_m: rng.random_range(-0.002..0.002),
                root_dx_right_m: rng.random_range(-0.006..0.0),
                root_dx_left_m: rng.random_range(-0.006..0.0),
                alpha_deg: rng.random_range(20.0..70.0),
                ..VehicleParams::nominal()
            };
            let c = AeroCoeffs::new(&p);
            let mu = rng.random_range(-1.0..1.0);
            let mu_dot = rng.random_range(-900.0..900.0);
            for wing in Wing::BOTH {
                for stroke in [Stroke::Up, Stroke::Down] {
                    let l = wing_loads(&c, wing, stroke, mu, mu_dot);
                    let e = expanded_moments(&c, wing, stroke, mu, mu_dot);
                    let scale = l[3..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    for k in 0..3 {
                        assert!(
                            (l[3 + k] - e[k]).abs() <= 1e-12 * scale,
                            "{wing:?} {stroke:?} component {k}: {} vs {}",
                            l[3 + k],
                            e[k]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn force_forms_match_eq_2_6() {
        let c = AeroCoeffs::new(&VehicleParams::nominal());
        let (mu, mu_dot) = (0.3_f64, 500.0_f64);
        let (s, co) = mu.sin_cos();
        let l = c.k_lift * mu_dot * mu_dot;
        let d = c.k_drag * mu_dot * mu_dot;
        let cases = [
            (Wing::Right, Stroke::Down, [l, d * s, -d * co]),
            (Wing::Right, Stroke::Up, [l, -d * s, d * co]),
            (Wing::Left, Stroke::Down, [l, -d * s, -d * co]),
            (Wing::Left, Stroke::Up, [l, d * s, d * co]),
        ];
        for (wing, stroke, want) in cases {
            let got = wing_loads(&c, wing, stroke, mu, mu_dot);
            for k in 0..3 {
                assert!(
                    (got[k] - want[k]).abs() <= 1e-15 * l,
                    "{wing:?} {stroke:?} {k}"
                );
            }
        }
    }
}
