//! One number type for the hot loop, so a single implementation of the
//! physics runs on one vehicle (`f64`) or on several vehicles in lockstep
//! ([`Lanes`]: one vehicle per lane, the same IEEE operation per lane).
//!
//! Every [`Lanes`] operation is the scalar operation applied lane by lane, in
//! the same order. Fused multiply–adds appear only where written
//! ([`Real::mul_add`], IEEE-exact: the FMA instruction and the library's
//! software fallback round identically; Rust never contracts `a * b + c`), so a
//! vehicle's result is bit-identical whichever lane, group, thread or compiled
//! version of the lane code it runs in, and identical to the scalar path. The compiler turns the lane loops
//! into SIMD instructions of whatever width the target offers.
//!
//! A closure the compiler leaves out of line is built for the baseline target,
//! without the caller's FMA and vector width, and then calls the library's
//! fused multiply–add: classic RK4 ran at half speed once for a `let` closure
//! in its stage loop, and 16-lane groups 2.6× slower. So the hot loop calls
//! functions marked `#[inline(always)]`, and its few closures are short
//! arguments of such functions.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

use crate::trig;

/// The arithmetic the integrator's inner loop needs.
pub trait Real:
    Copy
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + AddAssign
    + SubAssign
{
    /// Every lane equal to `v`.
    fn splat(v: f64) -> Self;
    /// Square root, lane by lane.
    fn sqrt(self) -> Self;
    /// `self · a + b` with one rounding (IEEE fused multiply–add), lane by lane.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// [`trig::sin_cos_small`] lane by lane.
    fn sin_cos_small(self) -> (Self, Self);
    /// [`trig::sin_cos_near`] lane by lane.
    fn sin_cos_near(sin_a: Self, cos_a: Self, a: Self, delta: Self) -> (Self, Self);
    /// (sin, cos) of the attitude of `x` from those (`sc0`) of the nearby `x0`:
    /// [`Real::sin_cos_near`] of each Euler angle. One vehicle (`f64`) runs the
    /// three side by side in SIMD lanes, bit for bit the one-angle function;
    /// lanes of vehicles are side by side already.
    #[inline(always)]
    fn near_attitude(
        sc0: &[(Self, Self); 3],
        x0: &[Self; 12],
        x: &[Self; 12],
    ) -> [(Self, Self); 3] {
        let mut out = *sc0;
        for (k, o) in out.iter_mut().enumerate() {
            *o = Self::sin_cos_near(sc0[k].0, sc0[k].1, x0[3 + k], x[3 + k] - x0[3 + k]);
        }
        out
    }
}

impl Real for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    #[inline(always)]
    fn sin_cos_small(self) -> (Self, Self) {
        trig::sin_cos_small(self)
    }
    #[inline(always)]
    fn sin_cos_near(sin_a: Self, cos_a: Self, a: Self, delta: Self) -> (Self, Self) {
        trig::sin_cos_near(sin_a, cos_a, a, delta)
    }
    #[inline(always)]
    fn near_attitude(sc0: &[(f64, f64); 3], x0: &[f64; 12], x: &[f64; 12]) -> [(f64, f64); 3] {
        // Lane 3 repeats angle 2 (its result is dropped).
        let (s, c) = Lanes::sin_cos_near(
            Lanes([sc0[0].0, sc0[1].0, sc0[2].0, sc0[2].0]),
            Lanes([sc0[0].1, sc0[1].1, sc0[2].1, sc0[2].1]),
            Lanes([x0[3], x0[4], x0[5], x0[5]]),
            Lanes([x[3] - x0[3], x[4] - x0[4], x[5] - x0[5], x[5] - x0[5]]),
        );
        [(s.0[0], c.0[0]), (s.0[1], c.0[1]), (s.0[2], c.0[2])]
    }
}

/// `[f(0), …, f(N − 1)]`, always inlined: `std::array::from_fn` is not, and
/// over arrays of [`Lanes`] the call and its copies cost more than the work.
#[inline(always)]
pub fn build<T: Copy + Default, const N: usize>(f: impl Fn(usize) -> T) -> [T; N] {
    // (Starting from `[f(0); N]` made the compiler copy f(0) into every slot with a
    // library memcpy before overwriting them; default slots are dead stores it drops.)
    let mut out = [T::default(); N];
    for (i, v) in out.iter_mut().enumerate() {
        *v = f(i);
    }
    out
}

