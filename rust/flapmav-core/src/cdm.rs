//! Control-design models (Chapters 4–5): control derivatives about hover, the
//! control effectiveness matrix B_A (Eq. 4.36–4.38), the nonlinear CDM (Eq. 5.3)
//! and the linear CDM (Eq. 5.21–5.25).

use std::f64::consts::{PI, TAU};

use nalgebra::SMatrix;

use crate::aero::{AeroCoeffs, Loads};
use crate::averaging::{closed_form_derivatives, cycle_average_closed_form, d1, g1};
use crate::dynamics::{RigidBody, State, state_derivative};
use crate::params::VehicleParams;
use crate::sim::wing_inputs;
use crate::wingbeat::Wing;

/// 6×6 matrix (loads × inputs).
pub type Matrix6 = SMatrix<f64, 6, 6>;
/// 12×12 state matrix.
pub type Matrix12 = SMatrix<f64, 12, 12>;
/// 12×6 input matrix.
pub type Matrix12x6 = SMatrix<f64, 12, 6>;

/// Trim inputs [uRW uLW aRW1 aLW1 aRW2 aLW2] = [0 0 0.5 0.5 0.5 0.5].
pub const TRIM_INPUTS: [f64; 6] = [0.0, 0.0, 0.5, 0.5, 0.5, 0.5];

/// Column of each wing's (u, a1, a2) in the input vector.
const COLUMNS: [[usize; 3]; 2] = [[0, 2, 4], [1, 3, 5]];

/// Summed closed-form averaged loads of both wings for the input vector `u`:
/// Eq. (3.24)–(3.47) per wing (see [`crate::averaging::cycle_average_closed_form`]).
pub fn averaged_loads(c: &AeroCoeffs, inputs: &[f64; 6], carrier_rad_s: f64) -> Loads {
    let wi = wing_inputs(inputs);
    let r = cycle_average_closed_form(c, Wing::Right, wi[0], carrier_rad_s);
    let l = cycle_average_closed_form(c, Wing::Left, wi[1], carrier_rad_s);
    std::array::from_fn(|k| r[k] + l[k])
}

/// Jacobian ∂(summed averaged loads)/∂(inputs) at operating point `inputs`
/// (analytic, Eq. 4.4–4.34 generalised off hover).
pub fn control_jacobian(c: &AeroCoeffs, inputs: &[f64; 6], carrier_rad_s: f64) -> Matrix6 {
    let wi = wing_inputs(inputs);
    let mut b = Matrix6::zeros();
    for (w, wing) in Wing::BOTH.into_iter().enumerate() {
        let d = closed_form_derivatives(c, wing, wi[w], carrier_rad_s);
        for (k, col) in COLUMNS[w].into_iter().enumerate() {
            for row in 0..6 {
                b[(row, col)] = d[k][row];
            }
        }
    }
    b
}

/// The control effectiveness matrix B_A at hover (a = 0.5, u = 0) for carrier
/// ω0 (Eq. 4.37): rows [Fx Fy Fz Mx My Mz], columns [uRW uLW aRW1 aLW1 aRW2 aLW2].
/// Computed from the general analytic derivatives, so Δz ≠ 0 is handled too.
pub fn control_effectiveness(p: &VehicleParams, carrier_rad_s: f64) -> Matrix6 {
    control_jacobian(&AeroCoeffs::new(p), &TRIM_INPUTS, carrier_rad_s)
}

/// The entries B43, B53, B61, B63 of Eq. (4.38) exactly as printed (valid for
/// Δz_R = Δz_L = 0 and Δx_R = Δx_L), for cross-checking [`control_effectiveness`].
pub fn printed_b_entries(p: &VehicleParams, carrier_rad_s: f64) -> [f64; 4] {
    let c = AeroCoeffs::new(p);
    let w0 = carrier_rad_s * carrier_rad_s;
    let w = p.body_width_m;
    let (g1, d1) = (g1(), d1());
    let b43 = c.k_drag / 4.0 * c.y_cp_m * w0 + g1 * c.k_drag / (4.0 * PI) * w * w0;
    let b53 = -g1 * c.k_drag / TAU * p.root_dx_right_m * w0
        - g1 * c.k_lift / TAU * c.x_cp_m * c.cos_alpha * w0
        - g1 * c.k_drag / TAU * c.x_cp_m * c.sin_alpha * w0;
    let b61 = -c.k_lift * w / 8.0 * w0 - d1 * c.k_lift / TAU * c.y_cp_m * w0;
    let b63 = -c.k_lift * w / 8.0 * w0 - g1 * c.k_lift / TAU * c.y_cp_m * w0;
    [b43, b53, b61, b63]
}

/// Right-hand side of the nonlinear CDM (Eq. 5.3): the flight equations driven
/// by the closed-form averaged loads of the inputs `inputs`.
pub fn nonlinear_cdm(p: &VehicleParams, carrier_rad_s: f64, x: &State, inputs: &[f64; 6]) -> State {
    let c = AeroCoeffs::new(p);
    state_derivative(
        &RigidBody::new(p),
        x,
        &averaged_loads(&c, inputs, carrier_rad_s),
    )
}

/// The linear CDM about hover (Eq. 5.21–5.25): ẋ = A x + B Δu, with A from the
/// linearised kinematics and gravity (v̇ = g ψ, ẇ = −g θ) and
/// B = [0; B_A1/m; J⁻¹ B_A2] (Eq. 5.14, 5.18).
pub fn linear_cdm(p: &VehicleParams, carrier_rad_s: f64) -> (Matrix12, Matrix12x6) {
    let g = p.gravity_m_s2;
    let mut a = Matrix12::zeros();
    for k in 0..6 {
        a[(k, k + 6)] = 1.0; // ṗ = v, Φ̇ = ω (Eq. 5.9)
    }
    a[(7, 5)] = g; // v̇ = g ψ
    a[(8, 4)] = -g; // ẇ = −g θ
    let ba = control_effectiveness(p, carrier_rad_s);
    let inv = [
        1.0 / p.mass_kg,
        1.0 / p.mass_kg,
        1.0 / p.mass_kg,
        1.0 / p.inertia_xx_kg_m2,
        1.0 / p.inertia_yy_kg_m2,
        1.0 / p.inertia_zz_kg_m2,
    ];
    let mut b = Matrix12x6::zeros();
    for row in 0..6 {
        for col in 0..6 {
            b[(row + 6, col)] = ba[(row, col)] * inv[row];
        }
    }
    (a, b)
}
