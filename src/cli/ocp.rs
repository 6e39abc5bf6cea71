//! `dmoc ocp [FILE.toml] [--solver S] [--json]`: the deterministic DMOC solve.

use std::path::PathBuf;
use std::process::ExitCode;

use dmoc::problem_file::ProblemFile;
use dmoc::solver::SolverKind;
use dmoc::Problem;

#[derive(clap::Args)]
pub struct Args {
    /// Problem file (default: the built-in robot arm, problems/two_link.toml).
    file: Option<PathBuf>,
    /// Solver (default: the file's).
    #[arg(long)]
    solver: Option<SolverKind>,
    /// Solver option `key=value` (repeatable; added to the file's).
    #[arg(long = "option", short = 'o')]
    options: Vec<String>,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    json: bool,
    /// Show the solver's console output.
    #[arg(long, short)]
    verbose: bool,
    /// The best class's solution (`dmoc classes`) instead of the file's guess's.
    #[arg(long)]
    global: bool,
    #[command(flatten)]
    search: super::classes::SearchArgs,
}

/// Load the problem file named on the command line, or the built-in one.
pub fn load(file: &Option<PathBuf>) -> anyhow::Result<ProblemFile> {
    Ok(match file {
        Some(p) => ProblemFile::load(p)?,
        None => ProblemFile::builtin()?,
    })
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let pf = load(&a.file)?;
    let kind = a.solver.unwrap_or(pf.solver.name);
    let mut settings = pf.solver.settings(kind)?;
    settings.verbose(a.verbose);
    for o in &a.options {
        settings.set(kind, o)?;
    }
    let classes = a.search.settings(pf.classes.as_ref())?;
    let options: Vec<String> = pf
        .solver
        .options
        .iter()
        .chain(&a.options)
        .cloned()
        .collect();
    let problem = Problem::from_problem_file(pf)?
        .with_solver(kind, &options)?
        .with_class_settings(classes)?;
    let file_arg = a.file.as_ref().map(|f| f.display().to_string());
    let mut notice = None;
    let (r, class_line) = if a.global {
        let report = problem.classes_with(&mut |line| eprintln!("{line}"))?;
        let Some(best) = report.best() else {
            anyhow::bail!(
                "no guess of the search gave an optimal motion ({} guesses: {})",
                report.guesses,
                report
                    .no_class
                    .iter()
                    .map(|m| format!("{}: {}", m.label, m.outcome))
                    .take(3)
                    .collect::<Vec<_>>()
                    .join("; ")
            );
        };
        let file = report
            .file_class
            .map(|f| {
                format!(
                    "; the file's guess gives class {} (J1 {:.4})",
                    f + 1,
                    report.classes[f].j1
                )
            })
            .unwrap_or_else(|| "; the file's guess gives no class".into());
        let line = format!(
            "1 of {} (the best J1 of {} guesses, guess `{}`){file}",
            report.classes.len(),
            report.guesses,
            best.guess.label
        );
        let r = best.solution.clone();
        (r, Some(line))
    } else {
        let r = problem.ocp_with(kind, &settings, None)?;
        if let Some(b) = problem.better_class(&r)? {
            notice = Some(dmoc::app::better_class_notice(&r, &b, file_arg.as_deref()));
        }
        (r, None)
    };
    if a.json {
        let mut v = serde_json::to_value(&r)?;
        if let (Some(l), Some(m)) = (&class_line, v.as_object_mut()) {
            m.insert("class".into(), l.clone().into());
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
        if let Some(n) = &notice {
            eprintln!("{n}");
        }
    } else {
        if let Some(l) = &class_line {
            println!("class          {l}");
        }
        println!(
            "problem        {} ({} variables, {} constraints)",
            r.problem, r.n_variables, r.n_constraints
        );
        println!("solver         {}", r.solver);
        if r.status == dmoc::nlp::Status::Unresolved {
            println!(
                "status         {} (the solver said {})",
                r.status, r.solution.status
            );
        } else {
            println!("status         {}", r.status);
        }
        println!("J1             {:.10}", r.j1);
        println!("max violation  {:.3e}", r.max_violation);
        let list = |v: &[f64], prec: usize| -> String {
            let items: Vec<String> = v.iter().map(|x| format!("{x:.prec$}")).collect();
            format!("({})", items.join(", "))
        };
        println!(
            "q final        {} [{}]",
            list(&r.q_final, 6),
            r.coordinates.join(", ")
        );
        println!("qdot final     {}", list(&r.qdot_final, 6));
        let rmax = r.residual.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        println!(
            "terminal       |r|inf = {rmax:.2e} over {} components",
            r.residual.len()
        );
        if let Some(t) = r.tip_final {
            println!(
                "tip final      ({:.6}, {:.6}) m, velocity ({:.2e}, {:.2e}) m/s",
                t[0], t[1], t[2], t[3]
            );
        }
        println!("resolution     {}", r.resolution.summary());
        let miss = r.replay_miss();
        // the discrete motion converges as K⁻²: the intervals for a miss of 1e-3
        let advice = if miss > 1e-3 && miss.is_finite() {
            let k = (r.controls.len() as f64 * (miss / 1e-3).sqrt()).ceil();
            format!("; about {k} intervals for a continuous-time miss of 1e-3 (docs/resolution.md)")
        } else {
            String::new()
        };
        println!(
            "continuous     replay of the controls (RK4): {:.2e} from the nodes, terminal |r|inf {:.2e} (replay error {:.1e}){advice}",
            r.replay.max_node_gap, miss, r.replay.accuracy
        );
        println!("iterations     {}", r.iterations);
        println!("time           {:.2} ms", r.time_s * 1e3);
        if let Some(n) = &notice {
            println!("{n}");
        }
    }
    Ok(if r.status.is_success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
