//! Sparse QP subproblems of the SQP: a primal-dual interior-point method (Mehrotra's
//! predictor-corrector) on the sparse KKT system of module [`super::kkt`].
//!
//! ```text
//!     minimize    ½ dᵀ(H + τI)d + cᵀd  [+ ν Σᵢ(pᵢ + qᵢ) + ½ε‖(p, q)‖²]     (elastic)
//!     subject to  l_A ≤ A d [+ p − q] ≤ u_A,   l_x ≤ d ≤ u_x,   [p, q ≥ 0]
//! ```
//!
//! Rows with `l_A = u_A` are equalities `aᵢᵀd (+pᵢ − qᵢ) = bᵢ`, other rows get a slack
//! `sᵢ = aᵢᵀd (+pᵢ − qᵢ)` with the bounds `l_A ≤ s ≤ u_A`; rows without finite bounds are
//! dropped, fixed variables (`l_x = u_x`) stay at their value. The iterates `d, s, p, q` stay
//! strictly inside their bounds; every finite bound `k` has a distance `wₖ > 0` (e.g.
//! `d_j − l_j`) and a multiplier `zₖ > 0`, and the method follows `wₖzₖ = μ → 0`. With the
//! Lagrangian `½dᵀHd + cᵀd − yᵀ(Ad + p − q − s) − Σ zₖwₖ`, one Newton step eliminates the
//! bound multipliers, slacks and elastic variables and solves
//!
//! ```text
//!     [ H + τI + Σ_d    Aᵀ ] [ Δd ]   [ e_d ]      Σ_d = z_l/w_l + z_u/w_u,
//!     [ A              −δ  ] [−Δy ] = [ e_c ],     δᵢ = 1/Σ_sᵢ + 1/(ε + z_pᵢ/pᵢ) + 1/(ε + z_qᵢ/qᵢ)
//! ```
//!
//! (`δᵢ = 0` for an equality row outside elastic mode, factored with `−δ_c = −1e-10` and
//! refined). Each iteration factors once and solves twice: the affine direction
//! (`μ = 0`) and the corrector with target `σμ`, `σ = (μ_aff/μ)³`, including the second-order
//! term `Δw_aff Δz_aff`. One step length `α` (fraction to the boundary 0.995) for primal and
//! dual variables. The KKT factorization also checks the inertia: a pivot of the wrong sign
//! means `H + τI` is not positive definite on the null space of the equalities, and the solve
//! ends with [`IpStatus::WrongInertia`] so that the caller raises `τ`.
//!
//! **Ends**: [`IpStatus::Optimal`] when the primal residual, dual residual and `μ` are below
//! `1e-10` relative to the data (`1e-7` after a stall); [`IpStatus::Infeasible`] when the
//! multipliers exceed `1e10·max(1, ‖c‖_∞, ν)` while the primal residual stays, the usual
//! sign of inconsistent constraints; [`IpStatus::IterationLimit`] after 200 iterations or
//! at the deadline.
//!
//! Multipliers are returned in Ipopt's convention for the QP (`(H + τI)d + c + Aᵀλ − z_L +
//! z_U = 0`, so `λ = −y`). All work arrays are allocated in [`IpQp::new`].

use std::time::Instant;

use super::kkt::SparseLdlt;

/// How an interior-point QP solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IpStatus {
    Optimal,
    Infeasible,
    IterationLimit,
    /// `H + τI` is not positive definite on the null space of the equality rows.
    WrongInertia,
    /// The factorization failed (non-finite values).
    Numerical,
}

/// The matrices of the QP in triplet form, with their slots in the KKT matrix.
pub struct QpMatrices<'a> {
    pub n: usize,
    pub m: usize,
    /// Lower triangle of `H` (Hessian pattern order).
    pub h_rows: &'a [usize],
    pub h_cols: &'a [usize],
    pub h_vals: &'a [f64],
    pub h_slots: &'a [usize],
    /// `A` (rows = constraints, cols = variables).
    pub j_rows: &'a [usize],
    pub j_cols: &'a [usize],
    pub j_vals: &'a [f64],
    pub j_slots: &'a [usize],
    /// Identity shift `τ ≥ 0` of `H`.
    pub tau: f64,
}

/// The vectors of one QP.
pub struct QpVectors<'a> {
    pub c: &'a [f64],
    pub row_lower: &'a [f64],
    pub row_upper: &'a [f64],
    pub x_lower: &'a [f64],
    pub x_upper: &'a [f64],
    /// `Some((ν, ε))`: the elastic QP.
    pub elastic: Option<(f64, f64)>,
}

const FRAC: f64 = 0.995;
const DELTA_C: f64 = 1e-10;
const MAX_ITER: usize = 200;
/// Pivots below this magnitude count as zero (singular KKT matrix).
const PIVOT_TOL: f64 = 1e-280;

