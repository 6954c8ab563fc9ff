//! Cycle-averaged loads (Chapter 3): the numerical average of the
//! instantaneous blade-element loads over one cycle, and the closed forms
//! Eq. (3.24)–(3.47) with the Bessel integrals of Eq. (3.8)–(3.21).
//!
//! The closed forms are exact for the idealised forcing without patches
//! (ε = 0); with ε > 0 the patches add loads that grow as 1/ε (model-notes
//! finding 3, `docs/model.md`).

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use crate::aero::{AeroCoeffs, Loads, wing_loads_at};
use crate::quadrature::integrate_cycle;
use crate::wingbeat::{CycleShape, StrokeRule, Wing, WingInputs};

/// I5(a) = I46(a) = ∫ cos²λ cos(a sin λ) over a half cycle = (π/2)(J0(a) + J2(a))
/// = π J1(a)/a. Eq. (3.15)/(3.20). Continuous at a = 0 (value π/2).
pub fn i5(a: f64) -> f64 {
    if a.abs() < 1e-8 {
        // π J1(a)/a = π/2 (1 − a²/8 + …)
        FRAC_PI_2 * (1.0 - a * a / 8.0)
    } else {
        PI * libm::j1(a) / a
    }
}

/// dI5/da = −π J2(a)/a (model-notes; used in Eq. 4.9–4.11).
pub fn di5_da(a: f64) -> f64 {
    if a.abs() < 1e-8 {
        // J2(a)/a ≈ a/8
        -PI * a / 8.0
    } else {
        -PI * libm::jn(2, a) / a
    }
}

/// a² I5(a) = π a J1(a), the combination every closed form uses (no 0/0 at a = 0);
/// I5 of Eq. (3.15) with the Bessel form of model-notes (I5 = I46 = π J1(a)/a).
pub fn a2_i5(a: f64) -> f64 {
    PI * a * libm::j1(a)
}

/// d(a² I5(a))/da = a² I5′ + 2 a I5 = π a J0(a) (from d(a J1)/da = a J0), the
/// amplitude derivative in Eq. (4.8)–(4.34).
pub fn d_a2_i5(a: f64) -> f64 {
    PI * a * libm::j0(a)
}

/// k1 of Eq. (3.9): least-squares slope of I1(a) ≈ k1·a on the 101-point grid
/// a = 0, 0.01, …, 1 (the thesis's fit, 0.3201). Only a fit: I1 is π H1(a)/(2a)
/// with H1 a Struve function, and it cancels from every average (I1 + I3 = 0).
pub fn k1() -> f64 {
    let (num, den) = (0..=100).fold((0.0, 0.0), |(n, d), i| {
        let a = f64::from(i) / 100.0;
        (n + a * i1(a), d + a * a)
    });
    num / den
}

/// d1 = I5(0.5) = 2π J1(0.5) (Eq. 4.11).
pub fn d1() -> f64 {
    i5(0.5)
}

/// f1 = dI5/da at a = 0.5 = −2π J2(0.5) (Eq. 4.11).
pub fn f1() -> f64 {
    di5_da(0.5)
}

/// g1 = f1/4 + d1 (Eq. 4.12), computed as printed; it equals d(a² I5)/da at
/// a = 0.5 = (π/2) J0(0.5), the amplitude derivative of the z-force at hover.
pub fn g1() -> f64 {
    f1() / 4.0 + d1()
}

/// I1(a) = ∫₀^{π/2} cos²λ sin(a sin λ) dλ (Eq. 3.8), by quadrature. Eq. (3.9)
/// fits it as k1·a; it cancels from every average because I1 + I3 = 0.
pub fn i1(a: f64) -> f64 {
    let shape = CycleShape::new(a, a, 0.0);
    // Integrate over [0, π/2) only: segment 0 of an ε = 0 cycle.
    let [v] = integrate_cycle(&shape, |seg, l| {
        if seg == 0 {
            [l.cos().powi(2) * (a * l.sin()).sin()]
        } else {
            [0.0]
        }
    });
    v
}

/// Numerical one-cycle average (1/2π)∫ loads dλ of one wing with constant
/// inputs (Eq. 3.4, split by segment as Eq. 3.5), by Gauss–Legendre
/// quadrature per segment (exact to round-off).
pub fn cycle_average_numeric(
    c: &AeroCoeffs,
    wing: Wing,
    inputs: WingInputs,
    eps: f64,
    carrier_rad_s: f64,
    rule: StrokeRule,
) -> Loads {
    let shape = CycleShape::new(inputs.a1, inputs.a2, eps);
    let omega_w = carrier_rad_s * (1.0 + inputs.u);
    let total = integrate_cycle(&shape, |seg, l| {
        wing_loads_at(c, wing, &shape, seg, l, omega_w, rule)
    });
    total.map(|v| v / TAU)
}

/// The amplitude combinations the closed forms are linear in:
/// S = a1² + a2², Δ = a1² − a2², B− = I5 a1² − I46 a2², B+ = I5 a1² + I46 a2².
#[derive(Debug, Clone, Copy, PartialEq)]
struct AmplitudeTerms {
    sum_sq: f64,
    diff_sq: f64,
    bessel_diff: f64,
    bessel_sum: f64,
}

impl AmplitudeTerms {
    fn new(a1: f64, a2: f64) -> Self {
        Self {
            sum_sq: a1 * a1 + a2 * a2,
            diff_sq: a1 * a1 - a2 * a2,
            bessel_diff: a2_i5(a1) - a2_i5(a2),
            bessel_sum: a2_i5(a1) + a2_i5(a2),
        }
    }
}

