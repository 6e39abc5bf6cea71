//! Control of long computations: caps on every inner solve, a deadline for the whole run,
//! stop requests (from a signal handler) and progress reports.
//!
//! Every inner solve of the front methods and of the chance-constrained problem goes through
//! [`capped_solve`], which bounds it by [`Caps`]:
//!
//! - iterations: the solver's `max_iter` becomes `min(own, caps.max_iter)`;
//! - wall time: the SQP's `max_time_s` becomes `min(own, caps.max_time_s)`; Ipopt's
//!   `max_cpu_time` counts the CPU time of the whole process (all threads), so it is set to
//!   `caps.max_time_s × threads` as a backstop, and the wall clock itself is compared with
//!   `caps.max_time_s` once per iteration in the solver's intermediate callback.
//!
//! The same callback checks the [`RunControl`]: a stop request (the CLI's SIGINT / SIGTERM
//! handler sets the flag) or the run's deadline (`--max-time`) stops the solve at once. A solve
//! that hit its own cap ends with [`Status::MaxIterations`] (the message names the cap) and is
//! recorded as a failed point; a solve stopped by the run's control is *abandoned*
//! ([`Solved::Abandoned`]): nothing is recorded for it, the run returns with its
//! [`StopReason`], and a resumed run solves it again from the same start.
//!
//! The objectives look at the same flag and deadline between two groups of samples
//! ([`RunControl::cancel`]), so a long evaluation does not outlast them: the abandoned
//! evaluation fails (an evaluation error, `SimError::Abandoned`), the solver ends without
//! success, and a solve that ended so while the control says stop is abandoned too. A solve
//! that succeeded before the control fired is kept.
//!
//! Progress goes to an [`Observer`]: a stage begins ([`Stage`]: which solve, unit `k` of the
//! run's `n`), solver iterations tick (with the run's number of passes over the samples,
//! counted by the run's evaluation caches), a stage ends with a one-line summary, and the front's state is
//! handed over for saving after every finished point.

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use super::state::{FrontState, StopReason};
use crate::error::Error;
use crate::nlp::{IterCallback, IterInfo, Nlp, Solution, Status, WarmStart};
use crate::objectives::cache::Passes;
use crate::objectives::Cancel;
use crate::solver::{self, SolverKind, SolverSettings};

/// What may stop a run from outside, and the run's count of passes over the samples.
#[derive(Debug, Clone, Default)]
pub struct RunControl {
    /// Set (by a signal handler, another thread, a test) to ask the run to stop.
    pub stop: Option<Arc<AtomicBool>>,
    /// The whole run ends at this instant (`--max-time`).
    pub deadline: Option<Instant>,
    /// Passes over the samples so far (counted by the evaluation caches of the run,
    /// [`crate::objectives::cache::EvalCache::counting`]).
    pub passes: Arc<Passes>,
}

impl RunControl {
    /// A control that never stops (no flag, no deadline).
    pub fn new() -> Self {
        RunControl::default()
    }

    /// The run ends `seconds` from now.
    pub fn with_max_time(mut self, seconds: Option<f64>) -> Self {
        self.deadline = seconds.map(|s| Instant::now() + std::time::Duration::from_secs_f64(s));
        self
    }

    /// Stop when `flag` is set.
    pub fn with_stop_flag(mut self, flag: Arc<AtomicBool>) -> Self {
        self.stop = Some(flag);
        self
    }

    /// Whether (and why) the run must stop now.
    pub fn stop_reason(&self) -> Option<StopReason> {
        if self
            .stop
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
        {
            return Some(StopReason::Interrupted);
        }
        if self.deadline.is_some_and(|d| Instant::now() >= d) {
            return Some(StopReason::TimeLimit);
        }
        None
    }

    /// The same flag and deadline for the objectives
    /// ([`crate::objectives::UncertainObjectives::set_cancel`]): an evaluation under way is
    /// abandoned between two groups of samples.
    pub fn cancel(&self) -> Cancel {
        Cancel {
            stop: self.stop.clone(),
            deadline: self.deadline,
        }
    }

