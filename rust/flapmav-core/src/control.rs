//! The thesis controller (Sec. 6.3): four LQI loops on the normal form, second-
//! and fourth-order reference prefilters, and pseudo-inverse allocation of the
//! four virtual inputs Λ1…Λ4 to the six physical inputs (Eq. 6.11).
//!
//! Error coordinates are exactly those of Eq. (6.29), (6.42) (with ψ̄ = gψ,
//! r̄ = g r), (6.53) and (6.64), each loop with an integrator state.

use nalgebra::DMatrix;

use crate::dynamics::State;
use crate::error::{CoreError, CoreResult};
use crate::normal_form::normal_form;
use crate::params::VehicleParams;
use crate::riccati::lqr_gain;

/// Prefilter parameters of Table 6.1 (natural frequencies rad/s, damping ratios,
/// and the coefficients c1…c5 of the fourth-order y filter, Eq. 6.41).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrefilterParams {
    /// ω_x, ζ_x of the x filter (Eq. 6.28).
    pub x: (f64, f64),
    /// c1…c5 of the y filter (Eq. 6.41).
    pub y: [f64; 5],
    /// ω_z, ζ_z of the z filter (Eq. 6.52).
    pub z: (f64, f64),
    /// ω_φ, ζ_φ of the φ filter (Eq. 6.63).
    pub phi: (f64, f64),
}

impl PrefilterParams {
    /// Table 6.1 as printed.
    pub const THESIS: PrefilterParams = PrefilterParams {
        x: (1.0, 1.0),
        y: [10.0, 27.0, 25.0, 9.0, 10.0],
        z: (1.0, 1.0),
        phi: (2.0, 1.0),
    };
    /// Softer x and z filters (ω_x = ω_z = 0.5), the rest as printed: keeps the
    /// climb speed below the z–θ loop's stability limit on the truth model.
    pub const GENTLE: PrefilterParams = PrefilterParams {
        x: (0.5, 1.0),
        y: [10.0, 27.0, 25.0, 9.0, 10.0],
        z: (0.5, 1.0),
        phi: (2.0, 1.0),
    };
}

/// Which form of the y-loop law Λ2 (Sec. 6.3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum YLaw {
    /// As printed in Eq. (6.45): Λ2 = (y⁽⁴⁾_ref − Ky e_y)/g, which divides the LQR
    /// feedback by g. Default (the choice; `docs/model.md`, "Deviation 3").
    #[default]
    Printed,
    /// LQR-consistent: Λ2 = y⁽⁴⁾_ref/g − Ky e_y (Ky is optimal for B_y = g, Eq. 6.45).
    LqrConsistent,
}

/// What the controller measures at each update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Measurement {
    /// The instantaneous state at the cycle start (thesis-like).
    Instantaneous,
    /// The exact mean of the state over the last completed wingbeat.
    BeatMean,
    /// That mean plus half the beat's state increment (removes its half-beat lag). Default.
    #[default]
    LagCompensated,
}

/// When the controller updates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Timing {
    /// Once per right-wing cycle; the left wing takes the latest inputs at its own cycle start.
    RightWing,
    /// At each wing's own cycle start, from a measurement over that wing's last
    /// cycle. Default: on the truth model it holds the heading 4–8× tighter than
    /// [`Timing::RightWing`] at the same cost (see `docs/model.md`).
    #[default]
    PerWing,
}

/// Physical input limits the allocation is clipped to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputLimits {
    /// |u| ≤ this (phase rate; the forcing requires |u| < 1).
    pub phase_rate_max: f64,
    /// Amplitudes in [amplitude_min, amplitude_max] (rad; the forcing requires [0, 1]).
    pub amplitude_min: f64,
    /// Upper amplitude limit (rad).
    pub amplitude_max: f64,
}

impl Default for InputLimits {
    fn default() -> Self {
        Self {
            phase_rate_max: 0.9,
            amplitude_min: 0.0,
            amplitude_max: 1.0,
        }
    }
}

