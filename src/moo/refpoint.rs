//! The reference-point problem (the paper's eq. 6, squared): for a target `T` in normalized
//! objective space,
//!
//! ```text
//!   minimize_u  φ(u) = Σᵢ (sᵢ(u) − Tᵢ)²,     sᵢ(u) = (Fᵢ(u) − oᵢ) / cᵢ
//!   ∇φ  = 2 Σᵢ (sᵢ − Tᵢ) ∇Fᵢ / cᵢ
//!   ∇²φ ≈ 2 Σᵢ [∇Fᵢ∇Fᵢᵀ / cᵢ² + (sᵢ − Tᵢ) ∇²Fᵢ / cᵢ]      (∇²E = hI exact, ∇²Ŷ Gauss–Newton)
//! ```
//!
//! over the controls only (single shooting: the states are simulated for every sample). The
//! offsets `o` and scales `c` normalize the objectives (see [`Normalization`]). Evaluations are
//! cached by `u`, and each pass computes value, gradient and (if used) Hessian together, so
//! the solver's calls at one point share one pass over the samples. With the mean of the miss
//! as the second objective ([`crate::moo::Measure`]) `∇²Ŷ` is the Gauss–Newton matrix of the
//! pass. A measure `M(Y₁, …, Y_n)` that is nondecreasing in every miss (CVaR, the smoothed
//! failure probability) gets the Gauss–Newton-like `∇²M ≈ 2 Σⱼ cⱼ RⱼᵀRⱼ`, `cⱼ = ∂M/∂Yⱼ ≥ 0`,
//! which drops the curvature of `M` in the `Yⱼ`: a second, weighted pass at the same `u`
//! ([`UncertainObjectives::evaluate_weighted`]). The variance (`cⱼ` of both signs) falls back
//! to the solver's quasi-Newton approximation ([`ReferencePointProblem::uses_gauss_newton`]).
//! A sample whose simulation fails makes the evaluation fail ([`EvalError`]), and the solver
//! backs off.
//!
//! With state limits ([`crate::objectives::limits`]) and `[pareto] limits = "expected"`
//! the problem has the constraints `c_r/(ε/R) ≤ 1`, one per limit row (the row's expected
//! squared excess over the samples), with their gradients and Gauss–Newton curvature
//! ([`ReferencePointProblem::add_limit_hessian`]); with `"worst"` every sample's rows.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use std::sync::Arc;

use super::HessianChoice;
use crate::nlp::{EvalError, EvalResult, Nlp, Pattern};
use crate::objectives::cache::{EvalCache, Passes};
use crate::objectives::limits::{LimitRows, RowGradients};
use crate::objectives::{
    Evaluation, Level, LimitEvaluation, LimitMode, LimitViolation, Objective, UncertainObjectives,
};

/// Affine normalization `s = (F − offset) / scale` of the two objectives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    /// The offsets of `(J1, J2)` (zero in a front: `s = F / F(u_det)`).
    pub offset: [f64; 2],
    /// The scales of `(J1, J2)` (in a front the deterministic point's `(J1, J2)`).
    pub scale: [f64; 2],
}

impl Normalization {
    /// Normalized coordinates `s = (F − offset) / scale` of objective values `F`.
    pub fn apply(&self, f: [f64; 2]) -> [f64; 2] {
        [
            (f[0] - self.offset[0]) / self.scale[0],
            (f[1] - self.offset[1]) / self.scale[1],
        ]
    }
    /// Objective values `F = s · scale + offset` of normalized coordinates `s` (the inverse
    /// of [`Normalization::apply`]).
    pub fn invert(&self, s: [f64; 2]) -> [f64; 2] {
        [
            s[0] * self.scale[0] + self.offset[0],
            s[1] * self.scale[1] + self.offset[1],
        ]
    }
}

/// `min |s(F(u)) − T|²` as an [`Nlp`] over the controls.
pub(crate) struct ReferencePointProblem<'o> {
    pub objectives: &'o mut dyn UncertainObjectives,
    pub functions: [Objective; 2],
    pub norm: Normalization,
    /// Target in normalized coordinates.
    pub target: [f64; 2],
    pub start: Vec<f64>,
    pub bounds: Option<(Vec<f64>, Vec<f64>)>,
    pub hessian: HessianChoice,
    /// The limit constraint `c(u)/ε ≤ 1` (module docs): its mode and `ε`; set by
    /// [`ReferencePointProblem::with_limits`] only when the objectives have limits.
    limits: Option<(LimitMode, f64)>,
    cache: EvalCache,
    /// The last limit evaluation and its `u` (with the gradient when the constraint is
    /// `expected`).
    limit_cache: Option<(Vec<f64>, LimitEvaluation)>,
    /// The last hard rows, their `u` and which gradients they have.
    rows_cache: Option<(Vec<f64>, RowGradients, LimitRows)>,
    /// One motion's row bounds (scaled; set with the limits).
    row_bounds: (Vec<f64>, Vec<f64>),
}

