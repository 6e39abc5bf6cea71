//! The AMPL solver protocol: `dmoc STUB -AMPL`.
//!
//! AMPL, Pyomo and other modeling systems write `STUB.nl`, run `dmoc STUB -AMPL`, and read
//! back `STUB.sol` ([`super::sol`]). Options come from the environment variable
//! `dmoc_options` as whitespace-separated `key=value` pairs:
//! - `solver=ipopt|sqp` (default ipopt), `objno=N` (1-based, 0 = none),
//!   `integer=relax|refuse`, `outlev=N` (solver console output level; 0 = silent);
//! - every other `key=value` is passed to the chosen solver (e.g. `max_iter=100`, `tol=1e-9`).
//!
//! A `STUB.sol` left by an earlier run is removed first, so a caller never reads a stale
//! answer. The `.sol` file is then written whenever `STUB.nl` can be read, whatever the
//! outcome; the outcome is in `solve_result_num` ([`super::sol::solve_result_num`]): a
//! solve's status, or 501 (failure, the starting point as the solution) when no solve could
//! run — an invalid option (bad value or a name the solver does not know) or a solver error.
//! Those cases also return the error (the binary exits 1), so both ways of reporting agree.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use super::problem::{IntegerPolicy, NlOptions};
use super::sol::{solve_result_num, write_sol};
use crate::error::Error;
use crate::nlp::{IterCallback, IterInfo, Solution};
use crate::solver::{self, SolverKind, SolverSettings};

/// Name of the options environment variable.
pub const OPTIONS_ENV: &str = "dmoc_options";

/// Parsed `dmoc_options`.
#[derive(Debug, Clone)]
pub struct AmplOptions {
    /// The solver (`solver=ipopt|sqp`; default Ipopt).
    pub solver: SolverKind,
    /// The solver settings: quiet unless `outlev > 0`, with every other `key=value` applied.
    pub settings: SolverSettings,
    /// How the `.nl` file is set up (`objno`, `integer`).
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
    /// The `.sol` file written (`STUB.sol`).
    pub sol_path: PathBuf,
    /// The solver message written into the `.sol` file (version, solver, outcome, objective,
    /// iterations, time, warnings, options).
    pub message: String,
    /// The solve's result (the objective in the solver's sense, `min −f` for a maximization).
    pub solution: Solution,
    /// AMPL's `solve_result_num` of the status (0 optimal, 100 acceptable, 200 infeasible,
    /// 300 unbounded, 400 iteration limit, 401 stopped, 500 evaluation error, 501 failure).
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
    run_with(stub, options, None)
}

fn write_text(path: &Path, text: &str) -> Result<(), Error> {
    std::fs::write(path, text).map_err(|source| Error::Io {
        path: path.display().to_string(),
        source,
    })
}

/// [`run`], stopping the solve (status `user_stop`, code 401) when `stop` is set.
pub fn run_with(
    stub: &Path,
    options: &str,
    stop: Option<&AtomicBool>,
) -> Result<AmplOutcome, Error> {
    let nl = nl_path(stub);
    let sol_path = nl.with_extension("sol");
    match std::fs::remove_file(&sol_path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(source) => {
            return Err(Error::Io {
                path: sol_path.display().to_string(),
                source,
            })
        }
    }
    // No solve: a .sol with code 501 and the error as the message (when the .nl reads).
    let no_solve = |p: &super::NlProblem, e: Error| -> Result<AmplOutcome, Error> {
        let s = failed_solution(p, &e.to_string());
        let message = format!("dmoc {}: {}", env!("CARGO_PKG_VERSION"), s.message);
        write_text(&sol_path, &write_sol(p, &s, &message))?;
        Err(e)
    };
    let opts = match AmplOptions::parse(options) {
        Ok(o) => o,
        Err(e) => {
            return match super::load(&nl, &NlOptions::default()) {
                Ok(p) => no_solve(&p, e),
                Err(_) => Err(e),
            }
        }
    };
    let mut p = super::load(&nl, &opts.nl)?;
    let callback: Option<IterCallback> = stop
        .map(|flag| Box::new(move |_: &IterInfo| !flag.load(Ordering::Relaxed)) as IterCallback);
    let s = match solver::solve(opts.solver, &opts.settings, &mut p, None, callback) {
        Ok(s) => s,
        Err(e) => return no_solve(&p, e),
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
    write_text(&sol_path, &write_sol(&p, &s, &message))?;
    Ok(AmplOutcome {
        sol_path,
        message,
        solve_result_num: solve_result_num(s.status),
        solution: s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stub(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("dmoc-ampl-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let stub = dir.join("tiny");
        std::fs::write(stub.with_extension("nl"), TINY_NL).unwrap();
        stub
    }

    /// A text `.nl` written for this test: `min (x₀ − 1)² + (x₁ − 2)²` s.t. `x₀ + x₁ ≤ 2`
    /// (optimum `(0.5, 1.5)`, objective 0.5).
    const TINY_NL: &str = "g3 1 1 0\n 2 1 1 0 0\n 0 1 0 0 0 0\n 0 0\n 0 2 0\n 0 0 0 1\n \
        0 0 0 0 0\n 2 2\n 0 0\n 0 0 0 0 0\nC0\nn0\nO0 0\no0\no5\no0\nv0\nn-1\nn2\no5\n\
        o0\nv1\nn-2\nn2\nr\n1 2\nb\n3\n3\nk1\n1\nJ0 2\n0 1\n1 1\nG0 2\n0 0\n1 0\n";

    fn code(sol: &Path) -> i32 {
        let text = std::fs::read_to_string(sol).unwrap();
        let last = text.trim_end().lines().last().unwrap().to_string();
        last.split_whitespace().last().unwrap().parse().unwrap()
    }

    #[test]
    fn option_errors_write_a_failure_sol_instead_of_leaving_a_stale_one() {
        let stub = stub("opts");
        let sol = stub.with_extension("sol");
        let ok = run(&stub, "").unwrap();
        assert_eq!(ok.solve_result_num, 0, "{}", ok.message);
        assert!((ok.solution.x[0] - 0.5).abs() < 1e-6, "{:?}", ok.solution.x);
        assert_eq!(code(&sol), 0);
        // a bad value: error, and the .sol says failure (not the earlier success)
        let e = run(&stub, "max_iter=abc").unwrap_err();
        assert!(e.to_string().contains("max_iter"), "{e}");
        assert_eq!(code(&sol), 501);
        assert!(std::fs::read_to_string(&sol).unwrap().contains("max_iter"));
        // an unknown name: the same (before: exit 0 with code 501)
        run(&stub, "").unwrap();
        let e = run(&stub, "no_such_option=1").unwrap_err();
        assert!(e.to_string().contains("no_such_option"), "{e}");
        assert_eq!(code(&sol), 501);
        // a stop request: user stop
        let stop = AtomicBool::new(true);
        let o = run_with(&stub, "", Some(&stop)).unwrap();
        assert_eq!(o.solve_result_num, 401);
        assert_eq!(code(&sol), 401);
        // an unreadable .nl: no .sol at all, not a stale one
        std::fs::write(stub.with_extension("nl"), "garbage").unwrap();
        assert!(run(&stub, "").is_err());
        assert!(!sol.exists());
        let _ = std::fs::remove_dir_all(stub.parent().unwrap());
    }
}
