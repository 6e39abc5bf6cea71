//! The nonlinear program every solver in dmoc works on.
//!
//! ```text
//!     minimize    f(x)                 x ∈ Rⁿ
//!     subject to  g_L ≤ g(x) ≤ g_U     g: Rⁿ → Rᵐ
//!                 x_L ≤ x    ≤ x_U
//! ```
//!
//! Bounds may be infinite (`f64::INFINITY`, `-f64::INFINITY`); an equality constraint has
//! `g_L = g_U`. The Lagrangian used for second derivatives is
//! `L(x, σ, λ) = σ f(x) + λᵀ g(x)` (Ipopt's convention; `σ` is the objective factor).
//!
//! A problem is described by capability:
//! - [`Nlp`] (required): dimensions, bounds, starting point, objective and gradient,
//!   constraints with a sparse Jacobian (structure once, values per call). Problems without
//!   constraints keep the defaults (`m = 0`).
//! - the optional exact Hessian of the Lagrangian, lower triangle
//!   ([`Nlp::hessian_structure`] returns `Some`). Without it the solvers use quasi-Newton.
//!
//! Small dense problems are easiest to write with the closure builder in [`builder`].
//! Evaluations are fallible: returning [`EvalError`] tells the solver that the point cannot be
//! evaluated (for example a simulation that does not converge); both solvers then back off.

pub mod builder;
mod check;
mod eval;
mod solution;
mod sparsity;
pub(crate) mod validate;

pub use builder::{DenseProblem, DenseProblemBuilder};
pub use check::{check_derivatives, CheckOptions, DerivativeReport, WorstEntry};
pub use eval::{EvalError, EvalResult};
pub use solution::{EvalCounts, IterCallback, IterInfo, Solution, Status, WarmStart};
pub use sparsity::Pattern;

/// A nonlinear program with a sparse Jacobian and an optional sparse exact Hessian.
///
/// All slices passed in are sized by the solver: `x` has length `n`, constraint outputs `m`,
/// Jacobian and Hessian values the number of entries of their patterns. Implementations may
/// cache work between calls with the same `x` (the calls take `&mut self`; compare `x` with
/// the cached point, as [`crate::objectives::cache::EvalCache`] does).
pub trait Nlp {
    /// Number of variables `n`.
    fn num_variables(&self) -> usize;

    /// Number of constraints `m` (default 0: unconstrained or bound-constrained only).
    fn num_constraints(&self) -> usize {
        0
    }

    /// Variable bounds `x_L`, `x_U` (infinite allowed). Default: free variables.
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(f64::NEG_INFINITY);
        upper.fill(f64::INFINITY);
    }

    /// Constraint bounds `g_L`, `g_U` (equal for equalities, infinite allowed).
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        debug_assert!(lower.is_empty() && upper.is_empty());
    }

    /// The starting point `x₀`.
    fn initial_point(&self, x: &mut [f64]);

    /// Objective value `f(x)`.
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64>;

    /// Objective gradient `∇f(x)` (dense, length `n`).
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]) -> EvalResult;

    /// Constraint values `g(x)` (length `m`).
    fn constraints(&mut self, _x: &[f64], g: &mut [f64]) -> EvalResult {
        debug_assert!(g.is_empty());
        Ok(())
    }

    /// Sparsity pattern of the constraint Jacobian `∂g/∂x` (rows index constraints, columns
    /// variables). Called once per solve.
    fn jacobian_structure(&self) -> Pattern {
        Pattern::empty(self.num_constraints(), self.num_variables())
    }

    /// Jacobian values in the order of [`Nlp::jacobian_structure`].
    fn jacobian_values(&mut self, _x: &[f64], values: &mut [f64]) -> EvalResult {
        debug_assert!(values.is_empty());
        Ok(())
    }

    /// Sparsity pattern of the lower triangle (`row ≥ col`) of `∇²ₓₓL`, or `None` when the
    /// problem provides no exact Hessian (the solvers then use quasi-Newton updates).
    fn hessian_structure(&self) -> Option<Pattern> {
        None
    }

    /// Values of the lower triangle of `σ∇²f(x) + Σᵢ λᵢ∇²gᵢ(x)` in the order of
    /// [`Nlp::hessian_structure`]. Only called when that returned `Some`.
    fn hessian_values(
        &mut self,
        _x: &[f64],
        _obj_factor: f64,
        _lambda: &[f64],
        _values: &mut [f64],
    ) -> EvalResult {
        Err(EvalError::new("this problem has no exact Hessian"))
    }
}

/// Bounds of a problem collected into vectors (a convenience for solvers and reports).
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    /// Lower variable bounds `x_L` (`n` entries; −∞ for none).
    pub x_lower: Vec<f64>,
    /// Upper variable bounds `x_U` (`n` entries; +∞ for none).
    pub x_upper: Vec<f64>,
    /// Lower constraint bounds `g_L` (`m` entries; −∞ for none, `g_L = g_U` for equalities).
    pub g_lower: Vec<f64>,
    /// Upper constraint bounds `g_U` (`m` entries; +∞ for none).
    pub g_upper: Vec<f64>,
}

impl Bounds {
    /// Query all bounds of `nlp`.
    pub fn of<P: Nlp + ?Sized>(nlp: &P) -> Self {
        let (n, m) = (nlp.num_variables(), nlp.num_constraints());
        let mut b = Bounds {
            x_lower: vec![0.0; n],
            x_upper: vec![0.0; n],
            g_lower: vec![0.0; m],
            g_upper: vec![0.0; m],
        };
        nlp.variable_bounds(&mut b.x_lower, &mut b.x_upper);
        nlp.constraint_bounds(&mut b.g_lower, &mut b.g_upper);
        b
    }

    /// Largest violation of `g_L ≤ g ≤ g_U` and `x_L ≤ x ≤ x_U` (0 when feasible).
    pub fn max_violation(&self, x: &[f64], g: &[f64]) -> f64 {
        let viol = |v: f64, lo: f64, up: f64| (lo - v).max(v - up).max(0.0);
        let vx = x
            .iter()
            .zip(self.x_lower.iter().zip(&self.x_upper))
            .map(|(&v, (&lo, &up))| viol(v, lo, up));
        let vg = g
            .iter()
            .zip(self.g_lower.iter().zip(&self.g_upper))
            .map(|(&v, (&lo, &up))| viol(v, lo, up));
        vx.chain(vg).fold(0.0, f64::max)
    }
}

/// Forwarding so that `&mut P` can be handed to a solver that takes ownership.
impl<P: Nlp + ?Sized> Nlp for &mut P {
    fn num_variables(&self) -> usize {
        (**self).num_variables()
    }
    fn num_constraints(&self) -> usize {
        (**self).num_constraints()
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        (**self).variable_bounds(lower, upper)
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        (**self).constraint_bounds(lower, upper)
    }
    fn initial_point(&self, x: &mut [f64]) {
        (**self).initial_point(x)
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        (**self).objective(x)
    }
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]) -> EvalResult {
        (**self).gradient(x, grad)
    }
    fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        (**self).constraints(x, g)
    }
    fn jacobian_structure(&self) -> Pattern {
        (**self).jacobian_structure()
    }
    fn jacobian_values(&mut self, x: &[f64], values: &mut [f64]) -> EvalResult {
        (**self).jacobian_values(x, values)
    }
    fn hessian_structure(&self) -> Option<Pattern> {
        (**self).hessian_structure()
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        obj_factor: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> EvalResult {
        (**self).hessian_values(x, obj_factor, lambda, values)
    }
}
