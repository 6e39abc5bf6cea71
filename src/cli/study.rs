//! `dmoc study [FILE.toml] [--out FILE.md] [--points N] [--quick]`: accuracy and cost of the
//! sample rules against the file's own rule (the paper's 34 × 34 grid for the built-in arm).
//!
//! For each rule and size: `Ĵ₂` and `∇Ĵ₂` at the deterministic control and three reference
//! front points (relative errors against the reference samples), the time of one `F, ∇F`
//! evaluation, and the whole front: its largest relative deviation in `J₂` from the
//! reference front at the same `J₁` (piecewise-linear interpolation of the reference front,
//! over the common `J₁` range) and its wall time. The smallest rule whose front deviates by at
//! most 1e-3 is reported with its speed-up over the reference front.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use dmoc::moo::{FrontMethod, FrontState};
use dmoc::objectives::{Evaluation, Level};
use dmoc::uncertainty::{SampleRule, UncertaintySpec};
use dmoc::Problem;

#[derive(clap::Args)]
pub struct Args {
    /// Problem file (default: the built-in robot arm); its `[uncertainty]` is the reference.
    file: Option<PathBuf>,
    /// Markdown table to write (the committed one is `bench/results/sample_rules.md`).
    #[arg(long, default_value = "out/sample_rules.md")]
    out: PathBuf,
    /// Pareto points per front (default: the file's).
    #[arg(long)]
    points: Option<usize>,
    /// Fewer rules (for a quick look, and for four parameters).
    #[arg(long)]
    quick: bool,
    /// Use the tensor Gauss rule with N points per component as the reference instead of the
    /// file's rule (for problems whose own rule is already a cheap one).
    #[arg(long, value_name = "N")]
    reference_gauss: Option<usize>,
}

