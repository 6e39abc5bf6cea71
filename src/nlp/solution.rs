//! How a solve ended ([`Status`]) and what it produced ([`Solution`]), common to all solvers.

use serde::{Deserialize, Serialize};

/// How a solve ended. This is not an error: every status comes with a [`Solution`] holding
/// the last iterate. Real errors (invalid problems, panicking callbacks, non-finite values)
/// are [`crate::Error`]s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// The KKT conditions hold to the requested tolerance.
    Optimal,
    /// The KKT conditions hold to the looser "acceptable" tolerance only.
    Acceptable,
    /// The constraints could not be satisfied: the solver converged to a point of locally
    /// minimal infeasibility (Ipopt's "infeasible problem detected", SQP's elastic mode).
    Infeasible,
    /// The objective decreases without bound on the feasible set (or iterates diverge).
    Unbounded,
    /// The iteration (or time, or evaluation) limit was reached first.
    MaxIterations,
    /// The problem could not be evaluated at points the solver needed and it could not
    /// recover (repeated [`super::EvalError`]s, e.g. during restoration).
    EvaluationError,
    /// The intermediate callback asked to stop.
    UserStop,
    /// Any other failure of the algorithm (restoration failed, step too small, numerical
    /// trouble in the linear algebra).
    Failure,
    /// The solver converged, but its solution is not a motion of the system: the forward
    /// simulation of its controls does not reproduce its nodes, or the mass matrix is not
    /// positive definite along them (DMOC only, set after the solve by
    /// [`crate::vi::resolution::check`]; never set by a solver).
    Unresolved,
}

impl Status {
    /// `Optimal` or `Acceptable`.
    pub fn is_success(self) -> bool {
        matches!(self, Status::Optimal | Status::Acceptable)
    }

    /// Short lowercase name, as in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Optimal => "optimal",
            Status::Acceptable => "acceptable",
            Status::Infeasible => "infeasible",
            Status::Unbounded => "unbounded",
            Status::MaxIterations => "max_iterations",
            Status::EvaluationError => "evaluation_error",
            Status::UserStop => "user_stop",
            Status::Failure => "failure",
            Status::Unresolved => "unresolved",
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Number of calls of each evaluation callback during a solve.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct EvalCounts {
    /// Calls of [`super::Nlp::objective`].
    pub objective: usize,
    /// Calls of [`super::Nlp::gradient`].
    pub gradient: usize,
    /// Calls of [`super::Nlp::constraints`].
    pub constraints: usize,
    /// Calls of [`super::Nlp::jacobian_values`].
    pub jacobian: usize,
    /// Calls of [`super::Nlp::hessian_values`] (0 with a quasi-Newton Hessian).
    pub hessian: usize,
}

/// The result of a solve: last iterate, multipliers and statistics.
///
/// Multiplier sign convention (Ipopt's): the Lagrangian is
/// `f(x) + λᵀ g(x) - z_Lᵀ(x - x_L) + z_Uᵀ(x - x_U)` with `z_L, z_U ≥ 0`, so at a KKT point
/// `∇f + Jᵀλ - z_L + z_U = 0`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// How the solve ended; `x` is the last iterate whatever the status.
    pub status: Status,
    /// Final primal point.
    pub x: Vec<f64>,
    /// Objective at `x`.
    pub objective: f64,
    /// Constraint values `g(x)`.
    pub constraints: Vec<f64>,
    /// Constraint multipliers `λ`.
    pub constraint_multipliers: Vec<f64>,
    /// Lower-bound multipliers `z_L ≥ 0`.
    pub lower_bound_multipliers: Vec<f64>,
    /// Upper-bound multipliers `z_U ≥ 0`.
    pub upper_bound_multipliers: Vec<f64>,
    /// Largest bound or constraint violation at `x`.
    pub constraint_violation: f64,
    /// Major iterations.
    pub iterations: usize,
    /// Calls of each evaluation callback.
    pub evaluations: EvalCounts,
    /// Wall time of the solve in seconds.
    pub time_s: f64,
    /// The solver's own wording of the outcome.
    pub message: String,
}

impl Solution {
    /// Multipliers for a warm start of the next solve.
    pub fn warm_start(&self) -> WarmStart {
        WarmStart {
            x: self.x.clone(),
            constraint_multipliers: Some(self.constraint_multipliers.clone()),
            lower_bound_multipliers: Some(self.lower_bound_multipliers.clone()),
            upper_bound_multipliers: Some(self.upper_bound_multipliers.clone()),
        }
    }
}

/// A starting point with optional multipliers, e.g. from a previous [`Solution`].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct WarmStart {
    /// The starting point (`n` entries; replaces [`super::Nlp::initial_point`]).
    pub x: Vec<f64>,
    /// Constraint multipliers `λ` (`m` entries), if known: with them Ipopt's
    /// `warm_start_init_point` is switched on, and the SQP uses them in its first exact Hessian.
    pub constraint_multipliers: Option<Vec<f64>>,
    /// Lower-bound multipliers `z_L ≥ 0` (`n` entries), if known (Ipopt, with `λ`).
    pub lower_bound_multipliers: Option<Vec<f64>>,
    /// Upper-bound multipliers `z_U ≥ 0` (`n` entries), if known (Ipopt, with `λ`).
    pub upper_bound_multipliers: Option<Vec<f64>>,
}

impl WarmStart {
    /// Primal point only.
    pub fn primal(x: Vec<f64>) -> Self {
        WarmStart {
            x,
            ..Default::default()
        }
    }
}

/// What an intermediate callback sees once per iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterInfo {
    /// The iteration number (0 at the starting point).
    pub iteration: usize,
    /// The objective `f(x)` at the current iterate.
    pub objective: f64,
    /// Primal infeasibility.
    pub inf_pr: f64,
    /// Dual infeasibility.
    pub inf_du: f64,
    /// Barrier parameter (Ipopt) or 0.
    pub mu: f64,
    /// Step norm.
    pub step_norm: f64,
    /// `true` while Ipopt is in its feasibility restoration phase.
    pub restoration: bool,
}

/// Per-iteration callback: return `false` to stop the solve (status [`Status::UserStop`]).
pub type IterCallback<'a> = Box<dyn FnMut(&IterInfo) -> bool + 'a>;
