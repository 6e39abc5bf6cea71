//! The AMPL solver protocol: `dmoc STUB -AMPL`.
//!
//! AMPL, Pyomo and other modeling systems write `STUB.nl`, run `dmoc STUB -AMPL`, and read
//! back `STUB.sol` ([`super::sol`]). Options come from the environment variable
//! `dmoc_options` as whitespace-separated `key=value` pairs:
//! - `solver=ipopt|sqp` (default ipopt), `objno=N` (1-based, 0 = none),
//!   `integer=relax|refuse`, `outlev=N` (solver console output level; 0 = silent);
//! - every other `key=value` is passed to the chosen solver (e.g. `max_iter=100`, `tol=1e-9`).
//!
//! The `.sol` file is written whenever the problem could be read and solved, whatever the
//! outcome; the outcome is in `solve_result_num` ([`super::sol::solve_result_num`]).

use std::path::{Path, PathBuf};

use super::problem::{IntegerPolicy, NlOptions};
use super::sol::{solve_result_num, write_sol};
use crate::error::Error;
use crate::nlp::Solution;
use crate::solver::{self, SolverKind, SolverSettings};

/// Name of the options environment variable.
pub const OPTIONS_ENV: &str = "dmoc_options";

/// Parsed `dmoc_options`.
#[derive(Debug, Clone)]
pub struct AmplOptions {
    pub solver: SolverKind,
    pub settings: SolverSettings,
    pub nl: NlOptions,
    /// The accepted options as given (echoed in the solver message).
    pub echo: Vec<String>,
}

impl AmplOptions {
    /// Parse an options string (whitespace-separated `key=value`).
    pub fn parse(text: &str) -> Result<Self, Error> {
        let pairs: Vec<(String, String)> = text
            .split_whitespace()
            .map(|t| {
                t.split_once('=')
                    .map(|(k, v)| (k.to_string(), v.to_string()))
                    .ok_or_else(|| Error::InvalidOption {
                        name: t.to_string(),
                        reason: "expected key=value".into(),
                    })
            })
            .collect::<Result<_, _>>()?;
        let mut solver = SolverKind::default();
        for (k, v) in &pairs {
            if k == "solver" {
                solver = v.parse()?;
            }
        }
        let mut settings = SolverSettings::default();
        settings.verbose(false);
        let mut nl = NlOptions::default();
        let mut echo = Vec::new();
        for (k, v) in &pairs {
            let bad = |reason: &str| Error::InvalidOption {
                name: k.clone(),
                reason: format!("{reason} (got `{v}`)"),
            };
            match k.as_str() {
                "solver" => {}
                "objno" => nl.objno = v.parse().map_err(|_| bad("expected an integer"))?,
                "integer" => {
                    nl.integer = match v.as_str() {
                        "relax" => IntegerPolicy::Relax,
                        "refuse" => IntegerPolicy::Refuse,
                        _ => return Err(bad("expected relax or refuse")),
                    }
                }
                "outlev" => {
                    let l: i32 = v.parse().map_err(|_| bad("expected an integer"))?;
                    settings.verbose(l > 0);
                }
                "wantsol" => {}
                _ => settings.set(solver, &format!("{k}={v}"))?,
            }
            echo.push(format!("{k}={v}"));
        }
        Ok(AmplOptions {
            solver,
            settings,
            nl,
            echo,
        })
    }
}

/// What [`run`] did.
#[derive(Debug, Clone)]
pub struct AmplOutcome {
    pub sol_path: PathBuf,
    pub message: String,
    pub solution: Solution,
    pub solve_result_num: i32,
}

fn failed_solution(p: &super::NlProblem, message: &str) -> Solution {
    use crate::nlp::{EvalCounts, Nlp, Status};
    let mut x = vec![0.0; p.num_variables()];
    p.initial_point(&mut x);
    Solution {
        status: Status::Failure,
        x,
        objective: f64::NAN,
        constraints: Vec::new(),
        constraint_multipliers: Vec::new(),
        lower_bound_multipliers: Vec::new(),
        upper_bound_multipliers: Vec::new(),
        constraint_violation: f64::NAN,
        iterations: 0,
        evaluations: EvalCounts::default(),
        time_s: 0.0,
        message: format!("solver error: {message}"),
    }
}

/// `STUB` → `STUB.nl` (a given `.nl` extension is kept).
pub fn nl_path(stub: &Path) -> PathBuf {
    if stub.extension().is_some_and(|e| e == "nl") {
        stub.to_path_buf()
    } else {
        PathBuf::from(format!("{}.nl", stub.display()))
    }
}

/// Read `STUB.nl`, solve it, write `STUB.sol`.
pub fn run(stub: &Path, options: &str) -> Result<AmplOutcome, Error> {
    let opts = AmplOptions::parse(options)?;
    let nl = nl_path(stub);
    let sol_path = nl.with_extension("sol");
    let mut p = super::load(&nl, &opts.nl)?;
    // A solver error (not a status) still produces a .sol (solve_result_num 501, the
    // starting point) so that the caller learns about the failure.
    let s = match solver::solve(opts.solver, &opts.settings, &mut p, None, None) {
        Ok(s) => s,
        Err(e) => failed_solution(&p, &e.to_string()),
    };
    let mut message = format!(
        "dmoc {} ({}): {}; objective {}",
        env!("CARGO_PKG_VERSION"),
        opts.solver,
        s.message,
        p.file_objective(s.objective)
    );
    message.push_str(&format!("\n{} iterations, {:.3} s", s.iterations, s.time_s));
    for w in &p.warnings {
        message.push_str(&format!("\nwarning: {w}"));
    }
    if !opts.echo.is_empty() {
        message.push_str(&format!("\noptions: {}", opts.echo.join(" ")));
    }
    let text = write_sol(&p, &s, &message);
    std::fs::write(&sol_path, text).map_err(|source| Error::Io {
        path: sol_path.display().to_string(),
        source,
    })?;
    Ok(AmplOutcome {
        sol_path,
        message,
        solve_result_num: solve_result_num(s.status),
        solution: s,
    })
}
