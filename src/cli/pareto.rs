//! `dmoc pareto [FILE.toml] [--solver S] [--points N] [--out DIR] [--resume DIR] [--no-figures]`:
//! the robot-arm Pareto front under uncertainty (the paper's main result), with its figures
//! (`dmoc::report::figures`).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use dmoc::moo::{pareto_front_with, FrontMethod, FrontState, HessianChoice, ParetoPoint};
use dmoc::report;
use dmoc::solver::SolverKind;

#[derive(clap::Args)]
pub struct Args {
    /// Problem file (default: the built-in robot arm).
    file: Option<PathBuf>,
    /// Front method: reference-point (the paper's), weighted-sum, epsilon-constraint, nbi or
    /// nsga2.
    #[arg(long, default_value = "reference-point")]
    method: FrontMethod,
    /// Region `lo,hi` of the scalarizations, in units of the deterministic J1 (default: the
    /// file's `[methods] region`, 0.88,1.22).
    #[arg(long, value_delimiter = ',', num_args = 2)]
    region: Option<Vec<f64>>,
    /// NSGA-II population and generations `P,G`.
    #[arg(long, value_delimiter = ',', num_args = 2)]
    nsga2: Option<Vec<usize>>,
    /// Solver for the reference-point problems (default: the file's).
    #[arg(long)]
    solver: Option<SolverKind>,
    /// Number of Pareto points (default: the file's, 36).
    #[arg(long)]
    points: Option<usize>,
    /// Hessian of the reference-point problems: gauss-newton or quasi-newton.
    #[arg(long, value_parser = parse_hessian)]
    hessian: Option<HessianChoice>,
    /// Output directory for front.json, front.csv and the figures.
    #[arg(long, default_value = "out/robot-arm")]
    out: PathBuf,
    /// Continue the run saved in DIR/front.json (writes back to DIR).
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Solver option `key=value` (repeatable); `tol=X` is also the tolerance of the
    /// reference-point solves (the file's `[pareto] tol`).
    #[arg(long = "option", short = 'o')]
    options: Vec<String>,
    /// Do not write the figures (SVG) after the run.
    #[arg(long)]
    no_figures: bool,
}

fn parse_hessian(s: &str) -> Result<HessianChoice, String> {
    match s {
        "gauss-newton" => Ok(HessianChoice::GaussNewton),
        "quasi-newton" => Ok(HessianChoice::QuasiNewton),
        _ => Err("expected gauss-newton or quasi-newton".into()),
    }
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut pf = super::ocp::load(&a.file)?;
    let out = a.resume.clone().unwrap_or(a.out.clone());
    let resume = match &a.resume {
        Some(dir) => Some(report::read_front_json(&dir.join("front.json"))?),
        None => None,
    };
    let kind = a
        .solver
        .or(resume.as_ref().map(|s| s.solver))
        .unwrap_or(pf.solver.name);
    let mut settings = pf.solver.settings(kind)?;
    for o in &a.options {
        settings.set(kind, o)?;
    }
    let mut pareto = pf.pareto.clone().unwrap_or_default();
    // The reference-point solves run at `[pareto] tol` (it replaces the solver's own `tol`):
    // an explicit `-o tol=X` is meant for them too.
    if let Some(t) = a.options.iter().rev().find_map(|o| {
        let (k, v) = o.split_once('=')?;
        (k.trim() == "tol").then(|| v.trim().parse::<f64>().ok())?
    }) {
        pareto.tol = t;
    }
    if let Some(n) = a.points {
        pareto.points = n;
    }
    if let Some(h) = a.hessian {
        pareto.hessian = h;
    }
    pf.pareto = Some(pareto.clone());
    let mut ms = pf.methods.clone().unwrap_or_default();
    if let Some(r) = &a.region {
        ms.region = [r[0], r[1]];
    }
    if let Some(g) = &a.nsga2 {
        ms.nsga2.population = g[0];
        ms.nsga2.generations = g[1];
    }
    pf.methods = Some(ms);
    std::fs::create_dir_all(&out)?;
    let tty = std::io::stdout().is_terminal();
    let json = out.join("front.json");
    let csv = out.join("front.csv");
    println!(
        "dmoc pareto: {} by {} with {}, {} points requested, output in {}",
        pf.name,
        a.method,
        kind,
        pareto.points,
        out.display()
    );
    let total = pareto.points;
    let on_point = |state: &FrontState, p: &ParetoPoint| {
        report::write_front_json(&json, state)?;
        report::write_atomic(&csv, report::front_csv(state).as_bytes())?;
        let done = state.points.len();
        let bar = if tty {
            let w = 20 * done / total.max(1);
            format!("[{}{}] ", "#".repeat(w.min(20)), " ".repeat(20 - w.min(20)))
        } else {
            String::new()
        };
        println!(
            "{bar}{done:>3}/{total} along {:>+3}  J1 {:>10.5}  J2 {:.5e}  target ({:.4}, {:.4e})  {} iter  {:.2} s{}",
            p.along,
            p.j1,
            p.j2,
            p.target[0],
            p.target[1],
            p.iterations,
            p.time_s,
            if p.pushes > 0 { format!("  ({} pushes)", p.pushes) } else { String::new() }
        );
        Ok(())
    };
    let state = pareto_front_with(&pf, a.method, kind, &settings, resume, on_point)?;
    report::write_front_json(&json, &state)?;
    report::write_atomic(&csv, report::front_csv(&state).as_bytes())?;
    println!(
        "deterministic J1 {:.5} J2 {:.5e}; {} Pareto points ({} samples) in {:.2} s total, {:.3} s per point",
        state.deterministic.j1,
        state.deterministic.j2,
        state.points.len(),
        state.samples,
        state.timing.total_s,
        state.timing.per_point_s
    );
    if let Some(q) = &state.quality {
        let i = &q.indicators;
        println!(
            "{}: hypervolume {:.6} (reference point ({:.4}, {:.4}), normalized), spacing {:.4}, \
             spread {:.4}; {} evaluations (passes V/G/GN {:?}), {} points discarded",
            q.method,
            i.hypervolume,
            i.reference_point[0],
            i.reference_point[1],
            i.spacing,
            i.spread,
            q.evaluations,
            q.sample_passes,
            q.discarded
        );
    }
    let arm = pf.system.two_link().is_ok();
    if !a.no_figures && !arm {
        println!("figures: drawn for the two-link arm only");
    }
    if !a.no_figures && arm && !state.points.is_empty() {
        for f in report::figures::write_all(&pf, &state, &out)? {
            println!("figure {}", f.display());
        }
    }
    Ok(if state.complete {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
