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
//! 4. The walk goes both ways from `P₀` (increasing effort first, then decreasing) until the
//!    requested number of points, or until a step no longer moves along the front (its end).
//!    Every solve is warm-started from its neighbours' controls (a secant predictor
//!    `2uᵢ − u_{i−1}` once two points exist in that direction).
//!
//! After every accepted point the caller's hook runs (the CLI rewrites `front.json`
//! atomically there), and a run can resume from a saved [`FrontState`].

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::objectives::{Objective, PAPER_OBJECTIVES};
use super::refpoint::{Normalization, ReferencePointProblem};
use super::{ParetoSettings, UncertainObjectives};
use crate::error::Error;
use crate::nlp::{Status, WarmStart};
use crate::solver::{self, SolverKind, SolverSettings};

/// A point of the objective plane with its controls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectivePoint {
    #[serde(rename = "J1")]
    pub j1: f64,
    #[serde(rename = "J2")]
    pub j2: f64,
    pub controls: Vec<f64>,
}

/// One Pareto point and how it was found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParetoPoint {
    #[serde(rename = "J1")]
    pub j1: f64,
    #[serde(rename = "J2")]
    pub j2: f64,
    /// Target `T` in objective units.
    pub target: [f64; 2],
    /// Target in normalized units.
    pub target_normalized: [f64; 2],
    /// Position along the walk: 0 for the first point, `+k` / `−k` for the k-th step towards
    /// more / less control effort.
    pub along: i32,
    pub controls: Vec<f64>,
    pub status: Status,
    pub iterations: usize,
    /// Passes over all samples (values, gradients, Gauss–Newton Hessians).
    pub sample_passes: [usize; 3],
    /// Targets that were reachable and had to be pushed further.
    pub pushes: usize,
    pub time_s: f64,
}

/// Timing of a front computation.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Wall time of the whole run so far (all sessions of a resumed run).
    pub total_s: f64,
    /// Deterministic DMOC solve.
    pub deterministic_s: f64,
    /// Mean time per reference point.
    pub per_point_s: f64,
}

/// Everything a front computation produced so far (the content of `front.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontState {
    pub problem: String,
    pub solver: SolverKind,
    /// Number of uncertainty samples.
    pub samples: usize,
    pub settings: ParetoSettings,
    pub normalization: Normalization,
    /// The deterministic DMOC solution evaluated under uncertainty.
    pub deterministic: ObjectivePoint,
    /// Pareto points, ordered by `along` (increasing `J1`).
    pub points: Vec<ParetoPoint>,
    /// Whether the walk towards more (`[0]`) and less (`[1]`) effort is finished.
    pub directions_done: [bool; 2],
    pub timing: Timing,
    pub complete: bool,
    /// Method, indicators and cost of the finished front (see [`super::methods`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quality: Option<super::methods::FrontQuality>,
}

impl FrontState {
    /// Start a front from the deterministic controls and their objective values.
    pub fn new(
        problem: &str,
        solver: SolverKind,
        samples: usize,
        settings: ParetoSettings,
        deterministic: ObjectivePoint,
        deterministic_s: f64,
    ) -> Result<Self, Error> {
        if !(deterministic.j1 > 0.0 && deterministic.j2 > 0.0) {
            return Err(Error::InvalidProblem(format!(
                "cannot normalize by the deterministic point ({}, {})",
                deterministic.j1, deterministic.j2
            )));
        }
        Ok(FrontState {
            problem: problem.to_string(),
            solver,
            samples,
            normalization: Normalization {
                offset: [0.0, 0.0],
                scale: [deterministic.j1, deterministic.j2],
            },
            settings,
            deterministic,
            points: Vec::new(),
            directions_done: [false, false],
            timing: Timing {
                deterministic_s,
                total_s: deterministic_s,
                ..Default::default()
            },
            complete: false,
            quality: None,
        })
    }

    /// The point furthest along direction `dir` (+1 or −1), or the first point.
    fn tip(&self, dir: i32) -> Option<&ParetoPoint> {
        if dir > 0 {
            self.points.iter().max_by_key(|p| p.along)
        } else {
            self.points.iter().min_by_key(|p| p.along)
        }
    }
}

/// Runs the reference-point method over a sampled objective.
pub struct FrontDriver<'o> {
    pub objectives: &'o mut dyn UncertainObjectives,
    pub functions: [Objective; 2],
    pub solver: SolverKind,
    pub solver_settings: SolverSettings,
    pub control_bounds: Option<(Vec<f64>, Vec<f64>)>,
}

