//! Output selection (Sec. 6.1) and the normal form of the linear CDM (Sec. 6.2).

use nalgebra::{Matrix2, SMatrix};

use crate::cdm::{Matrix12, Matrix12x6, linear_cdm};
use crate::dynamics::STATE_NAMES;
use crate::error::{CoreError, CoreResult};
use crate::params::VehicleParams;

/// Relative degrees, decoupling matrix and internal dynamics of four outputs
/// `y_i = x[outputs[i]]` of the linear CDM (Eq. 6.1–6.4).
#[derive(Debug, Clone, PartialEq)]
pub struct OutputSelection {
    /// State indices of the outputs.
    pub outputs: [usize; 4],
    /// Relative degree r_i of each output (Eq. 6.2); `None` if C_i A^k B = 0 for all k < 12.
    pub relative_degrees: [Option<usize>; 4],
    /// Decoupling matrix D with rows C_i A^{r_i − 1} B (Eq. 6.3).
    pub decoupling: SMatrix<f64, 4, 6>,
    /// Singular values of D, descending.
    pub singular_values: [f64; 4],
    /// Numerical rank of D (singular values above 1e-10 of the largest).
    pub rank: usize,
    /// Dimension of the internal dynamics, 12 − Σ r_i, when rank D = 4.
    pub internal_dim: Option<usize>,
}

impl OutputSelection {
    /// Output names, e.g. `["x", "y", "z", "phi"]`.
    pub fn names(&self) -> [&'static str; 4] {
        self.outputs.map(|k| STATE_NAMES[k])
    }
}

/// The six output choices the thesis examines (Sec. 6.1, cases 1–6).
pub const THESIS_CASES: [[usize; 4]; 6] = [
    [0, 1, 2, 3], // x y z φ
    [0, 1, 2, 4], // x y z θ
    [0, 1, 2, 5], // x y z ψ
    [0, 3, 4, 5], // x φ θ ψ
    [1, 3, 4, 5], // y φ θ ψ
    [2, 3, 4, 5], // z φ θ ψ
];

/// Relative degrees, decoupling matrix and rank for outputs `outputs` (state
/// indices) of the linear CDM (A, B). Eq. (6.2)–(6.4).
pub fn output_selection(a: &Matrix12, b: &Matrix12x6, outputs: [usize; 4]) -> OutputSelection {
    let b_scale = b.amax().max(f64::MIN_POSITIVE);
    let a_scale = a.amax().max(1.0);
    let mut relative_degrees = [None; 4];
    let mut decoupling = SMatrix::<f64, 4, 6>::zeros();
    for (i, &k) in outputs.iter().enumerate() {
        // Row C_i A^{r-1}, starting from the unit row e_k.
        let mut row = SMatrix::<f64, 1, 12>::zeros();
        row[k] = 1.0;
        for r in 1..=12 {
            let crb = row * b;
            let tol = 1e-12 * b_scale * a_scale.powi(r as i32 - 1);
            if crb.amax() > tol {
                relative_degrees[i] = Some(r);
                decoupling.set_row(i, &crb);
                break;
            }
            row *= a;
        }
    }
    let sv = svd(decoupling, false, false).map_or([f64::NAN; 4], |s| {
        let v = s.singular_values;
        [v[0], v[1], v[2], v[3]]
    });
    let mut singular_values = sv;
    singular_values.sort_by(|x, y| y.total_cmp(x));
    let rank = singular_values
        .iter()
        .filter(|&&s| s > 1e-10 * singular_values[0])
        .count();
    let internal_dim = (rank == 4)
        .then(|| {
            relative_degrees
                .iter()
                .map(|r| r.unwrap_or(12))
                .sum::<usize>()
        })
        .map(|sum| 12usize.saturating_sub(sum));
    OutputSelection {
        outputs,
        relative_degrees,
        decoupling,
        singular_values,
        rank,
        internal_dim,
    }
}

/// The normal form of Sec. 6.2 for outputs (x, y, z, φ).
#[derive(Debug, Clone, PartialEq)]
pub struct NormalForm {
    /// G1 = [B1; B6; B3; B4] (Eq. 6.10): rows of B for u̇, ṙ, ẇ, ṗ.
    pub g1: SMatrix<f64, 4, 6>,
    /// Moore–Penrose pseudo-inverse G1⁺ (Eq. 6.11).
    pub g1_pinv: SMatrix<f64, 6, 4>,
    /// Orthonormal basis of the null space of G1 (G1 G2 = 0, Eq. 6.11).
    pub g2: SMatrix<f64, 6, 2>,
    /// Rows B1 G1⁺, B6 G1⁺, B3 G1⁺, B4 G1⁺, B5 G1⁺ (Eq. 6.14).
    pub products: SMatrix<f64, 5, 4>,
    /// b5 = (B5 G1⁺)_3 (Eq. 6.14), in 1/m: q̇ = b5 (ẇ + g θ) in the normal form
    /// (Eq. 6.15, 6.21); 77.3034 /m for the nominal vehicle.
    pub b5: f64,
    /// B5 B3⁺ of the internal-dynamics coordinate η = q − B5 B3⁺ w (Eq. 6.16).
    pub b5_b3_pinv: f64,
    /// Zero dynamics matrix [[0, 1], [b5 g, 0]] of (θ, η) (Eq. 6.19–6.20).
    pub a_zero: Matrix2<f64>,
    /// Its eigenvalues (real parts, imaginary parts).
    pub zero_eigenvalues: [(f64, f64); 2],
}

