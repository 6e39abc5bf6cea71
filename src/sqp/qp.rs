//! Dense strictly convex QP solver: the dual active-set method of Goldfarb and Idnani.
//!
//! ```text
//!     minimize    ½ xᵀG x + aᵀx               G = LLᵀ positive definite (n × n)
//!     subject to  l_A ≤ Aᵀx ≤ u_A              A: n × m_c (one column per constraint)
//!                 l_x ≤ x   ≤ u_x
//! ```
//!
//! Each finite side of a row is one inequality `nₖᵀx ≥ bₖ` (lower side: `nₖ = aᵢ, bₖ = lᵢ`;
//! upper side: `nₖ = −aᵢ, bₖ = −uᵢ`); rows with `l = u` are equalities, as are fixed
//! variables. Bounds are constraints with normals `±eⱼ`, so their products with the
//! factors below cost `O(n)` instead of `O(n²)`.
//!
//! **Method** (D. Goldfarb, A. Idnani, *A numerically stable dual method for solving strictly
//! convex quadratic programs*, Math. Programming 27, 1983). The solver keeps a working set `𝒜`
//! of linearly independent constraints, the minimizer `x` of the QP restricted to `𝒜` (all
//! held as equalities) with multipliers `u ≥ 0` for the inequalities of `𝒜` — a dual feasible
//! pair — and the factorization
//!
//! ```text
//!     J = L⁻ᵀQ,   JᵀN_𝒜 = [R; 0]      (Q orthogonal, R upper triangular q × q)
//! ```
//! so that `J₂J₂ᵀ` (the last `n − q` columns of `J`) is the reduced inverse Hessian and
//! `J₁R⁻ᵀ` a generalized inverse of `N_𝒜ᵀ`. One iteration picks the most violated constraint
//! `p` (scaled by `‖nₚ‖`), computes the primal direction `z = J₂J₂ᵀnₚ` and the dual direction
//! `r = R⁻¹J₁ᵀnₚ`, and takes `t = min(t₁, t₂)` with the full step `t₂ = −sₚ / zᵀnₚ` (`sₚ =
//! nₚᵀx − bₚ < 0`) and the partial step `t₁ = min_{k: rₖ>0} uₖ/rₖ` over inequalities of `𝒜`:
//! `x ← x + t z`, `u ← u − t r`, `u_p ← u_p + t`. A full step adds `p` to `𝒜`, a partial step
//! drops the blocking constraint. `z = 0` with no blocking constraint (`t = ∞`) proves the QP
//! infeasible. Adding and dropping update `J` and `R` by Givens rotations (`O(n²)` each); the
//! only `O(n³)` work is `J₀ = L⁻ᵀ` once per solve.
//!
//! **Warm start.** A guess of the active set (e.g. from the previous SQP iteration) is
//! factorized directly; the working-set minimizer is
//! `x = J₁R⁻ᵀb_𝒜 − J₂J₂ᵀa`, `u = R⁻¹(R⁻ᵀb_𝒜 + J₁ᵀa)`, and inequalities with negative
//! multipliers are dropped one at a time (most negative first) until `u ≥ 0`, which restores
//! the dual feasibility the method needs. Linearly dependent guesses are skipped.
//!
//! **Multipliers** come out in Ipopt's convention for the QP's Lagrangian:
//! `Gx + a + Aλ − z_L + z_U = 0`, `z_L, z_U ≥ 0`; `λᵢ ≥ 0` at an upper, `≤ 0` at a lower side.
//!
//! **Time limit.** [`QpSolver::deadline`] is checked once per column of `J₀ = L⁻ᵀ` and once
//! per iteration (each at least `O(n)` work, most `O(n²)`); past it the solve ends with
//! [`QpStatus::TimeLimit`] (with the last iterate, or `x = 0` before the first).
//!
//! All work arrays are allocated in [`QpSolver::new`]; [`QpSolver::solve`] does not allocate.

use std::time::Instant;

use nalgebra::DMatrix;

/// A QP in the form of the module docs. `hessian_factor` holds the lower Cholesky factor `L`
/// of `G = LLᵀ` (only its lower triangle is read), `a_t` the constraint normals as columns.
#[derive(Debug, Clone, Copy)]
pub struct QpProblem<'a> {
    pub hessian_factor: &'a DMatrix<f64>,
    pub gradient: &'a [f64],
    /// `A` (n × m_c): column `i` is the gradient of constraint `i`.
    pub a_t: &'a DMatrix<f64>,
    pub a_lower: &'a [f64],
    pub a_upper: &'a [f64],
    pub x_lower: &'a [f64],
    pub x_upper: &'a [f64],
}