/// Capacity of [`sin_cos_small_each`]: up to this many angles per call.
pub const SMALL_EACH_MAX: usize = 16;

/// [`trig::sin_cos_small`] of `x[..n]` (n ≤ [`SMALL_EACH_MAX`]) in SIMD lanes:
/// each value equals the scalar function's bit for bit.
#[inline(always)]
pub fn sin_cos_small_each(x: &[f64; SMALL_EACH_MAX], n: usize) -> [(f64, f64); SMALL_EACH_MAX] {
    let mut out = [(0.0, 1.0); SMALL_EACH_MAX];
    // As few series as the count allows, each as wide as it needs: the series
    // is one chain of dependent multiply–adds, so its latency, not its width,
    // is the cost (two 4-wide chains in a loop cost twice one 8-wide).
    if n <= 4 {
        series_into::<4>(x, &mut out);
    } else if n <= 8 {
        series_into::<8>(x, &mut out);
    } else {
        series_into::<SMALL_EACH_MAX>(x, &mut out);
    }
    out
}

/// [`trig::sin_cos_small`] of `x[..L]` into `out[..L]`, in one L-wide series.
#[inline(always)]
fn series_into<const L: usize>(x: &[f64], out: &mut [(f64, f64)]) {
    let mut lanes = [0.0; L];
    lanes.copy_from_slice(&x[..L]);
    let (s, c) = Lanes(lanes).sin_cos_small();
    for (o, (s, c)) in out.iter_mut().zip(s.0.into_iter().zip(c.0)) {
        *o = (s, c);
    }
}

/// `L` vehicles' values of one quantity, side by side.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub struct Lanes<const L: usize>(pub [f64; L]);

impl<const L: usize> Default for Lanes<L> {
    fn default() -> Self {
        Self([0.0; L])
    }
}

impl<const L: usize> Lanes<L> {
    /// Lane i holds `field(&items[i])` (gathering one quantity of L structs).
    #[inline]
    pub fn gather<S>(items: &[S; L], field: impl Fn(&S) -> f64) -> Self {
        Self(std::array::from_fn(|i| field(&items[i])))
    }

    /// Whether `pred` holds in any lane (branch-free, so it vectorises).
    #[inline(always)]
    pub fn any(self, pred: impl Fn(f64) -> bool) -> bool {
        self.0.iter().fold(false, |acc, &v| acc | pred(v))
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut out = self.0;
        for v in &mut out {
            *v = f(*v);
        }
        Self(out)
    }
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut out = self.0;
        for (v, w) in out.iter_mut().zip(o.0) {
            *v = f(*v, w);
        }
        Self(out)
    }
}

macro_rules! lane_op {
    ($tr:ident, $m:ident, $op:tt, $tra:ident, $ma:ident) => {
        impl<const L: usize> $tr for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $m(self, o: Self) -> Self {
                self.zip(o, |a, b| a $op b)
            }
        }
        impl<const L: usize> $tr<f64> for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $m(self, o: f64) -> Self {
                self.map(|a| a $op o)
            }
        }
        impl<const L: usize> $tra for Lanes<L> {
            #[inline(always)]
            fn $ma(&mut self, o: Self) {
                *self = self.zip(o, |a, b| a $op b);
            }
        }
    };
}
lane_op!(Add, add, +, AddAssign, add_assign);
lane_op!(Sub, sub, -, SubAssign, sub_assign);

