//! Built-in dense line-search SQP solver.
//!
//! Solves the NLP of [`crate::nlp`] (`min f(x)` s.t. `g_L ≤ g(x) ≤ g_U`, `x_L ≤ x ≤ x_U`)
//! with dense linear algebra, for problems up to a few hundred variables (larger ones up to
//! [`SqpOptions::max_dense_variables`] work but slowly; beyond that the solve is refused).
//!
//! **Iteration.** At the iterate `x` (always inside the bounds) with multiplier estimates `λ`
//! the step `d` solves the QP (module [`qp`])
//!
//! ```text
//!     minimize    ½ dᵀH d + ∇f(x)ᵀd
//!     subject to  g_L − g(x) ≤ ∇g(x)ᵀd ≤ g_U − g(x)
//!                 x_L − x    ≤ d       ≤ x_U − x
//! ```
//! warm-started from the previous active set. `H` is the exact `∇²ₓₓL(x, λ) = ∇²f +
//! Σλᵢ∇²gᵢ` shifted by `τI` until it is positive definite (module [`hessian`]) when the problem
//! provides second derivatives and [`SqpOptions::hessian`] is `Exact`, otherwise the damped
//! BFGS matrix of module [`bfgs`]. The QP multipliers become the new `λ` (full step in the
//! multipliers). The step length `α` comes from a backtracking line search on the l1 merit
//! function `φ_ν = f + ν·v(x)` with a second-order correction (module [`mod@merit`]).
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
//! stationary point of the infeasibility: the solve ends with [`Status::Infeasible`].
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
//! → [`Status::Optimal`]; the same with [`SqpOptions::acceptable_tol`] for all three →
//! [`Status::Acceptable`] when the line search or the QP fails. Limits on iterations,
//! objective evaluations and wall time end with [`Status::MaxIterations`].
//!
//! **Robustness** (as in the Ipopt driver): problem data are validated first; a callback
//! panic or a NaN/∞ output is an [`Error`] naming the callback ([`Error::CallbackPanic`],
//! [`Error::NonFinite`]); an [`crate::nlp::EvalError`] shortens the line-search step, or ends
//! the solve with [`Status::EvaluationError`] if the point where it happens cannot be
//! avoided. All matrices and vectors are allocated once per solve.

// Dense linear algebra indexes several arrays in step; iterator chains would obscure it.
#![allow(clippy::needless_range_loop)]

pub mod bfgs;
mod eval;
pub mod hessian;
pub mod merit;
pub mod qp;

use std::time::Instant;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::{panic_message, Error};
use crate::nlp::validate::{check_problem, CheckedProblem};
use crate::nlp::{Bounds, IterCallback, IterInfo, Nlp, Solution, Status, WarmStart};
use bfgs::DampedBfgs;
use eval::Evaluator;
use hessian::Regularization;
use merit::{armijo, l1_violation, merit, model_derivative, update_penalty};
use qp::{axpy, dot, QpProblem, QpSolver, QpStatus};

/// Which Hessian the QP subproblems use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SqpHessian {
    /// The problem's exact Hessian of the Lagrangian (regularized to be positive definite)
    /// when it provides one, damped BFGS otherwise.
    #[default]
    Exact,
    /// Damped BFGS even when an exact Hessian exists.
    Bfgs,
}

/// Options of the SQP solver. Tolerances are dimensionless (scaled as in the module docs)
/// except `constr_viol_tol`, which is in the units of the constraints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SqpOptions {
    /// Scaled stationarity tolerance. Default `1e-8`.
    pub tol: f64,
    /// Absolute tolerance on the largest constraint violation. Default `1e-8`.
    pub constr_viol_tol: f64,
    /// Scaled complementarity tolerance. Default `1e-8`.
    pub compl_tol: f64,
    /// Tolerance of all three tests for [`Status::Acceptable`]. Default `1e-6`.
    pub acceptable_tol: f64,
    /// Maximum number of SQP (major) iterations. Default `1000`.
    pub max_iter: usize,
    /// Maximum number of objective evaluations. Default `20000`.
    pub max_evaluations: usize,
    /// Wall-time limit in seconds. Default: none.
    pub max_time_s: Option<f64>,
    /// Exact Hessian or damped BFGS.
    pub hessian: SqpHessian,
    /// Problems with more variables are refused (dense `n × n` matrices). Default `2000`.
    pub max_dense_variables: usize,
    /// Problems with more constraints are refused. Default `4000`.
    pub max_dense_constraints: usize,
    /// Try a second-order correction when the full step is rejected. Default `true`.
    pub second_order_correction: bool,
    /// Largest l1 penalty of elastic mode, relative to the objective's scale: the cap is
    /// `ν_max = penalty_max · max(1, ‖∇f(x₀)‖_∞)`. Reaching it with no progress on the
    /// infeasibility means [`Status::Infeasible`]. Default `1e8`.
    pub penalty_max: f64,
    /// Armijo constant `η` of the line search. Default `1e-4`.
    pub armijo: f64,
    /// `0`: silent; `1`: one line per iteration on stderr.
    pub print_level: i32,
}

