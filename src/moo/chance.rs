//! The chance-constrained variant of the deterministic problem:
//!
//! ```text
//!   minimize_u   E(u) = Σ_k h ½|u_k|²                     (mean effort; sample-independent)
//!   subject to   P̃(u) = Σⱼ wⱼ S((Yⱼ(u) − τ²)/(2τε)) ≤ α     (smoothed P(|r| > τ))
//! ```
//!
//! over the controls (single shooting, the paper's 38 variables), solved by Ipopt or SQP. The
//! constraint is [`Measure::FailureProbability`] with its exact adjoint gradient; the
//! Hessian of the Lagrangian is `σ h I` (exact for the effort) plus `λ` times the
//! Gauss–Newton-like `2 Σⱼ cⱼ RⱼᵀRⱼ` of the constraint (`cⱼ = ∂M/∂Yⱼ ≥ 0`, the curvature of
//! the logistic step dropped). The start comes from a conservative CVaR stage, see
//! [`chance_constrained`].
//!
//! Without the constraint the optimum is `u = 0` (the arm stays down, `P = 1`), so the
//! constraint is active at the solution: `P̃ = α`.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use std::sync::Arc;

use super::control::{capped_solve, Caps, Observer, RunControl, Silent, Solved, Stage, StageKind};
use crate::error::Error;
use crate::nlp::{EvalError, EvalResult, Nlp, Pattern, Status, WarmStart};
use crate::objectives::cache::{EvalCache, Passes};
use crate::objectives::{Evaluation, Level, Measure, UncertainObjectives};
use crate::solver::{SolverKind, SolverSettings};

/// `min E(u)` s.t. `M(u) ≤ limit` as an [`Nlp`], the constraint passed as `M/limit ≤ 1`.
pub struct ChanceProblem<'o> {
    /// The sampled objectives; their current measure `M` is the constrained one.
    pub objectives: &'o mut dyn UncertainObjectives,
    /// The bound of `M(u) ≤ limit` (> 0; `α` for the failure probability, `τ²` for CVaR).
    pub limit: f64,
    /// The start, the flattened controls `u` (`K·m` entries); its length is the number of
    /// variables.
    pub start: Vec<f64>,
    /// Bounds `(lower, upper)` on every entry of `u` (`K·m` each), or none.
    pub bounds: Option<(Vec<f64>, Vec<f64>)>,
    cache: EvalCache,
}

impl<'o> ChanceProblem<'o> {
    /// The constrained measure is the one `objectives` uses.
    /// Passes over the samples are counted in `passes` too (the run's count).
    pub fn new(
        objectives: &'o mut dyn UncertainObjectives,
        limit: f64,
        start: Vec<f64>,
        passes: Option<Arc<Passes>>,
    ) -> Self {
        assert!(limit > 0.0);
        let nu = objectives.num_controls();
        ChanceProblem {
            objectives,
            limit,
            start,
            bounds: None,
            cache: EvalCache::new(nu).counting(passes),
        }
    }

    /// Effort and measure at `u` up to `level` (at least the gradients).
    pub fn eval(&mut self, u: &[f64], level: Level) -> EvalResult<&Evaluation> {
        self.cache
            .get(self.objectives, u, level.max(Level::Gradient))
            .map_err(EvalError::caused_by)
    }

    /// Passes over the samples of this problem so far.
    pub fn passes(&self) -> usize {
        self.cache.passes().iter().sum()
    }
}

