//! Vehicle parameters (Table 7.1 plus the defaults pinned in `docs/model-notes.md`)
//! and the quantities derived from them.
//!
//! Every field is SI with its unit in the name, except `alpha_deg`: Eq. (2.3)
//! evaluates its trigonometric functions with the angle of attack in degrees.
//! Derived quantities are methods, never stored copies, so that changing a field
//! can never leave a stale value behind.

use crate::error::{CoreError, CoreResult};

/// One vehicle's physical parameters.
///
/// Defaults are the project's nominal vehicle: the thesis's Table 7.1, with the
/// quantities the thesis leaves out (g, ρ, CG-relative wing roots, inertia, ε)
/// chosen as documented in `docs/model.md` ("Nominal vehicle").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleParams {
    /// Vehicle mass m (kg). Default 90 mg.
    pub mass_kg: f64,
    /// Gravitational acceleration g (m/s²). Default 9.82 (reproduces Eq. 6.49/6.60).
    pub gravity_m_s2: f64,
    /// Air density ρ (kg/m³). Default 1.225.
    pub air_density_kg_m3: f64,
    /// Wing angle of attack α (degrees, as in Eq. 2.3). Default 45.
    pub alpha_deg: f64,
    /// Multiplier on the lift coefficient CL(α) (1 = Eq. 2.3 as printed).
    pub cl_scale: f64,
    /// Multiplier on the drag coefficient CD(α) (1 = Eq. 2.3 as printed).
    pub cd_scale: f64,
    /// Maximum chord c of the triangular planform (m). Default 4 mm.
    pub chord_m: f64,
    /// Span station b of the maximum chord (m). Default 3 mm.
    pub chord_station_m: f64,
    /// Wing length (tip radius) R (m). Default 15 mm.
    pub wing_length_m: f64,
    /// Distance w between the two wing roots along body y (m). Default 8 mm.
    pub body_width_m: f64,
    /// Body-x offset of the right wing root from the CG, Δx_R (m). Default −5 mm.
    pub root_dx_right_m: f64,
    /// Body-x offset of the left wing root from the CG, Δx_L (m). Default −5 mm.
    pub root_dx_left_m: f64,
    /// Body-z offset of the right wing root from the CG, Δz_R (m). Default 0.
    pub root_dz_right_m: f64,
    /// Body-z offset of the left wing root from the CG, Δz_L (m). Default 0.
    pub root_dz_left_m: f64,
    /// Roll inertia J_xx (kg·m²). Default 5.475e-10.
    pub inertia_xx_kg_m2: f64,
    /// Pitch inertia J_yy (kg·m²). Default chosen so that b5 = 77.3034 (Eq. 6.14).
    pub inertia_yy_kg_m2: f64,
    /// Yaw inertia J_zz (kg·m²). Default J_yy − m·d²/12 + m·w²/12.
    pub inertia_zz_kg_m2: f64,
    /// Width ε of the continuity patches (rad, Eq. 2.28). 0 = idealised forcing.
    pub patch_width_rad: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self::nominal()
    }
}

/// Integral ∫ r^n c(r) dr over the triangular planform, c(r) rising linearly from
/// 0 at the root to `c` at `b` and falling linearly to 0 at the tip `big_r`.
fn planform_moment(n: i32, c: f64, b: f64, big_r: f64) -> f64 {
    if big_r - b < 0.25 * big_r {
        return planform_moment_near_tip(n, c, b, big_r);
    }
    let np1 = f64::from(n + 1);
    let np2 = f64::from(n + 2);
    // Inboard: c r / b; outboard: c (R - r) / (R - b).
    let inboard = c * b.powi(n + 1) / np2;
    let outboard = c / (big_r - b)
        * (big_r * (big_r.powi(n + 1) - b.powi(n + 1)) / np1
            - (big_r.powi(n + 2) - b.powi(n + 2)) / np2);
    inboard + outboard
}

/// [`planform_moment`] for a chord station near the tip, where its closed form
/// cancels catastrophically: with s = r − b and d = R − b the outboard part is
/// c Σ_k C(n, k) b^(n−k) d^(k+1) / ((k+1)(k+2)), all terms positive. (Separate and
/// out of line so that the usual path compiles, and rounds, exactly as before.)
#[cold]
#[inline(never)]
fn planform_moment_near_tip(n: i32, c: f64, b: f64, big_r: f64) -> f64 {
    let d = big_r - b;
    let mut sum = 0.0;
    let mut binom = 1.0;
    for k in 0..=n {
        let kf = f64::from(k);
        sum += binom * b.powi(n - k) * d.powi(k + 1) / ((kf + 1.0) * (kf + 2.0));
        binom *= f64::from(n - k) / (kf + 1.0);
    }
    c * b.powi(n + 1) / f64::from(n + 2) + c * sum
}

