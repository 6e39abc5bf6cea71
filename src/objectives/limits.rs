//! Limits every sample's motion must keep: the value types of the robust limits of a front.
//!
//! The controls `u` are shared by all samples, so control (effort) limits are bounds of the
//! front's variables; positions and velocities differ per sample. For sample `j` with nodes
//! `q_k` (`k = 0 … K`, `q_0` fixed) and time step `h`, with `(x)₊ = max(0, x)`:
//!
//! ```text
//!   Vⱼ = Σ_{k=1..K} Σᵢ [ ((q_{k,i} − qᵘᵢ)₊ / sᵢ)² + ((qˡᵢ − q_{k,i})₊ / sᵢ)² ]         (position)
//!      + Σ_{k=0..K−1} Σᵢ ((|q_{k+1,i} − q_{k,i}|/h − vᵢ)₊ / vᵢ)²                  (velocity)
//! ```
//!
//! in each limit's own units scaled by its range: `sᵢ = qᵘᵢ − qˡᵢ` where both bounds are
//! finite, else 1 (rad or m); `vᵢ` the velocity limit. `Vⱼ = 0` exactly when sample `j` keeps
//! every limit, and `Vⱼ` is continuously differentiable in the nodes. Each term is one *row*
//! `r` (a limit at a node or interval): the row's scaled value `g_{jr}` (`q_{k,i}/sᵢ`,
//! `(q_{k+1,i} − q_{k,i})/(h vᵢ)`, a path constraint over its range), its scaled bounds and
//! its excess `e_{jr} ≥ 0` beyond them, `Vⱼ = Σ_r e_{jr}²` ([`StateLimits::row_values`]).
//!
//! With `[pareto] limits = "expected"` ([`LimitMode`]) every front solve keeps, for each of
//! the `R` rows of a motion, the expected squared excess within its share of `ε`:
//!
//! ```text
//!   c_r = Σⱼ wⱼ⁺ e_{jr}² ≤ ε/R   (r = 1 … R),   so  E[V] = Σ_r c_r ≤ ε
//!   wⱼ⁺ = max(wⱼ, 0)   (a negative weight of a sparse grid would reward a violation)
//!   ∇c_r = Σⱼ 2 wⱼ⁺ e_{jr} ∇e_{jr},   curvature Σⱼ 2 wⱼ⁺ ∇e_{jr}∇e_{jr}ᵀ (Gauss–Newton)
//! ```
//!
//! ([`LimitRows::means`]); the row gradients `∇g_{jr}` come from the node sensitivities
//! `∂q_k/∂u` (forward, tangent-linear: `vi/adjoint.rs`, `node_sensitivities`) of the samples
//! that leave a limit somewhere ([`RowGradients::Violating`]: a sample within every limit
//! costs no sensitivities). One aggregated constraint `E[V] ≤ ε` (gradient by one
//! node-seeded adjoint per violating sample, `Adjoint::backward_nodes`, still what
//! [`LimitEvaluation`] reports) did not converge where several pieces were active at once
//! (the wall of `tests/path.rs`, touched at several intervals: 3000 iterations; with one
//! constraint per row: 8–117 iterations).
//!
//! `E[V] ≤ ε` weighs a sample by its probability: a sample of small weight may still leave
//! a limit (the report's `worst`). `[pareto] limits = "worst"` keeps every sample within
//! every limit: the hard rows themselves, one constraint per sample, limit and node or
//! interval, linear in each violation, with the same Jacobians and no curvature
//! (Gauss–Newton: the rows are linearized). Three smooth forms of a worst-sample
//! constraint were tried first and did not converge from the deterministic start on the arm
//! of `tests/limits.rs` — a log-sum-exp maximum `(1/β) ln Σⱼ exp(βVⱼ) ≤ ε` (with the
//! sharpness that keeps it within `ε` of the maximum, `β ~ ln(n)/ε`, a hard maximum for any
//! start outside the limits), one constraint `Vⱼ/ε ≤ 1` per sample, and `√(Vⱼ/ε) ≤ 1` —
//! though part of that failure was Ipopt's initial barrier parameter, which front solves
//! with limits now set small (`moo/control.rs`, `LIMIT_MU_INIT`). `√(E[V]/ε) ≤ 1`, linear in
//! a violation, stalls on the kink where a sample starts to touch a limit. A start far
//! outside the limits (the UR5 of `problems/ur5_reach.toml` with `limits = "urdf"`: `c_r`
//! 10⁹ times its share at the deterministic controls) does not converge under `expected`;
//! `worst` first projects such a start onto its rows (`moo/refpoint.rs`, `LimitProjection`).

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

