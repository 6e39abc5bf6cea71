//! Objectives as expectations over the samples, by single shooting over the controls.
//!
//! For controls `u` (`K × m`) and samples `ξⱼ` with weights `wⱼ` (the discretized density):
//!
//! ```text
//!   effort   E(u)  = Σ_k h · ½ |u_k|²                      (Lagrange term, sample-independent)
//!   miss     Y_j(u) = |r(q_K(ξⱼ), q̇_K(ξⱼ); ξⱼ)|²,  Ŷ(u) = Σⱼ wⱼ Yⱼ(u)   (Mayer term)
//!   Fᵢ(u)   = aᵢ E(u) + bᵢ Ŷ(u)                              i = 1, 2
//! ```
//!
//! with `(a, b) = (1, 0)` for `Ĵ₁` (control effort) and `(0, 1)` for `Ĵ₂` (mean squared
//! terminal miss, the paper's eq. 11). Each sample's trajectory is simulated by the variational
//! integrator; `∇Yⱼ` comes from one exact adjoint sweep seeded with `2 J_rᵀ r`, and the
//! Gauss–Newton Hessian `∇²Ŷ ≈ 2 Σⱼ wⱼ Rⱼᵀ Rⱼ` (`Rⱼ = ∂r/∂u`) from one sweep per residual
//! component. `∇²E = h I` exactly.
//!
//! Other measures of the miss than its mean ([`Measure`]: variance, CVaR, smoothed failure
//! probability) replace `Ŷ` by `M(Y₁, …, Y_n)`; then every sample's `∇Yⱼ` is kept (one adjoint
//! sweep each, stored per chunk) and `∇M = Σⱼ (∂M/∂Yⱼ) ∇Yⱼ` is formed after the pass. They have
//! no Gauss–Newton Hessian (a [`Level::GaussNewton`] request computes the gradient only).
//!
//! Samples are split into fixed contiguous chunks, one workspace each, processed in parallel by
//! rayon and reduced in a fixed order (results do not depend on thread scheduling). All
//! workspaces are allocated at construction: an evaluation allocates nothing.

use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::measures::Measure;
use crate::mechanics::{LagrangianSystem, Task};
use crate::uncertainty::Samples;
use crate::vi::{terminal_jacobian, Adjoint, Guess, SimError, Trajectory, VariationalIntegrator};

/// Weights of the Lagrange term (control effort) and the Mayer term (mean squared miss) in one
/// objective.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Objective {
    pub effort: f64,
    pub miss: f64,
}

/// `Ĵ₁ = E`, `Ĵ₂ = Ŷ`.
pub const PAPER_OBJECTIVES: [Objective; 2] = [
    Objective {
        effort: 1.0,
        miss: 0.0,
    },
    Objective {
        effort: 0.0,
        miss: 1.0,
    },
];

/// How much to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    Value,
    Gradient,
    GaussNewton,
}

/// The effort and miss terms with derivatives, as computed at one `u`.
#[derive(Debug, Clone)]
pub struct Evaluation {
    pub level: Level,
    pub effort: f64,
    /// The measure of the miss (`Ŷ = E[Y]` by default, see [`SampledObjectives::measure`]).
    pub miss: f64,
    pub grad_effort: Vec<f64>,
    pub grad_miss: Vec<f64>,
    /// Gauss–Newton Hessian of the miss (only at [`Level::GaussNewton`]).
    pub gn_miss: DMatrix<f64>,
}

impl Evaluation {
    pub fn new(nu: usize) -> Self {
        Evaluation {
            level: Level::Value,
            effort: 0.0,
            miss: 0.0,
            grad_effort: vec![0.0; nu],
            grad_miss: vec![0.0; nu],
            gn_miss: DMatrix::zeros(nu, nu),
        }
    }

    /// `Fᵢ` for an objective.
    pub fn value(&self, o: &Objective) -> f64 {
        o.effort * self.effort + o.miss * self.miss
    }
}

