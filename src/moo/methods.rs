//! Front methods on the same sampled objectives: the paper's reference-point walk
//! ([`super::front`]), the weighted sum, the epsilon-constraint method, normal boundary
//! intersection (Das–Dennis) and NSGA-II.
//!
//! The three classical scalarizations compute the part of the front inside a **region**
//! `Ĵ₁ ∈ [e_lo, e_hi] · Ĵ₁(u_det)` (the problem's own individual minima are useless here:
//! `min Ĵ₁` is `u = 0`, whose miss is about 400 times the deterministic one on the arm). The region's
//! **anchors** are its individual minima, by two epsilon-constraint solves
//! (`A = argmin s₂ s.t. s₁ ≤ e_lo`, `B = argmin s₂ s.t. s₁ ≤ e_hi`); with them the objectives
//! are scaled once more, `z = (s − U)/R`, `U = (s₁(A), s₂(B))` (utopia), `R = (s₁(B) − s₁(A),
//! s₂(A) − s₂(B))`, so that `z(A) = (0, 1)` and `z(B) = (1, 0)`. For `i = 0 … n−1`, `βᵢ = i/(n−1)`:
//!
//! ```text
//!   epsilon-constraint  min s₂  s.t. z₁ ≤ βᵢ
//!   NBI                 max t   s.t. z(u) = (βᵢ, 1 − βᵢ) − t (1, 1)/√2   (Das–Dennis in 2-D:
//!                       the CHIM is the segment AB, its quasi-normal −Φe ∝ −(1, 1))
//!   weighted sum        min w(φᵢ)·z,  w(φ) = (cos φ, sin φ),  φᵢ from φ_A to φ_B evenly,
//!                       φ_X = atan2(1, λ_X), λ_X = −∇s₂·∇s₁/|∇s₁|² the trade-off at anchor X
//!                       (the weight supporting the front there)
//! ```
//!
//! Each solve is warm-started from the previous point (secant predictor `2uᵢ − uᵢ₋₁`), capped
//! ([`super::control`]), and on failure (or a jump to another basin) solved again from the
//! previous point, then from the solution of a reference-point problem aimed at the same part
//! of the front (target `b` for NBI, `(ε, s₂(B))` for the epsilon-constraint, `s_prev − w/|w|`
//! for the weighted sum). A scalarization that still fails is recorded in
//! [`FrontState::failed`] with its status and why; dominated points are moved there too, so
//! every method returns non-dominated points only. NSGA-II runs on the same controls and
//! samples without derivatives, in a box around the deterministic controls, and returns at
//! most `points` members of its first front (thinned by crowding distance).
//!
//! Every method saves its state after each finished stage (anchor, point, generation) and can
//! resume from it ([`MethodProgress`]) with the same points as an uninterrupted run.
//!
//! `ParetoPoint::target` holds, per method: reference point: the target; weighted sum: the
//! weights `w` in `z`; epsilon-constraint: `(ε, 0)` in objective units of `Ĵ₁`; NBI: the base
//! point `b` in objective units; NSGA-II: the point itself.

use std::time::Instant;

use super::control::{
    capped_solve, is_point_error, with_limit_barrier, Observer, Solved, Stage, StageKind,
};
use super::front::Attempt;
use super::indicators::non_dominated;
use super::nsga2::{thin, Nsga2};
use super::scalarize::{Scalarization, ScalarizedProblem};
use super::state::{
    error_point, indicators_of, FrontMethod, FrontQuality, FrontState, MethodProgress, Origin,
};
use super::{FrontDriver, HessianChoice, ParetoPoint, ReferencePointProblem};
pub(crate) use crate::config::MethodSettings;
use crate::error::Error;
use crate::nlp::WarmStart;
use crate::objectives::cache::EvalCache;
use crate::objectives::Level;
use crate::objectives::UncertainObjectives;

/// The scalarizations' geometry from the anchors `A`, `B` (normalized): utopia `U`, range
/// `R` and, for the weighted sum, the weight angles at the anchors.
#[derive(Debug, Clone, Copy)]
struct Geometry {
    utopia: [f64; 2],
    range: [f64; 2],
    phi: [f64; 2],
}

impl Geometry {
    fn point(&self, z: [f64; 2]) -> [f64; 2] {
        [
            self.utopia[0] + z[0] * self.range[0],
            self.utopia[1] + z[1] * self.range[1],
        ]
    }