pub use crate::config::LimitMode;

/// `x = (q̄, q̇, u_k)` of the interval from node `a = q_k` to `b = q_{k+1}` under the control
/// `uk` with step `h` (the arguments of a [`PathFunction`]).
pub fn interval_point(a: &[f64], b: &[f64], uk: &[f64], h: f64, x: &mut [f64]) {
    let n = a.len();
    for i in 0..n {
        x[i] = 0.5 * (a[i] + b[i]);
        x[n + i] = (b[i] - a[i]) / h;
    }
    x[2 * n..].copy_from_slice(uk);
}

/// A gradient `row` in `x = (q̄, q̇, u)` ([`interval_point`]) as the derivatives in coordinate
/// `i` of the two nodes: `(½g_q̄ − g_q̇/h, ½g_q̄ + g_q̇/h)`.
pub fn node_weights(row: &[f64], n: usize, i: usize, h: f64) -> (f64, f64) {
    (0.5 * row[i] - row[n + i] / h, 0.5 * row[i] + row[n + i] / h)
}

/// The range `upper − lower` a limit's violation is scaled by, or 1 with an open side.
fn range_scale(lower: f64, upper: f64) -> f64 {
    let r = upper - lower;
    if r.is_finite() && r > 0.0 {
        r
    } else {
        1.0
    }
}

/// Functions `g(q̄, q̇, u; p)` of one interval `k` that a motion keeps within `[lower,
/// upper]`: `q̄ = (q_k + q_{k+1})/2` and `q̇ = (q_{k+1} − q_k)/h` (the states of the midpoint
/// rule) and the control `u_k` (`[[ocp.path]]` of a problem file:
/// `mechanics::symbolic::SymbolicPath`). Arguments `x = (q̄, q̇, u)`, `2n + m` entries.
pub trait PathFunction: Send + Sync + std::fmt::Debug {
    /// Number of functions `P`.
    fn count(&self) -> usize;
    /// Their names (the expression texts).
    fn names(&self) -> &[String];
    /// Lower bounds (`-∞`: none).
    fn lower(&self) -> &[f64];
    /// Upper bounds (`∞`: none).
    fn upper(&self) -> &[f64];
    /// The `P` values at `x` into `out` and, if asked, their Jacobian in `x` (row-major
    /// `P × (2n + m)`).
    fn eval(&self, x: &[f64], params: &[f64], out: &mut [f64], jac: Option<&mut [f64]>);
    /// `Σ_c w_c ∇²g_c(x)` (row-major, `(2n + m)²`).
    fn weighted_hessian(&self, x: &[f64], params: &[f64], w: &[f64], out: &mut [f64]);
}

/// The position, velocity and path limits of a motion (`±∞` and `∞`: none).
#[derive(Debug, Clone)]
pub struct StateLimits {
    /// The coordinates' names (for reports).
    pub names: Vec<String>,
    /// Lower position limits `qˡ` (rad or m).
    pub q_lower: Vec<f64>,
    /// Upper position limits `qᵘ` (rad or m).
    pub q_upper: Vec<f64>,
    /// Velocity limits `v` of the discrete velocities `|q_{k+1} − q_k|/h` (rad/s or m/s).
    pub qdot_max: Vec<f64>,
    /// Path constraints, if any.
    pub path: Option<std::sync::Arc<dyn PathFunction>>,
    /// Intervals `K` of the motions (for the hard rows' count).
    pub intervals: usize,
}

/// Which limit a violation is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LimitKind {
    /// A position limit at a node.
    Position,
    /// A velocity limit over an interval.
    Velocity,
    /// A path constraint over an interval.
    Path,
}

/// The largest scaled violation of one kind in one motion: `(x)₊/s` or `(|v| − vᵢ)₊/vᵢ`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct KindViolation {
    /// The largest scaled violation (0: within the limits).
    pub amount: f64,
    /// Its coordinate.
    pub coordinate: usize,
    /// Its node (position) or interval (velocity).
    pub step: usize,
}

