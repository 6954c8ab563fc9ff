//! Trigonometry for the hot loop, reduced where exact identities allow.
//!
//! - [`sin_cos_small`]: sin and cos of |x| ≤ 1.25 by their Taylor series to x¹⁹ /
//!   x²⁰ (truncation < 2e-17 there): the wing position μ is always within ±1 rad.
//! - [`Rotor`]: the phase advances linearly inside an integration interval, so
//!   sin/cos of λ follow from the angle-addition identity, one rotation per node.
//! - [`sin_cos_near`]: sin/cos of θ + δ from those of θ and a short series of δ,
//!   for the RK stages, whose attitude differs from the step's start by ~1e-5 rad.

/// |x| up to which [`sin_cos_small`] is accurate to round-off.
pub const SMALL_ARG_MAX: f64 = 1.25;

const fn sin_coeffs() -> [f64; 9] {
    let mut k = [0.0; 9];
    let mut i = 0;
    while i < 9 {
        let n = 2.0 * (i as f64 + 1.0);
        k[i] = 1.0 / (n * (n + 1.0));
        i += 1;
    }
    k
}

const fn cos_coeffs() -> [f64; 10] {
    let mut k = [0.0; 10];
    let mut i = 0;
    while i < 10 {
        let n = 2.0 * i as f64 + 1.0;
        k[i] = 1.0 / (n * (n + 1.0));
        i += 1;
    }
    k
}

/// 1/((2k+2)(2k+3)), k = 0..8: the nested-Horner factors of sin.
const SIN_K: [f64; 9] = sin_coeffs();
/// 1/((2k+1)(2k+2)), k = 0..9: the nested-Horner factors of cos.
const COS_K: [f64; 10] = cos_coeffs();

/// (sin x, cos x) for |x| ≤ [`SMALL_ARG_MAX`] by Horner-evaluated Taylor series;
/// falls back to the library for larger |x|.
#[inline]
pub fn sin_cos_small(x: f64) -> (f64, f64) {
    if x.abs() > SMALL_ARG_MAX {
        return x.sin_cos();
    }
    let x2 = x * x;
    // sin x = x (1 − x²/(2·3) (1 − x²/(4·5) (1 − …))),
    // cos x = 1 − x²/(1·2) (1 − x²/(3·4) (1 − …)), nested from the inside.
    let mut s = 1.0 - x2 * SIN_K[8];
    let mut c = 1.0 - x2 * COS_K[9];
    for k in (0..8).rev() {
        s = 1.0 - x2 * SIN_K[k] * s;
        c = 1.0 - x2 * COS_K[k + 1] * c;
    }
    (x * s, 1.0 - x2 * COS_K[0] * c)
}

/// sin/cos of an angle that advances by a fixed increment: exact identities
/// sin(a + d) = sin a cos d + cos a sin d, cos(a + d) = cos a cos d − sin a sin d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotor {
    /// Current sine.
    pub sin: f64,
    /// Current cosine.
    pub cos: f64,
    step_sin: f64,
    step_cos: f64,
}

impl Rotor {
    /// Start at angle `a`, advancing by `d` per [`Rotor::advance`].
    #[inline]
    pub fn new(a: f64, d: f64) -> Self {
        let (sin, cos) = a.sin_cos();
        let (step_sin, step_cos) = d.sin_cos();
        Self {
            sin,
            cos,
            step_sin,
            step_cos,
        }
    }

    /// Advance by one increment.
    #[inline]
    pub fn advance(&mut self) {
        let s = self.sin * self.step_cos + self.cos * self.step_sin;
        let c = self.cos * self.step_cos - self.sin * self.step_sin;
        self.sin = s;
        self.cos = c;
    }
}

/// |δ| up to which [`sin_cos_near`] uses its series (beyond, the library).
pub const NEAR_MAX: f64 = 0.01;

/// (sin(a + δ), cos(a + δ)) from (sin a, cos a) and δ, with sin δ, cos δ by
/// series (exact to round-off for |δ| ≤ [`NEAR_MAX`]).
#[inline]
pub fn sin_cos_near(sin_a: f64, cos_a: f64, a: f64, delta: f64) -> (f64, f64) {
    if delta.abs() > NEAR_MAX {
        return (a + delta).sin_cos();
    }
    let d2 = delta * delta;
    let sd = delta * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)));
    let cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0));
    (sin_a * cd + cos_a * sd, cos_a * cd - sin_a * sd)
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
        assert!(worst < 4e-16, "max deviation {worst:e}");
        assert_eq!(sin_cos_small(2.0), 2f64.sin_cos());
    }

    #[test]
    fn rotor_and_near_identities_match_library() {
        let (a, d) = (0.3_f64, 0.013_f64);
        let mut r = Rotor::new(a, d);
        for k in 1..=100 {
            r.advance();
            let x = a + f64::from(k) * d;
            assert!(
                (r.sin - x.sin()).abs() < 1e-14 && (r.cos - x.cos()).abs() < 1e-14,
                "step {k}"
            );
        }
        let (sa, ca) = a.sin_cos();
        for delta in [-0.01, -1e-5, 0.0, 3e-6, 0.0099] {
            let (s, c) = sin_cos_near(sa, ca, a, delta);
            assert!(
                (s - (a + delta).sin()).abs() < 3e-16 && (c - (a + delta).cos()).abs() < 3e-16,
                "{delta}"
            );
        }
    }
}