impl Nlp for ChanceProblem<'_> {
    fn num_variables(&self) -> usize {
        self.start.len()
    }
    fn num_constraints(&self) -> usize {
        1
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        match &self.bounds {
            Some((lo, up)) => {
                lower.copy_from_slice(lo);
                upper.copy_from_slice(up);
            }
            None => {
                lower.fill(f64::NEG_INFINITY);
                upper.fill(f64::INFINITY);
            }
        }
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower[0] = f64::NEG_INFINITY;
        upper[0] = 1.0;
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.start);
    }
    fn objective(&mut self, u: &[f64]) -> EvalResult<f64> {
        // the effort needs no simulation
        let h = self.objectives.step();
        Ok(0.5 * h * u.iter().map(|v| v * v).sum::<f64>())
    }
    fn gradient(&mut self, u: &[f64], grad: &mut [f64]) -> EvalResult {
        let h = self.objectives.step();
        for (g, v) in grad.iter_mut().zip(u) {
            *g = h * v;
        }
        Ok(())
    }
    fn constraints(&mut self, u: &[f64], g: &mut [f64]) -> EvalResult {
        g[0] = self.eval(u, Level::Gradient)?.miss / self.limit;
        Ok(())
    }
    fn jacobian_structure(&self) -> Pattern {
        Pattern::dense(1, self.start.len())
    }
    fn jacobian_values(&mut self, u: &[f64], values: &mut [f64]) -> EvalResult {
        let limit = self.limit;
        let e = self.eval(u, Level::Gradient)?;
        for (v, g) in values.iter_mut().zip(&e.grad_miss) {
            *v = g / limit;
        }
        Ok(())
    }
    fn hessian_structure(&self) -> Option<Pattern> {
        Some(Pattern::dense_lower(self.start.len()))
    }
    /// `σ h I + (λ/limit) 2 Σⱼ cⱼ RⱼᵀRⱼ`: the effort's exact Hessian and the Gauss–Newton-like
    /// Hessian of the constraint (`cⱼ = ∂M/∂Yⱼ ≥ 0`; the curvature of `M` in the `Yⱼ` is
    /// dropped), one extra (cached) pass over the samples where `λ ≠ 0`.
    fn hessian_values(
        &mut self,
        u: &[f64],
        sigma: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> EvalResult {
        let lam = lambda[0] / self.limit;
        let level = if lam != 0.0 {
            Level::GaussNewton
        } else {
            Level::Gradient
        };
        let h = self.objectives.step();
        let n = self.start.len();
        let gn = &self.eval(u, level)?.gn_miss;
        let mut k = 0;
        for r in 0..n {
            for c in 0..=r {
                let mut v = if r == c { sigma * h } else { 0.0 };
                if lam != 0.0 {
                    v += lam * gn[(r, c)];
                }
                values[k] = v;
                k += 1;
            }
        }
        Ok(())
    }
}

/// One constrained solve.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChanceStage {
    /// The constrained measure and its limit.
    pub measure: Measure,
    /// The limit of `measure` (`α` for the failure probability, `τ²` for CVaR).
    pub limit: f64,
    /// The solver's outcome.
    pub status: Status,
    /// The solver's wording of the outcome.
    pub message: String,
    /// Solver iterations of this stage.
    pub iterations: usize,
    /// Passes over all samples in this stage's solve (values, gradients and Gauss–Newton
    /// Hessians summed; cached points are not counted again).
    pub sample_passes: usize,
    /// Wall time of the stage (s).
    pub time_s: f64,
    /// Effort, smoothed and sharp failure probability, mean squared miss at the solution.
    #[serde(rename = "J1")]
    pub j1: f64,
    /// The smoothed failure probability `P̃` at the solution.
    pub probability: f64,
    /// The sharp failure probability, the weight of the samples with `|r| > τ` (a logistic
    /// step of width `10⁻⁹ τ`).
    pub probability_sharp: f64,
    /// The mean squared miss `E[Y] = Σⱼ wⱼ |rⱼ|²` (the paper's `Ĵ₂`).
    pub mean_miss: f64,
    /// The stage's solution, the flattened controls `u` (`K·m` entries).
    pub controls: Vec<f64>,
}

/// Result of a chance-constrained solve.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChanceResult {
    /// The requested bound `α` on the failure probability, `0 < α < 1`.
    pub alpha: f64,
    /// The failure threshold `τ`: a sample fails when `|r| > τ` (units of `|r|`).
    pub tolerance: f64,
    /// Width `ε` of the logistic step of `P̃` (units of `|r|`).
    pub width: f64,
    /// Number of samples the probabilities are taken over.
    pub samples: usize,
    /// Deterministic DMOC solution: effort, smoothed and sharp failure probability, mean miss.
    pub deterministic: [f64; 4],
    /// Stage 1: the conservative CVaR bound `CVaR_{1−α}(Y) ≤ τ²` (skipped when the
    /// deterministic controls already satisfy `P̃ ≤ α`).
    pub cvar_stage: Option<ChanceStage>,
    /// Stage 2: `P̃ ≤ α` (the answer: the successful attempt, or the one with the smallest
    /// `P̃`, then the lowest `J1`, with its solver's status).
    pub probability_stage: ChanceStage,
    /// When the answer is not a solution: why `α` could not be met.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub infeasible: Option<String>,
}

