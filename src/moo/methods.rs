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
//! Each solve is warm-started from the previous point (secant predictor `2uᵢ − uᵢ₋₁`).
//! Failed solves and dominated points are dropped (counted in [`FrontQuality::discarded`]):
//! every method returns non-dominated points only. NSGA-II runs on the same controls and
//! samples without derivatives, in a box around the deterministic controls.
//!
//! `ParetoPoint::target` holds, per method: reference point: the target; weighted sum: the
//! weights `w` in `z`; epsilon-constraint: `(ε, 0)` in objective units of `Ĵ₁`; NBI: the base
//! point `b` in objective units; NSGA-II: the point itself.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::front::FrontState;
use super::indicators::{default_reference_point, non_dominated, FrontIndicators};
use super::nsga2::{nsga2, Nsga2Settings};
use super::objectives::Level;
use super::scalarize::{Scalarization, ScalarizedProblem};
use super::{FrontDriver, ParetoPoint, UncertainObjectives};
use crate::error::Error;
use crate::nlp::{Status, WarmStart};
use crate::solver;

/// The front methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FrontMethod {
    /// The paper's reference-point walk.
    #[default]
    ReferencePoint,
    WeightedSum,
    EpsilonConstraint,
    /// Normal boundary intersection (Das–Dennis).
    Nbi,
    /// NSGA-II (derivative-free baseline).
    Nsga2,
}

impl FrontMethod {
    pub const ALL: &'static [FrontMethod] = &[
        FrontMethod::ReferencePoint,
        FrontMethod::WeightedSum,
        FrontMethod::EpsilonConstraint,
        FrontMethod::Nbi,
        FrontMethod::Nsga2,
    ];
    pub fn as_str(self) -> &'static str {
        match self {
            FrontMethod::ReferencePoint => "reference-point",
            FrontMethod::WeightedSum => "weighted-sum",
            FrontMethod::EpsilonConstraint => "epsilon-constraint",
            FrontMethod::Nbi => "nbi",
            FrontMethod::Nsga2 => "nsga2",
        }
    }
}

impl std::fmt::Display for FrontMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for FrontMethod {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        FrontMethod::ALL
            .iter()
            .copied()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| Error::InvalidOption {
                name: "method".into(),
                reason: format!(
                    "unknown method `{s}` (known: reference-point, weighted-sum, \
                     epsilon-constraint, nbi, nsga2)"
                ),
            })
    }
}

/// Settings of the methods other than the reference point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MethodSettings {
    /// Region `Ĵ₁ ∈ [e_lo, e_hi] · Ĵ₁(u_det)` of the scalarizations.
    pub region: [f64; 2],
    /// NSGA-II settings.
    pub nsga2: Nsga2Settings,
    /// NSGA-II box: `u_det ± box_halfwidth · max(1, maxᵢ |u_det,i|)` (or the control bounds).
    pub box_halfwidth: f64,
    /// Iteration limit of each scalarized solve along the front (a solve that needs more is
    /// retried from the neighbouring point, then discarded); the anchors are not limited.
    pub max_iter: usize,
}

impl Default for MethodSettings {
    fn default() -> Self {
        MethodSettings {
            region: [0.88, 1.22],
            nsga2: Nsga2Settings::default(),
            box_halfwidth: 0.5,
            max_iter: 200,
        }
    }
}

/// What a method run cost and how good its front is (`front.json`'s `quality`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontQuality {
    pub method: FrontMethod,
    /// Indicators in normalized units `F / F(u_det)`.
    pub indicators: FrontIndicators,
    /// Passes over all samples (values, gradients, Gauss–Newton Hessians), anchors included.
    pub sample_passes: [usize; 3],
    /// Objective evaluations `F(u)` (one per pass).
    pub evaluations: usize,
    /// Points dropped because their solve failed or another point dominates them.
    pub discarded: usize,
    /// The anchors of the scalarizations, normalized.
    #[serde(default)]
    pub anchors: Option<[[f64; 2]; 2]>,
    /// Region of the scalarizations (units of `Ĵ₁(u_det)`).
    #[serde(default)]
    pub region: Option<[f64; 2]>,
}

/// Indicators of a finished front with the default reference point.
pub fn indicators_of(state: &FrontState) -> FrontIndicators {
    let pts = normalized_points(state);
    FrontIndicators::of(&pts, default_reference_point(&pts), "normalized")
}

/// The front's points in normalized units.
pub fn normalized_points(state: &FrontState) -> Vec<[f64; 2]> {
    state
        .points
        .iter()
        .map(|p| state.normalization.apply([p.j1, p.j2]))
        .collect()
}

/// Runs any [`FrontMethod`] over a sampled objective.
pub struct MethodDriver<'o> {
    pub front: FrontDriver<'o>,
    pub settings: MethodSettings,
    passes: [usize; 3],
}

