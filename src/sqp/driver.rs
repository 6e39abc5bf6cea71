//! The SQP iteration shared by the dense and the sparse path: the state of a solve
//! ([`Driver`]) and its steps — model (Hessian and its regularization), QP step, elastic
//! step, convergence test, line search with second-order correction, Hessian update. The
//! linear algebra (Jacobian storage, QP solver, Hessian model) is a [`Backend`]: module
//! [`super::dense`] or [`super::sparse`]. Formulas in the docs of [`super`].

use std::time::Instant;

use super::bfgs::QuasiNewton;
use super::eval::Evaluator;
use super::merit::{armijo, l1_violation, merit, model_derivative, update_penalty};
use super::options::SqpOptions;
use super::qp::dot;
use crate::error::{panic_message, Error};
use crate::nlp::{Bounds, IterCallback, IterInfo, Nlp, Status};

/// Right-hand sides of one QP: `min ½dᵀHd + gradᵀd`, `cl ≤ ∇gᵀd ≤ cu`, `dl ≤ d ≤ du`.
pub(super) struct QpIn<'a> {
    pub grad: &'a [f64],
    pub cl: &'a [f64],
    pub cu: &'a [f64],
    pub dl: &'a [f64],
    pub du: &'a [f64],
}

/// Where a QP writes its step and multipliers (Ipopt's convention).
pub(super) struct QpOut<'a> {
    pub d: &'a mut [f64],
    pub lam: &'a mut [f64],
    pub zl: &'a mut [f64],
    pub zu: &'a mut [f64],
}