/// One motion's violation of the limits.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MotionViolation {
    /// `Vⱼ` (module docs).
    pub v: f64,
    /// The largest position violation.
    pub position: KindViolation,
    /// The largest velocity violation.
    pub velocity: KindViolation,
    /// The largest path-constraint violation (`coordinate`: the constraint's index).
    #[serde(default)]
    pub path: KindViolation,
    /// The largest control (effort) violation (`coordinate`: the control's index, `step`: the
    /// interval). The controls are shared by every sample, so it is the same for all of them
    /// and not part of `Vⱼ` (fronts keep the controls within their bounds as bounds of their
    /// variables); `dmoc check-samples` reports it for controls from elsewhere.
    #[serde(default)]
    pub effort: KindViolation,
}

/// The largest scaled violation of the control bounds `[lower, upper]` (one entry per control
/// of an interval) by the controls `u` (`K·m`, interval by interval), scaled by each bound's
/// range (1 where a bound is infinite).
pub fn control_violation(u: &[f64], lower: &[f64], upper: &[f64]) -> KindViolation {
    let m = lower.len().max(1);
    let mut worst = KindViolation::default();
    for (i, v) in u.iter().enumerate() {
        let (j, k) = (i % m, i / m);
        let excess = LimitRows::excess(*v, lower[j], upper[j]).0 / range_scale(lower[j], upper[j]);
        if excess > worst.amount {
            worst = KindViolation {
                amount: excess,
                coordinate: j,
                step: k,
            };
        }
    }
    worst
}

impl StateLimits {
    /// Whether any limit is finite or a path constraint is given.
    pub fn any(&self) -> bool {
        self.path.is_some()
            || self
                .q_lower
                .iter()
                .chain(&self.q_upper)
                .chain(&self.qdot_max)
                .any(|v| v.is_finite())
    }

    /// The range scale `sᵢ` of coordinate `i`'s position limits.
    fn scale(&self, i: usize) -> f64 {
        range_scale(self.q_lower[i], self.q_upper[i])
    }

    /// `Vⱼ` of the motion `q` (nodes `0 … K`, `n` coordinates each, step `h`) under the
    /// controls `u` (`K·m`) with parameters `params`; when `grad` is given (`(K + 1)·n`
    /// entries) the node derivatives `∂Vⱼ/∂q_k` are written into it (node 0 included; it is
    /// fixed, so callers ignore it), and when `grad_u` is given (`K·m`) the explicit
    /// derivatives in the controls (of the path constraints).
    pub fn violation(
        &self,
        q: &[f64],
        u: &[f64],
        params: &[f64],
        h: f64,
        mut grad: Option<&mut [f64]>,
        mut grad_u: Option<&mut [f64]>,
    ) -> MotionViolation {
        if let Some(g) = grad_u.as_deref_mut() {
            g.fill(0.0);
        }
        let n = self.q_lower.len();
        let nodes = q.len() / n.max(1);
        let mut out = MotionViolation::default();
        if let Some(g) = grad.as_deref_mut() {
            g.fill(0.0);
        }
        let worst = |kv: &mut KindViolation, amount: f64, i: usize, k: usize| {
            if amount > kv.amount {
                *kv = KindViolation {
                    amount,
                    coordinate: i,
                    step: k,
                };
            }
        };
        for i in 0..n {
            let (lo, up, s) = (self.q_lower[i], self.q_upper[i], self.scale(i));
            for k in 1..nodes {
                let x = q[k * n + i];
                let (over, under) = ((x - up).max(0.0) / s, (lo - x).max(0.0) / s);
                if over > 0.0 || under > 0.0 {
                    out.v += over * over + under * under;
                    worst(&mut out.position, over.max(under), i, k);
                    if let Some(g) = grad.as_deref_mut() {
                        g[k * n + i] += 2.0 * (over - under) / s;
                    }
                }
            }
            let vmax = self.qdot_max[i];
            if vmax.is_finite() {
                for k in 0..nodes.saturating_sub(1) {
                    let d = (q[(k + 1) * n + i] - q[k * n + i]) / h;
                    let e = (d.abs() - vmax).max(0.0) / vmax;
                    if e > 0.0 {
                        out.v += e * e;
                        worst(&mut out.velocity, e, i, k);
                        if let Some(g) = grad.as_deref_mut() {
                            let dd = 2.0 * e / vmax * d.signum() / h;
                            g[(k + 1) * n + i] += dd;
                            g[k * n + i] -= dd;
                        }
                    }
                }
            }
        }
        if let Some(f) = &self.path {
            self.path_terms(f.as_ref(), q, u, params, h, &mut out, grad, grad_u);
        }
        out
    }

