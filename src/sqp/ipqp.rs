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
//! **Safeguard**: when the corrector step would raise `μ` (the second-order term can throw
//! the iterate from one bound to the opposite one and back, a cycle), the plain Newton step
//! with `σ ≥ 0.5` is taken instead, its `α` halved until `μ(α) ≤ (1 − 0.1α(1 − σ))μ`.
//! **Recentring**: a step `α < 0.01` while `μ` is below a tenth of the relative residuals
//! means that some pair `wₖzₖ` fell to zero on a bound the iterate must leave; the pure
//! centring step (`σ = 1`, target `μ`) is taken instead. A direction with a non-finite
//! component (a distance that rounded to zero) ends the solve like a failed factorization.
//!
//! **Ends**: [`IpStatus::Optimal`] when the primal residual, dual residual and `μ` are below
//! `1e-10` relative to the data (`1e-7` after a stall, or when the factorization breaks down
//! at such a point); [`IpStatus::Infeasible`] when the
//! multipliers exceed `1e10·max(1, ‖c‖_∞, ν)` while the primal residual stays, the usual
//! sign of inconsistent constraints; [`IpStatus::IterationLimit`] after 200 iterations, at
//! the deadline or on a step `α < 1e-12`; [`IpStatus::Numerical`] on a non-finite iterate.
//! The active-set polish corrects its active set up to 4 times (a violated bound or row
//! made active, an active one with the wrong multiplier sign dropped; a violated row that
//! is already active ends it). A wrong inertia at a point within the stall tolerance
//! (`1e-7`) is handed to the polish: as `μ → 0` the pivots `z/w` make the inertia count
//! unreliable, while the polish's active-set matrix has the inertia of a minimizer only if
//! `H + τI` is positive definite on the null space of the active constraints; the solve is
//! [`IpStatus::Optimal`] if the polish accepts.
//!
//! **Low-rank Hessian terms** (the limited-memory BFGS of [`super::lbfgs`]): `H` may carry a
//! term `G E Gᵀ` (`G` with `r` columns, `E = diag(±1)`) that is not in the sparse matrix.
//! The KKT matrix `K = K₀ + U E Uᵀ`, `U = [G; 0]`, is then solved by Sherman–Morrison–
//! Woodbury with the sparse factor of `K₀`: after each factorization `Z = K₀⁻¹U` (`r`
//! solves) and the capacitance `C = E + UᵀZ` (`r × r`, LU with partial pivoting), and per
//! solve `x = K₀⁻¹b − Z C⁻¹ Uᵀ K₀⁻¹b`. The rows of fixed (or, in the polish, active)
//! variables are removed from `U` as they are from `K₀`. With `H ≻ 0` (BFGS) the inertia of
//! `K₀` with `H₀ = τI` is the one required, so its check stands for that of `K`.
//!
//! **Row equilibration**: outside elastic mode each row with `max_j |aᵢⱼ| < 1` is solved as
//! `rᵢaᵢᵀd` with bounds `rᵢl_A, rᵢu_A`, where `rᵢ` is the power of two with
//! `rᵢ max_j |aᵢⱼ| ∈ [1, 2)` (exact in floating point), and its multiplier is returned as
//! `rᵢλᵢ`. A row of small norm otherwise has a multiplier `1/‖aᵢ‖` times larger than the
//! others, and the KKT solve's backward error (relative to the largest entries) leaves its
//! residual where `δ_c` puts it, so that the iterates stall short of feasibility. Rows are
//! scaled up, never down (`rᵢ ≥ 1`): the static regularization `δ_c` and the `H` block keep
//! their scale, so a row scaled by `rᵢ < 1` would carry the regularization `δ_c/rᵢ²` in its
//! own units and a multiplier `1/rᵢ` times larger against `H`. On the DMOC arm with
//! N = 1000 (`max_j |aᵢⱼ|` up to 2.7e3, `rᵢ = 2⁻¹¹`: 4e6 times the regularization) the
//! refinement of the regularized factor against the KKT matrix then diverged (its residual
//! grew 1.2× per step), the equality-only QP's residual doubled per iteration and the SQP
//! ended in elastic mode. In elastic mode the rows keep their scale: the penalty
//! `ν Σ(pᵢ + qᵢ)` is measured in the rows' own units.
//!
//! Multipliers are returned in Ipopt's convention for the QP (`(H + τI)d + c + Aᵀλ − z_L +
//! z_U = 0`, so `λ = −y`). All work arrays are allocated in [`IpQp::new`], except the scaled
//! copy of `A`'s values, sized on the first solve.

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

