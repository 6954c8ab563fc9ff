//! 6-DOF rigid-body flight equations (Sec. 5.1, Eq. 5.1–5.3).
//!
//! State `[x y z φ θ ψ u v w p q r]`: inertial position (m), Euler angles (rad),
//! body velocity (m/s), body rates (rad/s). Body x points up (along the fuselage),
//! y toward the right wing, z ventral; inertial x is up and gravity is −g along it.

use crate::aero::Loads;
use crate::params::VehicleParams;
use crate::real::{Lanes, Real};

/// The 12-component flight state.
pub type State = [f64; 12];

/// Names of the state components, in order.
pub const STATE_NAMES: [&str; 12] = [
    "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
];

/// Mass properties the flight equations need (`T` = [`Lanes`] holds several
/// vehicles' for the lockstep integrator).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody<T = f64> {
    /// Mass m (kg).
    pub mass_kg: T,
    /// Gravity g (m/s²).
    pub gravity_m_s2: T,
    /// Diagonal inertia [J_xx, J_yy, J_zz] (kg·m²).
    pub inertia_kg_m2: [T; 3],
    /// 1/m and 1/J (divisions hoisted out of the hot loop).
    inv_mass: T,
    inv_inertia: [T; 3],
}

impl<const L: usize> RigidBody<Lanes<L>> {
    /// Lane i holds `body(i)`.
    pub fn from_lanes(body: impl Fn(usize) -> RigidBody) -> Self {
        let b: [RigidBody; L] = std::array::from_fn(body);
        Self {
            mass_kg: Lanes::gather(&b, |b| b.mass_kg),
            gravity_m_s2: Lanes::gather(&b, |b| b.gravity_m_s2),
            inertia_kg_m2: std::array::from_fn(|k| Lanes::gather(&b, |b| b.inertia_kg_m2[k])),
            inv_mass: Lanes::gather(&b, |b| b.inv_mass),
            inv_inertia: std::array::from_fn(|k| Lanes::gather(&b, |b| b.inv_inertia[k])),
        }
    }
}

impl RigidBody {
    /// Mass properties of `p`.
    pub fn new(p: &VehicleParams) -> Self {
        let j = p.inertia_diag();
        Self {
            mass_kg: p.mass_kg,
            gravity_m_s2: p.gravity_m_s2,
            inertia_kg_m2: j,
            inv_mass: 1.0 / p.mass_kg,
            inv_inertia: j.map(|v| 1.0 / v),
        }
    }
}

impl<T: Real> RigidBody<T> {
    /// Body accelerations [F/m, J⁻¹M] produced by `loads` (Eq. 5.1).
    #[inline(always)]
    pub fn accelerations(&self, loads: &[T; 6]) -> [T; 6] {
        let [ix, iy, iz] = self.inv_inertia;
        [
            loads[0] * self.inv_mass,
            loads[1] * self.inv_mass,
            loads[2] * self.inv_mass,
            loads[3] * ix,
            loads[4] * iy,
            loads[5] * iz,
        ]
    }
}

/// Rotation R_I^B from inertial to body axes, Eq. (5.2). Row-major.
pub fn body_from_inertial(phi: f64, theta: f64, psi: f64) -> [[f64; 3]; 3] {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    [
        [cp * ct, sp * cf + cp * st * sf, sp * sf - cp * st * cf],
        [-sp * ct, cp * cf - sp * st * sf, cp * sf + sp * st * cf],
        [st, -ct * sf, ct * cf],
    ]
}

/// Euler-rate matrix E(Φ) with Φ̇ = E ω, Eq. (5.3). Row-major. Singular at cos θ = 0.
pub fn euler_rate_matrix(theta: f64, psi: f64) -> [[f64; 3]; 3] {
    let (sp, cp) = psi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let tt = st / ct;
    [
        [cp / ct, -sp / ct, 0.0],
        [sp, cp, 0.0],
        [-tt * cp, tt * sp, 1.0],
    ]
}

/// The kinematic maps of Eq. (5.1)/(5.3) at one attitude, as matrices: inertial
/// velocity ṗ = Rᵀ v and Euler rates Φ̇ = E ω. Both are linear, so they also map
/// integrals of v and ω.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicMaps<T = f64> {
    /// Rᵀ (row-major): inertial from body.
    pub rt: [[T; 3]; 3],
    /// E(θ, ψ) (row-major).
    pub e: [[T; 3]; 3],
}

impl<T: Real> KinematicMaps<T> {
    /// The maps at the attitude whose (sin, cos) of φ, θ, ψ are `sc`: the
    /// rotation Rᵀ of Eq. (5.2) and the Euler-rate map E of Eq. (5.3).
    #[inline(always)]
    pub fn new(sc: &[(T, T); 3]) -> Self {
        let [(sf, cf), (st, ct), (sp, cp)] = *sc;
        let inv_ct = T::splat(1.0) / ct;
        let (zero, one) = (T::splat(0.0), T::splat(1.0));
        Self {
            rt: [
                [cp * ct, -sp * ct, st],
                [sp * cf + cp * st * sf, cp * cf - sp * st * sf, -ct * sf],
                [sp * sf - cp * st * cf, cp * sf + sp * st * cf, ct * cf],
            ],
            e: [
                [cp * inv_ct, -sp * inv_ct, zero],
                [sp, cp, zero],
                [-cp * st * inv_ct, sp * st * inv_ct, one],
            ],
        }
    }