/// How a QP solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// KKT point found (the unique minimizer).
    Optimal,
    /// The constraints admit no point (detected by the dual method, or `l > u`).
    Infeasible,
    /// The iteration limit was hit (numerical cycling); the last iterate is kept.
    IterationLimit,
    /// [`QpSolver::deadline`] passed (see the module docs for the iterate kept).
    TimeLimit,
}

/// Workspace and results of the dual active-set QP solver for fixed dimensions.
#[derive(Debug, Clone)]
pub struct QpSolver {
    n: usize,
    mc: usize,
    j: DMatrix<f64>,
    r: DMatrix<f64>,
    r_norm: f64,
    /// Working set (constraint ids, see [`QpSolver::active_set`]); equalities first.
    active: Vec<usize>,
    /// Multipliers of the working set.
    u: Vec<f64>,
    n_eq: usize,
    in_set: Vec<bool>,
    x: Vec<f64>,
    d: Vec<f64>,
    z: Vec<f64>,
    rv: Vec<f64>,
    ja: Vec<f64>,
    y: Vec<f64>,
    col_norm: Vec<f64>,
    lambda: Vec<f64>,
    z_lower: Vec<f64>,
    z_upper: Vec<f64>,
    iterations: usize,
    /// Relative feasibility tolerance of the QP constraints. Default `1e-11`.
    pub feasibility_tol: f64,
    /// Iteration limit; `0` means `10·(n + m_c) + 100`.
    pub max_iter: usize,
    /// Wall-clock deadline of each solve (`None`: no limit).
    pub deadline: Option<Instant>,
}

/// Ids of the sides of the constraints: general lower, general upper, bound lower, bound upper.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    GenLower(usize),
    GenUpper(usize),
    BndLower(usize),
    BndUpper(usize),
}

impl QpSolver {
    /// Workspace for QPs with `n` variables and `mc` general constraints.
    pub fn new(n: usize, mc: usize) -> Self {
        QpSolver {
            n,
            mc,
            j: DMatrix::zeros(n, n),
            r: DMatrix::zeros(n, n),
            r_norm: 1.0,
            active: Vec::with_capacity(n),
            u: Vec::with_capacity(n),
            n_eq: 0,
            in_set: vec![false; 2 * mc + 2 * n],
            x: vec![0.0; n],
            d: vec![0.0; n],
            z: vec![0.0; n],
            rv: vec![0.0; n],
            ja: vec![0.0; n],
            y: vec![0.0; n],
            col_norm: vec![0.0; mc],
            lambda: vec![0.0; mc],
            z_lower: vec![0.0; n],
            z_upper: vec![0.0; n],
            iterations: 0,
            feasibility_tol: 1e-11,
            max_iter: 0,
            deadline: None,
        }
    }

    /// The solution (or last iterate).
    pub fn x(&self) -> &[f64] {
        &self.x
    }
    /// Multipliers `λ` of the general constraints (sign convention in the module docs).
    pub fn lambda(&self) -> &[f64] {
        &self.lambda
    }
    /// Lower-bound multipliers `z_L ≥ 0`.
    pub fn z_lower(&self) -> &[f64] {
        &self.z_lower
    }
    /// Upper-bound multipliers `z_U ≥ 0`.
    pub fn z_upper(&self) -> &[f64] {
        &self.z_upper
    }
    /// The final working set as constraint ids: `i` and `m_c + i` are the lower and upper
    /// side of row `i`, `2m_c + j` and `2m_c + n + j` those of variable `j`. Pass it back as
    /// the warm start of the next, similar QP.
    pub fn active_set(&self) -> &[usize] {
        &self.active
    }

    fn side(&self, id: usize) -> Side {
        let (n, mc) = (self.n, self.mc);
        if id < mc {
            Side::GenLower(id)
        } else if id < 2 * mc {
            Side::GenUpper(id - mc)
        } else if id < 2 * mc + n {
            Side::BndLower(id - 2 * mc)
        } else {
            Side::BndUpper(id - 2 * mc - n)
        }
    }

    /// `(bₖ, present, equality)` of a constraint side.
    fn rhs(&self, p: &QpProblem, id: usize) -> (f64, bool, bool) {
        match self.side(id) {
            Side::GenLower(i) => (
                p.a_lower[i],
                p.a_lower[i].is_finite(),
                p.a_lower[i] == p.a_upper[i],
            ),
            Side::GenUpper(i) => (
                -p.a_upper[i],
                p.a_upper[i].is_finite() && p.a_lower[i] != p.a_upper[i],
                false,
            ),
            Side::BndLower(j) => (
                p.x_lower[j],
                p.x_lower[j].is_finite(),
                p.x_lower[j] == p.x_upper[j],
            ),
            Side::BndUpper(j) => (
                -p.x_upper[j],
                p.x_upper[j].is_finite() && p.x_lower[j] != p.x_upper[j],
                false,
            ),
        }
    }

