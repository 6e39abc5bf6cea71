//! Making the QP Hessian positive definite, and its Cholesky factor.
//!
//! The dual QP method needs `H ≻ 0`. With the exact Hessian `W = ∇²ₓₓL(x, λ)` the solver
//! factors `H = W + τI` with the smallest `τ` of the sequence `0, τ₀, 10τ₀, 100τ₀, …` for which
//! the Cholesky factorization succeeds with pivots `L_jj² ≥ δ·s` (`s = max(1, maxᵢ|Wᵢᵢ|)`,
//! `δ = 1e-10`), where `τ₀ = max(τ_min·s, τ_prev/4)` reuses the shift of the previous
//! iteration (`τ_min = 1e-4`), so indefinite regions do not restart the search from scratch.
//! This is the classical modified-Newton regularization (Nocedal & Wright, Alg. 3.3): it
//! convexifies in the *full* space, which is more than SQP needs (positive curvature on the
//! null space of the active constraints), so convergence on problems whose Lagrangian is
//! indefinite only off that null space becomes linear instead of quadratic. A BFGS matrix is
//! positive definite by construction and factors with `τ = 0`.

use nalgebra::DMatrix;

/// Relative pivot threshold of the factorization.
const PIVOT_REL: f64 = 1e-10;

/// In-place Cholesky of the symmetric `a` (lower triangle read and overwritten by `L`, upper
/// triangle zeroed). `false` when a pivot falls below `min_pivot`.
pub fn cholesky_in_place(a: &mut DMatrix<f64>, min_pivot: f64) -> bool {
    let n = a.nrows();
    for j in 0..n {
        let mut djj = a[(j, j)];
        for k in 0..j {
            djj -= a[(j, k)] * a[(j, k)];
        }
        if djj.is_nan() || djj <= min_pivot {
            return false;
        }
        let ljj = djj.sqrt();
        a[(j, j)] = ljj;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / ljj;
        }
        for i in 0..j {
            a[(i, j)] = 0.0;
        }
    }
    true
}

/// Remembers the last shift between iterations.
#[derive(Debug, Clone, Default)]
pub struct Regularization {
    /// Shift used in the last successful factorization.
    pub last_tau: f64,
}

impl Regularization {
    /// Factor `h + τI` into `factor` (lower Cholesky factor) and return `τ`; `None` when even
    /// `τ = 1e20·s` fails (a non-finite matrix).
    pub fn factor(&mut self, h: &DMatrix<f64>, factor: &mut DMatrix<f64>) -> Option<f64> {
        let n = h.nrows();
        let s = (0..n).map(|i| h[(i, i)].abs()).fold(1.0, f64::max);
        let min_pivot = PIVOT_REL * s;
        let mut tau = 0.0;
        let mut next = (1e-4 * s).max(self.last_tau / 4.0);
        loop {
            factor.copy_from(h);
            for i in 0..n {
                factor[(i, i)] += tau;
            }
            if cholesky_in_place(factor, min_pivot) {
                self.last_tau = tau;
                return Some(tau);
            }
            if tau > 1e20 * s {
                return None;
            }
            tau = next;
            next *= 10.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pd_matrix_is_factored_without_shift() {
        let h = DMatrix::from_row_slice(2, 2, &[4.0, 2.0, 2.0, 3.0]);
        let mut f = DMatrix::zeros(2, 2);
        let tau = Regularization::default().factor(&h, &mut f).unwrap();
        assert_eq!(tau, 0.0);
        let back = &f * f.transpose();
        assert!((back - h).norm() < 1e-14);
    }

    #[test]
    fn indefinite_matrix_gets_a_shift() {
        let h = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -2.0]);
        let mut f = DMatrix::zeros(2, 2);
        let tau = Regularization::default().factor(&h, &mut f).unwrap();
        assert!(tau > 2.0 && tau < 30.0, "{tau}");
        let back = &f * f.transpose();
        let shifted = &h + DMatrix::identity(2, 2) * tau;
        assert!((back - shifted).norm() < 1e-12);
    }
}
