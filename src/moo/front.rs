//! The Pareto-front driver: the paper's reference-point algorithm (section III) with the
//! target rule of its reference \[19\], which spreads points evenly along the front.
//!
//! In normalized objective space (`s = F / F(u_det)`, so the deterministic DMOC solution sits
//! at `(1, 1)`):
//!
//! 1. The first target is `T₀ = s_det − h₂ (1, 1)/√2`, below and left of the deterministic
//!    point; its solution is the first Pareto point `P₀`.
//! 2. From a Pareto point `sᵢ = s(F(uᵢ))` found for target `Tᵢ`, with `αᵢ = sᵢ − Tᵢ` (normal to
//!    the front) and `tᵢ ⟂ αᵢ` the unit tangent in the direction of travel, the next target is
//!    `T_{i+1} = sᵢ + h₁ tᵢ − h₂ αᵢ/|αᵢ|`: a step `h₁` along the front, then `h₂` away from it.
//! 3. A target that turned out reachable (`|s − T| < reachable_tol`: the solution hit it) is
//!    pushed further away (`T ← T − h₂ αᵢ/|αᵢ|`) and solved again.
//!    When even the eighth push is reachable, the start is dominated (every target near it
//!    is reachable: a deterministic point of a restricted DMOC problem, e.g. with
//!    `max_step_change`, which the single-shooting problems do not have, or a poor local
//!    optimum): the last solution, which dominates it, becomes the start and the
//!    normalization's scale, and step 1 is taken again from there (at most 4 times; the
//!    starts left are kept in `FrontState::dominated_starts`).
//! 4. The walk goes both ways from `P₀` (increasing effort first, then decreasing) until the
//!    requested number of points, or until a step no longer moves along the front (its end).
//!    Every solve is warm-started from its neighbours' controls: the polynomial through the
//!    controls of the last `p + 1 ≤ 4` points in that direction, one step further
//!    (`2uᵢ − u_{i−1}` for two points, `4uᵢ − 6u_{i−1} + 4u_{i−2} − u_{i−3}` for four). Where
//!    that start is further from the new target than `uᵢ` itself (`φ(start) > φ(uᵢ)`; the
//!    path of the solutions bends towards the high-effort end), the solve starts from the
//!    sensitivity predictor instead: one Gauss–Newton step of the new problem from `uᵢ`,
//!    `uᵢ − H⁻¹∇φ(uᵢ; T_{i+1})`, from the evaluation at `uᵢ` the last solve left.
//!
//! After every accepted point the caller's hook runs (the CLI rewrites `front.json`
//! atomically there), and a run can resume from a saved [`FrontState`].

use std::time::Instant;

use nalgebra::DVector;

use super::control::{
    capped_solve, is_point_error, with_limit_barrier, Caps, Observer, RunControl, Solved, Stage,
    StageKind,
};
use super::refpoint::{LimitProjection, Model, Normalization, ReferencePointProblem};
use super::state::{error_point, FrontState, ObjectivePoint, Origin, ParetoPoint, StopReason};
use super::ParetoSettings;
use crate::config::HessianChoice;
use crate::error::Error;
use crate::nlp::{Nlp, WarmStart};
use crate::objectives::{Evaluation, Level, Objective, PAPER_OBJECTIVES};
use crate::objectives::{LimitMode, UncertainObjectives};
use crate::solver::{SolverKind, SolverSettings};

/// Highest order of the extrapolation predictor along the front
/// ([`FrontDriver::extrapolate`]). On the paper's front, passes over the samples for 36
/// points by order: 1 (the secant) 342, 2: 310, 3: 264, 4: 249, 5: 243; higher orders
/// amplify the solves' own inexactness (`Σ|coefficients| = 2^{p+1} − 1`), so 3.
const MAX_ORDER: usize = 3;

/// Most solves of one target pushed away while it is reachable.
const MAX_PUSHES: usize = 8;

/// The error when every target up to [`MAX_PUSHES`] pushes was reachable.
fn every_target_reachable() -> Error {
    Error::InvalidProblem(format!(
        "every target was reachable after {MAX_PUSHES} pushes: the objectives may not conflict"
    ))
}

