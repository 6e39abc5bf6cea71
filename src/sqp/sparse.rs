//! The sparse path of the SQP: the Jacobian and the exact Hessian of the Lagrangian stay in
//! the problem's triplet form, every QP (plain, elastic, second-order correction) is solved
//! by the interior-point method of [`super::ipqp`] on one sparse KKT matrix whose symbolic
//! factorization ([`super::kkt`]) is computed once per solve.
//!
//! **Convexification by inertia.** With `W = ∇²ₓₓL(x, λ)` the QP Hessian is `W + τI` with the
//! smallest `τ` of `0, τ₀, 4τ₀, 16τ₀, …` (`τ₀ = max(10⁻⁸·s, τ_prev/4)`, `s = max(1,
//! maxᵢ|Wᵢᵢ|)`, as in the dense path) for which the KKT factorization shows the inertia
//! `(n, m, 0)`: `W + τI` positive definite on the null space of the equality constraints
//! (the sparse counterpart of the dense path's `W + ρA_𝒜A_𝒜ᵀ`, without forming `AᵀA`).
//! That makes the QP strictly convex on its feasible set. The elastic QP has no hard
//! equalities, so its inertia test asks more (`W + τI + AᵀD⁻¹A ≻ 0`) and its `τ` is searched
//! the same way, starting from the plain QP's. The Levenberg–Marquardt-style damping after
//! short steps is the dense path's (a floor on `τ`).
//!
//! **Quasi-Newton.** Without an exact Hessian (or with `hessian = bfgs`) the model is the
//! limited-memory damped BFGS matrix `σI + G E Gᵀ` of [`super::lbfgs`]: the KKT matrix has
//! `σI` in its Hessian block (no Hessian pattern at all) and the interior-point QP adds the
//! `2k` low-rank columns by Sherman–Morrison–Woodbury. The matrix is positive definite, so
//! the inertia search ends at the first try.
//!
//! **Elastic mode** is the same interior-point QP with the elastic variables `p, q ≥ 0` of
//! every row eliminated into the row diagonal of the KKT matrix: no matrix of size `n + 2m`.
//!
//! Memory: the KKT factor `L` (its size is known from the symbolic analysis before any
//! numeric work), the KKT values and indices, `O(n + m)` vectors, and with quasi-Newton the
//! pairs, the columns and `K₀⁻¹U`: `O(k(n + m))` ([`Sparse::memory_bytes`]).

use std::time::Instant;

use super::bfgs::QuasiNewton;
use super::dense::damping_update;
use super::driver::{Backend, QpIn, QpOut};
use super::eval::Evaluator;
use super::hessian::Regularization;
use super::ipqp::{IpQp, IpStatus, LowRank, QpMatrices, QpVectors};
use super::kkt::{AnalyzeError, SparseLdlt};
use super::lbfgs::LimitedBfgs;
use crate::error::Error;
use crate::nlp::{Nlp, Pattern, Status};

const TAU_MIN: f64 = 1e-8;
const TAU_GROWTH: f64 = 4.0;

/// The sparse model and QP workspace.
pub(super) struct Sparse {
    n: usize,
    m: usize,
    j_rows: Vec<usize>,
    j_cols: Vec<usize>,
    j_vals: Vec<f64>,
    j_vals_t: Vec<f64>,
    j_slots: Vec<usize>,
    h_rows: Vec<usize>,
    h_cols: Vec<usize>,
    h_vals: Vec<f64>,
    h_slots: Vec<usize>,
    kkt: SparseLdlt,
    ip: IpQp,
    reg: Regularization,
    /// `τ` of the last successful QP solve (added to `σ` with quasi-Newton).
    tau: f64,
    s_h: f64,
    /// The limited-memory BFGS model, when there is no exact Hessian.
    qn: Option<LimitedBfgs>,
}

impl Sparse {
    /// Symbolic analysis of the KKT pattern (no numeric allocation yet). Without `hess` the
    /// model is limited-memory BFGS with `lbfgs_memory` pairs.
    pub(super) fn analyze(
        n: usize,
        m: usize,
        jac: &Pattern,
        hess: Option<&Pattern>,
        lbfgs_memory: usize,
    ) -> Result<Self, AnalyzeError> {
        let empty = Pattern::empty(n, n);
        let qn = hess.is_none().then(|| LimitedBfgs::new(n, lbfgs_memory));
        let hess = hess.unwrap_or(&empty);
        let (mut rows, mut cols) = (Vec::new(), Vec::new());
        for (&r, &c) in hess.rows.iter().zip(&hess.cols) {
            rows.push(r);
            cols.push(c);
        }
        for (&r, &c) in jac.rows.iter().zip(&jac.cols) {
            rows.push(n + r);
            cols.push(c);
        }
        let (kkt, slots) = SparseLdlt::analyze(n + m, &rows, &cols)?;
        let nh = hess.nnz();
        Ok(Sparse {
            n,
            m,
            j_rows: jac.rows.clone(),
            j_cols: jac.cols.clone(),
            j_vals: Vec::new(),
            j_vals_t: Vec::new(),
            j_slots: slots[nh..].to_vec(),
            h_rows: hess.rows.clone(),
            h_cols: hess.cols.clone(),
            h_vals: Vec::new(),
            h_slots: slots[..nh].to_vec(),
            kkt,
            ip: IpQp::new(0, 0),
            reg: Regularization::default(),
            tau: 0.0,
            s_h: 1.0,
            qn,
        })
    }

