//! The application layer: the one place that goes from a problem file to results.
//!
//! ```text
//!   ProblemFile (problem_file.rs, a schema)
//!     └─ build ─▶ Model (this module): system + task + deterministic OCP, any n = 1..=12
//!                  ├─ solve_ocp ─▶ DmocProblem (dmoc/) ─▶ solver ─▶ OcpResult        dmoc ocp
//!                  ├─ samples   ─▶ Samples (uncertainty/)
//!                  ├─ objectives(samples) ─▶ dyn UncertainObjectives (moo/objectives.rs)
//!                  │     └─ front methods (moo/) ─▶ FrontState                        dmoc pareto
//!                  │     └─ chance constraint (moo/chance.rs) ─▶ ChanceResult           dmoc chance
//!                  └─ figure data (final-state clouds, nominal motions) ─▶ report/     figures
//! ```
//!
//! A [`Model`] hides the dimension: the mechanics, the integrator, the transcription and the
//! sampled objectives are generic over the number of degrees of freedom `N` (fixed-size
//! arrays, no allocation in the hot loops), and [`build`] picks `N` from the problem file and
//! returns the instance behind this object-safe trait. Everything above it — the solvers, the
//! front methods, the reports — works on `dyn` interfaces and is compiled once.

mod build;
mod model;
mod pipeline;

pub use build::{build, urdf_summary, MAX_DOF};
pub use model::{EndEffector, ModelImpl, Motion, OcpResult};
pub use pipeline::{
    chance, chance_with, check_samples, figure_data, front, pareto_front, pareto_front_with,
    run_front, samples, samples_of, solve_ocp, CheckReport, CheckRow, FrontRun,
};

use crate::error::Error;
use crate::moo::UncertainObjectives;
use crate::nlp::{Nlp, WarmStart};
use crate::solver::{SolverKind, SolverSettings};
use crate::uncertainty::Samples;

/// A problem file's system, task and deterministic optimal control problem, built once.
pub trait Model: Send + Sync {
    /// The problem's name (recorded in front.json).
    fn name(&self) -> &str;
    /// Degrees of freedom `n`.
    fn dof(&self) -> usize;
    /// Controls `m` per interval.
    fn num_controls(&self) -> usize;
    /// Intervals `K`.
    fn intervals(&self) -> usize;
    /// Final time `t_f` (s).
    fn t_final(&self) -> f64;
    /// Names of the coordinates.
    fn coordinate_names(&self) -> Vec<String>;
    /// Names of the terminal residual components.
    fn residual_names(&self) -> Vec<String>;
    /// Names of the system parameters, in order.
    fn param_names(&self) -> Vec<String>;
    /// Nominal parameter values.
    fn nominal_params(&self) -> &[f64];
    /// Bounds of one interval's controls (`m` entries each), if any.
    fn control_bounds(&self) -> Option<(Vec<f64>, Vec<f64>)>;
    /// The DMOC transcription of the deterministic problem.
    fn transcription(&self) -> Result<Box<dyn Nlp + '_>, Error>;
    /// Solve the deterministic problem.
    fn solve_ocp(
        &self,
        kind: SolverKind,
        settings: &SolverSettings,
        warm: Option<&WarmStart>,
    ) -> Result<OcpResult, Error>;
    /// The expectation objectives over `samples` (full parameter vectors).
    fn objectives<'a>(&'a self, samples: &'a Samples) -> Box<dyn UncertainObjectives + 'a>;
    /// Simulate the system under controls `u` with parameters `params`.
    fn simulate(&self, u: &[f64], params: &[f64]) -> Result<Motion, Error>;
    /// The terminal residual `r(q, q̇; p)`.
    fn terminal_residual(&self, q: &[f64], qdot: &[f64], params: &[f64]) -> Vec<f64>;
    /// An end effector's position and velocity `(x, y, vx, vy)` for systems that have one
    /// (the arm's tip, the cart-pole's pole tip).
    fn end_effector(&self, q: &[f64], qdot: &[f64], params: &[f64]) -> Option<[f64; 4]>;
}