    /// Passes over the samples so far.
    pub fn evaluations(&self) -> usize {
        self.passes.total()
    }
}

/// Iteration and wall-time caps of one inner solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Caps {
    /// Iterations (`usize::MAX`: no cap).
    pub max_iter: usize,
    /// Seconds (`∞`: no wall-time cap).
    pub max_time_s: f64,
}

impl Caps {
    /// No caps beyond the solvers' own settings.
    pub const NONE: Caps = Caps {
        max_iter: usize::MAX,
        max_time_s: f64::INFINITY,
    };
}

/// The kind of a stage of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageKind {
    /// The deterministic DMOC solve.
    Deterministic,
    /// A reference point of the guide front of the scalarizations.
    Guide,
    /// An anchor of the scalarizations' region.
    Anchor,
    /// One scalarized solve (weighted sum, epsilon-constraint, NBI).
    Scalarization,
    /// One reference-point solve.
    ReferencePoint,
    /// One NSGA-II generation.
    Generation,
    /// A stage of the chance-constrained problem.
    Chance,
    /// A stage of the continuation in the uncertainty's spread ([`super::spread`]).
    Spread,
}

impl StageKind {
    /// The word progress lines use for a stage of this kind (`point`, `generation`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            StageKind::Deterministic => "deterministic",
            StageKind::Guide => "guide point",
            StageKind::Anchor => "anchor",
            StageKind::Scalarization => "point",
            StageKind::ReferencePoint => "point",
            StageKind::Generation => "generation",
            StageKind::Chance => "stage",
            StageKind::Spread => "spread stage",
        }
    }
}

/// One stage of a run: `k` of `of` of its kind, `unit` of the run's `units` (for the
/// estimated time left), and what it solves.
#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    /// What kind of stage this is.
    pub kind: StageKind,
    /// 1-based.
    pub k: usize,
    /// Number of stages of this kind; 0 when not known in advance (the guide walk ends when
    /// it covers the region).
    pub of: usize,
    /// 0-based index among all stages of the run.
    pub unit: usize,
    /// Number of stages of the whole run (0 when not known in advance).
    pub units: usize,
    /// What is solved, e.g. `ε = 0.9512`.
    pub label: String,
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}", self.kind.as_str(), self.k)?;
        if self.of > 0 {
            write!(f, "/{}", self.of)?;
        }
        if !self.label.is_empty() {
            write!(f, " ({})", self.label)?;
        }
        Ok(())
    }
}

/// Receives the progress of a run. Every method has a default that does nothing.
pub trait Observer {
    /// A stage begins.
    fn begin(&mut self, _stage: &Stage) {}
    /// A solver iteration (or an NSGA-II evaluation) of the current stage; `evaluations` is
    /// the run's number of passes over the samples so far.
    fn tick(&mut self, _iteration: usize, _evaluations: usize) {}
    /// The current stage ended; `line` says how (one line, no newline).
    fn end(&mut self, _line: &str) {}
    /// The front changed (a point finished or failed, an anchor or a generation ended):
    /// save it.
    fn save(&mut self, _state: &FrontState) -> Result<(), Error> {
        Ok(())
    }
}

/// An observer that ignores everything.
pub struct Silent;
impl Observer for Silent {}

/// An observer that calls `f(state)` after every change of the front (the old `on_point`
/// hooks).
pub struct OnSave<F>(pub F);
impl<F: FnMut(&FrontState) -> Result<(), Error>> Observer for OnSave<F> {
    fn save(&mut self, state: &FrontState) -> Result<(), Error> {
        (self.0)(state)
    }
}

/// How a capped solve ended.
#[derive(Debug, Clone)]
pub enum Solved {
    /// The solver ended by itself or at a cap (the status says which).
    Done(Box<Solution>),
    /// Stopped by the run's control: record nothing, end the run. The solver's last iterate
    /// comes along when the solve had started.
    Abandoned(StopReason, Option<Box<Solution>>),
}

