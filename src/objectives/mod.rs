//! The contract between the uncertain objectives and the optimizers that use them.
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
//! probability) replace `Ŷ` by `M(Y₁, …, Y_n)`; then every sample's `∇Yⱼ` is kept and
//! `∇M = Σⱼ (∂M/∂Yⱼ) ∇Yⱼ` is formed after the pass. A measure nondecreasing in every miss
//! (CVaR, the failure probability: `cⱼ = ∂M/∂Yⱼ ≥ 0`) gets the Gauss–Newton-like
//! `∇²M ≈ 2 Σⱼ cⱼ RⱼᵀRⱼ` from a second pass weighted by the `cⱼ`
//! ([`UncertainObjectives::evaluate_weighted`], driven by [`cache::EvalCache`]); the variance,
//! whose `cⱼ` take both signs, has none (the solvers use quasi-Newton).
//!
//! Every optimizer of the front methods, the reference-point and the chance-constrained
//! problems works on the object-safe [`UncertainObjectives`] and the small value types here
//! ([`Evaluation`], [`Level`], [`Objective`], [`SampleError`], [`SampleReport`],
//! [`SweepStats`]); the implementations (in-process sample groups, the reduction tree that
//! makes any split give the same bits, the MPI ranks) live in [`crate::sampling`]. The
//! evaluation cache the optimizers share is [`cache::EvalCache`], the measures `M(Y)` are in
//! [`measures`].

pub mod cache;
pub mod limits;
pub mod measures;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::vi::{NewtonStats, SimError};
pub use limits::{LimitEvaluation, LimitMode, LimitViolation, StateLimits};
pub use measures::Measure;

/// Why a run stopped before its end (what a [`Cancel`] reports; saved in `front.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// A stop was requested (SIGINT / SIGTERM).
    Interrupted,
    /// The run's deadline (`--max-time`) passed.
    TimeLimit,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StopReason::Interrupted => "interrupted",
            StopReason::TimeLimit => "time limit of the run reached",
        })
    }
}

/// Weights of the Lagrange term (control effort) and the Mayer term (mean squared miss) in one
/// objective.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Objective {
    /// Weight of the control effort `E(u) = Σₖ h · ½ |uₖ|²` (the Lagrange term, the paper's `J₁`).
    pub effort: f64,
    /// Weight of the measure of the terminal miss (the paper's `Ĵ₂ = E[Y]` for the mean).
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
    /// Values only.
    Value,
    /// Values and gradients (one adjoint per sample).
    Gradient,
    /// Values, gradients and the Gauss–Newton Hessian of the miss.
    GaussNewton,
}

/// The effort and miss terms with derivatives, as computed at one `u`.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// What was computed.
    pub level: Level,
    /// The control effort (same for every sample: it does not depend on the parameters).
    pub effort: f64,
    /// The measure of the miss (`Ŷ = E[Y]` by default, see `SampledObjectives::measure` (`sampling/groups.rs`)).
    pub miss: f64,
    /// `∇ᵤ` of the effort.
    pub grad_effort: Vec<f64>,
    /// `∇ᵤ` of the miss (through the discrete adjoint, weighted over the samples).
    pub grad_miss: Vec<f64>,
    /// Gauss–Newton Hessian of the miss (only at [`Level::GaussNewton`]).
    pub gn_miss: DMatrix<f64>,
}

impl Evaluation {
    /// A zero evaluation for `nu` controls (value level), the workspace the objectives fill.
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
/// (`SampledObjectives` in `sampling/groups.rs` implements it for any system, task and dimension).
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
    /// Newton statistics of the last evaluation.
    fn last_stats(&self) -> SweepStats;
    /// Simulate every sample under `u` and report each one (status, Newton statistics, final
    /// state), in sample order.
    fn check_samples(&mut self, u: &[f64]) -> Vec<SampleReport>;
    /// Abandon evaluations once `cancel` says so: the sweep looks at it before every group of
    /// samples and a group started after it fired reports [`SimError::Abandoned`] (the
    /// evaluation fails with that [`SampleError`]). The default ignores it (an evaluation
    /// always runs to its end). Nothing changes in the numbers of an evaluation it does not
    /// stop.
    fn set_cancel(&mut self, _cancel: Cancel) {}
    /// The position and velocity limits every sample's motion must keep ([`limits`]), if
    /// any. The default: none.
    fn state_limits(&self) -> Option<&StateLimits> {
        None
    }
    /// Simulate every sample at `u` and evaluate its violation of [`Self::state_limits`]:
    /// `E[V]` and the worst sample, with the gradient and curvature of `E[V]` when
    /// `gradient` is set ([`limits`] for the formulas). Without
    /// limits the default leaves a zero evaluation.
    fn evaluate_limits(
        &mut self,
        _u: &[f64],
        _gradient: bool,
        out: &mut LimitEvaluation,
    ) -> Result<(), SampleError> {
        *out = LimitEvaluation::default();
        Ok(())
    }
    /// Simulate every sample at `u` and give the hard rows of [`Self::state_limits`]
    /// ([`limits::LimitRows`]: every sample's limits at every node and interval, scaled), with
    /// the `gradients` asked for. Without limits the default leaves no rows.
    fn evaluate_limit_rows(
        &mut self,
        _u: &[f64],
        _gradients: limits::RowGradients,
        out: &mut limits::LimitRows,
    ) -> Result<(), SampleError> {
        *out = limits::LimitRows::default();
        Ok(())
    }
    /// Final states `(q_K, q̇_K)` of every sample under `u`; the first failed sample is an
    /// error.
    fn final_states(&mut self, u: &[f64]) -> Result<Vec<FinalState>, SampleError> {
        let reports = self.check_samples(u);
        let mut out = Vec::with_capacity(reports.len());
        for r in reports {
            match r.result {
                Ok(()) => out.push((r.q_final, r.qdot_final)),
                Err(error) => {
                    return Err(SampleError {
                        sample: r.sample,
                        params: r.params,
                        error,
                        rank: None,
                    })
                }
            }
        }
        Ok(out)
    }
}

