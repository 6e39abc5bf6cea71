//! A front that starts where it can: continuation in the spread of the uncertainty, for
//! problems whose samples cannot all be simulated at the deterministic controls.
//!
//! The front's walk starts from the deterministic DMOC solution `u_det` and needs `F(u_det)`.
//! When some samples cannot be simulated there (the forward integrator finds no solution of a
//! step near its predictor: a sample far from the nominal parameters under controls tuned to
//! the nominal ones), the uncertainty's box is shrunk around the nominal parameters `p̄`,
//!
//! ```text
//!   pⱼ(σ) = p̄ + σ (pⱼ − p̄)        (weights unchanged; σ = 1: the problem's samples)
//! ```
//!
//! and widened again in stages `σ = ¼, ½, ¾, 1`, each stage solving one weighted sum
//!
//! ```text
//!   min_u  s₁(u) + s₂(u; σ),   s(u; σ) = (J₁(u)/J₁(u_det), J₂(u; σ)/c₂),
//!   c₂ = J₂(u_det; σ₀)/σ₀²
//! ```
//!
//! from the previous stage's solution. `c₂` estimates the miss of `u_det` at the full spread
//! to first order (`J₂ ∝ σ²` for a miss linear in `p − p̄` that vanishes at `p̄`), so the
//! deterministic point would sit near `(1, 1)`, as in a front that starts there, and the
//! solution at `σ = 1` is the point of the front where it trades one normalized unit of effort
//! for one of miss (its normal is `(1, 1)`; a weighted sum reaches it where the front is
//! convex there). The stages before use the same weights: a path to it, not points of the
//! front. (Measured on the UR5 reach over 1 s: normalizing each stage's miss by `c₂σ²`
//! instead needed 200–360 iterations per stage and no solve converged at `σ = 1`; the
//! epsilon-constraint `min J₂ s.t. J₁ ≤ J₁(u_det)` did not converge at `σ = ¼`.) `σ₀` is the
//! first spread at which every sample simulates at `u_det`: `¼`, or halved down to
//! [`SMALLEST_SPREAD`]. When the previous solution cannot be simulated at the next stage's
//! spread, the step in `σ` is halved (at most [`MAX_HALVINGS`] times per stage). The walk
//! starts at the solution of `σ = 1`, every sample simulated (`FrontState::deterministic` then
//! holds this start, and `FrontState::spread` how it was found). A run fails only when `σ = 1`
//! cannot be reached; the error names the sample that cannot be simulated at the last
//! controls. Every solve is capped like a front point's
//! (iterations, wall time) and watches the run's stop flag and deadline; at most
//! `5 (1 + MAX_HALVINGS)` solves run.

use super::control::{capped_solve, Caps, Observer, RunControl, Solved, Stage, StageKind};
use super::front::FrontDriver;
use super::refpoint::{Normalization, ReferencePointProblem};
use super::scalarize::{Scalarization, ScalarizedProblem};
use super::state::{SpreadStage, SpreadStart};
use crate::config::HessianChoice;
use crate::error::Error;
use crate::nlp::{EvalError, WarmStart};
use crate::objectives::{SampleError, UncertainObjectives, PAPER_OBJECTIVES};
use crate::solver::{SolverKind, SolverSettings};

/// The stages of the spread `σ` after the first one.
pub const STAGES: [f64; 4] = [0.25, 0.5, 0.75, 1.0];

/// The smallest first spread tried at the deterministic controls (`¼` halved four times).
pub const SMALLEST_SPREAD: f64 = 1.0 / 64.0;

/// Most halvings of the step in `σ` towards one stage.
pub const MAX_HALVINGS: usize = 3;

/// The objectives over the samples of a spread, for [`start_in_spread`]: `with(σ, f)` runs
/// `f` on the problem's objectives with the samples `p̄ + σ (pⱼ − p̄)`.
pub(crate) trait Spread {
    /// Run `f` on the objectives of spread `sigma`.
    fn with(
        &mut self,
        sigma: f64,
        f: &mut dyn FnMut(&mut dyn UncertainObjectives) -> Result<(), Error>,
    ) -> Result<(), Error>;
}

