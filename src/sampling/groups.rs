//! Expectation objectives of one system and task over a sample set, evaluated in fixed
//! groups of samples in this process (the formulas of `E`, `Yⱼ`, `Fᵢ` and the measures are in
//! [`crate::objectives`]).
//!
//! # Predictors and determinism
//!
//! Every evaluation first simulates the centre of the samples `ξ̄ = Σ wⱼξⱼ / Σ wⱼ`
//! (trajectory `Q̄`) and, for each uncertain parameter `a`, the points `ξ̄ ± δₐeₐ` with `δₐ`
//! half the largest deviation of a sample in that parameter (trajectories `Qₐ±`), and for
//! each pair `a < b` (up to [`MAX_CROSS_DIRS`] uncertain parameters) the point
//! `ξ̄ + δₐeₐ + δ_b e_b` (`Qₐ_b`). Sample `j`, with `x = ξⱼ − ξ̄`, then starts every Newton
//! iteration from the second-order model
//!
//! ```text
//!   Pⱼ = Q̄ + Σₐ [Dₐ xₐ + ½ Dₐₐ xₐ²] + Σ_{a<b} Dₐ_b xₐ x_b        (see vi::Guess::Follow)
//!   Dₐ = (Qₐ+ − Qₐ−)/(2δₐ),  Dₐₐ = (Qₐ+ − 2Q̄ + Qₐ−)/δₐ²,
//!   Dₐ_b = (Qₐ_b − Qₐ+ − Q_b+ + Q̄)/(δₐδ_b)
//! ```
//!
//! (a probe that fails drops the terms it enters: one-sided `Dₐ`, no `Dₐₐ`, no `Dₐ_b`).
//! Its error is third order in the spread, so with the paper's ±0.5 % link lengths most
//! integrator steps converge in one Newton iteration (`dmoc check-samples`: 1.0x per step,
//! against 2.0 with the first-order model `Q̄ + Σₐ (Qₐ+ − Q̄)/δₐ xₐ` used before). The model
//! depends on the sample alone: no sample's result depends on which samples were
//! simulated before it on the same thread. A sample whose simulation fails from that
//! predictor is retried by continuation in the parameters, `ξ(t) = ξ̄ + t(ξⱼ − ξ̄)` for
//! `t = ¼, ½, ¾, 1`, each stage following the trajectory of the previous one.
//!
//! Samples are processed in fixed groups of [`GROUP`] consecutive samples (in parallel by
//! rayon); each group sums its values and gradients in sample order and the groups are summed
//! in group order. The Gauss–Newton matrix is formed from the stacked rows
//! `A = [√(2|wⱼ|) ∂rᵢ/∂u]` as `A Aᵀ` over fixed column tiles. So `F`, `∇F` and the
//! Gauss–Newton matrix are bitwise the same for any number of threads.
//!
//! For a system with a vectorized kernel ([`LagrangianSystem::lanes`], the robot arm)
//! a group runs its samples in chunks of [`LANES`] consecutive samples through
//! [`crate::vi::lanes`] (forward Newton iterations, terminal Jacobians, then one adjoint
//! sweep of the chunk for all seeds) and adds every sample's contributions in sample order,
//! as the scalar loop does. The lanes take the model's predictor in increment form, step by
//! step: `Δ²Pⱼ,ₖ = Δ²Q̄ₖ + Σ_t m_t(x) Δ²C_t,ₖ` with the second differences `Δ²` of the centre
//! and of every term's coefficients `C_t` formed once per evaluation (the same predictor as
//! the scalar loop's `Pⱼ`, up to rounding). A chunk in which a lane leaves the lane sweep
//! (damping, a non-finite number, a singular matrix) and everything after it in the group go
//! through the scalar loop (with its continuation fallback and error reports). Which chunk
//! that is depends on the group's samples alone, so the thread count still changes no bit.
//! Workspaces are allocated once (one per concurrently running group, kept in a pool): an
//! evaluation allocates nothing after the first.
//!
//! # Abandoning an evaluation
//!
//! Before each group (and before the predictor runs) the sweep looks at its
//! [`Cancel`] (the run's stop flag and deadline, [`UncertainObjectives::set_cancel`]); a group
//! that starts after it fired simulates nothing and reports [`SimError::Abandoned`] for its
//! first sample, so the evaluation fails and the solver above is abandoned. The time to
//! notice is one group (32 samples) per thread. The check reads a flag and the clock only: an
//! evaluation it does not stop gives the same bits as before, for any thread count.

use std::sync::Mutex;

use std::ops::Range;
use std::time::Instant;

use nalgebra::{DMatrix, DMatrixView};
use rayon::prelude::*;

use super::tree::{self, Part, SplitObjectives};
use crate::lanes::{self, L4, LANES};
use crate::mechanics::{LagDerivLanes, LagrangianSystem, Task};
use crate::objectives::limits::{LimitRows, MotionViolation, RowGradients};
use crate::objectives::{
    Cancel, Evaluation, Level, LimitEvaluation, Measure, SampleError, SampleReport, StateLimits,
    SweepStats, UncertainObjectives,
};
use crate::uncertainty::Samples;
use crate::vi::lanes::{backward_lanes, path_increment, simulate_lanes, LaneOutcome, MAX_SEEDS};
use crate::vi::{
    node_sensitivities, Adjoint, Guess, SimError, TerminalJacobian, Trajectory,
    VariationalIntegrator,
};

/// Samples per group (the unit of parallel work and of the fixed summation order).
pub(crate) const GROUP: usize = 32;

/// Per-sample scratch of one running group.
struct SampleWs<const N: usize> {
    traj: Trajectory<N>,
    tj: TerminalJacobian<N>,
    /// The predictor `Pⱼ`, and the previous stage of a continuation.
    path: Vec<[f64; N]>,
    stage: Vec<[f64; N]>,
    row: Vec<f64>,
    params: Vec<f64>,
    /// The predictor model's monomials `xₐ x_b` of this sample.
    mono: Vec<f64>,
    /// The monomials of a lane chunk by term (in lane 0's workspace).
    lane_mono: Vec<L4>,
    /// Adjoint rows of a lane chunk (`seeds × LANES × nu`).
    lane_rows: Vec<f64>,
    /// The lanes' derivatives of `L` at every step's midpoints ([`simulate_lanes`]).
    lane_store: Vec<LagDerivLanes<N>>,
    /// `∂Vⱼ/∂q_k` of the robust limits (`K + 1` nodes).
    nodes: Vec<[f64; N]>,
    /// The node sensitivities `∂q_k/∂u` of the hard limit rows (sized on first use).
    sens: Vec<f64>,
}

/// Results of one group, summed in sample order.
#[derive(Debug, Clone)]
struct GroupOut {
    miss: f64,
    grad: Vec<f64>,
    /// The group's Gauss–Newton block `L_g R_gᵀ` (`nu × nu`, at [`Level::GaussNewton`]).
    gn: DMatrix<f64>,
    stats: SweepStats,
    error: Option<(usize, SimError)>,
}

