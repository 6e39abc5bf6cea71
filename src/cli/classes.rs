//! `dmoc classes [FILE.toml] [--json] [--starts N] [--seed S] [--turns T]`: the homotopy
//! classes of the deterministic problem (`dmoc::app::classes`).

use std::path::PathBuf;
use std::process::ExitCode;

use dmoc::app::{ClassReport, ClassSettings};
use dmoc::Problem;

#[derive(clap::Args)]
pub struct Args {
    /// Problem file (default: the built-in robot arm, problems/two_link.toml).
    file: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    search: SearchArgs,
}

/// The options of the search for classes, shared with `ocp --global` and `pareto --global`.
#[derive(clap::Args, Default)]
pub struct SearchArgs {
    /// Seeded random initial guesses beside the structured ones (default: the file's
    /// `[classes] starts`, 8).
    #[arg(long)]
    starts: Option<usize>,
    /// Seed of the random guesses (default: `[classes] seed`, 1).
    #[arg(long)]
    seed: Option<u64>,
    /// Whole turns each way of every angle's final configuration (default: `[classes]
    /// turns`, 1).
    #[arg(long)]
    turns: Option<usize>,
}

impl SearchArgs {
    /// The file's settings with the command line's.
    pub fn settings(&self, file: Option<&ClassSettings>) -> anyhow::Result<ClassSettings> {
        let mut s = file.cloned().unwrap_or_default();
        if let Some(n) = self.starts {
            anyhow::ensure!(
                n >= 1,
                "--starts 0: at least one random guess is needed beside the structured ones"
            );
            s.starts = n;
        }
        if let Some(v) = self.seed {
            s.seed = v;
        }
        if let Some(t) = self.turns {
            s.turns = t;
        }
        s.validate()?;
        Ok(s)
    }
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let pf = match &a.file {
        Some(p) => dmoc::problem_file::ProblemFile::load(p)?,
        None => dmoc::problem_file::ProblemFile::builtin()?,
    };
    let settings = a.search.settings(pf.classes.as_ref())?;
    let problem = Problem::from_problem_file(pf)?.with_class_settings(settings)?;
    let t = std::time::Instant::now();
    let report = problem.classes_with(&mut |line| eprintln!("{line}"))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_table(&report);
        println!("time           {:.2} s", t.elapsed().as_secs_f64());
    }
    Ok(if report.classes.is_empty() {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

/// The classes as a table, best first.
pub fn print_table(r: &ClassReport) {
    println!(
        "problem        {}: {} guesses, {} classes{}",
        r.problem,
        r.guesses,
        r.classes.len(),
        if r.no_class.is_empty() {
            String::new()
        } else {
            format!(" ({} guesses gave none)", r.no_class.len())
        }
    );
    let angles: Vec<&str> = r
        .coordinates
        .iter()
        .zip(&r.angles)
        .filter_map(|(c, &a)| a.then_some(c.as_str()))
        .collect();
    println!(
        "angles         {}",
        if angles.is_empty() {
            "none (declare them with [system] angles)".to_string()
        } else {
            angles.join(", ")
        }
    );
    println!(
        "{:>3}  {:>14}  {:>12}  {:<10} {:>5} {:>6}  {:<14} final q ({})",
        "#",
        "J1",
        "J2 at det.",
        "status",
        "iter",
        "starts",
        "turns",
        r.coordinates.join(", ")
    );
    for (i, c) in r.classes.iter().enumerate() {
        let list = |v: Vec<String>| format!("({})", v.join(", "));
        let turns = c
            .turns
            .as_ref()
            .map(|t| list(t.iter().map(|v| v.to_string()).collect()))
            .unwrap_or_else(|| "-".into());
        let j2 = c
            .j2_at_deterministic
            .map_or("-".to_string(), |v| format!("{v:.4e}"));
        println!(
            "{:>3}  {:>14.8}  {:>12}  {:<10} {:>5} {:>6}  {:<14} {}{}",
            i + 1,
            c.j1,
            j2,
            c.status.to_string(),
            c.iterations,
            c.starts,
            turns,
            list(c.q_final.iter().map(|v| format!("{v:.4}")).collect()),
            if r.file_class == Some(i) {
                "  <- the file's guess"
            } else {
                ""
            }
        );
    }
}
