//! Continuous algebraic Riccati equation AᵀP + PA − P B R⁻¹ Bᵀ P + Q = 0 for the
//! small LQI designs of Sec. 6.3 (n ≤ 10). No well-kept Rust crate solves it, so
//! this is a small solver on nalgebra: the matrix sign function of the
//! Hamiltonian (Newton iteration with determinant scaling) gives the stabilising
//! solution, and Newton–Kleinman steps polish it to round-off. Checked against
//! `scipy.linalg.solve_continuous_are` in the Python tests.

use nalgebra::DMatrix;

use crate::error::{CoreError, CoreResult};

fn fail(message: &str) -> CoreError {
    CoreError::config("riccati", message.to_string())
}

/// Solve the CARE for P (symmetric, stabilising). `r` must be positive definite.
pub fn solve_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> CoreResult<DMatrix<f64>> {
    let n = a.nrows();
    if a.ncols() != n
        || b.nrows() != n
        || q.shape() != (n, n)
        || r.nrows() != b.ncols()
        || r.ncols() != b.ncols()
    {
        return Err(fail("inconsistent matrix shapes"));
    }
    let r_inv = r
        .clone()
        .try_inverse()
        .ok_or_else(|| fail("R is singular"))?;
    let s = b * &r_inv * b.transpose();
    // Hamiltonian H = [[A, −S], [−Q, −Aᵀ]].
    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&s));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    // Matrix sign function by the scaled Newton iteration Z ← (cZ + (cZ)⁻¹)/2.
    let mut z = h;
    let mut converged = false;
    for _ in 0..100 {
        let det = z.determinant().abs();
        let c = if det > 0.0 && det.is_finite() {
            det.powf(-1.0 / (2.0 * n as f64))
        } else {
            1.0
        };
        let zc = &z * c;
        let inv = zc
            .clone()
            .try_inverse()
            .ok_or_else(|| fail("Hamiltonian has eigenvalues on the imaginary axis"))?;
        let next = (zc + inv) * 0.5;
        let delta = (&next - &z).norm();
        let scale = next.norm();
        z = next;
        if delta <= 1e-13 * scale {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(fail("sign iteration did not converge"));
    }
    let id = DMatrix::<f64>::identity(n, n);
    let w11 = z.view((0, 0), (n, n)).into_owned();
    let w12 = z.view((0, n), (n, n)).into_owned();
    let w21 = z.view((n, 0), (n, n)).into_owned();
    let w22 = z.view((n, n), (n, n)).into_owned();
    // [W12; W22 + I] P = −[W11 + I; W21] in the least-squares sense.
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n)).copy_from(&w12);
    lhs.view_mut((n, 0), (n, n)).copy_from(&(w22 + &id));
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n)).copy_from(&(-(w11 + &id)));
    rhs.view_mut((n, 0), (n, n)).copy_from(&(-w21));
    let p = crate::normal_form::svd(lhs, true, true)
        .ok_or_else(|| fail("the SVD of the sign function's columns did not converge"))?
        .solve(&rhs, 1e-14)
        .map_err(fail)?;
    let mut p = (&p + p.transpose()) * 0.5;
    // Newton–Kleinman refinement: solve the Lyapunov equation of the closed loop.
    for _ in 0..3 {
        let k = &r_inv * b.transpose() * &p;
        let acl = a - b * &k;
        let rhs = -(q + k.transpose() * r * &k);
        p = solve_lyapunov(&acl, &rhs)?;
    }
    // Extreme but finite inputs (e.g. a pitch constant b5 of 1e-89) can overflow.
    if !p.iter().all(|v| v.is_finite()) {
        return Err(fail("no finite solution (the system's scales overflow)"));
    }
    Ok(p)
}

/// Solve Aᵀ P + P A = C for P (Kronecker form; fine for n ≤ 10).
pub fn solve_lyapunov(a: &DMatrix<f64>, c: &DMatrix<f64>) -> CoreResult<DMatrix<f64>> {
    let n = a.nrows();
    let id = DMatrix::<f64>::identity(n, n);
    // vec(AᵀP + PA) = (I ⊗ Aᵀ + Aᵀ ⊗ I) vec(P) (column-major vec).
    let m = id.kronecker(&a.transpose()) + a.transpose().kronecker(&id);
    let rhs = DMatrix::from_column_slice(n * n, 1, c.as_slice());
    let sol = m
        .lu()
        .solve(&rhs)
        .ok_or_else(|| fail("singular Lyapunov operator"))?;
    let p = DMatrix::from_column_slice(n, n, sol.as_slice());
    Ok((&p + p.transpose()) * 0.5)
}

/// LQR gain K = R⁻¹ Bᵀ P minimising the cost of Eq. (6.33) (and its y, z, φ
/// analogues) for the single-input systems of Sec. 6.3.
pub fn lqr_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: f64,
) -> CoreResult<DMatrix<f64>> {
    let rm = DMatrix::from_element(1, 1, r);
    let p = solve_care(a, b, q, &rm)?;
    Ok(b.transpose() * p / r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_integrator_has_known_solution() {
        // ẍ = u, Q = I, R = 1: P = [[√3, 1], [1, √3]], K = [1, √3].
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let k = lqr_gain(&a, &b, &q, 1.0).expect("solvable");
        assert!(
            (k[(0, 0)] - 1.0).abs() < 1e-13 && (k[(0, 1)] - 3f64.sqrt()).abs() < 1e-13,
            "{k}"
        );
    }
}