    /// `nₖᵀv`.
    fn normal_dot(&self, p: &QpProblem, id: usize, v: &[f64]) -> f64 {
        let n = self.n;
        match self.side(id) {
            Side::GenLower(i) => dot(&p.a_t.as_slice()[i * n..(i + 1) * n], v),
            Side::GenUpper(i) => -dot(&p.a_t.as_slice()[i * n..(i + 1) * n], v),
            Side::BndLower(j) => v[j],
            Side::BndUpper(j) => -v[j],
        }
    }

    fn normal_norm(&self, id: usize) -> f64 {
        match self.side(id) {
            Side::GenLower(i) | Side::GenUpper(i) => self.col_norm[i],
            _ => 1.0,
        }
    }

    /// `d = Jᵀnₖ`.
    fn jt_normal(&mut self, p: &QpProblem, id: usize) {
        let n = self.n;
        let js = self.j.as_slice();
        match self.side(id) {
            Side::GenLower(i) | Side::GenUpper(i) => {
                let s = if matches!(self.side(id), Side::GenLower(_)) {
                    1.0
                } else {
                    -1.0
                };
                let a = &p.a_t.as_slice()[i * n..(i + 1) * n];
                for (k, dk) in self.d.iter_mut().enumerate() {
                    *dk = s * dot(&js[k * n..(k + 1) * n], a);
                }
            }
            Side::BndLower(j) => {
                for (k, dk) in self.d.iter_mut().enumerate() {
                    *dk = js[k * n + j];
                }
            }
            Side::BndUpper(j) => {
                for (k, dk) in self.d.iter_mut().enumerate() {
                    *dk = -js[k * n + j];
                }
            }
        }
    }

    /// `‖d[q..]‖` small relative to `‖d‖`: the normal is (numerically) in the span of the
    /// working set.
    fn dependent(&self) -> bool {
        let q = self.active.len();
        let tail: f64 = self.d[q..].iter().map(|v| v * v).sum::<f64>().sqrt();
        let all: f64 = self.d.iter().map(|v| v * v).sum::<f64>().sqrt();
        tail <= 1e-10 * all.max(f64::MIN_POSITIVE)
    }

    /// Append constraint `id` whose `d = Jᵀn` is in `self.d` to the factorization.
    fn add(&mut self, id: usize, u: f64) {
        let n = self.n;
        let q = self.active.len();
        let js = self.j.as_mut_slice();
        for jj in (q + 1..n).rev() {
            let (mut cc, mut ss) = (self.d[jj - 1], self.d[jj]);
            let h = cc.hypot(ss);
            if h == 0.0 {
                continue;
            }
            self.d[jj] = 0.0;
            cc /= h;
            ss /= h;
            if cc < 0.0 {
                cc = -cc;
                ss = -ss;
                self.d[jj - 1] = -h;
            } else {
                self.d[jj - 1] = h;
            }
            let xny = ss / (1.0 + cc);
            let (left, right) = js.split_at_mut(jj * n);
            let c0 = &mut left[(jj - 1) * n..];
            let c1 = &mut right[..n];
            for k in 0..n {
                let (t1, t2) = (c0[k], c1[k]);
                c0[k] = t1 * cc + t2 * ss;
                c1[k] = xny * (t1 + c0[k]) - t2;
            }
        }
        for i in 0..=q {
            self.r[(i, q)] = self.d[i];
        }
        self.r_norm = self.r_norm.max(self.d[q].abs());
        self.active.push(id);
        self.u.push(u);
        self.in_set[id] = true;
    }

    /// Remove the working-set entry at position `pos` and retriangularize.
    fn drop_at(&mut self, pos: usize) {
        let n = self.n;
        let id = self.active.remove(pos);
        self.u.remove(pos);
        self.in_set[id] = false;
        let q = self.active.len(); // after removal
        for c in pos..q {
            for i in 0..=c + 1 {
                self.r[(i, c)] = self.r[(i, c + 1)];
            }
        }
        for i in 0..=q {
            self.r[(i, q)] = 0.0;
        }
        let js = self.j.as_mut_slice();
        for jj in pos..q {
            let (mut cc, mut ss) = (self.r[(jj, jj)], self.r[(jj + 1, jj)]);
            let h = cc.hypot(ss);
            if h == 0.0 {
                continue;
            }
            cc /= h;
            ss /= h;
            self.r[(jj + 1, jj)] = 0.0;
            if cc < 0.0 {
                self.r[(jj, jj)] = -h;
                cc = -cc;
                ss = -ss;
            } else {
                self.r[(jj, jj)] = h;
            }
            let xny = ss / (1.0 + cc);
            for k in jj + 1..q {
                let (t1, t2) = (self.r[(jj, k)], self.r[(jj + 1, k)]);
                let a = t1 * cc + t2 * ss;
                self.r[(jj, k)] = a;
                self.r[(jj + 1, k)] = xny * (t1 + a) - t2;
            }
            let (left, right) = js.split_at_mut((jj + 1) * n);
            let c0 = &mut left[jj * n..];
            let c1 = &mut right[..n];
            for k in 0..n {
                let (t1, t2) = (c0[k], c1[k]);
                c0[k] = t1 * cc + t2 * ss;
                c1[k] = xny * (c0[k] + t1) - t2;
            }
        }
    }

