//! The impulse-split RK4 step: RK4 on the flight state minus the load impulse.
//!
//! The blade-element loads depend on the wing phase only, not on the flight
//! state (Eq. 2.1–2.10), and enter the flight equations (5.1) additively as
//! body accelerations a(t) = [F/m, J⁻¹M]. Over one step [0, h] write
//!
//! x(τ) = y(τ) + S(τ),  S = [R₀ᵀ W_v, E₀ W_ω, Z_v, Z_ω],
//!
//! with Z(τ) = ∫₀^τ a, W(τ) = ∫₀^τ Z (the first and second impulse of the
//! loads) and R₀ᵀ, E₀ the kinematic maps frozen at the step start. Then
//!
//! ẏ = N(y + S(τ)) − [R₀ᵀ Z_v, E₀ Z_ω, 0, 0],
//!
//! where N is the load-free right-hand side: the fast forcing has cancelled
//! exactly and what is left varies only through products of small oscillations
//! (ω × v, the attitude wobble in R and E). RK4 on y therefore reaches the
//! accuracy of classic RK4 with several times fewer steps; Z and W come from
//! one 3-point Gauss–Legendre rule per step (Z(h) exact for loads that are
//! polynomials of degree ≤ 5 in τ, W(h) of degree ≤ 4), which is where the load evaluations go.

use crate::dynamics::{KinematicMaps, RigidBody, state_derivative_with};
use crate::real::{Real, build};

/// A K-point Gauss–Legendre rule on one step [0, 1] with the extra weights the
/// split step needs: the end impulses use the Gauss weights (Z(h) exact for
/// loads of degree 2K − 1 in τ, W(h) for 2K − 2, V(h) for 2K − 3); the mid-step
/// impulses integrate the degree-(K − 1) interpolant of the node values (they
/// only enter the slow stages k2, k3, so their error is damped by h·∂N/∂x).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRule<const K: usize> {
    /// Nodes cᵢ on [0, 1].
    pub nodes: [f64; K],
    /// Gauss weights wᵢ (Σ = 1).
    pub weights: [f64; K],
    /// ∫₀^½ Lᵢ (Lagrange basis of the nodes).
    pub z_half: [f64; K],
    /// ∫₀^½ (½ − s) Lᵢ(s) ds.
    pub w_half: [f64; K],
}

/// The 3-point rule (nodes ½ ∓ √15/10, ½; weights 5/18, 8/18, 5/18).
pub const RULE3: StepRule<3> = StepRule {
    nodes: [0.112_701_665_379_258_3, 0.5, 0.887_298_334_620_741_7],
    weights: [5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0],
    z_half: [
        0.300_263_194_980_864_5,
        0.222_222_222_222_222_2,
        -0.022_485_417_203_086_847,
    ],
    w_half: [
        0.105_874_768_697_325_2,
        0.020_833_333_333_333_33,
        -0.001_708_102_030_658_582_8,
    ],
};

/// Impulses of the loads over one step: Z, W at the half step and at the end,
/// and V = ∫₀^h W (for the exact state integral).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impulses<T = f64> {
    /// Z(h/2).
    pub z_half: [T; 6],
    /// W(h/2).
    pub w_half: [T; 6],
    /// Z(h).
    pub z_end: [T; 6],
    /// W(h).
    pub w_end: [T; 6],
    /// V(h) = ∫₀^h W.
    pub v_end: [T; 6],
}

impl<T: Real> Default for Impulses<T> {
    fn default() -> Self {
        let z = [T::splat(0.0); 6];
        Self {
            z_half: z,
            w_half: z,
            z_end: z,
            w_end: z,
            v_end: z,
        }
    }
}

