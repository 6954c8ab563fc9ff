//! Trigonometry for the hot loop, reduced where exact identities allow.
//!
//! - [`sin_cos_small`]: sin and cos of |x| ≤ 1.25 by their Taylor polynomials (to
//!   x¹⁹ and x²⁰): the wing position μ is always within ±1 rad.
//! - [`rotate`]: the phase advances linearly inside an integration interval, so
//!   sin/cos of λ follow from the angle-addition identity, one rotation per node.
//! - [`sin_cos_near`]: sin/cos of θ + δ from those of θ and a short series of δ,
//!   for the RK stages, whose attitude differs from the step's start by ~1e-5 rad.

use crate::real::Real;

/// |x| up to which [`sin_cos_small`] is accurate to round-off.
pub const SMALL_ARG_MAX: f64 = 1.25;

/// Taylor coefficients (−1)ᵏ/(2k+1)!, k = 0..9, of sin x = Σ cₖ x²ᵏ⁺¹.
pub(crate) const SIN_TAYLOR: [f64; 10] = {
    let mut c = [0.0; 10];
    let mut fact = 1.0;
    let mut k = 0;
    while k < 10 {
        let n = 2.0 * k as f64 + 1.0;
        if k > 0 {
            fact *= -(n - 1.0) * n;
        }
        c[k] = 1.0 / fact;
        k += 1;
    }
    c
};

/// Taylor coefficients (−1)ᵏ/(2k)!, k = 0..10, of cos x = Σ cₖ x²ᵏ.
pub(crate) const COS_TAYLOR: [f64; 11] = {
    let mut c = [0.0; 11];
    let mut fact = 1.0;
    let mut k = 0;
    while k < 11 {
        let n = 2.0 * k as f64;
        if k > 0 {
            fact *= -(n - 1.0) * n;
        }
        c[k] = 1.0 / fact;
        k += 1;
    }
    c
};

/// (sin x, cos x) for |x| ≤ [`SMALL_ARG_MAX`]: their Taylor polynomials to x¹⁹
/// and x²⁰ (truncation < 2e-18 there), by Horner's rule in x² with fused
/// multiply–adds. (Both polynomials: a vector square root costs more than the
/// eleven fused multiply–adds of the cosine.) Falls back to the library for
/// larger |x|.
#[inline(always)]
pub fn sin_cos_small(x: f64) -> (f64, f64) {
    if x.abs() > SMALL_ARG_MAX {
        return x.sin_cos();
    }
    let x2 = x * x;
    let mut p = SIN_TAYLOR[9];
    for k in (0..9).rev() {
        p = p.mul_add(x2, SIN_TAYLOR[k]);
    }
    let mut q = COS_TAYLOR[10];
    for k in (0..10).rev() {
        q = q.mul_add(x2, COS_TAYLOR[k]);
    }
    (x * p, q)
}

/// (sin, cos)(a + d) from (sin, cos) a and (sin, cos) d by the exact identities
/// sin(a + d) = sin a cos d + cos a sin d, cos(a + d) = cos a cos d − sin a sin d
/// (fused multiply–adds): the phase advances linearly inside an integration
/// interval, so a node's sin/cos follows from the last one by one rotation.
#[inline(always)]
pub fn rotate<T: Real>((sin_a, cos_a): (T, T), (sin_d, cos_d): (T, T)) -> (T, T) {
    (
        sin_a.mul_add(cos_d, cos_a * sin_d),
        cos_a.mul_add(cos_d, -(sin_a * sin_d)),
    )
}

/// |δ| up to which [`sin_cos_near`] uses its series (beyond, the library).
pub const NEAR_MAX: f64 = 0.02;

/// (sin(a + δ), cos(a + δ)) from (sin a, cos a) and δ, with sin δ and cos δ by
/// their Taylor polynomials to δ⁷ and δ⁶ (truncation < 1e-18 for |δ| ≤ [`NEAR_MAX`]).
#[inline(always)]
pub fn sin_cos_near(sin_a: f64, cos_a: f64, a: f64, delta: f64) -> (f64, f64) {
    if delta.abs() > NEAR_MAX {
        return (a + delta).sin_cos();
    }
    let (sd, cd) = near_series(delta);
    (
        sin_a.mul_add(cd, cos_a * sd),
        cos_a.mul_add(cd, -(sin_a * sd)),
    )
}

/// (sin δ, cos δ) by their Taylor polynomials to δ⁷ and δ⁶ (for |δ| ≤ [`NEAR_MAX`]).
#[inline(always)]
pub(crate) fn near_series<T: Real>(delta: T) -> (T, T) {
    const S3: f64 = 1.0 / 6.0;
    const S5: f64 = 1.0 / 120.0;
    const S7: f64 = 1.0 / 5040.0;
    const C4: f64 = 1.0 / 24.0;
    const C6: f64 = 1.0 / 720.0;
    let d2 = delta * delta;
    let sp = d2.mul_add(T::splat(-S7), T::splat(S5));
    let sp = d2.mul_add(-sp, T::splat(S3));
    let sd = (delta * d2).mul_add(-sp, delta);
    let cp = d2.mul_add(T::splat(-C6), T::splat(C4));
    let cp = d2.mul_add(-cp, T::splat(0.5));
    let cd = d2.mul_add(-cp, T::splat(1.0));
    (sd, cd)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_argument_series_matches_library() {
        let mut worst = 0.0f64;
        for i in -2000..=2000 {
            let x = f64::from(i) * 1.25 / 2000.0;
            let (s, c) = sin_cos_small(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        // Two units in the last place of 1 (cos = √(1 − sin²) near 1).
        assert!(worst <= 2.0 * f64::EPSILON, "max deviation {worst:e}");
        assert_eq!(sin_cos_small(2.0), 2f64.sin_cos());
    }

    #[test]
    fn rotation_and_near_identities_match_library() {
        let (a, d) = (0.3_f64, 0.013_f64);
        let (mut r, step) = (a.sin_cos(), d.sin_cos());
        for k in 1..=100 {
            r = rotate(r, step);
            let x = a + f64::from(k) * d;
            assert!(
                (r.0 - x.sin()).abs() < 1e-14 && (r.1 - x.cos()).abs() < 1e-14,
                "step {k}"
            );
        }
        let (sa, ca) = a.sin_cos();
        for delta in [-0.02, -0.01, -1e-3, -1e-5, 0.0, 3e-6, 0.00099, 0.0199] {
            let (s, c) = sin_cos_near(sa, ca, a, delta);
            assert!(
                (s - (a + delta).sin()).abs() < 3e-16 && (c - (a + delta).cos()).abs() < 3e-16,
                "{delta}"
            );
        }
    }
}
