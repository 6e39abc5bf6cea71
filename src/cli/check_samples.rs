//! `dmoc check-samples [FILE.toml] [--controls front.json#k] [--json]`: simulate every
//! sample under one control sequence (default: the deterministic DMOC solution) and list each
//! sample's status, Newton iterations and largest step residual.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use dmoc::moo::FrontState;

#[derive(clap::Args)]
pub struct Args {
    /// Problem file (default: the built-in robot arm).
    file: Option<PathBuf>,
    /// Controls to simulate: `front.json` (the deterministic point) or `front.json#k` (Pareto
    /// point k, in the file's order). Default: solve the deterministic problem.
    #[arg(long)]
    controls: Option<String>,
    /// Print every sample, not only the failed ones.
    #[arg(long)]
    all: bool,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

fn read_controls(spec: &str) -> anyhow::Result<Vec<f64>> {
    let (path, index) = match spec.rsplit_once('#') {
        Some((p, k)) => (
            p,
            Some(
                k.parse::<usize>()
                    .with_context(|| format!("`{k}` in --controls is not a point index"))?,
            ),
        ),
        None => (spec, None),
    };
    let state: FrontState = dmoc::report::read_front_json(std::path::Path::new(path))
        .with_context(|| format!("--controls {spec}"))?;
    Ok(match index {
        None => state.deterministic.controls,
        Some(k) => {
            let n = state.points.len();
            state
                .points
                .into_iter()
                .nth(k)
                .with_context(|| format!("{path} has {n} points, no point {k}"))?
                .controls
        }
    })
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let pf = super::ocp::load(&a.file)?;
    let controls = a.controls.as_deref().map(read_controls).transpose()?;
    let problem = dmoc::Problem::from_problem_file(pf)?;
    let u = match controls {
        Some(u) => u,
        None => {
            let det = problem.ocp()?;
            if !det.status.is_success() {
                anyhow::bail!(
                    "the deterministic problem did not solve ({}): {}; pass --controls",
                    det.status,
                    det.solution.message
                );
            }
            det.controls_flat()
        }
    };
    let r = problem.check_samples(&u)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "{}: {} samples, {} failed, {} needed the continuation fallback; Newton {:.2} iterations per step on average, at most {}, largest step residual {:.2e}",
            r.problem,
            r.samples,
            r.failed,
            r.continued,
            r.stats.mean_iterations(),
            r.stats.newton.max_iterations,
            r.stats.newton.max_residual
        );
        for row in r.rows.iter().filter(|row| a.all || row.status != "ok") {
            let p: Vec<String> = row.params.iter().map(|(k, v)| format!("{k}={v}")).collect();
            println!(
                "sample {:>6}  {}  iterations {:>4} (max {:>2})  residual {:.2e}{}  {}",
                row.sample,
                p.join(" "),
                row.newton_iterations,
                row.max_newton_iterations,
                row.max_residual,
                if row.continued { "  continued" } else { "" },
                row.status
            );
        }
        let names = problem.model().coordinate_names();
        let path_names: Vec<String> = problem
            .model()
            .state_limits()
            .and_then(|l| l.path)
            .map_or_else(Vec::new, |f| f.names().to_vec());
        let control_names: Vec<String> = (1..=problem.model().num_controls())
            .map(|j| format!("u{j}"))
            .collect();
        let outside: Vec<_> = r
            .rows
            .iter()
            .filter_map(|row| row.limits.map(|l| (row.sample, l)))
            .filter(|(_, l)| l.v > 0.0 || l.effort.amount > 0.0)
            .collect();
        if r.rows.iter().any(|row| row.limits.is_some()) {
            println!(
                "limits: {} of {} samples leave a position, velocity, effort or path limit",
                outside.len(),
                r.samples
            );
        }
        for (sample, l) in outside.iter().take(if a.all { usize::MAX } else { 10 }) {
            let kind = |what: &str,
                        k: &dmoc::objectives::limits::KindViolation,
                        names: &[String],
                        at: &str| {
                if k.amount > 0.0 {
                    format!(
                        "  {what} {:.3e} ({} {at} {})",
                        k.amount,
                        names.get(k.coordinate).map_or("?", String::as_str),
                        k.step
                    )
                } else {
                    String::new()
                }
            };
            println!(
                "sample {sample:>6}  V {:.3e}{}{}{}{}",
                l.v,
                kind("position", &l.position, &names, "at node"),
                kind("velocity", &l.velocity, &names, "in interval"),
                kind("effort", &l.effort, &control_names, "in interval"),
                kind("path", &l.path, &path_names, "in interval")
            );
        }
        for row in r.rows.iter().filter(|row| row.model_error.is_some()) {
            println!(
                "sample {:>6}  {}",
                row.sample,
                row.model_error.as_deref().unwrap_or_default()
            );
        }
        if r.rows.iter().any(|row| row.model_error.is_some()) {
            println!(
                "advice: the model fails along these motions (see above): a mass matrix is positive definite and every expression finite at every configuration a motion passes; check the expressions named"
            );
        } else if r.failed > 0 {
            println!(
                "advice: a sample without a solution near the nominal motion means the time step is too coarse for the motion (more ocp.intervals) or the distribution reaches parameters where the maneuver changes character (narrower bounds)"
            );
        }
    }
    Ok(if r.failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