/// When to abandon an evaluation ([`UncertainObjectives::set_cancel`]): a stop flag (set by a
/// signal handler, another thread, a test) and a deadline. The run's
/// `crate::moo::RunControl` hands its own to the objectives, so a deadline or a stop request
/// is seen between two groups of samples instead of only between two solver iterations.
#[derive(Debug, Clone, Default)]
pub struct Cancel {
    /// Abandon when this flag is set.
    pub stop: Option<Arc<AtomicBool>>,
    /// Abandon from this instant on.
    pub deadline: Option<Instant>,
}

impl Cancel {
    /// Whether an evaluation under way must be abandoned now.
    pub fn fired(&self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
            || self.deadline.is_some_and(|d| Instant::now() >= d)
    }

    /// Whether it can ever fire (a flag or a deadline is set).
    pub fn is_armed(&self) -> bool {
        self.stop.is_some() || self.deadline.is_some()
    }
}

/// Final configuration and velocity `(q_K, q̇_K)` of one sample.
pub type FinalState = (Vec<f64>, Vec<f64>);

/// One sample's simulation under given controls ([`UncertainObjectives::check_samples`]).
#[derive(Debug, Clone)]
pub struct SampleReport {
    /// Index of the sample in the sample rule's order.
    pub sample: usize,
    /// `(name, value)` of every system parameter of the sample.
    pub params: Vec<(String, f64)>,
    /// Whether the simulation reached the final time.
    pub result: Result<(), SimError>,
    /// Whether the continuation fallback was needed.
    pub continued: bool,
    /// Counts of this sample's simulation.
    pub stats: SweepStats,
    /// Final configuration `q_K` (as far as simulated).
    pub q_final: Vec<f64>,
    /// Final velocity `q̇_K` (as far as simulated).
    pub qdot_final: Vec<f64>,
}

/// Newton statistics of one evaluation, over all samples (see [`NewtonStats`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SweepStats {
    /// Simulations (samples and predictor runs).
    pub simulations: usize,
    /// Integrator steps over all simulations.
    pub steps: usize,
    /// Newton iterations, residuals and rounding floors summed or maxed over the simulations.
    pub newton: NewtonStats,
    /// Samples that needed the continuation fallback.
    pub continued: usize,
}

impl SweepStats {
    /// Add one simulation of `steps` steps with Newton statistics `st`.
    pub(crate) fn add(&mut self, st: &NewtonStats, steps: usize) {
        self.simulations += 1;
        self.steps += steps;
        let n = &mut self.newton;
        n.iterations += st.iterations;
        n.max_iterations = n.max_iterations.max(st.max_iterations);
        n.max_residual = n.max_residual.max(st.max_residual);
        n.max_floor = n.max_floor.max(st.max_floor);
        n.floor_steps += st.floor_steps;
    }

    /// Add another sweep's statistics.
    pub fn merge(&mut self, o: &SweepStats) {
        self.simulations += o.simulations;
        self.steps += o.steps;
        self.continued += o.continued;
        let n = &mut self.newton;
        n.iterations += o.newton.iterations;
        n.max_iterations = n.max_iterations.max(o.newton.max_iterations);
        n.max_residual = n.max_residual.max(o.newton.max_residual);
        n.max_floor = n.max_floor.max(o.newton.max_floor);
        n.floor_steps += o.newton.floor_steps;
    }

    /// Mean Newton iterations per integrator step.
    pub fn mean_iterations(&self) -> f64 {
        self.newton.iterations as f64 / self.steps.max(1) as f64
    }
}

/// A sample whose simulation failed, with its parameter values.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleError {
    /// Index of the sample in the sample rule's order.
    pub sample: usize,
    /// `(name, value)` of every system parameter of the sample.
    pub params: Vec<(String, f64)>,
    /// Why its simulation failed.
    pub error: SimError,
    /// The MPI rank that simulated the sample (distributed runs only).
    pub rank: Option<usize>,
}

impl std::fmt::Display for SampleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let p: Vec<String> = self
            .params
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect();
        let on = self
            .rank
            .map(|r| format!(" on rank {r}"))
            .unwrap_or_default();
        write!(
            f,
            "sample {} ({}){on}: {}",
            self.sample,
            p.join(", "),
            self.error
        )
    }
}

impl std::error::Error for SampleError {}