/// Integral ∫ r² c(r)² dr over the same planform (mid-chord centre of pressure).
fn planform_chord2_moment(c: f64, b: f64, big_r: f64) -> f64 {
    let d = big_r - b;
    if d < 0.25 * big_r {
        // Near the tip (see `planform_moment_near_tip`), with s = r − b:
        // ∫₀^d (b + s)² (d − s)² ds / d² = b² d/3 + b d²/6 + d³/30.
        return c * c * (b.powi(3) / 5.0 + b * b * d / 3.0 + b * d * d / 6.0 + d.powi(3) / 30.0);
    }
    let inboard = c * c * b.powi(3) / 5.0;
    let antiderivative =
        |r: f64| big_r * big_r * r.powi(3) / 3.0 - big_r * r.powi(4) / 2.0 + r.powi(5) / 5.0;
    let outboard = c * c / (big_r - b).powi(2) * (antiderivative(big_r) - antiderivative(b));
    inboard + outboard
}

fn check(field: &str, value: f64, ok: bool, allowed: &'static str) -> CoreResult<()> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(CoreError::InvalidParameter {
            field: field.to_string(),
            value,
            allowed,
        })
    }
}

/// Generates the by-name field access used by bindings and randomisation.
macro_rules! named_fields {
    ([$($field:ident),* $(,)?], $(,)?) => {
        impl VehicleParams {
            /// Names of all fields, in declaration order.
            pub const FIELD_NAMES: &'static [&'static str] = &[$(stringify!($field)),*];

            /// Value of the field called `name`, if there is one.
            pub fn get_field(&self, name: &str) -> Option<f64> {
                match name {
                    $(stringify!($field) => Some(self.$field),)*
                    _ => None,
                }
            }

            /// Set the field called `name`; `false` if there is no such field
            /// (the value is not validated here: call [`VehicleParams::validate`]).
            pub fn set_field(&mut self, name: &str, value: f64) -> bool {
                match name {
                    $(stringify!($field) => { self.$field = value; true })*
                    _ => false,
                }
            }
        }
    };
}

/// Calls `$callback!([field, …], extra tokens…)` with the names of every
/// [`VehicleParams`] field, in declaration order: the one list of field names
/// that by-name access here and the Python getters of the binding share.
#[macro_export]
macro_rules! with_vehicle_param_fields {
    ($callback:ident, $($extra:tt)*) => {
        $callback!(
            [
                mass_kg,
                gravity_m_s2,
                air_density_kg_m3,
                alpha_deg,
                cl_scale,
                cd_scale,
                chord_m,
                chord_station_m,
                wing_length_m,
                body_width_m,
                root_dx_right_m,
                root_dx_left_m,
                root_dz_right_m,
                root_dz_left_m,
                inertia_xx_kg_m2,
                inertia_yy_kg_m2,
                inertia_zz_kg_m2,
                patch_width_rad,
            ],
            $($extra)*
        );
    };
}

with_vehicle_param_fields!(named_fields,);

impl VehicleParams {
    /// The project's nominal vehicle (see the type docs).
    pub const fn nominal() -> Self {
        Self {
            mass_kg: 9.0e-5,
            gravity_m_s2: 9.82,
            air_density_kg_m3: 1.225,
            alpha_deg: 45.0,
            cl_scale: 1.0,
            cd_scale: 1.0,
            chord_m: 0.004,
            chord_station_m: 0.003,
            wing_length_m: 0.015,
            body_width_m: 0.008,
            root_dx_right_m: -0.005,
            root_dx_left_m: -0.005,
            root_dz_right_m: 0.0,
            root_dz_left_m: 0.0,
            inertia_xx_kg_m2: 5.475e-10,
            inertia_yy_kg_m2: 7.483_611_385_313_065e-9,
            inertia_zz_kg_m2: 7.896_111_385_313_067e-9,
            patch_width_rad: 0.1,
        }
    }

    /// The controller's design model of the thesis's perturbed case (Sec. 7.2,
    /// Eq. 7.1): m0 = 0.7 m, α0 = 0.8 α, same inertia. (The plant stays nominal.)
    pub const fn perturbed() -> Self {
        let mut p = Self::nominal();
        p.mass_kg = 6.3e-5;
        p.alpha_deg = 36.0;
        p
    }