    /// The `i`-th of `n` scalarizations of `method`.
    fn scalarization(&self, method: FrontMethod, i: usize, n: usize) -> Scalarization {
        let beta = i as f64 / (n - 1) as f64;
        match method {
            FrontMethod::EpsilonConstraint => Scalarization::EpsilonConstraint {
                eps: self.point([beta, 0.0])[0],
            },
            FrontMethod::Nbi => Scalarization::Nbi {
                base: self.point([beta, 1.0 - beta]),
                normal: [
                    -self.range[0] * std::f64::consts::FRAC_1_SQRT_2,
                    -self.range[1] * std::f64::consts::FRAC_1_SQRT_2,
                ],
            },
            _ => {
                let phi = self.phi[0] + beta * (self.phi[1] - self.phi[0]);
                // min w_z·z = (w_z,1/R₁) s₁ + (w_z,2/R₂) s₂ + const
                let w = [phi.cos() / self.range[0], phi.sin() / self.range[1]];
                let sum = w[0] + w[1];
                Scalarization::WeightedSum {
                    w: [w[0] / sum, w[1] / sum],
                }
            }
        }
    }
}

/// A scalarization in words, for notes and progress lines.
fn describe(kind: Scalarization) -> String {
    match kind {
        Scalarization::WeightedSum { w } => format!("weights ({:.4}, {:.4})", w[0], w[1]),
        Scalarization::EpsilonConstraint { eps } => format!("ε = {eps:.5}"),
        Scalarization::Nbi { base, .. } => format!("base ({:.4}, {:.4})", base[0], base[1]),
    }
}

/// Runs any [`FrontMethod`] over a sampled objective.
pub(crate) struct MethodDriver<'o> {
    pub front: FrontDriver<'o>,
    pub settings: MethodSettings,
}

impl<'o> MethodDriver<'o> {
    pub(crate) fn new(front: FrontDriver<'o>, settings: MethodSettings) -> Self {
        MethodDriver { front, settings }
    }

    fn objectives(&mut self) -> &mut dyn UncertainObjectives {
        self.front.objectives
    }

    /// Solve one scalarization from each of `starts` in turn (capped) until `accept`s a
    /// point, and return the best (with notes on every failed try). With the Gauss–Newton
    /// Hessian every start is tried first with it (at most [`GAUSS_NEWTON_ITERATIONS`]
    /// iterations), then, if none of these solves converged, every start again with
    /// quasi-Newton: Gauss–Newton drops the
    /// residuals' curvature, which is harmless where the miss is small (the arm) and makes the
    /// solver cycle near the solution where it is not (the cart-pole). `Err` when the run's
    /// control stopped it.
    fn solve_from(
        &mut self,
        state: &FrontState,
        kind: Scalarization,
        starts: &[(&str, Vec<f64>)],
        accept: &dyn Fn(&ParetoPoint) -> bool,
        observer: &mut dyn Observer,
    ) -> Result<Result<(ParetoPoint, Vec<String>), super::StopReason>, Error> {
        let norm = state.normalization;
        let mut hessians = vec![(HessianChoice::QuasiNewton, usize::MAX)];
        if state.settings.hessian == HessianChoice::GaussNewton {
            hessians.insert(0, (HessianChoice::GaussNewton, GAUSS_NEWTON_ITERATIONS));
        }
        let mut best: Option<ParetoPoint> = None;
        let mut notes = Vec::new();
        for (hessian, cap) in hessians {
            if best.as_ref().is_some_and(|b| b.solved()) {
                // A Gauss–Newton solve converged (only farther than `accept` wants): the
                // quasi-Newton round is for failed solves, and from the same starts it lands
                // in the same local solutions at many times the cost.
                break;
            }
            for (name, start) in starts {
                let p = match self.solve_with(state, kind, start, hessian, cap, observer)? {
                    Attempt::Point(p, _) => p,
                    Attempt::Abandoned(r) => return Ok(Err(r)),
                };
                if !p.solved() {
                    let h = match hessian {
                        HessianChoice::GaussNewton => "Gauss–Newton",
                        HessianChoice::QuasiNewton => "quasi-Newton",
                    };
                    notes.push(format!("from {name} ({h}): {}", p.outcome()));
                }
                let b = match best.take() {
                    None => p,
                    Some(b) => better_of(kind, norm, b, p),
                };
                if accept(&b) {
                    return Ok(Ok((b, notes)));
                }
                best = Some(b);
            }
        }
        Ok(Ok((best.expect("at least one start"), notes)))
    }