impl<'o> MethodDriver<'o> {
    pub fn new(front: FrontDriver<'o>, settings: MethodSettings) -> Self {
        MethodDriver {
            front,
            settings,
            passes: [0; 3],
        }
    }

    fn objectives(&mut self) -> &mut dyn UncertainObjectives {
        self.front.objectives
    }

    /// Solve one scalarization from controls `start`.
    fn solve(
        &mut self,
        state: &FrontState,
        kind: Scalarization,
        start: &[f64],
        capped: bool,
    ) -> Result<ParetoPoint, Error> {
        let t0 = Instant::now();
        let functions = self.front.functions;
        let bounds = self.front.control_bounds.clone();
        let (solver, mut settings) = (self.front.solver, self.front.solver_settings.clone());
        if capped {
            settings.ipopt.max_iter = settings.ipopt.max_iter.min(self.settings.max_iter);
        }
        let failed = |status: Status| ParetoPoint {
            j1: f64::NAN,
            j2: f64::NAN,
            target: [0.0; 2],
            target_normalized: [0.0; 2],
            along: 0,
            controls: start.to_vec(),
            status,
            iterations: 0,
            sample_passes: [0; 3],
            pushes: 0,
            time_s: t0.elapsed().as_secs_f64(),
        };
        let Ok(mut prob) = ScalarizedProblem::new(
            self.front.objectives,
            functions,
            state.normalization,
            kind,
            start.to_vec(),
            bounds,
            state.settings.hessian,
        ) else {
            // the start cannot be simulated
            self.passes[0] += 1;
            return Ok(failed(Status::EvaluationError));
        };
        let warm = WarmStart::primal(prob.start.clone());
        let sol = solver::solve(solver, &settings, &mut prob, Some(&warm), None)?;
        let nu = start.len();
        let u = sol.x[..nu].to_vec();
        let f = prob.eval.values(&u);
        for (a, b) in self.passes.iter_mut().zip(prob.eval.passes) {
            *a += b;
        }
        let Ok(f) = f else {
            return Ok(failed(Status::EvaluationError));
        };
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
        Ok(ParetoPoint {
            j1: f[0],
            j2: f[1],
            target,
            target_normalized: target_n,
            along: 0,
            controls: u,
            status: sol.status,
            iterations: sol.iterations,
            sample_passes: prob.eval.passes,
            pushes: 0,
            time_s: t0.elapsed().as_secs_f64(),
        })
    }

    /// Controls solving the reference-point problem for `target` (normalized), if it solves.
    fn refpoint_solution(
        &mut self,
        state: &FrontState,
        target: [f64; 2],
        start: &[f64],
    ) -> Result<Option<Vec<f64>>, Error> {
        let functions = self.front.functions;
        let (solver, mut settings) = (self.front.solver, self.front.solver_settings.clone());
        settings.ipopt.max_iter = settings.ipopt.max_iter.min(self.settings.max_iter);
        let mut prob = super::ReferencePointProblem::new(
            self.front.objectives,
            functions,
            state.normalization,
            target,
            start.to_vec(),
            state.settings.hessian,
        );
        prob.bounds = self.front.control_bounds.clone();
        let warm = WarmStart::primal(start.to_vec());
        let sol = solver::solve(solver, &settings, &mut prob, Some(&warm), None)?;
        for (a, b) in self.passes.iter_mut().zip(prob.passes) {
            *a += b;
        }
        Ok(sol.status.is_success().then_some(sol.x))
    }