impl InputLimits {
    /// Clip an input vector; returns whether any component was clipped.
    pub fn clip(&self, u: &mut [f64; 6]) -> bool {
        let mut clipped = false;
        for (k, v) in u.iter_mut().enumerate() {
            let (lo, hi) = if k < 2 {
                (-self.phase_rate_max, self.phase_rate_max)
            } else {
                (self.amplitude_min, self.amplitude_max)
            };
            let c = v.clamp(lo, hi);
            clipped |= c != *v;
            *v = c;
        }
        clipped
    }

    fn validate(&self) -> CoreResult<()> {
        if !(self.phase_rate_max > 0.0 && self.phase_rate_max <= crate::sim::PHASE_RATE_MAX) {
            return Err(CoreError::config(
                "phase_rate_max",
                format!(
                    "must be in (0, 0.999], got {}",
                    crate::error::show(self.phase_rate_max)
                ),
            ));
        }
        if !(0.0 <= self.amplitude_min
            && self.amplitude_min < self.amplitude_max
            && self.amplitude_max <= 1.0)
        {
            return Err(CoreError::config(
                "amplitude limits",
                "need 0 <= amplitude_min < amplitude_max <= 1",
            ));
        }
        Ok(())
    }
}

/// Controller options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// Prefilter parameters.
    pub prefilter: PrefilterParams,
    /// Form of Λ2.
    pub y_law: YLaw,
    /// Measurement.
    pub measurement: Measurement,
    /// Update timing.
    pub timing: Timing,
    /// Input limits.
    pub limits: InputLimits,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            prefilter: PrefilterParams::GENTLE,
            y_law: YLaw::Printed,
            measurement: Measurement::LagCompensated,
            timing: Timing::PerWing,
            limits: InputLimits::default(),
        }
    }
}

/// The four LQI gains of Sec. 6.3 (Eq. 6.36, 6.49, 6.60, 6.71).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqiGains {
    /// Kx on [e1, e2, e3].
    pub kx: [f64; 3],
    /// Ky on [e4, e5, e6, e7, e8].
    pub ky: [f64; 5],
    /// Kz on [e9, e10, e11, θ, η].
    pub kz: [f64; 5],
    /// Kφ on [e12, e13, e14].
    pub kphi: [f64; 3],
}

