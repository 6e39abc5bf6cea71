//! `dmoc compare [NAME|FILE.nl|DIR…] [--solvers ipopt,sqp] [--json FILE] [--repeat N]`: solve
//! problems with each solver and print the comparison table (see [`dmoc::compare`]).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use dmoc::compare;
use dmoc::solver::{SolverKind, SolverSettings};

#[derive(clap::Args)]
pub struct Args {
    /// Built-in problem names, `.nl` files or folders of `.nl` files (reference optima from
    /// their `fstar.csv`); default: all built-in problems with a known optimum.
    names: Vec<String>,
    /// Skip `.nl` problems with more variables than this (e.g. to keep dense SQP fast).
    #[arg(long)]
    max_n: Option<usize>,
    /// Solvers to compare, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "ipopt,sqp")]
    solvers: Vec<SolverKind>,
    /// Also write rows, per-solver summary and disagreements as JSON to FILE.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Solve each problem N times and report the median time.
    #[arg(long, default_value_t = 1)]
    repeat: usize,
    /// Relative tolerance for "reached the reference optimum" and for solver agreement.
    #[arg(long, default_value_t = 1e-5)]
    tol: f64,
    /// Ipopt option `key=value` (repeatable).
    #[arg(long = "ipopt-option")]
    ipopt_options: Vec<String>,
    /// SQP option `key=value` (repeatable).
    #[arg(long = "sqp-option")]
    sqp_options: Vec<String>,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut settings = SolverSettings::default();
    for o in &a.ipopt_options {
        settings.set(SolverKind::Ipopt, o)?;
    }
    for o in &a.sqp_options {
        settings.set(SolverKind::Sqp, o)?;
    }
    let (paths, names): (Vec<&String>, Vec<&String>) = a
        .names
        .iter()
        .partition(|n| n.ends_with(".nl") || Path::new(n.as_str()).is_dir());
    let mut cases = compare::builtin_cases();
    if !names.is_empty() {
        if let Some(bad) = names.iter().find(|n| !cases.iter().any(|c| &c.name == **n)) {
            anyhow::bail!("no built-in problem named {bad:?} (see `dmoc hs`)");
        }
        cases.retain(|c| names.contains(&&c.name));
    } else if !a.names.is_empty() {
        // only .nl inputs
        cases.clear();
    }
    let paths: Vec<PathBuf> = paths.into_iter().map(PathBuf::from).collect();
    let mut nl = compare::nl_cases(&paths)?;
    if let Some(max_n) = a.max_n {
        nl.retain(|c| c.build().map_or(true, |p| p.num_variables() <= max_n));
    }
    cases.extend(nl);
    let rows = compare::run(&cases, &a.solvers, &settings, a.repeat);
    print!("{}", compare::format_table(&rows));
    let summary = compare::summarize(&rows, a.tol);
    println!();
    for s in &summary {
        println!(
            "{:<6} solved {:>3}/{:<3} reached f* (rel {:.0e}) {:>3}/{:<3} total time {:.2} ms",
            s.solver.as_str(),
            s.solved,
            s.problems,
            s.tol,
            s.reached,
            s.with_reference,
            s.total_time_s * 1e3
        );
    }
    let dis = compare::disagreements(&rows, a.tol);
    for (p, sa, fa, sb, fb) in &dis {
        println!("disagreement on {p}: {sa} {fa:.10e} vs {sb} {fb:.10e}");
    }
    if let Some(path) = &a.json {
        let doc = serde_json::json!({
            "rows": rows,
            "summary": summary,
            "disagreements": dis.iter().map(|(p, sa, fa, sb, fb)| serde_json::json!({
                "problem": p, "solver_a": sa, "objective_a": fa, "solver_b": sb, "objective_b": fb
            })).collect::<Vec<_>>(),
        });
        std::fs::write(path, serde_json::to_string_pretty(&doc)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(if dis.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