/// `(J₂, ∇J₂)` of controls `u` over the samples of `problem`, and the time of one
/// evaluation.
fn j2_and_gradient(problem: &Problem, u: &[f64]) -> anyhow::Result<(f64, Vec<f64>, f64)> {
    let mut obj = problem.objectives()?;
    let mut ev = Evaluation::new(obj.num_controls());
    obj.evaluate(u, Level::Gradient, &mut ev)?;
    // time: repeat for at least 50 ms
    let t0 = Instant::now();
    let mut reps = 0;
    while reps < 3 || t0.elapsed().as_secs_f64() < 0.05 {
        obj.evaluate(u, Level::Gradient, &mut ev)?;
        reps += 1;
    }
    let t = t0.elapsed().as_secs_f64() / reps as f64;
    Ok((ev.miss, ev.grad_miss.clone(), t))
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// `J₂` of the reference front at `j1` (piecewise linear), `None` outside its range.
fn interpolate(front: &[(f64, f64)], j1: f64) -> Option<f64> {
    front.windows(2).find_map(|w| {
        let ((a, fa), (b, fb)) = (w[0], w[1]);
        (j1 >= a && j1 <= b).then(|| fa + (fb - fa) * (j1 - a) / (b - a))
    })
}

fn front_curve(state: &FrontState) -> Vec<(f64, f64)> {
    let mut c: Vec<(f64, f64)> = state.points.iter().map(|p| (p.j1, p.j2)).collect();
    c.sort_by(|a, b| a.0.total_cmp(&b.0));
    c
}

struct Row {
    label: String,
    samples: usize,
    j2_err: f64,
    grad_err: f64,
    eval_ms: f64,
    front_err: Option<f64>,
    /// Largest relative error of the rule's `J₂` at its own front points against the
    /// reference samples (the same controls evaluated both ways).
    self_err: Option<f64>,
    front_s: Option<f64>,
    points: usize,
    note: String,
}

fn rules(reference: &UncertaintySpec, quick: bool) -> Vec<(String, UncertaintySpec)> {
    let mk = |rule: SampleRule,
              nodes: usize,
              level: Option<usize>,
              count: Option<usize>,
              seed: Option<u64>| {
        let mut u = reference.clone();
        u.rule = rule;
        u.level = level;
        u.count = count;
        u.seed = seed;
        for p in &mut u.parameters {
            p.nodes = nodes;
        }
        u
    };
    let d = reference.parameters.len();
    let mut out = Vec::new();
    let sizes: &[usize] = match (quick, d > 2) {
        (_, true) => &[3, 5],
        (true, false) => &[5, 9],
        (false, false) => &[3, 5, 9, 17],
    };
    for &n in sizes {
        out.push((
            format!("grid {n}^{d}"),
            mk(SampleRule::Grid, n, None, None, None),
        ));
    }
    let gauss: &[usize] = if quick {
        &[2, 3, 4]
    } else {
        &[2, 3, 4, 5, 6, 8]
    };
    for &n in gauss {
        out.push((
            format!("gauss {n}^{d}"),
            mk(SampleRule::Gauss, n, None, None, None),
        ));
    }
    let levels: &[usize] = if quick { &[1, 2, 3] } else { &[1, 2, 3, 4, 5] };
    for &l in levels {
        out.push((
            format!("smolyak l={l}"),
            mk(SampleRule::Smolyak, 0, Some(l), None, None),
        ));
    }
    let counts: &[usize] = if quick { &[64] } else { &[16, 64, 256, 1024] };
    for &c in counts {
        out.push((
            format!("sobol {c}"),
            mk(SampleRule::Sobol, 0, None, Some(c), None),
        ));
        out.push((
            format!("halton {c}"),
            mk(SampleRule::Halton, 0, None, Some(c), None),
        ));
        out.push((
            format!("monte_carlo {c}"),
            mk(SampleRule::MonteCarlo, 0, None, Some(c), Some(1)),
        ));
    }
    out
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut pf = super::ocp::load(&a.file)?;
    if let (Some(n), Some(u)) = (a.reference_gauss, pf.uncertainty.as_mut()) {
        u.rule = SampleRule::Gauss;
        u.level = None;
        u.count = None;
        u.seed = None;
        for p in &mut u.parameters {
            p.nodes = n;
        }
        pf.validate()?;
    }
    let Some(reference) = pf.uncertainty.clone() else {
        anyhow::bail!("the problem has no [uncertainty] section to compare against");
    };
    // fail now, not after the whole study, when the table cannot be written
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    }
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(&a.out)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", a.out.display()))?;
    let kind = pf.solver.name;
    let settings = pf.solver.settings(kind)?;
    if let Some(n) = a.points {
        let mut p = pf.pareto.clone().unwrap_or_default();
        p.points = n;
        pf.pareto = Some(p);
    }
    let name = pf.name.clone();
    let problem = Problem::from_problem_file(pf)?;
    println!(
        "dmoc study: {} with {} reference samples ({:?})",
        name,
        problem.samples().len(),
        reference.rule
    );

    // reference front and the controls to compare at
    let t0 = Instant::now();
    let ref_front = problem.front(FrontMethod::ReferencePoint)?;
    let ref_front_s = t0.elapsed().as_secs_f64();
    let ref_curve = front_curve(&ref_front);
    let det = problem.ocp_with(kind, &settings, None)?;
    let mut controls = vec![("deterministic".to_string(), det.controls_flat())];
    let mut pts = ref_front.points.clone();
    pts.sort_by_key(|p| p.along);
    if !pts.is_empty() {
        for (name, i) in [
            ("low effort", 0),
            ("middle", pts.len() / 2),
            ("high effort", pts.len() - 1),
        ] {
            controls.push((format!("front {name}"), pts[i].controls.clone()));
        }
    }
    let mut ref_vals = Vec::new();
    let mut ref_eval_s = 0.0;
    for (_, u) in &controls {
        let (j, g, t) = j2_and_gradient(&problem, u)?;
        ref_eval_s = t;
        ref_vals.push((j, g));
    }
    println!(
        "reference front: {} points in {:.2} s; one F, grad F evaluation {:.2} ms",
        ref_front.points.len(),
        ref_front_s,
        1e3 * ref_eval_s
    );

    let mut rows = Vec::new();
    for (label, spec) in rules(&reference, a.quick) {
        let rule = match problem.with_uncertainty(&spec) {
            Ok(p) => p,
            Err(e) => {
                println!("{label}: skipped ({e})");
                continue;
            }
        };
        let mut j2_err: f64 = 0.0;
        let mut grad_err: f64 = 0.0;
        let mut eval_s = 0.0;
        let mut failed = None;
        for ((_, u), (jr, gr)) in controls.iter().zip(&ref_vals) {
            let (j, g, t) = match j2_and_gradient(&rule, u) {
                Ok(v) => v,
                Err(e) => {
                    failed = Some(e);
                    break;
                }
            };
            eval_s = t;
            j2_err = j2_err.max((j - jr).abs() / jr.abs());
            let diff: Vec<f64> = g.iter().zip(gr).map(|(a, b)| a - b).collect();
            grad_err = grad_err.max(norm(&diff) / norm(gr));
        }
        if let Some(e) = failed {
            println!("{label}: evaluation failed ({e})");
            continue;
        }
        let t1 = Instant::now();
        let front = rule.front(FrontMethod::ReferencePoint);
        let front_s = t1.elapsed().as_secs_f64();
        let mut row = Row {
            label: label.clone(),
            samples: rule.samples().len(),
            j2_err,
            grad_err,
            eval_ms: 1e3 * eval_s,
            front_err: None,
            self_err: None,
            front_s: None,
            points: 0,
            note: String::new(),
        };
        match front {
            Ok(f) => {
                let mut worst: Option<f64> = None;
                for (j1, j2) in front_curve(&f) {
                    if let Some(r) = interpolate(&ref_curve, j1) {
                        let e = (j2 - r).abs() / r;
                        worst = Some(worst.map_or(e, |w: f64| w.max(e)));
                    }
                }
                let mut self_err: Option<f64> = Some(0.0);
                for p in &f.points {
                    match j2_and_gradient(&problem, &p.controls) {
                        Ok((jr, _, _)) => {
                            self_err = self_err.map(|e| e.max((p.j2 - jr).abs() / jr))
                        }
                        Err(_) => self_err = None,
                    }
                }
                row.front_err = worst;
                row.self_err = self_err;
                row.front_s = Some(front_s);
                row.points = f.points.len();
                if worst.is_none() {
                    row.note = "no J1 overlap with the reference front".into();
                }
            }
            Err(e) => row.note = format!("front failed: {e}"),
        }
        println!(
            "{label:>16}: {:>5} samples  J2 err {:.1e}  grad err {:.1e}  eval {:.3} ms  front err {}  {}",
            row.samples,
            row.j2_err,
            row.grad_err,
            row.eval_ms,
            row.front_err.map_or("-".into(), |e| format!("{e:.1e}")),
            row.front_s.map_or(row.note.clone(), |t| format!("{t:.2} s")),
        );
        rows.push(row);
    }

    // the smallest rule that reproduces the front within 1e-3
    let best = rows
        .iter()
        .filter(|r| {
            r.front_err.is_some_and(|e| e <= 1e-3) && r.points + 1 >= ref_front.points.len()
        })
        .min_by_key(|r| r.samples);
    let mut md = String::new();
    writeln!(md, "# Sample rules: accuracy and cost\n")?;
    writeln!(
        md,
        "Made by `dmoc study{}{}{}{} --out {}` on {} ({} cores available to rayon).\n",
        a.file
            .as_ref()
            .map_or(String::new(), |f| format!(" {}", f.display())),
        a.points.map_or(String::new(), |n| format!(" --points {n}")),
        if a.quick { " --quick" } else { "" },
        a.reference_gauss
            .map_or(String::new(), |n| format!(" --reference-gauss {n}")),
        a.out.display(),
        name,
        rayon::current_num_threads()
    )?;
    writeln!(
        md,
        "Reference: the file's rule ({:?}, {} samples): front of {} points in {:.2} s, one `F, ∇F` \
         evaluation {:.2} ms. Errors are relative, the largest over the deterministic control and \
         three reference front points (low effort, middle, high effort) for `J2` and `∇J2` (2-norm); \
         *front J2 dev.* is the largest relative deviation of the rule's front from the reference \
         front at the same `J1` (common `J1` range); *self J2 err.* the largest relative error of \
         the rule's `J2` at its own front points against the reference samples.\n",
        reference.rule,
        problem.samples().len(),
        ref_front.points.len(),
        ref_front_s,
        1e3 * ref_eval_s
    )?;
    writeln!(
        md,
        "| rule | samples | J2 err. | ∇J2 err. | F,∇F eval (ms) | front J2 dev. | self J2 err. | points | front time (s) | speed-up |"
    )?;
    writeln!(md, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")?;
    for r in &rows {
        writeln!(
            md,
            "| {} | {} | {:.1e} | {:.1e} | {:.3} | {} | {} | {} | {} | {} |",
            r.label,
            r.samples,
            r.j2_err,
            r.grad_err,
            r.eval_ms,
            r.front_err.map_or("–".into(), |e| format!("{e:.1e}")),
            r.self_err.map_or("–".into(), |e| format!("{e:.1e}")),
            r.points,
            r.front_s.map_or(r.note.clone(), |t| format!("{t:.2}")),
            r.front_s
                .map_or("–".into(), |t| format!("{:.1}×", ref_front_s / t)),
        )?;
    }
    writeln!(md)?;
    match best {
        Some(b) => writeln!(
            md,
            "**Smallest rule reproducing the front within 1e-3 relative in J2: {} ({} samples), \
             front deviation {:.1e}, front in {:.2} s against {:.2} s: {:.1}× faster.**",
            b.label,
            b.samples,
            b.front_err.unwrap(),
            b.front_s.unwrap(),
            ref_front_s,
            ref_front_s / b.front_s.unwrap()
        )?,
        None => writeln!(md, "No rule reproduced the front within 1e-3.")?,
    }
    std::fs::write(&a.out, &md)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", a.out.display()))?;
    println!("{}", md.lines().last().unwrap_or(""));
    println!("table written to {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}