/// Workspace of the interior-point QP solver for fixed dimensions.
pub struct IpQp {
    n: usize,
    m: usize,
    d: Vec<f64>,
    s: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    y: Vec<f64>,
    zl: Vec<f64>,
    zu: Vec<f64>,
    wl: Vec<f64>,
    wu: Vec<f64>,
    zp: Vec<f64>,
    zq: Vec<f64>,
    // directions (affine kept for the corrector)
    dd: Vec<f64>,
    ds: Vec<f64>,
    dp: Vec<f64>,
    dq: Vec<f64>,
    dy: Vec<f64>,
    dzl: Vec<f64>,
    dzu: Vec<f64>,
    dwl: Vec<f64>,
    dwu: Vec<f64>,
    dzp: Vec<f64>,
    dzq: Vec<f64>,
    a_dd: Vec<f64>,
    a_ds: Vec<f64>,
    a_dp: Vec<f64>,
    a_dq: Vec<f64>,
    a_dzl: Vec<f64>,
    a_dzu: Vec<f64>,
    a_dwl: Vec<f64>,
    a_dwu: Vec<f64>,
    a_dzp: Vec<f64>,
    a_dzq: Vec<f64>,
    // residuals and scratch
    r_d: Vec<f64>,
    r_s: Vec<f64>,
    r_p: Vec<f64>,
    r_q: Vec<f64>,
    r_c: Vec<f64>,
    sig_s: Vec<f64>,
    dp_diag: Vec<f64>,
    dq_diag: Vec<f64>,
    e_s: Vec<f64>,
    e_p: Vec<f64>,
    e_q: Vec<f64>,
    rhs: Vec<f64>,
    sol: Vec<f64>,
    reg: Vec<f64>,
    zero: Vec<f64>,
    hd: Vec<f64>,
    ad: Vec<f64>,
    aty: Vec<f64>,
    // classification
    fixed: Vec<bool>,
    eq_row: Vec<bool>,
    free_row: Vec<bool>,
    // results (Ipopt convention)
    lambda: Vec<f64>,
    z_lower: Vec<f64>,
    z_upper: Vec<f64>,
    iterations: usize,
    total_iterations: usize,
    polished: usize,
    act_var: Vec<u8>,
    act_row: Vec<u8>,
    dfix: Vec<f64>,
    factorizations: usize,
}

impl IpQp {
    pub fn new(n: usize, m: usize) -> Self {
        let vn = || vec![0.0; n];
        let vm = || vec![0.0; m];
        IpQp {
            n,
            m,
            d: vn(),
            s: vm(),
            p: vm(),
            q: vm(),
            y: vm(),
            zl: vn(),
            zu: vn(),
            wl: vm(),
            wu: vm(),
            zp: vm(),
            zq: vm(),
            dd: vn(),
            ds: vm(),
            dp: vm(),
            dq: vm(),
            dy: vm(),
            dzl: vn(),
            dzu: vn(),
            dwl: vm(),
            dwu: vm(),
            dzp: vm(),
            dzq: vm(),
            a_dd: vn(),
            a_ds: vm(),
            a_dp: vm(),
            a_dq: vm(),
            a_dzl: vn(),
            a_dzu: vn(),
            a_dwl: vm(),
            a_dwu: vm(),
            a_dzp: vm(),
            a_dzq: vm(),
            r_d: vn(),
            r_s: vm(),
            r_p: vm(),
            r_q: vm(),
            r_c: vm(),
            sig_s: vm(),
            dp_diag: vm(),
            dq_diag: vm(),
            e_s: vm(),
            e_p: vm(),
            e_q: vm(),
            rhs: vec![0.0; n + m],
            sol: vec![0.0; n + m],
            reg: vec![0.0; n + m],
            zero: vec![0.0; n + m],
            hd: vn(),
            ad: vm(),
            aty: vn(),
            fixed: vec![false; n],
            eq_row: vec![false; m],
            free_row: vec![false; m],
            lambda: vm(),
            z_lower: vn(),
            z_upper: vn(),
            iterations: 0,
            total_iterations: 0,
            polished: 0,
            act_var: vec![0; n],
            act_row: vec![0; m],
            dfix: vn(),
            factorizations: 0,
        }
    }

    /// The step `d` of the last solve.
    pub fn x(&self) -> &[f64] {
        &self.d
    }
    pub fn lambda(&self) -> &[f64] {
        &self.lambda
    }
    pub fn z_lower(&self) -> &[f64] {
        &self.z_lower
    }
    pub fn z_upper(&self) -> &[f64] {
        &self.z_upper
    }
    /// Interior-point iterations of the last solve.
    pub fn iterations(&self) -> usize {
        self.iterations
    }
    /// KKT factorizations over the lifetime of this workspace.
    pub fn factorizations(&self) -> usize {
        self.factorizations
    }
    /// Solves whose result was replaced by the active-set polish.
    pub fn polished(&self) -> usize {
        self.polished
    }
    /// Interior-point iterations over the lifetime of this workspace.
    pub fn total_iterations(&self) -> usize {
        self.total_iterations
    }