impl<'o> FrontDriver<'o> {
    pub fn new(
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
        }
    }

    /// `(J₁, J₂)` at controls `u`.
    pub fn evaluate(&mut self, u: &[f64]) -> Result<[f64; 2], Error> {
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
            Default::default(),
        );
        p.values(u).map_err(|e| Error::Simulation(e.0))
    }

    /// Solve one reference-point problem from `start`.
    fn solve_target(
        &mut self,
        state: &FrontState,
        target_n: [f64; 2],
        start: &[f64],
    ) -> Result<(ParetoPoint, [f64; 2]), Error> {
        let t0 = Instant::now();
        let norm = state.normalization;
        let mut prob = ReferencePointProblem::new(
            self.objectives,
            self.functions,
            norm,
            target_n,
            start.to_vec(),
            state.settings.hessian,
        );
        prob.bounds = self.control_bounds.clone();
        let warm = WarmStart::primal(start.to_vec());
        let sol = solver::solve(
            self.solver,
            &self.solver_settings,
            &mut prob,
            Some(&warm),
            None,
        )?;
        let f = prob.values(&sol.x).map_err(|e| Error::Simulation(e.0))?;
        let s = norm.apply(f);
        let point = ParetoPoint {
            j1: f[0],
            j2: f[1],
            target: norm.invert(target_n),
            target_normalized: target_n,
            along: 0,
            controls: sol.x.clone(),
            status: sol.status,
            iterations: sol.iterations,
            sample_passes: prob.passes,
            pushes: 0,
            time_s: t0.elapsed().as_secs_f64(),
        };
        Ok((point, s))
    }

    /// Solve for `target_n`, pushing it away along `-normal` while it is reachable.
    fn solve_unreachable(
        &mut self,
        state: &FrontState,
        mut target_n: [f64; 2],
        normal: [f64; 2],
        start: &[f64],
    ) -> Result<(ParetoPoint, [f64; 2]), Error> {
        let h2 = state.settings.step_away;
        for pushes in 0..8 {
            let (mut p, s) = self.solve_target(state, target_n, start)?;
            let dist = ((s[0] - target_n[0]).powi(2) + (s[1] - target_n[1]).powi(2)).sqrt();
            if dist > state.settings.reachable_tol || !p.status.is_success() {
                p.pushes = pushes;
                return Ok((p, s));
            }
            target_n = [target_n[0] - h2 * normal[0], target_n[1] - h2 * normal[1]];
        }
        Err(Error::InvalidProblem(
            "every target was reachable after 8 pushes: the objectives may not conflict".into(),
        ))
    }

    /// Compute (or continue) the front. `on_point` runs after every accepted point with the
    /// state so far (save it there). Stops at `settings.points` points or the ends of the front.
    pub fn run(
        &mut self,
        state: &mut FrontState,
        mut on_point: impl FnMut(&FrontState, &ParetoPoint) -> Result<(), Error>,
    ) -> Result<(), Error> {
        let t_run = Instant::now();
        let total_before = state.timing.total_s;
        let settings = state.settings.clone();
        let norm = state.normalization;
        let finish = |state: &mut FrontState| {
            state.timing.total_s = total_before + t_run.elapsed().as_secs_f64();
            let n = state.points.len().max(1) as f64;
            state.timing.per_point_s = state.points.iter().map(|p| p.time_s).sum::<f64>() / n;
        };
        if state.points.is_empty() {
            let s_det = norm.apply([state.deterministic.j1, state.deterministic.j2]);
            let diag = [std::f64::consts::FRAC_1_SQRT_2; 2];
            let t0 = [
                s_det[0] - settings.step_away * diag[0],
                s_det[1] - settings.step_away * diag[1],
            ];
            let start = state.deterministic.controls.clone();
            let (p, _) = self.solve_unreachable(state, t0, diag, &start)?;
            state.points.push(p);
            finish(state);
            on_point(state, state.points.last().unwrap())?;
        }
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
                // Secant predictor along the front: with evenly spaced points,
                // u_{i+1} ≈ 2u_i − u_{i−1} starts the solve much closer than u_i.
                let start = match state.points.iter().find(|q| q.along == prev.along - dir) {
                    Some(before) => prev
                        .controls
                        .iter()
                        .zip(&before.controls)
                        .map(|(a, b)| 2.0 * a - b)
                        .collect(),
                    None => prev.controls.clone(),
                };
                let (mut p, s) = self.solve_unreachable(state, target, n, &start)?;
                let moved = (s[0] - s_prev[0]) * t[0] + (s[1] - s_prev[1]) * t[1];
                let valid = p.status.is_success() && s[0] >= 0.0 && s[1] >= 0.0;
                if !valid || moved < 0.2 * settings.step_along {
                    // no progress along the front: its end in this direction
                    state.directions_done[d] = true;
                    break;
                }
                p.along = prev.along + dir;
                let along = p.along;
                state.points.push(p);
                state.points.sort_by_key(|p| p.along);
                finish(state);
                let added = state.points.iter().find(|q| q.along == along).unwrap();
                on_point(state, added)?;
            }
        }
        state.complete =
            state.points.len() >= settings.points || state.directions_done.iter().all(|d| *d);
        finish(state);
        Ok(())
    }
}