impl<'o> ReferencePointProblem<'o> {
    pub(crate) fn new(
        objectives: &'o mut dyn UncertainObjectives,
        functions: [Objective; 2],
        norm: Normalization,
        target: [f64; 2],
        start: Vec<f64>,
        hessian: HessianChoice,
    ) -> Self {
        let nu = objectives.num_controls();
        ReferencePointProblem {
            objectives,
            functions,
            norm,
            target,
            start,
            bounds: None,
            hessian,
            limits: None,
            cache: EvalCache::new(nu),
            limit_cache: None,
            rows_cache: None,
            row_bounds: (Vec::new(), Vec::new()),
        }
    }

    /// Constrain the samples' violation of the state limits (`mode` with tolerance `eps`),
    /// when the objectives have limits and the mode constrains.
    pub(crate) fn with_limits(mut self, mode: LimitMode, eps: f64) -> Self {
        let on = mode.constrains() && self.objectives.state_limits().is_some();
        self.limits = on.then_some((mode, eps));
        if let (true, Some(l)) = (on, self.objectives.state_limits()) {
            let rows = l.rows_per_motion(l.intervals);
            let (mut lo, mut up) = (vec![0.0; rows], vec![0.0; rows]);
            l.row_bounds(l.intervals, &mut lo, &mut up);
            self.row_bounds = (lo, up);
        }
        self
    }

    /// Rows of the limit constraints: one per limit and node or interval (`expected`: the
    /// row's expected squared violation) or every sample's hard rows (`worst`).
    pub(crate) fn limit_rows(&self) -> usize {
        match (self.limits, self.objectives.state_limits()) {
            (Some((LimitMode::Worst, _)), Some(l)) => {
                self.objectives.num_samples() * l.rows_per_motion(l.intervals)
            }
            (Some(_), Some(l)) => l.rows_per_motion(l.intervals),
            _ => 0,
        }
    }

    /// The limit mode of the constraints (`None` without limit constraints).
    pub(crate) fn limit_mode(&self) -> Option<LimitMode> {
        self.limits.map(|(m, _)| m)
    }

    /// Switch the mode of the limit constraints (a problem with them only): the start of an
    /// `expected` solve is projected onto the hard rows of `worst`.
    pub(crate) fn set_limit_mode(&mut self, mode: LimitMode) {
        if let Some((m, _)) = &mut self.limits {
            *m = mode;
        }
    }

    /// Whether the constraints are the hard rows.
    fn hard_rows(&self) -> bool {
        matches!(self.limits, Some((LimitMode::Worst, _)))
    }

    /// The hard rows at `u` with the gradients the mode needs (cached by `u`).
    fn rows_eval(&mut self, u: &[f64]) -> EvalResult<&LimitRows> {
        let gradients = match self.hard_rows() {
            true => RowGradients::Every,
            false => RowGradients::Violating,
        };
        let fresh = |(v, g, _): &(Vec<f64>, RowGradients, LimitRows)| v == u && *g == gradients;
        if !self.rows_cache.as_ref().is_some_and(fresh) {
            let mut r = LimitRows::default();
            self.objectives
                .evaluate_limit_rows(u, gradients, &mut r)
                .map_err(EvalError::caused_by)?;
            self.rows_cache = Some((u.to_vec(), gradients, r));
        }
        Ok(&self.rows_cache.as_ref().expect("filled").2)
    }

    /// The hard rows of the last [`Self::rows_eval`].
    fn cached_rows(&self) -> &LimitRows {
        &self.rows_cache.as_ref().expect("evaluated").2
    }

    /// `ε_r = ε / R` of the `R` rows of `expected` (so that `E[V] = Σ_r c_r ≤ ε`).
    fn row_tolerance(&self) -> f64 {
        let (_, eps) = self.limits.expect("limits");
        eps / self.limit_rows().max(1) as f64
    }