/// The uncertain objectives as the optimizers above see them: controls in, control effort and
/// the measure of the miss (with derivatives) out. Object safe, so the front methods, the
/// reference-point and chance problems are written once for every system
/// ([`SampledObjectives`] implements it for any system, task and dimension).
pub trait UncertainObjectives: Send {
    /// Number of control variables `K·m`.
    fn num_controls(&self) -> usize;
    /// Number of samples.
    fn num_samples(&self) -> usize;
    /// Time step `h` (s): `∇²E = h I`.
    fn step(&self) -> f64;
    /// The measure of the miss in use.
    fn measure(&self) -> Measure;
    /// Switch the measure of the miss (allocates the per-sample storage once).
    fn set_measure(&mut self, measure: Measure);
    /// Evaluate at `u` up to `level` into `out`.
    fn evaluate(
        &mut self,
        u: &[f64],
        level: Level,
        out: &mut Evaluation,
    ) -> Result<(), SampleError>;
    /// The mean-measure evaluation with the sample weights replaced by `weights ≥ 0`: the value
    /// `Σ cⱼYⱼ`, its gradient and its Gauss–Newton Hessian `2 Σ cⱼ RⱼᵀRⱼ` (for `cⱼ ≥ 0`
    /// positive semidefinite). With `cⱼ = ∂M/∂Yⱼ` from [`Self::coefficients`] this is the
    /// Gauss–Newton-like Hessian of a measure `M` that drops the curvature of `M` in the `Yⱼ`.
    fn evaluate_weighted(
        &mut self,
        u: &[f64],
        level: Level,
        weights: &[f64],
        out: &mut Evaluation,
    ) -> Result<(), SampleError>;
    /// `∂M/∂Yⱼ` of the last evaluation at [`Level::Gradient`] with a measure other than the
    /// mean (empty otherwise).
    fn coefficients(&self) -> &[f64];
}

struct Workspace<const N: usize> {
    range: std::ops::Range<usize>,
    traj: Trajectory<N>,
    /// Nodes of the sample before the previous one, and a buffer (Newton predictors).
    older: Vec<[f64; N]>,
    held: Vec<[f64; N]>,
    miss: f64,
    grad: Vec<f64>,
    row: Vec<f64>,
    /// `√(2|wⱼ|) ∂rᵢ/∂u` as rows (chunk samples × task dim), and the same with the sign of
    /// `wⱼ` (Smolyak rules have negative weights): `G = signed_rowsᵀ rows = 2 Σ wⱼ RⱼᵀRⱼ`.
    rows: DMatrix<f64>,
    signed_rows: DMatrix<f64>,
    any_negative: bool,
    gn: DMatrix<f64>,
    /// Per-sample misses `Yⱼ` and gradients `∇Yⱼ` (rows of `nu`), for measures other than
    /// the mean (empty otherwise).
    ys: Vec<f64>,
    grads: Vec<f64>,
    error: Option<(usize, SimError)>,
}

/// Expectation objectives of one system and task over a sample set.
pub struct SampledObjectives<'a, S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> {
    pub integ: VariationalIntegrator<'a, S, N>,
    pub task: &'a Tk,
    pub q0: [f64; N],
    pub qdot0: [f64; N],
    pub samples: &'a Samples,
    pub intervals: usize,
    /// Measure of the miss (default: the mean).
    measure: Measure,
    workspaces: Vec<Workspace<N>>,
    /// All `Yⱼ` and `∂M/∂Yⱼ` (non-mean measures).
    all_y: Vec<f64>,
    coef: Vec<f64>,
}

/// Final configuration and velocity `(q_K, q̇_K)` of one sample.
pub type FinalState<const N: usize> = ([f64; N], [f64; N]);

/// A sample whose simulation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("sample {sample}: {error}")]
pub struct SampleError {
    pub sample: usize,
    pub error: SimError,
}