/// Solve the chance-constrained problem over the samples of `objectives`: minimize the effort
/// subject to the smoothed `P(|r| > tolerance) ≤ alpha` (logistic width `width`, m), starting
/// from the deterministic DMOC controls `start.controls`.
///
/// The smoothed probability is flat wherever every sample fails or none does, and a solver
/// started far from its feasible set easily steps there (towards the effort minimum `u = 0`)
/// and stalls, locally infeasible. So the solve runs in two stages:
///
/// 0. (Ipopt) `min E` s.t. `P̃ ≤ α` from the deterministic solution with Ipopt's filter
///    limited to a constraint violation of 1 (`theta_max_fact = 1`), which keeps the
///    iterates near the feasible set. On the paper's grid this is the solve that succeeds
///    (1.3 s, where the CVaR stage below spends its whole 300-iteration cap); when it does,
///    nothing else runs.
/// 1. Otherwise `min E` s.t. the smoothed `CVaR_{1−α}(Y) ≤ τ²` — the convex conservative
///    approximation of the chance constraint (`CVaR_{1−α}(Y) ≤ τ²` implies
///    `P(Y > τ²) ≤ α`), whose gradient never vanishes — from the deterministic solution;
///    CVaR smoothing `ε = 0.01 τ²`.
///    (At most 300 iterations: it only provides the start of stage 2.) Skipped when the
///    deterministic controls already satisfy `P̃ ≤ α` (stage 2 then starts there).
/// 2. `min E` s.t. `P̃ ≤ α` from the stage-1 solution, which is (nearly) feasible for it;
///    if that fails, again with the guarded filter (Ipopt). When every attempt fails,
///    [`ChanceResult::infeasible`] says which smallest `P̃` was reached.
///
/// Every solve is capped ([`ChanceCaps`]) and watched by the run's control.
///
/// Both stages give the solver the Hessian `σ h I + λ/limit · 2 Σⱼ cⱼ RⱼᵀRⱼ` (see
/// [`ChanceProblem`]); with quasi-Newton the first steps leave the region where the
/// constraint has a gradient and the solves end infeasible.
pub fn chance_constrained(
    objectives: &mut dyn UncertainObjectives,
    start: ChanceStart,
    kind: SolverKind,
    settings: &SolverSettings,
    tolerance: f64,
    width: f64,
    alpha: f64,
) -> Result<ChanceResult, Error> {
    chance_constrained_with(
        objectives,
        start,
        kind,
        settings,
        tolerance,
        width,
        alpha,
        ChanceCaps::default(),
        &RunControl::new(),
        &mut Silent,
    )
}

/// Where the chance-constrained solve starts: the deterministic DMOC controls (flattened) and
/// the control bounds of the problem (over all intervals), if any.
#[derive(Debug, Clone)]
pub struct ChanceStart {
    /// The deterministic DMOC controls, flattened (`K·m` entries, interval by interval).
    pub controls: Vec<f64>,
    /// Bounds `(lower, upper)` on every control entry (`K·m` each), or none.
    pub bounds: Option<(Vec<f64>, Vec<f64>)>,
}

/// Iterations of the CVaR stage (it only provides a start).
const CVAR_ITERATIONS: usize = 300;

/// Caps of the chance-constrained solves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChanceCaps {
    /// Iterations of each stage. Default 500.
    pub max_iter: usize,
    /// Wall time of each stage, seconds. Default 300.
    pub max_time_s: f64,
}

impl Default for ChanceCaps {
    fn default() -> Self {
        ChanceCaps {
            max_iter: 500,
            max_time_s: 300.0,
        }
    }
}

