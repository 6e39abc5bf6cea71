//! The solver contract and choosing a solver by name.
//!
//! [`Solver`] is what Ipopt ([`IpoptSolver`]) and the built-in SQP ([`SqpSolver`]) have in
//! common: solve an [`Nlp`] from its start or a [`WarmStart`], with an optional
//! per-iteration callback, ending in a [`Solution`] whose [`crate::nlp::Status`] says how it
//! ended, or in a typed [`Error`] when no meaningful solve happened. Both check the problem (`nlp/validate.rs`) and their settings
//! before evaluating anything, and turn callback panics and NaN/∞ outputs into errors.
//! Settings are built and checked with [`IpoptOptions::builder`] / [`SqpOptions::builder`]
//! ([`settings`]).
//!
//! [`solve`] with a [`SolverKind`] and [`SolverSettings`] is the one entry point the CLI, the
//! transcriptions and the Pareto driver use, so that every problem can be solved by each
//! solver and compared.

pub mod settings;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::ipopt::{IpoptOptions, IpoptSolver};
use crate::nlp::{IterCallback, Nlp, Solution, WarmStart};
use crate::sqp::{SqpOptions, SqpSolver};
pub use settings::{IpoptOptionsBuilder, SqpOptionsBuilder};

/// A nonlinear-programming solver (see the module docs for the contract).
///
/// The trait is object safe: `Box<dyn Solver>` ([`SolverSettings::solver`]) picks a solver at
/// run time. `IpoptSolver` and `SqpSolver` also have inherent generic `solve`/`solve_with`
/// methods with the same contract, without dynamic dispatch.
pub trait Solver {
    /// Which solver this is.
    fn kind(&self) -> SolverKind;

    /// Solve `nlp`, from `warm.x` when a warm start is given (with its multipliers where the
    /// solver uses them), calling `callback` once per iteration (returning `false` stops the
    /// solve with [`crate::nlp::Status::UserStop`]).
    fn solve_with<'a>(
        &self,
        nlp: &'a mut dyn Nlp,
        warm: Option<&'a WarmStart>,
        callback: Option<IterCallback<'a>>,
    ) -> Result<Solution, Error>;

    /// Solve `nlp` from its own starting point.
    fn solve(&self, nlp: &mut dyn Nlp) -> Result<Solution, Error> {
        self.solve_with(nlp, None, None)
    }
}

impl Solver for IpoptSolver {
    fn kind(&self) -> SolverKind {
        SolverKind::Ipopt
    }

    fn solve_with<'a>(
        &self,
        nlp: &'a mut dyn Nlp,
        warm: Option<&'a WarmStart>,
        callback: Option<IterCallback<'a>>,
    ) -> Result<Solution, Error> {
        IpoptSolver::solve_with(self, nlp, warm, callback)
    }
}

impl Solver for SqpSolver {
    fn kind(&self) -> SolverKind {
        SolverKind::Sqp
    }

    fn solve_with<'a>(
        &self,
        nlp: &'a mut dyn Nlp,
        warm: Option<&'a WarmStart>,
        callback: Option<IterCallback<'a>>,
    ) -> Result<Solution, Error> {
        SqpSolver::solve_with(self, nlp, warm, callback)
    }
}

/// The solvers dmoc can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    /// Ipopt 3.11.9 (interior point, sparse, MUMPS).
    #[default]
    Ipopt,
    /// The built-in dense SQP solver ([`crate::sqp`]).
    Sqp,
}

impl SolverKind {
    /// Every solver, in the order of tables (`dmoc compare` runs each).
    pub const ALL: &'static [SolverKind] = &[SolverKind::Ipopt, SolverKind::Sqp];

    /// The solver's name as on the command line and in JSON (`ipopt`, `sqp`).
    pub fn as_str(self) -> &'static str {
        match self {
            SolverKind::Ipopt => "ipopt",
            SolverKind::Sqp => "sqp",
        }
    }
}

impl std::fmt::Display for SolverKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for SolverKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        match s.to_ascii_lowercase().as_str() {
            "ipopt" => Ok(SolverKind::Ipopt),
            "sqp" => Ok(SolverKind::Sqp),
            other => Err(Error::InvalidOption {
                name: "solver".into(),
                reason: format!("unknown solver `{other}` (known: ipopt, sqp)"),
            }),
        }
    }
}

/// Settings of every solver; only the chosen one is used.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SolverSettings {
    /// Options of Ipopt (a problem file's `[solver] options` apply when `name = "ipopt"`).
    pub ipopt: IpoptOptions,
    /// Options of the built-in SQP (a problem file's `[solver] options` apply when
    /// `name = "sqp"`).
    pub sqp: SqpOptions,
}

impl SolverSettings {
    /// Apply a `key=value` option to the chosen solver's settings.
    pub fn set(&mut self, kind: SolverKind, key_value: &str) -> Result<(), Error> {
        match kind {
            SolverKind::Ipopt => self.ipopt.set(key_value),
            SolverKind::Sqp => self.sqp.set(key_value),
        }
    }

    /// Set the convergence tolerance of every solver (Ipopt's `tol`, SQP's scaled KKT `tol`).
    pub fn set_tolerance(&mut self, tol: f64) {
        self.ipopt.tol = tol;
        self.sqp.tol = tol;
    }

    /// The chosen solver with its settings.
    pub fn solver(&self, kind: SolverKind) -> Box<dyn Solver> {
        match kind {
            SolverKind::Ipopt => Box::new(IpoptSolver::new(self.ipopt.clone())),
            SolverKind::Sqp => Box::new(SqpSolver::new(self.sqp.clone())),
        }
    }

    /// Console output of the chosen solver on (`true`) or off.
    pub fn verbose(&mut self, on: bool) {
        self.ipopt.print_level = if on { 5 } else { 0 };
        self.sqp.print_level = i32::from(on);
    }
}

/// Solve `nlp` with the chosen solver (through [`Solver`], so with its whole contract).
pub fn solve<'a, P: Nlp + ?Sized>(
    kind: SolverKind,
    settings: &SolverSettings,
    nlp: &'a mut P,
    warm: Option<&'a WarmStart>,
    callback: Option<IterCallback<'a>>,
) -> Result<Solution, Error> {
    // `&mut P` is itself an `Nlp` (forwarding), so unsized problems work too.
    let mut nlp = nlp;
    match kind {
        SolverKind::Ipopt => Solver::solve_with(
            &IpoptSolver::new(settings.ipopt.clone()),
            &mut nlp,
            warm,
            callback,
        ),
        SolverKind::Sqp => Solver::solve_with(
            &SqpSolver::new(settings.sqp.clone()),
            &mut nlp,
            warm,
            callback,
        ),
    }
}