    fn solve_with(
        &mut self,
        state: &FrontState,
        kind: Scalarization,
        start: &[f64],
        hessian: HessianChoice,
        max_iter: usize,
        observer: &mut dyn Observer,
    ) -> Result<Attempt, Error> {
        let t0 = Instant::now();
        let functions = self.front.functions;
        let bounds = self.front.control_bounds.clone();
        let norm = state.normalization;
        let target = match kind {
            Scalarization::WeightedSum { w } => w,
            Scalarization::EpsilonConstraint { eps } => [norm.invert([eps, 0.0])[0], 0.0],
            Scalarization::Nbi { base, .. } => norm.invert(base),
        };
        let target_n = match kind {
            Scalarization::WeightedSum { w } => w,
            Scalarization::EpsilonConstraint { eps } => [eps, 0.0],
            Scalarization::Nbi { base, .. } => base,
        };
        let control = self.front.control.clone();
        let failed = |e: &Error, u: &[f64]| {
            // an evaluation abandoned by the run's control is not a failed point
            if let Some(r) = control.stop_reason() {
                return Ok(Attempt::Abandoned(r));
            }
            let mut p = error_point(e, u, t0.elapsed().as_secs_f64());
            (p.target, p.target_normalized) = (target, target_n);
            Ok(Attempt::Point(p, [f64::NAN; 2]))
        };
        let mut eval = ReferencePointProblem::new(
            self.front.objectives,
            functions,
            norm,
            [0.0; 2],
            start.to_vec(),
            hessian,
        )
        .counting(self.front.control.passes.clone())
        .with_limits(state.settings.limits, state.settings.limit_tolerance);
        eval.bounds = bounds;
        let mut prob = match ScalarizedProblem::new(eval, kind) {
            Ok(p) => p,
            Err(e) => {
                return failed(
                    &Error::Eval(e.context("the start cannot be simulated")),
                    start,
                )
            }
        };
        let warm = WarmStart::primal(prob.start.clone());
        let settings = with_limit_barrier(&self.front.solver_settings, prob.eval.limit_rows() > 0);
        let sol = match capped_solve(
            self.front.solver,
            &settings,
            {
                let mut c = FrontDriver::caps(&state.settings);
                c.max_iter = c.max_iter.min(max_iter);
                c
            },
            &mut prob,
            Some(&warm),
            &self.front.control,
            observer,
        ) {
            Ok(Solved::Done(sol)) => sol,
            Ok(Solved::Abandoned(r, _)) => return Ok(Attempt::Abandoned(r)),
            Err(e) if is_point_error(&e) => return failed(&e, start),
            Err(e) => return Err(e),
        };
        let nu = start.len();
        let u = sol.x[..nu].to_vec();
        let f = match prob.eval.values(&u) {
            Ok(f) => f,
            Err(e) => return failed(&Error::Eval(e), &u),
        };
        let limit_violation = prob.eval.limit_report(&u);
        let p = ParetoPoint {
            j1: f[0],
            j2: f[1],
            target,
            target_normalized: target_n,
            along: 0,
            controls: u,
            status: Some(sol.status),
            origin: Origin::Solved,
            note: (!sol.status.is_success()).then(|| sol.message.clone()),
            iterations: sol.iterations,
            sample_passes: prob.eval.passes(),
            pushes: 0,
            time_s: t0.elapsed().as_secs_f64(),
            limit_violation,
            class: None,
        };
        Ok(Attempt::Point(p, norm.apply(f)))
    }

    /// `λ = −∇s₂·∇s₁/|∇s₁|²` at `u`: the trade-off (slope of the front) at a Pareto point.
    fn tradeoff(&mut self, state: &FrontState, u: &[f64]) -> Result<f64, Error> {
        let fs = self.front.functions;
        let norm = state.normalization;
        let mut cache = EvalCache::new(u.len()).counting(Some(self.front.control.passes.clone()));
        let control = self.front.control.clone();
        let e = cache
            .get(self.objectives(), u, Level::Gradient)
            .map_err(|e| {
                control
                    .stop_reason()
                    .map_or(Error::Sample(e), Error::Stopped)
            })?;
        let g = |i: usize, j: usize| {
            (fs[i].effort * e.grad_effort[j] + fs[i].miss * e.grad_miss[j]) / norm.scale[i]
        };
        let (mut dot, mut nn) = (0.0, 0.0);
        for j in 0..u.len() {
            dot += g(1, j) * g(0, j);
            nn += g(0, j) * g(0, j);
        }
        Ok(-dot / nn)
    }