/// The linear algebra of one path.
pub(super) trait Backend {
    /// `"dense"` or `"sparse"` (recorded in the solution's message).
    fn path(&self) -> &'static str;
    /// Path details for the solution's message (e.g. factor size, QP iterations).
    fn details(&self) -> String {
        String::new()
    }
    /// Evaluate the Jacobian at `x` into the current (or the trial) slot.
    fn eval_jacobian<P: Nlp + ?Sized>(
        &mut self,
        ev: &mut Evaluator<'_, P>,
        x: &[f64],
        trial: bool,
    ) -> Result<bool, Error>;
    /// The trial point was accepted: its Jacobian becomes the current one.
    fn accept_trial(&mut self);
    /// `out = ∇g(x)ᵀd` (length m).
    fn jac_mul(&self, d: &[f64], out: &mut [f64]);
    /// `out += ∇g(x)λ` (length n).
    fn jac_t_mul_add(&self, lam: &[f64], out: &mut [f64]);
    /// `y += (∇g(x_trial) − ∇g(x))λ`.
    fn add_jacobian_change(&self, lam: &[f64], y: &mut [f64]);
    /// Build the QP Hessian at `(x, λ)` (exact and regularized, or BFGS); `Some` ends the
    /// solve with that status (e.g. the time limit, when `deadline` passes meanwhile).
    fn model<P: Nlp + ?Sized>(
        &mut self,
        ev: &mut Evaluator<'_, P>,
        x: &[f64],
        lam: &[f64],
        deadline: Option<Instant>,
    ) -> Result<Option<(Status, String)>, Error>;
    /// Solve the QP; `true` when it found the minimizer.
    fn qp(&mut self, inp: &QpIn<'_>, out: &mut QpOut<'_>, deadline: Option<Instant>) -> bool;
    /// The QP step was taken (not elastic mode): remember its working set.
    fn commit_qp(&mut self);
    /// Solve the elastic QP with penalty `ν`.
    fn elastic(
        &mut self,
        inp: &QpIn<'_>,
        nu: f64,
        out: &mut QpOut<'_>,
        deadline: Option<Instant>,
    ) -> Result<(), (Status, String)>;
    /// Turn the QP multipliers into those of the unmodified model (`jd = ∇gᵀd`).
    fn correct_multipliers(&self, jd: &[f64], out: &mut QpOut<'_>);
    /// The second-order correction QP (same Hessian, other constraint bounds).
    fn soc(&mut self, inp: &QpIn<'_>, ds: &mut [f64], deadline: Option<Instant>) -> bool;
    /// The Hessian modification, for the iteration log.
    fn shift_text(&self) -> String;
    /// After an accepted step of length `α` (`−1` for a second-order correction).
    fn after_step(&mut self, last_alpha: f64);
    /// The BFGS matrix (dense or limited-memory), when the model is quasi-Newton.
    fn bfgs(&mut self) -> Option<&mut dyn QuasiNewton>;
}

/// Scaled KKT residuals.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Kkt {
    pub primal: f64,
    pub dual: f64,
    pub compl: f64,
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

/// The outcome of one line search.
enum LineSearch {
    Accepted,
    Failed { eval_error: bool },
}

/// What one step decided.
type End = (Status, String);

/// The state of one SQP solve: iterate, trial point, QP results, penalty and counters.
pub(super) struct Driver<'a, 'o, P: Nlp + ?Sized, B: Backend> {
    o: &'o SqpOptions,
    start: Instant,
    deadline: Option<Instant>,
    pub ev: Evaluator<'a, P>,
    bounds: Bounds,
    pub backend: B,
    n: usize,
    m: usize,
    // iterate
    pub x: Vec<f64>,
    pub f: f64,
    pub g: Vec<f64>,
    grad: Vec<f64>,
    pub lam: Vec<f64>,
    // trial point
    x_t: Vec<f64>,
    f_t: f64,
    g_t: Vec<f64>,
    grad_t: Vec<f64>,
    // QP
    pub lam_qp: Vec<f64>,
    pub zl: Vec<f64>,
    pub zu: Vec<f64>,
    d: Vec<f64>,
    ds: Vec<f64>,
    jd: Vec<f64>,
    glin: Vec<f64>,
    dl: Vec<f64>,
    du: Vec<f64>,
    cl: Vec<f64>,
    cu: Vec<f64>,
    cl_soc: Vec<f64>,
    cu_soc: Vec<f64>,
    resid: Vec<f64>,
    s_vec: Vec<f64>,
    y_vec: Vec<f64>,
    // scalars
    nu: f64,
    nu_max: f64,
    pub iter: usize,
    last_step: f64,
    last_alpha: f64,
    stuck_count: usize,
    bfgs_reset_pending: bool,
    pub have_qp_multipliers: bool,
    viol: f64,
    viol_lin: f64,
    in_elastic: bool,
}

impl<'a, 'o, P: Nlp + ?Sized, B: Backend> Driver<'a, 'o, P, B> {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        o: &'o SqpOptions,
        start: Instant,
        ev: Evaluator<'a, P>,
        bounds: Bounds,
        backend: B,
        x: Vec<f64>,
        lam: Vec<f64>,
    ) -> Self {
        let (n, m) = (x.len(), lam.len());
        Driver {
            o,
            start,
            deadline: o
                .max_time_s
                .map(|t| start + std::time::Duration::from_secs_f64(t.clamp(0.0, 1e9))),
            ev,
            bounds,
            backend,
            n,
            m,
            x,
            f: f64::NAN,
            g: vec![0.0; m],
            grad: vec![0.0; n],
            lam,
            x_t: vec![0.0; n],
            f_t: 0.0,
            g_t: vec![0.0; m],
            grad_t: vec![0.0; n],
            lam_qp: vec![0.0; m],
            zl: vec![0.0; n],
            zu: vec![0.0; n],
            d: vec![0.0; n],
            ds: vec![0.0; n],
            jd: vec![0.0; m],
            glin: vec![0.0; m],
            dl: vec![0.0; n],
            du: vec![0.0; n],
            cl: vec![0.0; m],
            cu: vec![0.0; m],
            cl_soc: vec![0.0; m],
            cu_soc: vec![0.0; m],
            resid: vec![0.0; n],
            s_vec: vec![0.0; n],
            y_vec: vec![0.0; n],
            nu: 0.0,
            nu_max: 0.0,
            iter: 0,
            last_step: 0.0,
            last_alpha: 0.0,
            stuck_count: 0,
            bfgs_reset_pending: false,
            have_qp_multipliers: false,
            viol: 0.0,
            viol_lin: 0.0,
            in_elastic: false,
        }
    }

    pub(super) fn print_level(&self) -> i32 {
        self.o.print_level
    }

    pub(super) fn bounds(&self) -> &Bounds {
        &self.bounds
    }

    /// Evaluate the starting point; `Some` when it cannot be evaluated.
    fn start_point(&mut self) -> Result<Option<End>, Error> {
        let f = self.ev.objective(&self.x)?.unwrap_or(f64::NAN);
        self.f = f;
        let ok = f.is_finite()
            && self.ev.constraints(&self.x, &mut self.g)?
            && self.ev.gradient(&self.x, &mut self.grad)?
            && self.backend.eval_jacobian(&mut self.ev, &self.x, false)?;
        if !ok {
            if !self.f.is_finite() {
                self.f = f64::NAN;
            }
            return Ok(Some((
                Status::EvaluationError,
                format!(
                    "cannot evaluate the problem at the starting point ({})",
                    self.ev.last_error.as_deref().unwrap_or("evaluation error")
                ),
            )));
        }
        // the penalty cap scales with the objective: ν_max = penalty_max·max(1, ‖∇f(x₀)‖_∞)
        self.nu_max = self.o.penalty_max * self.grad.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        Ok(None)
    }

    /// Iteration, evaluation and time limits.
    fn limits(&self) -> Option<End> {
        let o = self.o;
        if self.iter >= o.max_iter {
            return Some((Status::MaxIterations, "maximum number of iterations".into()));
        }
        if self.ev.counts.objective >= o.max_evaluations {
            return Some((
                Status::MaxIterations,
                "maximum number of objective evaluations".into(),
            ));
        }
        if o.max_time_s
            .is_some_and(|t| self.start.elapsed().as_secs_f64() > t)
        {
            return Some((Status::MaxIterations, "time limit".into()));
        }
        None
    }

    fn time_is_up(&self) -> bool {
        self.deadline.is_some_and(|t| Instant::now() > t)
    }

    /// The QP step: bounds of the QP, the plain QP, and elastic mode when it is inconsistent
    /// (or needs a penalty beyond `ν_max`). Fills `d`, `jd`, the QP multipliers and
    /// `viol`, `viol_lin`.
    fn qp_step(&mut self) -> Option<End> {
        let (n, m) = (self.n, self.m);
        let b = &self.bounds;
        for j in 0..n {
            self.dl[j] = b.x_lower[j] - self.x[j];
            self.du[j] = b.x_upper[j] - self.x[j];
        }
        for i in 0..m {
            self.cl[i] = b.g_lower[i] - self.g[i];
            self.cu[i] = b.g_upper[i] - self.g[i];
        }
        self.viol = l1_violation(&self.g, &b.g_lower, &b.g_upper);
        let optimal = {
            let inp = QpIn {
                grad: &self.grad,
                cl: &self.cl,
                cu: &self.cu,
                dl: &self.dl,
                du: &self.du,
            };
            let mut out = QpOut {
                d: &mut self.d,
                lam: &mut self.lam_qp,
                zl: &mut self.zl,
                zu: &mut self.zu,
            };
            self.backend.qp(&inp, &mut out, self.deadline)
        };
        if self.time_is_up() {
            return Some((Status::MaxIterations, "time limit (in the QP)".into()));
        }
        // A consistent QP whose multipliers need a penalty beyond `penalty_max` has a nearly
        // inconsistent linearization: treat it like an inconsistent one.
        let lmax = self.lam_qp.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        self.in_elastic = !optimal || update_penalty(self.nu, lmax) > self.nu_max;
        if !self.in_elastic {
            self.backend.commit_qp();
            self.lin_violation();
            self.nu = update_penalty(self.nu, lmax);
        } else if let Some(end) = self.elastic_step() {
            return Some(end);
        }
        let mut out = QpOut {
            d: &mut self.d,
            lam: &mut self.lam_qp,
            zl: &mut self.zl,
            zu: &mut self.zu,
        };
        self.backend.correct_multipliers(&self.jd, &mut out);
        self.have_qp_multipliers = true;
        None
    }

    /// Elastic mode: solve the elastic QP, raising `ν` ×10 until the step removes ≥ 10 % of
    /// the linearized violation (or `ν = ν_max`).
    fn elastic_step(&mut self) -> Option<End> {
        self.nu = self.nu.max(1.0).min(self.nu_max);
        loop {
            let res = {
                let inp = QpIn {
                    grad: &self.grad,
                    cl: &self.cl,
                    cu: &self.cu,
                    dl: &self.dl,
                    du: &self.du,
                };
                let mut out = QpOut {
                    d: &mut self.d,
                    lam: &mut self.lam_qp,
                    zl: &mut self.zl,
                    zu: &mut self.zu,
                };
                self.backend.elastic(&inp, self.nu, &mut out, self.deadline)
            };
            if self.time_is_up() {
                return Some((Status::MaxIterations, "time limit (in the QP)".into()));
            }
            if let Err(end) = res {
                return Some(end);
            }
            self.lin_violation();
            if self.viol - self.viol_lin >= 0.1 * self.viol || self.nu >= self.nu_max {
                return None;
            }
            self.nu = (10.0 * self.nu).min(self.nu_max);
        }
    }

    /// `jd = ∇gᵀd`, `glin = g + jd`, `viol_lin = v(glin)`.
    fn lin_violation(&mut self) {
        self.backend.jac_mul(&self.d, &mut self.jd);
        for i in 0..self.m {
            self.glin[i] = self.g[i] + self.jd[i];
        }
        self.viol_lin = l1_violation(&self.glin, &self.bounds.g_lower, &self.bounds.g_upper);
    }

    /// KKT residuals at `x` for the QP multipliers.
    fn kkt(&mut self) -> Kkt {
        let (n, m) = (self.n, self.m);
        self.resid.copy_from_slice(&self.grad);
        self.backend.jac_t_mul_add(&self.lam_qp, &mut self.resid);
        for j in 0..n {
            self.resid[j] += self.zu[j] - self.zl[j];
        }
        kkt_measures(
            &self.bounds,
            &self.x,
            &self.g,
            &self.resid,
            &self.lam_qp,
            &self.zl,
            &self.zu,
            n,
            m,
        )
    }

    /// The convergence and termination tests after the QP; `Some` ends the solve.
    fn convergence_test(
        &mut self,
        kkt: &Kkt,
        callback: &mut Option<IterCallback<'a>>,
    ) -> Result<Option<End>, Error> {
        let o = self.o;
        let dnorm = inf_norm(&self.d);
        if o.print_level > 0 {
            eprintln!(
                "sqp {:4} f={:+.10e} pr={:.2e} du={:.2e} co={:.2e} |d|={dnorm:.2e} a={:.1e} nu={:.1e} {}{}",
                self.iter,
                self.f,
                kkt.primal,
                kkt.dual,
                kkt.compl,
                self.last_alpha,
                self.nu,
                self.backend.shift_text(),
                if self.in_elastic { " elastic" } else { "" }
            );
        }
        if let Some(cb) = callback.as_mut() {
            let info = IterInfo {
                iteration: self.iter,
                objective: self.f,
                inf_pr: kkt.primal,
                inf_du: kkt.dual,
                mu: 0.0,
                step_norm: self.last_step,
                restoration: self.in_elastic,
            };
            match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| cb(&info))) {
                Ok(true) => {}
                Ok(false) => return Ok(Some((Status::UserStop, "stopped by the callback".into()))),
                Err(payload) => {
                    return Err(Error::CallbackPanic {
                        callback: "intermediate",
                        message: panic_message(payload.as_ref()),
                    })
                }
            }
        }
        if kkt.within(o) {
            return Ok(Some((Status::Optimal, "optimal solution found".into())));
        }
        if self.f <= -1e20 && kkt.primal <= o.constr_viol_tol {
            return Ok(Some((
                Status::Unbounded,
                "objective below -1e20 at a feasible point".into(),
            )));
        }
        if self.x.iter().any(|v| v.abs() >= 1e20) {
            return Ok(Some((
                Status::Unbounded,
                "iterates diverge (|x| ≥ 1e20)".into(),
            )));
        }
        // First-order stationarity of the violation (the linearization cannot reduce it) is
        // only conclusive together with a negligible step, or when it persists: at a point
        // where the violated constraints have zero gradient the elastic step still moves
        // (through H) and the next linearization may be informative.
        let first_order_stuck = self.in_elastic
            && self.nu >= self.nu_max
            && kkt.primal > o.constr_viol_tol
            && self.viol - self.viol_lin <= 1e-9 * self.viol.max(1.0);
        self.stuck_count = if first_order_stuck {
            self.stuck_count + 1
        } else {
            0
        };
        let xnorm = inf_norm(&self.x);
        if first_order_stuck && (dnorm <= 1e-8 * (1.0 + xnorm) || self.stuck_count >= 5) {
            return Ok(Some((
                Status::Infeasible,
                "converged to a point of local infeasibility (elastic mode)".into(),
            )));
        }
        Ok(None)
    }

    /// Backtracking on the l1 merit function, with one second-order correction.
    fn line_search(&mut self) -> Result<LineSearch, Error> {
        let (n, m) = (self.n, self.m);
        let o = self.o;
        let dnorm = inf_norm(&self.d);
        let gd = dot(&self.grad, &self.d);
        let phi0 = merit(self.f, self.viol, self.nu);
        let dphi = model_derivative(gd, self.viol, self.viol_lin, self.nu);
        let xnorm = inf_norm(&self.x);
        let mut alpha = 1.0;
        let mut soc_done = !o.second_order_correction || m == 0;
        let mut eval_error = false;
        let b = &self.bounds;
        loop {
            if alpha * dnorm <= 1e-15 * (1.0 + xnorm) || alpha < 1e-12 {
                return Ok(LineSearch::Failed { eval_error });
            }
            if self.time_is_up() {
                return Ok(LineSearch::Failed { eval_error });
            }
            for j in 0..n {
                self.x_t[j] = (self.x[j] + alpha * self.d[j]).clamp(b.x_lower[j], b.x_upper[j]);
            }
            let trial = match self.ev.objective(&self.x_t)? {
                Some(ft) if self.ev.constraints(&self.x_t, &mut self.g_t)? => Some(ft),
                _ => None,
            };
            let Some(ft) = trial else {
                eval_error = true;
                alpha *= 0.25;
                continue;
            };
            let phit = merit(ft, l1_violation(&self.g_t, &b.g_lower, &b.g_upper), self.nu);
            if armijo(phi0, phit, alpha, dphi, o.armijo) {
                if self.ev.gradient(&self.x_t, &mut self.grad_t)?
                    && self.backend.eval_jacobian(&mut self.ev, &self.x_t, true)?
                {
                    self.f_t = ft;
                    self.last_alpha = alpha;
                    return Ok(LineSearch::Accepted);
                }
                eval_error = true;
                alpha *= 0.25;
                continue;
            }
            if alpha == 1.0 && !soc_done {
                soc_done = true;
                // constraints g(x + d) − ∇gᵀd in place of g(x)
                for i in 0..m {
                    let c = self.g_t[i] - self.jd[i];
                    self.cl_soc[i] = b.g_lower[i] - c;
                    self.cu_soc[i] = b.g_upper[i] - c;
                }
                let inp = QpIn {
                    grad: &self.grad,
                    cl: &self.cl_soc,
                    cu: &self.cu_soc,
                    dl: &self.dl,
                    du: &self.du,
                };
                if self.backend.soc(&inp, &mut self.ds, self.deadline) {
                    for j in 0..n {
                        self.x_t[j] = (self.x[j] + self.ds[j]).clamp(b.x_lower[j], b.x_upper[j]);
                    }
                    if let Some(fs) = self.ev.objective(&self.x_t)? {
                        if self.ev.constraints(&self.x_t, &mut self.g_t)? {
                            let vs = l1_violation(&self.g_t, &b.g_lower, &b.g_upper);
                            if armijo(phi0, merit(fs, vs, self.nu), 1.0, dphi, o.armijo)
                                && self.ev.gradient(&self.x_t, &mut self.grad_t)?
                                && self.backend.eval_jacobian(&mut self.ev, &self.x_t, true)?
                            {
                                self.f_t = fs;
                                self.last_alpha = -1.0; // second-order correction
                                return Ok(LineSearch::Accepted);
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
        }
    }

    /// Accept the trial point: Hessian update (BFGS or damping of the regularization), then
    /// the trial point becomes the iterate.
    fn accept_step(&mut self) {
        let n = self.n;
        self.bfgs_reset_pending = false;
        self.backend.after_step(self.last_alpha);
        for j in 0..n {
            self.s_vec[j] = self.x_t[j] - self.x[j];
        }
        self.last_step = inf_norm(&self.s_vec);
        if self.backend.bfgs().is_some() {
            // y = ∇L(x₊, λ₊) − ∇L(x, λ₊)
            for j in 0..n {
                self.y_vec[j] = self.grad_t[j] - self.grad[j];
            }
            self.backend
                .add_jacobian_change(&self.lam_qp, &mut self.y_vec);
            if let Some(b) = self.backend.bfgs() {
                b.update(&self.s_vec, &self.y_vec);
            }
        }
        std::mem::swap(&mut self.x, &mut self.x_t);
        std::mem::swap(&mut self.g, &mut self.g_t);
        std::mem::swap(&mut self.grad, &mut self.grad_t);
        self.backend.accept_trial();
        self.f = self.f_t;
        self.lam.copy_from_slice(&self.lam_qp);
        self.have_qp_multipliers = false;
        self.iter += 1;
    }

    /// After a failed line search: acceptable point, infeasibility, a BFGS reset, or failure.
    /// `None` means "continue with the next iteration".
    fn line_search_failed(&mut self, kkt: &Kkt, eval_error: bool) -> Option<End> {
        let o = self.o;
        if kkt.acceptable(o) {
            return Some((
                Status::Acceptable,
                "solved to acceptable level (no further progress)".into(),
            ));
        }
        if self.time_is_up() {
            return Some((
                Status::MaxIterations,
                "time limit (in the line search)".into(),
            ));
        }
        if self.in_elastic && self.nu >= self.nu_max && kkt.primal > o.constr_viol_tol {
            return Some((
                Status::Infeasible,
                "no progress on the infeasibility at the largest penalty (elastic mode)".into(),
            ));
        }
        if !self.bfgs_reset_pending {
            if let Some(b) = self.backend.bfgs() {
                b.reset();
                self.bfgs_reset_pending = true;
                self.iter += 1;
                return None;
            }
        }
        if eval_error {
            return Some((
                Status::EvaluationError,
                format!(
                    "line search failed at points that cannot be evaluated ({})",
                    self.ev.last_error.as_deref().unwrap_or("evaluation error")
                ),
            ));
        }
        Some((
            Status::Failure,
            "line search failed (step too small)".into(),
        ))
    }

    /// Run the iteration to its end.
    pub(super) fn run(&mut self, mut callback: Option<IterCallback<'a>>) -> Result<End, Error> {
        if let Some(end) = self.start_point()? {
            return Ok(end);
        }
        loop {
            if let Some(end) = self.limits() {
                return Ok(end);
            }
            if let Some(end) =
                self.backend
                    .model(&mut self.ev, &self.x, &self.lam, self.deadline)?
            {
                return Ok(end);
            }
            if let Some(end) = self.qp_step() {
                return Ok(end);
            }
            let kkt = self.kkt();
            if let Some(end) = self.convergence_test(&kkt, &mut callback)? {
                return Ok(end);
            }
            match self.line_search()? {
                LineSearch::Accepted => self.accept_step(),
                LineSearch::Failed { eval_error } => {
                    if let Some(end) = self.line_search_failed(&kkt, eval_error) {
                        return Ok(end);
                    }
                }
            }
        }
    }
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

/// The scaled KKT measures of the module docs of [`super`] from the stationarity residual
/// `resid = ∇f + ∇gλ − z_L + z_U`.
#[allow(clippy::too_many_arguments)]
fn kkt_measures(
    b: &Bounds,
    x: &[f64],
    g: &[f64],
    resid: &[f64],
    lam: &[f64],
    zl: &[f64],
    zu: &[f64],
    n: usize,
    m: usize,
) -> Kkt {
    let dual = inf_norm(resid);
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