    /// The path terms of [`Self::violation`]: `Σ_k Σ_c ((g_c − gᵘ_c)₊² + (gˡ_c − g_c)₊²)/s_c²`
    /// (`s_c` the range `gᵘ − gˡ`, or 1 with an open side), chained from `x = (q̄, q̇, u_k)` to
    /// `q_k`, `q_{k+1}` and `u_k`.
    #[allow(clippy::too_many_arguments)]
    fn path_terms(
        &self,
        f: &dyn PathFunction,
        q: &[f64],
        u: &[f64],
        params: &[f64],
        h: f64,
        out: &mut MotionViolation,
        mut grad: Option<&mut [f64]>,
        mut grad_u: Option<&mut [f64]>,
    ) {
        let n = self.q_lower.len();
        let intervals = q.len() / n - 1;
        let m = u.len() / intervals.max(1);
        let (pc, nx) = (f.count(), 2 * n + m);
        let mut x = vec![0.0; nx];
        let mut g = vec![0.0; pc];
        let mut jac = vec![0.0; pc * nx];
        let want = grad.is_some() || grad_u.is_some();
        for k in 0..intervals {
            let (a, b) = (&q[k * n..(k + 1) * n], &q[(k + 1) * n..(k + 2) * n]);
            interval_point(a, b, &u[k * m..(k + 1) * m], h, &mut x);
            f.eval(&x, params, &mut g, want.then_some(jac.as_mut_slice()));
            for c in 0..pc {
                let (lo, up) = (f.lower()[c], f.upper()[c]);
                let s = range_scale(lo, up);
                let (over, under) = ((g[c] - up).max(0.0) / s, (lo - g[c]).max(0.0) / s);
                if !(over > 0.0 || under > 0.0) {
                    continue;
                }
                out.v += over * over + under * under;
                let amount = over.max(under);
                if amount > out.path.amount {
                    out.path = KindViolation {
                        amount,
                        coordinate: c,
                        step: k,
                    };
                }
                let dg = 2.0 * (over - under) / s;
                let row = &jac[c * nx..(c + 1) * nx];
                if let Some(gq) = grad.as_deref_mut() {
                    for i in 0..n {
                        let (wa, wb) = node_weights(row, n, i, h);
                        gq[k * n + i] += dg * wa;
                        gq[(k + 1) * n + i] += dg * wb;
                    }
                }
                if let Some(gu) = grad_u.as_deref_mut() {
                    for j in 0..m {
                        gu[k * m + j] += dg * row[2 * n + j];
                    }
                }
            }
        }
    }
}

/// The hard form of the limits (`[pareto] limits = "worst"`): one row per sample, limit and
/// node or interval, each scaled by its range,
///
/// ```text
///   qˡᵢ/sᵢ ≤ q_{k,i}/sᵢ ≤ qᵘᵢ/sᵢ              k = 1 … K   (coordinates with a position limit)
///   −1 ≤ (q_{k+1,i} − q_{k,i})/(h vᵢ) ≤ 1        k = 0 … K−1 (coordinates with a velocity limit)
///   gˡ_c/s_c ≤ g_c(q̄_k, q̇_k, u_k)/s_c ≤ gᵘ_c/s_c k = 0 … K−1 (path constraints)
/// ```
///
/// with Jacobians from the node sensitivities `∂q_k/∂u` (`vi/adjoint.rs`,
/// `node_sensitivities`).
impl StateLimits {
    fn position_coordinates(&self) -> Vec<usize> {
        (0..self.q_lower.len())
            .filter(|&i| self.q_lower[i].is_finite() || self.q_upper[i].is_finite())
            .collect()
    }

    fn velocity_coordinates(&self) -> Vec<usize> {
        (0..self.qdot_max.len())
            .filter(|&i| self.qdot_max[i].is_finite())
            .collect()
    }

    fn path_scale(f: &dyn PathFunction, c: usize) -> f64 {
        range_scale(f.lower()[c], f.upper()[c])
    }

