//! Damped BFGS update of a dense Hessian approximation (Powell, 1978).
//!
//! With the step `s = x₊ − x` and the change of the Lagrangian gradient
//! `y = ∇ₓL(x₊, λ₊) − ∇ₓL(x, λ₊)`, Powell's damping replaces `y` by
//!
//! ```text
//!     r = θy + (1 − θ)Bs,   θ = 1                          if sᵀy ≥ 0.2 sᵀBs,
//!                            θ = 0.8 sᵀBs / (sᵀBs − sᵀy)    otherwise,
//!     B₊ = B − (Bs)(Bs)ᵀ / sᵀBs + r rᵀ / sᵀr,
//! ```
//! so that `sᵀr ≥ 0.2 sᵀBs > 0` and `B₊` stays positive definite even where the Lagrangian
//! has negative curvature along `s`. Before the first update `B = I` is rescaled to
//! `(yᵀy / sᵀy)·I` when `sᵀy > 0` (Nocedal & Wright, eq. 6.20). Steps with a negligible
//! `sᵀBs` are skipped.

use nalgebra::DMatrix;

use super::qp::dot;

/// What an update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BfgsUpdate {
    /// Updated with damping factor `θ` (1 = plain BFGS).
    Updated { theta: f64 },
    /// Skipped (step too small).
    Skipped,
}

/// A quasi-Newton Hessian model updated by the driver after every accepted step
/// (this dense matrix, or the limited-memory one of [`super::lbfgs`]).
pub trait QuasiNewton {
    /// Apply the damped update for the step `s` and the change `y` of the Lagrangian's
    /// gradient.
    fn update(&mut self, s: &[f64], y: &[f64]) -> BfgsUpdate;
    /// Back to the initial matrix.
    fn reset(&mut self);
}

/// Damped BFGS matrix with its work vectors.
#[derive(Debug, Clone)]
pub struct DampedBfgs {
    pub b: DMatrix<f64>,
    bs: Vec<f64>,
    r: Vec<f64>,
    updates: usize,
}

impl DampedBfgs {
    pub fn new(n: usize) -> Self {
        DampedBfgs {
            b: DMatrix::identity(n, n),
            bs: vec![0.0; n],
            r: vec![0.0; n],
            updates: 0,
        }
    }
}

impl QuasiNewton for DampedBfgs {
    /// Back to the identity (and to the first-update scaling).
    fn reset(&mut self) {
        self.b.fill_with_identity();
        self.updates = 0;
    }

    /// Apply the damped update for the pair `(s, y)`.
    fn update(&mut self, s: &[f64], y: &[f64]) -> BfgsUpdate {
        let n = s.len();
        let sy = dot(s, y);
        if self.updates == 0 && sy > 0.0 {
            let yy = dot(y, y);
            self.b.fill_with_identity();
            self.b *= yy / sy;
        }
        for i in 0..n {
            self.bs[i] = (0..n).map(|k| self.b[(i, k)] * s[k]).sum();
        }
        let sbs = dot(s, &self.bs);
        let ss = dot(s, s);
        if sbs.is_nan() || sbs <= 1e-16 * ss.max(f64::MIN_POSITIVE) || ss == 0.0 {
            return BfgsUpdate::Skipped;
        }
        let theta = if sy >= 0.2 * sbs {
            1.0
        } else {
            0.8 * sbs / (sbs - sy)
        };
        for i in 0..n {
            self.r[i] = theta * y[i] + (1.0 - theta) * self.bs[i];
        }
        let sr = dot(s, &self.r);
        for j in 0..n {
            for i in 0..n {
                self.b[(i, j)] += self.r[i] * self.r[j] / sr - self.bs[i] * self.bs[j] / sbs;
            }
        }
        self.updates += 1;
        BfgsUpdate::Updated { theta }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn secant_condition_and_damping() {
        let mut b = DampedBfgs::new(2);
        // positive curvature: plain update, B₊s = y after the initial scaling
        let (s, y) = ([1.0, 0.5], [2.0, 0.7]);
        assert_eq!(b.update(&s, &y), BfgsUpdate::Updated { theta: 1.0 });
        let bs: Vec<f64> = (0..2)
            .map(|i| b.b[(i, 0)] * s[0] + b.b[(i, 1)] * s[1])
            .collect();
        assert!((bs[0] - y[0]).abs() < 1e-12 && (bs[1] - y[1]).abs() < 1e-12);
        // negative curvature: damped, and B stays positive definite
        let u = b.update(&[0.0, 1.0], &[0.0, -1.0]);
        assert!(matches!(u, BfgsUpdate::Updated { theta } if theta < 1.0));
        assert!(b.b.clone().cholesky().is_some());
        assert_eq!(b.update(&[0.0, 0.0], &[1.0, 1.0]), BfgsUpdate::Skipped);
    }
}