/// Most times the start of the walk is replaced by a point that dominates it (see
/// [`FrontDriver::run`]).
const MAX_RESTARTS: usize = 4;

/// Where a solve of the walk starts: `u`, or `alternative.0` where `φ(u)` is above the bar
/// `alternative.1` (see [`FrontDriver::newton_start`]).
struct WalkStart {
    u: Vec<f64>,
    alternative: Option<(Vec<f64>, f64)>,
}

/// A solve that ended with a point (solved or failed) or was abandoned.
pub(crate) enum Attempt {
    Point(ParetoPoint, [f64; 2]),
    Abandoned(StopReason),
}

/// Runs the reference-point method over a sampled objective.
pub(crate) struct FrontDriver<'o> {
    pub objectives: &'o mut dyn UncertainObjectives,
    pub functions: [Objective; 2],
    pub solver: SolverKind,
    pub solver_settings: SolverSettings,
    pub control_bounds: Option<(Vec<f64>, Vec<f64>)>,
    /// Stop requests and the run's deadline.
    pub control: RunControl,
    /// End the walk towards more (less) effort once a point has `s₁` above `[1]` (below
    /// `[0]`): a guide front covering a region (see [`super::methods`]).
    pub until: Option<[f64; 2]>,
    /// The evaluation (value, gradient, Gauss–Newton) at the last solution, for the
    /// sensitivity predictor ([`FrontDriver::newton_start`]).
    last_solution: Option<(Vec<f64>, Evaluation)>,
}

impl<'o> FrontDriver<'o> {
    pub(crate) fn new(
        objectives: &'o mut dyn UncertainObjectives,
        solver: SolverKind,
        solver_settings: SolverSettings,
    ) -> Self {
        FrontDriver {
            objectives,
            functions: PAPER_OBJECTIVES,
            solver,
            solver_settings,
            control_bounds: None,
            control: RunControl::new(),
            until: None,
            last_solution: None,
        }
    }

    /// `(J₁, J₂)` at controls `u`.
    pub(crate) fn evaluate(&mut self, u: &[f64]) -> Result<[f64; 2], Error> {
        let norm = Normalization {
            offset: [0.0; 2],
            scale: [1.0; 2],
        };
        let mut p = ReferencePointProblem::new(
            self.objectives,
            self.functions,
            norm,
            [0.0; 2],
            u.to_vec(),
            // values only: one pass at the gradient level, no Gauss–Newton rows kept
            HessianChoice::QuasiNewton,
        )
        .counting(self.control.passes.clone());
        let control = &self.control;
        p.values(u)
            .map_err(|e| control.stop_reason().map_or(Error::Eval(e), Error::Stopped))
    }

    /// Caps of every inner solve.
    pub(crate) fn caps(settings: &ParetoSettings) -> Caps {
        Caps {
            max_iter: settings.max_iter,
            max_time_s: settings.max_time_s,
        }
    }

    /// The extrapolation predictor for the point after `prev` in direction `dir`: the
    /// polynomial through the controls of the last `p + 1` points of the walk (evenly spaced
    /// along the front), evaluated one step further, with the highest order `p ≤ MAX_ORDER`
    /// the walk has points for (`None` before the second point):
    /// `p = 1: 2uᵢ − uᵢ₋₁`, `p = 2: 3uᵢ − 3uᵢ₋₁ + uᵢ₋₂`, `p = 3: 4uᵢ − 6uᵢ₋₁ + 4uᵢ₋₂ − uᵢ₋₃`
    /// (`Σₖ (−1)ᵏ C(p+1, k+1) uᵢ₋ₖ`).
    fn extrapolate(&self, state: &FrontState, prev: &ParetoPoint, dir: i32) -> Option<Vec<f64>> {
        let mut back: Vec<&[f64]> = vec![&prev.controls];
        for k in 1..=MAX_ORDER as i32 {
            match state
                .points
                .iter()
                .find(|q| q.along == prev.along - k * dir)
            {
                Some(q) => back.push(&q.controls),
                None => break,
            }
        }
        let p = back.len() - 1;
        if p == 0 {
            return None;
        }
        // (−1)ᵏ C(p+1, k+1)
        let mut coef = Vec::with_capacity(p + 1);
        let mut binom = (p + 1) as f64; // C(p+1, 1)
        for k in 0..=p {
            coef.push(if k % 2 == 0 { binom } else { -binom });
            binom = binom * (p - k) as f64 / (k + 2) as f64;
        }
        Some(
            (0..prev.controls.len())
                .map(|j| back.iter().zip(&coef).map(|(u, c)| c * u[j]).sum())
                .collect(),
        )
    }

