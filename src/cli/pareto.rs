//! `dmoc pareto [FILE.toml] [--method M] [--points N] [--out DIR | --resume DIR] [--force]
//! [--max-time S] [--quiet] [--no-figures]`: the Pareto front under uncertainty (the paper's
//! main result by default), with its figures (`dmoc::report::figures`).
//!
//! The output folder is locked for the run (`DIR/.dmoc.lock`); a finished or partial front in
//! it is never overwritten without `--force` (or continued with `--resume DIR`). `front.json`
//! and `front.csv` are rewritten atomically after every finished point. SIGINT / SIGTERM stop
//! the run cleanly (exit 130 / 143), `--max-time` too (exit 1); both print how to resume.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use dmoc::app::FrontRun;
use dmoc::moo::{FrontMethod, FrontState, HessianChoice, RunControl, StopReason};
use dmoc::report;
use dmoc::solver::SolverKind;
use dmoc::Problem;

use super::progress::Progress;
use super::signals::Signals;

#[derive(clap::Args)]
pub struct Args {
    /// Problem file (default: the built-in robot arm).
    file: Option<PathBuf>,
    /// Front method: reference-point (the paper's), weighted-sum, epsilon-constraint, nbi or
    /// nsga2 (default: reference-point, or the method of the run given to --resume).
    #[arg(long)]
    method: Option<FrontMethod>,
    /// Region `LO,HI` of the scalarizations, in units of the deterministic J1 (default: the
    /// file's `[methods] region`, 0.88,1.22).
    #[arg(long, value_name = "LO,HI", value_parser = parse_pair::<f64>)]
    region: Option<(f64, f64)>,
    /// NSGA-II population and generations `P,G`.
    #[arg(long, value_name = "P,G", value_parser = parse_pair::<usize>)]
    nsga2: Option<(usize, usize)>,
    /// Solver for the inner problems (default: the file's).
    #[arg(long)]
    solver: Option<SolverKind>,
    /// Number of Pareto points (default: the file's, 36).
    #[arg(long)]
    points: Option<usize>,
    /// Hessian of the inner problems: gauss-newton or quasi-newton.
    #[arg(long, value_parser = parse_hessian)]
    hessian: Option<HessianChoice>,
    /// Output directory for front.json, front.csv and the figures.
    #[arg(long, default_value = "out/robot-arm")]
    out: PathBuf,
    /// Continue the run saved in DIR/front.json (writes back to DIR).
    #[arg(long, value_name = "DIR", conflicts_with = "force")]
    resume: Option<PathBuf>,
    /// Overwrite a front already in the output directory.
    #[arg(long)]
    force: bool,
    /// Stop the whole run after SECONDS (cleanly, with every finished point saved).
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    max_time: Option<f64>,
    /// Iteration cap of every inner solve (default: the file's `[pareto] max_iter`, 3000).
    #[arg(long)]
    max_iter: Option<usize>,
    /// Wall-time cap of every inner solve in seconds (default: `[pareto] max_time_s`, 120).
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    solve_time: Option<f64>,
    /// Solver option `key=value` (repeatable); `tol=X` is also the tolerance of the
    /// reference-point solves (the file's `[pareto] tol`).
    #[arg(long = "option", short = 'o')]
    options: Vec<String>,
    /// Do not write the figures (SVG) after the run.
    #[arg(long)]
    no_figures: bool,
    /// No progress output (the summary and errors only).
    #[arg(long, short)]
    quiet: bool,
    /// The global front: fronts in the most promising homotopy classes (`dmoc classes`),
    /// each in DIR/class-N, merged into one non-dominated front in DIR.
    #[arg(long)]
    global: bool,
    /// With --global: how many classes get a front (default: every class whose
    /// deterministic point no other class's dominates, at most 4).
    #[arg(long, value_name = "K", requires = "global")]
    classes: Option<usize>,
    #[command(flatten)]
    search: super::classes::SearchArgs,
}

/// `A,B` (as `--help` writes it).
pub fn parse_pair<T: std::str::FromStr>(s: &str) -> Result<(T, T), String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    match parts.as_slice() {
        [a, b] => match (a.parse(), b.parse()) {
            (Ok(a), Ok(b)) => Ok((a, b)),
            _ => Err(format!("expected two numbers A,B (got `{s}`)")),
        },
        _ => Err(format!(
            "expected two values separated by a comma (got `{s}`)"
        )),
    }
}