fn dm(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

fn to_array<const N: usize>(k: &DMatrix<f64>) -> [f64; N] {
    std::array::from_fn(|i| k[(0, i)])
}

/// The four error systems (A, B) of Eq. (6.32), (6.45), (6.56), (6.67) for
/// gravity g and b5.
pub fn error_systems(g: f64, b5: f64) -> [(DMatrix<f64>, DMatrix<f64>); 4] {
    let ax = dm(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
    let bx = dm(3, 1, &[0.0, 1.0, 0.0]);
    let mut ay = DMatrix::zeros(5, 5);
    ay[(0, 1)] = 1.0;
    ay[(1, 2)] = 1.0;
    ay[(2, 3)] = 1.0;
    ay[(4, 0)] = 1.0;
    let by = dm(5, 1, &[0.0, 0.0, 0.0, g, 0.0]);
    let mut az = DMatrix::zeros(5, 5);
    az[(0, 1)] = 1.0;
    az[(2, 0)] = 1.0;
    az[(3, 1)] = b5;
    az[(3, 4)] = 1.0;
    az[(4, 3)] = b5 * g;
    let bz = dm(5, 1, &[0.0, 1.0, 0.0, 0.0, 0.0]);
    [(ax.clone(), bx.clone()), (ay, by), (az, bz), (ax, bx)]
}

impl LqiGains {
    /// Solve the four LQR problems with the printed weights (Eq. 6.34–6.35,
    /// 6.47–6.48, 6.58–6.59, 6.69–6.70) for gravity g and b5.
    pub fn design(g: f64, b5: f64) -> CoreResult<Self> {
        let [(ax, bx), (ay, by), (az, bz), (ap, bp)] = error_systems(g, b5);
        let qx = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[50.0, 1.0, 20.0]));
        let qy = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[
            30.0, 1.0, 1.0, 1.0, 10.0,
        ]));
        let qz = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[
            5000.0, 1.0, 500.0, 1.0, 1.0,
        ]));
        let qp = DMatrix::identity(3, 3);
        Ok(Self {
            kx: to_array(&lqr_gain(&ax, &bx, &qx, 0.001)?),
            ky: to_array(&lqr_gain(&ay, &by, &qy, 0.001)?),
            kz: to_array(&lqr_gain(&az, &bz, &qz, 0.1)?),
            kphi: to_array(&lqr_gain(&ap, &bp, &qp, 0.01)?),
        })
    }

    /// Closed-loop eigenvalues (re, im) of each error system A − B K.
    pub fn closed_loop_eigenvalues(&self, g: f64, b5: f64) -> [Vec<(f64, f64)>; 4] {
        let systems = error_systems(g, b5);
        let ks: [&[f64]; 4] = [&self.kx, &self.ky, &self.kz, &self.kphi];
        std::array::from_fn(|i| {
            let (a, b) = &systems[i];
            let k = DMatrix::from_row_slice(1, ks[i].len(), ks[i]);
            let acl = a - b * k;
            let n = acl.nrows();
            // (`complex_eigenvalues` iterates without limit: capped, a failure is NaN.)
            match acl.try_schur(f64::EPSILON, EIGEN_MAX_ITERATIONS) {
                Some(schur) => schur
                    .complex_eigenvalues()
                    .iter()
                    .map(|c| (c.re, c.im))
                    .collect(),
                None => vec![(f64::NAN, f64::NAN); n],
            }
        })
    }
}

/// Everything the control law needs, computed once at construction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerDesign {
    /// LQI gains.
    pub gains: LqiGains,
    /// G1⁺ of the design model (6×4, row-major).
    pub g1_pinv: [[f64; 4]; 6],
    /// G2 of the design model (6×2, orthonormal null space of G1, row-major).
    pub g2: [[f64; 2]; 6],
    /// b5 of the design model (η = q − b5 w, Eq. 6.16).
    pub b5: f64,
    /// Gravity of the design model.
    pub gravity_m_s2: f64,
    /// Carrier ω0 = ω* of the design model (rad/s).
    pub carrier_rad_s: f64,
    /// Options.
    pub config: ControllerConfig,
}

impl ControllerDesign {
    /// Controller whose allocation, carrier and η use the `design` model and whose
    /// gains come from the `gain_model` (the thesis keeps the nominal gains for the
    /// perturbed design of Sec. 7.2).
    pub fn new(
        design: &VehicleParams,
        gain_model: &VehicleParams,
        config: ControllerConfig,
    ) -> CoreResult<Self> {
        design.validate()?;
        gain_model.validate()?;
        config.limits.validate()?;
        let w_gain = gain_model.omega_star_rad_s();
        let nf_gain = normal_form(gain_model, w_gain);
        nf_gain.check("gain_model")?;
        let gains = LqiGains::design(gain_model.gravity_m_s2, nf_gain.b5)?;
        let carrier = design.omega_star_rad_s();
        let nf = normal_form(design, carrier);
        nf.check("design")?;
        let g1_pinv = std::array::from_fn(|i| std::array::from_fn(|j| nf.g1_pinv[(i, j)]));
        let g2 = std::array::from_fn(|i| std::array::from_fn(|j| nf.g2[(i, j)]));
        Ok(Self {
            gains,
            g1_pinv,
            g2,
            b5: nf.b5,
            gravity_m_s2: design.gravity_m_s2,
            carrier_rad_s: carrier,
            config,
        })
    }

    /// Thesis design on its own model: allocation and gains from `design`.
    pub fn thesis(design: &VehicleParams, config: ControllerConfig) -> CoreResult<Self> {
        Self::new(design, design, config)
    }
}