/// The first-order predictor model around the centre of the samples.
struct Predictor<const N: usize> {
    centre: Vec<f64>,
    /// `(parameter index, δₐ)` of the uncertain parameters.
    dirs: Vec<(usize, f64)>,
    nominal: Trajectory<N>,
    /// The model's terms, in a fixed order: `Dₐ` for every direction, then `½Dₐₐ`, then
    /// `Dₐ_b` (zero where a probe failed).
    terms: Vec<Term<N>>,
    /// The increments `g_k` ([`crate::vi::lanes::path_increment`]) of `Q̄`, then of every
    /// term's coefficients: the lanes' predictor `g_k = g_k(Q̄) + Σ_t m_t g_k(coef_t)` (the
    /// model's, up to rounding).
    incs: Vec<Vec<[f64; N]>>,
    /// `Qₐ+` per direction and whether it simulated.
    plus: Vec<Trajectory<N>>,
    plus_ok: Vec<bool>,
    probe: Trajectory<N>,
    params: Vec<f64>,
    /// Whether the centre simulated at the current controls (otherwise every sample starts
    /// from [`Guess::Extrapolate`]).
    valid: bool,
}

/// Mixed second-order terms of the predictor model are used up to this many uncertain
/// parameters (`d(d−1)/2` more probe simulations per evaluation); beyond, the model keeps the
/// pure terms only (`2d` probes).
pub(crate) const MAX_CROSS_DIRS: usize = 4;

/// One term `coef · xₐ x_b` of the predictor model (`b = None`: `coef · xₐ`); `a`, `b` index
/// the uncertain directions.
struct Term<const N: usize> {
    a: usize,
    b: Option<usize>,
    coef: Vec<[f64; N]>,
}

/// The terms of the model for `d` directions, in their fixed order (zero coefficients).
fn model_terms<const N: usize>(d: usize, nodes: usize) -> Vec<Term<N>> {
    let term = |a, b| Term {
        a,
        b,
        coef: vec![[0.0; N]; nodes],
    };
    let mut t: Vec<Term<N>> = (0..d).map(|a| term(a, None)).collect();
    t.extend((0..d).map(|a| term(a, Some(a))));
    if d <= MAX_CROSS_DIRS {
        for a in 0..d {
            for b in a + 1..d {
                t.push(term(a, Some(b)));
            }
        }
    }
    t
}

/// Expectation objectives of one system and task over a sample set.
pub(crate) struct SampledObjectives<'a, S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> {
    pub integ: VariationalIntegrator<'a, S, N>,
    pub task: Tk,
    pub q0: [f64; N],
    pub qdot0: [f64; N],
    pub samples: &'a Samples,
    pub intervals: usize,
    param_names: Vec<String>,
    /// Measure of the miss (default: the mean).
    measure: Measure,
    predictor: Predictor<N>,
    pool: Mutex<Vec<SampleWs<N>>>,
    groups: Vec<GroupOut>,
    /// `Aᵀ` stacked by sample (`nu × (samples · dim)`, column `j·dim + i` is
    /// `√(2|wⱼ|) ∂rᵢ/∂u` of sample `j`), and the same with the signs of the weights.
    rows: DMatrix<f64>,
    signed_rows: DMatrix<f64>,
    any_negative: bool,
    /// All `Yⱼ`, `∇Yⱼ` (rows of `nu`) and `∂M/∂Yⱼ` (non-mean measures).
    all_y: Vec<f64>,
    grads: Vec<f64>,
    coef: Vec<f64>,
    stats: SweepStats,
    /// Leaves of the reduction tree of the last sweep (see [`crate::sampling::tree`]).
    leaves: Vec<f64>,
    /// The groups and the level of the last sweep (for the gradient pass of a non-mean
    /// measure).
    swept: (Range<usize>, Level),
    /// Newton statistics of the predictor runs of the last sweep.
    predictor_stats: SweepStats,
    part: Part,
    /// When to abandon a sweep (looked at before every group).
    cancel: Cancel,
    /// The state limits of the robust front (`objectives/limits.rs`), and per sample the
    /// last pass's violation and `∇Vⱼ` (rows of `nu`, zero within the limits).
    limits: Option<StateLimits>,
    limit_motion: Vec<Result<MotionViolation, SimError>>,
    limit_rows: Vec<f64>,
}