/// [`chance_constrained`] with caps on every stage, the run's `control` (a stop request or
/// the deadline ends the run with an error naming the stage) and progress to `observer`.
#[allow(clippy::too_many_arguments)]
pub fn chance_constrained_with(
    objectives: &mut dyn UncertainObjectives,
    start: ChanceStart,
    kind: SolverKind,
    settings: &SolverSettings,
    tolerance: f64,
    width: f64,
    alpha: f64,
    caps: ChanceCaps,
    control: &RunControl,
    observer: &mut dyn Observer,
) -> Result<ChanceResult, Error> {
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(Error::InvalidProblem("alpha must be in (0, 1)".into()));
    }
    let prob_measure = Measure::FailureProbability { tolerance, width };
    prob_measure.validate()?;
    let sharp = Measure::FailureProbability {
        tolerance,
        width: 1e-9 * tolerance,
    };
    let t2 = tolerance * tolerance;
    let cvar = Measure::Cvar {
        beta: 1.0 - alpha,
        smoothing: 0.01 * t2,
    };
    let samples = objectives.num_samples();
    let obj = objectives;
    let begin = |observer: &mut dyn Observer, k: usize, label: &str| {
        observer.begin(&Stage {
            kind: StageKind::Chance,
            k,
            of: 3,
            unit: k - 1,
            units: 3,
            label: label.into(),
        })
    };
    begin(observer, 1, "measures at the deterministic controls");
    let ChanceStart {
        controls: u_det,
        bounds,
    } = start;
    let nu = obj.num_controls();
    let mut values = EvalCache::new(nu).counting(Some(control.passes.clone()));
    // (effort, smoothed P, sharp P, mean miss) at a point
    let mut measure_at =
        |obj: &mut dyn UncertainObjectives, u: &[f64]| -> Result<[f64; 4], Error> {
            let mut out = [0.0; 4];
            for (k, m) in [prob_measure, sharp, Measure::Mean].into_iter().enumerate() {
                obj.set_measure(m);
                let ev = values.get(obj, u, Level::Value).map_err(Error::Sample)?;
                out[0] = ev.effort;
                out[k + 1] = ev.miss;
            }
            Ok(out)
        };
    let at_det = measure_at(obj, &u_det)?;
    observer.end(&format!(
        "deterministic: J1 {:.4}, P~ {:.4}, P {:.4}",
        at_det[0], at_det[1], at_det[2]
    ));
    let caps = Caps {
        max_iter: caps.max_iter,
        max_time_s: caps.max_time_s,
    };
    let mut stage = |obj: &mut dyn UncertainObjectives,
                     measure: Measure,
                     limit: f64,
                     start: Vec<f64>,
                     settings: &SolverSettings,
                     observer: &mut dyn Observer|
     -> Result<ChanceStage, Error> {
        let t0 = Instant::now();
        obj.set_measure(measure);
        let mut prob = ChanceProblem::new(obj, limit, start.clone(), Some(control.passes.clone()));
        prob.bounds = bounds.clone();
        let warm = WarmStart::primal(start);
        let sol = match capped_solve(
            kind,
            settings,
            caps,
            &mut prob,
            Some(&warm),
            control,
            observer,
        )? {
            Solved::Done(sol) => sol,
            Solved::Abandoned(r, _) => {
                return Err(Error::InvalidProblem(format!(
                    "the chance-constrained solve was {r}"
                )))
            }
        };
        let passes = prob.passes();
        let at = measure_at(obj, &sol.x)?;
        Ok(ChanceStage {
            measure,
            limit,
            status: sol.status,
            message: sol.message.clone(),
            iterations: sol.iterations,
            sample_passes: passes,
            time_s: t0.elapsed().as_secs_f64(),
            j1: at[0],
            probability: at[1],
            probability_sharp: at[2],
            mean_miss: at[3],
            controls: sol.x,
        })
    };
    let line = |name: &str, s: &ChanceStage| {
        format!(
            "{name}: J1 {:.4}, P~ {:.4}, P {:.4}, {} ({}), {} iterations, {:.2} s",
            s.j1, s.probability, s.probability_sharp, s.status, s.message, s.iterations, s.time_s
        )
    };
    let mut tried: Vec<ChanceStage> = Vec::new();
    // One attempt at `P̃ ≤ α` from `start`. The smoothed probability is flat where every
    // sample fails: a first step towards the effort minimum can leave the region where the
    // constraint has a gradient and end "locally infeasible". The guarded attempt limits
    // Ipopt's filter to constraint violations of at most 1 (`theta_max_fact = 1`, the
    // constraint is `P̃/α ≤ 1`), which keeps the iterates near the feasible set.
    // One attempt at `P̃ ≤ α` from a start. The smoothed probability is flat where every
    // sample fails: a first step towards the effort minimum can leave the region where the
    // constraint has a gradient and end "locally infeasible". The guarded attempt limits
    // Ipopt's filter to constraint violations of at most 1 (`theta_max_fact = 1`, the
    // constraint is `P̃/α ≤ 1`), which keeps the iterates near the feasible set.
    macro_rules! attempt {
        ($start:expr, $guarded:expr, $name:expr) => {{
            let guarded: bool = $guarded;
            begin(
                observer,
                3,
                if guarded {
                    "P~ <= alpha, guarded filter"
                } else {
                    "P~ <= alpha"
                },
            );
            let mut s2 = settings.clone();
            if guarded {
                s2.ipopt.extra.push(("theta_max_fact".into(), "1.0".into()));
            }
            let st = stage(obj, prob_measure, alpha, $start, &s2, observer)?;
            observer.end(&line($name, &st));
            let done = st.status.is_success();
            tried.push(st);
            done
        }};
    }
    // With Ipopt, first the guarded solve from the deterministic controls (cheap, and on the
    // paper's grid the one that succeeds). Otherwise, or when it fails: stage 1, the convex
    // conservative CVaR bound (only when the deterministic controls violate the constraint),
    // gives a start that satisfies it; then `P̃ ≤ α` from there, unguarded and guarded.
    let mut done = false;
    if kind == SolverKind::Ipopt {
        done = attempt!(
            u_det.clone(),
            true,
            "chance-constrained (guarded filter, from the deterministic controls)"
        );
    }
    let mut first = None;
    if !done {
        if at_det[1] > alpha {
            begin(observer, 2, "CVaR bound");
            // it only provides a start: at most CVAR_ITERATIONS iterations
            let mut s1 = settings.clone();
            s1.ipopt.max_iter = s1.ipopt.max_iter.min(CVAR_ITERATIONS);
            s1.sqp.max_iter = s1.sqp.max_iter.min(CVAR_ITERATIONS);
            let s = stage(obj, cvar, t2, u_det.clone(), &s1, observer)?;
            observer.end(&line("CVaR stage", &s));
            first = Some(s);
        }
        let start = first.as_ref().map_or(u_det.clone(), |s| s.controls.clone());
        let guards: &[bool] = if kind == SolverKind::Ipopt {
            &[false, true]
        } else {
            &[false]
        };
        for &guarded in guards {
            if attempt!(start.clone(), guarded, "chance-constrained") {
                break;
            }
        }
    }
    // The answer: the successful attempt, or else the attempt with the smallest P̃ (then the
    // lowest J1), with the status its solver reported.
    let best = if tried.last().is_some_and(|s| s.status.is_success()) {
        tried.len() - 1
    } else {
        (0..tried.len())
            .min_by(|&a, &b| {
                let key = |s: &ChanceStage| (s.probability.max(alpha), s.j1);
                let (ka, kb) = (key(&tried[a]), key(&tried[b]));
                ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
            })
            .expect("one attempt")
    };
    let second = tried.swap_remove(best);
    let infeasible = (!second.status.is_success()).then(|| {
        if second.probability <= alpha * (1.0 + 1e-3) {
            return format!(
                "the best attempt meets P~ <= {alpha} (P~ = {:.4}, J1 = {:.4}) but its solver \
                 did not confirm a minimum ({}: {}); its controls are returned",
                second.probability, second.j1, second.status, second.message
            );
        }
        let (p_min, j1_at) = tried
            .iter()
            .chain(std::iter::once(&second))
            .chain(first.iter())
            .map(|s| (s.probability, s.j1))
            .chain(std::iter::once((at_det[1], at_det[0])))
            .fold(
                (f64::INFINITY, f64::NAN),
                |a, b| if b.0 < a.0 { b } else { a },
            );
        format!(
            "no solve met P~ <= {alpha}: the smallest smoothed failure probability reached is \
             P~ = {p_min:.4} (at J1 = {j1_at:.4}; the deterministic controls have P~ = {:.4}), \
             so the requested probability may be infeasible for failure |r| > {tolerance} on \
             these samples: try a larger alpha (at least {p_min:.4}) or tolerance",
            at_det[1]
        )
    });
    Ok(ChanceResult {
        alpha,
        tolerance,
        width,
        samples,
        deterministic: at_det,
        cvar_stage: first,
        probability_stage: second,
        infeasible,
    })
}
