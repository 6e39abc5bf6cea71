//! Uncertainty, adjoint gradients of the expectation objectives, and the paper's qualitative
//! results on the Pareto front; resume and interruption of `dmoc pareto`.

use std::path::PathBuf;
use std::process::Command;

mod common;
use common::{front_of, ocp_of, samples_of};
use dmoc::app;
use dmoc::moo::FrontMethod;
use dmoc::objectives::{Evaluation, Level, UncertainObjectives};
use dmoc::problem_file::ProblemFile;
use dmoc::report;
use dmoc::solver::{SolverKind, SolverSettings};
use dmoc::vi::NewtonSettings;

fn coarse(nodes: usize) -> ProblemFile {
    let mut pf = ProblemFile::builtin().unwrap();
    for p in &mut pf.uncertainty.as_mut().unwrap().parameters {
        p.nodes = nodes;
    }
    pf
}

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

#[test]
fn adjoint_gradient_of_the_expected_miss_matches_central_differences() {
    let pf = coarse(6);
    let model = app::build(&pf).unwrap();
    let samples = samples_of(&pf).unwrap();
    assert_eq!(samples.len(), 36);
    let mut obj = model.objectives(&samples);
    let det = ocp_of(&pf, SolverKind::Ipopt, &SolverSettings::default(), None).unwrap();
    let nu = obj.num_controls();
    let mut out = Evaluation::new(nu);
    let mut state = 2024u64;
    for trial in 0..3 {
        // random controls around the deterministic optimum
        let u: Vec<f64> = det
            .controls_flat()
            .iter()
            .map(|v| v + (1.0 + trial as f64) * lcg(&mut state))
            .collect();
        obj.evaluate(&u, Level::Gradient, &mut out).unwrap();
        let grad = out.grad_miss.clone();
        let mut worst: f64 = 0.0;
        for j in 0..nu {
            let step = 1e-6 * u[j].abs().max(1.0);
            let mut up = u.clone();
            up[j] += step;
            obj.evaluate(&up, Level::Value, &mut out).unwrap();
            let fp = out.miss;
            up[j] -= 2.0 * step;
            obj.evaluate(&up, Level::Value, &mut out).unwrap();
            let fd = (fp - out.miss) / (2.0 * step);
            let scale = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
            worst = worst.max((fd - grad[j]).abs() / scale);
        }
        assert!(
            worst < 1e-6,
            "trial {trial}: worst relative error {worst:e}"
        );
    }
    // The Gauss-Newton level gives the same gradient and a symmetric PSD Hessian.
    let u = det.controls_flat();
    obj.evaluate(&u, Level::Gradient, &mut out).unwrap();
    let g1 = out.grad_miss.clone();
    obj.evaluate(&u, Level::GaussNewton, &mut out).unwrap();
    for (a, b) in g1.iter().zip(&out.grad_miss) {
        assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0));
    }
    let h = &out.gn_miss;
    assert!((h - h.transpose()).amax() < 1e-12 * h.amax());
    assert!(h.clone().symmetric_eigenvalues().min() > -1e-10 * h.amax());
}

#[test]
fn failing_samples_fail_the_evaluation_cleanly() {
    let mut pf = coarse(3);
    pf.ocp.newton = NewtonSettings {
        tol: 1e-12,
        max_iter: 1,
        ..Default::default()
    };
    let model = app::build(&pf).unwrap();
    let samples = samples_of(&pf).unwrap();
    let mut obj = model.objectives(&samples);
    let mut out = Evaluation::new(obj.num_controls());
    let u = vec![80.0; obj.num_controls()];
    let err = obj.evaluate(&u, Level::Gradient, &mut out).unwrap_err();
    assert_eq!(err.sample, 0, "the first failing sample is reported: {err}");
    assert!(err.to_string().contains("did not converge"));
}