impl<T: Real> Impulses<T> {
    /// From the body accelerations `acc` at the rule's nodes of a step of length `h`.
    #[inline(always)]
    pub fn from_nodes<const K: usize>(rule: &StepRule<K>, h: T, acc: &[[T; 6]; K]) -> Self {
        let h2 = h * h;
        let mut out = Self::default();
        for (i, a) in acc.iter().enumerate() {
            let w = rule.weights[i];
            let r = 1.0 - rule.nodes[i];
            let (zh, wh) = (h * rule.z_half[i], h2 * rule.w_half[i]);
            let (ze, we, ve) = (h * w, h2 * w * r, h2 * 0.5 * h * w * r * r);
            for (k, &ak) in a.iter().enumerate() {
                out.z_half[k] = zh.mul_add(ak, out.z_half[k]);
                out.w_half[k] = wh.mul_add(ak, out.w_half[k]);
                out.z_end[k] = ze.mul_add(ak, out.z_end[k]);
                out.w_end[k] = we.mul_add(ak, out.w_end[k]);
                out.v_end[k] = ve.mul_add(ak, out.v_end[k]);
            }
        }
        out
    }
}

/// S(τ) = [R₀ᵀ W_v, E₀ W_ω, Z_v, Z_ω] from Z(τ), W(τ) and the frozen maps.
#[inline(always)]
pub fn impulse_state<T: Real>(maps: &KinematicMaps<T>, z: &[T; 6], w: &[T; 6]) -> [T; 12] {
    let k = maps.apply(w);
    [
        k[0], k[1], k[2], k[3], k[4], k[5], z[0], z[1], z[2], z[3], z[4], z[5],
    ]
}

/// ẏ = N(x) − [R₀ᵀ Z_v, E₀ Z_ω, 0, 0] at the full state `x`.
#[inline(always)]
fn split_rhs<T: Real>(
    body: &RigidBody<T>,
    x: &[T; 12],
    sc: &[(T, T); 3],
    maps: &KinematicMaps<T>,
    z: &[T; 6],
) -> [T; 12] {
    let mut d = state_derivative_with(body, x, &[T::splat(0.0); 6], sc);
    let k = maps.apply(z);
    for j in 0..6 {
        d[j] -= k[j];
    }
    d
}

/// The result of one impulse-split step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplitStep<T = f64> {
    /// State at the step end.
    pub x_end: [T; 12],
    /// ∫₀^h x dτ (exact for the method's solution).
    pub integral: [T; 12],
    /// ẏ at the step start (for dense output).
    pub y_rate_start: [T; 12],
    /// The kinematic maps frozen at the step start.
    pub maps: KinematicMaps<T>,
}

/// One RK4 step of length `h` on y = x − S from `x0` (whose attitude trig is `sc0`).
#[inline(always)]
pub fn split_rk4_step<T: Real>(
    body: &RigidBody<T>,
    x0: &[T; 12],
    sc0: &[(T, T); 3],
    h: T,
    imp: &Impulses<T>,
) -> SplitStep<T> {
    let maps = KinematicMaps::new(sc0);
    let s_half = impulse_state(&maps, &imp.z_half, &imp.w_half);
    let s_end = impulse_state(&maps, &imp.z_end, &imp.w_end);
    let half_h = h * 0.5;
    let k1 = state_derivative_with(body, x0, &[T::splat(0.0); 6], sc0);
    let y2: [T; 12] = build(|j| half_h.mul_add(k1[j], x0[j]));
    let x2: [T; 12] = build(|j| y2[j] + s_half[j]);
    let k2 = split_rhs(body, &x2, &near_attitude(sc0, x0, &x2), &maps, &imp.z_half);
    let y3: [T; 12] = build(|j| half_h.mul_add(k2[j], x0[j]));
    let x3: [T; 12] = build(|j| y3[j] + s_half[j]);
    let k3 = split_rhs(body, &x3, &near_attitude(sc0, x0, &x3), &maps, &imp.z_half);
    let y4: [T; 12] = build(|j| h.mul_add(k3[j], x0[j]));
    let x4: [T; 12] = build(|j| y4[j] + s_end[j]);
    let k4 = split_rhs(body, &x4, &near_attitude(sc0, x0, &x4), &maps, &imp.z_end);
    let s_int = impulse_state(&maps, &imp.w_end, &imp.v_end);
    let sixth_h = h / 6.0;
    // (Two builds, same additions: as one, its closure was not inlined into the
    // lane code and ran one component per call.)
    let k_sum: [T; 12] = build(|j| (k2[j] + k3[j]).mul_add(T::splat(2.0), k1[j] + k4[j]));
    let x_end = build(|j| sixth_h.mul_add(k_sum[j], x0[j]) + s_end[j]);
    let integral = build(|j| {
        sixth_h.mul_add(
            (y2[j] + y3[j]).mul_add(T::splat(2.0), x0[j] + y4[j]),
            s_int[j],
        )
    });
    SplitStep {
        x_end,
        integral,
        y_rate_start: k1,
        maps,
    }
}