    /// [Rᵀ a[0..3], E a[3..6]] of a stacked body (velocity, rate) 6-vector.
    #[inline(always)]
    pub fn apply(&self, a: &[T; 6]) -> [T; 6] {
        // (A function, not a closure: the compiler may leave a closure out of
        // line, and then builds it without the caller's FMA and vector width.)
        #[inline(always)]
        fn m<T: Real>(m: &[[T; 3]; 3], a: &[T; 6], o: usize, i: usize) -> T {
            m[i][0] * a[o] + m[i][1] * a[o + 1] + m[i][2] * a[o + 2]
        }
        // E's third column is [0, 0, 1] (Eq. 5.3): its products are left out
        // (adding 0·a or 1·a changes no bit but the sign of a zero).
        let e = &self.e;
        [
            m(&self.rt, a, 0, 0),
            m(&self.rt, a, 0, 1),
            m(&self.rt, a, 0, 2),
            e[0][0] * a[3] + e[0][1] * a[4],
            e[1][0] * a[3] + e[1][1] * a[4],
            e[2][0] * a[3] + e[2][1] * a[4] + a[5],
        ]
    }
}

/// Time derivative of the state under body loads `loads`, Eq. (5.1)/(5.3):
/// ṗ = R^T v, Φ̇ = E ω, v̇ = −ω × v + F/m + R [−g 0 0]ᵀ, ω̇ = J⁻¹ (M − ω × Jω).
#[inline]
pub fn state_derivative(body: &RigidBody, x: &State, loads: &Loads) -> State {
    state_derivative_with(body, x, loads, &attitude_sin_cos(x))
}

/// (sin, cos) of φ, θ, ψ of a state.
#[inline]
pub fn attitude_sin_cos(x: &State) -> [(f64, f64); 3] {
    [x[3].sin_cos(), x[4].sin_cos(), x[5].sin_cos()]
}

/// Eq. (5.1)–(5.3): [`state_derivative`] with the attitude's (sin, cos) supplied by the caller
/// (the integrator derives the RK stages' from the step's by angle addition).
#[inline(always)]
pub fn state_derivative_with<T: Real>(
    body: &RigidBody<T>,
    x: &[T; 12],
    loads: &[T; 6],
    sc: &[(T, T); 3],
) -> [T; 12] {
    let [_, _, _, _, _, _, u, v, w, p, q, r] = *x;
    let [(sf, cf), (st, ct), (sp, cp)] = *sc;
    // Rows of R = R_I^B (Eq. 5.2).
    let r00 = cp * ct;
    let r01 = sp * cf + cp * st * sf;
    let r02 = sp * sf - cp * st * cf;
    let r10 = -sp * ct;
    let r11 = cp * cf - sp * st * sf;
    let r12 = cp * sf + sp * st * cf;
    let r20 = st;
    let r21 = -ct * sf;
    let r22 = ct * cf;
    // Inertial velocity R^T v.
    let xd = r00 * u + r10 * v + r20 * w;
    let yd = r01 * u + r11 * v + r21 * w;
    let zd = r02 * u + r12 * v + r22 * w;
    // Euler kinematics.
    let inv_ct = T::splat(1.0) / ct;
    let phid = (cp * p - sp * q) * inv_ct;
    let thetad = sp * p + cp * q;
    let psid = (-cp * p + sp * q) * st * inv_ct + r;
    // Translational dynamics; gravity R [-g, 0, 0] uses the first column of R.
    let inv_m = body.inv_mass;
    let g = body.gravity_m_s2;
    let ud = r * v - q * w + loads[0] * inv_m - g * r00;
    let vd = p * w - r * u + loads[1] * inv_m - g * r10;
    let wd = q * u - p * v + loads[2] * inv_m - g * r20;
    // Rotational dynamics with diagonal J.
    let [jx, jy, jz] = body.inertia_kg_m2;
    let [ix, iy, iz] = body.inv_inertia;
    let pd = (loads[3] - (q * r * jz - r * q * jy)) * ix;
    let qd = (loads[4] - (r * p * jx - p * r * jz)) * iy;
    let rd = (loads[5] - (p * q * jy - q * p * jx)) * iz;
    [xd, yd, zd, phid, thetad, psid, ud, vd, wd, pd, qd, rd]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_is_orthonormal_and_matches_hover_identity() {
        let r = body_from_inertial(0.3, -0.2, 1.1);
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-15);
            }
        }
        let id = body_from_inertial(0.0, 0.0, 0.0);
        assert_eq!(id, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    }

    #[test]
    fn euler_rates_agree_with_matrix_form() {
        let body = RigidBody::new(&VehicleParams::nominal());
        let x: State = [0.0, 0.0, 0.0, 0.2, -0.3, 0.7, 0.0, 0.0, 0.0, 1.0, -2.0, 0.5];
        let d = state_derivative(&body, &x, &[0.0; 6]);
        let e = euler_rate_matrix(x[4], x[5]);
        for i in 0..3 {
            let want: f64 = (0..3).map(|k| e[i][k] * x[9 + k]).sum();
            assert!((d[3 + i] - want).abs() < 1e-14);
        }
    }

    #[test]
    fn free_fall_at_level_attitude() {
        let body = RigidBody::new(&VehicleParams::nominal());
        let d = state_derivative(&body, &[0.0; 12], &[0.0; 6]);
        assert_eq!(d[6], -9.82);
        assert!(d.iter().enumerate().all(|(i, v)| i == 6 || *v == 0.0));
    }
}