impl<'a, S: LagrangianSystem<N>, Tk: Task<N> + Send, const N: usize>
    SampledObjectives<'a, S, Tk, N>
{
    /// Set up the objectives (the workspaces are sized here, once).
    pub(crate) fn new(
        integ: VariationalIntegrator<'a, S, N>,
        task: Tk,
        q0: [f64; N],
        qdot0: [f64; N],
        samples: &'a Samples,
        intervals: usize,
    ) -> Self {
        let ns = samples.len();
        let np = samples.params.first().map_or(0, |p| p.len());
        // centre of the samples and the uncertain directions
        let wsum: f64 = samples.weights.iter().sum();
        let mut centre = vec![0.0; np];
        for (p, &w) in samples.params.iter().zip(&samples.weights) {
            let w = if wsum > 0.0 {
                w / wsum
            } else {
                1.0 / ns as f64
            };
            for (c, v) in centre.iter_mut().zip(p) {
                *c += w * v;
            }
        }
        let mut dirs = Vec::new();
        for i in 0..np {
            let spread = samples
                .params
                .iter()
                .fold(0.0_f64, |a, p| a.max((p[i] - centre[i]).abs()));
            if spread > 0.0 {
                dirs.push((i, 0.5 * spread));
            }
        }
        let m = integ.m;
        let nu = intervals * m;
        let any_negative = samples.weights.iter().any(|w| *w < 0.0);
        let groups = ns.div_ceil(GROUP);
        let terms = model_terms(dirs.len(), intervals + 1);
        SampledObjectives {
            param_names: integ.sys.param_names(),
            predictor: Predictor {
                incs: vec![vec![[0.0; N]; intervals]; terms.len() + 1],
                terms,
                plus: (0..dirs.len())
                    .map(|_| Trajectory::new(intervals, m))
                    .collect(),
                plus_ok: vec![false; dirs.len()],
                centre,
                dirs,
                nominal: Trajectory::new(intervals, m),
                probe: Trajectory::new(intervals, m),
                params: vec![0.0; np],
                valid: false,
            },
            integ,
            task,
            q0,
            qdot0,
            samples,
            intervals,
            measure: Measure::Mean,
            pool: Mutex::new(Vec::new()),
            groups: vec![
                GroupOut {
                    miss: 0.0,
                    grad: vec![0.0; nu],
                    gn: DMatrix::zeros(0, 0),
                    stats: SweepStats::default(),
                    error: None,
                };
                groups
            ],
            rows: DMatrix::zeros(0, 0),
            signed_rows: DMatrix::zeros(0, 0),
            any_negative,
            all_y: vec![0.0; ns],
            grads: Vec::new(),
            coef: Vec::new(),
            stats: SweepStats::default(),
            leaves: Vec::new(),
            swept: (0..0, Level::Value),
            predictor_stats: SweepStats::default(),
            part: Part::default(),
            cancel: Cancel::default(),
            limits: None,
            limit_motion: Vec::new(),
            limit_rows: Vec::new(),
        }
    }

    /// Keep every sample's motion within `limits` in the fronts (`objectives/limits.rs`);
    /// limits that are all infinite are none.
    pub(crate) fn with_limits(mut self, limits: StateLimits) -> Self {
        assert_eq!(limits.q_lower.len(), N, "one limit per coordinate");
        self.limits = limits.any().then_some(limits);
        self
    }

    /// [`UncertainObjectives::evaluate_limit_rows`]: every sample simulated in parallel
    /// groups, its rows and (with the Jacobian) its node sensitivities, written in sample
    /// order.
    fn limit_rows_impl(
        &mut self,
        u: &[f64],
        gradients: RowGradients,
        out: &mut LimitRows,
    ) -> Result<(), SampleError> {
        let Some(limits) = &self.limits else {
            *out = LimitRows::default();
            return Ok(());
        };
        let nu = self.num_controls();
        assert_eq!(u.len(), nu, "control vector length");
        let (ns, kk) = (self.samples.len(), self.intervals);
        let rows = limits.rows_per_motion(kk);
        let jacobian = gradients != RowGradients::None;
        let (mut lower, mut upper) = (vec![0.0; rows], vec![0.0; rows]);
        if gradients == RowGradients::Violating {
            limits.row_bounds(kk, &mut lower, &mut upper);
        }
        out.per_sample = rows;
        out.weights.clear();
        out.weights
            .extend(self.samples.weights.iter().map(|w| w.max(0.0)));
        out.values.resize(ns * rows, 0.0);
        out.jac
            .resize(if jacobian { ns * rows * nu } else { 0 }, 0.0);
        self.update_predictor(u);
        let this = &*self;
        let limits = this.limits.as_ref().expect("checked above");
        let (pr, integ, x0) = (&this.predictor, &this.integ, (&this.q0, &this.qdot0));
        let h = integ.h;
        let width = if jacobian { rows * nu } else { 0 };
        let mut errors: Vec<Option<(usize, SimError)>> = vec![None; ns.div_ceil(GROUP)];
        let jac_chunks: Vec<&mut [f64]> = if jacobian {
            out.jac.chunks_mut(GROUP * width).collect()
        } else {
            (0..errors.len()).map(|_| <&mut [f64]>::default()).collect()
        };
        out.values
            .par_chunks_mut(GROUP * rows.max(1))
            .zip(jac_chunks)
            .zip(errors.par_iter_mut())
            .enumerate()
            .for_each(|(g, ((vals, jac), err))| {
                let mut ws = this.take_ws();
                ws.sens
                    .resize(if jacobian { (kk + 1) * N * nu } else { 0 }, 0.0);
                for l in 0..vals.len() / rows.max(1) {
                    let j = g * GROUP + l;
                    if this.cancel.fired() {
                        *err = Some((j, SimError::Abandoned));
                        break;
                    }
                    let xi = &this.samples.params[j];
                    let mut st = SweepStats::default();
                    if let Err(e) = Self::simulate_sample(integ, pr, x0, u, xi, &mut ws, &mut st) {
                        *err = Some((j, e));
                        break;
                    }
                    let q = ws.traj.q.as_flattened();
                    let v = &mut vals[l * rows..(l + 1) * rows];
                    // the values first, unless every sample's gradients are wanted anyway; with
                    // `Violating` a sample inside every limit needs no sensitivities
                    let wanted = match gradients {
                        RowGradients::Every => true,
                        _ => {
                            limits.row_values(q, u, xi, h, None, v, None);
                            let mut out = v.iter().zip(lower.iter().zip(&upper));
                            gradients == RowGradients::Violating
                                && out.any(|(g, (lo, up))| g > up || g < lo)
                        }
                    };
                    let jr = &mut jac[l * width..(l + 1) * width];
                    if wanted {
                        if let Err(e) = node_sensitivities(integ, &ws.traj, &mut ws.sens) {
                            *err = Some((j, e));
                            break;
                        }
                        limits.row_values(q, u, xi, h, Some(&ws.sens), v, Some(jr));
                    } else {
                        jr.fill(0.0);
                    }
                }
                this.pool.lock().unwrap_or_else(|e| e.into_inner()).push(ws);
            });
        match errors.into_iter().flatten().next() {
            Some((sample, error)) => Err(SampleError {
                sample,
                params: self.named_params(sample),
                error,
                rank: None,
            }),
            None => Ok(()),
        }
    }

    /// [`UncertainObjectives::evaluate_limits`]: every sample simulated in parallel groups,
    /// its `Vⱼ` and (violating samples only) `∇Vⱼ` by one node-seeded adjoint sweep, then the
    /// sums in sample order (the same bits for any thread count).
    fn limits_impl(
        &mut self,
        u: &[f64],
        gradient: bool,
        out: &mut LimitEvaluation,
    ) -> Result<(), SampleError> {
        *out = LimitEvaluation::default();
        if self.limits.is_none() {
            return Ok(());
        }
        let nu = self.num_controls();
        assert_eq!(u.len(), nu, "control vector length");
        let ns = self.samples.len();
        self.update_predictor(u);
        self.limit_motion.resize(ns, Ok(MotionViolation::default()));
        self.limit_rows.resize(ns * nu, 0.0);
        let mut motion = std::mem::take(&mut self.limit_motion);
        let mut rows = std::mem::take(&mut self.limit_rows);
        let this = &*self;
        let limits = this.limits.as_ref().expect("checked above");
        let (pr, integ, x0) = (&this.predictor, &this.integ, (&this.q0, &this.qdot0));
        let h = integ.h;
        motion
            .par_chunks_mut(GROUP)
            .zip(rows.par_chunks_mut(GROUP * nu))
            .enumerate()
            .for_each(|(g, (mo, rows))| {
                let mut ws = this.take_ws();
                for (l, (mo, row)) in mo.iter_mut().zip(rows.chunks_mut(nu)).enumerate() {
                    let j = g * GROUP + l;
                    if this.cancel.fired() {
                        *mo = Err(SimError::Abandoned);
                        continue;
                    }
                    let xi = &this.samples.params[j];
                    let mut st = SweepStats::default();
                    if let Err(e) = Self::simulate_sample(integ, pr, x0, u, xi, &mut ws, &mut st) {
                        *mo = Err(e);
                        continue;
                    }
                    let grad = gradient.then_some(ws.nodes.as_flattened_mut());
                    // the explicit control terms (path constraints) go into the row first
                    let grad_u = gradient.then_some(&mut *row);
                    let q = ws.traj.q.as_flattened();
                    let m = limits.violation(q, u, xi, h, grad, grad_u);
                    *mo = match gradient && m.v > 0.0 {
                        true => {
                            Adjoint::backward_nodes(integ, &ws.traj, &ws.nodes, 1.0, row).map(|_| m)
                        }
                        false => Ok(m),
                    };
                }
                this.pool.lock().unwrap_or_else(|e| e.into_inner()).push(ws);
            });
        let mut result = Ok(());
        let (mut expected, mut worst) = (0.0, f64::NEG_INFINITY);
        for (j, m) in motion.iter().enumerate() {
            match m {
                Err(e) => {
                    result = Err(SampleError {
                        sample: j,
                        params: self.named_params(j),
                        error: e.clone(),
                        rank: None,
                    });
                    break;
                }
                Ok(m) => {
                    expected += self.samples.weights[j].max(0.0) * m.v;
                    if m.v > worst {
                        (worst, out.worst_sample, out.worst_motion) = (m.v, j, *m);
                    }
                }
            }
        }
        if result.is_ok() {
            (out.expected, out.worst) = (expected, worst);
            out.value = expected;
            if gradient {
                out.grad = vec![0.0; nu];
                out.gauss_newton = DMatrix::zeros(nu, nu);
                for (j, (m, row)) in motion.iter().zip(rows.chunks(nu)).enumerate() {
                    let v = m.as_ref().map_or(0.0, |m| m.v);
                    if v > 0.0 {
                        let c = self.samples.weights[j].max(0.0);
                        for (g, r) in out.grad.iter_mut().zip(row) {
                            *g += c * r;
                        }
                        let r = nalgebra::DVectorView::from_slice(row, nu);
                        out.gauss_newton.ger(c / (2.0 * v), &r, &r, 1.0);
                    }
                }
            }
        }
        self.limit_motion = motion;
        self.limit_rows = rows;
        result
    }

    /// The parameters of sample `j` with their names (for messages).
    fn named_params(&self, j: usize) -> Vec<(String, f64)> {
        self.param_names
            .iter()
            .cloned()
            .zip(self.samples.params[j].iter().copied())
            .collect()
    }

    /// Simulate the centre and the probes of the predictor at `u` (if the centre fails, the
    /// samples go without the model).
    fn update_predictor(&mut self, u: &[f64]) -> SweepStats {
        let pr = &mut self.predictor;
        let integ = &self.integ;
        let mut stats = SweepStats::default();
        pr.valid = integ
            .simulate(&self.q0, &self.qdot0, u, &pr.centre, &mut pr.nominal)
            .is_ok();
        stats.add(&pr.nominal.stats, self.intervals);
        if !pr.valid {
            return stats;
        }
        let (q0, qdot0, u) = (&self.q0, &self.qdot0, u);
        let nd = pr.dirs.len();
        // the pure terms from Qₐ±
        for a in 0..nd {
            let (i, delta) = pr.dirs[a];
            pr.params.copy_from_slice(&pr.centre);
            pr.params[i] += delta;
            let guess = Guess::Follow(&pr.nominal.q);
            let plus = integ.simulate_with(q0, qdot0, u, &pr.params, &mut pr.plus[a], guess);
            stats.add(&pr.plus[a].stats, self.intervals);
            pr.params[i] = pr.centre[i] - delta;
            let minus = integ.simulate_with(q0, qdot0, u, &pr.params, &mut pr.probe, guess);
            stats.add(&pr.probe.stats, self.intervals);
            let (plus, minus) = (plus.is_ok(), minus.is_ok());
            pr.plus_ok[a] = plus;
            let (qc, qp, qm) = (&pr.nominal.q, &pr.plus[a].q, &pr.probe.q);
            let [lin, sq] = two_terms(&mut pr.terms, a, nd + a);
            for k in 0..qc.len() {
                for l in 0..N {
                    (lin[k][l], sq[k][l]) = match (plus, minus) {
                        (true, true) => (
                            (qp[k][l] - qm[k][l]) / (2.0 * delta),
                            0.5 * (qp[k][l] - 2.0 * qc[k][l] + qm[k][l]) / (delta * delta),
                        ),
                        (true, false) => ((qp[k][l] - qc[k][l]) / delta, 0.0),
                        (false, true) => ((qc[k][l] - qm[k][l]) / delta, 0.0),
                        (false, false) => (0.0, 0.0),
                    };
                }
            }
        }
        // the mixed terms from Qₐ_b
        for t in 2 * nd..pr.terms.len() {
            let (a, b) = (pr.terms[t].a, pr.terms[t].b.expect("a mixed term"));
            let ((ia, da), (ib, db)) = (pr.dirs[a], pr.dirs[b]);
            pr.params.copy_from_slice(&pr.centre);
            pr.params[ia] += da;
            pr.params[ib] += db;
            let guess = Guess::Follow(&pr.nominal.q);
            let ok = integ
                .simulate_with(q0, qdot0, u, &pr.params, &mut pr.probe, guess)
                .is_ok()
                && pr.plus_ok[a]
                && pr.plus_ok[b];
            stats.add(&pr.probe.stats, self.intervals);
            let (qc, qa, qb, qab) = (&pr.nominal.q, &pr.plus[a].q, &pr.plus[b].q, &pr.probe.q);
            for (k, c) in pr.terms[t].coef.iter_mut().enumerate() {
                for l in 0..N {
                    c[l] = if ok {
                        (qab[k][l] - qa[k][l] - qb[k][l] + qc[k][l]) / (da * db)
                    } else {
                        0.0
                    };
                }
            }
        }
        let paths = std::iter::once(&pr.nominal.q).chain(pr.terms.iter().map(|t| &t.coef));
        for (inc, path) in pr.incs.iter_mut().zip(paths) {
            for (k, g) in inc.iter_mut().enumerate() {
                *g = path_increment(path, k);
            }
        }
        stats
    }

    fn take_ws(&self) -> SampleWs<N> {
        let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
        pool.pop().unwrap_or_else(|| SampleWs {
            traj: Trajectory::new(self.intervals, self.integ.m),
            tj: TerminalJacobian::new(self.task.dim()),
            path: vec![[0.0; N]; self.intervals + 1],
            stage: vec![[0.0; N]; self.intervals + 1],
            row: vec![0.0; self.intervals * self.integ.m],
            params: vec![0.0; self.predictor.centre.len()],
            mono: vec![0.0; self.predictor.terms.len()],
            lane_mono: vec![[0.0; LANES]; self.predictor.terms.len()],
            lane_rows: vec![0.0; self.task.dim().max(1) * LANES * self.intervals * self.integ.m],
            lane_store: Vec::with_capacity(self.intervals),
            nodes: vec![[0.0; N]; self.intervals + 1],
            sens: Vec::new(),
        })
    }

    /// Simulate sample `j` into `ws.traj` from the predictor, with the continuation fallback
    /// (`Ok(true)` if the fallback was needed).
    fn simulate_sample(
        integ: &VariationalIntegrator<'_, S, N>,
        pr: &Predictor<N>,
        (q0, qdot0): (&[f64; N], &[f64; N]),
        u: &[f64],
        xi: &[f64],
        ws: &mut SampleWs<N>,
        stats: &mut SweepStats,
    ) -> Result<bool, SimError> {
        let steps = ws.traj.intervals();
        if !pr.valid {
            let r = integ.simulate(q0, qdot0, u, xi, &mut ws.traj);
            stats.add(&ws.traj.stats, steps);
            return r.map(|_| false);
        }
        fill_path(pr, xi, ws);
        let first = integ.simulate_with(q0, qdot0, u, xi, &mut ws.traj, Guess::Follow(&ws.path));
        stats.add(&ws.traj.stats, steps);
        let Err(first_error) = first else {
            return Ok(false);
        };
        // continuation in the parameters from the centre
        ws.stage.copy_from_slice(&pr.nominal.q);
        for stage in 1..=4 {
            let t = stage as f64 / 4.0;
            for (p, (&c, &x)) in ws.params.iter_mut().zip(pr.centre.iter().zip(xi)) {
                *p = c + t * (x - c);
            }
            let r = integ.simulate_with(
                q0,
                qdot0,
                u,
                &ws.params,
                &mut ws.traj,
                Guess::Follow(&ws.stage),
            );
            stats.add(&ws.traj.stats, steps);
            if r.is_err() {
                return Err(first_error);
            }
            ws.stage.copy_from_slice(&ws.traj.q);
        }
        stats.continued += 1;
        Ok(true)
    }

    /// Sweep the groups `range` at `u` (after the predictor runs): every group's sums, reduced
    /// to the tree nodes of the range into `part` (see [`crate::sampling::tree`]), and the `Yⱼ` of
    /// the range for a non-mean measure.
    fn sweep_impl(
        &mut self,
        u: &[f64],
        level: Level,
        weights: Option<&[f64]>,
        range: Range<usize>,
        part: &mut Part,
    ) {
        let started = Instant::now();
        let nu = self.num_controls();
        assert_eq!(u.len(), nu, "control vector length");
        let ns = self.samples.len();
        let dim = self.task.dim();
        let per_sample = self.measure != Measure::Mean && weights.is_none();
        let level = if per_sample {
            level.min(Level::Gradient)
        } else {
            level
        };
        let cancel = self.cancel.clone();
        self.predictor_stats = if cancel.fired() {
            // every group below is abandoned: no predictor runs
            self.predictor.valid = false;
            SweepStats::default()
        } else {
            self.update_predictor(u)
        };
        let gn = level == Level::GaussNewton;
        let ng = self.groups.len();
        let range = range.start.min(ng)..range.end.min(ng);
        let (s0, s1) = (range.start * GROUP, (range.end * GROUP).min(ns));
        let local = s1 - s0;
        if gn && self.rows.ncols() != local * dim {
            self.rows = DMatrix::zeros(nu, local * dim);
            if self.any_negative {
                self.signed_rows = DMatrix::zeros(nu, local * dim);
            }
        }
        let want_grads = per_sample && level >= Level::Gradient;
        if want_grads && self.grads.len() != local * nu {
            self.grads = vec![0.0; local * nu];
        }
        let nr = range.len();
        let g0 = range.start;
        let SampledObjectives {
            integ,
            task,
            q0,
            qdot0,
            samples,
            predictor,
            pool,
            groups,
            rows,
            signed_rows,
            any_negative,
            all_y,
            grads,
            intervals,
            ..
        } = self;
        let (integ, task, samples, pr) = (&*integ, &*task, &**samples, &*predictor);
        // shared by the running groups
        let pool: &Mutex<_> = pool;
        let x0 = (&*q0, &*qdot0);
        let any_negative = *any_negative;
        let rows_g = split_groups(rows.as_mut_slice(), GROUP * dim * nu, gn, nr);
        let signed_g = split_groups(
            signed_rows.as_mut_slice(),
            GROUP * dim * nu,
            gn && any_negative,
            nr,
        );
        let ys_g = split_groups(&mut all_y[s0..s1], GROUP, true, nr);
        let grads_g = split_groups(grads.as_mut_slice(), GROUP * nu, want_grads, nr);
        let intervals = *intervals;
        let new_ws = || SampleWs {
            traj: Trajectory::new(intervals, integ.m),
            tj: TerminalJacobian::new(dim),
            path: vec![[0.0; N]; intervals + 1],
            stage: vec![[0.0; N]; intervals + 1],
            row: vec![0.0; nu],
            params: vec![0.0; pr.centre.len()],
            mono: vec![0.0; pr.terms.len()],
            lane_mono: vec![[0.0; LANES]; pr.terms.len()],
            lane_rows: vec![0.0; dim.max(1) * LANES * nu],
            lane_store: Vec::with_capacity(intervals),
            nodes: vec![[0.0; N]; intervals + 1],
            sens: Vec::new(),
        };
        let lanes_on = integ.sys.lanes().is_some() && pr.valid && dim <= MAX_SEEDS;
        let cancel = &cancel;
        let sweep = LaneSweep {
            integ,
            task,
            pr,
            samples,
            x0,
            u,
            weights,
            level,
            per_sample,
            any_negative,
        };
        groups[range.clone()]
            .par_iter_mut()
            .zip(rows_g)
            .zip(signed_g)
            .zip(ys_g)
            .zip(grads_g)
            .enumerate()
            .for_each(|(i, ((((go, rows_g), signed_g), ys_g), grads_g))| {
                let gi = g0 + i;
                if cancel.fired() {
                    // abandoned between two groups: the first sample of the group stands for
                    // them all (nothing else of the group is touched)
                    go.error = Some((gi * GROUP, SimError::Abandoned));
                    return;
                }
                let mut lws: [SampleWs<N>; LANES] = {
                    let mut p = pool.lock().unwrap_or_else(|e| e.into_inner());
                    std::array::from_fn(|_| p.pop().unwrap_or_else(new_ws))
                };
                go.miss = 0.0;
                go.error = None;
                go.stats = SweepStats::default();
                if level >= Level::Gradient {
                    go.grad.fill(0.0);
                }
                let start = gi * GROUP;
                let end = (start + GROUP).min(ns);
                let first = if lanes_on {
                    let out = GroupSlices {
                        rows: &mut *rows_g,
                        signed: &mut *signed_g,
                        ys: &mut *ys_g,
                        grads: &mut *grads_g,
                    };
                    sweep.run(start, end, &mut lws, go, out)
                } else {
                    start
                };
                let ws = &mut lws[0];
                for j in first..end {
                    let local = j - start;
                    let xi = &samples.params[j];
                    let w = weights.map_or(samples.weights[j], |ws| ws[j]);
                    if let Err(e) = Self::simulate_sample(integ, pr, x0, u, xi, ws, &mut go.stats) {
                        go.error = Some((j, e));
                        break;
                    }
                    let (qf, pf) = (ws.traj.q_final(), ws.traj.p_final());
                    ws.tj.compute(integ.sys, task, &qf, &pf, xi);
                    let tj = &ws.tj;
                    if !tj.is_finite() {
                        go.error = Some((j, SimError::NonFinite { step: intervals }));
                        break;
                    }
                    let y: f64 = tj.r.iter().map(|r| r * r).sum();
                    go.miss += w * y;
                    let seed = || {
                        let mut dq = [0.0; N];
                        let mut dp = [0.0; N];
                        for i in 0..dim {
                            for l in 0..N {
                                dq[l] += 2.0 * tj.r[i] * tj.dq[i][l];
                                dp[l] += 2.0 * tj.r[i] * tj.dp[i][l];
                            }
                        }
                        (dq, dp)
                    };
                    let result = if per_sample {
                        ys_g[local] = y;
                        if level >= Level::Gradient {
                            let (dq, dp) = seed();
                            let row = &mut grads_g[local * nu..(local + 1) * nu];
                            row.fill(0.0);
                            Adjoint::backward(integ, &ws.traj, &dq, &dp, 1.0, row)
                        } else {
                            Ok(())
                        }
                    } else {
                        match level {
                            Level::Value => Ok(()),
                            Level::Gradient => {
                                let (dq, dp) = seed();
                                Adjoint::backward(integ, &ws.traj, &dq, &dp, w, &mut go.grad)
                            }
                            Level::GaussNewton => {
                                let scale = (2.0 * w.abs()).sqrt();
                                let mut r = Ok(());
                                for i in 0..dim {
                                    ws.row.fill(0.0);
                                    r = Adjoint::backward(
                                        integ,
                                        &ws.traj,
                                        &tj.dq[i],
                                        &tj.dp[i],
                                        1.0,
                                        &mut ws.row,
                                    );
                                    if r.is_err() {
                                        break;
                                    }
                                    let two_wr = 2.0 * w * tj.r[i];
                                    for (g, rv) in go.grad.iter_mut().zip(&ws.row) {
                                        *g += two_wr * rv;
                                    }
                                    let c = (local * dim + i) * nu;
                                    for (dst, rv) in rows_g[c..c + nu].iter_mut().zip(&ws.row) {
                                        *dst = scale * rv;
                                    }
                                    if any_negative {
                                        let sg = w.signum() * scale;
                                        for (dst, rv) in signed_g[c..c + nu].iter_mut().zip(&ws.row)
                                        {
                                            *dst = sg * rv;
                                        }
                                    }
                                }
                                r
                            }
                        }
                    };
                    if let Err(e) = result {
                        go.error = Some((j, e));
                        break;
                    }
                }
                pool.lock().unwrap_or_else(|e| e.into_inner()).extend(lws);
                if gn && go.error.is_none() {
                    group_gauss_newton(
                        if any_negative { &*signed_g } else { &*rows_g },
                        rows_g,
                        nu,
                        &mut go.gn,
                    );
                }
            });
        let groups = &self.groups[range.clone()];
        part.groups = range.clone();
        part.level = Some(level);
        part.stats = SweepStats::default();
        for go in groups {
            part.stats.merge(&go.stats);
        }
        part.error = groups.iter().find_map(|g| g.error.clone());
        part.y.clear();
        if per_sample {
            part.y.extend_from_slice(&self.all_y[s0..s1]);
        }
        part.nodes = tree::cover(range.clone(), ng);
        part.sums.clear();
        part.width = 0;
        if !per_sample && part.error.is_none() {
            let grad = if level >= Level::Gradient { nu } else { 0 };
            let width = 1 + grad + if gn { nu * nu } else { 0 };
            self.leaves.resize(nr * width, 0.0);
            for (leaf, go) in self.leaves.chunks_mut(width).zip(groups) {
                leaf[0] = go.miss;
                leaf[1..1 + grad].copy_from_slice(&go.grad[..grad]);
                if gn {
                    leaf[1 + grad..].copy_from_slice(go.gn.as_slice());
                }
            }
            tree::reduce_in_place(&mut self.leaves, width, range.clone(), ng);
            tree::node_sums(&self.leaves, width, range.clone(), ng, &mut part.sums);
            part.width = width;
        }
        self.swept = (range, level);
        part.compute_s = started.elapsed().as_secs_f64();
    }

    /// The gradient pass of a non-mean measure over the groups of the last sweep:
    /// `Σ_{j∈g} cⱼ ∇Yⱼ` per group with `coef` the `cⱼ = ∂M/∂Yⱼ` of the range's samples,
    /// reduced to the range's tree nodes into `part`.
    fn gradient_sweep_impl(&mut self, coef: &[f64], part: &mut Part) {
        let started = Instant::now();
        let (range, level) = self.swept.clone();
        let nu = self.num_controls();
        let ns = self.samples.len();
        let ng = self.groups.len();
        let (s0, s1) = (range.start * GROUP, (range.end * GROUP).min(ns));
        assert_eq!(coef.len(), s1 - s0, "coefficients of the swept samples");
        assert!(
            level >= Level::Gradient && self.grads.len() == (s1 - s0) * nu,
            "the gradient pass follows a gradient sweep"
        );
        self.leaves.resize(range.len() * nu, 0.0);
        let grads = &self.grads;
        self.leaves
            .par_chunks_mut(nu)
            .zip(grads.par_chunks(GROUP * nu))
            .zip(coef.par_chunks(GROUP))
            .for_each(|((leaf, rows), cs)| {
                leaf.fill(0.0);
                for (row, &c) in rows.chunks(nu).zip(cs) {
                    for (g, v) in leaf.iter_mut().zip(row) {
                        *g += c * v;
                    }
                }
            });
        tree::reduce_in_place(&mut self.leaves, nu, range.clone(), ng);
        part.groups = range.clone();
        part.level = Some(level);
        part.nodes = tree::cover(range.clone(), ng);
        part.sums.clear();
        tree::node_sums(&self.leaves, nu, range, ng, &mut part.sums);
        part.width = nu;
        part.y.clear();
        part.stats = SweepStats::default();
        part.error = None;
        part.compute_s = started.elapsed().as_secs_f64();
    }

    fn evaluate_impl(
        &mut self,
        u: &[f64],
        level: Level,
        weights: Option<&[f64]>,
        out: &mut Evaluation,
    ) -> Result<(), SampleError> {
        let ng = self.groups.len();
        let mut part = std::mem::take(&mut self.part);
        self.sweep_impl(u, level, weights, 0..ng, &mut part);
        let mut stats = self.predictor_stats;
        stats.merge(&part.stats);
        self.stats = stats;
        let result = self.finish_local(u, &mut part, out);
        self.part = part;
        result
    }

    /// [`Self::evaluate_impl`] after the sweep over every group.
    fn finish_local(
        &mut self,
        u: &[f64],
        part: &mut Part,
        out: &mut Evaluation,
    ) -> Result<(), SampleError> {
        let level = part.level.expect("swept");
        tree::effort(self.integ.h, u, out);
        out.level = level;
        if let Some((sample, error)) = part.error.clone() {
            return Err(SampleError {
                sample,
                params: self.named_params(sample),
                error,
                rank: None,
            });
        }
        let ng = self.groups.len();
        if part.width == 0 {
            // a non-mean measure: M(Y₁ … Y_n), then Σⱼ cⱼ∇Yⱼ by the tree
            let coef = (level >= Level::Gradient).then_some(self.coef.as_mut_slice());
            out.miss = self
                .measure
                .evaluate(&self.all_y, &self.samples.weights, coef);
            if level >= Level::Gradient {
                let coef = std::mem::take(&mut self.coef);
                self.gradient_sweep_impl(&coef, part);
                self.coef = coef;
                tree::combine(ng, part.width, &part.node_slices(), &mut out.grad_miss)
                    .expect("one process covers every group");
            }
            return Ok(());
        }
        tree::finish_sums(ng, &[&*part], out).expect("one process covers every group");
        Ok(())
    }

    fn reports(&mut self, u: &[f64], range: Range<usize>) -> Vec<SampleReport> {
        assert_eq!(u.len(), self.num_controls(), "control vector length");
        self.update_predictor(u);
        let this = &*self;
        let x0 = (&this.q0, &this.qdot0);
        let range = range.start.min(this.samples.len())..range.end.min(this.samples.len());
        let out: Vec<SampleReport> = range
            .into_par_iter()
            .map_init(
                || this.take_ws(),
                |ws, j| {
                    let xi = &this.samples.params[j];
                    let mut st = SweepStats::default();
                    let r =
                        Self::simulate_sample(&this.integ, &this.predictor, x0, u, xi, ws, &mut st);
                    let (q, p) = (ws.traj.q_final(), ws.traj.p_final());
                    SampleReport {
                        sample: j,
                        params: this.named_params(j),
                        result: r.map(|_| ()),
                        continued: st.continued > 0,
                        stats: st,
                        q_final: q.to_vec(),
                        qdot_final: this.integ.velocity(&q, &p, xi).to_vec(),
                    }
                },
            )
            .collect();
        out
    }
}