impl<'a, S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> SampledObjectives<'a, S, Tk, N> {
    /// Set up workspaces: one chunk per rayon thread of the current pool.
    pub fn new(
        integ: VariationalIntegrator<'a, S, N>,
        task: &'a Tk,
        q0: [f64; N],
        qdot0: [f64; N],
        samples: &'a Samples,
        intervals: usize,
    ) -> Self {
        let threads = rayon::current_num_threads().max(1);
        let ns = samples.len();
        let chunks = threads.min(ns.max(1));
        let nu = intervals * integ.m;
        let dim = task.dim();
        let workspaces = (0..chunks)
            .map(|c| {
                let range = (c * ns / chunks)..((c + 1) * ns / chunks);
                Workspace {
                    traj: Trajectory::new(intervals),
                    older: vec![[0.0; N]; intervals + 1],
                    held: vec![[0.0; N]; intervals + 1],
                    miss: 0.0,
                    grad: vec![0.0; nu],
                    row: vec![0.0; nu],
                    rows: DMatrix::zeros(range.len() * dim, nu),
                    signed_rows: DMatrix::zeros(0, 0),
                    any_negative: false,
                    gn: DMatrix::zeros(nu, nu),
                    ys: Vec::new(),
                    grads: Vec::new(),
                    error: None,
                    range,
                }
            })
            .collect::<Vec<Workspace<N>>>();
        let mut workspaces = workspaces;
        for ws in &mut workspaces {
            if ws.range.clone().any(|j| samples.weights[j] < 0.0) {
                ws.any_negative = true;
                ws.signed_rows = DMatrix::zeros(ws.rows.nrows(), nu);
            }
        }
        SampledObjectives {
            integ,
            task,
            q0,
            qdot0,
            samples,
            intervals,
            measure: Measure::Mean,
            workspaces,
            all_y: Vec::new(),
            coef: Vec::new(),
        }
    }

    /// Use `measure` of the miss in place of its mean (allocates the per-sample storage).
    pub fn with_measure(mut self, measure: Measure) -> Self {
        self.set_measure(measure);
        self
    }