/// How one polish round ended.
enum Polish {
    Accepted,
    /// Rejected; the active set was corrected for another round.
    Changed,
    /// The active-set KKT matrix was singular or the solve not finite.
    Failed,
}

/// A symmetric low-rank term `G E Gᵀ` of the QP Hessian: `G` column-major with `n` rows
/// and `signs.len()` columns, `E = diag(signs)`, `signs` all `±1`.
#[derive(Debug, Clone, Copy)]
pub struct LowRank<'a> {
    pub cols: &'a [f64],
    pub signs: &'a [f64],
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
    /// A low-rank term of `H` outside the sparse pattern (see the module docs).
    pub low_rank: Option<LowRank<'a>>,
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
/// Centring `σ` of the fallback step when the corrector does not reduce `μ`.
const CENTRING: f64 = 0.5;
/// A step shorter than this, with `μ` far below the residuals, is replaced by the pure
/// centring step.
const SHORT_STEP: f64 = 1e-2;
/// Refinement steps of the polish solve (a row of small norm converges slowly against
/// the static regularization `δ_c`).
const POLISH_REFINE: usize = 20;
/// Active-set corrections of the polish.
const POLISH_ROUNDS: usize = 4;
/// A step length below this ends the solve (no progress is possible).
const MIN_STEP: f64 = 1e-12;
/// Relative residual a Sherman–Morrison–Woodbury solve must reach.
const WOODBURY_TOL: f64 = 1e-8;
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
    woodbury: Woodbury,
    rows: RowScaling,
}