    /// Compute (or continue) the front of `method` into `state` (which holds the
    /// deterministic point and, when resumed, what the saved run found). `observer` sees every
    /// stage and saves the state after each. On a stop of the run's control `state.stop`
    /// says why and the state can be resumed.
    pub(crate) fn run(
        &mut self,
        method: FrontMethod,
        state: &mut FrontState,
        observer: &mut dyn Observer,
    ) -> Result<(), Error> {
        state.settings.validate()?;
        self.settings.validate()?;
        state.method = method;
        if method != FrontMethod::ReferencePoint {
            state.method_settings = Some(self.settings.clone());
        }
        let t_run = Instant::now();
        let total_before = state.timing.total_s;
        let passes_before = self.front.control.passes.get();
        let result = match method {
            FrontMethod::ReferencePoint => self.front.run(state, observer),
            FrontMethod::Nsga2 => self.nsga2(state, observer),
            _ => self.scalarized(method, state, observer),
        };
        let passes = self.front.control.passes.get();
        for i in 0..3 {
            state.sample_passes[i] += passes[i] - passes_before[i];
        }
        if method != FrontMethod::ReferencePoint {
            state.timing.total_s = total_before + t_run.elapsed().as_secs_f64();
        }
        result?;
        if state.stop.is_some() {
            observer.save(state)?;
            return Ok(());
        }
        let mut discarded = state.failed.len();
        if method != FrontMethod::ReferencePoint {
            // Keep non-dominated points only; the others go to `failed` with the reason.
            let f: Vec<[f64; 2]> = state.points.iter().map(|p| [p.j1, p.j2]).collect();
            let keep = non_dominated(&f);
            let points = std::mem::take(&mut state.points);
            for (i, mut p) in points.into_iter().enumerate() {
                if keep.contains(&i) {
                    state.points.push(p);
                } else {
                    if method.is_scalarization() {
                        let by = keep
                            .iter()
                            .map(|&k| f[k])
                            .find(|q| q[0] <= p.j1 && q[1] <= p.j2)
                            .unwrap_or([f64::NAN; 2]);
                        p.note = Some(format!(
                            "dropped: the point (J1 {:.6}, J2 {:.6e}) is dominated by or equal \
                             to the point (J1 {:.6}, J2 {:.6e})",
                            p.j1, p.j2, by[0], by[1]
                        ));
                        state.failed.push(p);
                    }
                    discarded += 1;
                }
            }
            state.points.sort_by(|a, b| a.j1.total_cmp(&b.j1));
            for (i, p) in state.points.iter_mut().enumerate() {
                p.along = i as i32;
            }
            let n = state.points.len().max(1) as f64;
            state.timing.per_point_s = (state.timing.total_s - state.timing.deterministic_s) / n;
            state.complete = true;
        }
        let (anchors, region) = match &state.progress {
            Some(MethodProgress::Scalarization { anchors, .. }) if anchors.len() == 2 => {
                let a = |k: usize| state.normalization.apply([anchors[k].j1, anchors[k].j2]);
                (
                    Some([a(0), a(1)]),
                    state.method_settings.as_ref().map(|m| m.region),
                )
            }
            _ => (None, None),
        };
        state.quality = Some(FrontQuality {
            method,
            indicators: indicators_of(state),
            sample_passes: state.sample_passes,
            evaluations: state.sample_passes.iter().sum::<usize>(),
            discarded,
            anchors,
            region,
        });
        observer.save(state)?;
        Ok(())
    }

    /// A reference-point solve for `target` (normalized) from `start`.
    fn refpoint_start(
        &mut self,
        state: &FrontState,
        target: [f64; 2],
        start: &[f64],
        observer: &mut dyn Observer,
    ) -> Result<Attempt, Error> {
        self.front.solve_target(state, target, start, observer)
    }

