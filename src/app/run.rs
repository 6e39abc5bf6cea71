//! The value type of a front run: what [`super::Problem::front`] and the fingerprint of a
//! front ([`super::fingerprint`]) read, apart from the problem itself.

use crate::config::{MethodSettings, ParetoSettings};
use crate::moo::FrontMethod;
use crate::solver::{SolverKind, SolverSettings};

/// What a front run computes: the method, the solver, its settings and the front's settings
/// (the `[pareto]` and `[methods]` sections of a problem file). [`super::Problem::front_run`] gives
/// the problem's own.
#[derive(Debug, Clone, Default)]
pub struct FrontRun {
    /// The front method.
    pub method: FrontMethod,
    /// The solver of every inner problem.
    pub solver: SolverKind,
    /// Its settings (the inner solves run at `pareto.tol`).
    pub settings: SolverSettings,
    /// The front's settings.
    pub pareto: ParetoSettings,
    /// Settings of the methods other than the reference point.
    pub methods: MethodSettings,
}
