//! Multiobjective optimal control under uncertainty (the paper's sections III–V).
//!
//! - [`objectives`]: `F(u) = (Ĵ₁, Ĵ₂)` over the samples by single shooting, with the exact
//!   adjoint gradient and a Gauss–Newton Hessian, parallel over samples.
//! - [`refpoint`]: the reference-point NLP `min_u |s(F(u)) − T|²` (normalized objectives).
//! - [`front`]: the Pareto-front driver that walks targets along the front.
//! - [`scalarize`], [`methods`], [`nsga2`]: weighted sum, epsilon-constraint, NBI and NSGA-II
//!   on the same objectives; [`indicators`]: hypervolume, spacing, spread, coverage.

pub mod chance;
pub mod control;
pub mod front;
pub mod indicators;
pub mod methods;
pub mod nsga2;
pub mod refpoint;
pub mod scalarize;
pub mod settings;

pub use chance::{chance_constrained, ChanceProblem, ChanceResult, ChanceStage};
pub use control::{Observer, RunControl, StopReason};
pub use front::{FrontDriver, FrontState, ObjectivePoint, Origin, ParetoPoint};
pub use methods::{FrontMethod, FrontQuality, MethodDriver, MethodProgress, MethodSettings};
pub use refpoint::{Normalization, ReferencePointProblem};
pub use settings::{HessianChoice, ParetoSettings};
