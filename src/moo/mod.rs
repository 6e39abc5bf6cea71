//! Multiobjective optimal control under uncertainty (the paper's sections III–V).
//!
//! Every optimizer here works on the object-safe [`crate::objectives::UncertainObjectives`]
//! (`F(u) = (Ĵ₁, Ĵ₂)` over the samples with exact adjoint gradients and a Gauss–Newton
//! Hessian, [`crate::sampling`] evaluates them):
//!
//! - `refpoint`: the reference-point NLP `min_u |s(F(u)) − T|²` (normalized objectives).
//! - `front`: the Pareto-front driver that walks targets along the front.
//! - `scalarize`, `methods`, `nsga2`: weighted sum, epsilon-constraint, NBI and NSGA-II
//!   on the same objectives; [`indicators`]: hypervolume, spacing, spread, coverage.
//! - [`state`]: what a front computation produced (the schema of `front.json`).
//! - [`chance`]: the chance-constrained problem; [`control`]: caps, stops and progress.
//! - [`merge`]: the fronts of several homotopy classes merged into the global front.
//! - [`spread`]: a front's start by continuation in the uncertainty's spread, when samples
//!   cannot be simulated at the deterministic controls.

pub mod chance;
pub mod control;
pub(crate) mod front;
pub mod indicators;
pub mod merge;
pub(crate) mod methods;
pub(crate) mod nsga2;
pub(crate) mod refpoint;
pub(crate) mod scalarize;
mod settings;
pub mod spread;
pub mod state;

pub use crate::config::{MethodSettings, Nsga2Settings};
pub use chance::{ChanceCaps, ChanceResult, ChanceStage};
pub use control::{Observer, RunControl, Silent, Stage, StageKind};
pub(crate) use front::FrontDriver;
pub use merge::merge_class_fronts;
pub(crate) use methods::MethodDriver;
pub use nsga2::{Nsga2Checkpoint, SavedIndividual};
pub use refpoint::Normalization;
pub(crate) use refpoint::ReferencePointProblem;
pub use settings::{HessianChoice, ParetoSettings};
pub use state::{
    ClassDominated, FrontClass, FrontMethod, FrontQuality, FrontState, MethodProgress,
    ObjectivePoint, Origin, ParetoPoint, SpreadStage, SpreadStart, StopReason, Timing,
};
