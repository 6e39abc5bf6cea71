//! `dmoc solve FILE.nl`: solve an AMPL `.nl` file with either solver and print a summary
//! (or one JSON object with `--json`).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use dmoc::moo::control::{capped_solve, Caps, RunControl, Silent, Solved};
use dmoc::nl::{self, IntegerPolicy, NlOptions};
use dmoc::nlp::{Bounds, Nlp, Status};
use dmoc::solver::{SolverKind, SolverSettings};

use super::signals::Signals;

#[derive(clap::Args)]
pub struct Args {
    /// The `.nl` file (text or binary).
    file: PathBuf,
    /// Solver to use.
    #[arg(long, default_value = "ipopt")]
    solver: SolverKind,
    /// Solver option `key=value` (repeatable).
    #[arg(long = "option", short = 'o')]
    options: Vec<String>,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    json: bool,
    /// Integer variables: `relax` (solve as continuous, with a warning) or `refuse`.
    #[arg(long, default_value = "relax", value_parser = ["relax", "refuse"])]
    integer: String,
    /// Objective to use (1-based, 0 = none).
    #[arg(long, default_value_t = 1)]
    objno: usize,
    /// Write the solution as an AMPL `.sol` file.
    #[arg(long)]
    sol: Option<PathBuf>,
    /// Show the solver's own console output.
    #[arg(long, short)]
    verbose: bool,
    /// Stop the solve after SECONDS of wall time (status max_iterations; also Ipopt's
    /// `max_cpu_time` and the SQP's `max_time_s` unless they are lower).
    #[arg(long, value_name = "SECONDS", value_parser = super::pareto::parse_seconds)]
    max_time: Option<f64>,
}

/// Everything `dmoc solve --json` prints.
#[derive(serde::Serialize)]
pub struct Report {
    pub problem: String,
    pub file: String,
    pub solver: String,
    pub status: String,
    pub objective: f64,
    pub x: Vec<f64>,
    pub constraint_violation: f64,
    pub iterations: usize,
    pub time_s: f64,
    pub setup_s: f64,
    pub n: usize,
    pub m: usize,
    pub message: String,
    pub warnings: Vec<String>,
}

pub fn run(a: Args, signals: &Signals) -> anyhow::Result<ExitCode> {
    let mut settings = SolverSettings::default();
    settings.verbose(a.verbose);
    for o in &a.options {
        settings.set(a.solver, o)?;
    }
    let opts = NlOptions {
        objno: a.objno,
        integer: if a.integer == "refuse" {
            IntegerPolicy::Refuse
        } else {
            IntegerPolicy::Relax
        },
        ..Default::default()
    };
    let t0 = Instant::now();
    let mut p = nl::load(&a.file, &opts)?;
    let setup_s = t0.elapsed().as_secs_f64();
    if !a.json {
        for w in &p.warnings {
            eprintln!("warning: {w}");
        }
    }
    let caps = Caps {
        max_time_s: a.max_time.unwrap_or(f64::INFINITY),
        ..Caps::NONE
    };
    let control = RunControl::new().with_stop_flag(signals.flag.clone());
    let (s, stopped) = match capped_solve(
        a.solver,
        &settings,
        caps,
        &mut p,
        None,
        &control,
        &mut Silent,
    )? {
        Solved::Done(s) => (*s, false),
        Solved::Abandoned(_, Some(mut s)) => {
            s.status = Status::UserStop;
            s.message = format!("stopped by {}", signals.name());
            (*s, true)
        }
        Solved::Abandoned(_, None) => anyhow::bail!("stopped by {}", signals.name()),
    };
    let bounds = Bounds::of(&p);
    let violation = bounds.max_violation(&s.x, &s.constraints);
    if let Some(path) = &a.sol {
        let text = nl::sol::write_sol(&p, &s, &format!("dmoc ({}): {}", a.solver, s.message));
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    let r = Report {
        problem: p.name.clone(),
        file: a.file.display().to_string(),
        solver: a.solver.to_string(),
        status: s.status.to_string(),
        objective: p.file_objective(s.objective),
        x: s.x.clone(),
        constraint_violation: violation,
        iterations: s.iterations,
        time_s: s.time_s,
        setup_s,
        n: p.num_variables(),
        m: p.num_constraints(),
        message: s.message.clone(),
        warnings: p.warnings.clone(),
    };
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "problem               {} (n = {}, m = {})",
            r.problem, r.n, r.m
        );
        println!("solver                {}", r.solver);
        println!("status                {} ({})", r.status, r.message);
        println!("objective             {:.12e}", r.objective);
        println!("constraint violation  {:.3e}", r.constraint_violation);
        println!("iterations            {}", r.iterations);
        println!(
            "time                  {:.3} s (read + set-up {:.3} s)",
            r.time_s, r.setup_s
        );
    }
    Ok(if stopped {
        ExitCode::from(signals.exit_code().unwrap_or(130))
    } else if s.status.is_success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