    /// Check every field; the error names the first offending field and its range.
    pub fn validate(&self) -> CoreResult<()> {
        check(
            "mass_kg",
            self.mass_kg,
            self.mass_kg > 0.0 && self.mass_kg <= 1.0,
            "(0, 1] kg",
        )?;
        check(
            "gravity_m_s2",
            self.gravity_m_s2,
            self.gravity_m_s2 > 0.0 && self.gravity_m_s2 <= 100.0,
            "(0, 100] m/s^2",
        )?;
        check(
            "air_density_kg_m3",
            self.air_density_kg_m3,
            self.air_density_kg_m3 > 0.0 && self.air_density_kg_m3 <= 10.0,
            "(0, 10] kg/m^3",
        )?;
        check(
            "alpha_deg",
            self.alpha_deg,
            self.alpha_deg > 0.0 && self.alpha_deg < 90.0,
            "(0, 90) deg",
        )?;
        check(
            "cl_scale",
            self.cl_scale,
            self.cl_scale > 0.0 && self.cl_scale <= 10.0,
            "(0, 10]",
        )?;
        check(
            "cd_scale",
            self.cd_scale,
            self.cd_scale > 0.0 && self.cd_scale <= 10.0,
            "(0, 10]",
        )?;
        check(
            "chord_m",
            self.chord_m,
            self.chord_m > 0.0 && self.chord_m <= 1.0,
            "(0, 1] m",
        )?;
        check(
            "wing_length_m",
            self.wing_length_m,
            self.wing_length_m > 0.0 && self.wing_length_m <= 1.0,
            "(0, 1] m",
        )?;
        check(
            "chord_station_m",
            self.chord_station_m,
            self.chord_station_m > 0.0 && self.chord_station_m < self.wing_length_m,
            "(0, wing_length_m) m",
        )?;
        check(
            "body_width_m",
            self.body_width_m,
            (0.0..=1.0).contains(&self.body_width_m),
            "[0, 1] m",
        )?;
        for (field, v) in [
            ("root_dx_right_m", self.root_dx_right_m),
            ("root_dx_left_m", self.root_dx_left_m),
            ("root_dz_right_m", self.root_dz_right_m),
            ("root_dz_left_m", self.root_dz_left_m),
        ] {
            check(field, v, v.abs() <= 1.0, "[-1, 1] m")?;
        }
        for (field, v) in [
            ("inertia_xx_kg_m2", self.inertia_xx_kg_m2),
            ("inertia_yy_kg_m2", self.inertia_yy_kg_m2),
            ("inertia_zz_kg_m2", self.inertia_zz_kg_m2),
        ] {
            // (Far below any vehicle's 1e-10: denormal inertias stalled the
            // normal form's eigenvalue iteration.)
            check(field, v, (1e-20..=1.0).contains(&v), "[1e-20, 1] kg m^2")?;
        }
        check(
            "patch_width_rad",
            self.patch_width_rad,
            (0.0..=std::f64::consts::FRAC_PI_4).contains(&self.patch_width_rad),
            "[0, pi/4] rad",
        )?;
        // Each field may be in range and the combination still absurd (1e-300 kg):
        // the hover wingbeat rate they imply must be one a simulation can step.
        let omega = self.omega_star_rad_s();
        check(
            "omega_star_rad_s (hover rate from mass, gravity, density, wing and CL)",
            omega,
            (1.0..=1.0e5).contains(&omega),
            "[1, 1e5] rad/s",
        )?;
        Ok(())
    }

    /// Angle of attack in radians.
    pub fn alpha_rad(&self) -> f64 {
        self.alpha_deg.to_radians()
    }

    /// Lift coefficient CL(α) = 0.225 + 1.58 sin(2.13 α − 7.2), α in degrees,
    /// times `cl_scale`. Eq. (2.3).
    pub fn lift_coefficient(&self) -> f64 {
        self.cl_scale * (0.225 + 1.58 * (2.13 * self.alpha_deg - 7.2).to_radians().sin())
    }

    /// Drag coefficient CD(α) = 1.92 − 1.55 cos(2.04 α − 9.82), α in degrees,
    /// times `cd_scale`. Eq. (2.3).
    pub fn drag_coefficient(&self) -> f64 {
        self.cd_scale * (1.92 - 1.55 * (2.04 * self.alpha_deg - 9.82).to_radians().cos())
    }

    /// Area moment of inertia of the planform about the root hinge,
    /// I_A = ∫ r² c(r) dr (m⁴). 1395 mm⁴ for Table 7.1's wing.
    pub fn area_moment_m4(&self) -> f64 {
        planform_moment(2, self.chord_m, self.chord_station_m, self.wing_length_m)
    }

    /// Spanwise centre of pressure y_cp = ∫ r³ c dr / I_A (m), lift-weighted: the
    /// definition of model-notes (the thesis uses y_cp in Eq. 2.9 without defining it).
    pub fn y_cp_m(&self) -> f64 {
        planform_moment(3, self.chord_m, self.chord_station_m, self.wing_length_m)
            / self.area_moment_m4()
    }

    /// Chordwise centre of pressure x_cp = −∫ r² c (c/2) dr / I_A (m): mid-chord,
    /// lift-weighted; negative = behind the spar: the definition of model-notes
    /// (used, not defined, by Eq. 2.9).
    pub fn x_cp_m(&self) -> f64 {
        -0.5 * planform_chord2_moment(self.chord_m, self.chord_station_m, self.wing_length_m)
            / self.area_moment_m4()
    }