    fn evaluate_impl(
        &mut self,
        u: &[f64],
        level: Level,
        weights: Option<&[f64]>,
        out: &mut Evaluation,
    ) -> Result<(), SampleError> {
        let nu = self.num_controls();
        assert_eq!(u.len(), nu, "control vector length");
        let h = self.integ.h;
        let per_sample = self.measure != Measure::Mean && weights.is_none();
        let level = if per_sample {
            level.min(Level::Gradient)
        } else {
            level
        };
        out.level = level;
        out.effort = 0.5 * h * u.iter().map(|v| v * v).sum::<f64>();
        for (g, v) in out.grad_effort.iter_mut().zip(u) {
            *g = h * v;
        }
        let (integ, task, samples) = (&self.integ, self.task, self.samples);
        let (q0, qdot0) = (self.q0, self.qdot0);
        self.workspaces.par_iter_mut().for_each(|ws| {
            ws.miss = 0.0;
            ws.error = None;
            if level >= Level::Gradient {
                ws.grad.fill(0.0);
            }
            let dim = task.dim();
            for (local, j) in ws.range.clone().enumerate() {
                let params = &samples.params[j];
                let w = weights.map_or(samples.weights[j], |ws| ws[j]);
                // Neighbouring samples have nearby trajectories: start Newton from a secant
                // through the last two (`older` holds the nodes of the one before the last).
                ws.held.copy_from_slice(&ws.traj.q);
                let guess = match local {
                    0 => Guess::Extrapolate,
                    1 => Guess::Previous,
                    _ => Guess::Secant(&ws.older),
                };
                let result = integ.simulate_with(&q0, &qdot0, u, params, &mut ws.traj, guess);
                std::mem::swap(&mut ws.held, &mut ws.older);
                if let Err(e) = result {
                    ws.error = Some((j, e));
                    return;
                }
                let tj = terminal_jacobian(
                    integ.sys,
                    task,
                    &ws.traj.q_final(),
                    &ws.traj.p_final(),
                    params,
                );
                let y: f64 = tj.r[..dim].iter().map(|r| r * r).sum();
                ws.miss += w * y;
                if per_sample {
                    ws.ys[local] = y;
                    if level >= Level::Gradient {
                        let mut dq = [0.0; N];
                        let mut dp = [0.0; N];
                        for i in 0..dim {
                            for l in 0..N {
                                dq[l] += 2.0 * tj.r[i] * tj.dq[i][l];
                                dp[l] += 2.0 * tj.r[i] * tj.dp[i][l];
                            }
                        }
                        let row = &mut ws.grads[local * nu..(local + 1) * nu];
                        row.fill(0.0);
                        if let Err(e) = Adjoint::backward(integ, &ws.traj, &dq, &dp, 1.0, row) {
                            ws.error = Some((j, e));
                            return;
                        }
                    }
                    continue;
                }
                match level {
                    Level::Value => {}
                    Level::Gradient => {
                        let mut dq = [0.0; N];
                        let mut dp = [0.0; N];
                        for i in 0..dim {
                            for l in 0..N {
                                dq[l] += 2.0 * tj.r[i] * tj.dq[i][l];
                                dp[l] += 2.0 * tj.r[i] * tj.dp[i][l];
                            }
                        }
                        if let Err(e) =
                            Adjoint::backward(integ, &ws.traj, &dq, &dp, w, &mut ws.grad)
                        {
                            ws.error = Some((j, e));
                            return;
                        }
                    }
                    Level::GaussNewton => {
                        let scale = (2.0 * w.abs()).sqrt();
                        for i in 0..dim {
                            ws.row.fill(0.0);
                            if let Err(e) = Adjoint::backward(
                                integ,
                                &ws.traj,
                                &tj.dq[i],
                                &tj.dp[i],
                                1.0,
                                &mut ws.row,
                            ) {
                                ws.error = Some((j, e));
                                return;
                            }
                            let two_wr = 2.0 * w * tj.r[i];
                            for (g, rv) in ws.grad.iter_mut().zip(&ws.row) {
                                *g += two_wr * rv;
                            }
                            let ri = local * dim + i;
                            for (c, rv) in ws.row.iter().enumerate() {
                                ws.rows[(ri, c)] = scale * rv;
                                if ws.any_negative {
                                    ws.signed_rows[(ri, c)] = w.signum() * scale * rv;
                                }
                            }
                        }
                    }
                }
            }
            if level == Level::GaussNewton {
                if ws.any_negative {
                    ws.gn.gemm_tr(1.0, &ws.signed_rows, &ws.rows, 0.0);
                } else {
                    ws.gn.gemm_tr(1.0, &ws.rows, &ws.rows, 0.0);
                }
            }
        });
        if let Some((sample, error)) = self
            .workspaces
            .iter()
            .filter_map(|ws| ws.error.clone())
            .min_by_key(|(j, _)| *j)
        {
            return Err(SampleError { sample, error });
        }
        if per_sample {
            for ws in &self.workspaces {
                self.all_y[ws.range.clone()].copy_from_slice(&ws.ys);
            }
            let coef = (level >= Level::Gradient).then_some(self.coef.as_mut_slice());
            out.miss = self.measure.evaluate(&self.all_y, &samples.weights, coef);
            if level >= Level::Gradient {
                out.grad_miss.fill(0.0);
                for ws in &self.workspaces {
                    for (local, j) in ws.range.clone().enumerate() {
                        let c = self.coef[j];
                        for (g, v) in out
                            .grad_miss
                            .iter_mut()
                            .zip(&ws.grads[local * nu..(local + 1) * nu])
                        {
                            *g += c * v;
                        }
                    }
                }
            }
            return Ok(());
        }
        out.miss = self.workspaces.iter().map(|ws| ws.miss).sum();
        if level >= Level::Gradient {
            out.grad_miss.fill(0.0);
            for ws in &self.workspaces {
                for (g, v) in out.grad_miss.iter_mut().zip(&ws.grad) {
                    *g += v;
                }
            }
        }
        if level == Level::GaussNewton {
            out.gn_miss.fill(0.0);
            for ws in &self.workspaces {
                out.gn_miss += &ws.gn;
            }
        }
        Ok(())
    }

    /// Final states `(q_K, q̇_K)` of every sample under `u` (for clouds and figures).
    pub fn final_states(&mut self, u: &[f64]) -> Result<Vec<FinalState<N>>, SampleError> {
        let mut traj = Trajectory::new(self.intervals);
        let mut out = Vec::with_capacity(self.samples.len());
        for (j, params) in self.samples.params.iter().enumerate() {
            self.integ
                .simulate(&self.q0, &self.qdot0, u, params, &mut traj)
                .map_err(|error| SampleError { sample: j, error })?;
            let (q, p) = (traj.q_final(), traj.p_final());
            out.push((q, self.integ.velocity(&q, &p, params)));
        }
        Ok(out)
    }
}

impl<S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> UncertainObjectives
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
            let nu = self.num_controls();
            let ns = self.samples.len();
            for ws in &mut self.workspaces {
                ws.ys.resize(ws.range.len(), 0.0);
                ws.grads.resize(ws.range.len() * nu, 0.0);
            }
            self.all_y.resize(ns, 0.0);
            self.coef.resize(ns, 0.0);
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
}
