//! The l1 exact penalty merit function and the line-search quantities built on it.
//!
//! ```text
//!     φ_ν(x) = f(x) + ν·v(x),    v(x) = Σᵢ max(0, g_Lᵢ − gᵢ(x), gᵢ(x) − g_Uᵢ)
//! ```
//! (bounds on `x` never enter: every iterate satisfies them). Along the SQP step `d` the
//! directional derivative is bounded by the model decrease
//!
//! ```text
//!     D(φ_ν; d) ≤ ∇fᵀd + ν·(v_lin(d) − v(x)),   v_lin(d) = Σᵢ max(0, g_Lᵢ − gᵢ − ∇gᵢᵀd, …)
//! ```
//! (`v_lin = 0` for a consistent QP; positive in elastic mode). For a QP step with
//! multipliers `λ` and a positive definite `B`, `D ≤ −dᵀBd − (ν − ‖λ‖_∞)·v(x)`, hence a
//! descent direction once `ν > ‖λ‖_∞` (Nocedal & Wright, Thm. 18.2). The penalty is
//! therefore raised to `ν* = 1.5‖λ‖_∞ + ν_δ` whenever `ν < 1.1‖λ‖_∞ + ν_δ`, and otherwise
//! moved halfway down towards `ν*` (Powell's non-monotone rule; `ν_δ = 1e-3`): a monotone
//! penalty inflated by the large multipliers of an early iterate makes the merit function
//! reject the (Maratos-affected) steps near the solution even with the correction below. A step length `α` is accepted when the Armijo condition
//! `φ_ν(x + αd) ≤ φ_ν(x) + η α D` holds (`η = 1e-4`, plus a rounding allowance of
//! `10ε·|φ_ν(x)|`).
//!
//! **Second-order correction** (against the Maratos effect): when the full step is rejected,
//! the QP is solved once more with the same Hessian and gradient and the constraint values
//! replaced by `g(x + d) − ∇gᵀd`, i.e. `g_L ≤ g(x + d) + ∇gᵀ(d̂ − d) ≤ g_U`; the corrected
//! step `d̂` is accepted if `φ_ν(x + d̂) ≤ φ_ν(x) + η D`. Otherwise the line search backtracks
//! along the original `d`.

/// l1 violation of `lo ≤ v ≤ up`.
pub fn l1_violation(v: &[f64], lo: &[f64], up: &[f64]) -> f64 {
    v.iter()
        .zip(lo.iter().zip(up))
        .map(|(&v, (&l, &u))| (l - v).max(v - u).max(0.0))
        .sum()
}

/// `φ_ν = f + ν·v`.
pub fn merit(f: f64, violation: f64, penalty: f64) -> f64 {
    f + penalty * violation
}

/// The model decrease `∇fᵀd + ν(v_lin − v)` (non-positive for a useful step).
pub fn model_derivative(grad_dot_d: f64, violation: f64, violation_lin: f64, penalty: f64) -> f64 {
    grad_dot_d + penalty * (violation_lin - violation)
}

/// Additive safety margin of the penalty update.
pub const PENALTY_DELTA: f64 = 1e-3;

/// Penalty update (Powell's rule with a single penalty): with the target
/// `ν* = 1.5‖λ‖_∞ + ν_δ`, raise `ν` to `ν*` when `ν < 1.1‖λ‖_∞ + ν_δ`, otherwise move it
/// halfway down towards `ν*`, so that a penalty inflated by the large multipliers of an
/// early iterate does not block the steps near the solution.
pub fn update_penalty(penalty: f64, lambda_max: f64) -> f64 {
    let target = 1.5 * lambda_max + PENALTY_DELTA;
    if penalty < 1.1 * lambda_max + PENALTY_DELTA {
        target
    } else {
        target.max(0.5 * (penalty + target))
    }
}

/// Armijo test with a rounding allowance.
pub fn armijo(phi0: f64, phi: f64, alpha: f64, derivative: f64, eta: f64) -> bool {
    phi <= phi0 + eta * alpha * derivative.min(0.0) + 10.0 * f64::EPSILON * phi0.abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn violation_and_penalty() {
        let inf = f64::INFINITY;
        let v = l1_violation(&[0.0, 5.0, 2.0], &[1.0, -inf, 2.0], &[2.0, 3.0, 2.0]);
        assert_eq!(v, 3.0);
        assert!((update_penalty(10.0, 2.0) - 0.5 * (10.0 + 3.001)).abs() < 1e-12);
        assert!((update_penalty(2.0, 2.0) - 3.001).abs() < 1e-12);
        assert!((update_penalty(3.1, 2.0) - 3.0505).abs() < 1e-12);
        assert!((update_penalty(1.0, 2.0) - 3.001).abs() < 1e-12);
        assert!(armijo(1.0, 0.9, 1.0, -1.0, 1e-4));
        assert!(!armijo(1.0, 1.0, 1.0, -1.0, 1e-4));
    }
}