    /// `λ = −∇s₂·∇s₁/|∇s₁|²` at `u`: the trade-off (slope of the front) at a Pareto point.
    fn tradeoff(&mut self, state: &FrontState, u: &[f64]) -> Result<f64, Error> {
        let fs = self.front.functions;
        let norm = state.normalization;
        let mut e = super::Evaluation::new(u.len());
        self.objectives()
            .evaluate(u, Level::Gradient, &mut e)
            .map_err(|e| Error::Simulation(e.to_string()))?;
        self.passes[1] += 1;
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

    /// Compute the front of `method` into `state` (which holds the deterministic point and no
    /// points yet, or a partial reference-point front to continue). `on_point` runs after every
    /// accepted point of the reference-point method and once per point at the end otherwise.
    pub fn run(
        &mut self,
        method: FrontMethod,
        state: &mut FrontState,
        mut on_point: impl FnMut(&FrontState, &ParetoPoint) -> Result<(), Error>,
    ) -> Result<(), Error> {
        let t_run = Instant::now();
        let total_before = state.timing.total_s;
        let mut anchors = None;
        let mut region = None;
        let raw: Vec<ParetoPoint> = match method {
            FrontMethod::ReferencePoint => {
                self.front.run(state, &mut on_point)?;
                for p in &state.points {
                    for (a, b) in self.passes.iter_mut().zip(p.sample_passes) {
                        *a += b;
                    }
                }
                state.points.clone()
            }
            FrontMethod::Nsga2 => self.nsga2(state)?,
            _ => {
                let (pts, a) = self.scalarized(method, state)?;
                anchors = Some(a);
                region = Some(self.settings.region);
                pts
            }
        };
        // Keep successful, non-dominated points only.
        let ok: Vec<ParetoPoint> = raw
            .into_iter()
            .filter(|p| p.status.is_success() && p.j1.is_finite() && p.j2.is_finite())
            .collect();
        let f: Vec<[f64; 2]> = ok.iter().map(|p| [p.j1, p.j2]).collect();
        let keep = non_dominated(&f);
        let n_raw = match method {
            FrontMethod::Nsga2 => ok.len(),
            _ => self.requested(method, state),
        };
        let mut points: Vec<ParetoPoint> = keep.into_iter().map(|i| ok[i].clone()).collect();
        if method != FrontMethod::ReferencePoint {
            points.sort_by(|a, b| a.j1.total_cmp(&b.j1));
            for (i, p) in points.iter_mut().enumerate() {
                p.along = i as i32;
            }
        }
        let discarded = n_raw.saturating_sub(points.len());
        state.points = points;
        if method != FrontMethod::ReferencePoint {
            state.timing.total_s = total_before + t_run.elapsed().as_secs_f64();
            let n = state.points.len().max(1) as f64;
            state.timing.per_point_s = (state.timing.total_s - total_before) / n;
            state.complete = true;
            for p in &state.points {
                on_point(state, p)?;
            }
        }
        state.quality = Some(FrontQuality {
            method,
            indicators: indicators_of(state),
            sample_passes: self.passes,
            evaluations: self.passes.iter().sum::<usize>(),
            discarded,
            anchors,
            region,
        });
        Ok(())
    }

    fn requested(&self, method: FrontMethod, state: &FrontState) -> usize {
        match method {
            FrontMethod::ReferencePoint => state.points.len(),
            _ => state.settings.points,
        }
    }

    /// Anchors, then `n` scalarized solves.
    fn scalarized(
        &mut self,
        method: FrontMethod,
        state: &FrontState,
    ) -> Result<(Vec<ParetoPoint>, [[f64; 2]; 2]), Error> {
        let n = state.settings.points.max(2);
        let [e_lo, e_hi] = self.settings.region;
        if !(0.0 < e_lo && e_lo < e_hi) {
            return Err(Error::InvalidProblem(format!(
                "the region [{e_lo}, {e_hi}] must satisfy 0 < lo < hi"
            )));
        }
        let norm = state.normalization;
        let s_det = norm.apply([state.deterministic.j1, state.deterministic.j2]);
        // Scaling u scales the effort quadratically: a feasible start for each anchor.
        let scaled = |c: f64| -> Vec<f64> {
            let a = (c / s_det[0]).sqrt();
            state.deterministic.controls.iter().map(|v| a * v).collect()
        };
        // Each anchor from three starts: the scaled and the unscaled deterministic controls
        // and the solution of the reference-point problem with target (e, 0). The problem
        // is not convex; keep the best local solution.
        let u_det = state.deterministic.controls.clone();
        let anchor = |this: &mut Self, e: f64| -> Result<ParetoPoint, Error> {
            let kind = Scalarization::EpsilonConstraint { eps: e };
            let a = this.solve(state, kind, &scaled(e), false)?;
            let b = this.solve(state, kind, &u_det, false)?;
            let mut best = better_of(kind, norm, a, b);
            if let Some(u) = this.refpoint_solution(state, [e, 0.0], &scaled(e))? {
                let c = this.solve(state, kind, &u, false)?;
                best = better_of(kind, norm, best, c);
                if !best.status.is_success() {
                    // The reference-point solution is a Pareto point near J1 = e: use it.
                    let f = this.front.evaluate(&u)?;
                    this.passes[0] += 1;
                    best.j1 = f[0];
                    best.j2 = f[1];
                    best.controls = u;
                    best.status = Status::Optimal;
                }
            }
            Ok(best)
        };
        let pa = anchor(self, e_lo)?;
        let pb = anchor(self, e_hi)?;
        for p in [&pa, &pb] {
            if !p.status.is_success() {
                return Err(Error::InvalidProblem(format!(
                    "an anchor solve failed ({}); try another region",
                    p.status
                )));
            }
        }
        let sa = norm.apply([pa.j1, pa.j2]);
        let sb = norm.apply([pb.j1, pb.j2]);
        let utopia = [sa[0], sb[1]];
        let range = [sb[0] - sa[0], sa[1] - sb[1]];
        if !(range[0] > 0.0 && range[1] > 0.0) {
            return Err(Error::InvalidProblem(format!(
                "the anchors {sa:?}, {sb:?} do not span a front (the objectives do not conflict \
                 in this region)"
            )));
        }
        let to_s = |z: [f64; 2]| [utopia[0] + z[0] * range[0], utopia[1] + z[1] * range[1]];
        let (phi_a, phi_b) = if method == FrontMethod::WeightedSum {
            // weights in z: w_z = (cos φ, sin φ) ∝ (λ R₁, R₂) with λ the trade-off in s.
            let la = self.tradeoff(state, &pa.controls)?;
            let lb = self.tradeoff(state, &pb.controls)?;
            (
                (range[1]).atan2(la * range[0]),
                (range[1]).atan2(lb * range[0]),
            )
        } else {
            (0.0, 0.0)
        };
        let mut out: Vec<ParetoPoint> = Vec::with_capacity(n);
        let mut prev: Option<Vec<f64>> = None;
        let mut last = pa.controls.clone();
        for i in 0..n {
            let beta = i as f64 / (n - 1) as f64;
            let kind = match method {
                FrontMethod::EpsilonConstraint => Scalarization::EpsilonConstraint {
                    eps: to_s([beta, 0.0])[0],
                },
                FrontMethod::Nbi => {
                    let base = to_s([beta, 1.0 - beta]);
                    let normal = [
                        -range[0] * std::f64::consts::FRAC_1_SQRT_2,
                        -range[1] * std::f64::consts::FRAC_1_SQRT_2,
                    ];
                    Scalarization::Nbi { base, normal }
                }
                FrontMethod::WeightedSum => {
                    let phi = phi_a + beta * (phi_b - phi_a);
                    // min w_z·z = (w_z,1/R₁) s₁ + (w_z,2/R₂) s₂ + const
                    let (wz1, wz2) = (phi.cos(), phi.sin());
                    let w = [wz1 / range[0], wz2 / range[1]];
                    let sum = w[0] + w[1];
                    Scalarization::WeightedSum {
                        w: [w[0] / sum, w[1] / sum],
                    }
                }
                _ => unreachable!("not a scalarization"),
            };
            let start: Vec<f64> = match &prev {
                Some(p) => last.iter().zip(p).map(|(a, b)| 2.0 * a - b).collect(),
                None => last.clone(),
            };
            let mut p = self.solve(state, kind, &start, true)?;
            // A local solver can jump to another basin of this non-convex problem: if the
            // point is far from its predecessor (more than 3 expected steps in z) or failed,
            // solve again from the predecessor and keep the better local solution.
            let far = match out.last() {
                Some(q) if q.status.is_success() && p.status.is_success() => {
                    let (a, b) = (norm.apply([p.j1, p.j2]), norm.apply([q.j1, q.j2]));
                    let dz = ((a[0] - b[0]) / range[0]).hypot((a[1] - b[1]) / range[1]);
                    dz > 3.0 * std::f64::consts::SQRT_2 / (n - 1) as f64
                }
                _ => false,
            };
            if far || !p.status.is_success() {
                let retry = self.solve(state, kind, &last, true)?;
                p = better_of(kind, norm, p, retry);
            }
            if p.status.is_success() {
                prev = Some(std::mem::replace(&mut last, p.controls.clone()));
            }
            p.along = i as i32;
            out.push(p);
        }
        Ok((out, [sa, sb]))
    }

    /// NSGA-II in the box around the deterministic controls.
    fn nsga2(&mut self, state: &FrontState) -> Result<Vec<ParetoPoint>, Error> {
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
        let obj = &mut *self.front.objectives;
        let mut e = super::Evaluation::new(nu);
        let mut passes = 0usize;
        let seeds = vec![u_det.clone()];
        let r = nsga2(&lo, &hi, &seeds, &settings, |u| {
            passes += 1;
            obj.evaluate(u, Level::Value, &mut e).ok()?;
            Some(norm.apply([e.value(&fs[0]), e.value(&fs[1])]))
        });
        self.passes[0] += passes;
        let time = t0.elapsed().as_secs_f64();
        let pts = r
            .front
            .iter()
            .map(|ind| {
                let f = norm.invert(ind.f);
                ParetoPoint {
                    j1: f[0],
                    j2: f[1],
                    target: f,
                    target_normalized: ind.f,
                    along: 0,
                    controls: ind.x.clone(),
                    status: Status::Optimal,
                    iterations: settings.generations,
                    sample_passes: [0; 3],
                    pushes: 0,
                    time_s: time / r.front.len().max(1) as f64,
                }
            })
            .collect();
        Ok(pts)
    }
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
        if !p.status.is_success() {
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