    /// Solve the QP (see the module docs).
    pub fn solve(
        &mut self,
        mat: &QpMatrices,
        v: &QpVectors,
        kkt: &mut SparseLdlt,
        deadline: Option<Instant>,
    ) -> IpStatus {
        let (n, m) = (self.n, self.m);
        debug_assert_eq!((mat.n, mat.m), (n, m));
        let (nu, eps) = v.elastic.unwrap_or((0.0, 0.0));
        let elastic = v.elastic.is_some();
        self.iterations = 0;
        // ---- classification and scales ----
        let mut data_scale: f64 = 1.0;
        for j in 0..n {
            self.fixed[j] = v.x_lower[j] == v.x_upper[j];
        }
        for i in 0..m {
            let (l, u) = (v.row_lower[i], v.row_upper[i]);
            self.eq_row[i] = l == u;
            self.free_row[i] = !l.is_finite() && !u.is_finite();
            for b in [l, u] {
                if b.is_finite() {
                    data_scale = data_scale.max(b.abs());
                }
            }
        }
        let c_scale = v.c.iter().fold(1.0f64, |a, x| a.max(x.abs())).max(nu);
        // ---- starting point ----
        let margin = |l: f64, u: f64| -> (f64, f64) {
            let w = u - l;
            let ml = if l.is_finite() {
                (1e-2 * l.abs().max(1.0)).min(if w.is_finite() { 0.25 * w } else { f64::MAX })
            } else {
                0.0
            };
            let mu = if u.is_finite() {
                (1e-2 * u.abs().max(1.0)).min(if w.is_finite() { 0.25 * w } else { f64::MAX })
            } else {
                0.0
            };
            (l + ml, u - mu)
        };
        for j in 0..n {
            let (l, u) = (v.x_lower[j], v.x_upper[j]);
            if self.fixed[j] {
                self.d[j] = l;
            } else {
                let (lo, hi) = margin(l, u);
                self.d[j] = 0.0f64.clamp(lo, hi);
            }
            self.zl[j] = if l.is_finite() && !self.fixed[j] {
                1.0
            } else {
                0.0
            };
            self.zu[j] = if u.is_finite() && !self.fixed[j] {
                1.0
            } else {
                0.0
            };
        }
        mul_a(mat, &self.d, &mut self.ad);
        for i in 0..m {
            let (l, u) = (v.row_lower[i], v.row_upper[i]);
            self.y[i] = 0.0;
            let r = if self.eq_row[i] { l - self.ad[i] } else { 0.0 };
            if elastic && !self.free_row[i] {
                self.p[i] = r.max(0.0) + 1e-2 * (1.0 + r.abs());
                self.q[i] = (-r).max(0.0) + 1e-2 * (1.0 + r.abs());
                self.zp[i] = nu.max(1e-2);
                self.zq[i] = nu.max(1e-2);
            } else {
                self.p[i] = 0.0;
                self.q[i] = 0.0;
                self.zp[i] = 0.0;
                self.zq[i] = 0.0;
            }
            if !self.eq_row[i] && !self.free_row[i] {
                let (lo, hi) = margin(l, u);
                self.s[i] = (self.ad[i] + self.p[i] - self.q[i]).clamp(lo, hi);
                self.wl[i] = if l.is_finite() { 1.0 } else { 0.0 };
                self.wu[i] = if u.is_finite() { 1.0 } else { 0.0 };
            } else {
                self.s[i] = 0.0;
                self.wl[i] = 0.0;
                self.wu[i] = 0.0;
            }
        }
        let mut best_err = f64::INFINITY;
        let mut stall = 0usize;
        let mut status = IpStatus::IterationLimit;
        for iter in 0..MAX_ITER {
            self.iterations = iter;
            if deadline.is_some_and(|t| Instant::now() > t) {
                status = IpStatus::IterationLimit;
                break;
            }
            // ---- residuals ----
            mul_h(mat, &self.d, &mut self.hd);
            mul_a(mat, &self.d, &mut self.ad);
            for j in 0..n {
                self.r_d[j] = self.hd[j] + mat.tau * self.d[j] + v.c[j] - self.zl[j] + self.zu[j];
            }
            // − Aᵀy
            self.aty.fill(0.0);
            for k in 0..mat.j_rows.len() {
                let (i, j) = (mat.j_rows[k], mat.j_cols[k]);
                self.aty[j] += mat.j_vals[k] * self.y[i];
            }
            let mut aty_norm: f64 = 0.0;
            for j in 0..n {
                self.r_d[j] -= self.aty[j];
                aty_norm = aty_norm.max(self.aty[j].abs());
            }
            for j in 0..n {
                if self.fixed[j] {
                    self.r_d[j] = 0.0;
                }
            }
            let mut mu_sum = 0.0;
            let mut count = 0usize;
            for j in 0..n {
                if self.fixed[j] {
                    continue;
                }
                if v.x_lower[j].is_finite() {
                    mu_sum += (self.d[j] - v.x_lower[j]) * self.zl[j];
                    count += 1;
                }
                if v.x_upper[j].is_finite() {
                    mu_sum += (v.x_upper[j] - self.d[j]) * self.zu[j];
                    count += 1;
                }
            }
            let mut pr: f64 = 0.0;
            let mut du: f64 = self.r_d.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            for i in 0..m {
                if self.free_row[i] {
                    self.r_c[i] = 0.0;
                    self.r_s[i] = 0.0;
                    self.r_p[i] = 0.0;
                    self.r_q[i] = 0.0;
                    continue;
                }
                let row = self.ad[i] + self.p[i] - self.q[i];
                self.r_c[i] = if self.eq_row[i] {
                    row - v.row_lower[i]
                } else {
                    row - self.s[i]
                };
                pr = pr.max(self.r_c[i].abs());
                if !self.eq_row[i] {
                    self.r_s[i] = self.y[i] - self.wl[i] + self.wu[i];
                    du = du.max(self.r_s[i].abs());
                    if v.row_lower[i].is_finite() {
                        mu_sum += (self.s[i] - v.row_lower[i]) * self.wl[i];
                        count += 1;
                    }
                    if v.row_upper[i].is_finite() {
                        mu_sum += (v.row_upper[i] - self.s[i]) * self.wu[i];
                        count += 1;
                    }
                } else {
                    self.r_s[i] = 0.0;
                }
                if elastic {
                    self.r_p[i] = nu + eps * self.p[i] - self.y[i] - self.zp[i];
                    self.r_q[i] = nu + eps * self.q[i] + self.y[i] - self.zq[i];
                    du = du.max(self.r_p[i].abs()).max(self.r_q[i].abs());
                    mu_sum += self.p[i] * self.zp[i] + self.q[i] * self.zq[i];
                    count += 2;
                }
            }
            let mu = if count > 0 {
                mu_sum / count as f64
            } else {
                0.0
            };
            // normwise-relative residuals: a near-singular QP has a large step, and its
            // residuals can only be small relative to the terms that make them up
            let hd_norm = self
                .hd
                .iter()
                .zip(&self.d)
                .fold(0.0f64, |a, (h, d)| a.max((h + mat.tau * d).abs()));
            let z_norm = self
                .zl
                .iter()
                .chain(&self.zu)
                .fold(0.0f64, |a, x| a.max(x.abs()));
            let du_scale = c_scale.max(hd_norm).max(aty_norm).max(z_norm);
            let pr_scale = data_scale.max(self.ad.iter().fold(0.0f64, |a, x| a.max(x.abs())));
            let err = (pr / pr_scale).max(du / du_scale).max(mu / du_scale);
            if err <= 1e-10 {
                status = IpStatus::Optimal;
                break;
            }
            if err < 0.5 * best_err {
                best_err = err;
                stall = 0;
            } else {
                stall += 1;
            }
            if stall >= 5 && err <= 1e-7 {
                status = IpStatus::Optimal;
                break;
            }
            if stall >= 30 {
                status = IpStatus::IterationLimit;
                break;
            }
            let ymax = self.y.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let zmax = self
                .zl
                .iter()
                .chain(&self.zu)
                .chain(&self.wl)
                .chain(&self.wu)
                .fold(0.0f64, |a, x| a.max(x.abs()));
            if ymax.max(zmax) > 1e10 * c_scale && pr > 1e-7 * data_scale {
                status = IpStatus::Infeasible;
                break;
            }
            // ---- diagonal terms and the KKT matrix ----
            for i in 0..m {
                let mut delta = 0.0;
                if !self.eq_row[i] && !self.free_row[i] {
                    let mut sg = 0.0;
                    if v.row_lower[i].is_finite() {
                        sg += self.wl[i] / (self.s[i] - v.row_lower[i]);
                    }
                    if v.row_upper[i].is_finite() {
                        sg += self.wu[i] / (v.row_upper[i] - self.s[i]);
                    }
                    self.sig_s[i] = sg;
                    delta += 1.0 / sg;
                }
                if elastic && !self.free_row[i] {
                    self.dp_diag[i] = eps + self.zp[i] / self.p[i];
                    self.dq_diag[i] = eps + self.zq[i] / self.q[i];
                    delta += 1.0 / self.dp_diag[i] + 1.0 / self.dq_diag[i];
                }
                if self.free_row[i] {
                    delta = 1.0;
                }
                self.reg[n + i] = if delta == 0.0 { -DELTA_C } else { 0.0 };
                self.sol[n + i] = delta; // stash δ
            }
            {
                let vals = kkt.values_mut();
                vals.fill(0.0);
                for k in 0..mat.h_rows.len() {
                    let (r, c) = (mat.h_rows[k], mat.h_cols[k]);
                    if !self.fixed[r] && !self.fixed[c] {
                        vals[mat.h_slots[k]] += mat.h_vals[k];
                    }
                }
                for k in 0..mat.j_rows.len() {
                    let (i, j) = (mat.j_rows[k], mat.j_cols[k]);
                    if !self.fixed[j] && !self.free_row[i] {
                        vals[mat.j_slots[k]] += mat.j_vals[k];
                    }
                }
            }
            for j in 0..n {
                let sd = if self.fixed[j] {
                    1.0
                } else {
                    let mut sd = mat.tau;
                    if v.x_lower[j].is_finite() {
                        sd += self.zl[j] / (self.d[j] - v.x_lower[j]);
                    }
                    if v.x_upper[j].is_finite() {
                        sd += self.zu[j] / (v.x_upper[j] - self.d[j]);
                    }
                    sd
                };
                let slot = kkt.diag_slot(j);
                kkt.values_mut()[slot] += sd;
            }
            for i in 0..m {
                let slot = kkt.diag_slot(n + i);
                kkt.values_mut()[slot] -= self.sol[n + i];
            }
            self.factorizations += 1;
            match kkt.factor(&self.reg, PIVOT_TOL) {
                Ok(inertia) if inertia.negative == m && inertia.tiny == 0 => {}
                Ok(_) => {
                    status = IpStatus::WrongInertia;
                    break;
                }
                Err(_) => {
                    status = IpStatus::Numerical;
                    break;
                }
            }
            // ---- predictor (σ = 0), then corrector ----
            self.direction(v, kkt, 0.0, false);
            let alpha_aff = self.step_length(v);
            let mu_aff = if count > 0 {
                self.mu_after(v, alpha_aff) / count as f64
            } else {
                0.0
            };
            std::mem::swap(&mut self.a_dd, &mut self.dd);
            std::mem::swap(&mut self.a_ds, &mut self.ds);
            std::mem::swap(&mut self.a_dp, &mut self.dp);
            std::mem::swap(&mut self.a_dq, &mut self.dq);
            std::mem::swap(&mut self.a_dzl, &mut self.dzl);
            std::mem::swap(&mut self.a_dzu, &mut self.dzu);
            std::mem::swap(&mut self.a_dwl, &mut self.dwl);
            std::mem::swap(&mut self.a_dwu, &mut self.dwu);
            std::mem::swap(&mut self.a_dzp, &mut self.dzp);
            std::mem::swap(&mut self.a_dzq, &mut self.dzq);
            let sigma = if mu > 0.0 {
                (mu_aff / mu).clamp(0.0, 1.0).powi(3)
            } else {
                0.0
            };
            self.direction(v, kkt, sigma * mu, true);
            let alpha = self.step_length(v);
            // ---- update ----
            for j in 0..n {
                self.d[j] += alpha * self.dd[j];
                self.zl[j] += alpha * self.dzl[j];
                self.zu[j] += alpha * self.dzu[j];
            }
            for i in 0..m {
                self.s[i] += alpha * self.ds[i];
                self.y[i] += alpha * self.dy[i];
                self.wl[i] += alpha * self.dwl[i];
                self.wu[i] += alpha * self.dwu[i];
                self.p[i] += alpha * self.dp[i];
                self.q[i] += alpha * self.dq[i];
                self.zp[i] += alpha * self.dzp[i];
                self.zq[i] += alpha * self.dzq[i];
            }
        }
        self.total_iterations += self.iterations;
        // ---- multipliers in Ipopt's convention ----
        for i in 0..m {
            self.lambda[i] = if self.free_row[i] { 0.0 } else { -self.y[i] };
        }
        mul_h(mat, &self.d, &mut self.hd);
        for j in 0..n {
            self.r_d[j] = self.hd[j] + mat.tau * self.d[j] + v.c[j];
        }
        for k in 0..mat.j_rows.len() {
            let (i, j) = (mat.j_rows[k], mat.j_cols[k]);
            self.r_d[j] += mat.j_vals[k] * self.lambda[i];
        }
        for j in 0..n {
            if self.fixed[j] {
                let r = self.r_d[j];
                self.z_lower[j] = r.max(0.0);
                self.z_upper[j] = (-r).max(0.0);
            } else {
                self.z_lower[j] = self.zl[j];
                self.z_upper[j] = self.zu[j];
            }
        }
        if status == IpStatus::Optimal && !elastic {
            self.polish(mat, v, kkt);
        }
        status
    }