    /// Lift constant kL = ρ/2 · CL(α) · I_A (kg·m). Eq. (2.2).
    pub fn k_lift(&self) -> f64 {
        0.5 * self.air_density_kg_m3 * self.lift_coefficient() * self.area_moment_m4()
    }

    /// Drag constant kD = ρ/2 · CD(α) · I_A (kg·m). Eq. (2.2).
    pub fn k_drag(&self) -> f64 {
        0.5 * self.air_density_kg_m3 * self.drag_coefficient() * self.area_moment_m4()
    }

    /// Hover (trim) flapping frequency ω* = √(4 m g / kL) (rad/s). Eq. (3.1)/(5.8).
    pub fn omega_star_rad_s(&self) -> f64 {
        (4.0 * self.mass_kg * self.gravity_m_s2 / self.k_lift()).sqrt()
    }

    /// ω* in hertz.
    pub fn omega_star_hz(&self) -> f64 {
        self.omega_star_rad_s() / std::f64::consts::TAU
    }

    /// Vehicle weight m·g (N).
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * self.gravity_m_s2
    }

    /// Right-wing root position relative to the CG in body axes (m). Eq. (2.8).
    pub fn root_right_m(&self) -> [f64; 3] {
        [
            self.root_dx_right_m,
            0.5 * self.body_width_m,
            self.root_dz_right_m,
        ]
    }

    /// Left-wing root position relative to the CG in body axes (m). Eq. (2.8).
    pub fn root_left_m(&self) -> [f64; 3] {
        [
            self.root_dx_left_m,
            -0.5 * self.body_width_m,
            self.root_dz_left_m,
        ]
    }

    /// Diagonal of the inertia matrix J (kg·m²); products of inertia are zero.
    pub fn inertia_diag(&self) -> [f64; 3] {
        [
            self.inertia_xx_kg_m2,
            self.inertia_yy_kg_m2,
            self.inertia_zz_kg_m2,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Near the tip the planform moments take the cancellation-free sums: they agree
    /// with the closed forms where those are accurate (across the switch at d = R/4) and
    /// reach the all-inboard limit c b^(n+1)/(n+2) as the chord station nears the tip.
    #[test]
    fn planform_moments_near_the_tip_are_exact() {
        let (c, big_r) = (0.004, 0.015);
        for n in [2, 3] {
            let b = 0.75 * big_r;
            let above = planform_moment(n, c, b * (1.0 - 1e-12), big_r);
            let below = planform_moment(n, c, b * (1.0 + 1e-12), big_r);
            assert_relative_eq!(above, below, max_relative = 1e-11);
            let tip = np_limit(n, c, big_r);
            let near = planform_moment(n, c, f64::from_bits(big_r.to_bits() - 1), big_r);
            assert_relative_eq!(near, tip, max_relative = 1e-14);
        }
        let b = 0.75 * big_r;
        assert_relative_eq!(
            planform_chord2_moment(c, b * (1.0 - 1e-12), big_r),
            planform_chord2_moment(c, b * (1.0 + 1e-12), big_r),
            max_relative = 1e-11
        );
        let near = planform_chord2_moment(c, f64::from_bits(big_r.to_bits() - 1), big_r);
        assert_relative_eq!(near, c * c * big_r.powi(3) / 5.0, max_relative = 1e-14);
    }

    fn np_limit(n: i32, c: f64, big_r: f64) -> f64 {
        c * big_r.powi(n + 1) / f64::from(n + 2)
    }

    #[test]
    fn planform_integrals_match_table_7_1() {
        let p = VehicleParams::nominal();
        // I_A = 27 + 1368 = 1395 mm^4 exactly.
        assert_relative_eq!(p.area_moment_m4(), 1395e-12, max_relative = 1e-14);
        assert_relative_eq!(p.y_cp_m(), 0.009_058_064_516_129_031, max_relative = 1e-14);
        assert_relative_eq!(
            p.x_cp_m(),
            -0.000_980_645_161_290_322_5,
            max_relative = 1e-13
        );
    }

    #[test]
    fn validation_names_the_field() {
        let p = VehicleParams {
            alpha_deg: 95.0,
            ..VehicleParams::nominal()
        };
        let err = p.validate().unwrap_err();
        assert!(err.to_string().contains("alpha_deg"), "{err}");
        assert!(err.to_string().contains("(0, 90)"), "{err}");
        let p = VehicleParams {
            mass_kg: f64::NAN,
            ..VehicleParams::nominal()
        };
        assert!(p.validate().unwrap_err().to_string().contains("mass_kg"));
        assert!(VehicleParams::nominal().validate().is_ok());
        assert!(VehicleParams::perturbed().validate().is_ok());
    }
}
