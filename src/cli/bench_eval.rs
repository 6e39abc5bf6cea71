//! `dmoc bench eval [FILE] [--grid N | --nodes A,B,…] [--evals K] [--level L] [--json]`: the
//! time of one evaluation of `F`, `∇F` and the Gauss–Newton matrix (or less: `--level`) over
//! the samples at the deterministic controls, in this process's configuration (threads from
//! `RAYON_NUM_THREADS`, ranks from the MPI launcher), with the communication time per
//! evaluation of a distributed run.
//! `bench/mpi.sh` runs it in several configurations for `bench/results/mpi.md`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use dmoc::objectives::{Evaluation, Level};
use dmoc::uncertainty::SampleRule;
use serde::Serialize;

#[derive(clap::Args)]
pub struct EvalArgs {
    /// Problem file (default: the built-in robot arm).
    file: Option<PathBuf>,
    /// Replace the file's sample rule by the equidistant tensor grid with N nodes per
    /// uncertain parameter.
    #[arg(long, value_name = "N", conflicts_with = "nodes")]
    grid: Option<usize>,
    /// The same with nodes per parameter, in the file's order (`A,B,…`).
    #[arg(long, value_name = "A,B,…", value_delimiter = ',')]
    nodes: Vec<usize>,
    /// Timed evaluations (after one untimed).
    #[arg(long, default_value_t = 10)]
    evals: usize,
    /// What one evaluation computes: `value` (F), `gradient` (F + ∇F) or `gauss-newton`
    /// (F + ∇F + the Gauss–Newton matrix, what the Pareto front's solves ask for).
    #[arg(long, value_enum, default_value_t = EvalLevel::GaussNewton)]
    level: EvalLevel,
    /// Print one JSON line.
    #[arg(long)]
    json: bool,
}

/// `--level`.
#[derive(Clone, Copy, Debug, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
enum EvalLevel {
    Value,
    Gradient,
    GaussNewton,
}

impl From<EvalLevel> for Level {
    fn from(l: EvalLevel) -> Level {
        match l {
            EvalLevel::Value => Level::Value,
            EvalLevel::Gradient => Level::Gradient,
            EvalLevel::GaussNewton => Level::GaussNewton,
        }
    }
}

/// One configuration's figures.
#[derive(Debug, Serialize)]
struct EvalTime {
    problem: String,
    samples: usize,
    ranks: usize,
    threads: usize,
    evals: usize,
    level: EvalLevel,
    /// Median wall time of one evaluation (s).
    eval_s: f64,
    /// Fastest one (s).
    min_s: f64,
    /// Mean time beyond the slowest rank's own sweep per evaluation (s).
    comm_s: f64,
    /// Mean time of the slowest rank's own sweep per evaluation (s; one process: the
    /// evaluation's mean).
    sweep_s: f64,
    /// Of the time this process's threads were ready to run during the timed evaluations,
    /// the share they waited for a core (Linux `schedstat`; a loaded machine shows here).
    cpu_wait_share: Option<f64>,
    /// Newton iterations per integrator step of the last evaluation (mean over all
    /// simulations, predictor probes included).
    newton_per_step: f64,
}

/// `(time on a core, time waiting for one)` of this process's threads so far, in ns (Linux
/// `/proc/self/task/*/schedstat`).
fn sched_times() -> Option<(u64, u64)> {
    let mut total = (0, 0);
    for t in std::fs::read_dir("/proc/self/task").ok()?.flatten() {
        let stat = t.path().join("schedstat");
        let text = dmoc::input::read_text(&stat, dmoc::input::InputKind::KernelStats).ok()?;
        let mut f = text.split_whitespace().map(|v| v.parse::<u64>().ok());
        total.0 += f.next()??;
        total.1 += f.next()??;
    }
    Some(total)
}

pub fn run(a: EvalArgs) -> anyhow::Result<ExitCode> {
    let mut pf = super::ocp::load(&a.file)?;
    if a.grid.is_some() || !a.nodes.is_empty() {
        let u = pf
            .uncertainty
            .as_mut()
            .context("the problem file has no [uncertainty] to put a grid on")?;
        if !a.nodes.is_empty() && a.nodes.len() != u.parameters.len() {
            anyhow::bail!(
                "--nodes gives {} counts for {} uncertain parameters",
                a.nodes.len(),
                u.parameters.len()
            );
        }
        u.rule = SampleRule::Grid;
        u.level = None;
        u.count = None;
        for (i, p) in u.parameters.iter_mut().enumerate() {
            p.nodes = a.grid.unwrap_or_else(|| a.nodes[i]);
        }
    }
    if a.evals == 0 {
        anyhow::bail!("--evals must be at least 1");
    }
    let problem = dmoc::Problem::from_problem_file(pf)?;
    let det = problem.ocp()?;
    let u = det.controls_flat();
    let mut obj = problem.objectives()?;
    let mut ev = Evaluation::new(obj.num_controls());
    let level = Level::from(a.level);
    obj.evaluate(&u, level, &mut ev)?;
    let before = problem.communication();
    let sched0 = sched_times();
    let mut times = Vec::with_capacity(a.evals);
    for _ in 0..a.evals {
        let t = Instant::now();
        obj.evaluate(&u, level, &mut ev)?;
        times.push(t.elapsed().as_secs_f64());
    }
    let after = problem.communication();
    let cpu_wait_share = match (sched0, sched_times()) {
        (Some((r0, w0)), Some((r1, w1))) if r1 + w1 > r0 + w0 => {
            Some((w1 - w0) as f64 / ((r1 - r0) + (w1 - w0)) as f64)
        }
        _ => None,
    };
    times.sort_by(f64::total_cmp);
    let r = EvalTime {
        problem: problem.name().to_string(),
        samples: problem.samples().len(),
        ranks: dmoc::sampling::ranks(),
        threads: rayon::current_num_threads(),
        evals: a.evals,
        level: a.level,
        eval_s: times[times.len() / 2],
        min_s: times[0],
        comm_s: (after.communication_s - before.communication_s) / a.evals as f64,
        sweep_s: if after.evaluations > before.evaluations {
            (after.compute_s - before.compute_s) / a.evals as f64
        } else {
            times.iter().sum::<f64>() / a.evals as f64
        },
        cpu_wait_share,
        newton_per_step: obj.last_stats().mean_iterations(),
    };
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "{}: {} samples, {} rank(s) x {} thread(s): {:.4} s per evaluation (median of {}, \
             fastest {:.4} s), slowest rank's sweep {:.4} s, communication {:.2e} s ({:.1} %), \
             waiting for a core {}, {:.3} Newton iterations per step",
            r.problem,
            r.samples,
            r.ranks,
            r.threads,
            r.eval_s,
            r.evals,
            r.min_s,
            r.sweep_s,
            r.comm_s,
            100.0 * r.comm_s / r.eval_s,
            r.cpu_wait_share
                .map_or("(unknown)".into(), |w| format!("{:.0} %", 100.0 * w)),
            r.newton_per_step
        );
    }
    Ok(ExitCode::SUCCESS)
}