    /// The sensitivity predictor for a new target `T'` (normalized) from the last solution
    /// `uᵢ`, if that is `at` and its Gauss–Newton model is known: one Gauss–Newton step of the
    /// new problem from `uᵢ`, `d = −H⁻¹∇φ(uᵢ; T')` (`H` positive definite; first order in
    /// `T' − Tᵢ`, since `∇φ(uᵢ; Tᵢ) ≈ 0`: `d ≈ H⁻¹ 2Σₖ∇sₖ(T'ₖ − Tᵢₖ)`). Returned as
    /// `(uᵢ + d, φ(uᵢ; T'))`: the start, and the value the solve would start from at `uᵢ`
    /// itself (known without a pass over the samples).
    fn newton_start(
        &self,
        at: &[f64],
        norm: Normalization,
        target: [f64; 2],
    ) -> Option<(Vec<f64>, f64)> {
        let (u, eval) = self.last_solution.as_ref()?;
        if u.as_slice() != at || eval.level != Level::GaussNewton {
            return None;
        }
        let model = Model {
            eval,
            functions: &self.functions,
            norm,
            step: self.objectives.step(),
        };
        let mut g = vec![0.0; u.len()];
        model.gradient(target, &mut g);
        // −d = H⁻¹∇φ
        let minus_d = model
            .hessian(target)
            .cholesky()?
            .solve(&DVector::from_column_slice(&g));
        let start: Vec<f64> = u.iter().zip(minus_d.iter()).map(|(a, b)| a - b).collect();
        let here = model.value(target);
        (start.iter().all(|v| v.is_finite()) && here.is_finite()).then_some((start, here))
    }

    /// Solve one reference-point problem from `start` (capped; errors of this solve make a
    /// failed point).
    pub(crate) fn solve_target(
        &mut self,
        state: &FrontState,
        target_n: [f64; 2],
        start: &[f64],
        observer: &mut dyn Observer,
    ) -> Result<Attempt, Error> {
        self.solve_target_from(state, target_n, start, None, observer)
    }