/// The predictor `Pⱼ` of the sample with parameters `xi` into `ws.path`.
fn fill_path<const N: usize>(pr: &Predictor<N>, xi: &[f64], ws: &mut SampleWs<N>) {
    monomials(pr, xi, &mut ws.mono);
    // flat, so that the sums vectorize (the same operations in the same order per entry)
    let path = ws.path.as_flattened_mut();
    path.copy_from_slice(pr.nominal.q.as_flattened());
    for (t, &m) in pr.terms.iter().zip(&ws.mono) {
        for (p, c) in path.iter_mut().zip(t.coef.as_flattened()) {
            *p += c * m;
        }
    }
}

/// The model's monomials `m_t = xₐ x_b` (or `xₐ`) of the sample with parameters `xi`.
fn monomials<const N: usize>(pr: &Predictor<N>, xi: &[f64], mono: &mut [f64]) {
    for (m, t) in mono.iter_mut().zip(&pr.terms) {
        let x = |d: usize| {
            let i = pr.dirs[d].0;
            xi[i] - pr.centre[i]
        };
        *m = x(t.a) * t.b.map_or(1.0, x);
    }
}

/// What a group's lane sweep reads (shared by the running groups).
struct LaneSweep<'s, 'a, S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> {
    integ: &'s VariationalIntegrator<'a, S, N>,
    task: &'s Tk,
    pr: &'s Predictor<N>,
    samples: &'s Samples,
    x0: (&'s [f64; N], &'s [f64; N]),
    u: &'s [f64],
    weights: Option<&'s [f64]>,
    level: Level,
    per_sample: bool,
    any_negative: bool,
}