impl Default for SqpOptions {
    fn default() -> Self {
        SqpOptions {
            tol: 1e-8,
            constr_viol_tol: 1e-8,
            compl_tol: 1e-8,
            acceptable_tol: 1e-6,
            max_iter: 1000,
            max_evaluations: 20000,
            max_time_s: None,
            hessian: SqpHessian::Exact,
            max_dense_variables: 2000,
            max_dense_constraints: 4000,
            second_order_correction: true,
            penalty_max: 1e8,
            armijo: 1e-4,
            print_level: 0,
        }
    }
}

impl SqpOptions {
    /// Parse `key=value` (the field names above; `hessian=exact|bfgs`,
    /// `hessian_approximation=exact|limited-memory` as in Ipopt, `max_time_s=none`).
    /// A rejected value leaves the options unchanged.
    pub fn set(&mut self, key_value: &str) -> Result<(), Error> {
        let mut next = self.clone();
        next.set_unchecked(key_value)?;
        next.validate()?;
        *self = next;
        Ok(())
    }

    fn set_unchecked(&mut self, key_value: &str) -> Result<(), Error> {
        let (k, v) = key_value
            .split_once('=')
            .ok_or_else(|| Error::InvalidOption {
                name: key_value.into(),
                reason: "expected key=value".into(),
            })?;
        let (k, v) = (k.trim(), v.trim());
        let bad = |reason: &str| Error::InvalidOption {
            name: k.into(),
            reason: format!("{reason} (got `{v}`)"),
        };
        let num = || v.parse::<f64>().map_err(|_| bad("expected a number"));
        let int = || v.parse::<usize>().map_err(|_| bad("expected an integer"));
        match k {
            "tol" => self.tol = num()?,
            "constr_viol_tol" => self.constr_viol_tol = num()?,
            "compl_tol" => self.compl_tol = num()?,
            "acceptable_tol" => self.acceptable_tol = num()?,
            "max_iter" => self.max_iter = int()?,
            "max_evaluations" => self.max_evaluations = int()?,
            "max_time_s" | "max_cpu_time" => {
                self.max_time_s = if v == "none" { None } else { Some(num()?) }
            }
            "hessian" | "hessian_approximation" => {
                self.hessian = match v {
                    "exact" => SqpHessian::Exact,
                    "bfgs" | "limited-memory" => SqpHessian::Bfgs,
                    _ => return Err(bad("expected exact or bfgs")),
                }
            }
            "max_dense_variables" => self.max_dense_variables = int()?,
            "max_dense_constraints" => self.max_dense_constraints = int()?,
            "second_order_correction" => {
                self.second_order_correction = match v {
                    "yes" | "true" | "1" => true,
                    "no" | "false" | "0" => false,
                    _ => return Err(bad("expected yes or no")),
                }
            }
            "penalty_max" => self.penalty_max = num()?,
            "armijo" => self.armijo = num()?,
            "print_level" => {
                self.print_level = v.parse().map_err(|_| bad("expected an integer"))?
            }
            _ => {
                return Err(Error::InvalidOption {
                    name: k.into(),
                    reason: "unknown SQP option".into(),
                })
            }
        }
        Ok(())
    }

    pub(crate) fn validate(&self) -> Result<(), Error> {
        let positive = [
            ("tol", self.tol),
            ("constr_viol_tol", self.constr_viol_tol),
            ("compl_tol", self.compl_tol),
            ("acceptable_tol", self.acceptable_tol),
            ("penalty_max", self.penalty_max),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Error::InvalidOption {
                    name: name.into(),
                    reason: format!("must be a positive number (got {v})"),
                });
            }
        }
        if !(self.armijo > 0.0 && self.armijo < 0.5) {
            return Err(Error::InvalidOption {
                name: "armijo".into(),
                reason: format!("must be in (0, 0.5) (got {})", self.armijo),
            });
        }
        Ok(())
    }
}