    /// [`FrontDriver::solve_target`] with a second candidate start and a bar for the first
    /// (from [`FrontDriver::newton_start`]: `φ` at the last solution): `φ` is evaluated at
    /// `start` first (the solver's first pass, so not an extra one), and if it is above the
    /// bar the solve starts from the alternative instead (one extra pass).
    fn solve_target_from(
        &mut self,
        state: &FrontState,
        target_n: [f64; 2],
        start: &[f64],
        alternative: Option<(Vec<f64>, f64)>,
        observer: &mut dyn Observer,
    ) -> Result<Attempt, Error> {
        let t0 = Instant::now();
        let norm = state.normalization;
        let mut prob = ReferencePointProblem::new(
            self.objectives,
            self.functions,
            norm,
            target_n,
            start.to_vec(),
            state.settings.hessian,
        )
        .counting(self.control.passes.clone())
        .with_limits(state.settings.limits, state.settings.limit_tolerance);
        prob.bounds = self.control_bounds.clone();
        if let Some((alt, bar)) = alternative {
            let inside = self.control_bounds.as_ref().is_none_or(|(lo, up)| {
                alt.iter()
                    .zip(lo.iter().zip(up))
                    .all(|(v, (l, h))| l <= v && v <= h)
            });
            // a start whose simulation fails is worse than any promise
            let at_start = prob.objective(start).unwrap_or(f64::INFINITY);
            if at_start > bar && inside {
                prob.start = alt;
            }
        }
        // with limit constraints: a small initial barrier parameter
        let settings = with_limit_barrier(&self.solver_settings, prob.limit_rows() > 0);
        let caps = Self::caps(&state.settings);
        let mut projection_iterations = 0;
        if prob.limit_mode() == Some(LimitMode::Worst) {
            match Self::project_start(
                self.solver,
                &self.control,
                &mut prob,
                &settings,
                caps,
                observer,
            ) {
                Err(r) => return Ok(Attempt::Abandoned(r)),
                Ok(it) => projection_iterations = it.unwrap_or(0),
            }
        }
        let (solver, control) = (self.solver, &self.control);
        let solve = |prob: &mut ReferencePointProblem<'_>, observer: &mut dyn Observer| {
            let warm = WarmStart::primal(prob.start.clone());
            capped_solve(
                solver,
                &settings,
                caps,
                prob,
                Some(&warm),
                control,
                observer,
            )
        };
        let at = prob.start.clone();
        let mut solved = solve(&mut prob, observer);
        // `expected` from a start far outside the limits may not converge (the full UR5 of
        // `problems/ur5_reach.toml`): once more from the start projected onto the hard rows
        if let Ok(Solved::Done(sol)) = &solved {
            if !sol.status.is_success() && prob.limit_mode() == Some(LimitMode::Expected) {
                let failed = sol.iterations;
                prob.set_limit_mode(LimitMode::Worst);
                let projected =
                    Self::project_start(solver, control, &mut prob, &settings, caps, observer);
                prob.set_limit_mode(LimitMode::Expected);
                match projected {
                    Err(r) => return Ok(Attempt::Abandoned(r)),
                    Ok(Some(it)) => {
                        projection_iterations = failed + it;
                        solved = solve(&mut prob, observer);
                    }
                    Ok(None) => prob.start = at,
                }
            }
        }
        let target = norm.invert(target_n);
        let sol = match solved {
            Ok(Solved::Done(sol)) => sol,
            Ok(Solved::Abandoned(r, _)) => return Ok(Attempt::Abandoned(r)),
            // an evaluation abandoned by the run's control is not a failed point
            Err(_) if self.control.stop_reason().is_some() => {
                return Ok(Attempt::Abandoned(self.control.stop_reason().expect("set")))
            }
            Err(e) if is_point_error(&e) => {
                let mut p = error_point(&e, start, t0.elapsed().as_secs_f64());
                (p.target, p.target_normalized) = (target, target_n);
                return Ok(Attempt::Point(p, [f64::NAN; 2]));
            }
            Err(e) => return Err(e),
        };
        let f = match prob.values(&sol.x) {
            Ok(f) => f,
            Err(_) if self.control.stop_reason().is_some() => {
                return Ok(Attempt::Abandoned(self.control.stop_reason().expect("set")))
            }
            Err(e) => {
                let mut p = error_point(&Error::Eval(e), &sol.x, t0.elapsed().as_secs_f64());
                (p.target, p.target_normalized) = (target, target_n);
                p.iterations = sol.iterations;
                return Ok(Attempt::Point(p, [f64::NAN; 2]));
            }
        };
        self.last_solution = prob
            .last_evaluation()
            .filter(|(u, _)| *u == sol.x.as_slice())
            .map(|(u, e)| (u.to_vec(), e.clone()));
        let s = norm.apply(f);
        let point = ParetoPoint {
            j1: f[0],
            j2: f[1],
            target,
            target_normalized: target_n,
            along: 0,
            controls: sol.x.clone(),
            status: Some(sol.status),
            origin: Origin::Solved,
            note: (!sol.status.is_success()).then(|| sol.message.clone()),
            iterations: projection_iterations + sol.iterations,
            sample_passes: prob.passes(),
            pushes: 0,
            time_s: t0.elapsed().as_secs_f64(),
            limit_violation: prob.limit_report(&sol.x),
            class: None,
        };
        Ok(Attempt::Point(point, s))
    }

    /// Move `prob.start` onto the hard limit rows when it is outside them (`min ½|u − u₀|²`,
    /// [`LimitProjection`]; `prob` in `worst` mode): the projection's iterations when it
    /// moved the start, `None` when the start was inside or the projection failed, `Err` when
    /// the run's control abandoned it.
    fn project_start(
        solver: SolverKind,
        control: &RunControl,
        prob: &mut ReferencePointProblem<'_>,
        settings: &SolverSettings,
        caps: Caps,
        observer: &mut dyn Observer,
    ) -> Result<Option<usize>, StopReason> {
        let at = prob.start.clone();
        if !LimitProjection::outside(prob, &at, 1e-9) {
            return Ok(None);
        }
        let mut proj = LimitProjection {
            problem: prob,
            u0: at.clone(),
        };
        let warm = WarmStart::primal(at);
        match capped_solve(
            solver,
            settings,
            caps,
            &mut proj,
            Some(&warm),
            control,
            observer,
        ) {
            Ok(Solved::Done(sol)) if sol.status.is_success() => {
                prob.start = sol.x;
                Ok(Some(sol.iterations))
            }
            Ok(Solved::Abandoned(r, _)) => Err(r),
            _ => Ok(None),
        }
    }

    /// Solve for `target_n`, pushing it away along `-normal` while it is reachable.
    fn solve_unreachable(
        &mut self,
        state: &FrontState,
        target_n: [f64; 2],
        normal: [f64; 2],
        start: &[f64],
        alternative: Option<(Vec<f64>, f64)>,
        observer: &mut dyn Observer,
    ) -> Result<Attempt, Error> {
        self.solve_or_reach(state, target_n, normal, start, alternative, observer)?
            .map_err(|_| every_target_reachable())
    }

    /// [`FrontDriver::solve_unreachable`], with the last solution (which reached its target)
    /// as `Err` when every target up to [`MAX_PUSHES`] pushes was reachable.
    fn solve_or_reach(
        &mut self,
        state: &FrontState,
        mut target_n: [f64; 2],
        normal: [f64; 2],
        start: &[f64],
        mut alternative: Option<(Vec<f64>, f64)>,
        observer: &mut dyn Observer,
    ) -> Result<Result<Attempt, ParetoPoint>, Error> {
        let h2 = state.settings.step_away;
        let t0 = Instant::now();
        let mut last = None;
        for pushes in 0..MAX_PUSHES {
            // the alternative start is for the first target only
            let alt = alternative.take();
            let (mut p, s) = match self.solve_target_from(state, target_n, start, alt, observer)? {
                Attempt::Point(p, s) => (p, s),
                abandoned => return Ok(Ok(abandoned)),
            };
            let dist = ((s[0] - target_n[0]).powi(2) + (s[1] - target_n[1]).powi(2)).sqrt();
            p.pushes = pushes;
            p.time_s = t0.elapsed().as_secs_f64();
            if dist > state.settings.reachable_tol || !p.solved() {
                return Ok(Ok(Attempt::Point(p, s)));
            }
            last = Some(p);
            target_n = [target_n[0] - h2 * normal[0], target_n[1] - h2 * normal[1]];
        }
        Ok(Err(last.expect("at least one push")))
    }

    /// Solve from `start`, and if that fails from `fallback` (when it differs).
    fn solve_with_retry(
        &mut self,
        state: &FrontState,
        target_n: [f64; 2],
        normal: [f64; 2],
        start: WalkStart,
        fallback: &[f64],
        observer: &mut dyn Observer,
    ) -> Result<Attempt, Error> {
        let WalkStart { u, alternative } = start;
        let first = self.solve_unreachable(state, target_n, normal, &u, alternative, observer)?;
        match &first {
            Attempt::Point(p, _) if !p.solved() && u != fallback => {
                let second =
                    self.solve_unreachable(state, target_n, normal, fallback, None, observer)?;
                match second {
                    Attempt::Point(mut q, s) if !q.solved() => {
                        q.note = Some(format!(
                            "{}; from the extrapolated start: {}",
                            q.outcome(),
                            p.outcome()
                        ));
                        Ok(Attempt::Point(q, s))
                    }
                    other => Ok(other),
                }
            }
            _ => Ok(first),
        }
    }

    /// Compute (or continue) the front. `observer` sees every stage, and saves the state
    /// after every finished or failed point. Stops at `settings.points` points, the ends of
    /// the front in both directions, or a stop of the run's control (then `state.stop` says
    /// why and nothing of the abandoned solve is kept).
    pub(crate) fn run(
        &mut self,
        state: &mut FrontState,
        observer: &mut dyn Observer,
    ) -> Result<(), Error> {
        let t_run = Instant::now();
        let total_before = state.timing.total_s;
        let settings = state.settings.clone();
        state.stop = None;
        let finish = |state: &mut FrontState| {
            state.timing.total_s = total_before + t_run.elapsed().as_secs_f64();
            let n = state.points.len().max(1) as f64;
            state.timing.per_point_s = state.points.iter().map(|p| p.time_s).sum::<f64>() / n;
        };
        let stage = |state: &FrontState, label: String| Stage {
            kind: StageKind::ReferencePoint,
            k: state.points.len() + 1,
            of: settings.points,
            unit: state.points.len(),
            units: settings.points,
            label,
        };
        let line = |state: &FrontState, p: &ParetoPoint, extra: &str| {
            format!(
                "point {:>3}/{} along {:>+3}: J1 {:.6} J2 {:.6e}, {} iter, {:.2} s{}{extra}",
                state.points.len(),
                settings.points,
                p.along,
                p.j1,
                p.j2,
                p.iterations,
                p.time_s,
                if p.pushes > 0 {
                    format!(", {} pushes", p.pushes)
                } else {
                    String::new()
                },
            )
        };
        if state.points.is_empty() {
            let diag = [std::f64::consts::FRAC_1_SQRT_2; 2];
            let mut restarts = 0;
            let p = loop {
                let norm = state.normalization;
                let s_det = norm.apply([state.deterministic.j1, state.deterministic.j2]);
                let t0 = [
                    s_det[0] - settings.step_away * diag[0],
                    s_det[1] - settings.step_away * diag[1],
                ];
                let start = state.deterministic.controls.clone();
                observer.begin(&stage(state, "first point".into()));
                match self.solve_or_reach(state, t0, diag, &start, None, observer)? {
                    Ok(Attempt::Point(p, _)) => break p,
                    Ok(Attempt::Abandoned(r)) => {
                        state.stop = Some(r);
                        finish(state);
                        return Ok(());
                    }
                    // every target near the start was reachable: the start is dominated
                    // (a deterministic point of a restricted problem, a poor local optimum);
                    // the walk starts again from the last solution, which dominates it
                    Err(p) if restarts < MAX_RESTARTS => {
                        restarts += 1;
                        observer.end(&format!(
                            "the start J1 {:.6} J2 {:.6e} is dominated (every target near it \
                             was reachable): the walk starts again from J1 {:.6} J2 {:.6e}",
                            state.deterministic.j1, state.deterministic.j2, p.j1, p.j2
                        ));
                        state.restart_from(ObjectivePoint {
                            j1: p.j1,
                            j2: p.j2,
                            controls: p.controls,
                        })?;
                    }
                    Err(_) => return Err(every_target_reachable()),
                }
            };
            if !p.solved() {
                observer.end(&format!(
                    "point 1/{} failed: {}",
                    settings.points,
                    p.outcome()
                ));
                state.failed.push(p);
                state.directions_done = [true, true];
                state.complete = false;
                finish(state);
                observer.save(state)?;
                return Ok(());
            }
            state.points.push(p);
            finish(state);
            observer.end(&line(state, state.points.last().unwrap(), ""));
            observer.save(state)?;
        }
        let norm = state.normalization;
        // Walk towards more effort up to half the budget, then towards less effort, then give
        // what is left to the first direction again (if the second one ended early).
        let first_budget = settings.points.saturating_sub(1).div_ceil(2) + 1;
        for (d, budget) in [
            (0usize, first_budget),
            (1, settings.points),
            (0, settings.points),
        ] {
            let dir = if d == 0 { 1i32 } else { -1 };
            while !state.directions_done[d] && state.points.len() < budget {
                let prev = state.tip(dir).expect("the first point exists").clone();
                let s_prev = norm.apply([prev.j1, prev.j2]);
                let alpha = [
                    s_prev[0] - prev.target_normalized[0],
                    s_prev[1] - prev.target_normalized[1],
                ];
                let len = alpha[0].hypot(alpha[1]);
                if !(len > 0.0) {
                    state.directions_done[d] = true;
                    break;
                }
                let n = [alpha[0] / len, alpha[1] / len];
                // unit tangent: towards more effort (J1 up, J2 down) for dir = +1
                let t = if dir > 0 {
                    [n[1], -n[0]]
                } else {
                    [-n[1], n[0]]
                };
                let target = [
                    s_prev[0] + settings.step_along * t[0] - settings.step_away * n[0],
                    s_prev[1] + settings.step_along * t[1] - settings.step_away * n[1],
                ];
                // Extrapolation along the front: with evenly spaced points, the polynomial
                // through the last controls starts the solve much closer than u_i. Where the
                // path of the solutions bends (towards the high-effort end) it can start
                // further from the target than u_i itself: then the solve starts from the
                // sensitivity predictor (a Gauss–Newton step from u_i) instead.
                let start = match self.extrapolate(state, &prev, dir) {
                    Some(u) => WalkStart {
                        u,
                        alternative: self.newton_start(&prev.controls, norm, target),
                    },
                    None => WalkStart {
                        u: prev.controls.clone(),
                        alternative: None,
                    },
                };
                let label = format!(
                    "along {:+}, target ({:.4}, {:.4})",
                    prev.along + dir,
                    target[0],
                    target[1]
                );
                observer.begin(&stage(state, label));
                let attempt =
                    self.solve_with_retry(state, target, n, start, &prev.controls, observer)?;
                let (mut p, s) = match attempt {
                    Attempt::Point(p, s) => (p, s),
                    Attempt::Abandoned(r) => {
                        state.stop = Some(r);
                        finish(state);
                        return Ok(());
                    }
                };
                p.along = prev.along + dir;
                let moved = (s[0] - s_prev[0]) * t[0] + (s[1] - s_prev[1]) * t[1];
                let valid = p.solved() && s[0] >= 0.0 && s[1] >= 0.0;
                if !valid {
                    // A failed point ends its direction; the other direction goes on.
                    let why = if p.solved() {
                        "negative objectives".to_string()
                    } else {
                        p.outcome()
                    };
                    observer.end(&format!(
                        "point along {:+} failed: {why}; the walk towards {} effort ends",
                        p.along,
                        if dir > 0 { "more" } else { "less" }
                    ));
                    p.note = Some(why);
                    state.failed.push(p);
                    state.directions_done[d] = true;
                    finish(state);
                    observer.save(state)?;
                    break;
                }
                if moved < 0.2 * settings.step_along {
                    // no progress along the front: its end in this direction
                    observer.end(&format!(
                        "the front ends towards {} effort (along {:+})",
                        if dir > 0 { "more" } else { "less" },
                        prev.along
                    ));
                    state.directions_done[d] = true;
                    finish(state);
                    observer.save(state)?;
                    break;
                }
                let along = p.along;
                if let Some([lo, hi]) = self.until {
                    if (dir > 0 && s[0] > hi) || (dir < 0 && s[0] < lo) {
                        state.directions_done[d] = true;
                    }
                }
                state.points.push(p);
                state.points.sort_by_key(|p| p.along);
                finish(state);
                let added = state.points.iter().find(|q| q.along == along).unwrap();
                observer.end(&line(state, added, ""));
                observer.save(state)?;
            }
        }
        state.complete =
            state.points.len() >= settings.points || state.directions_done.iter().all(|d| *d);
        finish(state);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::moo::control::Silent;
    use crate::moo::state::ObjectivePoint;
    use crate::objectives::Measure;
    use crate::objectives::{Evaluation, Level, SampleError};

    /// Two controls, `E = ½|u|²`, `Y = |u − (2, 2)|²`: the front is `u = t (2, 2)`. Beyond
    /// `E > 3` the "simulation" returns NaN (as a diverging integrator would), which the
    /// solver driver turns into an error of the solve.
    struct Toy;

    impl UncertainObjectives for Toy {
        fn num_controls(&self) -> usize {
            2
        }
        fn num_samples(&self) -> usize {
            1
        }
        fn step(&self) -> f64 {
            1.0
        }
        fn measure(&self) -> Measure {
            Measure::Mean
        }
        fn set_measure(&mut self, _m: Measure) {}
        fn evaluate(
            &mut self,
            u: &[f64],
            level: Level,
            out: &mut Evaluation,
        ) -> Result<(), SampleError> {
            out.level = level;
            out.effort = 0.5 * (u[0] * u[0] + u[1] * u[1]);
            out.miss = (u[0] - 2.0).powi(2) + (u[1] - 2.0).powi(2);
            if out.effort > 3.0 {
                out.miss = f64::NAN;
            }
            for j in 0..2 {
                out.grad_effort[j] = u[j];
                out.grad_miss[j] = 2.0 * (u[j] - 2.0);
            }
            out.gn_miss.fill(0.0);
            out.gn_miss[(0, 0)] = 2.0;
            out.gn_miss[(1, 1)] = 2.0;
            Ok(())
        }
        fn evaluate_weighted(
            &mut self,
            u: &[f64],
            level: Level,
            _w: &[f64],
            out: &mut Evaluation,
        ) -> Result<(), SampleError> {
            self.evaluate(u, level, out)
        }
        fn coefficients(&self) -> &[f64] {
            &[]
        }
        fn last_stats(&self) -> crate::objectives::SweepStats {
            crate::objectives::SweepStats::default()
        }
        /// The toy's one "sample" ends in the state `q = u` at rest.
        fn check_samples(&mut self, u: &[f64]) -> Vec<crate::objectives::SampleReport> {
            vec![crate::objectives::SampleReport {
                sample: 0,
                params: Vec::new(),
                result: Ok(()),
                continued: false,
                stats: Default::default(),
                q_final: u.to_vec(),
                qdot_final: vec![0.0; u.len()],
            }]
        }
    }

    fn start() -> FrontState {
        let settings = ParetoSettings {
            points: 1000,
            ..Default::default()
        };
        let det = ObjectivePoint {
            j1: 1.0,
            j2: 2.0,
            controls: vec![1.0, 1.0],
        };
        FrontState::new("toy", SolverKind::Ipopt, 1, settings, det, 0.0).unwrap()
    }

    #[test]
    fn a_failed_point_ends_its_direction_and_the_other_goes_on() {
        let mut toy = Toy;
        let mut driver = FrontDriver::new(&mut toy, SolverKind::Ipopt, SolverSettings::default());
        let mut state = start();
        driver.run(&mut state, &mut Silent).unwrap();
        assert!(state.complete && state.directions_done == [true, true]);
        let (lo, hi) = (
            state.points.first().unwrap().along,
            state.points.last().unwrap().along,
        );
        assert!(lo < -3 && hi > 3, "both directions walked: {lo}..{hi}");
        // towards more effort the walk ended at the failure, which is recorded with its
        // cause; no point beyond E = 3
        assert!(state.points.iter().all(|p| p.j1 <= 3.0 && p.solved()));
        let f = state
            .failed
            .iter()
            .find(|p| p.along > 0)
            .expect("a failed point");
        assert!(!f.solved(), "{f:?}");
        assert!(
            f.note.as_deref().unwrap_or("").contains("non-finite"),
            "{f:?}"
        );
        // a resumed run does not retry the ended directions (before: the same error at once)
        let saved = state.clone();
        let mut state =
            serde_json::from_str::<FrontState>(&serde_json::to_string(&saved).unwrap()).unwrap();
        state.settings.points = 2000;
        driver.run(&mut state, &mut Silent).unwrap();
        assert_eq!(state.points, saved.points);
    }
}