/// A group's outputs (its pieces of the shared arrays).
struct GroupSlices<'g> {
    rows: &'g mut [f64],
    signed: &'g mut [f64],
    ys: &'g mut [f64],
    grads: &'g mut [f64],
}

impl<S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> LaneSweep<'_, '_, S, Tk, N> {
    /// Samples `start..end` of a group in chunks of [`LANES`] (module docs); returns the first
    /// sample it did not take (`end` if it took all), where the scalar loop goes on.
    fn run(
        &self,
        start: usize,
        end: usize,
        lws: &mut [SampleWs<N>; LANES],
        go: &mut GroupOut,
        out: GroupSlices<'_>,
    ) -> usize {
        let (integ, task, samples) = (self.integ, self.task, self.samples);
        let dim = task.dim();
        let nu = self.u.len();
        let steps = lws[0].traj.intervals();
        let seeds_n = match self.level {
            Level::Value => 0,
            Level::Gradient => 1,
            Level::GaussNewton if self.per_sample => 1,
            Level::GaussNewton => dim,
        };
        let mut c0 = start;
        while c0 < end {
            let cnt = (end - c0).min(LANES);
            // lanes beyond the group's end repeat its last sample (and are not used)
            let idx = |l: usize| c0 + l.min(cnt - 1);
            for (l, ws) in lws.iter_mut().enumerate() {
                monomials(self.pr, &samples.params[idx(l)], &mut ws.mono);
            }
            let params: [&[f64]; LANES] =
                std::array::from_fn(|l| samples.params[idx(l)].as_slice());
            let [w0, w1, w2, w3] = &mut *lws;
            // the monomials by term, lane-wise
            for (t, m) in w0.lane_mono.iter_mut().enumerate() {
                *m = [w0.mono[t], w1.mono[t], w2.mono[t], w3.mono[t]];
            }
            let m4 = &w0.lane_mono;
            let (nominal, terms) = self.pr.incs.split_first().expect("the centre's increments");
            let guide = |k: usize| -> [L4; N] {
                let mut g = nominal[k].map(lanes::splat);
                for (inc, &m) in terms.iter().zip(m4) {
                    let c = &inc[k];
                    for i in 0..N {
                        g[i] = lanes::add(g[i], lanes::scale(c[i], m));
                    }
                }
                g
            };
            let outcome = simulate_lanes(
                integ,
                self.x0,
                self.u,
                params,
                guide,
                [&mut w0.traj, &mut w1.traj, &mut w2.traj, &mut w3.traj],
                &mut w0.lane_store,
            );
            if outcome[..cnt].iter().any(|o| *o != LaneOutcome::Done) {
                return c0;
            }
            let mut ys = [0.0; LANES];
            for l in 0..cnt {
                let ws = &mut lws[l];
                let (qf, pf) = (ws.traj.q_final(), ws.traj.p_final());
                ws.tj.compute(integ.sys, task, &qf, &pf, params[l]);
                let tj = &ws.tj;
                if !tj.is_finite() {
                    return c0;
                }
                ys[l] = tj.r.iter().map(|r| r * r).sum();
            }
            let mut buf = std::mem::take(&mut lws[0].lane_rows);
            if seeds_n > 0 {
                let mut seeds = [([[0.0; N]; LANES], [[0.0; N]; LANES]); MAX_SEEDS];
                for l in 0..cnt {
                    let tj = &lws[l].tj;
                    if seeds_n == 1 {
                        for i in 0..dim {
                            for k in 0..N {
                                seeds[0].0[l][k] += 2.0 * tj.r[i] * tj.dq[i][k];
                                seeds[0].1[l][k] += 2.0 * tj.r[i] * tj.dp[i][k];
                            }
                        }
                    } else {
                        for i in 0..dim {
                            seeds[i].0[l] = tj.dq[i];
                            seeds[i].1[l] = tj.dp[i];
                        }
                    }
                }
                let trajs = std::array::from_fn(|l| &lws[l].traj);
                let active = std::array::from_fn(|l| l < cnt);
                let store = &lws[0].lane_store;
                if backward_lanes(integ, trajs, store, active, &seeds[..seeds_n], &mut buf).is_err()
                {
                    lws[0].lane_rows = buf;
                    return c0;
                }
            }
            // every sample's contributions, in sample order
            for l in 0..cnt {
                let j = c0 + l;
                let local = j - start;
                let w = self.weights.map_or(samples.weights[j], |ws| ws[j]);
                let tj = &lws[l].tj;
                let row = |s: usize| &buf[(s * LANES + l) * nu..(s * LANES + l + 1) * nu];
                go.stats.add(&lws[l].traj.stats, steps);
                go.miss += w * ys[l];
                if self.per_sample {
                    out.ys[local] = ys[l];
                    if self.level >= Level::Gradient {
                        out.grads[local * nu..(local + 1) * nu].copy_from_slice(row(0));
                    }
                    continue;
                }
                match self.level {
                    Level::Value => {}
                    Level::Gradient => {
                        for (g, v) in go.grad.iter_mut().zip(row(0)) {
                            *g += w * v;
                        }
                    }
                    Level::GaussNewton => {
                        let scale = (2.0 * w.abs()).sqrt();
                        for i in 0..dim {
                            let two_wr = 2.0 * w * tj.r[i];
                            for (g, rv) in go.grad.iter_mut().zip(row(i)) {
                                *g += two_wr * rv;
                            }
                            let c = (local * dim + i) * nu;
                            for (dst, rv) in out.rows[c..c + nu].iter_mut().zip(row(i)) {
                                *dst = scale * rv;
                            }
                            if self.any_negative {
                                let sg = w.signum() * scale;
                                for (dst, rv) in out.signed[c..c + nu].iter_mut().zip(row(i)) {
                                    *dst = sg * rv;
                                }
                            }
                        }
                    }
                }
            }
            lws[0].lane_rows = buf;
            c0 += cnt;
        }
        end
    }
}