    /// `rv[..q] = R⁻¹ d[..q]`.
    fn solve_r(&mut self) {
        let q = self.active.len();
        for i in (0..q).rev() {
            let mut s = self.d[i];
            for k in i + 1..q {
                s -= self.r[(i, k)] * self.rv[k];
            }
            self.rv[i] = s / self.r[(i, i)];
        }
    }

    /// `z = J₂ d₂`.
    fn update_z(&mut self) {
        let n = self.n;
        let q = self.active.len();
        self.z.fill(0.0);
        let js = self.j.as_slice();
        for k in q..n {
            let dk = self.d[k];
            if dk != 0.0 {
                axpy(dk, &js[k * n..(k + 1) * n], &mut self.z);
            }
        }
    }

    /// Minimizer and multipliers of the QP with the working set held as equalities.
    fn working_set_point(&mut self, p: &QpProblem) {
        let n = self.n;
        let q = self.active.len();
        // y₁ = R⁻ᵀ b
        for i in 0..q {
            let (b, _, _) = self.rhs(p, self.active[i]);
            let mut s = b;
            for k in 0..i {
                s -= self.r[(k, i)] * self.y[k];
            }
            self.y[i] = s / self.r[(i, i)];
        }
        let js = self.j.as_slice();
        for k in 0..n {
            self.ja[k] = dot(&js[k * n..(k + 1) * n], p.gradient);
        }
        for k in q..n {
            self.y[k] = -self.ja[k];
        }
        self.x.fill(0.0);
        for k in 0..n {
            axpy(self.y[k], &js[k * n..(k + 1) * n], &mut self.x);
        }
        // u = R⁻¹ (y₁ + J₁ᵀ a)
        for i in 0..q {
            self.d[i] = self.y[i] + self.ja[i];
        }
        self.solve_r();
        self.u[..q].copy_from_slice(&self.rv[..q]);
    }

    fn time_is_up(&self) -> bool {
        self.deadline.is_some_and(|t| Instant::now() > t)
    }

