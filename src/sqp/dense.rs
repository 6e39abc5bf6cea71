//! The dense path of the SQP: `n × m` Jacobian, `n × n` Hessian (exact, regularized by
//! module [`super::hessian`], or damped BFGS), Goldfarb–Idnani QP (module [`super::qp`])
//! warm-started from the previous working set, and the elastic QP in the variables
//! `(d, p, q)` with dense `(n + 2m)`-sized matrices.
//!
//! Memory: `(4 + [BFGS] 1)·n² + 2·n·m` numbers for the model and the QP, plus
//! `3·(n + 2m)² + (n + 2m)·m` once elastic mode is entered ([`memory_bytes`]).

use std::time::Instant;

use nalgebra::DMatrix;

use super::bfgs::{DampedBfgs, QuasiNewton};
use super::driver::{Backend, QpIn, QpOut};
use super::eval::Evaluator;
use super::hessian::{self, FactorFailure, Regularization, Shift};
use super::qp::{axpy, dot, QpProblem, QpSolver, QpStatus};
use crate::error::Error;
use crate::nlp::{Bounds, Nlp, Status};

/// Estimated bytes of the dense path (all matrices, elastic mode included).
pub(super) fn memory_bytes(n: usize, m: usize, bfgs: bool) -> f64 {
    let (n, m) = (n as f64, m as f64);
    let ne = n + 2.0 * m;
    let model = (4.0 + if bfgs { 1.0 } else { 0.0 }) * n * n + 2.0 * n * m;
    let elastic = 3.0 * ne * ne + ne * m;
    8.0 * (model + elastic)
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

/// The dense model and QP workspace.
pub(super) struct Dense {
    n: usize,
    m: usize,
    exact: bool,
    jt: DMatrix<f64>,
    jt_t: DMatrix<f64>,
    hmat: DMatrix<f64>,
    factor: DMatrix<f64>,
    aat: DMatrix<f64>,
    bfgs: Option<DampedBfgs>,
    reg: Regularization,
    shift: Shift,
    qp: QpSolver,
    warm_active: Vec<usize>,
    aug_active: Vec<usize>,
    elastic: Option<Elastic>,
    /// Whether the augmentation was already dropped for the elastic QPs of this iteration.
    elastic_refactored: bool,
    /// The equality rows (for `A_𝒜A_𝒜ᵀ` and the multiplier correction).
    equality: Vec<bool>,
}

impl Dense {
    pub(super) fn new(n: usize, m: usize, exact: bool, bounds: &Bounds) -> Self {
        Dense {
            n,
            m,
            exact,
            jt: DMatrix::zeros(n, m),
            jt_t: DMatrix::zeros(n, m),
            hmat: DMatrix::zeros(n, n),
            factor: DMatrix::zeros(n, n),
            aat: DMatrix::zeros(n, n),
            bfgs: (!exact).then(|| DampedBfgs::new(n)),
            reg: Regularization::default(),
            shift: Shift::None,
            qp: QpSolver::new(n, m),
            warm_active: Vec::with_capacity(n),
            aug_active: Vec::with_capacity(n),
            elastic: None,
            elastic_refactored: false,
            equality: (0..m)
                .map(|i| bounds.g_lower[i] == bounds.g_upper[i])
                .collect(),
        }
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

/// How the solve ends when the QP Hessian has no factor.
fn no_factor(e: FactorFailure) -> (Status, String) {
    match e {
        FactorFailure::NotPositiveDefinite => (
            Status::Failure,
            "the QP Hessian could not be made positive definite".into(),
        ),
        FactorFailure::TimeLimit => (
            Status::MaxIterations,
            "time limit (in the Hessian factorization)".into(),
        ),
    }
}

impl Backend for Dense {
    fn path(&self) -> &'static str {
        "dense"
    }

    fn eval_jacobian<P: Nlp + ?Sized>(
        &mut self,
        ev: &mut Evaluator<'_, P>,
        x: &[f64],
        trial: bool,
    ) -> Result<bool, Error> {
        ev.jacobian(x, if trial { &mut self.jt_t } else { &mut self.jt })
    }

    fn accept_trial(&mut self) {
        std::mem::swap(&mut self.jt, &mut self.jt_t);
    }

    fn jac_mul(&self, d: &[f64], out: &mut [f64]) {
        let n = self.n;
        for i in 0..self.m {
            out[i] = dot(&self.jt.as_slice()[i * n..(i + 1) * n], d);
        }
    }

    fn jac_t_mul_add(&self, lam: &[f64], out: &mut [f64]) {
        let n = self.n;
        for i in 0..self.m {
            if lam[i] != 0.0 {
                axpy(lam[i], &self.jt.as_slice()[i * n..(i + 1) * n], out);
            }
        }
    }

    fn add_jacobian_change(&self, lam: &[f64], y: &mut [f64]) {
        let n = self.n;
        for i in 0..self.m {
            if lam[i] != 0.0 {
                let (a, c) = (
                    &self.jt_t.as_slice()[i * n..(i + 1) * n],
                    &self.jt.as_slice()[i * n..(i + 1) * n],
                );
                for j in 0..n {
                    y[j] += lam[i] * (a[j] - c[j]);
                }
            }
        }
    }

    fn model<P: Nlp + ?Sized>(
        &mut self,
        ev: &mut Evaluator<'_, P>,
        x: &[f64],
        lam: &[f64],
        deadline: Option<Instant>,
    ) -> Result<Option<(Status, String)>, Error> {
        let (n, m) = (self.n, self.m);
        if self.exact {
            if !ev.hessian(x, lam, &mut self.hmat)? {
                return Ok(Some((
                    Status::EvaluationError,
                    format!(
                        "cannot evaluate the Hessian ({})",
                        ev.last_error.as_deref().unwrap_or("evaluation error")
                    ),
                )));
            }
        } else if let Some(b) = &self.bfgs {
            self.hmat.copy_from(&b.b);
        }
        // A_𝒜A_𝒜ᵀ of the equalities and the previous working set (exact Hessian only; built
        // only when W itself is not positive definite)
        let (jt, warm_active, equality) = (&self.jt, &self.warm_active, &self.equality);
        let mut build_aat = |a: &mut DMatrix<f64>| {
            a.fill(0.0);
            let mut any = false;
            for i in 0..m {
                if equality[i] {
                    add_outer(a, &jt.as_slice()[i * n..(i + 1) * n]);
                    any = true;
                }
            }
            for &id in warm_active {
                if id < 2 * m {
                    let i = id % m;
                    if !equality[i] {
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
        let build: Option<hessian::BuildAat<'_>> = if self.exact {
            Some(&mut build_aat)
        } else {
            None
        };
        match self
            .reg
            .factor(&self.hmat, build, &mut self.aat, &mut self.factor, deadline)
        {
            Ok(s) => self.shift = s,
            Err(e) => return Ok(Some(no_factor(e))),
        }
        // the expected active set of the augmentation, for the multiplier correction
        self.aug_active.clear();
        self.aug_active.extend_from_slice(&self.warm_active);
        self.elastic_refactored = false;
        Ok(None)
    }

    fn qp(&mut self, inp: &QpIn<'_>, out: &mut QpOut<'_>, deadline: Option<Instant>) -> bool {
        self.qp.deadline = deadline;
        let st = self.qp.solve(
            &QpProblem {
                hessian_factor: &self.factor,
                gradient: inp.grad,
                a_t: &self.jt,
                a_lower: inp.cl,
                a_upper: inp.cu,
                x_lower: inp.dl,
                x_upper: inp.du,
            },
            &self.warm_active,
        );
        out.d.copy_from_slice(self.qp.x());
        out.lam.copy_from_slice(self.qp.lambda());
        out.zl.copy_from_slice(self.qp.z_lower());
        out.zu.copy_from_slice(self.qp.z_upper());
        st == QpStatus::Optimal
    }

    fn commit_qp(&mut self) {
        self.warm_active.clear();
        self.warm_active.extend_from_slice(self.qp.active_set());
    }

    fn elastic(
        &mut self,
        inp: &QpIn<'_>,
        nu: f64,
        out: &mut QpOut<'_>,
        deadline: Option<Instant>,
    ) -> Result<(), (Status, String)> {
        let (n, m) = (self.n, self.m);
        // the augmentation is neutral only while the linearized constraints hold: the
        // elastic QP relaxes them, so it gets W + τI alone
        if !self.elastic_refactored {
            self.elastic_refactored = true;
            if self.shift.rho() > 0.0 {
                match self
                    .reg
                    .factor(&self.hmat, None, &mut self.aat, &mut self.factor, deadline)
                {
                    Ok(s) => self.shift = s,
                    Err(e) => return Err(no_factor(e)),
                }
            }
        }
        let el = self.elastic.get_or_insert_with(|| Elastic::new(n, m));
        el.qp.deadline = deadline;
        let st = el.solve(
            &self.factor,
            inp.grad,
            &self.jt,
            inp.cl,
            inp.cu,
            inp.dl,
            inp.du,
            nu,
        );
        if st == QpStatus::TimeLimit {
            return Err((Status::MaxIterations, "time limit (in the QP)".into()));
        }
        if st != QpStatus::Optimal {
            return Err((Status::Failure, format!("the elastic QP failed ({st:?})")));
        }
        out.d.copy_from_slice(&el.qp.x()[..n]);
        // the elastic working set in the ids of the plain QP (slack bounds dropped): warm
        // start of the next QP and the active set of the shift
        let ne = n + 2 * m;
        self.warm_active.clear();
        for &e in el.qp.active_set() {
            if e < 2 * m + n {
                self.warm_active.push(e);
            } else if (2 * m + ne..2 * m + ne + n).contains(&e) {
                self.warm_active.push(e - ne + n);
            }
        }
        out.lam.copy_from_slice(el.qp.lambda());
        out.zl.copy_from_slice(&el.qp.z_lower()[..n]);
        out.zu.copy_from_slice(&el.qp.z_upper()[..n]);
        Ok(())
    }

    fn correct_multipliers(&self, jd: &[f64], out: &mut QpOut<'_>) {
        // With H = W + ρ·A_𝒜A_𝒜ᵀ (+ τI) the QP's stationarity reads
        // Wd + ∇f + Σᵢ aᵢ(λᵢ + ρ·aᵢᵀd) + … = 0: the multipliers of the model with W are
        // λᵢ + ρ·aᵢᵀd (without this, ρ·aᵢᵀd = −ρ·gᵢ pollutes λ and so the next W).
        let (n, m) = (self.n, self.m);
        let rho = self.shift.rho();
        if rho > 0.0 {
            for i in 0..m {
                if self.equality[i] {
                    out.lam[i] += rho * jd[i];
                }
            }
            for &id in &self.aug_active {
                if id < 2 * m {
                    let i = id % m;
                    if !self.equality[i] {
                        out.lam[i] += rho * jd[i];
                    }
                } else {
                    let j = (id - 2 * m) % n;
                    if out.zl[j] > 0.0 {
                        out.zl[j] -= rho * out.d[j];
                    } else {
                        out.zu[j] += rho * out.d[j];
                    }
                }
            }
        }
    }

    fn soc(&mut self, inp: &QpIn<'_>, ds: &mut [f64], deadline: Option<Instant>) -> bool {
        self.qp.deadline = deadline;
        let st = self.qp.solve(
            &QpProblem {
                hessian_factor: &self.factor,
                gradient: inp.grad,
                a_t: &self.jt,
                a_lower: inp.cl,
                a_upper: inp.cu,
                x_lower: inp.dl,
                x_upper: inp.du,
            },
            &self.warm_active,
        );
        if st == QpStatus::Optimal {
            ds.copy_from_slice(self.qp.x());
            true
        } else {
            false
        }
    }

    fn shift_text(&self) -> String {
        format!("{:?}", self.shift)
    }

    fn after_step(&mut self, last_alpha: f64) {
        // Levenberg–Marquardt-style damping of the exact Hessian: a short step (α < 0.1)
        // raises the next shift to ≥ 10× this one, full steps let it decay by 4 per iteration
        if self.exact {
            let s_h = (0..self.n)
                .map(|i| self.hmat[(i, i)].abs())
                .fold(1.0, f64::max);
            damping_update(&mut self.reg, self.shift.tau(), s_h, last_alpha);
        }
    }

    fn bfgs(&mut self) -> Option<&mut dyn QuasiNewton> {
        self.bfgs.as_mut().map(|b| b as &mut dyn QuasiNewton)
    }
}

/// The damping rule shared by both paths (see [`super::hessian`]).
pub(crate) fn damping_update(reg: &mut Regularization, used: f64, s_h: f64, last_alpha: f64) {
    if last_alpha > 0.0 && last_alpha < 0.1 {
        reg.damping = (10.0 * used).max(1e-4 * s_h);
    } else if last_alpha == 1.0 || last_alpha < 0.0 {
        reg.damping /= 4.0;
        if reg.damping < 1e-8 * s_h {
            reg.damping = 0.0;
        }
    }
}