/// Two distinct terms' coefficients, mutably (`i < j`).
fn two_terms<const N: usize>(terms: &mut [Term<N>], i: usize, j: usize) -> [&mut Vec<[f64; N]>; 2] {
    let (lo, hi) = terms.split_at_mut(j);
    [&mut lo[i].coef, &mut hi[0].coef]
}

/// `sl` cut into the disjoint per-group pieces of `width` entries (or `ng` empty pieces).
fn split_groups(sl: &mut [f64], width: usize, on: bool, ng: usize) -> Vec<&mut [f64]> {
    if on {
        sl.chunks_mut(width).collect()
    } else {
        (0..ng).map(|_| -> &mut [f64] { &mut [] }).collect()
    }
}

/// A group's Gauss–Newton block `G = L Rᵀ` from its stacked rows (`nu × cols` column-major
/// slices; `L = R`, or `L` the row-signed `R`).
fn group_gauss_newton(left: &[f64], right: &[f64], nu: usize, g: &mut DMatrix<f64>) {
    let cols = right.len() / nu;
    if g.nrows() != nu {
        *g = DMatrix::zeros(nu, nu);
    }
    let l = DMatrixView::from_slice(left, nu, cols);
    let r = DMatrixView::from_slice(right, nu, cols);
    g.gemm(1.0, &l, &r.transpose(), 0.0);
}