/// `settings` with the solvers' own caps lowered to `caps` (see the module docs; the wall
/// clock itself is checked by [`capped_solve`]).
pub fn capped_settings(settings: &SolverSettings, caps: Caps) -> SolverSettings {
    let mut s = settings.clone();
    s.ipopt.max_iter = s.ipopt.max_iter.min(caps.max_iter);
    s.sqp.max_iter = s.sqp.max_iter.min(caps.max_iter);
    if caps.max_time_s.is_finite() {
        let threads = rayon::current_num_threads().max(1) as f64;
        let cpu = caps.max_time_s * threads;
        s.ipopt.max_cpu_time = Some(s.ipopt.max_cpu_time.map_or(cpu, |t| t.min(cpu)));
        s.sqp.max_time_s = Some(
            s.sqp
                .max_time_s
                .map_or(caps.max_time_s, |t| t.min(caps.max_time_s)),
        );
    }
    s
}

/// Ipopt's initial barrier parameter in front solves with limit constraints (unless the
/// user set `mu_init`): the objective of a reference-point problem is of order 10⁻² while
/// the barrier `μ Σ ln(slack)` over hundreds of limit rows, at Ipopt's default `μ₀ = 0.1`,
/// outweighs it and drives the iterates far into the interior (J1 forty times the
/// deterministic one on the arm of `tests/limits.rs`, no convergence in 3000 iterations);
/// with `μ₀ = 10⁻⁶` the same solves converge in 12–70 iterations.
pub(crate) const LIMIT_MU_INIT: &str = "1e-6";

/// `settings` for a solve, with [`LIMIT_MU_INIT`] when it has limit constraints.
pub(crate) fn with_limit_barrier(settings: &SolverSettings, constrained: bool) -> SolverSettings {
    let mut s = settings.clone();
    if constrained && !s.ipopt.extra.iter().any(|(k, _)| k == "mu_init") {
        s.ipopt.extra.push(("mu_init".into(), LIMIT_MU_INIT.into()));
    }
    s
}

/// Solve `nlp` under `caps` and the run's `control`, reporting iterations to `observer`
/// (see the module docs).
#[allow(clippy::too_many_arguments)]
pub fn capped_solve<P: Nlp + ?Sized>(
    kind: SolverKind,
    settings: &SolverSettings,
    caps: Caps,
    nlp: &mut P,
    warm: Option<&WarmStart>,
    control: &RunControl,
    observer: &mut dyn Observer,
) -> Result<Solved, Error> {
    if let Some(r) = control.stop_reason() {
        return Ok(Solved::Abandoned(r, None));
    }
    let s = capped_settings(settings, caps);
    let t0 = Instant::now();
    let timed_out = Cell::new(false);
    let stopped: Cell<Option<StopReason>> = Cell::new(None);
    let callback: IterCallback = Box::new(|info: &IterInfo| {
        observer.tick(info.iteration, control.evaluations());
        if let Some(r) = control.stop_reason() {
            stopped.set(Some(r));
            return false;
        }
        if t0.elapsed().as_secs_f64() > caps.max_time_s {
            timed_out.set(true);
            return false;
        }
        true
    });
    let result = solver::solve(kind, &s, nlp, warm, Some(callback));
    // an evaluation abandoned by the control (between two groups of samples) makes the solve
    // fail without the callback having seen the stop
    let failed = !result.as_ref().is_ok_and(|sol| sol.status.is_success());
    let stopped = stopped
        .get()
        .or_else(|| failed.then(|| control.stop_reason()).flatten());
    if let Some(r) = stopped {
        return Ok(Solved::Abandoned(r, result.ok().map(Box::new)));
    }
    let mut sol = result?;
    if sol.status == Status::UserStop && timed_out.get() {
        sol.status = Status::MaxIterations;
        sol.message = format!("wall-time cap of {} s per solve reached", caps.max_time_s);
    } else if sol.status == Status::MaxIterations && sol.iterations >= caps.max_iter {
        sol.message = format!("iteration cap of {} per solve reached", caps.max_iter);
    }
    Ok(Solved::Done(Box::new(sol)))
}