/// The solver set-up of the continuation's solves.
pub(crate) struct SpreadSolver<'a> {
    pub kind: SolverKind,
    pub settings: &'a SolverSettings,
    pub caps: Caps,
    pub hessian: HessianChoice,
    pub bounds: Option<(Vec<f64>, Vec<f64>)>,
    pub control: &'a RunControl,
}

/// A stage's solve: its controls, status and iterations, and `(J₁, J₂)` there.
struct StageSolution {
    u: Vec<f64>,
    status: crate::nlp::Status,
    iterations: usize,
    f: [f64; 2],
}

/// A sample's failure as `Ok(Err(…))`; a stop of the run or another error as an error.
fn sample_failure<T>(e: EvalError, control: &RunControl) -> Result<Result<T, SampleError>, Error> {
    if let Some(r) = control.stop_reason() {
        return Err(Error::Stopped(r));
    }
    match e.cause::<SampleError>() {
        Some(s) => Ok(Err(s.clone())),
        None => Err(Error::Eval(e)),
    }
}

/// `f` on the objectives of spread `sigma`, its result kept.
fn with_spread<T>(
    src: &mut dyn Spread,
    sigma: f64,
    mut f: impl FnMut(&mut dyn UncertainObjectives) -> Result<T, Error>,
) -> Result<T, Error> {
    let mut out = None;
    src.with(sigma, &mut |obj| {
        out = Some(f(obj)?);
        Ok(())
    })?;
    Ok(out.expect("Spread::with runs f when it returns Ok"))
}

/// `(J₁, J₂)` at `u` over the samples of spread `sigma` ([`FrontDriver::evaluate`]), or the
/// sample that cannot be simulated there.
pub(crate) fn try_values(
    src: &mut dyn Spread,
    sigma: f64,
    u: &[f64],
    solver: &SpreadSolver,
) -> Result<Result<[f64; 2], SampleError>, Error> {
    with_spread(src, sigma, |obj| {
        let mut driver = FrontDriver::new(obj, solver.kind, solver.settings.clone());
        driver.control = solver.control.clone();
        match driver.evaluate(u) {
            Ok(f) => Ok(Ok(f)),
            Err(Error::Eval(e)) => sample_failure(e, solver.control),
            Err(e) => Err(e),
        }
    })
}

/// The weighted sum of the module docs at spread `sigma` from `u`.
fn solve_stage(
    src: &mut dyn Spread,
    sigma: f64,
    u: &[f64],
    norm: Normalization,
    solver: &SpreadSolver,
    observer: &mut dyn Observer,
) -> Result<Result<StageSolution, SampleError>, Error> {
    with_spread(src, sigma, |obj| {
        let mut eval = ReferencePointProblem::new(
            obj,
            PAPER_OBJECTIVES,
            norm,
            [0.0; 2],
            u.to_vec(),
            solver.hessian,
        )
        .counting(solver.control.passes.clone());
        eval.bounds = solver.bounds.clone();
        let kind = Scalarization::WeightedSum { w: [0.5; 2] };
        let mut prob = match ScalarizedProblem::new(eval, kind) {
            Ok(p) => p,
            Err(e) => return sample_failure(e, solver.control),
        };
        let warm = WarmStart::primal(u.to_vec());
        let sol = match capped_solve(
            solver.kind,
            solver.settings,
            solver.caps,
            &mut prob,
            Some(&warm),
            solver.control,
            observer,
        ) {
            Ok(Solved::Done(sol)) => sol,
            Ok(Solved::Abandoned(r, _)) => return Err(Error::Stopped(r)),
            Err(Error::Eval(e)) => return sample_failure(e, solver.control),
            Err(e) => return Err(e),
        };
        match prob.eval.values(&sol.x) {
            Ok(f) => Ok(Ok(StageSolution {
                u: sol.x.clone(),
                status: sol.status,
                iterations: sol.iterations,
                f,
            })),
            Err(e) => sample_failure(e, solver.control),
        }
    })
}