impl<S: LagrangianSystem<N>, Tk: Task<N> + Send, const N: usize> UncertainObjectives
    for SampledObjectives<'_, S, Tk, N>
{
    fn num_controls(&self) -> usize {
        self.intervals * self.integ.m
    }

    fn num_samples(&self) -> usize {
        self.samples.len()
    }

    fn step(&self) -> f64 {
        self.integ.h
    }

    fn measure(&self) -> Measure {
        self.measure
    }

    fn set_measure(&mut self, measure: Measure) {
        self.measure = measure;
        if measure != Measure::Mean {
            self.coef.resize(self.samples.len(), 0.0);
        }
    }

    fn evaluate(
        &mut self,
        u: &[f64],
        level: Level,
        out: &mut Evaluation,
    ) -> Result<(), SampleError> {
        self.evaluate_impl(u, level, None, out)
    }

    fn evaluate_weighted(
        &mut self,
        u: &[f64],
        level: Level,
        weights: &[f64],
        out: &mut Evaluation,
    ) -> Result<(), SampleError> {
        assert_eq!(weights.len(), self.samples.len());
        assert!(
            weights.iter().all(|w| *w >= 0.0),
            "weighted evaluation needs cⱼ ≥ 0"
        );
        self.evaluate_impl(u, level, Some(weights), out)
    }

    fn coefficients(&self) -> &[f64] {
        &self.coef
    }

    fn last_stats(&self) -> SweepStats {
        self.stats
    }

    fn check_samples(&mut self, u: &[f64]) -> Vec<SampleReport> {
        self.reports(u, 0..self.samples.len())
    }

    fn set_cancel(&mut self, cancel: Cancel) {
        self.cancel = cancel;
    }

    fn state_limits(&self) -> Option<&StateLimits> {
        self.limits.as_ref()
    }

    fn evaluate_limits(
        &mut self,
        u: &[f64],
        gradient: bool,
        out: &mut LimitEvaluation,
    ) -> Result<(), SampleError> {
        self.limits_impl(u, gradient, out)
    }

    fn evaluate_limit_rows(
        &mut self,
        u: &[f64],
        gradients: RowGradients,
        out: &mut LimitRows,
    ) -> Result<(), SampleError> {
        self.limit_rows_impl(u, gradients, out)
    }
}

impl<S: LagrangianSystem<N>, Tk: Task<N> + Send, const N: usize> SplitObjectives
    for SampledObjectives<'_, S, Tk, N>
{
    fn groups(&self) -> usize {
        self.groups.len()
    }

    fn sweep(
        &mut self,
        u: &[f64],
        level: Level,
        weights: Option<&[f64]>,
        range: Range<usize>,
        part: &mut Part,
    ) {
        self.sweep_impl(u, level, weights, range, part)
    }

    fn gradient_sweep(&mut self, coef: &[f64], part: &mut Part) {
        self.gradient_sweep_impl(coef, part)
    }

    fn predictor_stats(&self) -> SweepStats {
        self.predictor_stats
    }

    fn sample_params(&self, j: usize) -> Vec<(String, f64)> {
        self.named_params(j)
    }

    fn check_range(&mut self, u: &[f64], range: Range<usize>) -> Vec<SampleReport> {
        self.reports(u, range)
    }
}
