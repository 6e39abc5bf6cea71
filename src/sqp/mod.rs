//! Built-in line-search SQP solver, dense or sparse.
//!
//! Solves the NLP of [`crate::nlp`] (`min f(x)` s.t. `g_L ≤ g(x) ≤ g_U`, `x_L ≤ x ≤ x_U`).
//!
//! **Two paths, one driver.** The iteration below (`driver.rs`) runs on one of two linear
//! algebra back ends, chosen automatically ([`SqpOptions::linear_algebra`] = `auto`) and
//! named in the solution's message (`… [dense path]` / `… [sparse path]`):
//! - *dense* (`dense.rs`): `n × n` Hessian and `n × m` Jacobian, the Goldfarb–Idnani QP
//!   warm-started from the previous working set, with the exact Hessian or a dense damped
//!   BFGS matrix; for small problems (`n ≤` [`SqpOptions::max_dense_variables`],
//!   `m ≤` [`SqpOptions::max_dense_constraints`]);
//! - *sparse* (`sparse.rs`): the exact Hessian (or limited-memory BFGS, `lbfgs`) and the
//!   Jacobian in triplet form, every QP solved by a primal-dual interior-point method
//!   (`ipqp`) on the sparse KKT matrix, factored by faer's sparse LDLᵀ with an inertia
//!   check (`kkt`).
//!
//! **Memory.** Before any numeric work the solver estimates the memory of its matrices —
//! dense: the `n²`, `n·m` and elastic `(n + 2m)²` matrices; sparse: the KKT factor size from
//! the symbolic analysis — and refuses the solve when the estimate exceeds
//! [`SqpOptions::memory_budget_mb`] (default 4096 MiB), naming both numbers.
//!
//! **Iteration.** At the iterate `x` (always inside the bounds) with multiplier estimates `λ`
//! the step `d` solves the QP (module `qp`)
//!
//! ```text
//!     minimize    ½ dᵀH d + ∇f(x)ᵀd
//!     subject to  g_L − g(x) ≤ ∇g(x)ᵀd ≤ g_U − g(x)
//!                 x_L − x    ≤ d       ≤ x_U − x
//! ```
//! warm-started from the previous active set. `H` is the exact `∇²ₓₓL(x, λ) = ∇²f +
//! Σλᵢ∇²gᵢ` shifted by `τI` until it is positive definite (module `hessian`) when the problem
//! provides second derivatives and [`SqpOptions::hessian`] is `Exact` (dense path; the
//! sparse path convexifies by the inertia of the KKT matrix instead, module `sparse.rs`),
//! otherwise the damped BFGS matrix of module `bfgs`. The QP multipliers become the new `λ` (full step in the
//! multipliers). The step length `α` comes from a backtracking line search on the l1 merit
//! function `φ_ν = f + ν·v(x)` with a second-order correction (module `mod@merit`).
//!
//! **Elastic mode.** When the linearized constraints are inconsistent (the QP is infeasible)
//! the step solves instead the always-feasible elastic QP
//!
//! ```text
//!     minimize    ½ dᵀH d + ∇fᵀd + ν Σᵢ(pᵢ + qᵢ) + ½ε‖(p, q)‖²
//!     subject to  g_L − g ≤ ∇gᵀd + p − q ≤ g_U − g,   p, q ≥ 0,   x_L − x ≤ d ≤ x_U − x
//! ```
//! (Fletcher's Sl1QP without trust region; the tiny `ε = 1e-6·max(1, maxᵢ Hᵢᵢ)` keeps the QP
//! strictly convex). Steering: while the step removes less than 10 % of the violation of the
//! linearization (`v(x) − v_lin(d) < 0.1·v(x)`), `ν` is multiplied by 10, up to
//! `ν_max = penalty_max·max(1, ‖∇f(x₀)‖_∞)` ([`SqpOptions::penalty_max`]). At `ν = ν_max`,
//! a violated point where the linearization admits no reduction of `v`
//! (`v − v_lin ≤ 1e-9·max(1, v)`) and the step is negligible (`‖d‖_∞ ≤ 1e-8(1 + ‖x‖_∞)`, or
//! this persists for 5 iterations), or where the line search makes no progress, is a
//! stationary point of the infeasibility: the solve ends with [`Status::Infeasible`](crate::nlp::Status::Infeasible).
//!
//! **Termination** (scaled as in Ipopt, `s_max = 100`): with the QP multipliers `(λ, z_L,
//! z_U)` at the current `x`,
//!
//! ```text
//!     primal:          max violation of bounds and constraints        ≤ constr_viol_tol
//!     stationarity:    ‖∇f + ∇gλ − z_L + z_U‖_∞ / s_d                 ≤ tol
//!     complementarity: max |multiplier · distance to its bound| / s_c  ≤ compl_tol
//!     s_d = max(s_max, (‖λ‖₁ + ‖z‖₁)/(m + 2n)) / s_max,  s_c = max(s_max, ‖z‖₁/2n) / s_max
//! ```
//! → [`Status::Optimal`](crate::nlp::Status::Optimal); the same with [`SqpOptions::acceptable_tol`] for all three →
//! [`Status::Acceptable`](crate::nlp::Status::Acceptable) when the line search or the QP fails. Limits on iterations,
//! objective evaluations and wall time end with [`Status::MaxIterations`](crate::nlp::Status::MaxIterations).
//!
//! **Robustness** (as in the Ipopt driver): problem data are validated first; a callback
//! panic or a NaN/∞ output is an [`Error`] naming the callback ([`Error::CallbackPanic`],
//! [`Error::NonFinite`]); an [`crate::nlp::EvalError`] shortens the line-search step, or ends
//! the solve with [`Status::EvaluationError`](crate::nlp::Status::EvaluationError) if the point where it happens cannot be
//! avoided. All matrices and vectors are allocated once per solve; the QP solvers check the
//! wall-time limit too.

