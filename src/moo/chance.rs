//! The chance-constrained variant of the deterministic problem:
//!
//! ```text
//!   minimize_u   E(u) = Σ_k h ½|u_k|²                     (mean effort; sample-independent)
//!   subject to   P̃(u) = Σⱼ wⱼ S((Yⱼ(u) − τ²)/(2τε)) ≤ α     (smoothed P(|r| > τ))
//! ```
//!
//! over the controls (single shooting, the paper's 38 variables), solved by Ipopt or SQP. The
//! constraint is [`Measure::FailureProbability`] with its exact adjoint gradient; the
//! Hessian of the Lagrangian is left to the solver's quasi-Newton update (the smoothed step
//! has no useful Gauss–Newton form, see [`super::measures`]). The start is the deterministic
//! DMOC solution.
//!
//! Without the constraint the optimum is `u = 0` (the arm stays down, `P = 1`), so the
//! constraint is active at the solution: `P̃ = α`.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::measures::Measure;
use super::objectives::{Evaluation, Level, SampledObjectives};
use super::run::samples_of;
use crate::dmoc::solve_ocp;
use crate::error::Error;
use crate::mechanics::{LagrangianSystem, Task};
use crate::nlp::{EvalError, EvalResult, Nlp, Pattern, Status, WarmStart};
use crate::problem_file::ProblemFile;
use crate::solver::{self, SolverKind, SolverSettings};
use crate::vi::VariationalIntegrator;

/// `min E(u)` s.t. `P̃(u) ≤ α` as an [`Nlp`].
pub struct ChanceProblem<'o, 'a, S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> {
    pub objectives: &'o mut SampledObjectives<'a, S, Tk, N>,
    pub alpha: f64,
    pub start: Vec<f64>,
    pub bounds: Option<(Vec<f64>, Vec<f64>)>,
    cache_u: Vec<f64>,
    cache: Evaluation,
    cache_valid: bool,
    /// Passes over the samples.
    pub passes: usize,
}

impl<'o, 'a, S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> ChanceProblem<'o, 'a, S, Tk, N> {
    /// `objectives` must use a [`Measure::FailureProbability`].
    pub fn new(
        objectives: &'o mut SampledObjectives<'a, S, Tk, N>,
        alpha: f64,
        start: Vec<f64>,
    ) -> Self {
        assert!(matches!(
            objectives.measure(),
            Measure::FailureProbability { .. }
        ));
        let nu = objectives.num_controls();
        ChanceProblem {
            objectives,
            alpha,
            start,
            bounds: None,
            cache_u: vec![f64::NAN; nu],
            cache: Evaluation::new(nu),
            cache_valid: false,
            passes: 0,
        }
    }

    /// Effort and smoothed failure probability at `u` (with gradients).
    pub fn eval(&mut self, u: &[f64]) -> EvalResult<&Evaluation> {
        if !(self.cache_valid && self.cache_u.as_slice() == u) {
            self.cache_valid = false;
            self.objectives
                .evaluate(u, Level::Gradient, &mut self.cache)
                .map_err(|e| EvalError(e.to_string()))?;
            self.passes += 1;
            self.cache_u.copy_from_slice(u);
            self.cache_valid = true;
        }
        Ok(&self.cache)
    }
}

impl<S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> Nlp for ChanceProblem<'_, '_, S, Tk, N> {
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
        upper[0] = self.alpha;
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.start);
    }
    fn objective(&mut self, u: &[f64]) -> EvalResult<f64> {
        // the effort needs no simulation
        let h = self.objectives.integ.h;
        Ok(0.5 * h * u.iter().map(|v| v * v).sum::<f64>())
    }
    fn gradient(&mut self, u: &[f64], grad: &mut [f64]) -> EvalResult {
        let h = self.objectives.integ.h;
        for (g, v) in grad.iter_mut().zip(u) {
            *g = h * v;
        }
        Ok(())
    }
    fn constraints(&mut self, u: &[f64], g: &mut [f64]) -> EvalResult {
        g[0] = self.eval(u)?.miss;
        Ok(())
    }
    fn jacobian_structure(&self) -> Pattern {
        Pattern::dense(1, self.start.len())
    }
    fn jacobian_values(&mut self, u: &[f64], values: &mut [f64]) -> EvalResult {
        values.copy_from_slice(&self.eval(u)?.grad_miss);
        Ok(())
    }
}