    /// Solve `p`, trying the constraints of `warm` (ids as in [`QpSolver::active_set`]) as the
    /// initial working set. The results stay in the workspace.
    pub fn solve(&mut self, p: &QpProblem, warm: &[usize]) -> QpStatus {
        let (n, mc) = (self.n, self.mc);
        assert_eq!(p.hessian_factor.shape(), (n, n), "QP Hessian factor shape");
        assert_eq!(p.a_t.shape(), (n, mc), "QP constraint matrix shape");
        assert!(p.gradient.len() == n && p.x_lower.len() == n && p.x_upper.len() == n);
        assert!(p.a_lower.len() == mc && p.a_upper.len() == mc);
        self.iterations = 0;
        self.active.clear();
        self.u.clear();
        self.in_set.fill(false);
        self.lambda.fill(0.0);
        self.z_lower.fill(0.0);
        self.z_upper.fill(0.0);
        self.r_norm = 1.0;
        let max_iter = if self.max_iter == 0 {
            10 * (n + mc) + 100
        } else {
            self.max_iter
        };
        for i in 0..mc {
            self.col_norm[i] = dot(
                &p.a_t.as_slice()[i * n..(i + 1) * n],
                &p.a_t.as_slice()[i * n..(i + 1) * n],
            )
            .sqrt()
            .max(f64::MIN_POSITIVE);
        }
        if (0..mc).any(|i| p.a_lower[i] > p.a_upper[i])
            || (0..n).any(|j| p.x_lower[j] > p.x_upper[j])
        {
            self.x.fill(0.0);
            return QpStatus::Infeasible;
        }

        // J = L⁻ᵀ (upper triangular): solve Lᵀ J = I column by column.
        let l = p.hessian_factor;
        self.j.fill(0.0);
        for c in 0..n {
            if self.time_is_up() {
                self.x.fill(0.0);
                return QpStatus::TimeLimit;
            }
            for i in (0..=c).rev() {
                let mut s = if i == c { 1.0 } else { 0.0 };
                for k in i + 1..=c {
                    s -= l[(k, i)] * self.j[(k, c)];
                }
                self.j[(i, c)] = s / l[(i, i)];
            }
        }

        // Equalities first (never dropped), then the warm-start guesses.
        let n_ids = 2 * mc + 2 * n;
        for id in (0..mc).chain(2 * mc..2 * mc + n) {
            let (_, present, eq) = self.rhs(p, id);
            if present && eq {
                self.jt_normal(p, id);
                if !self.dependent() {
                    self.add(id, 0.0);
                }
            }
        }
        self.n_eq = self.active.len();
        for &id in warm {
            if id >= n_ids || self.in_set[id] {
                continue;
            }
            let (_, present, eq) = self.rhs(p, id);
            if !present || eq {
                continue;
            }
            // never both sides of one row
            let other = match self.side(id) {
                Side::GenLower(i) => mc + i,
                Side::GenUpper(i) => i,
                Side::BndLower(j) => 2 * mc + n + j,
                Side::BndUpper(j) => 2 * mc + j,
            };
            if self.in_set[other] {
                continue;
            }
            if self.time_is_up() {
                self.x.fill(0.0);
                return QpStatus::TimeLimit;
            }
            self.jt_normal(p, id);
            if !self.dependent() {
                self.add(id, 0.0);
            }
        }
        loop {
            if self.time_is_up() {
                self.x.fill(0.0);
                return QpStatus::TimeLimit;
            }
            self.working_set_point(p);
            let mut worst = None;
            let mut umin = 0.0;
            for k in self.n_eq..self.active.len() {
                if self.u[k] < umin {
                    umin = self.u[k];
                    worst = Some(k);
                }
            }
            match worst {
                Some(k) => self.drop_at(k),
                None => break,
            }
        }
        // Dependent equalities must hold at the working-set point, else the QP is infeasible.
        for id in (0..mc).chain(2 * mc..2 * mc + n) {
            let (b, present, eq) = self.rhs(p, id);
            if present && eq && !self.in_set[id] {
                let s = self.normal_dot(p, id, &self.x) - b;
                let scale = 1.0 + b.abs() / self.normal_norm(id);
                if s.abs() / self.normal_norm(id) > 1e3 * self.feasibility_tol * scale {
                    return QpStatus::Infeasible;
                }
            }
        }

        loop {
            // Step 1: most violated constraint.
            let mut best: Option<(usize, f64)> = None;
            let mut best_v = 0.0;
            for id in 0..n_ids {
                if self.in_set[id] {
                    continue;
                }
                let (b, present, eq) = self.rhs(p, id);
                if !present || eq {
                    continue;
                }
                let s = self.normal_dot(p, id, &self.x) - b;
                let nn = self.normal_norm(id);
                let v = -s / nn;
                if v > self.feasibility_tol * (1.0 + b.abs() / nn) && v > best_v {
                    best_v = v;
                    best = Some((id, s));
                }
            }
            let Some((ip, mut sp)) = best else {
                self.finish();
                return QpStatus::Optimal;
            };
            let mut up = 0.0;
            // Step 2: move towards satisfying constraint ip.
            loop {
                self.iterations += 1;
                if self.iterations > max_iter {
                    self.finish();
                    return QpStatus::IterationLimit;
                }
                if self.time_is_up() {
                    self.finish();
                    return QpStatus::TimeLimit;
                }
                self.jt_normal(p, ip);
                let q = self.active.len();
                self.solve_r();
                let dep = self.dependent();
                self.update_z();
                let mut t1 = f64::INFINITY;
                let mut blocking = None;
                for k in self.n_eq..q {
                    if self.rv[k] > 0.0 {
                        let ratio = self.u[k] / self.rv[k];
                        if ratio < t1 {
                            t1 = ratio;
                            blocking = Some(k);
                        }
                    }
                }
                let t2 = if dep {
                    f64::INFINITY
                } else {
                    let ztn = self.d[q..].iter().map(|v| v * v).sum::<f64>();
                    -sp / ztn
                };
                let t = t1.min(t2);
                if !t.is_finite() {
                    self.finish();
                    return QpStatus::Infeasible;
                }
                for k in 0..q {
                    self.u[k] -= t * self.rv[k];
                }
                up += t;
                if t2.is_finite() {
                    axpy(t, &self.z, &mut self.x);
                }
                if t2 <= t1 {
                    // full step: ip joins the working set (`d` still holds Jᵀnₚ)
                    self.add(ip, up);
                    break;
                }
                let k = blocking.expect("t1 finite implies a blocking constraint");
                self.drop_at(k);
                let (b, _, _) = self.rhs(p, ip);
                sp = self.normal_dot(p, ip, &self.x) - b;
            }
        }
    }

