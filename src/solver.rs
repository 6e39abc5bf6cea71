//! Choosing a solver by name: the one entry point the CLI, the transcriptions and the
//! Pareto driver use, so that every problem can be solved by each solver and compared.

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::ipopt::{IpoptOptions, IpoptSolver};
use crate::nlp::{IterCallback, Nlp, Solution, WarmStart};
use crate::sqp::{SqpOptions, SqpSolver};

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
    pub const ALL: &'static [SolverKind] = &[SolverKind::Ipopt, SolverKind::Sqp];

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
    pub ipopt: IpoptOptions,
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

    /// Set the convergence tolerance of every solver (Ipopt's `tol`).
    pub fn set_tolerance(&mut self, tol: f64) {
        self.ipopt.tol = tol;
    }

    /// Console output of the chosen solver on (`true`) or off.
    pub fn verbose(&mut self, on: bool) {
        self.ipopt.print_level = if on { 5 } else { 0 };
        self.sqp.print_level = i32::from(on);
    }
}

/// Solve `nlp` with the chosen solver.
pub fn solve<'a, P: Nlp + ?Sized>(
    kind: SolverKind,
    settings: &SolverSettings,
    nlp: &'a mut P,
    warm: Option<&'a WarmStart>,
    callback: Option<IterCallback<'a>>,
) -> Result<Solution, Error> {
    match kind {
        SolverKind::Ipopt => {
            IpoptSolver::new(settings.ipopt.clone()).solve_with(nlp, warm, callback)
        }
        SolverKind::Sqp => SqpSolver::new(settings.sqp.clone()).solve_with(nlp, warm, callback),
    }
}