    /// The bounds of the limit constraints.
    pub(crate) fn limit_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        if self.limits.is_none() {
            return;
        }
        if self.hard_rows() {
            let (lo, up) = &self.row_bounds;
            for (l, u) in lower.chunks_mut(lo.len()).zip(upper.chunks_mut(lo.len())) {
                l.copy_from_slice(lo);
                u.copy_from_slice(up);
            }
            return;
        }
        lower.fill(f64::NEG_INFINITY);
        upper.fill(1.0);
    }

    /// The limit evaluation at `u` (cached by `u`): `E[V]` and the worst sample.
    fn limit_eval(&mut self, u: &[f64]) -> EvalResult<&LimitEvaluation> {
        if self.limit_cache.as_ref().is_none_or(|(v, _)| v != u) {
            let mut e = LimitEvaluation::default();
            self.objectives
                .evaluate_limits(u, false, &mut e)
                .map_err(EvalError::caused_by)?;
            self.limit_cache = Some((u.to_vec(), e));
        }
        Ok(&self.limit_cache.as_ref().expect("filled").1)
    }

    /// The limit constraints into `g` ([`Self::limit_rows`] entries): the hard rows, or
    /// `c_r/ε_r`.
    pub(crate) fn limit_values(&mut self, u: &[f64], g: &mut [f64]) -> EvalResult {
        if self.limits.is_none() {
            return Ok(());
        }
        if self.hard_rows() {
            g.copy_from_slice(&self.rows_eval(u)?.values);
            return Ok(());
        }
        let eps = self.row_tolerance();
        self.rows_eval(u)?;
        let (lo, up) = &self.row_bounds;
        self.cached_rows().means(lo, up, g, None);
        g.iter_mut().for_each(|v| *v /= eps);
        Ok(())
    }

    /// Their gradients, dense rows of `u.len()`, into `values`.
    pub(crate) fn limit_jacobian(&mut self, u: &[f64], values: &mut [f64]) -> EvalResult {
        if self.limits.is_none() {
            return Ok(());
        }
        if self.hard_rows() {
            values.copy_from_slice(&self.rows_eval(u)?.jac);
            return Ok(());
        }
        let eps = self.row_tolerance();
        self.rows_eval(u)?;
        let (lo, up) = &self.row_bounds;
        let mut c = vec![0.0; lo.len()];
        self.cached_rows().means(lo, up, &mut c, Some(values));
        values.iter_mut().for_each(|v| *v /= eps);
        Ok(())
    }

    /// Add the multipliers `λ` times the curvature of `c_r/ε_r` (Gauss–Newton:
    /// [`LimitRows::add_mean_curvature`]) into the first entries of `values` (the lower
    /// triangle over the controls, row by row). The hard rows of `worst` are linear in
    /// their violations and add none.
    pub(crate) fn add_limit_hessian(
        &mut self,
        u: &[f64],
        lambda: &[f64],
        values: &mut [f64],
    ) -> EvalResult {
        if self.limits.is_none() || self.hard_rows() || lambda.iter().all(|l| *l == 0.0) {
            return Ok(());
        }
        let eps = self.row_tolerance();
        let scaled: Vec<f64> = lambda.iter().map(|l| l / eps).collect();
        self.rows_eval(u)?;
        let (lo, up) = &self.row_bounds;
        self.cached_rows()
            .add_mean_curvature(lo, up, &scaled, values);
        Ok(())
    }

    /// The samples' violation of the limits at `u` for `front.json` (`None` without limits or
    /// when a sample cannot be simulated).
    pub(crate) fn limit_report(&mut self, u: &[f64]) -> Option<Box<LimitViolation>> {
        self.objectives.state_limits()?;
        let e = self.limit_eval(u).ok()?.clone();
        let limits = self.objectives.state_limits()?;
        Some(Box::new(LimitViolation::of(&e, limits)))
    }

    /// Count the passes over the samples in the run's `passes` too.
    pub(crate) fn counting(mut self, passes: Arc<Passes>) -> Self {
        self.cache = self.cache.counting(Some(passes));
        self
    }

    /// Passes over all samples of this problem so far, by level.
    pub(crate) fn passes(&self) -> [usize; 3] {
        self.cache.passes()
    }

    /// Evaluate (cached) at `u` up to `level`. A pass over the samples is dominated by the
    /// forward simulations, and the solver usually asks for the value, the gradient and the
    /// Hessian at the same point, so every pass computes all that the solver will need:
    /// the gradient always, the Gauss–Newton Hessian when that is the Hessian in use.
    pub(crate) fn eval(&mut self, u: &[f64], level: Level) -> EvalResult<&Evaluation> {
        let level = level.max(if self.uses_gauss_newton() {
            Level::GaussNewton
        } else {
            Level::Gradient
        });
        let level = if self.uses_gauss_newton() {
            level
        } else {
            level.min(Level::Gradient)
        };
        self.cache
            .get(self.objectives, u, level)
            .map_err(EvalError::caused_by)
    }

    /// Whether the Gauss–Newton Hessian is given to the solver: requested, and available for
    /// the measure in use (all but the variance, see the module docs).
    pub(crate) fn uses_gauss_newton(&self) -> bool {
        self.hessian == HessianChoice::GaussNewton && self.objectives.measure().has_gauss_newton()
    }

    /// The last evaluation and its controls, if any.
    pub(crate) fn last_evaluation(&self) -> Option<(&[f64], &Evaluation)> {
        self.cache.last()
    }

    /// The Gauss–Newton model of `φ` at the last evaluation.
    fn model(&self) -> Model<'_> {
        Model {
            eval: self.cache.evaluation(),
            functions: &self.functions,
            norm: self.norm,
            step: self.objectives.step(),
        }
    }

    /// Objective values `F(u)` (unnormalized).
    pub(crate) fn values(&mut self, u: &[f64]) -> EvalResult<[f64; 2]> {
        let fs = self.functions;
        let e = self.eval(u, Level::Value)?;
        Ok([e.value(&fs[0]), e.value(&fs[1])])
    }
}