    /// Translate the working-set multipliers into `λ`, `z_L`, `z_U`.
    fn finish(&mut self) {
        self.lambda.fill(0.0);
        self.z_lower.fill(0.0);
        self.z_upper.fill(0.0);
        for (k, &id) in self.active.iter().enumerate() {
            let u = self.u[k];
            match self.side(id) {
                Side::GenLower(i) => self.lambda[i] = -u,
                Side::GenUpper(i) => self.lambda[i] = u,
                Side::BndLower(j) => {
                    if u >= 0.0 {
                        self.z_lower[j] = u
                    } else {
                        self.z_upper[j] = -u
                    }
                }
                Side::BndUpper(j) => self.z_upper[j] = u,
            }
        }
    }
}

#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[inline]
pub(crate) fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const INF: f64 = f64::INFINITY;

    /// A QP given by its dense Hessian; rows of `a` are constraint gradients.
    struct Dense {
        g: DMatrix<f64>,
        c: Vec<f64>,
        a: Vec<Vec<f64>>,
        al: Vec<f64>,
        au: Vec<f64>,
        xl: Vec<f64>,
        xu: Vec<f64>,
    }

    impl Dense {
        fn new(g: DMatrix<f64>, c: &[f64]) -> Self {
            let n = c.len();
            Dense {
                g,
                c: c.to_vec(),
                a: vec![],
                al: vec![],
                au: vec![],
                xl: vec![-INF; n],
                xu: vec![INF; n],
            }
        }
        fn row(mut self, a: &[f64], lo: f64, up: f64) -> Self {
            self.a.push(a.to_vec());
            self.al.push(lo);
            self.au.push(up);
            self
        }
        fn bounds(mut self, lo: &[f64], up: &[f64]) -> Self {
            self.xl = lo.to_vec();
            self.xu = up.to_vec();
            self
        }
        fn solve_warm(&self, s: &mut QpSolver, warm: &[usize]) -> QpStatus {
            let n = self.c.len();
            let l = self.g.clone().cholesky().expect("PD test Hessian").l();
            let mut at = DMatrix::zeros(n, self.a.len());
            for (i, r) in self.a.iter().enumerate() {
                for j in 0..n {
                    at[(j, i)] = r[j];
                }
            }
            let p = QpProblem {
                hessian_factor: &l,
                gradient: &self.c,
                a_t: &at,
                a_lower: &self.al,
                a_upper: &self.au,
                x_lower: &self.xl,
                x_upper: &self.xu,
            };
            s.solve(&p, warm)
        }
        fn solve(&self) -> (QpStatus, QpSolver) {
            let mut s = QpSolver::new(self.c.len(), self.a.len());
            let st = self.solve_warm(&mut s, &[]);
            (st, s)
        }
        fn objective(&self, x: &[f64]) -> f64 {
            let xv = nalgebra::DVector::from_column_slice(x);
            0.5 * xv.dot(&(&self.g * &xv)) + dot(&self.c, x)
        }

        /// Largest violation of the KKT conditions in Ipopt's sign convention.
        fn kkt_error(&self, s: &QpSolver) -> f64 {
            let n = self.c.len();
            let x = s.x();
            let xv = nalgebra::DVector::from_column_slice(x);
            let mut grad: Vec<f64> = (&self.g * &xv)
                .iter()
                .zip(&self.c)
                .map(|(a, b)| a + b)
                .collect();
            let mut err: f64 = 0.0;
            for (i, r) in self.a.iter().enumerate() {
                let ax = dot(r, x);
                let lam = s.lambda()[i];
                axpy(lam, r, &mut grad);
                err = err.max(self.al[i] - ax).max(ax - self.au[i]);
                if lam > 0.0 {
                    err = err.max(lam * (self.au[i] - ax));
                } else {
                    err = err.max(-lam * (ax - self.al[i]));
                }
            }
            for j in 0..n {
                let (zl, zu) = (s.z_lower()[j], s.z_upper()[j]);
                grad[j] += zu - zl;
                err = err.max(self.xl[j] - x[j]).max(x[j] - self.xu[j]);
                err = err.max(-zl).max(-zu);
                if zl > 0.0 {
                    err = err.max(zl * (x[j] - self.xl[j]));
                }
                if zu > 0.0 {
                    err = err.max(zu * (self.xu[j] - x[j]));
                }
            }
            grad.iter().fold(err, |e, g| e.max(g.abs()))
        }
    }

    fn close(a: &[f64], b: &[f64], tol: f64) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= tol, "{a:?} vs {b:?}");
        }
    }

    #[test]
    fn deadline_ends_the_solve() {
        let g = DMatrix::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 3.0]);
        let qp = Dense::new(g, &[1.0, 2.0]).row(&[1.0, 1.0], 1.0, INF);
        let mut s = QpSolver::new(2, 1);
        s.deadline = Some(Instant::now() - std::time::Duration::from_millis(1));
        assert_eq!(qp.solve_warm(&mut s, &[]), QpStatus::TimeLimit);
        s.deadline = Some(Instant::now() + std::time::Duration::from_secs(3600));
        assert_eq!(qp.solve_warm(&mut s, &[]), QpStatus::Optimal);
        assert!(qp.kkt_error(&s) < 1e-12);
    }

    #[test]
    fn unconstrained_minimizer() {
        let g = DMatrix::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 3.0]);
        let (st, s) = Dense::new(g, &[1.0, 2.0]).solve();
        assert_eq!(st, QpStatus::Optimal);
        // G x = -c  →  x = -(1/11)[3 -1; -1 4][1; 2] = [-1/11, -7/11]
        close(s.x(), &[-1.0 / 11.0, -7.0 / 11.0], 1e-14);
    }

    #[test]
    fn equality_only() {
        // min x₁² + x₂² + x₃²  s.t.  x₁ + x₂ + x₃ = 3,  x₁ − x₃ = 1
        let q = Dense::new(DMatrix::identity(3, 3) * 2.0, &[0.0; 3])
            .row(&[1.0, 1.0, 1.0], 3.0, 3.0)
            .row(&[1.0, 0.0, -1.0], 1.0, 1.0);
        let (st, s) = q.solve();
        assert_eq!(st, QpStatus::Optimal);
        // x = (1.5, 1, 0.5); 2x + λ₁(1,1,1) + λ₂(1,0,−1) = 0 → λ₁ = −2, λ₂ = −1
        close(s.x(), &[1.5, 1.0, 0.5], 1e-13);
        close(s.lambda(), &[-2.0, -1.0], 1e-13);
        assert!(q.kkt_error(&s) < 1e-13);
    }

    #[test]
    fn inequality_nocedal_wright_16_4() {
        // Nocedal & Wright, Example 16.4: solution (1.4, 1.7), first constraint active.
        let q = Dense::new(DMatrix::identity(2, 2) * 2.0, &[-2.0, -5.0])
            .row(&[1.0, -2.0], -2.0, INF)
            .row(&[-1.0, -2.0], -6.0, INF)
            .row(&[-1.0, 2.0], -2.0, INF)
            .bounds(&[0.0, 0.0], &[INF, INF]);
        let (st, s) = q.solve();
        assert_eq!(st, QpStatus::Optimal);
        close(s.x(), &[1.4, 1.7], 1e-13);
        close(s.lambda(), &[-0.8, 0.0, 0.0], 1e-13);
        close(s.z_lower(), &[0.0, 0.0], 0.0);
        assert_eq!(s.active_set(), &[0]);
        assert!(q.kkt_error(&s) < 1e-13);
    }

    #[test]
    fn upper_sides_and_bounds() {
        // min (x₁−3)² + (x₂−3)²  s.t.  x₁ + x₂ ≤ 4 (range [−10, 4]),  x₁ ≤ 1.5
        let q = Dense::new(DMatrix::identity(2, 2) * 2.0, &[-6.0, -6.0])
            .row(&[1.0, 1.0], -10.0, 4.0)
            .bounds(&[-INF, -INF], &[1.5, INF]);
        let (st, s) = q.solve();
        assert_eq!(st, QpStatus::Optimal);
        // x = (1.5, 2.5): 2(x−3) + λ(1,1) + (z_U, 0) = 0 → λ = 1, z_U = 2
        close(s.x(), &[1.5, 2.5], 1e-13);
        close(s.lambda(), &[1.0], 1e-13);
        close(s.z_upper(), &[2.0, 0.0], 1e-13);
        assert!(q.kkt_error(&s) < 1e-13);
    }

    #[test]
    fn degenerate_vertex() {
        // Four constraints through (1, 1), the unconstrained minimizer (2, 2) outside all.
        let q = Dense::new(DMatrix::identity(2, 2) * 2.0, &[-4.0, -4.0])
            .row(&[1.0, 1.0], -INF, 2.0)
            .row(&[2.0, 1.0], -INF, 3.0)
            .row(&[1.0, 2.0], -INF, 3.0)
            .bounds(&[-INF, -INF], &[1.0, 1.0]);
        let (st, s) = q.solve();
        assert_eq!(st, QpStatus::Optimal);
        close(s.x(), &[1.0, 1.0], 1e-12);
        assert!((q.objective(s.x()) - (-6.0)).abs() < 1e-12);
        assert!(q.kkt_error(&s) < 1e-12, "{}", q.kkt_error(&s));
        assert!(s.active_set().len() <= 2, "independent working set");
    }

    #[test]
    fn redundant_consistent_equalities() {
        let q = Dense::new(DMatrix::identity(2, 2) * 2.0, &[0.0, 0.0])
            .row(&[1.0, 1.0], 1.0, 1.0)
            .row(&[2.0, 2.0], 2.0, 2.0);
        let (st, s) = q.solve();
        assert_eq!(st, QpStatus::Optimal);
        close(s.x(), &[0.5, 0.5], 1e-13);
        assert!(q.kkt_error(&s) < 1e-12);
    }

    #[test]
    fn infeasible_qps() {
        let g = || DMatrix::identity(2, 2);
        let inconsistent_rows =
            Dense::new(g(), &[0.0, 0.0])
                .row(&[1.0, 1.0], 2.0, INF)
                .row(&[1.0, 1.0], -INF, 1.0);
        assert_eq!(inconsistent_rows.solve().0, QpStatus::Infeasible);
        let rows_vs_bounds = Dense::new(g(), &[1.0, -1.0])
            .row(&[1.0, 1.0], 3.0, INF)
            .bounds(&[0.0, 0.0], &[1.0, 1.0]);
        assert_eq!(rows_vs_bounds.solve().0, QpStatus::Infeasible);
        let inconsistent_equalities =
            Dense::new(g(), &[0.0, 0.0])
                .row(&[1.0, 1.0], 1.0, 1.0)
                .row(&[2.0, 2.0], 3.0, 3.0);
        assert_eq!(inconsistent_equalities.solve().0, QpStatus::Infeasible);
        let empty_range = Dense::new(g(), &[0.0, 0.0]).row(&[1.0, 0.0], 1.0, 0.0);
        assert_eq!(empty_range.solve().0, QpStatus::Infeasible);
    }

    #[test]
    fn warm_start_reproduces_solution_with_fewer_iterations() {
        let q = Dense::new(DMatrix::identity(2, 2) * 2.0, &[-2.0, -5.0])
            .row(&[1.0, -2.0], -2.0, INF)
            .row(&[-1.0, -2.0], -6.0, INF)
            .row(&[-1.0, 2.0], -2.0, INF)
            .bounds(&[0.0, 0.0], &[INF, INF]);
        let (_, mut s) = q.solve();
        let cold_iters = s.iterations;
        let x = s.x().to_vec();
        let warm = s.active_set().to_vec();
        assert_eq!(q.solve_warm(&mut s, &warm), QpStatus::Optimal);
        close(s.x(), &x, 1e-13);
        assert!(
            s.iterations < cold_iters,
            "{} vs {cold_iters}",
            s.iterations
        );
        // a wrong guess (constraint 3 and bound 2, whose multipliers would be negative) is
        // dropped and the result is unchanged
        assert_eq!(q.solve_warm(&mut s, &[2, 2 * 3 + 1]), QpStatus::Optimal);
        close(s.x(), &x, 1e-13);
        assert!(q.kkt_error(&s) < 1e-13);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        /// Random strictly convex QPs that are feasible by construction: the solver must find
        /// a KKT point no worse than the known feasible point.
        #[test]
        fn random_feasible_qps_satisfy_kkt(
            n in 1usize..7,
            mc in 0usize..7,
            seed in any::<u64>(),
        ) {
            let mut rng = seed | 1;
            let mut next = move || {
                rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17;
                (rng % 2001) as f64 / 1000.0 - 1.0
            };
            let m = DMatrix::from_fn(n, n, |_, _| next());
            let g = m.transpose() * &m + DMatrix::identity(n, n) * 0.1;
            let c: Vec<f64> = (0..n).map(|_| 3.0 * next()).collect();
            let xf: Vec<f64> = (0..n).map(|_| next()).collect();
            let mut q = Dense::new(g, &c);
            for i in 0..mc {
                let a: Vec<f64> = (0..n).map(|_| next()).collect();
                let v = dot(&a, &xf);
                let kind = next();
                let (lo, up) = if i == 0 && kind > 0.5 {
                    (v, v)
                } else if kind > 0.0 {
                    (v - next().abs(), INF)
                } else {
                    (v - next().abs(), v + next().abs())
                };
                q = q.row(&a, lo, up);
            }
            let lo: Vec<f64> = xf.iter().map(|v| if next() > 0.0 { v - next().abs() } else { -INF }).collect();
            let up: Vec<f64> = xf.iter().map(|v| if next() > 0.0 { v + next().abs() } else { INF }).collect();
            q = q.bounds(&lo, &up);
            let (st, s) = q.solve();
            prop_assert_eq!(st, QpStatus::Optimal);
            let e = q.kkt_error(&s);
            prop_assert!(e < 1e-8, "KKT error {}", e);
            prop_assert!(q.objective(s.x()) <= q.objective(&xf) + 1e-10);
            // warm start from the own active set gives the same point
            let warm = s.active_set().to_vec();
            let x = s.x().to_vec();
            let mut s2 = QpSolver::new(n, mc);
            prop_assert_eq!(q.solve_warm(&mut s2, &warm), QpStatus::Optimal);
            for (a, b) in x.iter().zip(s2.x()) {
                prop_assert!((a - b).abs() < 1e-8);
            }
        }
    }
}