    /// Estimated bytes of the whole sparse path (factor from the symbolic analysis).
    pub(super) fn memory_bytes(&self) -> f64 {
        let (n, m) = (self.n as f64, self.m as f64);
        let nj = self.j_rows.len() as f64;
        let nh = self.h_rows.len() as f64;
        // quasi-Newton: pairs and columns (4k·n), U and Z (2k·(2n + m)), capacitance
        let qn = self.qn.as_ref().map_or(0.0, |q| {
            let r = q.max_rank() as f64;
            2.0 * r * n + r * (2.0 * n + m) + r * r
        });
        self.kkt.factor_bytes() + 8.0 * (5.0 * nj + 4.0 * nh) + 8.0 * (60.0 * (n + m) + qn)
    }

    /// Entries of the KKT factor and whether it is supernodal.
    pub(super) fn factor_info(&self) -> (usize, bool) {
        (self.kkt.factor_nnz(), self.kkt.is_supernodal())
    }

    /// Allocate the numeric work (after the memory check).
    pub(super) fn allocate(&mut self) -> Result<(), AnalyzeError> {
        self.kkt.allocate()?;
        self.j_vals = vec![0.0; self.j_rows.len()];
        self.j_vals_t = vec![0.0; self.j_rows.len()];
        self.h_vals = vec![0.0; self.h_rows.len()];
        let rank = self.qn.as_ref().map_or(0, LimitedBfgs::max_rank);
        self.ip = IpQp::with_rank(self.n, self.m, rank);
        Ok(())
    }

    /// Interior-point iterations and KKT factorizations so far.
    pub(super) fn qp_counts(&self) -> (usize, usize) {
        (self.ip.total_iterations(), self.ip.factorizations())
    }

    /// Solve one QP, searching `τ` by inertia from `tau_start` (see the module docs).
    fn solve_convexified(
        &mut self,
        v: &QpVectors<'_>,
        tau_first: Option<f64>,
        deadline: Option<Instant>,
    ) -> IpStatus {
        let floor = self.reg.damping;
        let mut tau = match tau_first {
            Some(t) => t.max(floor),
            None => floor,
        };
        let mut tried_zero = tau > 0.0;
        loop {
            let sigma = self.qn.as_ref().map_or(0.0, LimitedBfgs::sigma);
            let low_rank = self.qn.as_ref().map(|q| LowRank {
                cols: q.columns(),
                signs: q.signs(),
            });
            let mat = QpMatrices {
                n: self.n,
                m: self.m,
                h_rows: &self.h_rows,
                h_cols: &self.h_cols,
                h_vals: &self.h_vals,
                h_slots: &self.h_slots,
                j_rows: &self.j_rows,
                j_cols: &self.j_cols,
                j_vals: &self.j_vals,
                j_slots: &self.j_slots,
                tau: sigma + tau,
                low_rank,
            };
            let st = self.ip.solve(&mat, v, &mut self.kkt, deadline);
            if st != IpStatus::WrongInertia && st != IpStatus::Numerical {
                self.tau = tau;
                if tau > 0.0 {
                    self.reg.last_tau = tau;
                }
                return st;
            }
            if deadline.is_some_and(|t| Instant::now() > t) {
                return IpStatus::IterationLimit;
            }
            // nearly dependent quasi-Newton pairs (an ill-conditioned Woodbury
            // capacitance): start the model again from σI before convexifying
            if st == IpStatus::Numerical {
                if let Some(q) = self.qn.as_mut().filter(|q| !q.signs().is_empty()) {
                    q.reset();
                    continue;
                }
            }
            if tau > 1e20 * self.s_h {
                return st;
            }
            tau = if !tried_zero || tau == 0.0 {
                tried_zero = true;
                (TAU_MIN * self.s_h).max(self.reg.last_tau / 4.0)
            } else {
                tau * TAU_GROWTH
            };
        }
    }

    fn copy_out(&self, out: &mut QpOut<'_>) {
        out.d.copy_from_slice(self.ip.x());
        out.lam.copy_from_slice(self.ip.lambda());
        out.zl.copy_from_slice(self.ip.z_lower());
        out.zu.copy_from_slice(self.ip.z_upper());
    }
}

fn vectors<'a>(inp: &'a QpIn<'a>, elastic: Option<(f64, f64)>) -> QpVectors<'a> {
    QpVectors {
        c: inp.grad,
        row_lower: inp.cl,
        row_upper: inp.cu,
        x_lower: inp.dl,
        x_upper: inp.du,
        elastic,
    }
}