/// Cycle-averaged loads per unit W² = (ω0 (1 + u))², linear in the amplitude
/// terms: right wing Eq. 3.24, 3.29, 3.33, 3.37, 3.41, 3.46; left wing 3.25,
/// 3.30, 3.34, 3.38, 3.42, 3.47.
fn loads_per_w2(c: &AeroCoeffs, wing: Wing, t: AmplitudeTerms) -> Loads {
    let root = c.roots_m[wing.index()];
    let (dx, half_w, dz) = (root[0], root[1].abs(), root[2]);
    let w = 2.0 * half_w;
    let side = match wing {
        Wing::Right => 1.0,
        Wing::Left => -1.0,
    };
    let fx = 0.25 * c.k_lift * t.sum_sq;
    let fy = 0.0; // Eq. (3.29)/(3.30): I2 = 0 and I1 + I3 = 0.
    let fz = c.k_drag / TAU * t.bessel_diff;
    let mx =
        side * (0.25 * c.k_drag * c.y_cp_m * t.diff_sq + c.k_drag * w / (4.0 * PI) * t.bessel_diff);
    let my = 0.25 * c.k_lift * dz * t.sum_sq
        - (c.k_drag * dx + (c.k_lift * c.cos_alpha + c.k_drag * c.sin_alpha) * c.x_cp_m) / TAU
            * t.bessel_diff;
    let mz = -side * (c.k_lift * w / 8.0 * t.sum_sq + c.k_lift * c.y_cp_m / TAU * t.bessel_sum);
    [fx, fy, fz, mx, my, mz]
}

/// Closed-form cycle-averaged loads of one wing, Eq. (3.24)–(3.47), exact for
/// ε = 0 (I5 = I46 = π J1(a)/a, I2 = 0, I1 + I3 = 0).
pub fn cycle_average_closed_form(
    c: &AeroCoeffs,
    wing: Wing,
    inputs: WingInputs,
    carrier_rad_s: f64,
) -> Loads {
    let WingInputs { a1, a2, u } = inputs;
    let w2 = (carrier_rad_s * (1.0 + u)).powi(2);
    loads_per_w2(c, wing, AmplitudeTerms::new(a1, a2)).map(|v| v * w2)
}

/// Analytic derivatives of the closed-form averaged loads of one wing with
/// respect to its inputs (u, a1, a2) at any operating point: the general
/// control derivatives of Eq. (4.4)–(4.34) (Δz kept). Returns
/// `[∂/∂u, ∂/∂a1, ∂/∂a2]`, each a load vector.
pub fn closed_form_derivatives(
    c: &AeroCoeffs,
    wing: Wing,
    inputs: WingInputs,
    carrier_rad_s: f64,
) -> [Loads; 3] {
    let WingInputs { a1, a2, u } = inputs;
    let w2 = (carrier_rad_s * (1.0 + u)).powi(2);
    let dw2_du = 2.0 * carrier_rad_s * carrier_rad_s * (1.0 + u);
    let base = loads_per_w2(c, wing, AmplitudeTerms::new(a1, a2));
    // The loads are linear in the amplitude terms, so each derivative is the
    // same linear map applied to the terms' derivatives.
    let d_a1 = AmplitudeTerms {
        sum_sq: 2.0 * a1,
        diff_sq: 2.0 * a1,
        bessel_diff: d_a2_i5(a1),
        bessel_sum: d_a2_i5(a1),
    };
    let d_a2 = AmplitudeTerms {
        sum_sq: 2.0 * a2,
        diff_sq: -2.0 * a2,
        bessel_diff: -d_a2_i5(a2),
        bessel_sum: d_a2_i5(a2),
    };
    [
        base.map(|v| v * dw2_du),
        loads_per_w2(c, wing, d_a1).map(|v| v * w2),
        loads_per_w2(c, wing, d_a2).map(|v| v * w2),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::VehicleParams;

    #[test]
    fn bessel_form_of_i5_matches_quadrature() {
        for &a in &[0.0, 1e-9, 0.2, 0.5, 0.9, 1.0] {
            let shape = CycleShape::new(a, a, 0.0);
            let [v] = integrate_cycle(&shape, |seg, l| {
                if seg == 2 {
                    [l.cos().powi(2) * (a * l.sin()).cos()]
                } else {
                    [0.0]
                }
            });
            assert!((v - i5(a)).abs() < 1e-14, "a = {a}: {v} vs {}", i5(a));
        }
    }

    #[test]
    fn closed_form_equals_numeric_at_eps_zero() {
        // (At the nominal α = 45° sin α = cos α: another angle tells them apart.)
        for alpha_deg in [45.0, 30.0] {
            let p = VehicleParams {
                alpha_deg,
                ..VehicleParams::nominal()
            };
            closed_form_equals_numeric_for(&AeroCoeffs::new(&p));
        }
    }

    fn closed_form_equals_numeric_for(c: &AeroCoeffs) {
        let inputs = WingInputs {
            a1: 0.62,
            a2: 0.41,
            u: 0.07,
        };
        for wing in Wing::BOTH {
            let n = cycle_average_numeric(c, wing, inputs, 0.0, 1500.0, StrokeRule::Physical);
            let f = cycle_average_closed_form(c, wing, inputs, 1500.0);
            let fs = n[..3].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let ms = n[3..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for k in 0..6 {
                let s = if k < 3 { fs } else { ms };
                assert!(
                    (n[k] - f[k]).abs() <= 1e-12 * s,
                    "{wing:?} {k}: {} vs {}",
                    n[k],
                    f[k]
                );
            }
        }
    }
}