    /// Active-set polish of an interior-point solution (as in OSQP): with the bounds and
    /// rows whose multiplier exceeds their distance taken as active equalities and the others
    /// dropped, one KKT solve gives the exact minimizer on that active set; it replaces the
    /// interior-point solution when it is feasible and its multipliers have the right signs
    /// (to `1e-9` relative). Gives exact complementarity and zero multipliers off the
    /// active set.
    fn polish(&mut self, mat: &QpMatrices, v: &QpVectors, kkt: &mut SparseLdlt) {
        let (n, m) = (self.n, self.m);
        // classification: 0 inactive, 1 lower, 2 upper, 3 fixed / equality
        for j in 0..n {
            self.act_var[j] = if self.fixed[j] {
                3
            } else if v.x_lower[j].is_finite() && self.zl[j] > self.d[j] - v.x_lower[j] {
                1
            } else if v.x_upper[j].is_finite() && self.zu[j] > v.x_upper[j] - self.d[j] {
                2
            } else {
                0
            };
            self.dfix[j] = match self.act_var[j] {
                1 | 3 => v.x_lower[j],
                2 => v.x_upper[j],
                _ => 0.0,
            };
        }
        for i in 0..m {
            self.act_row[i] = if self.free_row[i] {
                0
            } else if self.eq_row[i] {
                3
            } else if v.row_lower[i].is_finite() && self.wl[i] > self.s[i] - v.row_lower[i] {
                1
            } else if v.row_upper[i].is_finite() && self.wu[i] > v.row_upper[i] - self.s[i] {
                2
            } else {
                0
            };
        }
        // KKT of the active set
        {
            let vals = kkt.values_mut();
            vals.fill(0.0);
            for k in 0..mat.h_rows.len() {
                let (r, c) = (mat.h_rows[k], mat.h_cols[k]);
                if self.act_var[r] == 0 && self.act_var[c] == 0 {
                    vals[mat.h_slots[k]] += mat.h_vals[k];
                }
            }
            for k in 0..mat.j_rows.len() {
                let (i, j) = (mat.j_rows[k], mat.j_cols[k]);
                if self.act_var[j] == 0 && self.act_row[i] != 0 {
                    vals[mat.j_slots[k]] += mat.j_vals[k];
                }
            }
        }
        for j in 0..n {
            let slot = kkt.diag_slot(j);
            kkt.values_mut()[slot] += if self.act_var[j] == 0 { mat.tau } else { 1.0 };
        }
        for i in 0..m {
            let slot = kkt.diag_slot(n + i);
            if self.act_row[i] == 0 {
                kkt.values_mut()[slot] -= 1.0;
            }
            self.reg[n + i] = if self.act_row[i] == 0 { 0.0 } else { -DELTA_C };
        }
        match kkt.factor(&self.reg, PIVOT_TOL) {
            Ok(inertia) if inertia.negative == m && inertia.tiny == 0 => {}
            _ => return,
        }
        // right-hand side: the fixed part moved over
        mul_h(mat, &self.dfix, &mut self.hd);
        mul_a(mat, &self.dfix, &mut self.ad);
        for j in 0..n {
            self.rhs[j] = if self.act_var[j] == 0 {
                -(v.c[j] + self.hd[j] + mat.tau * self.dfix[j])
            } else {
                0.0
            };
        }
        for i in 0..m {
            let b = match self.act_row[i] {
                1 | 3 => v.row_lower[i],
                2 => v.row_upper[i],
                _ => 0.0,
            };
            self.rhs[n + i] = if self.act_row[i] == 0 {
                0.0
            } else {
                b - self.ad[i]
            };
        }
        kkt.solve_refined(&self.rhs, &self.zero, &mut self.sol, 5);
        if self.sol.iter().any(|x| !x.is_finite()) {
            return;
        }
        // candidate: d, λ (= the second block), bound multipliers from stationarity
        for j in 0..n {
            self.dd[j] = if self.act_var[j] == 0 {
                self.sol[j]
            } else {
                self.dfix[j]
            };
        }
        mul_h(mat, &self.dd, &mut self.hd);
        mul_a(mat, &self.dd, &mut self.ad);
        let scale_p = self.ad.iter().fold(1.0f64, |a, x| a.max(x.abs()));
        let mut ok = true;
        for i in 0..m {
            let r = self.ad[i];
            let tol = 1e-9 * scale_p.max(v.row_lower[i].abs().min(1e300)).max(1.0);
            let lam = if self.act_row[i] == 0 {
                0.0
            } else {
                self.sol[n + i]
            };
            self.dy[i] = lam;
            if self.free_row[i] {
                continue;
            }
            if r < v.row_lower[i] - tol || r > v.row_upper[i] + tol {
                ok = false;
            }
        }
        for j in 0..n {
            self.r_d[j] = self.hd[j] + mat.tau * self.dd[j] + v.c[j];
        }
        for k in 0..mat.j_rows.len() {
            let (i, j) = (mat.j_rows[k], mat.j_cols[k]);
            self.r_d[j] += mat.j_vals[k] * self.dy[i];
        }
        let scale_d = self
            .r_d
            .iter()
            .chain(&self.hd)
            .fold(v.c.iter().fold(1.0f64, |a, x| a.max(x.abs())), |a, x| {
                a.max(x.abs())
            });
        let dtol = 1e-9 * scale_d;
        for i in 0..m {
            let lam = self.dy[i];
            match self.act_row[i] {
                1 if lam > dtol => ok = false,
                2 if lam < -dtol => ok = false,
                _ => {}
            }
        }
        for j in 0..n {
            let tol = 1e-9 * self.dd[j].abs().max(1.0);
            if self.dd[j] < v.x_lower[j] - tol || self.dd[j] > v.x_upper[j] + tol {
                ok = false;
            }
            let r = self.r_d[j];
            match self.act_var[j] {
                0 if r.abs() > dtol => ok = false,
                1 if r < -dtol => ok = false,
                2 if r > dtol => ok = false,
                _ => {}
            }
        }
        if !ok {
            return;
        }
        for j in 0..n {
            self.d[j] = self.dd[j].clamp(v.x_lower[j], v.x_upper[j]);
            let r = self.r_d[j];
            let (zl, zu) = match self.act_var[j] {
                1 => (r.max(0.0), 0.0),
                2 => (0.0, (-r).max(0.0)),
                3 => (r.max(0.0), (-r).max(0.0)),
                _ => (0.0, 0.0),
            };
            self.z_lower[j] = zl;
            self.z_upper[j] = zu;
        }
        for i in 0..m {
            self.lambda[i] = self.dy[i];
        }
        self.polished += 1;
    }