    /// The guide front: the reference-point walk until it covers the region (or ends).
    fn guide(
        &mut self,
        state: &FrontState,
        units: usize,
        observer: &mut dyn Observer,
    ) -> Result<Result<Vec<ParetoPoint>, super::StopReason>, Error> {
        /// Shows the walk's stages as the guide stage of the method's run; saves nothing.
        struct Guide<'a> {
            inner: &'a mut dyn Observer,
            units: usize,
        }
        impl Observer for Guide<'_> {
            fn begin(&mut self, stage: &Stage) {
                self.inner.begin(&Stage {
                    kind: StageKind::Guide,
                    k: stage.k,
                    of: 0,
                    unit: 0,
                    units: self.units,
                    label: stage.label.clone(),
                })
            }
            fn tick(&mut self, iteration: usize, evaluations: usize) {
                self.inner.tick(iteration, evaluations)
            }
            fn end(&mut self, line: &str) {
                self.inner.end(&format!("guide {line}"))
            }
        }
        let mut g = state.clone();
        g.points.clear();
        g.failed.clear();
        g.directions_done = [false; 2];
        g.progress = None;
        g.settings.points = GUIDE_POINTS;
        self.front.until = Some(self.settings.region);
        let r = self.front.run(
            &mut g,
            &mut Guide {
                inner: observer,
                units,
            },
        );
        self.front.until = None;
        r?;
        Ok(match g.stop {
            Some(r) => Err(r),
            None => Ok(g.points),
        })
    }

    /// One anchor `argmin s₂ s.t. s₁ ≤ e`, the best of several capped solves (see the module
    /// docs); `Err` when the run was stopped.
    fn anchor(
        &mut self,
        state: &FrontState,
        e: f64,
        low: f64,
        guide: &[ParetoPoint],
        observer: &mut dyn Observer,
    ) -> Result<Result<ParetoPoint, super::StopReason>, Error> {
        let norm = state.normalization;
        let kind = Scalarization::EpsilonConstraint { eps: e };
        // Scaling u scales the effort quadratically: controls with s₁ = e exactly.
        let scaled = |u: &[f64], s1: f64| -> Vec<f64> {
            let a = (e / s1).sqrt();
            u.iter().map(|v| a * v).collect()
        };
        let s_det = norm.apply([state.deterministic.j1, state.deterministic.j2]);
        let u_det = state.deterministic.controls.clone();
        macro_rules! attempt {
            ($a:expr) => {
                match $a? {
                    Attempt::Point(p, _) => p,
                    Attempt::Abandoned(r) => return Ok(Err(r)),
                }
            };
        }
        let mut notes = Vec::new();
        // the guide point nearest to s₁ = e, or a reference-point solve aimed at (e, low)
        let near = match guide.iter().min_by(|a, b| {
            let d = |p: &ParetoPoint| (norm.apply([p.j1, p.j2])[0] - e).abs();
            d(a).total_cmp(&d(b))
        }) {
            Some(g) => g.clone(),
            None => {
                let r = attempt!(self.refpoint_start(
                    state,
                    [e, low],
                    &scaled(&u_det, s_det[0]),
                    observer
                ));
                if !r.solved() {
                    notes.push(format!("reference-point start: {}", r.outcome()));
                }
                r
            }
        };
        // the ε-constraint from the nearest Pareto point scaled onto s₁ = e (feasible, near
        // the front), from the point itself, from the scaled deterministic controls
        let mut starts = Vec::new();
        if near.solved() {
            let s1 = norm.apply([near.j1, near.j2])[0];
            starts.push((
                "the nearest reference point scaled onto the bound",
                scaled(&near.controls, s1),
            ));
            starts.push(("the nearest reference point", near.controls.clone()));
        }
        starts.push((
            "the scaled deterministic controls",
            scaled(&u_det, s_det[0]),
        ));
        // A solve is accepted as the anchor only if it is no worse than the nearest Pareto
        // point (up to 10 % and 1e-3 normalized, since that point sits near, not on, the bound):
        // in a chaotic system a start slightly off the front can end in a far worse local
        // minimum of s₂.
        let s_near = norm.apply([near.j1, near.j2]);
        let bar = if near.solved() {
            1.1 * s_near[1] + 1e-3
        } else {
            f64::INFINITY
        };
        let good = |p: &ParetoPoint| p.solved() && norm.apply([p.j1, p.j2])[1] <= bar;
        let (best, more) = match self.solve_from(state, kind, &starts, &good, observer)? {
            Ok(x) => x,
            Err(r) => return Ok(Err(r)),
        };
        notes.extend(more);
        let mut best = best;
        if best.solved() && !good(&best) {
            notes.push(format!(
                "the best solve (J1 {:.6}, J2 {:.6e}) is worse than the nearest reference point",
                best.j1, best.j2
            ));
        }
        if !good(&best) && near.solved() && s_near[0] <= e * 1.01 {
            // The nearest reference point is a Pareto point near J1 = e: it stands in.
            let mut p = near;
            p.origin = Origin::Fallback;
            p.note = Some(format!(
                "the ε-constraint anchor ε = {e} failed or was worse ({}); the reference point with J1 {:.6} \
                 stands in",
                notes.join("; "),
                p.j1
            ));
            return Ok(Ok(p));
        }
        if !best.solved() {
            best.note = Some(notes.join("; "));
        }
        Ok(Ok(best))
    }

    /// Anchors, then `n` scalarized solves (resuming from `state.progress`).
    fn scalarized(
        &mut self,
        method: FrontMethod,
        state: &mut FrontState,
        observer: &mut dyn Observer,
    ) -> Result<(), Error> {
        let n = state.settings.points;
        if n < 2 {
            return Err(Error::InvalidOption {
                name: "points".into(),
                reason: format!("{method} needs at least 2 points (got {n})"),
            });
        }
        let [e_lo, e_hi] = self.settings.region;
        let norm = state.normalization;
        let (guide, mut anchors, attempts) = match state.progress.take() {
            Some(MethodProgress::Scalarization {
                guide,
                anchors,
                attempts,
            }) => (guide, anchors, attempts),
            Some(MethodProgress::Nsga2(_)) => {
                return Err(Error::InvalidProblem(
                    "the saved front is an NSGA-II run, not a scalarization".into(),
                ))
            }
            None => (Vec::new(), Vec::new(), 0),
        };
        let units = n + 3;
        let guide = if guide.is_empty() && anchors.len() < 2 {
            match self.guide(state, units, observer)? {
                Ok(g) => g,
                Err(r) => {
                    state.stop = Some(r);
                    return Ok(());
                }
            }
        } else {
            guide
        };
        let guide_s: Vec<[f64; 2]> = guide.iter().map(|p| norm.apply([p.j1, p.j2])).collect();
        // a target far below the front: s₂ of the deterministic point minus 1 in the normalized
        // units (the front's s₂ is about 1 there)
        let low = norm.apply([state.deterministic.j1, state.deterministic.j2])[1] - 1.0;
        while anchors.len() < 2 {
            let k = anchors.len();
            let e = [e_lo, e_hi][k];
            observer.begin(&Stage {
                kind: StageKind::Anchor,
                k: k + 1,
                of: 2,
                unit: k + 1,
                units,
                label: format!("J1 ≤ {e} J1_det"),
            });
            let t0 = Instant::now();
            let p = match self.anchor(state, e, low, &guide, observer)? {
                Ok(p) => p,
                Err(r) => {
                    state.progress = Some(MethodProgress::Scalarization {
                        guide: guide.clone(),
                        anchors,
                        attempts,
                    });
                    state.stop = Some(r);
                    return Ok(());
                }
            };
            if !p.solved() {
                let why = format!(
                    "the anchor for J1 ≤ {e} J1_det failed: {}; try another region \
                     (--region lo,hi)",
                    p.outcome()
                );
                observer.end(&why);
                let mut p = p;
                p.note = Some(why.clone());
                state.failed.push(p);
                state.progress = Some(MethodProgress::Scalarization {
                    guide: guide.clone(),
                    anchors,
                    attempts,
                });
                observer.save(state)?;
                return Err(Error::InvalidProblem(why));
            }
            observer.end(&format!(
                "anchor {}/2 (J1 ≤ {e} J1_det): J1 {:.6} J2 {:.6e}, {}{}, {:.2} s",
                k + 1,
                p.j1,
                p.j2,
                p.outcome(),
                if p.origin == Origin::Fallback {
                    " (fallback)"
                } else {
                    ""
                },
                t0.elapsed().as_secs_f64()
            ));
            anchors.push(p);
            state.progress = Some(MethodProgress::Scalarization {
                guide: guide.clone(),
                anchors: anchors.clone(),
                attempts,
            });
            observer.save(state)?;
        }
        let (pa, pb) = (anchors[0].clone(), anchors[1].clone());
        let sa = norm.apply([pa.j1, pa.j2]);
        let sb = norm.apply([pb.j1, pb.j2]);
        let range = [sb[0] - sa[0], sa[1] - sb[1]];
        if !(range[0] > 0.0 && range[1] > 0.0) {
            state.progress = Some(MethodProgress::Scalarization {
                guide: guide.clone(),
                anchors,
                attempts,
            });
            return Err(Error::InvalidProblem(format!(
                "the anchors {sa:?}, {sb:?} do not span a front (the objectives do not conflict \
                 in this region)"
            )));
        }
        let phi = if method == FrontMethod::WeightedSum {
            // weights in z: w_z = (cos φ, sin φ) ∝ (λ R₁, R₂) with λ the trade-off in s.
            let la = self.tradeoff(state, &pa.controls)?;
            let lb = self.tradeoff(state, &pb.controls)?;
            [
                (range[1]).atan2(la * range[0]),
                (range[1]).atan2(lb * range[0]),
            ]
        } else {
            [0.0, 0.0]
        };
        let geo = Geometry {
            utopia: [sa[0], sb[1]],
            range,
            phi,
        };
        // The walk so far: the controls of the anchor A and of every solved point in order
        // (secant predictor), and the last attempt (jump check).
        let mut solved: Vec<(usize, Vec<f64>)> = state
            .points
            .iter()
            .filter(|p| (p.along as usize) < attempts)
            .map(|p| (p.along as usize, p.controls.clone()))
            .collect();
        solved.sort_by_key(|(i, _)| *i);
        let mut walk: Vec<Vec<f64>> = vec![pa.controls.clone()];
        walk.extend(solved.into_iter().map(|(_, u)| u));
        let last_attempt = |state: &FrontState, i: usize| -> Option<ParetoPoint> {
            state
                .points
                .iter()
                .chain(&state.failed)
                .find(|p| p.along as usize + 1 == i && p.origin == Origin::Solved)
                .cloned()
        };
        for i in attempts..n {
            let kind = geo.scalarization(method, i, n);
            observer.begin(&Stage {
                kind: StageKind::Scalarization,
                k: i + 1,
                of: n,
                unit: i + 3,
                units,
                label: describe(kind),
            });
            let t0 = Instant::now();
            let last = walk.last().unwrap().clone();
            let start: Vec<f64> = match walk.len() {
                1 => last.clone(),
                k => last
                    .iter()
                    .zip(&walk[k - 2])
                    .map(|(a, b)| 2.0 * a - b)
                    .collect(),
            };
            // A local solver can jump to another basin of this non-convex problem: a point
            // farther than 3 expected steps (in z) from its predecessor is not accepted at
            // once; the starts are the secant predictor, the predecessor and the point of the
            // guide front nearest to where this scalarization should land.
            let previous = last_attempt(state, i);
            let is_far = |p: &ParetoPoint| match &previous {
                Some(q) if q.solved() && p.solved() => {
                    let (a, b) = (norm.apply([p.j1, p.j2]), norm.apply([q.j1, q.j2]));
                    let dz = ((a[0] - b[0]) / range[0]).hypot((a[1] - b[1]) / range[1]);
                    dz > 3.0 * std::f64::consts::SQRT_2 / (n - 1) as f64
                }
                _ => false,
            };
            let mut starts = vec![("the secant predictor", start.clone())];
            if last != start {
                starts.push(("the previous point", last.clone()));
            }
            if !guide.is_empty() {
                starts.push((
                    "the nearest guide point",
                    guide[nearest_guide(kind, &guide_s)].controls.clone(),
                ));
            }
            let accept = |p: &ParetoPoint| p.solved() && !is_far(p);
            let (mut p, notes) = match self.solve_from(state, kind, &starts, &accept, observer)? {
                Ok(x) => x,
                Err(r) => {
                    state.progress = Some(MethodProgress::Scalarization {
                        guide: guide.clone(),
                        anchors,
                        attempts: i,
                    });
                    state.stop = Some(r);
                    return Ok(());
                }
            };
            p.along = i as i32;
            p.time_s = t0.elapsed().as_secs_f64();
            if p.solved() {
                walk.push(p.controls.clone());
                observer.end(&format!(
                    "point {:>3}/{n} ({}): J1 {:.6} J2 {:.6e}, {} iter, {:.2} s",
                    i + 1,
                    describe(kind),
                    p.j1,
                    p.j2,
                    p.iterations,
                    p.time_s
                ));
                state.points.push(p);
            } else {
                let why = format!("{} failed: {}", describe(kind), notes.join("; "));
                observer.end(&format!("point {:>3}/{n} {why}", i + 1));
                p.note = Some(why);
                state.failed.push(p);
            }
            state.progress = Some(MethodProgress::Scalarization {
                guide: guide.clone(),
                anchors: anchors.clone(),
                attempts: i + 1,
            });
            observer.save(state)?;
        }
        Ok(())
    }

    /// NSGA-II in the box around the deterministic controls (resuming from a checkpoint).
    fn nsga2(&mut self, state: &mut FrontState, observer: &mut dyn Observer) -> Result<(), Error> {
        let t0 = Instant::now();
        let u_det = state.deterministic.controls.clone();
        let nu = u_det.len();
        let (lo, hi) = match &self.front.control_bounds {
            Some(b) => b.clone(),
            None => {
                let m = u_det.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                let w = self.settings.box_halfwidth * m;
                (
                    u_det.iter().map(|v| v - w).collect(),
                    u_det.iter().map(|v| v + w).collect(),
                )
            }
        };
        let norm = state.normalization;
        let fs = self.front.functions;
        let settings = self.settings.nsga2.clone();
        let generations = settings.generations;
        let control = self.front.control.clone();
        let obj = &mut *self.front.objectives;
        let mut cache = EvalCache::new(nu).counting(Some(control.passes.clone()));
        let mut count = 0usize;
        let mut eval = |u: &[f64], observer: &mut dyn Observer| {
            if let Some(r) = control.stop_reason() {
                return Err(r);
            }
            count += 1;
            observer.tick(count, control.evaluations());
            match cache.get(obj, u, Level::Value) {
                Ok(e) => Ok(Some(norm.apply([e.value(&fs[0]), e.value(&fs[1])]))),
                // abandoned by the run's control: the generation is dropped, not sunk
                Err(_) => control.stop_reason().map_or(Ok(None), Err),
            }
        };
        let stage = |g: usize| Stage {
            kind: StageKind::Generation,
            k: g,
            of: generations,
            unit: g,
            units: generations + 1,
            label: if g == 0 {
                "initial population".into()
            } else {
                String::new()
            },
        };
        let mut run = match state.progress.take() {
            Some(MethodProgress::Nsga2(c)) => Nsga2::resume(&lo, &hi, &settings, &c)?,
            Some(_) => {
                return Err(Error::InvalidProblem(
                    "the saved front is a scalarization run, not NSGA-II".into(),
                ))
            }
            None => {
                observer.begin(&stage(0));
                match Nsga2::start(&lo, &hi, std::slice::from_ref(&u_det), &settings, |u| {
                    eval(u, observer)
                }) {
                    Ok(r) => r,
                    Err(r) => {
                        state.stop = Some(r);
                        return Ok(());
                    }
                }
            }
        };
        let points = state.settings.points;
        let publish = |run: &Nsga2, state: &mut FrontState| {
            let mut front = run.front();
            thin(&mut front, points);
            let time = t0.elapsed().as_secs_f64();
            state.points = front
                .iter()
                .enumerate()
                .map(|(k, ind)| {
                    let f = norm.invert(ind.f);
                    ParetoPoint {
                        j1: f[0],
                        j2: f[1],
                        target: f,
                        target_normalized: ind.f,
                        along: k as i32,
                        controls: ind.x.clone(),
                        status: None,
                        origin: Origin::Evolutionary,
                        note: None,
                        iterations: run.generation,
                        sample_passes: [0; 3],
                        pushes: 0,
                        time_s: time / front.len().max(1) as f64,
                        limit_violation: None,
                        class: None,
                    }
                })
                .collect();
            state.progress = Some(MethodProgress::Nsga2(run.checkpoint()));
        };
        publish(&run, state);
        let line = |run: &Nsga2, state: &FrontState| {
            format!(
                "generation {:>3}/{generations}: {} points on the first front, {} evaluations \
                 ({} failed)",
                run.generation,
                state.points.len(),
                run.evaluations,
                run.failed_evaluations
            )
        };
        observer.end(&line(&run, state));
        observer.save(state)?;
        while !run.finished() {
            observer.begin(&stage(run.generation + 1));
            if let Err(r) = run.step(|u| eval(u, observer)) {
                state.stop = Some(r);
                return Ok(());
            }
            publish(&run, state);
            observer.end(&line(&run, state));
            observer.save(state)?;
        }
        Ok(())
    }
}

