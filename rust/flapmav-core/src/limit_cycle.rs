//! The hover limit cycle: the state at λ = 0 of the zero-mean periodic
//! solution of the longitudinal equations linearised about hover, forced by
//! the zero-mean part of the trim loads (see `docs/model.md`, "Hover limit cycle").
//!
//! q̇ = (My − ⟨My⟩)/J_yy, θ̇ = q, u̇ = (Fx − ⟨Fx⟩)/m, ẇ = (Fz − ⟨Fz⟩)/m − g θ,
//! ẋ = u, ż = w, each of q, θ, u, w, x, z with zero cycle mean. The zero-mean
//! n-th antiderivative of a T-periodic zero-mean f, at t = 0, is
//! −(−1)ⁿ Tⁿ⁻¹/n! ∫₀ᵀ f(s) Bₙ(s/T) ds with Bₙ the Bernoulli polynomials.
//! Open-loop hover started anywhere else drifts off within about a second.

use std::f64::consts::TAU;

use crate::aero::{AeroCoeffs, wing_loads_at};
use crate::dynamics::State;
use crate::error::{CoreError, CoreResult};
use crate::params::VehicleParams;
use crate::quadrature::integrate_cycle;
use crate::wingbeat::{CycleShape, StrokeRule, Wing, WingInputs};

fn bernoulli(n: usize, x: f64) -> f64 {
    match n {
        1 => x - 0.5,
        2 => x * x - x + 1.0 / 6.0,
        3 => x * x * x - 1.5 * x * x + 0.5 * x,
        _ => x * x * x * x - 2.0 * x * x * x + x * x - 1.0 / 30.0,
    }
}

/// State at λ = 0 (both wings) of the hover limit cycle of `p` with trim inputs
/// (a1 = a2 = 0.5, u = 0) at carrier `carrier_rad_s` (normally ω*), patch width
/// from `p`. Lateral components are exactly 0. Not in the thesis: the periodic
/// orbit of Eq. (5.1) under the forcing of Sec. 2.3 (`docs/model.md`, "Hover limit cycle").
pub fn hover_limit_cycle(p: &VehicleParams, carrier_rad_s: f64, rule: StrokeRule) -> State {
    periodic_offset(p, WingInputs::TRIM, carrier_rad_s, rule)
}

/// [`hover_limit_cycle`], refused when the orbit is no state a simulation may
/// start from: parameters valid one by one can still spin the body (inertias of
/// 1e-20 kg m² reach 1e11 rad/s), and the error then names the parameters rather
/// than a state the caller never passed.
pub fn checked_hover_limit_cycle(
    p: &VehicleParams,
    carrier_rad_s: f64,
    rule: StrokeRule,
) -> CoreResult<State> {
    let x = hover_limit_cycle(p, carrier_rad_s, rule);
    match crate::sim::check_state(0, &x) {
        Ok(()) => Ok(x),
        Err(CoreError::InvalidInput {
            field,
            value,
            allowed,
            ..
        }) => Err(CoreError::InvalidParameter {
            field: format!("hover limit cycle {field} (from the mass, inertias and wing loads)"),
            value,
            allowed,
        }),
        Err(e) => Err(e),
    }
}

/// The same zero-mean periodic response for mirror-symmetric constant inputs
/// `inputs` on both wings: the oscillation about the mean motion that a vehicle
/// flying these inputs follows (the hover limit cycle for trim inputs).
pub fn periodic_offset(
    p: &VehicleParams,
    inputs: WingInputs,
    carrier_rad_s: f64,
    rule: StrokeRule,
) -> State {
    let c = AeroCoeffs::new(p);
    let shape = CycleShape::new(inputs.a1, inputs.a2, p.patch_width_rad);
    let omega = carrier_rad_s * (1.0 + inputs.u);
    let period = TAU / omega;
    let loads = |seg: usize, l: f64| {
        let r = wing_loads_at(&c, Wing::Right, &shape, seg, l, omega, rule);
        let le = wing_loads_at(&c, Wing::Left, &shape, seg, l, omega, rule);
        [r[0] + le[0], r[2] + le[2], r[4] + le[4]]
    };
    // Cycle means of Fx, Fz, My.
    let mean = integrate_cycle(&shape, loads).map(|v| v / TAU);
    // ∫₀ᵀ f̃(s) Bₙ(s/T) ds = (1/ω) ∫₀^{2π} f̃(λ) Bₙ(λ/2π) dλ for n = 1..4,
    // f̃ ∈ {Fx/m, Fz/m, My/J_yy} with their means removed.
    let scale = [1.0 / p.mass_kg, 1.0 / p.mass_kg, 1.0 / p.inertia_yy_kg_m2];
    let moments: [f64; 12] = integrate_cycle(&shape, |seg, l| {
        let f = loads(seg, l);
        let x = l / TAU;
        let mut out = [0.0; 12];
        for (k, out_k) in out.chunks_exact_mut(4).enumerate() {
            let fk = (f[k] - mean[k]) * scale[k];
            for (n, o) in out_k.iter_mut().enumerate() {
                *o = fk * bernoulli(n + 1, x);
            }
        }
        out
    });
    let antiderivative = |k: usize, n: usize| {
        let sign = if n % 2 == 0 { -1.0 } else { 1.0 }; // −(−1)ⁿ
        let fact = [1.0, 1.0, 2.0, 6.0, 24.0][n];
        sign * period.powi(n as i32 - 1) / fact * moments[4 * k + n - 1] / omega
    };
    let (fx, fz, my) = (0, 1, 2);
    let g = p.gravity_m_s2;
    let mut x = [0.0; 12];
    x[0] = antiderivative(fx, 2);
    x[2] = antiderivative(fz, 2) - g * antiderivative(my, 4);
    x[4] = antiderivative(my, 2);
    x[6] = antiderivative(fx, 1);
    x[8] = antiderivative(fz, 1) - g * antiderivative(my, 3);
    x[10] = antiderivative(my, 1);
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_limit_cycle_no_simulation_may_start_from_names_the_parameters() {
        let p = VehicleParams::nominal();
        let (w, rule) = (p.omega_star_rad_s(), StrokeRule::Physical);
        assert_eq!(
            checked_hover_limit_cycle(&p, w, rule),
            Ok(hover_limit_cycle(&p, w, rule))
        );
        let tiny = VehicleParams {
            inertia_xx_kg_m2: 1e-20,
            inertia_yy_kg_m2: 1e-20,
            inertia_zz_kg_m2: 1e-20,
            ..p
        };
        assert!(tiny.validate().is_ok());
        match checked_hover_limit_cycle(&tiny, w, rule) {
            Err(CoreError::InvalidParameter { field, value, .. }) => {
                assert!(
                    field.starts_with("hover limit cycle state[10] (q)"),
                    "{field}"
                );
                assert!(value.abs() > 1e9, "{value}");
            }
            other => panic!("{other:?}"),
        }
    }
}