/// Row equilibration: `rᵢ`, and the scaled values of `A` and of the row bounds.
#[derive(Default)]
struct RowScaling {
    scale: Vec<f64>,
    j_vals: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl IpQp {
    /// Workspace for QPs without a low-rank Hessian term.
    pub fn new(n: usize, m: usize) -> Self {
        Self::with_rank(n, m, 0)
    }

    /// Workspace for QPs whose Hessian has a low-rank term of at most `max_rank` columns.
    pub fn with_rank(n: usize, m: usize, max_rank: usize) -> Self {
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
            woodbury: Woodbury::new(n, m, max_rank),
            rows: RowScaling {
                scale: vm(),
                j_vals: Vec::new(),
                lower: vm(),
                upper: vm(),
            },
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

    /// Solve the QP (see the module docs): the rows equilibrated outside elastic mode.
    pub fn solve(
        &mut self,
        mat: &QpMatrices,
        v: &QpVectors,
        kkt: &mut SparseLdlt,
        deadline: Option<Instant>,
    ) -> IpStatus {
        if v.elastic.is_some() {
            return self.solve_rows_as_given(mat, v, kkt, deadline);
        }
        debug_assert_eq!(mat.m, self.m);
        // rᵢ = 2⁻ᵉ with 2ᵉ ≤ max_j |aᵢⱼ| < 2ᵉ⁺¹ < 1 (a power of two scales without
        // rounding); rows with max_j |aᵢⱼ| ≥ 1 keep rᵢ = 1 (see the module docs)
        let mut rows = std::mem::take(&mut self.rows);
        let scale = &mut rows.scale;
        scale.fill(0.0);
        for (&i, a) in mat.j_rows.iter().zip(mat.j_vals) {
            scale[i] = scale[i].max(a.abs());
        }
        for r in scale.iter_mut() {
            *r = if r.is_normal() && *r < 1.0 {
                2f64.powi(-(r.log2().floor() as i32))
            } else {
                1.0
            };
        }
        rows.j_vals.clear();
        rows.j_vals.extend(
            mat.j_rows
                .iter()
                .zip(mat.j_vals)
                .map(|(&i, a)| a * rows.scale[i]),
        );
        for i in 0..self.m {
            rows.lower[i] = v.row_lower[i] * rows.scale[i];
            rows.upper[i] = v.row_upper[i] * rows.scale[i];
        }
        let st = self.solve_rows_as_given(
            &QpMatrices {
                j_vals: &rows.j_vals,
                ..*mat
            },
            &QpVectors {
                row_lower: &rows.lower,
                row_upper: &rows.upper,
                ..*v
            },
            kkt,
            deadline,
        );
        for (l, r) in self.lambda.iter_mut().zip(&rows.scale) {
            *l *= r;
        }
        self.rows = rows;
        st
    }

    /// [`IpQp::solve`] with the rows as given (no equilibration).
    fn solve_rows_as_given(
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
        let mut last_err = f64::INFINITY;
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
            // `f64::max` drops NaN: a non-finite iterate must not pass as converged
            if !(mu.is_finite() && err.is_finite())
                || self.d.iter().chain(&self.y).any(|x| !x.is_finite())
            {
                status = IpStatus::Numerical;
                break;
            }
            last_err = err;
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
                // as μ → 0 the diagonal z/w of a degenerate QP overflows: a point already
                // within the stall tolerance is the solution
                Err(_) => {
                    status = if err <= 1e-7 {
                        IpStatus::Optimal
                    } else {
                        IpStatus::Numerical
                    };
                    break;
                }
            }
            let fixed = &self.fixed;
            if !self
                .woodbury
                .prepare(mat.low_rank, |j| fixed[j], kkt, &self.zero)
            {
                status = if err <= 1e-7 {
                    IpStatus::Optimal
                } else {
                    IpStatus::Numerical
                };
                break;
            }
            // ---- predictor (σ = 0), then corrector ----
            self.direction(v, kkt, 0.0, false);
            // a distance that rounded to zero as μ → 0 gives a non-finite direction
            if !self.woodbury.solved() || !self.direction_is_finite() {
                status = if err <= 1e-7 {
                    IpStatus::Optimal
                } else {
                    IpStatus::Numerical
                };
                break;
            }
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
            let mut alpha = self.step_length(v);
            // safeguard: a corrector step that does not reduce μ (the second-order term
            // can send the iterate from one bound to the opposite one and back, a cycle) is
            // replaced by the plain centred Newton step
            if count > 0 && self.mu_after(v, alpha) / count as f64 > mu {
                let sigma = sigma.max(CENTRING);
                self.direction(v, kkt, sigma * mu, false);
                alpha = self.step_length(v);
                // the quadratic term ΔwΔz of μ(α) shrinks faster than the linear decrease
                for _ in 0..30 {
                    if self.mu_after(v, alpha) / count as f64
                        <= (1.0 - 0.1 * alpha * (1.0 - sigma)) * mu
                    {
                        break;
                    }
                    alpha *= 0.5;
                }
            }
            // recentring: a short step while μ ran far ahead of the residuals means that a
            // pair wₖzₖ → 0 blocks the way (the iterate sits on a bound it must leave); the
            // pure centring step (σ = 1) moves the pairs back towards μ
            if count > 0
                && alpha < SHORT_STEP
                && mu / du_scale < 0.1 * (pr / pr_scale).max(du / du_scale)
            {
                self.direction(v, kkt, mu, false);
                alpha = self.step_length(v);
            }
            if !self.woodbury.solved() || !self.direction_is_finite() {
                status = if err <= 1e-7 {
                    IpStatus::Optimal
                } else {
                    IpStatus::Numerical
                };
                break;
            }
            if alpha < MIN_STEP {
                // blocked at the boundary (typically inconsistent constraints)
                status = IpStatus::IterationLimit;
                break;
            }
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
        // A wrong inertia at a point already within the stall tolerance is roundoff in
        // pivots of z/w → ∞ as often as it is a saddle: the polish decides, since its
        // active-set KKT matrix (no barrier terms) has the inertia of a minimizer only if
        // H + τI is positive definite on the null space of the active constraints.
        let late_inertia = status == IpStatus::WrongInertia && last_err <= 1e-7;
        if (status == IpStatus::Optimal || late_inertia) && !elastic {
            let accepted = self.polish(mat, v, kkt);
            if late_inertia && accepted {
                status = IpStatus::Optimal;
            }
        }
        status
    }

    /// Active-set polish of an interior-point solution (as in OSQP): with the bounds and
    /// rows whose multiplier exceeds their distance taken as active equalities and the others
    /// dropped, one KKT solve gives the exact minimizer on that active set; it replaces the
    /// interior-point solution when it is feasible and its multipliers have the right signs
    /// (to `1e-9` relative). Gives exact complementarity and zero multipliers off the
    /// active set. Returns whether the polished point replaced the interior-point one.
    fn polish(&mut self, mat: &QpMatrices, v: &QpVectors, kkt: &mut SparseLdlt) -> bool {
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
        for _ in 0..POLISH_ROUNDS {
            match self.polish_round(mat, v, kkt) {
                Polish::Accepted => return true,
                Polish::Failed => return false,
                Polish::Changed => {}
            }
        }
        false
    }

    /// One polish solve on the current active set. A candidate that is infeasible or has a
    /// multiplier of the wrong sign changes the active set for the next round: a violated
    /// bound or row becomes active, an active one with the wrong sign is dropped.
    fn polish_round(&mut self, mat: &QpMatrices, v: &QpVectors, kkt: &mut SparseLdlt) -> Polish {
        let (n, m) = (self.n, self.m);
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
            _ => return Polish::Failed,
        }
        let act = &self.act_var;
        if !self
            .woodbury
            .prepare(mat.low_rank, |j| act[j] != 0, kkt, &self.zero)
        {
            return Polish::Failed;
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
        self.woodbury
            .solve(kkt, &self.rhs, &self.zero, &mut self.sol, POLISH_REFINE);
        if !self.woodbury.solved() || self.sol.iter().any(|x| !x.is_finite()) {
            return Polish::Failed;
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
            // scale from the finite bounds only (an infinite one would switch the test off)
            let b_scale = [v.row_lower[i], v.row_upper[i]]
                .iter()
                .filter(|b| b.is_finite())
                .fold(1.0f64, |a, b| a.max(b.abs()));
            let tol = 1e-9 * scale_p.max(b_scale);
            let lam = if self.act_row[i] == 0 {
                0.0
            } else {
                self.sol[n + i]
            };
            self.dy[i] = lam;
            if self.free_row[i] {
                continue;
            }
            // a violated row that is already active on that side (or an equality): the
            // active-set solve itself is inaccurate (nearly dependent rows), give up
            if r < v.row_lower[i] - tol {
                if matches!(self.act_row[i], 1 | 3) {
                    return Polish::Failed;
                }
                ok = false;
                self.act_row[i] = 1;
            } else if r > v.row_upper[i] + tol {
                if matches!(self.act_row[i], 2 | 3) {
                    return Polish::Failed;
                }
                ok = false;
                self.act_row[i] = 2;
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
            if (self.act_row[i] == 1 && lam > dtol) || (self.act_row[i] == 2 && lam < -dtol) {
                ok = false;
                self.act_row[i] = 0;
            }
        }
        for j in 0..n {
            let tol = 1e-9 * self.dd[j].abs().max(1.0);
            let r = self.r_d[j];
            let act = if self.dd[j] < v.x_lower[j] - tol {
                1
            } else if self.dd[j] > v.x_upper[j] + tol {
                2
            } else if (self.act_var[j] == 1 && r < -dtol) || (self.act_var[j] == 2 && r > dtol) {
                0
            } else {
                self.act_var[j]
            };
            if act != self.act_var[j] || (act == 0 && r.abs() > dtol) {
                ok = false;
                self.act_var[j] = act;
                self.dfix[j] = match act {
                    1 => v.x_lower[j],
                    2 => v.x_upper[j],
                    3 => self.dfix[j],
                    _ => 0.0,
                };
            }
        }
        if !ok {
            return Polish::Changed;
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
        Polish::Accepted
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
        self.woodbury
            .solve(kkt, &self.rhs, &self.zero, &mut self.sol, 3);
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

    /// Whether every component of the current direction is finite.
    fn direction_is_finite(&self) -> bool {
        [
            &self.dd, &self.ds, &self.dp, &self.dq, &self.dy, &self.dzl, &self.dzu, &self.dwl,
            &self.dwu, &self.dzp, &self.dzq,
        ]
        .iter()
        .all(|v| v.iter().all(|x| x.is_finite()))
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

/// `out = H x` (symmetric, from the lower triangle, plus the low-rank term; without `τI`).
pub fn mul_h(mat: &QpMatrices, x: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    for k in 0..mat.h_rows.len() {
        let (i, j, v) = (mat.h_rows[k], mat.h_cols[k], mat.h_vals[k]);
        out[i] += v * x[j];
        if i != j {
            out[j] += v * x[i];
        }
    }
    if let Some(lr) = mat.low_rank {
        let n = mat.n;
        for (l, &sign) in lr.signs.iter().enumerate() {
            let g = &lr.cols[l * n..(l + 1) * n];
            let c = sign * g.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
            if c != 0.0 {
                for (o, gj) in out.iter_mut().zip(g) {
                    *o += c * gj;
                }
            }
        }
    }
}

/// Sherman–Morrison–Woodbury around the sparse KKT factor for a low-rank Hessian term (see
/// the module docs); inactive (rank 0) for QPs without one. Work arrays sized once.
struct Woodbury {
    n: usize,
    m: usize,
    rank: usize,
    /// `U`'s nonzero block: the columns of `G` with the eliminated rows zeroed (`n × r`).
    u: Vec<f64>,
    /// `Z = K₀⁻¹U` (`(n + m) × r`).
    z: Vec<f64>,
    /// LU factors of the capacitance `C = E + UᵀZ` (`r × r`, column-major) and its pivots.
    cap: Vec<f64>,
    piv: Vec<usize>,
    signs: Vec<f64>,
    t: Vec<f64>,
    col: Vec<f64>,
    resid: Vec<f64>,
    corr: Vec<f64>,
    solved: bool,
}

impl Woodbury {
    fn new(n: usize, m: usize, max_rank: usize) -> Self {
        Woodbury {
            n,
            m,
            rank: 0,
            u: vec![0.0; n * max_rank],
            z: vec![0.0; (n + m) * max_rank],
            cap: vec![0.0; max_rank * max_rank],
            piv: vec![0; max_rank],
            signs: vec![0.0; max_rank],
            t: vec![0.0; max_rank],
            col: vec![0.0; if max_rank > 0 { n + m } else { 0 }],
            resid: vec![0.0; if max_rank > 0 { n + m } else { 0 }],
            corr: vec![0.0; if max_rank > 0 { n + m } else { 0 }],
            solved: true,
        }
    }

    /// After a factorization of `K₀`: `Z` and the LU of `C`. `eliminated(j)` says which
    /// variables are not in the system. `false` when `C` is singular (or the term is larger
    /// than the workspace).
    fn prepare(
        &mut self,
        lr: Option<LowRank<'_>>,
        eliminated: impl Fn(usize) -> bool,
        kkt: &mut SparseLdlt,
        zero: &[f64],
    ) -> bool {
        let (n, m) = (self.n, self.m);
        let Some(lr) = lr.filter(|l| !l.signs.is_empty()) else {
            self.rank = 0;
            return true;
        };
        let r = lr.signs.len();
        if r > self.piv.len() {
            return false;
        }
        self.rank = r;
        self.signs[..r].copy_from_slice(lr.signs);
        for l in 0..r {
            for j in 0..n {
                self.u[l * n + j] = if eliminated(j) {
                    0.0
                } else {
                    lr.cols[l * n + j]
                };
            }
            self.col[..n].copy_from_slice(&self.u[l * n..(l + 1) * n]);
            self.col[n..].fill(0.0);
            let zl = &mut self.z[l * (n + m)..(l + 1) * (n + m)];
            kkt.solve_refined(&self.col, zero, zl, 3);
        }
        // C = E + UᵀZ
        for k in 0..r {
            for l in 0..r {
                let uz: f64 = self.u[l * n..(l + 1) * n]
                    .iter()
                    .zip(&self.z[k * (n + m)..k * (n + m) + n])
                    .map(|(a, b)| a * b)
                    .sum();
                self.cap[k * r + l] = uz + if k == l { lr.signs[l] } else { 0.0 };
            }
        }
        lu_factor(&mut self.cap[..r * r], r, &mut self.piv[..r])
    }

    /// `x = K⁻¹b`: each `K₀` solve refined (`max_refine` steps), then up to `max_refine`
    /// steps of refinement against `K` itself. Afterwards [`Woodbury::solved`] says whether
    /// the residual reached `WOODBURY_TOL` relative to `‖b‖ + ‖x‖` (nearly dependent
    /// pairs make `C` ill-conditioned through cancellation in `G E Gᵀ`).
    fn solve(
        &mut self,
        kkt: &mut SparseLdlt,
        b: &[f64],
        zero: &[f64],
        x: &mut [f64],
        max_refine: usize,
    ) {
        self.solved = true;
        if self.rank == 0 {
            kkt.solve_refined(b, zero, x, max_refine);
            return;
        }
        self.apply_inverse(kkt, b, zero, x, max_refine);
        let n = self.n;
        let bnorm = b.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for step in 0..=max_refine {
            // resid = b − (K₀ + U E Uᵀ) x
            kkt.multiply(x, Some(zero), &mut self.resid);
            for l in 0..self.rank {
                let g = &self.u[l * n..(l + 1) * n];
                let c = self.signs[l] * g.iter().zip(&x[..n]).map(|(a, b)| a * b).sum::<f64>();
                for (r, gj) in self.resid[..n].iter_mut().zip(g) {
                    *r += c * gj;
                }
            }
            let mut rn: f64 = 0.0;
            for (r, bi) in self.resid.iter_mut().zip(b) {
                *r = bi - *r;
                rn = rn.max(r.abs());
            }
            let xn = x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            if !(rn > 1e-15 * (bnorm + xn)) {
                break;
            }
            if step == max_refine {
                self.solved = rn <= WOODBURY_TOL * (bnorm + xn);
                break;
            }
            let (resid, mut corr) = (
                std::mem::take(&mut self.resid),
                std::mem::take(&mut self.corr),
            );
            self.apply_inverse(kkt, &resid, zero, &mut corr, max_refine);
            for (xi, ci) in x.iter_mut().zip(&corr) {
                *xi += ci;
            }
            self.resid = resid;
            self.corr = corr;
        }
    }

    /// Whether the last [`Woodbury::solve`] reached its tolerance.
    fn solved(&self) -> bool {
        self.solved
    }

    /// One Sherman–Morrison–Woodbury application `x = K₀⁻¹b − Z C⁻¹ Uᵀ K₀⁻¹b`.
    fn apply_inverse(
        &mut self,
        kkt: &mut SparseLdlt,
        b: &[f64],
        zero: &[f64],
        x: &mut [f64],
        max_refine: usize,
    ) {
        kkt.solve_refined(b, zero, x, max_refine);
        let (n, m, r) = (self.n, self.m, self.rank);
        for l in 0..r {
            self.t[l] = self.u[l * n..(l + 1) * n]
                .iter()
                .zip(&x[..n])
                .map(|(a, b)| a * b)
                .sum();
        }
        lu_solve(&self.cap[..r * r], r, &self.piv[..r], &mut self.t[..r]);
        for l in 0..r {
            let w = self.t[l];
            for (xi, zi) in x.iter_mut().zip(&self.z[l * (n + m)..(l + 1) * (n + m)]) {
                *xi -= w * zi;
            }
        }
    }
}

/// In-place LU with partial pivoting of the column-major `r × r` matrix `a`; `false` if
/// singular (a pivot below `1e-14` of the largest entry).
fn lu_factor(a: &mut [f64], r: usize, piv: &mut [usize]) -> bool {
    let amax = a.iter().fold(0.0f64, |x, v| x.max(v.abs()));
    if !amax.is_finite() {
        return false;
    }
    for k in 0..r {
        let (mut p, mut best) = (k, a[k * r + k].abs());
        for i in k + 1..r {
            if a[k * r + i].abs() > best {
                (p, best) = (i, a[k * r + i].abs());
            }
        }
        if best <= 1e-14 * amax {
            return false;
        }
        piv[k] = p;
        if p != k {
            for c in 0..r {
                a.swap(c * r + k, c * r + p);
            }
        }
        let d = a[k * r + k];
        for i in k + 1..r {
            a[k * r + i] /= d;
        }
        for c in k + 1..r {
            let f = a[c * r + k];
            if f != 0.0 {
                for i in k + 1..r {
                    a[c * r + i] -= a[k * r + i] * f;
                }
            }
        }
    }
    true
}

/// Solve with the factors of [`lu_factor`], in place.
fn lu_solve(a: &[f64], r: usize, piv: &[usize], b: &mut [f64]) {
    // the row swaps of the factorization act on whole rows (L included): apply them all
    // first, then the two triangular solves
    for k in 0..r {
        b.swap(k, piv[k]);
    }
    for k in 0..r {
        let bk = b[k];
        for i in k + 1..r {
            b[i] -= a[k * r + i] * bk;
        }
    }
    for k in (0..r).rev() {
        b[k] /= a[k * r + k];
        let bk = b[k];
        for i in 0..k {
            b[i] -= a[k * r + i] * bk;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lu_with_pivoting_solves_small_systems() {
        let mut state = 11u64;
        let mut rnd = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for r in 1..12 {
            // column-major, with a small leading diagonal so that pivoting happens
            let a: Vec<f64> = (0..r * r)
                .map(|k| {
                    if k % (r + 1) == 0 {
                        1e-3 * rnd()
                    } else {
                        rnd()
                    }
                })
                .collect();
            let x: Vec<f64> = (0..r).map(|_| rnd()).collect();
            let mut b = vec![0.0; r];
            for c in 0..r {
                for i in 0..r {
                    b[i] += a[c * r + i] * x[c];
                }
            }
            let mut f = a.clone();
            let mut piv = vec![0; r];
            assert!(lu_factor(&mut f, r, &mut piv));
            lu_solve(&f, r, &piv, &mut b);
            for i in 0..r {
                assert!((b[i] - x[i]).abs() < 1e-9, "r = {r}: {} vs {}", b[i], x[i]);
            }
        }
    }
}