impl Backend for Sparse {
    fn path(&self) -> &'static str {
        "sparse"
    }

    fn details(&self) -> String {
        let (nnz, sn) = self.factor_info();
        let (it, fac) = self.qp_counts();
        let model = match &self.qn {
            Some(q) => format!(", limited-memory BFGS ({} pairs)", q.max_rank() / 2),
            None => String::new(),
        };
        format!(
            ": {} KKT factor with {nnz} entries, {it} interior-point QP iterations, {fac} factorizations, {} polished QPs{model}",
            if sn { "supernodal" } else { "simplicial" },
            self.ip.polished()
        )
    }

    fn eval_jacobian<P: Nlp + ?Sized>(
        &mut self,
        ev: &mut Evaluator<'_, P>,
        x: &[f64],
        trial: bool,
    ) -> Result<bool, Error> {
        ev.jacobian_values(
            x,
            if trial {
                &mut self.j_vals_t
            } else {
                &mut self.j_vals
            },
        )
    }

    fn accept_trial(&mut self) {
        std::mem::swap(&mut self.j_vals, &mut self.j_vals_t);
    }

    fn jac_mul(&self, d: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for k in 0..self.j_rows.len() {
            out[self.j_rows[k]] += self.j_vals[k] * d[self.j_cols[k]];
        }
    }

    fn jac_t_mul_add(&self, lam: &[f64], out: &mut [f64]) {
        for k in 0..self.j_rows.len() {
            out[self.j_cols[k]] += self.j_vals[k] * lam[self.j_rows[k]];
        }
    }

    fn add_jacobian_change(&self, lam: &[f64], y: &mut [f64]) {
        for k in 0..self.j_rows.len() {
            y[self.j_cols[k]] += (self.j_vals_t[k] - self.j_vals[k]) * lam[self.j_rows[k]];
        }
    }

    fn model<P: Nlp + ?Sized>(
        &mut self,
        ev: &mut Evaluator<'_, P>,
        x: &[f64],
        lam: &[f64],
        _deadline: Option<Instant>,
    ) -> Result<Option<(Status, String)>, Error> {
        // only an O(nnz) Hessian evaluation here: the factorizations are in the QP, which
        // checks the deadline
        if let Some(q) = &self.qn {
            self.s_h = q.sigma().max(1.0);
            return Ok(None);
        }
        if !ev.hessian_values(x, lam, &mut self.h_vals)? {
            return Ok(Some((
                Status::EvaluationError,
                format!(
                    "cannot evaluate the Hessian ({})",
                    ev.last_error.as_deref().unwrap_or("evaluation error")
                ),
            )));
        }
        let mut s: f64 = 1.0;
        for k in 0..self.h_rows.len() {
            if self.h_rows[k] == self.h_cols[k] {
                s = s.max(self.h_vals[k].abs());
            }
        }
        self.s_h = s;
        Ok(None)
    }

    fn qp(&mut self, inp: &QpIn<'_>, out: &mut QpOut<'_>, deadline: Option<Instant>) -> bool {
        let v = vectors(inp, None);
        let st = self.solve_convexified(&v, None, deadline);
        self.copy_out(out);
        st == IpStatus::Optimal
    }

    fn commit_qp(&mut self) {}

    fn elastic(
        &mut self,
        inp: &QpIn<'_>,
        nu: f64,
        out: &mut QpOut<'_>,
        deadline: Option<Instant>,
    ) -> Result<(), (Status, String)> {
        let eps = 1e-6 * self.s_h;
        let v = vectors(inp, Some((nu, eps)));
        let st = self.solve_convexified(&v, Some(self.tau), deadline);
        if st != IpStatus::Optimal {
            return Err((Status::Failure, format!("the elastic QP failed ({st:?})")));
        }
        self.copy_out(out);
        Ok(())
    }

    fn correct_multipliers(&self, _jd: &[f64], _out: &mut QpOut<'_>) {}

    fn soc(&mut self, inp: &QpIn<'_>, ds: &mut [f64], deadline: Option<Instant>) -> bool {
        let v = vectors(inp, None);
        let st = self.solve_convexified(&v, Some(self.tau), deadline);
        if st == IpStatus::Optimal {
            ds.copy_from_slice(self.ip.x());
            true
        } else {
            false
        }
    }

    fn shift_text(&self) -> String {
        format!("tau={:.1e} ipqp={}", self.tau, self.ip.iterations())
    }

    fn after_step(&mut self, last_alpha: f64) {
        if self.qn.is_none() {
            damping_update(&mut self.reg, self.tau, self.s_h, last_alpha);
        }
    }

    fn bfgs(&mut self) -> Option<&mut dyn QuasiNewton> {
        self.qn.as_mut().map(|q| q as &mut dyn QuasiNewton)
    }
}