/// Iteration cap of a scalarized solve with the Gauss–Newton Hessian before it is solved
/// again with quasi-Newton (on the arm they need 10–150).
const GAUSS_NEWTON_ITERATIONS: usize = 300;

/// Most points of the guide front (the walk ends earlier once it covers the region).
const GUIDE_POINTS: usize = 400;

/// The guide point nearest to where `kind` should land: the bound for the epsilon-constraint,
/// the line `b + t n` for NBI, the smallest `w·s` for the weighted sum.
fn nearest_guide(kind: Scalarization, guide: &[[f64; 2]]) -> usize {
    let d = |s: &[f64; 2]| -> f64 {
        match kind {
            Scalarization::EpsilonConstraint { eps } => (s[0] - eps).abs(),
            Scalarization::Nbi { base, normal } => {
                let nn = normal[0].hypot(normal[1]);
                ((s[0] - base[0]) * normal[1] - (s[1] - base[1]) * normal[0]).abs() / nn
            }
            Scalarization::WeightedSum { w } => w[0] * s[0] + w[1] * s[1],
        }
    };
    (0..guide.len())
        .min_by(|&a, &b| d(&guide[a]).total_cmp(&d(&guide[b])))
        .unwrap_or(0)
}

/// The better of two local solutions of one scalarization: successful first, then by the
/// scalarized value (weighted sum `w·s`, epsilon-constraint `s₂` if `s₁ ≤ ε`, NBI the
/// largest `t = (s − b)·n/|n|²`).
fn better_of(
    kind: Scalarization,
    norm: super::Normalization,
    a: ParetoPoint,
    b: ParetoPoint,
) -> ParetoPoint {
    let value = |p: &ParetoPoint| -> f64 {
        if !p.solved() {
            return f64::INFINITY;
        }
        let s = norm.apply([p.j1, p.j2]);
        match kind {
            Scalarization::WeightedSum { w } => w[0] * s[0] + w[1] * s[1],
            Scalarization::EpsilonConstraint { eps } => {
                if s[0] <= eps + 1e-6 * eps.abs().max(1.0) {
                    s[1]
                } else {
                    f64::INFINITY
                }
            }
            Scalarization::Nbi { base, normal } => {
                let nn = normal[0] * normal[0] + normal[1] * normal[1];
                -((s[0] - base[0]) * normal[0] + (s[1] - base[1]) * normal[1]) / nn
            }
        }
    };
    if value(&b) < value(&a) {
        b
    } else {
        a
    }
}