pub(crate) mod bfgs;
mod dense;
mod driver;
mod eval;
pub(crate) mod hessian;
pub(crate) mod ipqp;
pub(crate) mod kkt;
pub(crate) mod lbfgs;
pub(crate) mod merit;
pub mod options;
pub(crate) mod qp;
mod sparse;
#[cfg(test)]
mod tests;

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::nlp::validate::{check_problem, CheckedProblem};
use crate::nlp::{IterCallback, Nlp, Solution, WarmStart};
use driver::{Backend, Driver};
use eval::Evaluator;
pub use options::{SqpHessian, SqpLinearAlgebra, SqpOptions};

/// The SQP solver with its options.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SqpSolver {
    /// The options of every solve (checked when a solve starts).
    pub options: SqpOptions,
}

const MIB: f64 = 1024.0 * 1024.0;

impl SqpSolver {
    /// The solver with `options`.
    pub fn new(options: SqpOptions) -> Self {
        SqpSolver { options }
    }

    /// Solve from the problem's own starting point.
    pub fn solve<P: Nlp + ?Sized>(&self, nlp: &mut P) -> Result<Solution, Error> {
        self.solve_with(nlp, None, None)
    }

    /// Solve with an optional warm start (primal point, and constraint multipliers used for
    /// the first exact Hessian) and an optional per-iteration callback that can stop the
    /// solve. Same contract as [`crate::ipopt::IpoptSolver::solve_with`].
    pub fn solve_with<'a, P: Nlp + ?Sized>(
        &self,
        nlp: &'a mut P,
        warm: Option<&'a WarmStart>,
        callback: Option<IterCallback<'a>>,
    ) -> Result<Solution, Error> {
        let start = Instant::now();
        let o = &self.options;
        o.validate()?;
        let (n, m) = (nlp.num_variables(), nlp.num_constraints());
        if n == 0 {
            return Err(Error::InvalidProblem("the problem has no variables".into()));
        }
        let wants_hessian = o.hessian == SqpHessian::Exact;
        let bfgs = !wants_hessian || nlp.hessian_structure().is_none();
        let budget = o.memory_budget_mb * MIB;
        let dense_est = dense::memory_bytes(n, m, bfgs);
        let sparse = match o.linear_algebra {
            SqpLinearAlgebra::Dense => false,
            SqpLinearAlgebra::Sparse => true,
            // the same size rule for the exact Hessian and BFGS: the dense BFGS model is the
            // stronger one, but its O(n³) factor and QP per iteration lose to limited-memory
            // BFGS already at n ≈ 200 (measured on CUTE files, see `SqpOptions::max_dense_variables`)
            SqpLinearAlgebra::Auto => n > o.max_dense_variables || m > o.max_dense_constraints,
        };
        // the dense estimate needs no pattern: refuse a hopeless dense solve at once
        if !sparse {
            let est = dense_est;
            if est > budget {
                return Err(too_large("dense", n, m, est, o.memory_budget_mb, bfgs));
            }
        }
        let CheckedProblem {
            bounds,
            jacobian: jac,
            hessian: hess,
            x0: mut x,
        } = check_problem(nlp, wants_hessian, warm)?;
        let mut lam = vec![0.0; m];
        if let Some(l) = warm.and_then(|w| w.constraint_multipliers.as_ref()) {
            if l.len() != m {
                return Err(Error::Dimension {
                    what: "warm-start constraint multipliers".into(),
                    expected: m,
                    got: l.len(),
                });
            }
            lam.copy_from_slice(l);
        }
        if let Some(i) = lam.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                callback: "warm-start multipliers",
                index: i,
                value: lam[i],
            });
        }
        for j in 0..n {
            x[j] = x[j].clamp(bounds.x_lower[j], bounds.x_upper[j]);
        }
        let exact = hess.is_some();
        if sparse {
            let mut be = sparse::Sparse::analyze(n, m, &jac, hess.as_ref(), o.lbfgs_memory)
                .map_err(|e| {
                    Error::InvalidProblem(format!(
                        "sparse analysis of the KKT matrix failed: {}",
                        e.0
                    ))
                })?;
            let est = be.memory_bytes();
            if est > budget {
                return Err(too_large("sparse", n, m, est, o.memory_budget_mb, false));
            }
            be.allocate().map_err(|e| Error::InvalidProblem(e.0))?;
            let ev = Evaluator::new(nlp, jac, hess);
            finish(
                Driver::new(o, start, ev, bounds, be, x, lam),
                callback,
                start,
            )
        } else {
            let be = dense::Dense::new(n, m, exact, &bounds);
            let ev = Evaluator::new(nlp, jac, hess);
            finish(
                Driver::new(o, start, ev, bounds, be, x, lam),
                callback,
                start,
            )
        }
    }
}