/// `φ`, `∇φ` and the Gauss–Newton `∇²φ` (the module's formulas) from one evaluation, for any
/// target: what the solver is given, and the front driver's sensitivity predictor.
pub(crate) struct Model<'e> {
    pub eval: &'e Evaluation,
    pub functions: &'e [Objective; 2],
    pub norm: Normalization,
    /// The time step `h` (`∇²E = hI`).
    pub step: f64,
}

impl Model<'_> {
    /// Normalized objective values `s`.
    pub(crate) fn s(&self) -> [f64; 2] {
        let f = [
            self.eval.value(&self.functions[0]),
            self.eval.value(&self.functions[1]),
        ];
        self.norm.apply(f)
    }

    /// `φ = |s − T|²`.
    pub(crate) fn value(&self, target: [f64; 2]) -> f64 {
        let s = self.s();
        (s[0] - target[0]).powi(2) + (s[1] - target[1]).powi(2)
    }

    /// `∂Fᵢ/∂u_j`.
    fn grad_f(&self, i: usize, j: usize) -> f64 {
        let o = &self.functions[i];
        o.effort * self.eval.grad_effort[j] + o.miss * self.eval.grad_miss[j]
    }

    /// `∇φ` into `grad`.
    pub(crate) fn gradient(&self, target: [f64; 2], grad: &mut [f64]) {
        let s = self.s();
        let c = [
            2.0 * (s[0] - target[0]) / self.norm.scale[0],
            2.0 * (s[1] - target[1]) / self.norm.scale[1],
        ];
        for (j, g) in grad.iter_mut().enumerate() {
            *g = c[0] * self.grad_f(0, j) + c[1] * self.grad_f(1, j);
        }
    }

    /// `∇²φ` (Gauss–Newton) as a dense symmetric matrix.
    pub(crate) fn hessian(&self, target: [f64; 2]) -> DMatrix<f64> {
        let nu = self.eval.grad_effort.len();
        let mut lower = vec![0.0; nu * (nu + 1) / 2];
        self.hessian_lower(target, 1.0, &mut lower);
        let mut h = DMatrix::zeros(nu, nu);
        let mut k = 0;
        for r in 0..nu {
            for c in 0..=r {
                (h[(r, c)], h[(c, r)]) = (lower[k], lower[k]);
                k += 1;
            }
        }
        h
    }

    /// `σ ∇²φ` (Gauss–Newton), the lower triangle row by row into `values`.
    pub(crate) fn hessian_lower(&self, target: [f64; 2], sigma: f64, values: &mut [f64]) {
        let s = self.s();
        let nu = self.eval.grad_effort.len();
        let h = self.step;
        let mut k = 0;
        for r in 0..nu {
            for c in 0..=r {
                let mut v = 0.0;
                for i in 0..2 {
                    let ci = self.norm.scale[i];
                    let o = &self.functions[i];
                    let curv = o.effort * if r == c { h } else { 0.0 }
                        + o.miss * self.eval.gn_miss[(r, c)];
                    v += self.grad_f(i, r) * self.grad_f(i, c) / (ci * ci)
                        + (s[i] - target[i]) * curv / ci;
                }
                values[k] = 2.0 * sigma * v;
                k += 1;
            }
        }
    }
}