    /// Newton direction for the complementarity target `target` (`σμ`); with `corrector`
    /// the second-order terms of the stored affine direction are included.
    fn direction(&mut self, v: &QpVectors, kkt: &mut SparseLdlt, target: f64, corrector: bool) {
        let (n, m) = (self.n, self.m);
        let elastic = v.elastic.is_some();
        // ρ for a pair (distance w, multiplier z, affine products)
        let rho = |w: f64, z: f64, dw: f64, dz: f64| -> f64 {
            target - w * z - if corrector { dw * dz } else { 0.0 }
        };
        for j in 0..n {
            let mut e = -self.r_d[j];
            if !self.fixed[j] {
                if v.x_lower[j].is_finite() {
                    let w = self.d[j] - v.x_lower[j];
                    e += rho(w, self.zl[j], self.a_dd[j], self.a_dzl[j]) / w;
                }
                if v.x_upper[j].is_finite() {
                    let w = v.x_upper[j] - self.d[j];
                    e -= rho(w, self.zu[j], -self.a_dd[j], self.a_dzu[j]) / w;
                }
            } else {
                e = 0.0;
            }
            self.rhs[j] = e;
        }
        for i in 0..m {
            if self.free_row[i] {
                self.rhs[n + i] = 0.0;
                continue;
            }
            let mut e_c = -self.r_c[i];
            if !self.eq_row[i] {
                let mut es = -self.r_s[i];
                if v.row_lower[i].is_finite() {
                    let w = self.s[i] - v.row_lower[i];
                    es += rho(w, self.wl[i], self.a_ds[i], self.a_dwl[i]) / w;
                }
                if v.row_upper[i].is_finite() {
                    let w = v.row_upper[i] - self.s[i];
                    es -= rho(w, self.wu[i], -self.a_ds[i], self.a_dwu[i]) / w;
                }
                self.e_s[i] = es;
                e_c += es / self.sig_s[i];
            }
            if elastic {
                let ep = -self.r_p[i]
                    + rho(self.p[i], self.zp[i], self.a_dp[i], self.a_dzp[i]) / self.p[i];
                let eq = -self.r_q[i]
                    + rho(self.q[i], self.zq[i], self.a_dq[i], self.a_dzq[i]) / self.q[i];
                self.e_p[i] = ep;
                self.e_q[i] = eq;
                e_c += -ep / self.dp_diag[i] + eq / self.dq_diag[i];
            }
            self.rhs[n + i] = e_c;
        }
        kkt.solve_refined(&self.rhs, &self.zero, &mut self.sol, 3);
        // recover the eliminated quantities
        for j in 0..n {
            self.dd[j] = if self.fixed[j] { 0.0 } else { self.sol[j] };
        }
        for i in 0..m {
            // the second block is −Δy
            self.dy[i] = if self.free_row[i] {
                0.0
            } else {
                -self.sol[n + i]
            };
        }
        for j in 0..n {
            let dd = self.dd[j];
            self.dzl[j] = 0.0;
            self.dzu[j] = 0.0;
            if self.fixed[j] {
                continue;
            }
            if v.x_lower[j].is_finite() {
                let w = self.d[j] - v.x_lower[j];
                let r = rho(w, self.zl[j], self.a_dd[j], self.a_dzl[j]);
                self.dzl[j] = (r - self.zl[j] * dd) / w;
            }
            if v.x_upper[j].is_finite() {
                let w = v.x_upper[j] - self.d[j];
                let r = rho(w, self.zu[j], -self.a_dd[j], self.a_dzu[j]);
                self.dzu[j] = (r + self.zu[j] * dd) / w;
            }
        }
        for i in 0..m {
            self.ds[i] = 0.0;
            self.dwl[i] = 0.0;
            self.dwu[i] = 0.0;
            self.dp[i] = 0.0;
            self.dq[i] = 0.0;
            self.dzp[i] = 0.0;
            self.dzq[i] = 0.0;
            if self.free_row[i] {
                continue;
            }
            let dy = self.dy[i];
            if !self.eq_row[i] {
                let ds = (self.e_s[i] - dy) / self.sig_s[i];
                self.ds[i] = ds;
                if v.row_lower[i].is_finite() {
                    let w = self.s[i] - v.row_lower[i];
                    let r = rho(w, self.wl[i], self.a_ds[i], self.a_dwl[i]);
                    self.dwl[i] = (r - self.wl[i] * ds) / w;
                }
                if v.row_upper[i].is_finite() {
                    let w = v.row_upper[i] - self.s[i];
                    let r = rho(w, self.wu[i], -self.a_ds[i], self.a_dwu[i]);
                    self.dwu[i] = (r + self.wu[i] * ds) / w;
                }
            }
            if elastic {
                let dp = (self.e_p[i] + dy) / self.dp_diag[i];
                let dq = (self.e_q[i] - dy) / self.dq_diag[i];
                self.dp[i] = dp;
                self.dq[i] = dq;
                let rp = rho(self.p[i], self.zp[i], self.a_dp[i], self.a_dzp[i]);
                let rq = rho(self.q[i], self.zq[i], self.a_dq[i], self.a_dzq[i]);
                self.dzp[i] = (rp - self.zp[i] * dp) / self.p[i];
                self.dzq[i] = (rq - self.zq[i] * dq) / self.q[i];
            }
        }
    }