/// The SQP solver with its options.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SqpSolver {
    pub options: SqpOptions,
}

/// Scaled KKT residuals.
#[derive(Debug, Clone, Copy, Default)]
struct Kkt {
    primal: f64,
    dual: f64,
    compl: f64,
}

impl Kkt {
    fn within(&self, o: &SqpOptions) -> bool {
        self.primal <= o.constr_viol_tol && self.dual <= o.tol && self.compl <= o.compl_tol
    }
    fn acceptable(&self, o: &SqpOptions) -> bool {
        let t = o.acceptable_tol;
        self.primal <= t.max(o.constr_viol_tol)
            && self.dual <= t.max(o.tol)
            && self.compl <= t.max(o.compl_tol)
    }
}

/// KKT residuals at `x` for the multipliers `(λ, z_L, z_U)`; `resid` is scratch (length n).
#[allow(clippy::too_many_arguments)]
fn kkt_residuals(
    b: &Bounds,
    x: &[f64],
    g: &[f64],
    grad: &[f64],
    jt: &DMatrix<f64>,
    lam: &[f64],
    zl: &[f64],
    zu: &[f64],
    resid: &mut [f64],
) -> Kkt {
    let (n, m) = (x.len(), g.len());
    resid.copy_from_slice(grad);
    for i in 0..m {
        if lam[i] != 0.0 {
            axpy(lam[i], &jt.as_slice()[i * n..(i + 1) * n], resid);
        }
    }
    for j in 0..n {
        resid[j] += zu[j] - zl[j];
    }
    let dual = resid.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let l1 = |v: &[f64]| v.iter().map(|a| a.abs()).sum::<f64>();
    let s_max: f64 = 100.0;
    let zsum = l1(zl) + l1(zu);
    let s_d = (s_max.max((l1(lam) + zsum) / (m + 2 * n) as f64)) / s_max;
    let s_c = (s_max.max(zsum / (2 * n) as f64)) / s_max;
    // |multiplier| · distance to the bound it belongs to (the multiplier itself when that
    // bound is infinite: a wrong-side multiplier)
    let side = |mult: f64, dist: f64| {
        if mult == 0.0 {
            0.0
        } else if dist.is_finite() {
            (mult * dist).abs()
        } else {
            mult.abs()
        }
    };
    let mut compl: f64 = 0.0;
    for i in 0..m {
        let c = if lam[i] > 0.0 {
            side(lam[i], b.g_upper[i] - g[i])
        } else {
            side(lam[i], g[i] - b.g_lower[i])
        };
        compl = compl.max(c);
    }
    for j in 0..n {
        compl = compl
            .max(side(zl[j], x[j] - b.x_lower[j]))
            .max(side(zu[j], b.x_upper[j] - x[j]));
    }
    Kkt {
        primal: b.max_violation(x, g),
        dual: dual / s_d,
        compl: compl / s_c,
    }
}

/// Workspace of the elastic QP (variables `d, p, q`).
struct Elastic {
    n: usize,
    m: usize,
    qp: QpSolver,
    factor: DMatrix<f64>,
    a_t: DMatrix<f64>,
    grad: Vec<f64>,
    xl: Vec<f64>,
    xu: Vec<f64>,
    warm: Vec<usize>,
}

