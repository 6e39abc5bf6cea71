//! `dmoc hs [NAME] [--solver S]`: solve built-in problems with a known optimum.

use std::process::ExitCode;

use dmoc::hs;
use dmoc::solver::{self, SolverKind, SolverSettings};

#[derive(clap::Args)]
pub struct Args {
    /// Only this problem (default: all).
    name: Option<String>,
    /// Solver to use.
    #[arg(long, default_value = "ipopt")]
    solver: SolverKind,
    /// Solver option `key=value` (repeatable).
    #[arg(long = "option", short = 'o')]
    options: Vec<String>,
    /// Show the solver's own console output.
    #[arg(long, short)]
    verbose: bool,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut settings = SolverSettings::default();
    settings.verbose(a.verbose);
    for o in &a.options {
        settings.set(a.solver, o)?;
    }
    let problems: Vec<_> = hs::all()
        .into_iter()
        .filter(|p| a.name.as_deref().is_none_or(|n| n == p.name))
        .collect();
    if problems.is_empty() {
        anyhow::bail!("no built-in problem named {:?}", a.name.unwrap_or_default());
    }
    println!(
        "{:<12} {:>3} {:>3} {:<14} {:>16} {:>10} {:>5} {:>9}",
        "problem", "n", "m", "status", "objective", "rel.err", "iter", "time"
    );
    let mut misses = 0;
    for p in problems {
        let mut nlp = p.build();
        let s = solver::solve(a.solver, &settings, &mut nlp, None, None)?;
        let err = p
            .fstar
            .map(|f| hs::relative_error(s.objective, f))
            .unwrap_or(f64::NAN);
        if !(err <= 1e-5) {
            misses += 1;
        }
        use dmoc::nlp::Nlp;
        println!(
            "{:<12} {:>3} {:>3} {:<14} {:>16.9e} {:>10.1e} {:>5} {:>8.1}ms",
            p.name,
            nlp.num_variables(),
            nlp.num_constraints(),
            s.status.as_str(),
            s.objective,
            err,
            s.iterations,
            s.time_s * 1e3
        );
    }
    Ok(if misses == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