impl<const L: usize> Mul for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.zip(o, |a, b| a * b)
    }
}
impl<const L: usize> Mul<f64> for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: f64) -> Self {
        self.map(|a| a * o)
    }
}
impl<const L: usize> Div for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        self.zip(o, |a, b| a / b)
    }
}
impl<const L: usize> Div<f64> for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: f64) -> Self {
        self.map(|a| a / o)
    }
}
impl<const L: usize> Neg for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl<const L: usize> Real for Lanes<L> {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Self([v; L])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        let mut out = self.0;
        for ((v, x), y) in out.iter_mut().zip(a.0).zip(b.0) {
            *v = v.mul_add(x, y);
        }
        Self(out)
    }
    /// The series for every lane (branch-free, vectorised); the rare lane
    /// outside its range is redone by the scalar function, which takes the same
    /// branch, so each lane equals [`trig::sin_cos_small`] exactly.
    #[inline(always)]
    fn sin_cos_small(self) -> (Self, Self) {
        let x2 = self * self;
        let mut p = Self::splat(trig::SIN_TAYLOR[9]);
        for k in (0..9).rev() {
            p = p.mul_add(x2, Self::splat(trig::SIN_TAYLOR[k]));
        }
        let mut c = Self::splat(trig::COS_TAYLOR[10]);
        for k in (0..10).rev() {
            c = c.mul_add(x2, Self::splat(trig::COS_TAYLOR[k]));
        }
        let mut s = self * p;
        if self.any(|x| x.abs() > trig::SMALL_ARG_MAX) {
            for i in 0..L {
                if self.0[i].abs() > trig::SMALL_ARG_MAX {
                    (s.0[i], c.0[i]) = trig::sin_cos_small(self.0[i]);
                }
            }
        }
        (s, c)
    }
    /// As [`Real::sin_cos_small`]: series everywhere, scalar redo out of range.
    #[inline(always)]
    fn sin_cos_near(sin_a: Self, cos_a: Self, a: Self, delta: Self) -> (Self, Self) {
        let (sd, cd) = trig::near_series(delta);
        let mut s = sin_a.mul_add(cd, cos_a * sd);
        let mut c = cos_a.mul_add(cd, -(sin_a * sd));
        if delta.any(|d| d.abs() > trig::NEAR_MAX) {
            for i in 0..L {
                if delta.0[i].abs() > trig::NEAR_MAX {
                    (s.0[i], c.0[i]) =
                        trig::sin_cos_near(sin_a.0[i], cos_a.0[i], a.0[i], delta.0[i]);
                }
            }
        }
        (s, c)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::needless_range_loop)]
    use super::*;

    /// One vehicle's attitude update (three angles in lanes) equals the
    /// one-angle function bit for bit, on both sides of the series' range.
    #[test]
    fn one_vehicle_near_attitude_equals_one_angle_function() {
        let x0: [f64; 12] = std::array::from_fn(|i| 0.1 * i as f64 - 0.45);
        let sc0: [(f64, f64); 3] = std::array::from_fn(|k| x0[3 + k].sin_cos());
        for (d, e, f) in [(1e-6, -2e-5, 3e-7), (0.019, -0.021, 0.0), (0.5, 0.0, -1e-9)] {
            let mut x = x0;
            x[3] += d;
            x[4] += e;
            x[5] += f;
            let got = f64::near_attitude(&sc0, &x0, &x);
            for k in 0..3 {
                let want = trig::sin_cos_near(sc0[k].0, sc0[k].1, x0[3 + k], x[3 + k] - x0[3 + k]);
                assert_eq!(
                    (got[k].0.to_bits(), got[k].1.to_bits()),
                    (want.0.to_bits(), want.1.to_bits()),
                    "angle {k}, deltas {d} {e} {f}"
                );
            }
        }
    }

    #[test]
    fn lanes_equal_scalar_bit_for_bit() {
        let xs = [0.3, -1.1, 1.3, -2.0, 0.0, 1e-9, 0.999, -0.5];
        let v = Lanes(xs);
        let (s, c) = v.sin_cos_small();
        for i in 0..8 {
            assert_eq!((s.0[i], c.0[i]), trig::sin_cos_small(xs[i]), "lane {i}");
        }
        let d = Lanes([1e-5, -0.03, 0.019, 0.5, 0.0, -1e-3, 0.02, 0.0201]);
        let (s, c) = Lanes::sin_cos_near(v.map(f64::sin), v.map(f64::cos), v, d);
        for i in 0..8 {
            let want = trig::sin_cos_near(xs[i].sin(), xs[i].cos(), xs[i], d.0[i]);
            assert_eq!((s.0[i], c.0[i]), want, "lane {i}");
        }
        let mut many = [0.0; SMALL_EACH_MAX];
        many[..8].copy_from_slice(&xs);
        many[8..].copy_from_slice(&d.0);
        for n in [1, 5, 8, SMALL_EACH_MAX] {
            let got = sin_cos_small_each(&many, n);
            for i in 0..n {
                assert_eq!(got[i], trig::sin_cos_small(many[i]), "{i} of {n}");
            }
        }
        let a = Lanes(xs) * 3.0 - Lanes(xs) / Lanes::splat(7.0) + 1.5;
        for i in 0..8 {
            assert_eq!(a.0[i], xs[i] * 3.0 - xs[i] / 7.0 + 1.5);
        }
    }
}