    /// Rows of one motion of `intervals` intervals.
    pub fn rows_per_motion(&self, intervals: usize) -> usize {
        let path = self.path.as_ref().map_or(0, |f| f.count());
        intervals * (self.position_coordinates().len() + self.velocity_coordinates().len() + path)
    }

    /// The rows' bounds (scaled).
    pub fn row_bounds(&self, intervals: usize, lower: &mut [f64], upper: &mut [f64]) {
        let mut r = 0;
        for i in self.position_coordinates() {
            let s = self.scale(i);
            for _ in 0..intervals {
                (lower[r], upper[r]) = (self.q_lower[i] / s, self.q_upper[i] / s);
                r += 1;
            }
        }
        for _ in self.velocity_coordinates() {
            for _ in 0..intervals {
                (lower[r], upper[r]) = (-1.0, 1.0);
                r += 1;
            }
        }
        if let Some(f) = &self.path {
            for _ in 0..intervals {
                for c in 0..f.count() {
                    let s = Self::path_scale(f.as_ref(), c);
                    (lower[r], upper[r]) = (f.lower()[c] / s, f.upper()[c] / s);
                    r += 1;
                }
            }
        }
    }

    /// The rows' values (scaled) of the motion `q` under `u` into `values` and, with the node
    /// sensitivities `sens` (`(K + 1)·n·nu`, [`crate::vi`]'s layout), their gradients in `u`
    /// into `jac` (rows of `nu = u.len()`).
    #[allow(clippy::too_many_arguments)]
    pub fn row_values(
        &self,
        q: &[f64],
        u: &[f64],
        params: &[f64],
        h: f64,
        sens: Option<&[f64]>,
        values: &mut [f64],
        mut jac: Option<&mut [f64]>,
    ) {
        let n = self.q_lower.len();
        let intervals = q.len() / n - 1;
        let nu = u.len();
        let m = nu / intervals.max(1);
        let s_row = |k: usize, i: usize| -> &[f64] {
            let sens = sens.expect("sensitivities with the Jacobian");
            &sens[(k * n + i) * nu..(k * n + i + 1) * nu]
        };
        let mut r = 0;
        for i in self.position_coordinates() {
            let s = self.scale(i);
            for k in 1..=intervals {
                values[r] = q[k * n + i] / s;
                if let Some(j) = jac.as_deref_mut() {
                    for (d, v) in j[r * nu..(r + 1) * nu].iter_mut().zip(s_row(k, i)) {
                        *d = v / s;
                    }
                }
                r += 1;
            }
        }
        for i in self.velocity_coordinates() {
            let c = 1.0 / (h * self.qdot_max[i]);
            for k in 0..intervals {
                values[r] = (q[(k + 1) * n + i] - q[k * n + i]) * c;
                if let Some(j) = jac.as_deref_mut() {
                    let (a, b) = (s_row(k, i), s_row(k + 1, i));
                    for (d, (x, y)) in j[r * nu..(r + 1) * nu].iter_mut().zip(a.iter().zip(b)) {
                        *d = (y - x) * c;
                    }
                }
                r += 1;
            }
        }
        if let Some(f) = &self.path {
            let (pc, nx) = (f.count(), 2 * n + m);
            let (mut x, mut g, mut jx) = (vec![0.0; nx], vec![0.0; pc], vec![0.0; pc * nx]);
            for k in 0..intervals {
                let (a, b) = (&q[k * n..(k + 1) * n], &q[(k + 1) * n..(k + 2) * n]);
                interval_point(a, b, &u[k * m..(k + 1) * m], h, &mut x);
                f.eval(
                    &x,
                    params,
                    &mut g,
                    jac.is_some().then_some(jx.as_mut_slice()),
                );
                for c in 0..pc {
                    let s = Self::path_scale(f.as_ref(), c);
                    values[r] = g[c] / s;
                    if let Some(j) = jac.as_deref_mut() {
                        let row = &mut j[r * nu..(r + 1) * nu];
                        row.fill(0.0);
                        let jr = &jx[c * nx..(c + 1) * nx];
                        for i in 0..n {
                            let (ca, cb) = node_weights(jr, n, i, h);
                            for ((d, a), b) in row.iter_mut().zip(s_row(k, i)).zip(s_row(k + 1, i))
                            {
                                *d += (ca * a + cb * b) / s;
                            }
                        }
                        for jj in 0..m {
                            row[k * m + jj] += jr[2 * n + jj] / s;
                        }
                    }
                    r += 1;
                }
            }
        }
    }
}