/// Whether an error of one inner solve concerns only that solve (a simulation that failed, a
/// non-finite value at some controls): the point fails and the run goes on. Other errors
/// (options, Ipopt itself, files) would repeat at every point and end the run.
pub fn is_point_error(e: &Error) -> bool {
    !matches!(
        e,
        Error::InvalidOption { .. } | Error::Ipopt(_) | Error::Io { .. } | Error::Parse { .. }
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hs;

    struct Ticks(usize);
    impl Observer for Ticks {
        fn tick(&mut self, _i: usize, _e: usize) {
            self.0 += 1;
        }
    }

    #[test]
    fn a_stage_of_unknown_count_shows_no_total() {
        let mut s = Stage {
            kind: StageKind::Guide,
            k: 2,
            of: 0,
            unit: 0,
            units: 5,
            label: "along +1".into(),
        };
        assert_eq!(s.to_string(), "guide point 2 (along +1)");
        s.of = 7;
        s.label.clear();
        assert_eq!(s.to_string(), "guide point 2/7");
    }

    #[test]
    fn a_set_stop_flag_abandons_the_solve_and_the_deadline_too() {
        let flag = Arc::new(AtomicBool::new(false));
        let control = RunControl::new().with_stop_flag(flag.clone());
        let caps = Caps {
            max_iter: 100,
            max_time_s: 10.0,
        };
        let mut p = hs::by_name("hs071").unwrap();
        let s = SolverSettings::default();
        let mut obs = Ticks(0);
        let r = capped_solve(
            SolverKind::Ipopt,
            &s,
            caps,
            &mut p,
            None,
            &control,
            &mut obs,
        );
        assert!(matches!(r, Ok(Solved::Done(ref s)) if s.status.is_success()));
        assert!(obs.0 > 0, "iterations are reported");
        flag.store(true, Ordering::Relaxed);
        let r = capped_solve(
            SolverKind::Ipopt,
            &s,
            caps,
            &mut p,
            None,
            &control,
            &mut obs,
        );
        assert!(matches!(
            r,
            Ok(Solved::Abandoned(StopReason::Interrupted, _))
        ));
        let past = RunControl::new().with_max_time(Some(0.0));
        let r = capped_solve(SolverKind::Sqp, &s, caps, &mut p, None, &past, &mut obs);
        assert!(matches!(r, Ok(Solved::Abandoned(StopReason::TimeLimit, _))));
    }

    #[test]
    fn the_iteration_cap_ends_as_max_iterations_for_both_solvers() {
        let caps = Caps {
            max_iter: 2,
            max_time_s: 10.0,
        };
        for kind in [SolverKind::Ipopt, SolverKind::Sqp] {
            let mut p = hs::by_name("hs071").unwrap();
            let r = capped_solve(
                kind,
                &SolverSettings::default(),
                caps,
                &mut p,
                None,
                &RunControl::new(),
                &mut Silent,
            )
            .unwrap();
            let Solved::Done(s) = r else {
                panic!("{kind}: abandoned")
            };
            assert_eq!(s.status, Status::MaxIterations, "{kind}: {}", s.message);
            assert!(s.message.contains("iteration cap of 2"), "{}", s.message);
        }
    }

    #[test]
    fn the_wall_time_cap_ends_as_max_iterations() {
        // a cap already spent when the first iteration reports
        let caps = Caps {
            max_iter: 1000,
            max_time_s: 1e-9,
        };
        let mut p = hs::by_name("hs071").unwrap();
        let r = capped_solve(
            SolverKind::Ipopt,
            &SolverSettings::default(),
            caps,
            &mut p,
            None,
            &RunControl::new(),
            &mut Silent,
        )
        .unwrap();
        let Solved::Done(s) = r else {
            panic!("abandoned")
        };
        assert_eq!(s.status, Status::MaxIterations);
        assert!(s.message.contains("wall-time cap"), "{}", s.message);
    }
}