/// Commanded set-point [x_d, y_d, z_d, φ_d] (m, m, m, rad) into the prefilters.
pub type Command = [f64; 4];

/// Prefilter states: ξ (x), σ (y), β (z), ρ (φ).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PrefilterState {
    /// [x_ref, ẋ_ref] (Eq. 6.27).
    pub xi: [f64; 2],
    /// [y_ref, ẏ_ref, ÿ_ref, y⁽³⁾_ref] (Eq. 6.40).
    pub sigma: [f64; 4],
    /// [z_ref, ż_ref] (Eq. 6.51).
    pub beta: [f64; 2],
    /// [φ_ref, φ̇_ref] (Eq. 6.62).
    pub rho: [f64; 2],
}

/// Right-hand sides of the prefilters, Eq. (6.28) (x), (6.41) (y), (6.52) (z) and
/// (6.63) (φ), and the references' highest derivatives [ẍ_ref, y⁽⁴⁾_ref, z̈_ref, φ̈_ref].
fn prefilter_rates(
    p: &PrefilterParams,
    s: &PrefilterState,
    cmd: &Command,
) -> ([f64; 12], [f64; 4]) {
    let second =
        |(w, z): (f64, f64), x: [f64; 2], d: f64| -w * w * x[0] - 2.0 * z * w * x[1] + w * w * d;
    let xdd = second(p.x, s.xi, cmd[0]);
    let [c1, c2, c3, c4, c5] = p.y;
    let y4 = -c1 * s.sigma[0] - c2 * s.sigma[1] - c3 * s.sigma[2] - c4 * s.sigma[3] + c5 * cmd[1];
    let zdd = second(p.z, s.beta, cmd[2]);
    let pdd = second(p.phi, s.rho, cmd[3]);
    let d = [
        s.xi[1], xdd, s.sigma[1], s.sigma[2], s.sigma[3], y4, s.beta[1], zdd, s.rho[1], pdd, 0.0,
        0.0,
    ];
    (d, [xdd, y4, zdd, pdd])
}

impl PrefilterState {
    fn pack(&self) -> [f64; 12] {
        [
            self.xi[0],
            self.xi[1],
            self.sigma[0],
            self.sigma[1],
            self.sigma[2],
            self.sigma[3],
            self.beta[0],
            self.beta[1],
            self.rho[0],
            self.rho[1],
            0.0,
            0.0,
        ]
    }

    fn unpack(v: &[f64; 12]) -> Self {
        Self {
            xi: [v[0], v[1]],
            sigma: [v[2], v[3], v[4], v[5]],
            beta: [v[6], v[7]],
            rho: [v[8], v[9]],
        }
    }

    /// Integrate the prefilters (Eq. 6.28, 6.41, 6.52, 6.63) over `dt` with the
    /// command held (RK4, steps ≤ [`PREFILTER_STEP_S`]; the filter poles are
    /// ≤ 5 rad/s, so this is exact to ~1e-10).
    pub fn advance(&mut self, p: &PrefilterParams, cmd: &Command, dt: f64) {
        if dt <= 0.0 {
            return;
        }
        let n = (dt / PREFILTER_STEP_S).ceil().max(1.0);
        let h = dt / n;
        let mut x = self.pack();
        let f = |v: &[f64; 12]| prefilter_rates(p, &Self::unpack(v), cmd).0;
        for _ in 0..(n as usize) {
            let k1 = f(&x);
            let k2 = f(&std::array::from_fn(|i| x[i] + 0.5 * h * k1[i]));
            let k3 = f(&std::array::from_fn(|i| x[i] + 0.5 * h * k2[i]));
            let k4 = f(&std::array::from_fn(|i| x[i] + h * k3[i]));
            for i in 0..12 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        *self = Self::unpack(&x);
    }

    /// Prefilters at rest at a set-point (no transient).
    pub fn at_rest(cmd: &Command) -> Self {
        Self {
            xi: [cmd[0], 0.0],
            sigma: [cmd[1], 0.0, 0.0, 0.0],
            beta: [cmd[2], 0.0],
            rho: [cmd[3], 0.0],
        }
    }
}

/// The longest RK4 step of the prefilters across the gap between updates (s).
pub const PREFILTER_STEP_S: f64 = 0.01;

/// One vehicle's controller state: prefilters, integrators, last update time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerState {
    /// Prefilter states.
    pub prefilter: PrefilterState,
    /// Integrator states [∫e1, ∫e4, ∫e9, ∫e12] (Eq. 6.30, 6.43, 6.54, 6.65).
    pub integrals: [f64; 4],
    /// Time of the last update (s); `None` before the first.
    pub last_time_s: Option<f64>,
}