/// Which gradients of the hard rows an evaluation gives
/// ([`crate::objectives::UncertainObjectives::evaluate_limit_rows`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowGradients {
    /// Values only.
    None,
    /// Every sample's rows (`worst`).
    Every,
    /// The rows of samples that leave a limit somewhere; the others' are zero (`expected`:
    /// only a violation has a gradient).
    Violating,
}

/// The hard rows of every sample at one `u`
/// ([`crate::objectives::UncertainObjectives::evaluate_limit_rows`]).
#[derive(Debug, Clone, Default)]
pub struct LimitRows {
    /// Rows per sample ([`StateLimits::rows_per_motion`]).
    pub per_sample: usize,
    /// Every sample's row values, sample by sample.
    pub values: Vec<f64>,
    /// Their gradients, rows of `nu` (with gradients; zero where [`RowGradients::Violating`]
    /// skipped a sample).
    pub jac: Vec<f64>,
    /// The samples' weights `wⱼ⁺ = max(wⱼ, 0)`.
    pub weights: Vec<f64>,
}

impl LimitRows {
    /// The scaled violation `e` of value `g` against `[lo, up]` and its sign `∂e/∂g`.
    fn excess(g: f64, lo: f64, up: f64) -> (f64, f64) {
        if g > up {
            (g - up, 1.0)
        } else if g < lo {
            (lo - g, -1.0)
        } else {
            (0.0, 0.0)
        }
    }

    /// The expected squared violation of every row, `c_r = Σⱼ wⱼ⁺ e_{jr}²` (`Σ_r c_r = E[V]`),
    /// into `values` (`per_sample` entries) and, with `jac` (`per_sample × nu`), its gradient
    /// `∇c_r = Σⱼ 2 wⱼ⁺ e_{jr} ∂e_{jr}/∂g ∇g_{jr}`, summed in sample order.
    pub fn means(
        &self,
        lower: &[f64],
        upper: &[f64],
        values: &mut [f64],
        mut jac: Option<&mut [f64]>,
    ) {
        let rows = self.per_sample;
        let nu = if rows == 0 || self.values.is_empty() {
            0
        } else {
            self.jac.len() / self.values.len()
        };
        values.fill(0.0);
        if let Some(j) = jac.as_deref_mut() {
            j.fill(0.0);
        }
        for (s, (v, w)) in self
            .values
            .chunks(rows.max(1))
            .zip(&self.weights)
            .enumerate()
        {
            for r in 0..rows {
                let (e, sign) = Self::excess(v[r], lower[r], upper[r]);
                if e == 0.0 || *w == 0.0 {
                    continue;
                }
                values[r] += w * e * e;
                if let Some(j) = jac.as_deref_mut() {
                    let c = 2.0 * w * e * sign;
                    let g = &self.jac[(s * rows + r) * nu..(s * rows + r + 1) * nu];
                    for (d, x) in j[r * nu..(r + 1) * nu].iter_mut().zip(g) {
                        *d += c * x;
                    }
                }
            }
        }
    }

    /// Add `Σ_r λ_r Σⱼ 2 wⱼ⁺ ∇g_{jr}∇g_{jr}ᵀ` over the violated rows (the Gauss–Newton
    /// curvature of the `c_r`, exact but for the rows' own curvature) into the lower triangle
    /// `values` (row by row, `nu(nu + 1)/2` entries).
    pub fn add_mean_curvature(
        &self,
        lower: &[f64],
        upper: &[f64],
        lambda: &[f64],
        values: &mut [f64],
    ) {
        let rows = self.per_sample;
        if rows == 0 || self.values.is_empty() {
            return;
        }
        let nu = self.jac.len() / self.values.len();
        for (s, (v, w)) in self.values.chunks(rows).zip(&self.weights).enumerate() {
            for r in 0..rows {
                let c = 2.0 * w * lambda[r];
                if c == 0.0 || Self::excess(v[r], lower[r], upper[r]).0 == 0.0 {
                    continue;
                }
                let g = &self.jac[(s * rows + r) * nu..(s * rows + r + 1) * nu];
                let mut k = 0;
                for a in 0..nu {
                    let ca = c * g[a];
                    for b in &g[..=a] {
                        values[k] += ca * b;
                        k += 1;
                    }
                }
            }
        }
    }
}