/// Result of a chance-constrained solve.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChanceResult {
    pub alpha: f64,
    pub measure: Measure,
    pub samples: usize,
    /// Deterministic DMOC solution: effort, smoothed and sharp failure probabilities.
    pub deterministic: [f64; 3],
    /// Chance-constrained solution: effort, smoothed and sharp failure probabilities.
    #[serde(rename = "J1")]
    pub j1: f64,
    pub probability: f64,
    pub probability_sharp: f64,
    /// Mean squared miss `E[Y]` at the solution and at the deterministic controls.
    pub mean_miss: [f64; 2],
    pub status: Status,
    pub iterations: usize,
    pub sample_passes: usize,
    pub time_s: f64,
    pub controls: Vec<f64>,
}

/// Solve the chance-constrained problem of `pf` with failure tolerance `tolerance` (m, in
/// `|r|`), smoothing `width` and level `alpha`.
pub fn chance_constrained(
    pf: &ProblemFile,
    kind: SolverKind,
    settings: &SolverSettings,
    tolerance: f64,
    width: f64,
    alpha: f64,
) -> Result<ChanceResult, Error> {
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(Error::InvalidProblem("alpha must be in (0, 1)".into()));
    }
    let measure = Measure::FailureProbability { tolerance, width };
    measure.validate().map_err(Error::InvalidProblem)?;
    let sharp = Measure::FailureProbability {
        tolerance,
        width: 1e-9 * tolerance,
    };
    let t0 = Instant::now();
    let arm = pf.system.two_link();
    let task = pf.ocp.task();
    let spec = pf.ocp_spec()?;
    let samples = samples_of(pf);
    let integ =
        VariationalIntegrator::new(&arm, spec.t_final / spec.intervals as f64, pf.ocp.newton);
    let mut obj =
        SampledObjectives::new(integ, &task, spec.q0, spec.qdot0, &samples, spec.intervals)
            .with_measure(measure);
    let det = solve_ocp(pf, kind, settings, None)?;
    if !det.status.is_success() {
        return Err(Error::InvalidProblem(format!(
            "the deterministic problem did not solve ({})",
            det.status
        )));
    }
    let u_det = det.controls_flat();
    let nu = obj.num_controls();
    let mut ev = Evaluation::new(nu);
    // measures at a point: (effort, smoothed P, sharp P, mean miss)
    let mut measure_at = |obj: &mut SampledObjectives<_, _, 2>, u: &[f64]| -> Result<[f64; 4], Error> {
        let mut out = [0.0; 4];
        for (k, m) in [measure, sharp, Measure::Mean].into_iter().enumerate() {
            obj.set_measure(m);
            obj.evaluate(u, Level::Value, &mut ev)
                .map_err(|e| Error::Simulation(e.to_string()))?;
            out[0] = ev.effort;
            out[k + 1] = ev.miss;
        }
        obj.set_measure(measure);
        Ok(out)
    };
    let at_det = measure_at(&mut obj, &u_det)?;
    let mut prob = ChanceProblem::new(&mut obj, alpha, u_det.clone());
    prob.bounds = spec
        .control_bounds
        .as_ref()
        .map(|(lo, up)| (lo.repeat(spec.intervals), up.repeat(spec.intervals)));
    let warm = WarmStart::primal(u_det);
    let sol = solver::solve(kind, settings, &mut prob, Some(&warm), None)?;
    let passes = prob.passes;
    let at_sol = measure_at(&mut obj, &sol.x)?;
    Ok(ChanceResult {
        alpha,
        measure,
        samples: samples.len(),
        deterministic: [at_det[0], at_det[1], at_det[2]],
        j1: at_sol[0],
        probability: at_sol[1],
        probability_sharp: at_sol[2],
        mean_miss: [at_sol[3], at_det[3]],
        status: sol.status,
        iterations: sol.iterations,
        sample_passes: passes,
        time_s: t0.elapsed().as_secs_f64(),
        controls: sol.x,
    })
}