    /// Largest `α ≤ 1` keeping every distance and multiplier above `(1 − 0.995)` of its value.
    fn step_length(&self, v: &QpVectors) -> f64 {
        let mut a: f64 = 1.0;
        let mut limit = |x: f64, dx: f64| {
            if dx < 0.0 {
                a = a.min(-FRAC * x / dx);
            }
        };
        for j in 0..self.n {
            if self.fixed[j] {
                continue;
            }
            if v.x_lower[j].is_finite() {
                limit(self.d[j] - v.x_lower[j], self.dd[j]);
                limit(self.zl[j], self.dzl[j]);
            }
            if v.x_upper[j].is_finite() {
                limit(v.x_upper[j] - self.d[j], -self.dd[j]);
                limit(self.zu[j], self.dzu[j]);
            }
        }
        for i in 0..self.m {
            if self.free_row[i] {
                continue;
            }
            if !self.eq_row[i] {
                if v.row_lower[i].is_finite() {
                    limit(self.s[i] - v.row_lower[i], self.ds[i]);
                    limit(self.wl[i], self.dwl[i]);
                }
                if v.row_upper[i].is_finite() {
                    limit(v.row_upper[i] - self.s[i], -self.ds[i]);
                    limit(self.wu[i], self.dwu[i]);
                }
            }
            if v.elastic.is_some() {
                limit(self.p[i], self.dp[i]);
                limit(self.q[i], self.dq[i]);
                limit(self.zp[i], self.dzp[i]);
                limit(self.zq[i], self.dzq[i]);
            }
        }
        a
    }