/// A positive, finite number of seconds.
pub fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        _ => Err(format!("expected a positive number of seconds (got `{s}`)")),
    }
}

fn parse_hessian(s: &str) -> Result<HessianChoice, String> {
    match s {
        "gauss-newton" => Ok(HessianChoice::GaussNewton),
        "quasi-newton" => Ok(HessianChoice::QuasiNewton),
        _ => Err("expected gauss-newton or quasi-newton".into()),
    }
}

/// The lock file of an output directory.
pub const LOCK_FILE: &str = ".dmoc.lock";

/// Create `dir` and lock it for this process (the lock goes with the process).
///
/// The lock file `DIR/.dmoc.lock` is opened without following a symbolic link
/// (`O_NOFOLLOW`, and a link there is refused with its name), never truncated or written, and
/// must be a regular file: a link planted there cannot make a run create, truncate or lock a
/// file outside the folder.
pub fn lock_dir(dir: &Path) -> anyhow::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
    let path = dir.join(LOCK_FILE);
    let link = || {
        anyhow::anyhow!(
            "{} is a symbolic link; dmoc does not follow it (it would lock, or create, the file \
             it points to, outside {}): remove it",
            path.display(),
            dir.display()
        )
    };
    let not_file = || {
        anyhow::anyhow!(
            "{} is not a regular file; remove it (dmoc keeps its lock there)",
            path.display()
        )
    };
    if let Ok(m) = std::fs::symlink_metadata(&path) {
        if m.file_type().is_symlink() {
            return Err(link());
        }
        if !m.is_file() {
            return Err(not_file());
        }
    }
    // O_NOFOLLOW: a link planted between the check and here is refused by open(2) itself
    // (ELOOP); O_NONBLOCK: a FIFO planted there does not block the open
    let f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(&path)
        .map_err(|e| match e.raw_os_error() {
            Some(libc::ELOOP) => link(),
            _ => anyhow::Error::new(e).context(format!("cannot create {}", path.display())),
        })?;
    if !f
        .metadata()
        .with_context(|| format!("cannot read {}", path.display()))?
        .is_file()
    {
        return Err(not_file());
    }
    match f.try_lock() {
        Ok(()) => Ok(f),
        Err(std::fs::TryLockError::WouldBlock) => anyhow::bail!(
            "another dmoc run is writing into {} (it holds {}); wait for it or choose another \
             --out",
            dir.display(),
            path.display()
        ),
        Err(std::fs::TryLockError::Error(e)) => {
            Err(e).with_context(|| format!("cannot lock {}", path.display()))
        }
    }
}

/// Files of a run in its output directory.
const OUTPUTS: &[&str] = &[
    "front.json",
    "front.csv",
    report::figures::FIG1,
    report::figures::FIG2,
    report::figures::FIG3_FRONT,
    report::figures::FIG3_TRAJECTORIES,
    report::figures::FIG4,
    report::figures::FIG5,
];