impl Elastic {
    fn new(n: usize, m: usize) -> Self {
        let ne = n + 2 * m;
        let mut a_t = DMatrix::zeros(ne, m);
        for i in 0..m {
            a_t[(n + i, i)] = 1.0;
            a_t[(n + m + i, i)] = -1.0;
        }
        let mut xl = vec![0.0; ne];
        let mut xu = vec![f64::INFINITY; ne];
        xl[..n].fill(f64::NEG_INFINITY);
        xu[..n].fill(f64::INFINITY);
        Elastic {
            n,
            m,
            qp: QpSolver::new(ne, m),
            factor: DMatrix::zeros(ne, ne),
            a_t,
            grad: vec![0.0; ne],
            xl,
            xu,
            warm: Vec::with_capacity(ne),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn solve(
        &mut self,
        l: &DMatrix<f64>,
        grad: &[f64],
        jt: &DMatrix<f64>,
        cl: &[f64],
        cu: &[f64],
        dl: &[f64],
        du: &[f64],
        nu: f64,
    ) -> QpStatus {
        let (n, m) = (self.n, self.m);
        let hmax = (0..n).map(|i| l[(i, i)] * l[(i, i)]).fold(1.0, f64::max);
        let eps_sqrt = (1e-6 * hmax).sqrt();
        self.factor.view_mut((0, 0), (n, n)).copy_from(l);
        for k in n..n + 2 * m {
            self.factor[(k, k)] = eps_sqrt;
        }
        for i in 0..m {
            for j in 0..n {
                self.a_t[(j, i)] = jt[(j, i)];
            }
        }
        self.grad[..n].copy_from_slice(grad);
        self.grad[n..].fill(nu);
        self.xl[..n].copy_from_slice(dl);
        self.xu[..n].copy_from_slice(du);
        let p = QpProblem {
            hessian_factor: &self.factor,
            gradient: &self.grad,
            a_t: &self.a_t,
            a_lower: cl,
            a_upper: cu,
            x_lower: &self.xl,
            x_upper: &self.xu,
        };
        let st = self.qp.solve(&p, &self.warm);
        self.warm.clear();
        self.warm.extend_from_slice(self.qp.active_set());
        st
    }
}

/// The outcome of one line search.
enum LineSearch {
    Accepted,
    Failed { eval_error: bool },
}

impl SqpSolver {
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
        mut callback: Option<IterCallback<'a>>,
    ) -> Result<Solution, Error> {
        let start = Instant::now();
        let o = &self.options;
        o.validate()?;
        let (n, m) = (nlp.num_variables(), nlp.num_constraints());
        if n == 0 {
            return Err(Error::InvalidProblem("the problem has no variables".into()));
        }
        if n > o.max_dense_variables || m > o.max_dense_constraints {
            return Err(Error::InvalidProblem(format!(
                "too large for the dense SQP solver: {n} variables and {m} constraints \
                 (limits max_dense_variables = {}, max_dense_constraints = {}); \
                 use Ipopt or raise the limits",
                o.max_dense_variables, o.max_dense_constraints
            )));
        }
        let use_hessian = o.hessian == SqpHessian::Exact;
        let CheckedProblem {
            bounds,
            jacobian: jac,
            hessian: hess,
            x0: mut x,
        } = check_problem(nlp, use_hessian, warm)?;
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
        let mut ev = Evaluator::new(nlp, jac, hess);

        // ---- workspace (allocated once) ----
        let mut g = vec![0.0; m];
        let mut grad = vec![0.0; n];
        let mut jt = DMatrix::zeros(n, m);
        let mut x_t = vec![0.0; n];
        let mut g_t = vec![0.0; m];
        let mut grad_t = vec![0.0; n];
        let mut jt_t = DMatrix::zeros(n, m);
        let mut lam_qp = vec![0.0; m];
        let mut zl = vec![0.0; n];
        let mut zu = vec![0.0; n];
        let mut d = vec![0.0; n];
        let mut jd = vec![0.0; m];
        let mut glin = vec![0.0; m];
        let mut hmat = DMatrix::zeros(n, n);
        let mut factor = DMatrix::zeros(n, n);
        let mut aat = DMatrix::zeros(n, n);
        let (mut dl, mut du) = (vec![0.0; n], vec![0.0; n]);
        let (mut cl, mut cu) = (vec![0.0; m], vec![0.0; m]);
        let (mut cl_soc, mut cu_soc) = (vec![0.0; m], vec![0.0; m]);
        let mut resid = vec![0.0; n];
        let mut s_vec = vec![0.0; n];
        let mut y_vec = vec![0.0; n];
        let mut bfgs = (!exact).then(|| DampedBfgs::new(n));
        let mut reg = Regularization::default();
        let mut qp = QpSolver::new(n, m);
        let mut warm_active: Vec<usize> = Vec::with_capacity(n);
        let mut aug_active: Vec<usize> = Vec::with_capacity(n);
        let mut elastic: Option<Elastic> = None;

        // ---- starting point ----
        let fail_at_start = |ev: &Evaluator<'_, P>, what: &str| {
            format!(
                "cannot evaluate the {what} at the starting point ({})",
                ev.last_error.as_deref().unwrap_or("evaluation error")
            )
        };
        let mut f = ev.objective(&x)?.unwrap_or(f64::NAN);
        let start_ok = f.is_finite()
            && ev.constraints(&x, &mut g)?
            && ev.gradient(&x, &mut grad)?
            && ev.jacobian(&x, &mut jt)?;

        // the penalty cap scales with the objective: ν_max = penalty_max·max(1, ‖∇f(x₀)‖_∞)
        let nu_max = o.penalty_max * grad.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        let mut nu: f64 = 0.0;
        let mut iter = 0usize;
        let mut last_step = 0.0;
        let mut last_alpha = 0.0;
        let mut stuck_count = 0usize;
        let mut bfgs_reset_pending = false;
        let mut have_qp_multipliers = false;
        let (status, message): (Status, String);
        if !start_ok {
            status = Status::EvaluationError;
            message = fail_at_start(&ev, "problem");
            f = if f.is_finite() { f } else { f64::NAN };
        } else {
            let outcome: (Status, String) = 'outer: loop {
                // ---- limits ----
                if iter >= o.max_iter {
                    break (Status::MaxIterations, "maximum number of iterations".into());
                }
                if ev.counts.objective >= o.max_evaluations {
                    break (
                        Status::MaxIterations,
                        "maximum number of objective evaluations".into(),
                    );
                }
                if o.max_time_s
                    .is_some_and(|t| start.elapsed().as_secs_f64() > t)
                {
                    break (Status::MaxIterations, "time limit".into());
                }
                // ---- QP Hessian ----
                if exact {
                    if !ev.hessian(&x, &lam, &mut hmat)? {
                        break (
                            Status::EvaluationError,
                            format!(
                                "cannot evaluate the Hessian ({})",
                                ev.last_error.as_deref().unwrap_or("evaluation error")
                            ),
                        );
                    }
                } else if let Some(b) = &bfgs {
                    hmat.copy_from(&b.b);
                }
                // A_𝒜A_𝒜ᵀ of the equalities and the previous working set (exact Hessian only;
                // built only when W itself is not positive definite)
                let mut build_aat = |a: &mut DMatrix<f64>| {
                    a.fill(0.0);
                    let mut any = false;
                    for i in 0..m {
                        if bounds.g_lower[i] == bounds.g_upper[i] {
                            add_outer(a, &jt.as_slice()[i * n..(i + 1) * n]);
                            any = true;
                        }
                    }
                    for &id in &warm_active {
                        if id < 2 * m {
                            let i = id % m;
                            if bounds.g_lower[i] != bounds.g_upper[i] {
                                add_outer(a, &jt.as_slice()[i * n..(i + 1) * n]);
                            }
                        } else {
                            let j = (id - 2 * m) % n;
                            a[(j, j)] += 1.0;
                        }
                        any = true;
                    }
                    any
                };
                let build: Option<hessian::BuildAat<'_>> =
                    if exact { Some(&mut build_aat) } else { None };
                let Some(mut shift) = reg.factor(&hmat, build, &mut aat, &mut factor) else {
                    break (
                        Status::Failure,
                        "the QP Hessian could not be made positive definite".into(),
                    );
                };
                // ---- QP ----
                for j in 0..n {
                    dl[j] = bounds.x_lower[j] - x[j];
                    du[j] = bounds.x_upper[j] - x[j];
                }
                for i in 0..m {
                    cl[i] = bounds.g_lower[i] - g[i];
                    cu[i] = bounds.g_upper[i] - g[i];
                }
                let viol = l1_violation(&g, &bounds.g_lower, &bounds.g_upper);
                // the expected active set of the augmentation, for the multiplier correction
                aug_active.clear();
                aug_active.extend_from_slice(&warm_active);
                let qp_status = qp.solve(
                    &QpProblem {
                        hessian_factor: &factor,
                        gradient: &grad,
                        a_t: &jt,
                        a_lower: &cl,
                        a_upper: &cu,
                        x_lower: &dl,
                        x_upper: &du,
                    },
                    &warm_active,
                );
                // A consistent QP whose multipliers need a penalty beyond `penalty_max` has a
                // nearly inconsistent linearization: treat it like an inconsistent one.
                let lmax = qp.lambda().iter().fold(0.0f64, |a, v| a.max(v.abs()));
                let in_elastic =
                    qp_status != QpStatus::Optimal || update_penalty(nu, lmax) > nu_max;
                let mut viol_lin;
                if !in_elastic {
                    warm_active.clear();
                    warm_active.extend_from_slice(qp.active_set());
                    d.copy_from_slice(qp.x());
                    lam_qp.copy_from_slice(qp.lambda());
                    zl.copy_from_slice(qp.z_lower());
                    zu.copy_from_slice(qp.z_upper());
                    lin_violation(&jt, &d, &g, &bounds, &mut jd, &mut glin);
                    viol_lin = l1_violation(&glin, &bounds.g_lower, &bounds.g_upper);
                    nu = update_penalty(nu, lmax);
                } else {
                    // the augmentation is neutral only while the linearized constraints hold:
                    // the elastic QP relaxes them, so it gets W + τI alone
                    if shift.rho() > 0.0 {
                        match reg.factor(&hmat, None, &mut aat, &mut factor) {
                            Some(s) => shift = s,
                            None => {
                                break (
                                    Status::Failure,
                                    "the QP Hessian could not be made positive definite".into(),
                                )
                            }
                        }
                    }
                    let el = elastic.get_or_insert_with(|| Elastic::new(n, m));
                    nu = nu.max(1.0).min(nu_max);
                    loop {
                        let st = el.solve(&factor, &grad, &jt, &cl, &cu, &dl, &du, nu);
                        if st != QpStatus::Optimal {
                            break 'outer (
                                Status::Failure,
                                format!("the elastic QP failed ({st:?})"),
                            );
                        }
                        d.copy_from_slice(&el.qp.x()[..n]);
                        lin_violation(&jt, &d, &g, &bounds, &mut jd, &mut glin);
                        viol_lin = l1_violation(&glin, &bounds.g_lower, &bounds.g_upper);
                        if viol - viol_lin >= 0.1 * viol || nu >= nu_max {
                            break;
                        }
                        nu = (10.0 * nu).min(nu_max);
                    }
                    // the elastic working set in the ids of the plain QP (slack bounds
                    // dropped): warm start of the next QP and the active set of the shift
                    let ne = n + 2 * m;
                    warm_active.clear();
                    for &e in el.qp.active_set() {
                        if e < 2 * m + n {
                            warm_active.push(e);
                        } else if (2 * m + ne..2 * m + ne + n).contains(&e) {
                            warm_active.push(e - ne + n);
                        }
                    }
                    lam_qp.copy_from_slice(el.qp.lambda());
                    zl.copy_from_slice(&el.qp.z_lower()[..n]);
                    zu.copy_from_slice(&el.qp.z_upper()[..n]);
                }
                // With H = W + ρ·A_𝒜A_𝒜ᵀ (+ τI) the QP's stationarity reads
                // Wd + ∇f + Σᵢ aᵢ(λᵢ + ρ·aᵢᵀd) + … = 0: the multipliers of the model with W
                // are λᵢ + ρ·aᵢᵀd (without this, ρ·aᵢᵀd = −ρ·gᵢ pollutes λ and so the next W).
                let rho = shift.rho();
                if rho > 0.0 {
                    for i in 0..m {
                        if bounds.g_lower[i] == bounds.g_upper[i] {
                            lam_qp[i] += rho * jd[i];
                        }
                    }
                    for &id in &aug_active {
                        if id < 2 * m {
                            let i = id % m;
                            if bounds.g_lower[i] != bounds.g_upper[i] {
                                lam_qp[i] += rho * jd[i];
                            }
                        } else {
                            let j = (id - 2 * m) % n;
                            if zl[j] > 0.0 {
                                zl[j] -= rho * d[j];
                            } else {
                                zu[j] += rho * d[j];
                            }
                        }
                    }
                }
                have_qp_multipliers = true;

                // ---- convergence test at x with the QP multipliers ----
                let kkt = kkt_residuals(&bounds, &x, &g, &grad, &jt, &lam_qp, &zl, &zu, &mut resid);
                let dnorm = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                if o.print_level > 0 {
                    eprintln!(
                        "sqp {iter:4} f={f:+.10e} pr={:.2e} du={:.2e} co={:.2e} |d|={dnorm:.2e} a={last_alpha:.1e} nu={nu:.1e} {shift:?}{}",
                        kkt.primal,
                        kkt.dual,
                        kkt.compl,
                        if in_elastic { " elastic" } else { "" }
                    );
                }
                if let Some(cb) = callback.as_mut() {
                    let info = IterInfo {
                        iteration: iter,
                        objective: f,
                        inf_pr: kkt.primal,
                        inf_du: kkt.dual,
                        mu: 0.0,
                        step_norm: last_step,
                        restoration: in_elastic,
                    };
                    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| cb(&info))) {
                        Ok(true) => {}
                        Ok(false) => break (Status::UserStop, "stopped by the callback".into()),
                        Err(payload) => {
                            return Err(Error::CallbackPanic {
                                callback: "intermediate",
                                message: panic_message(payload.as_ref()),
                            })
                        }
                    }
                }
                if kkt.within(o) {
                    break (Status::Optimal, "optimal solution found".into());
                }
                if f <= -1e20 && kkt.primal <= o.constr_viol_tol {
                    break (
                        Status::Unbounded,
                        "objective below -1e20 at a feasible point".into(),
                    );
                }
                if x.iter().any(|v| v.abs() >= 1e20) {
                    break (Status::Unbounded, "iterates diverge (|x| ≥ 1e20)".into());
                }
                // First-order stationarity of the violation (the linearization cannot reduce
                // it) is only conclusive together with a negligible step, or when it persists:
                // at a point where the violated constraints have zero gradient the elastic
                // step still moves (through H) and the next linearization may be informative.
                let first_order_stuck = in_elastic
                    && nu >= nu_max
                    && kkt.primal > o.constr_viol_tol
                    && viol - viol_lin <= 1e-9 * viol.max(1.0);
                stuck_count = if first_order_stuck {
                    stuck_count + 1
                } else {
                    0
                };
                let xnorm_now = x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                if first_order_stuck && (dnorm <= 1e-8 * (1.0 + xnorm_now) || stuck_count >= 5) {
                    break (
                        Status::Infeasible,
                        "converged to a point of local infeasibility (elastic mode)".into(),
                    );
                }

                // ---- line search on the l1 merit function ----
                let gd = dot(&grad, &d);
                let phi0 = merit(f, viol, nu);
                let dphi = model_derivative(gd, viol, viol_lin, nu);
                let xnorm = x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                let mut alpha = 1.0;
                let mut soc_done = !o.second_order_correction || m == 0;
                let mut eval_error = false;
                let mut f_t = f;
                let ls = loop {
                    if alpha * dnorm <= 1e-15 * (1.0 + xnorm) || alpha < 1e-12 {
                        break LineSearch::Failed { eval_error };
                    }
                    for j in 0..n {
                        x_t[j] = (x[j] + alpha * d[j]).clamp(bounds.x_lower[j], bounds.x_upper[j]);
                    }
                    let trial = match ev.objective(&x_t)? {
                        Some(ft) if ev.constraints(&x_t, &mut g_t)? => Some(ft),
                        _ => None,
                    };
                    let Some(ft) = trial else {
                        eval_error = true;
                        alpha *= 0.25;
                        continue;
                    };
                    let phit = merit(ft, l1_violation(&g_t, &bounds.g_lower, &bounds.g_upper), nu);
                    if armijo(phi0, phit, alpha, dphi, o.armijo) {
                        if ev.gradient(&x_t, &mut grad_t)? && ev.jacobian(&x_t, &mut jt_t)? {
                            f_t = ft;
                            last_alpha = alpha;
                            break LineSearch::Accepted;
                        }
                        eval_error = true;
                        alpha *= 0.25;
                        continue;
                    }
                    if alpha == 1.0 && !soc_done {
                        soc_done = true;
                        // constraints g(x + d) − ∇gᵀd in place of g(x)
                        for i in 0..m {
                            let c = g_t[i] - jd[i];
                            cl_soc[i] = bounds.g_lower[i] - c;
                            cu_soc[i] = bounds.g_upper[i] - c;
                        }
                        let st = qp.solve(
                            &QpProblem {
                                hessian_factor: &factor,
                                gradient: &grad,
                                a_t: &jt,
                                a_lower: &cl_soc,
                                a_upper: &cu_soc,
                                x_lower: &dl,
                                x_upper: &du,
                            },
                            &warm_active,
                        );
                        if st == QpStatus::Optimal {
                            let ds = qp.x();
                            for j in 0..n {
                                x_t[j] = (x[j] + ds[j]).clamp(bounds.x_lower[j], bounds.x_upper[j]);
                            }
                            if let Some(fs) = ev.objective(&x_t)? {
                                if ev.constraints(&x_t, &mut g_t)? {
                                    let vs = l1_violation(&g_t, &bounds.g_lower, &bounds.g_upper);
                                    if armijo(phi0, merit(fs, vs, nu), 1.0, dphi, o.armijo)
                                        && ev.gradient(&x_t, &mut grad_t)?
                                        && ev.jacobian(&x_t, &mut jt_t)?
                                    {
                                        f_t = fs;
                                        last_alpha = -1.0; // second-order correction
                                        break LineSearch::Accepted;
                                    }
                                }
                            }
                        }
                    }
                    // safeguarded quadratic interpolation of φ along d
                    let denom = 2.0 * (phit - phi0 - dphi * alpha);
                    let a_q = if dphi < 0.0 && denom > 0.0 {
                        -dphi * alpha * alpha / denom
                    } else {
                        0.5 * alpha
                    };
                    alpha = a_q.clamp(0.1 * alpha, 0.5 * alpha);
                };

                match ls {
                    LineSearch::Accepted => {
                        bfgs_reset_pending = false;
                        // Levenberg–Marquardt-style damping of the exact Hessian: a short step
                        // (α < 0.1) raises the next shift to ≥ 10× this one, full steps let it
                        // decay by 4 per iteration
                        if exact {
                            let s_h = (0..n).map(|i| hmat[(i, i)].abs()).fold(1.0, f64::max);
                            let used = shift.tau();
                            if last_alpha > 0.0 && last_alpha < 0.1 {
                                reg.damping = (10.0 * used).max(1e-4 * s_h);
                            } else if last_alpha == 1.0 || last_alpha < 0.0 {
                                reg.damping /= 4.0;
                                if reg.damping < 1e-8 * s_h {
                                    reg.damping = 0.0;
                                }
                            }
                        }
                        for j in 0..n {
                            s_vec[j] = x_t[j] - x[j];
                        }
                        last_step = s_vec.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                        if let Some(b) = bfgs.as_mut() {
                            // y = ∇L(x₊, λ₊) − ∇L(x, λ₊)
                            for j in 0..n {
                                y_vec[j] = grad_t[j] - grad[j];
                            }
                            for i in 0..m {
                                if lam_qp[i] != 0.0 {
                                    let (a, c) = (
                                        &jt_t.as_slice()[i * n..(i + 1) * n],
                                        &jt.as_slice()[i * n..(i + 1) * n],
                                    );
                                    for j in 0..n {
                                        y_vec[j] += lam_qp[i] * (a[j] - c[j]);
                                    }
                                }
                            }
                            b.update(&s_vec, &y_vec);
                        }
                        std::mem::swap(&mut x, &mut x_t);
                        std::mem::swap(&mut g, &mut g_t);
                        std::mem::swap(&mut grad, &mut grad_t);
                        std::mem::swap(&mut jt, &mut jt_t);
                        f = f_t;
                        lam.copy_from_slice(&lam_qp);
                        have_qp_multipliers = false;
                        iter += 1;
                    }
                    LineSearch::Failed { eval_error } => {
                        if kkt.acceptable(o) {
                            break (
                                Status::Acceptable,
                                "solved to acceptable level (no further progress)".into(),
                            );
                        }
                        if in_elastic && nu >= nu_max && kkt.primal > o.constr_viol_tol {
                            break (
                                Status::Infeasible,
                                "no progress on the infeasibility at the largest penalty (elastic mode)".into(),
                            );
                        }
                        if let (Some(b), false) = (bfgs.as_mut(), bfgs_reset_pending) {
                            b.reset();
                            bfgs_reset_pending = true;
                            iter += 1;
                            continue;
                        }
                        if eval_error {
                            break (
                                Status::EvaluationError,
                                format!(
                                    "line search failed at points that cannot be evaluated ({})",
                                    ev.last_error.as_deref().unwrap_or("evaluation error")
                                ),
                            );
                        }
                        break (
                            Status::Failure,
                            "line search failed (step too small)".into(),
                        );
                    }
                }
            };
            status = outcome.0;
            message = outcome.1;
        }

        // multipliers of the last QP (solved at x itself, or at the previous iterate when the
        // solve ended before the next QP)
        let (lam_out, zl_out, zu_out) = if have_qp_multipliers {
            (lam_qp, zl, zu)
        } else {
            (lam, zl, zu)
        };
        Ok(Solution {
            status,
            objective: f,
            constraint_violation: bounds.max_violation(&x, &g),
            x,
            constraints: g,
            constraint_multipliers: lam_out,
            lower_bound_multipliers: zl_out,
            upper_bound_multipliers: zu_out,
            iterations: iter,
            evaluations: ev.counts,
            time_s: start.elapsed().as_secs_f64(),
            message,
        })
    }
}

/// `a += v vᵀ`.
fn add_outer(a: &mut DMatrix<f64>, v: &[f64]) {
    let n = v.len();
    for j in 0..n {
        if v[j] != 0.0 {
            for i in 0..n {
                a[(i, j)] += v[i] * v[j];
            }
        }
    }
}

/// `jd = ∇gᵀd` and `glin = g + jd`.
fn lin_violation(
    jt: &DMatrix<f64>,
    d: &[f64],
    g: &[f64],
    _b: &Bounds,
    jd: &mut [f64],
    glin: &mut [f64],
) {
    let n = d.len();
    for i in 0..g.len() {
        jd[i] = dot(&jt.as_slice()[i * n..(i + 1) * n], d);
        glin[i] = g[i] + jd[i];
    }
}
