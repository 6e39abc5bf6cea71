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
pub mod classes;
mod figures;
pub mod fingerprint;
mod model;
mod model_check;
mod problem;
mod run;
#[cfg(test)]
mod tests;

pub use build::{build, urdf_summary, MAX_DOF};
pub use classes::{Class, ClassReport, ClassSettings, Guess};
pub use model::{EndEffector, Goal, Model, ModelImpl, Motion, MotionCheck, OcpResult};
pub use problem::{better_class_notice, ChanceSpec, CheckReport, CheckRow, Problem};
pub use run::FrontRun;