    /// `Σ wₖzₖ` after a step `α` along the current direction.
    fn mu_after(&self, v: &QpVectors, alpha: f64) -> f64 {
        let mut sum = 0.0;
        let pair = |w: f64, dw: f64, z: f64, dz: f64| (w + alpha * dw) * (z + alpha * dz);
        for j in 0..self.n {
            if self.fixed[j] {
                continue;
            }
            if v.x_lower[j].is_finite() {
                sum += pair(
                    self.d[j] - v.x_lower[j],
                    self.dd[j],
                    self.zl[j],
                    self.dzl[j],
                );
            }
            if v.x_upper[j].is_finite() {
                sum += pair(
                    v.x_upper[j] - self.d[j],
                    -self.dd[j],
                    self.zu[j],
                    self.dzu[j],
                );
            }
        }
        for i in 0..self.m {
            if self.free_row[i] {
                continue;
            }
            if !self.eq_row[i] {
                if v.row_lower[i].is_finite() {
                    sum += pair(
                        self.s[i] - v.row_lower[i],
                        self.ds[i],
                        self.wl[i],
                        self.dwl[i],
                    );
                }
                if v.row_upper[i].is_finite() {
                    sum += pair(
                        v.row_upper[i] - self.s[i],
                        -self.ds[i],
                        self.wu[i],
                        self.dwu[i],
                    );
                }
            }
            if v.elastic.is_some() {
                sum += pair(self.p[i], self.dp[i], self.zp[i], self.dzp[i]);
                sum += pair(self.q[i], self.dq[i], self.zq[i], self.dzq[i]);
            }
        }
        sum
    }
}

/// `out = H x` (symmetric, from the lower triangle).
pub fn mul_h(mat: &QpMatrices, x: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    for k in 0..mat.h_rows.len() {
        let (i, j, v) = (mat.h_rows[k], mat.h_cols[k], mat.h_vals[k]);
        out[i] += v * x[j];
        if i != j {
            out[j] += v * x[i];
        }
    }
}

/// `out = A x`.
pub fn mul_a(mat: &QpMatrices, x: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    for k in 0..mat.j_rows.len() {
        out[mat.j_rows[k]] += mat.j_vals[k] * x[mat.j_cols[k]];
    }
}