/// Normal form of the linear CDM of `p` at carrier ω0 (Sec. 6.2, Eq. 6.7–6.20).
pub fn normal_form(p: &VehicleParams, carrier_rad_s: f64) -> NormalForm {
    let (_, b) = linear_cdm(p, carrier_rad_s);
    let row = |k: usize| b.row(k).into_owned();
    let (b1, b3, b4, b5, b6) = (row(6), row(8), row(9), row(10), row(11));
    let mut g1 = SMatrix::<f64, 4, 6>::zeros();
    for (i, r) in [&b1, &b6, &b3, &b4].into_iter().enumerate() {
        g1.set_row(i, r);
    }
    // (A failed decomposition leaves zeros, which `NormalForm::check` refuses.)
    let g1_pinv = svd(g1, true, true)
        .and_then(|s| s.pseudo_inverse(1e-14 * g1.amax()).ok())
        .unwrap_or_else(SMatrix::zeros);
    // Null space of G1: the range of the projector I − G1⁺ G1 (rank 2).
    let projector = SMatrix::<f64, 6, 6>::identity() - g1_pinv * g1;
    let mut g2 = SMatrix::<f64, 6, 2>::zeros();
    if let Some(svd) = svd(projector, true, false)
        && let Some(u) = svd.u
    {
        let mut order: Vec<usize> = (0..6).collect();
        order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
        for (c, &i) in order.iter().take(2).enumerate() {
            g2.set_column(c, &u.column(i));
        }
    }
    let mut products = SMatrix::<f64, 5, 4>::zeros();
    for (i, r) in [&b1, &b6, &b3, &b4, &b5].into_iter().enumerate() {
        products.set_row(i, &(r * g1_pinv));
    }
    let b5_value = products[(4, 2)];
    let b5_b3_pinv = (b5 * b3.transpose())[0] / b3.norm_squared();
    let a_zero = Matrix2::new(0.0, 1.0, b5_value * p.gravity_m_s2, 0.0);
    // [[0, 1], [b5 g, 0]] has eigenvalues ±√(b5 g) (±i√(−b5 g) if negative): in
    // closed form, not by an iteration that non-finite entries would stall.
    let k = b5_value * p.gravity_m_s2;
    let root = k.abs().sqrt();
    let zero_eigenvalues = if k >= 0.0 {
        [(root, 0.0), (-root, 0.0)]
    } else {
        [(0.0, root), (0.0, -root)]
    };
    NormalForm {
        g1,
        g1_pinv,
        g2,
        products,
        b5: b5_value,
        b5_b3_pinv,
        a_zero,
        zero_eigenvalues,
    }
}

impl NormalForm {
    /// Whether the normal form exists: parameters valid one by one can still leave
    /// G1 (Eq. 6.10) without rank 4 (no drag at all: `cd_scale` = 1e-300), or its
    /// pseudo-inverse can overflow. `what` names the model in the error.
    pub fn check(&self, what: &str) -> CoreResult<()> {
        let finite = self
            .g1_pinv
            .iter()
            .chain(&self.products)
            .all(|v| v.is_finite())
            && self.b5_b3_pinv.is_finite();
        if finite && self.g1_pinv.amax() > 0.0 {
            return Ok(());
        }
        Err(CoreError::config(
            what,
            format!(
                "these parameters give no normal form: G1 (Eq. 6.10) is singular or its \
                 pseudo-inverse overflows (B5 B3+ = {}); check the lift and drag scales",
                crate::error::show(self.b5_b3_pinv)
            ),
        ))
    }
}

/// b5 in closed form (1/m): −(m/J_yy)(Δx_R + (CL/CD cos α + sin α) x_cp)
/// (model-notes; Eq. 6.14 with Eq. 4.38). Valid for symmetric roots
/// (Δx_R = Δx_L, Δz = 0), which the formula assumes.
pub fn b5_closed_form(p: &VehicleParams) -> f64 {
    let (sa, ca) = p.alpha_rad().sin_cos();
    let ratio = p.lift_coefficient() / p.drag_coefficient();
    -(p.mass_kg / p.inertia_yy_kg_m2) * (p.root_dx_right_m + (ratio * ca + sa) * p.x_cp_m())
}

/// Most implicit-shift sweeps an SVD of these small matrices may take: nalgebra's
/// own `svd` iterates without limit, and entries near the subnormal range (which
/// valid but extreme parameters give) can keep it from converging.
const SVD_MAX_ITERATIONS: usize = 10_000;

/// `m`'s SVD with nalgebra's default tolerance (as `Matrix::svd`), or None if it
/// does not converge within [`SVD_MAX_ITERATIONS`].
pub(crate) fn svd<R: nalgebra::DimMin<C>, C: nalgebra::Dim>(
    m: nalgebra::OMatrix<f64, R, C>,
    compute_u: bool,
    compute_v: bool,
) -> Option<nalgebra::SVD<f64, R, C>>
where
    nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<R, C>
        + nalgebra::allocator::Allocator<C>
        + nalgebra::allocator::Allocator<R>
        + nalgebra::allocator::Allocator<nalgebra::DimDiff<nalgebra::DimMinimum<R, C>, nalgebra::U1>>
        + nalgebra::allocator::Allocator<nalgebra::DimMinimum<R, C>, C>
        + nalgebra::allocator::Allocator<R, nalgebra::DimMinimum<R, C>>
        + nalgebra::allocator::Allocator<nalgebra::DimMinimum<R, C>>,
    nalgebra::DimMinimum<R, C>: nalgebra::DimSub<nalgebra::U1>,
{
    nalgebra::SVD::try_new(
        m,
        compute_u,
        compute_v,
        5.0 * f64::EPSILON,
        SVD_MAX_ITERATIONS,
    )
}