pub fn run(a: Args, signals: &Signals) -> anyhow::Result<ExitCode> {
    let mut pf = super::ocp::load(&a.file)?;
    let out = a.resume.clone().unwrap_or(a.out.clone());
    let _lock = lock_dir(&out)?;
    // temporaries of writes that never reached their rename (a killed run): this run holds
    // the lock, so no writer of this folder is running
    for p in report::remove_stale_temporaries(&out, OUTPUTS)? {
        if !a.quiet {
            eprintln!("removed a stale temporary file {}", p.display());
        }
    }
    let json = out.join("front.json");
    let csv = out.join("front.csv");
    if a.classes == Some(0) {
        anyhow::bail!("--classes 0: a global front needs the front of at least one class");
    }
    let resume = match &a.resume {
        // a global front is resumed class by class (DIR/class-N/front.json)
        Some(_) if a.global => None,
        Some(_) => {
            let saved = report::read_front_json(&json)
                .with_context(|| format!("cannot resume from {}", out.display()))?;
            if !saved.classes.is_empty() {
                anyhow::bail!(
                    "{} holds a global front (dmoc pareto --global): continue it with --global \
                     --resume {}",
                    json.display(),
                    out.display()
                );
            }
            Some(saved)
        }
        None => {
            let class_fronts = class_dirs(&out)?;
            if let (Some(d), false) = (class_fronts.first(), a.force) {
                anyhow::bail!(
                    "{} already holds the front of a class ({}); continue the global front with \
                     --global --resume {}, or overwrite it with --force",
                    out.display(),
                    d.display(),
                    out.display()
                );
            }
            if json.exists() && !a.force {
                let what = report::read_front_json(&json).map_or_else(
                    |_| "a front.json".to_string(),
                    |s| {
                        format!(
                            "a {} front of `{}` by {} ({} points)",
                            if s.complete { "complete" } else { "partial" },
                            s.problem,
                            s.method,
                            s.points.len()
                        )
                    },
                );
                anyhow::bail!(
                    "{} already holds {what}; continue it with --resume {}, or overwrite it with \
                     --force",
                    out.display(),
                    out.display()
                );
            }
            for d in class_fronts.iter().chain([&out]) {
                remove_outputs(d)?;
            }
            None
        }
    };
    let method = a
        .method
        .or(resume.as_ref().map(|s| s.method))
        .unwrap_or_default();
    let kind = a
        .solver
        .or(resume.as_ref().map(|s| s.solver))
        .unwrap_or(pf.solver.name);
    let mut settings = pf.solver.settings(kind)?;
    for o in &a.options {
        settings.set(kind, o)?;
    }
    let mut pareto = match &resume {
        Some(s) => s.settings.clone(),
        None => pf.pareto.clone().unwrap_or_default(),
    };
    // The inner solves run at `[pareto] tol` (it replaces the solver's own `tol`): an explicit
    // `-o tol=X` is meant for them too.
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
    if let Some(n) = a.max_iter {
        pareto.max_iter = n;
    }
    if let Some(t) = a.solve_time {
        pareto.max_time_s = t;
    }
    pareto.validate()?;
    pf.pareto = Some(pareto.clone());
    let mut ms = match resume.as_ref().and_then(|s| s.method_settings.clone()) {
        Some(m) => m,
        None => pf.methods.clone().unwrap_or_default(),
    };
    if let Some((lo, hi)) = a.region {
        ms.region = [lo, hi];
    }
    if let Some((p, g)) = a.nsga2 {
        ms.nsga2.population = p;
        ms.nsga2.generations = g;
    }
    ms.validate()?;
    pf.methods = Some(ms);
    let quiet = a.quiet;
    if !quiet {
        println!(
            "dmoc pareto: {} by {method} with {kind}, {} points requested, output in {}{}",
            pf.name,
            pareto.points,
            out.display(),
            if resume.is_some() { " (resumed)" } else { "" }
        );
    }
    let save = |state: &FrontState| save_front(&json, &csv, state);
    let mut progress = Progress::new(quiet).with_save(Box::new(save));
    let control = RunControl::new()
        .with_stop_flag(signals.flag.clone())
        .with_max_time(a.max_time);
    let class_settings = a.search.settings(pf.classes.as_ref())?;
    let problem = Problem::from_problem_file(pf)?.with_class_settings(class_settings)?;
    let run = FrontRun {
        method,
        solver: kind,
        settings,
        pareto: problem.pareto_settings().clone(),
        methods: problem.method_settings().clone(),
    };
    if let Some(saved) = &resume {
        // before the run: the message names the file (the library checks again)
        problem.check_fingerprint(&run, saved, &json.display().to_string())?;
    }
    if a.global {
        drop(progress);
        return global(&a, &problem, &run, control, signals, &out);
    }
    let result = problem.front_with(&run, resume, control, &mut progress);
    progress.clear();
    let resume_hint = format!("dmoc pareto {}--resume {}", file_arg(&a), out.display());
    let state = match settled(result, &save, &json, signals, &a, &resume_hint)? {
        Ok(state) => state,
        Err(code) => return Ok(code),
    };
    summary(&a, &problem, &state, &out, &json, &resume_hint)
}