impl Nlp for ReferencePointProblem<'_> {
    fn num_variables(&self) -> usize {
        self.start.len()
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
    fn num_constraints(&self) -> usize {
        self.limit_rows()
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        self.limit_bounds(lower, upper);
    }
    fn constraints(&mut self, u: &[f64], g: &mut [f64]) -> EvalResult {
        self.limit_values(u, g)
    }
    fn jacobian_structure(&self) -> Pattern {
        Pattern::dense(self.limit_rows(), self.start.len())
    }
    fn jacobian_values(&mut self, u: &[f64], values: &mut [f64]) -> EvalResult {
        self.limit_jacobian(u, values)
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.start);
    }
    fn objective(&mut self, u: &[f64]) -> EvalResult<f64> {
        self.eval(u, Level::Value)?;
        Ok(self.model().value(self.target))
    }
    fn gradient(&mut self, u: &[f64], grad: &mut [f64]) -> EvalResult {
        self.eval(u, Level::Gradient)?;
        self.model().gradient(self.target, grad);
        Ok(())
    }
    fn hessian_structure(&self) -> Option<Pattern> {
        self.uses_gauss_newton()
            .then(|| Pattern::dense_lower(self.start.len()))
    }
    fn hessian_values(
        &mut self,
        u: &[f64],
        sigma: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> EvalResult {
        self.eval(u, Level::GaussNewton)?;
        self.model().hessian_lower(self.target, sigma, values);
        self.add_limit_hessian(u, lambda, values)
    }
}

/// The controls nearest to `u₀` that keep the hard limit rows of a reference-point problem
/// (`limits = "worst"`): `min ½|u − u₀|²` subject to them and the control bounds. A front whose
/// deterministic controls leave the limits for some samples starts its walk from here: one
/// solve from `u₀` with the reference-point objective could wander far (J1 five times the
/// deterministic one on the arm of `tests/path.rs`) before it found the limits.
pub(crate) struct LimitProjection<'p, 'o> {
    pub problem: &'p mut ReferencePointProblem<'o>,
    pub u0: Vec<f64>,
}

impl LimitProjection<'_, '_> {
    /// Whether `u` is outside the limit constraints (by more than `tol` in their units).
    pub(crate) fn outside(problem: &mut ReferencePointProblem<'_>, u: &[f64], tol: f64) -> bool {
        // the hard rows only: projecting every start of `expected` (onto its rows or onto
        // the hard rows) made the arm's and the wall's solves slower or jump to another
        // class; an `expected` solve that fails is retried from the hard-row projection
        // (`moo/front.rs`)
        if !problem.hard_rows() {
            return false;
        }
        let rows = problem.limit_rows();
        let (mut lo, mut up, mut g) = (vec![0.0; rows], vec![0.0; rows], vec![0.0; rows]);
        problem.limit_bounds(&mut lo, &mut up);
        if problem.limit_values(u, &mut g).is_err() {
            return false;
        }
        g.iter()
            .zip(lo.iter().zip(&up))
            .any(|(v, (l, h))| *v < l - tol || *v > h + tol)
    }
}

impl Nlp for LimitProjection<'_, '_> {
    fn num_variables(&self) -> usize {
        self.u0.len()
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        self.problem.variable_bounds(lower, upper);
    }
    fn num_constraints(&self) -> usize {
        self.problem.limit_rows()
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        self.problem.limit_bounds(lower, upper);
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.u0);
    }
    fn objective(&mut self, u: &[f64]) -> EvalResult<f64> {
        Ok(0.5
            * u.iter()
                .zip(&self.u0)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>())
    }
    fn gradient(&mut self, u: &[f64], grad: &mut [f64]) -> EvalResult {
        for ((g, a), b) in grad.iter_mut().zip(u).zip(&self.u0) {
            *g = a - b;
        }
        Ok(())
    }
    fn constraints(&mut self, u: &[f64], g: &mut [f64]) -> EvalResult {
        self.problem.limit_values(u, g)
    }
    fn jacobian_structure(&self) -> Pattern {
        Pattern::dense(self.problem.limit_rows(), self.u0.len())
    }
    fn jacobian_values(&mut self, u: &[f64], values: &mut [f64]) -> EvalResult {
        self.problem.limit_jacobian(u, values)
    }
    fn hessian_structure(&self) -> Option<Pattern> {
        Some(Pattern::dense_lower(self.u0.len()))
    }
    fn hessian_values(
        &mut self,
        u: &[f64],
        sigma: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> EvalResult {
        values.fill(0.0);
        let mut k = 0;
        for r in 0..u.len() {
            k += r;
            values[k] = sigma;
            k += 1;
        }
        self.problem.add_limit_hessian(u, lambda, values)
    }
}