/// The limits over all samples at one `u` ([`crate::objectives::UncertainObjectives::evaluate_limits`]).
#[derive(Debug, Clone, Default)]
pub struct LimitEvaluation {
    /// `E[V]`, the constrained value.
    pub value: f64,
    /// `∇ᵤ E[V]` (`expected` with the gradient; empty otherwise).
    pub grad: Vec<f64>,
    /// The Gauss–Newton-like curvature `H` of `E[V]` (module docs; with the gradient).
    pub gauss_newton: DMatrix<f64>,
    /// `E[V]`.
    pub expected: f64,
    /// `maxⱼ Vⱼ` and the sample it is of.
    pub worst: f64,
    /// The sample of `worst`.
    pub worst_sample: usize,
    /// The worst sample's motion.
    pub worst_motion: MotionViolation,
}

/// A point's violation of the limits over the samples, as `front.json` reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LimitViolation {
    /// `E[V]` (scaled, module docs).
    pub expected: f64,
    /// `maxⱼ Vⱼ`.
    pub worst: f64,
    /// The sample of `worst`.
    pub worst_sample: usize,
    /// The worst sample's largest scaled violation, and of which limit (`"velocity of
    /// wrist_3_joint in interval 12"`); `None` when every sample keeps every limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<String>,
    /// That largest scaled violation (0 within the limits).
    pub amount: f64,
}

impl LimitViolation {
    /// The report of an evaluation of the limits of `limits`.
    pub fn of(e: &LimitEvaluation, limits: &StateLimits) -> Self {
        let m = &e.worst_motion;
        let kinds = [
            ("position", m.position, "at node"),
            ("velocity", m.velocity, "in interval"),
            ("path", m.path, "in interval"),
        ];
        let (kind, kv, at) =
            kinds
                .into_iter()
                .fold(kinds[0], |a, b| if b.1.amount > a.1.amount { b } else { a });
        LimitViolation {
            expected: e.expected,
            worst: e.worst,
            worst_sample: e.worst_sample,
            limit: (kv.amount > 0.0).then(|| {
                let names = match (kind, &limits.path) {
                    ("path", Some(f)) => f.names(),
                    _ => &limits.names,
                };
                let name = names.get(kv.coordinate).map_or("?", String::as_str);
                match kind {
                    "path" => format!("path constraint `{name}` {at} {}", kv.step),
                    _ => format!("{kind} of {name} {at} {}", kv.step),
                }
            }),
            amount: kv.amount,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> StateLimits {
        StateLimits {
            names: vec!["a".into(), "b".into()],
            q_lower: vec![-1.0, f64::NEG_INFINITY],
            q_upper: vec![1.0, 0.5],
            qdot_max: vec![2.0, f64::INFINITY],
            path: None,
            intervals: 2,
        }
    }

    #[test]
    fn zero_inside_and_the_node_gradient_matches_central_differences() {
        let l = limits();
        let h = 0.1;
        let inside = [0.0, 0.0, 0.1, 0.2, 0.2, 0.4];
        assert_eq!(l.violation(&inside, &[0.0; 2], &[], h, None, None).v, 0.0);
        // node 1 above a's bound, node 2 b above 0.5, interval 1 of a too fast
        let q = [0.0, 0.0, 1.1, 0.3, 0.7, 0.6];
        let mut g = vec![0.0; 6];
        let m = l.violation(&q, &[0.0; 2], &[], h, Some(&mut g), None);
        assert!(m.v > 0.0);
        assert_eq!(m.velocity.coordinate, 0);
        assert!(m.position.amount > 0.0);
        for i in 0..6 {
            let e = 1e-6;
            let (mut p, mut n) = (q, q);
            p[i] += e;
            n[i] -= e;
            let fd = (l.violation(&p, &[0.0; 2], &[], h, None, None).v
                - l.violation(&n, &[0.0; 2], &[], h, None, None).v)
                / (2.0 * e);
            assert!(
                (fd - g[i]).abs() < 1e-6 * (1.0 + fd.abs()),
                "{i}: {fd} vs {}",
                g[i]
            );
        }
    }
}