/// The problem file as the first argument of an advised command (`""` for the built-in one).
fn file_arg(a: &Args) -> String {
    a.file
        .as_ref()
        .map(|f| format!("{} ", f.display()))
        .unwrap_or_default()
}

/// A front run's result: the state to report on, or (`Err`) the exit code of a run that
/// stopped early, with its state saved by `save` into `json` and how to resume printed.
fn settled(
    result: Result<FrontState, dmoc::Error>,
    save: &dyn Fn(&FrontState) -> Result<(), dmoc::Error>,
    json: &Path,
    signals: &Signals,
    a: &Args,
    resume_hint: &str,
) -> anyhow::Result<Result<FrontState, ExitCode>> {
    let stop_text = |stop: StopReason| match stop {
        StopReason::Interrupted => format!("stopped by {}", signals.name()),
        StopReason::TimeLimit => format!("stopped at --max-time {}", a.max_time.unwrap_or(0.0)),
    };
    let stop_code = |stop: StopReason| match stop {
        StopReason::Interrupted => ExitCode::from(signals.exit_code().unwrap_or(130)),
        StopReason::TimeLimit => ExitCode::FAILURE,
    };
    let state = match result {
        // abandoned before the first state existed (the deterministic point's evaluation)
        Err(dmoc::Error::Stopped(stop)) => {
            eprintln!(
                "{} ({stop}) while the deterministic point was evaluated: nothing to save in {}",
                stop_text(stop),
                json.display()
            );
            return Ok(Err(stop_code(stop)));
        }
        r => r?,
    };
    if let Some(stop) = state.stop {
        let what = stop_text(stop);
        // the finished points were saved as they came; this records why the run stopped
        save(&state)?;
        eprintln!(
            "{what}: {} points and {} failed attempts saved in {}; continue with\n  {resume_hint}",
            state.points.len(),
            state.failed.len(),
            json.display()
        );
        return Ok(Err(stop_code(stop)));
    }
    Ok(Ok(state))
}

/// Write `state` to `json` and `csv` (atomically, each).
fn save_front(json: &Path, csv: &Path, state: &FrontState) -> Result<(), dmoc::Error> {
    report::write_front_json(json, state)?;
    report::write_atomic(csv, report::front_csv(state).as_bytes())
}

/// Remove the outputs of an earlier run from `dir`.
fn remove_outputs(dir: &Path) -> anyhow::Result<()> {
    for f in OUTPUTS {
        let p = dir.join(f);
        if p.exists() {
            std::fs::remove_file(&p).with_context(|| format!("cannot remove {}", p.display()))?;
        }
    }
    Ok(())
}

/// The class folders `DIR/class-N` that hold a front.
fn class_dirs(out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut dirs = Vec::new();
    let Ok(entries) = std::fs::read_dir(out) else {
        return Ok(dirs);
    };
    for e in entries {
        let e = e.with_context(|| format!("cannot list {}", out.display()))?;
        let name = e.file_name().to_string_lossy().to_string();
        if name.starts_with("class-") && e.path().join("front.json").exists() {
            dirs.push(e.path());
        }
    }
    dirs.sort();
    Ok(dirs)
}

