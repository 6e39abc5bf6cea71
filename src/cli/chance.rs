//! `dmoc chance [FILE.toml] --alpha A --tolerance TOL [--width W] [--json]`: minimize the
//! control effort subject to the smoothed `P(|r| > TOL) ≤ A` over the file's samples.

use std::path::PathBuf;
use std::process::ExitCode;

use dmoc::solver::SolverKind;

#[derive(clap::Args)]
pub struct Args {
    /// Problem file (default: the built-in robot arm).
    file: Option<PathBuf>,
    /// Allowed probability of failure.
    #[arg(long, default_value_t = 0.1)]
    alpha: f64,
    /// Failure: a terminal miss |r| above this (m and m/s combined, as in Y = |r|²).
    #[arg(long, default_value_t = 0.3)]
    tolerance: f64,
    /// Width of the logistic step, relative to the tolerance.
    #[arg(long, default_value_t = 0.2)]
    width: f64,
    /// Solver (default: the file's).
    #[arg(long)]
    solver: Option<SolverKind>,
    /// Solver option `key=value` (repeatable).
    #[arg(long = "option", short = 'o')]
    options: Vec<String>,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let pf = super::ocp::load(&a.file)?;
    let kind = a.solver.unwrap_or(pf.solver.name);
    let mut settings = pf.solver.settings(kind)?;
    for o in &a.options {
        settings.set(kind, o)?;
    }
    let r = dmoc::app::chance(
        &pf,
        kind,
        &settings,
        a.tolerance,
        a.width * a.tolerance,
        a.alpha,
    )?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "dmoc chance: {} with {} samples, failure |r| > {}, alpha {}",
            pf.name, r.samples, r.tolerance, r.alpha
        );
        let d = r.deterministic;
        println!(
            "  deterministic       J1 {:>9.4}  P~ {:.4}  P {:.4}  E[Y] {:.4e}",
            d[0], d[1], d[2], d[3]
        );
        for (name, s) in [
            ("CVaR stage", &r.cvar_stage),
            ("chance-constrained", &r.probability_stage),
        ] {
            println!(
                "  {name:<19} J1 {:>9.4}  P~ {:.4}  P {:.4}  E[Y] {:.4e}  {} ({} iterations, {} sample passes, {:.2} s)",
                s.j1, s.probability, s.probability_sharp, s.mean_miss, s.status, s.iterations, s.sample_passes, s.time_s
            );
        }
    }
    Ok(if r.probability_stage.status.is_success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