#[test]
fn front_reproduces_the_papers_qualitative_results() {
    let mut pf = ProblemFile::builtin().unwrap(); // the paper's 1156 samples
    let mut ps = pf.pareto.clone().unwrap();
    ps.points = 9;
    pf.pareto = Some(ps);
    let state = front_of(
        &pf,
        FrontMethod::ReferencePoint,
        SolverKind::Ipopt,
        &SolverSettings::default(),
    )
    .unwrap();
    assert_eq!(state.samples, 1156);
    assert_eq!(state.points.len(), 9);
    assert!(state.complete);
    let det = &state.deterministic;
    // The deterministic solution is not Pareto optimal: a front point has both objectives smaller.
    assert!(
        state.points.iter().any(|p| p.j1 < det.j1 && p.j2 < det.j2),
        "no front point dominates the deterministic one ({}, {})",
        det.j1,
        det.j2
    );
    // Along the front, J1 rises as J2 falls.
    for w in state.points.windows(2) {
        assert!(
            w[1].j1 > w[0].j1 && w[1].j2 < w[0].j2,
            "not a trade-off: {:?} -> {:?}",
            (w[0].j1, w[0].j2),
            (w[1].j1, w[1].j2)
        );
    }
    // Points are spread evenly in normalized objective space (the target rule's purpose).
    let norm = state.normalization;
    let gaps: Vec<f64> = state
        .points
        .windows(2)
        .map(|w| {
            let a = norm.apply([w[0].j1, w[0].j2]);
            let b = norm.apply([w[1].j1, w[1].j2]);
            (b[0] - a[0]).hypot(b[1] - a[1])
        })
        .collect();
    let (lo, hi) = gaps
        .iter()
        .fold((f64::MAX, 0.0f64), |(l, h), g| (l.min(*g), h.max(*g)));
    assert!(hi < 2.0 * lo, "uneven spacing {gaps:?}");
    // The cloud of final states contracts along the front (towards more effort).
    let model = app::build(&pf).unwrap();
    let samples = samples_of(&pf).unwrap();
    let mut obj = model.objectives(&samples);
    let spread = |obj: &mut dyn UncertainObjectives, u: &[f64]| {
        let fs = obj.final_states(u).unwrap();
        let tips: Vec<[f64; 4]> = fs
            .iter()
            .zip(&samples.params)
            .map(|((q, v), p)| model.end_effector(q, v, p).unwrap())
            .collect();
        let mut mean = [0.0; 4];
        for (t, w) in tips.iter().zip(&samples.weights) {
            for i in 0..4 {
                mean[i] += w * t[i];
            }
        }
        tips.iter()
            .zip(&samples.weights)
            .map(|(t, w)| w * (0..4).map(|i| (t[i] - mean[i]).powi(2)).sum::<f64>())
            .sum::<f64>()
    };
    let spreads: Vec<f64> = state
        .points
        .iter()
        .map(|p| spread(obj.as_mut(), &p.controls))
        .collect();
    for w in spreads.windows(2) {
        assert!(
            w[1] < w[0],
            "final-state spread grows along the front: {spreads:?}"
        );
    }
    let det_spread = spread(obj.as_mut(), &det.controls);
    assert!(det_spread > spreads[spreads.len() - 1]);
}

fn tempdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dmoc-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn interrupted_run_keeps_its_points_and_resumes() {
    let dir = tempdir("resume");
    let coarse_file = dir.with_extension("toml");
    std::fs::create_dir_all(&dir).unwrap();
    let text = dmoc::problem_file::TWO_LINK_TOML.replace("nodes = 34", "nodes = 8");
    std::fs::write(&coarse_file, text).unwrap();
    let exe = env!("CARGO_BIN_EXE_dmoc");
    // Start a long run and kill it (SIGKILL) once a few points are on disk.
    let mut child = Command::new(exe)
        .args([
            "pareto",
            coarse_file.to_str().unwrap(),
            "--points",
            "200",
            "--no-figures",
            "--out",
        ])
        .arg(&dir)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let json = dir.join("front.json");
    let start = std::time::Instant::now();
    let saved = loop {
        if let Ok(s) = report::read_front_json(&json) {
            if s.points.len() >= 3 {
                break s;
            }
        }
        assert!(start.elapsed().as_secs() < 120, "no points written");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    child.kill().unwrap();
    child.wait().unwrap();
    // Whatever was on disk at the kill is a complete, parseable state.
    let killed = report::read_front_json(&json).unwrap();
    assert!(killed.points.len() >= saved.points.len());
    assert!(!killed.complete);
    // Resume with a total of n + 2 points: the old points are kept unchanged.
    let n = killed.points.len();
    let status = Command::new(exe)
        .args([
            "pareto",
            coarse_file.to_str().unwrap(),
            "--no-figures",
            "--points",
        ])
        .arg((n + 2).to_string())
        .arg("--resume")
        .arg(&dir)
        .status()
        .unwrap();
    assert!(status.success());
    let resumed = report::read_front_json(&json).unwrap();
    assert_eq!(resumed.points.len(), n + 2);
    assert!(resumed.complete);
    for p in &killed.points {
        assert!(resumed.points.contains(p), "point {} changed", p.along);
    }
    let csv = std::fs::read_to_string(dir.join("front.csv")).unwrap();
    assert_eq!(csv.lines().count(), n + 3);
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&coarse_file);
}

#[test]
fn ipopt_and_sqp_produce_the_same_front() {
    let mut pf = coarse(6);
    let mut ps = pf.pareto.clone().unwrap();
    ps.points = 5;
    pf.pareto = Some(ps);
    let ipopt = front_of(
        &pf,
        FrontMethod::ReferencePoint,
        SolverKind::Ipopt,
        &SolverSettings::default(),
    )
    .unwrap();
    let mut sqp_settings = SolverSettings::default();
    // The built-in SQP with its damped BFGS Hessian (its exact-Hessian mode does not converge
    // on the DMOC problem from the default initial guess).
    sqp_settings.set(SolverKind::Sqp, "hessian=bfgs").unwrap();
    let sqp = front_of(
        &pf,
        FrontMethod::ReferencePoint,
        SolverKind::Sqp,
        &sqp_settings,
    )
    .unwrap();
    assert!((ipopt.deterministic.j1 - sqp.deterministic.j1).abs() < 1e-6 * ipopt.deterministic.j1);
    assert_eq!(ipopt.points.len(), sqp.points.len());
    for (a, b) in ipopt.points.iter().zip(&sqp.points) {
        assert_eq!(a.along, b.along);
        assert!((a.j1 - b.j1).abs() < 1e-5 * a.j1, "J1 {} vs {}", a.j1, b.j1);
        assert!((a.j2 - b.j2).abs() < 1e-5 * a.j2, "J2 {} vs {}", a.j2, b.j2);
    }
}