/// `dmoc pareto --global`: the classes, a front in each promising one (`DIR/class-N`,
/// resumable one by one), merged into the global front in `DIR`.
fn global(
    a: &Args,
    problem: &Problem,
    run: &FrontRun,
    control: RunControl,
    signals: &Signals,
    out: &Path,
) -> anyhow::Result<ExitCode> {
    let t = std::time::Instant::now();
    let quiet = a.quiet;
    let found = problem.classes_with(&mut |line| {
        if !quiet {
            eprintln!("{line}");
        }
    })?;
    if !a.quiet {
        super::classes::print_table(&found);
        println!("classes found in {:.2} s", t.elapsed().as_secs_f64());
    }
    let chosen = found.promising(a.classes);
    if chosen.is_empty() {
        anyhow::bail!(
            "no guess of the search gave an optimal motion ({} guesses), so there is no class \
             to compute a front in",
            found.guesses
        );
    }
    let mut table = found.front_table();
    let resume_hint = format!(
        "dmoc pareto {}--global --resume {}",
        file_arg(a),
        out.display()
    );
    let mut fronts = Vec::new();
    for (k, &c) in chosen.iter().enumerate() {
        let name = format!("class-{}", c + 1);
        let dir = out.join(&name);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        // the folder is DIR's (locked by this run): a killed run's temporaries go
        for p in report::remove_stale_temporaries(&dir, OUTPUTS)? {
            if !a.quiet {
                eprintln!("removed a stale temporary file {}", p.display());
            }
        }
        let (json, csv) = (dir.join("front.json"), dir.join("front.csv"));
        let saved = match (&a.resume, json.exists()) {
            (Some(_), true) => Some(
                report::read_front_json(&json)
                    .with_context(|| format!("cannot resume from {}", dir.display()))?,
            ),
            _ => None,
        };
        let p = problem.with_guess(found.classes[c].guess.clone())?;
        if let Some(s) = &saved {
            p.check_fingerprint(run, s, &json.display().to_string())?;
        }
        if !a.quiet {
            println!(
                "front {} of {}: class {} (deterministic J1 {:.4}) in {}{}",
                k + 1,
                chosen.len(),
                c + 1,
                found.classes[c].j1,
                dir.display(),
                match (&saved, &a.resume) {
                    (Some(_), _) => " (resumed)",
                    (None, Some(_)) => " (nothing saved there: started)",
                    (None, None) => "",
                }
            );
        }
        let save = |state: &FrontState| save_front(&json, &csv, state);
        let mut progress = Progress::new(a.quiet).with_save(Box::new(save));
        let result = p.front_with(run, saved, control.clone(), &mut progress);
        progress.clear();
        let state = match settled(result, &save, &json, signals, a, &resume_hint)? {
            Ok(state) => state,
            Err(code) => return Ok(code),
        };
        let passes: usize = state.sample_passes.iter().sum();
        println!(
            "class {}: {} points, {} sample passes ({:.1} per point), {:.2} s",
            c + 1,
            state.points.len(),
            passes,
            passes as f64 / state.points.len().max(1) as f64,
            state.timing.total_s
        );
        table[c].front = Some(name);
        fronts.push((c, state));
    }
    let merged = dmoc::moo::merge_class_fronts(&fronts, table)?;
    let (json, csv) = (out.join("front.json"), out.join("front.csv"));
    save_front(&json, &csv, &merged)?;
    println!(
        "global front: {} points from {} classes ({} points of a class dominated by another \
         class's)",
        merged.points.len(),
        fronts.len(),
        merged.dominated_by_class.len()
    );
    summary(a, problem, &merged, out, &json, &resume_hint)
}

/// The summary of a finished (or partial) front, its figures and the exit code.
fn summary(
    a: &Args,
    problem: &Problem,
    state: &FrontState,
    out: &Path,
    json: &Path,
    resume_hint: &str,
) -> anyhow::Result<ExitCode> {
    let start = match (&state.spread, state.dominated_starts.first()) {
        (Some(sp), _) => format!(
            "deterministic J1 {:.5} (samples fail there), start after the spread continuation",
            sp.deterministic_j1
        ),
        (None, Some(d)) => format!(
            "deterministic J1 {:.5} J2 {:.5e} (dominated), start",
            d.j1, d.j2
        ),
        (None, None) => "deterministic".to_string(),
    };
    println!(
        "{start} J1 {:.5} J2 {:.5e}; {} Pareto points ({} samples) in {:.2} s total, {:.3} s per point",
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
    for f in &state.failed {
        println!(
            "  failed or dropped: {}",
            f.note.as_deref().unwrap_or("(no note)")
        );
    }
    if state.points.is_empty() {
        eprintln!(
            "error: no Pareto point found ({} attempts failed, see `failed` in {})",
            state.failed.len(),
            json.display()
        );
        return Ok(ExitCode::FAILURE);
    }
    if !a.no_figures {
        let data = problem.figure_data(state)?;
        for f in report::figures::write_all(state, &data, out)? {
            println!("figure {}", f.display());
        }
    }
    if !state.complete {
        eprintln!(
            "the front is incomplete ({} of {} points); continue with\n  {resume_hint}",
            state.points.len(),
            state.settings.points
        );
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