/// Find controls at which every sample simulates by continuation in the spread (see the
/// module docs), from the deterministic controls `u_det` (effort `j1_det`) at which
/// `reason` says which sample failed. Returns the start and `(J₁, J₂)` there.
pub(crate) fn start_in_spread(
    src: &mut dyn Spread,
    u_det: &[f64],
    j1_det: f64,
    reason: String,
    solver: &SpreadSolver,
    observer: &mut dyn Observer,
) -> Result<(Vec<f64>, [f64; 2], SpreadStart), Error> {
    // the first spread at which the deterministic controls simulate every sample
    let mut sigma0 = STAGES[0];
    let f0 = loop {
        match try_values(src, sigma0, u_det, solver)? {
            Ok(f) => break f,
            Err(why) if sigma0 <= SMALLEST_SPREAD => {
                return Err(Error::InvalidProblem(format!(
                    "the front cannot start: at the deterministic controls {reason}; even with \
                     the uncertainty's box shrunk to {sigma0} of its size around the nominal \
                     parameters, {why}. The deterministic motion is too sensitive to the \
                     parameters for its step: try more ocp.intervals or a narrower uncertainty"
                )))
            }
            Err(_) => sigma0 /= 2.0,
        }
    };
    let miss_scale = if f0[1] > 0.0 && f0[1].is_finite() {
        f0[1] / (sigma0 * sigma0)
    } else {
        1.0
    };
    let norm = Normalization {
        offset: [0.0; 2],
        scale: [j1_det.max(f64::MIN_POSITIVE), miss_scale],
    };
    let mut record = SpreadStart {
        reason,
        deterministic_j1: j1_det,
        first_spread: sigma0,
        miss_scale,
        stages: Vec::new(),
    };
    let mut targets: Vec<f64> = vec![sigma0];
    targets.extend(STAGES.iter().copied().filter(|&s| s > sigma0));
    let (mut u, mut reached) = (u_det.to_vec(), 0.0);
    let mut f = f0;
    let units = targets.len();
    for (k, &goal) in targets.iter().enumerate() {
        let mut halvings = 0;
        while reached < goal {
            // the largest step towards `goal` at which the current controls simulate
            let mut sigma = goal;
            loop {
                match try_values(src, sigma, &u, solver)? {
                    Ok(_) => break,
                    Err(why) if halvings == MAX_HALVINGS => {
                        return Err(Error::InvalidProblem(format!(
                            "the front cannot start: at the deterministic controls {}; the \
                             continuation in the uncertainty's spread reached {reached} of the \
                             box, but at {sigma} {why}",
                            record.reason
                        )))
                    }
                    Err(_) => {
                        halvings += 1;
                        sigma = 0.5 * (reached + sigma);
                    }
                }
            }
            observer.begin(&Stage {
                kind: StageKind::Spread,
                k: k + 1,
                of: units,
                unit: k,
                units,
                label: format!("spread {sigma}"),
            });
            let Ok(StageSolution {
                u: x,
                status,
                iterations,
                f: fx,
            }) = solve_stage(src, sigma, &u, norm, solver, observer)?
            else {
                return Err(Error::InvalidProblem(format!(
                    "the front cannot start: at the deterministic controls {}; the \
                     continuation's solve at {sigma} of the uncertainty's box left the \
                     samples it can simulate",
                    record.reason
                )));
            };
            if !status.is_success() {
                return Err(Error::InvalidProblem(format!(
                    "the front cannot start: at the deterministic controls {}; the \
                     continuation's solve at {sigma} of the uncertainty's box ended {status} \
                     after {iterations} iterations",
                    record.reason
                )));
            }
            observer.end(&format!(
                "spread {sigma}: J1 {:.6} J2 {:.6e}, {status}, {iterations} iter",
                fx[0], fx[1]
            ));
            record.stages.push(SpreadStage {
                spread: sigma,
                j1: fx[0],
                j2: fx[1],
                status,
                iterations,
            });
            (u, f, reached) = (x, fx, sigma);
        }
    }
    Ok((u, f, record))
}