/// What one update produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Inputs [uRW uLW aRW1 aLW1 aRW2 aLW2] after clipping.
    pub inputs: [f64; 6],
    /// Inputs before clipping.
    pub raw_inputs: [f64; 6],
    /// Whether any input was clipped.
    pub saturated: bool,
    /// Tracking errors [e1, e4, e9, e12] = measured − reference (x, y, z, φ).
    pub errors: [f64; 4],
    /// References [x_ref, y_ref, z_ref, φ_ref].
    pub reference: [f64; 4],
    /// Virtual inputs [Λ1, Λ2, Λ3, Λ4].
    pub virtual_inputs: [f64; 4],
}

/// The thesis's error coordinates at one update (Eq. 6.29, 6.42, 6.53, 6.64),
/// with the references' highest derivatives: the tracking task's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorCoords {
    /// [e1, e2, ∫e1] of the (x, u) loop.
    pub ex: [f64; 3],
    /// [e4, e5, e6, e7, ∫e4] of the (y, v, ψ̄, r̄) loop.
    pub ey: [f64; 5],
    /// [e9, e10, ∫e9, θ, η] of the (z, w, θ, η) loop.
    pub ez: [f64; 5],
    /// [e12, e13, ∫e12] of the (φ, p) loop.
    pub ephi: [f64; 3],
    /// [ẍ_ref, y⁽⁴⁾_ref, z̈_ref, φ̈_ref].
    pub highest: [f64; 4],
    /// References [x_ref, y_ref, z_ref, φ_ref].
    pub reference: [f64; 4],
}

impl ErrorCoords {
    /// Tracking errors [e1, e4, e9, e12] (measured − reference).
    pub fn errors(&self) -> [f64; 4] {
        [self.ex[0], self.ey[0], self.ez[0], self.ephi[0]]
    }