/// (sin, cos) of the attitude of `x` from those of the nearby `x0` (angle addition).
#[inline(always)]
pub fn near_attitude<T: Real>(sc0: &[(T, T); 3], x0: &[T; 12], x: &[T; 12]) -> [(T, T); 3] {
    T::near_attitude(sc0, x0, x)
}

/// ẏ at the step end (for dense output): N(x_end) − P(h).
#[inline]
pub fn split_rate_end<T: Real>(
    body: &RigidBody<T>,
    x_end: &[T; 12],
    sc_end: &[(T, T); 3],
    maps: &KinematicMaps<T>,
    imp: &Impulses<T>,
) -> [T; 12] {
    split_rhs(body, x_end, sc_end, maps, &imp.z_end)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule's weights against exact integrals of monomials a(s) = sᵖ on a
    /// step of length h = 1: Z(1) = 1/(p+1), W(1) = 1/((p+1)(p+2)),
    /// V(1) = 1/((p+1)(p+2)(p+3)), Z(½) = ½^{p+1}/(p+1), W(½) = ½^{p+2}/((p+1)(p+2)).
    #[test]
    fn rule_is_exact_to_its_stated_degrees() {
        for p in 0..=5i32 {
            let mut acc = [[0.0; 6]; 3];
            for (i, a) in acc.iter_mut().enumerate() {
                a[0] = RULE3.nodes[i].powi(p);
            }
            let imp = Impulses::from_nodes(&RULE3, 1.0, &acc);
            let q = f64::from(p);
            let checks = [
                (imp.z_end[0], 1.0 / (q + 1.0), 5),
                (imp.w_end[0], 1.0 / ((q + 1.0) * (q + 2.0)), 4),
                (imp.v_end[0], 1.0 / ((q + 1.0) * (q + 2.0) * (q + 3.0)), 3),
                (imp.z_half[0], 0.5f64.powi(p + 1) / (q + 1.0), 2),
                // (symmetric nodes make W(½) exact one degree beyond the interpolant)
                (
                    imp.w_half[0],
                    0.5f64.powi(p + 2) / ((q + 1.0) * (q + 2.0)),
                    3,
                ),
            ];
            for (k, (got, want, degree)) in checks.into_iter().enumerate() {
                if p <= degree {
                    assert!(
                        (got - want).abs() < 1e-15,
                        "p={p} quantity {k}: {got} vs {want}"
                    );
                } else {
                    assert!(
                        (got - want).abs() > 1e-6,
                        "p={p} quantity {k} unexpectedly exact"
                    );
                }
            }
        }
    }

    /// With no loads the split step is classic RK4 on the load-free equations.
    #[test]
    fn zero_loads_reduce_to_classic_rk4() {
        use crate::dynamics::{State, attitude_sin_cos};
        use crate::params::VehicleParams;
        let body = RigidBody::new(&VehicleParams::nominal());
        let x0: State = [
            0.1, -0.2, 0.3, 0.05, -0.1, 0.2, 0.3, -0.1, 0.2, 1.0, -2.0, 0.5,
        ];
        let sc0 = attitude_sin_cos(&x0);
        let h = 1e-4;
        let got = split_rk4_step(&body, &x0, &sc0, h, &Impulses::default()).x_end;
        let f = |x: &State| crate::dynamics::state_derivative(&body, x, &[0.0; 6]);
        let k1 = f(&x0);
        let k2 = f(&std::array::from_fn(|j| x0[j] + 0.5 * h * k1[j]));
        let k3 = f(&std::array::from_fn(|j| x0[j] + 0.5 * h * k2[j]));
        let k4 = f(&std::array::from_fn(|j| x0[j] + h * k3[j]));
        for j in 0..12 {
            let want = x0[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            assert!(
                (got[j] - want).abs() <= 1e-15 * (1.0 + want.abs()),
                "component {j}"
            );
        }
    }
}