fn too_large(path: &str, n: usize, m: usize, est: f64, budget_mb: f64, bfgs: bool) -> Error {
    Error::InvalidProblem(format!(
        "too large for the SQP solver's memory budget: the {path} path needs an estimated \
         {:.0} MiB for {n} variables and {m} constraints{}, more than memory_budget_mb = \
         {budget_mb} MiB; raise memory_budget_mb or use Ipopt",
        est / MIB,
        if bfgs {
            " (damped BFGS keeps a dense n × n matrix on the dense path; linear_algebra=sparse \
             uses limited-memory BFGS)"
        } else {
            ""
        }
    ))
}

/// Run the driver and collect the solution.
fn finish<'a, P: Nlp + ?Sized, B: Backend>(
    mut drv: Driver<'a, '_, P, B>,
    callback: Option<IterCallback<'a>>,
    start: Instant,
) -> Result<Solution, Error> {
    let (status, message) = drv.run(callback)?;
    let message = format!(
        "{message} [{} path{}]",
        drv.backend.path(),
        drv.backend.details()
    );
    if drv.print_level() > 0 {
        eprintln!("sqp: {status}: {message}");
    }
    // multipliers of the last QP (solved at x itself, or at the previous iterate when the
    // solve ended before the next QP)
    let lam_out = if drv.have_qp_multipliers {
        std::mem::take(&mut drv.lam_qp)
    } else {
        std::mem::take(&mut drv.lam)
    };
    let constraint_violation = drv.bounds().max_violation(&drv.x, &drv.g);
    Ok(Solution {
        status,
        objective: drv.f,
        constraint_violation,
        x: std::mem::take(&mut drv.x),
        constraints: std::mem::take(&mut drv.g),
        constraint_multipliers: lam_out,
        lower_bound_multipliers: std::mem::take(&mut drv.zl),
        upper_bound_multipliers: std::mem::take(&mut drv.zu),
        iterations: drv.iter,
        evaluations: drv.ev.counts,
        time_s: start.elapsed().as_secs_f64(),
        message,
    })
}