    /// All 20 values in order ex, ey, ez, ephi, highest (for observations).
    pub fn flat(&self) -> [f64; 20] {
        let mut out = [0.0; 20];
        out[..3].copy_from_slice(&self.ex);
        out[3..8].copy_from_slice(&self.ey);
        out[8..13].copy_from_slice(&self.ez);
        out[13..16].copy_from_slice(&self.ephi);
        out[16..].copy_from_slice(&self.highest);
        out
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl ControllerDesign {
    /// Advance prefilters and integrators to `t_s` and return the error
    /// coordinates (Eq. 6.29, 6.42, 6.53, 6.64; integrator states of Eq. 6.30,
    /// 6.43, 6.54, 6.65) for measured state `x` and command `cmd`.
    pub fn track(
        &self,
        st: &mut ControllerState,
        x: &State,
        cmd: &Command,
        t_s: f64,
    ) -> ErrorCoords {
        let cfg = &self.config;
        let dt = st.last_time_s.map_or(0.0, |t0| (t_s - t0).max(0.0));
        st.prefilter.advance(&cfg.prefilter, cmd, dt);
        st.last_time_s = Some(t_s);
        let pf = st.prefilter;
        let (_, highest) = prefilter_rates(&cfg.prefilter, &pf, cmd);
        let g = self.gravity_m_s2;
        let [_, _, _, phi, theta, psi, u, v, w, p, q, r] = *x;
        let errors = [
            x[0] - pf.xi[0],
            x[1] - pf.sigma[0],
            x[2] - pf.beta[0],
            phi - pf.rho[0],
        ];
        for (i, e) in st.integrals.iter_mut().zip(errors) {
            *i += e * dt;
        }
        let int = st.integrals;
        ErrorCoords {
            // (x, u): Eq. (6.29)–(6.32).
            ex: [errors[0], u - pf.xi[1], int[0]],
            // (y, v, ψ, r) with ψ̄ = gψ, r̄ = g r: Eq. (6.42)–(6.45).
            ey: [
                errors[1],
                v - pf.sigma[1],
                g * psi - pf.sigma[2],
                g * r - pf.sigma[3],
                int[1],
            ],
            // (z, w, θ, η) with η = q − b5 w: Eq. (6.53)–(6.56).
            ez: [errors[2], w - pf.beta[1], int[2], theta, q - self.b5 * w],
            // (φ, p): Eq. (6.64)–(6.67).
            ephi: [errors[3], p - pf.rho[1], int[3]],
            highest,
            reference: [pf.xi[0], pf.sigma[0], pf.beta[0], pf.rho[0]],
        }
    }

    /// The control law for given error coordinates: Λ1 = ẍ_ref − Kx e_x (Eq. 6.32),
    /// Λ2 (Eq. 6.45, see [`YLaw`]), Λ3 = z̈_ref − Kz e_z (Eq. 6.56), Λ4 = φ̈_ref − Kφ e_φ
    /// (Eq. 6.67), and the allocation u = G1⁺(−f(θ) + u1), f(θ) = [0, 0, −gθ, 0],
    /// u2 = 0 (Eq. 6.9–6.11), clipped.
    pub fn allocate(&self, c: &ErrorCoords) -> ControlOutput {
        let cfg = &self.config;
        let g = self.gravity_m_s2;
        let k = &self.gains;
        let lam1 = c.highest[0] - dot(&k.kx, &c.ex);
        let lam2 = match cfg.y_law {
            YLaw::Printed => (c.highest[1] - dot(&k.ky, &c.ey)) / g,
            YLaw::LqrConsistent => c.highest[1] / g - dot(&k.ky, &c.ey),
        };
        let lam3 = c.highest[2] - dot(&k.kz, &c.ez);
        let lam4 = c.highest[3] - dot(&k.kphi, &c.ephi);
        let theta = c.ez[3];
        let rhs = [lam1, lam2, lam3 + g * theta, lam4];
        let du: [f64; 6] = std::array::from_fn(|i| dot(&self.g1_pinv[i], &rhs));
        let raw = [
            du[0],
            du[1],
            0.5 + du[2],
            0.5 + du[3],
            0.5 + du[4],
            0.5 + du[5],
        ];
        let mut inputs = raw;
        // NaN-safe: a non-finite raw input becomes trim rather than propagating.
        for (i, v) in inputs.iter_mut().enumerate() {
            if !v.is_finite() {
                *v = if i < 2 { 0.0 } else { 0.5 };
            }
        }
        let saturated = cfg.limits.clip(&mut inputs) || raw.iter().any(|v| !v.is_finite());
        ControlOutput {
            inputs,
            raw_inputs: raw,
            saturated,
            errors: c.errors(),
            reference: c.reference,
            virtual_inputs: [lam1, lam2, lam3, lam4],
        }
    }

    /// The input correction G1⁺ v + G2 n for virtual-input corrections
    /// v = [ΔΛ1 ΔΛ2 ΔΛ3 ΔΛ4] and null-space inputs n (Eq. 6.11).
    pub fn input_correction(&self, v: &[f64; 4], n: &[f64; 2]) -> [f64; 6] {
        std::array::from_fn(|i| dot(&self.g1_pinv[i], v) + dot(&self.g2[i], n))
    }

    /// One update at time `t_s` with measured state `x` and command `cmd`:
    /// [`ControllerDesign::track`] then [`ControllerDesign::allocate`].
    pub fn update(
        &self,
        st: &mut ControllerState,
        x: &State,
        cmd: &Command,
        t_s: f64,
    ) -> ControlOutput {
        let coords = self.track(st, x, cmd, t_s);
        self.allocate(&coords)
    }
}

/// The closed (z, w, ∫e_z, θ, q) loop linearised about a steady climb at body
/// speed `u0` (m/s along body x): the hover linearisation drops the terms
/// ż = w − u0 θ (from Rᵀv) and ẇ = Λ3 + u0 q (from −ω × v), which this keeps.
/// Λ3 = −Kz [z, w, ∫z, θ, q − b5 w], q̇ = b5 (Λ3 + g θ). Not a thesis equation:
/// this project's derivation from Eq. (5.1)–(5.2) and the z error system of
/// Eq. (6.53)–(6.56) (`docs/model.md`, "Why the thesis prefilters lose the truth model").
pub fn climb_z_theta_matrix(kz: &[f64; 5], b5: f64, g: f64, u0: f64) -> nalgebra::Matrix5<f64> {
    // Λ3 as a row over (z, w, I, θ, q).
    let lam = [-kz[0], -kz[1] + kz[4] * b5, -kz[2], -kz[3], -kz[4]];
    let mut a = nalgebra::Matrix5::<f64>::zeros();
    a[(0, 1)] = 1.0;
    a[(0, 3)] = -u0;
    for j in 0..5 {
        a[(1, j)] = lam[j];
        a[(4, j)] = b5 * lam[j];
    }
    a[(1, 4)] += u0;
    a[(2, 0)] = 1.0;
    a[(3, 4)] = 1.0;
    a[(4, 3)] += b5 * g;
    a
}

/// Largest real part of the eigenvalues of [`climb_z_theta_matrix`]; NaN for
/// a non-finite `u0` (nalgebra's eigenvalue iteration would not terminate).
pub fn climb_spectral_abscissa(kz: &[f64; 5], b5: f64, g: f64, u0: f64) -> f64 {
    if !u0.is_finite() {
        return f64::NAN;
    }
    match climb_z_theta_matrix(kz, b5, g, u0).try_schur(f64::EPSILON, EIGEN_MAX_ITERATIONS) {
        Some(schur) => schur
            .complex_eigenvalues()
            .iter()
            .map(|c| c.re)
            .fold(f64::NEG_INFINITY, f64::max),
        None => f64::NAN,
    }
}

/// Iteration cap of the eigenvalue (Schur) solves: nalgebra's own default is no
/// limit, which a matrix of huge or denormal entries turned into a hang; converging
/// problems here take tens.
const EIGEN_MAX_ITERATIONS: usize = 10_000;

/// The smallest climb speed (m/s) in (0, 5] at which the z–θ loop loses
/// stability, by a scan and bisection; `None` if it stays stable (the
/// spectral abscissa of [`climb_z_theta_matrix`]; this project's analysis).
pub fn critical_climb_speed(kz: &[f64; 5], b5: f64, g: f64) -> Option<f64> {
    // A NaN abscissa (a failed eigenvalue iteration) is not reported as stable.
    let unstable = |u| {
        let sigma = climb_spectral_abscissa(kz, b5, g, u);
        sigma.is_nan() || sigma >= 0.0
    };
    if unstable(0.0) {
        return Some(0.0);
    }
    let mut lo = 0.0;
    let mut hi = None;
    for i in 1..=500 {
        let u = 0.01 * f64::from(i);
        if unstable(u) {
            hi = Some(u);
            break;
        }
        lo = u;
    }
    let mut hi = hi?;
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if unstable(mid) { hi = mid } else { lo = mid }
    }
    Some(0.5 * (lo + hi))
}
