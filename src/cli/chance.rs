//! `dmoc chance [FILE.toml] --alpha A --tolerance TOL [--width W] [--json]`: minimize the
//! control effort subject to the smoothed `P(|r| > TOL) ≤ A` over the file's samples.

use std::path::PathBuf;
use std::process::ExitCode;

use dmoc::moo::chance::ChanceCaps;
use dmoc::moo::RunControl;
use dmoc::solver::SolverKind;

use super::progress::Progress;
use super::signals::Signals;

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
    /// Iteration cap of each stage.
    #[arg(long, default_value_t = ChanceCaps::default().max_iter)]
    max_iter: usize,
    /// Wall-time cap of each stage, seconds.
    #[arg(long, value_parser = super::pareto::parse_seconds, default_value_t = ChanceCaps::default().max_time_s)]
    solve_time: f64,
    /// Stop the whole run after SECONDS.
    #[arg(long, value_name = "SECONDS", value_parser = super::pareto::parse_seconds)]
    max_time: Option<f64>,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
    /// No progress lines.
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(a: Args, signals: &Signals) -> anyhow::Result<ExitCode> {
    let pf = super::ocp::load(&a.file)?;
    let kind = a.solver.unwrap_or(pf.solver.name);
    let mut settings = pf.solver.settings(kind)?;
    for o in &a.options {
        settings.set(kind, o)?;
    }
    let caps = ChanceCaps {
        max_iter: a.max_iter,
        max_time_s: a.solve_time,
    };
    let control = RunControl::new()
        .with_stop_flag(signals.flag.clone())
        .with_max_time(a.max_time);
    let mut progress = Progress::new(a.quiet || a.json);
    let name = pf.name.clone();
    let spec = dmoc::app::ChanceSpec {
        tolerance: a.tolerance,
        width: a.width * a.tolerance,
        alpha: a.alpha,
    };
    let r = dmoc::Problem::from_problem_file(pf)
        .and_then(|p| p.chance(spec, kind, &settings, caps, &control, &mut progress));
    progress.clear();
    let r = r?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "dmoc chance: {} with {} samples, failure |r| > {}, alpha {}",
            name, r.samples, r.tolerance, r.alpha
        );
        let d = r.deterministic;
        println!(
            "  deterministic       J1 {:>9.4}  P~ {:.4}  P {:.4}  E[Y] {:.4e}",
            d[0], d[1], d[2], d[3]
        );
        let stages = [
            ("CVaR stage", r.cvar_stage.as_ref()),
            ("chance-constrained", Some(&r.probability_stage)),
        ];
        for (name, s) in stages {
            let Some(s) = s else {
                let why = if d[1] <= r.alpha {
                    "the deterministic controls satisfy P~ <= alpha"
                } else {
                    "the guarded solve from the deterministic controls succeeded"
                };
                println!("  {name:<19} skipped: {why}");
                continue;
            };
            println!(
                "  {name:<19} J1 {:>9.4}  P~ {:.4}  P {:.4}  E[Y] {:.4e}  {} ({} iterations, {} sample passes, {:.2} s)",
                s.j1, s.probability, s.probability_sharp, s.mean_miss, s.status, s.iterations, s.sample_passes, s.time_s
            );
        }
        if let Some(why) = &r.infeasible {
            println!("  {why}");
        }
    }
    Ok(if r.probability_stage.status.is_success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
