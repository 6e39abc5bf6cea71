//! Results that do not depend on the number of threads (issue: "a forward simulation you can
//! trust"): every sample's Newton predictor is fixed by the sample and the controls, and the
//! sums run in fixed groups in a fixed order, so `F`, `∇F`, the Gauss–Newton matrix and
//! whole fronts are bitwise identical for any thread count.

mod common;
use common::{front_of, samples_of};
use dmoc::moo::FrontMethod;
use std::path::PathBuf;
use std::process::Command;

use dmoc::app;
use dmoc::objectives::{Evaluation, Level, Measure};
use dmoc::problem_file::ProblemFile;
use dmoc::solver::{SolverKind, SolverSettings};

fn problem(name: &str) -> ProblemFile {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("problems")
        .join(format!("{name}.toml"));
    ProblemFile::load(&path).unwrap()
}

/// Every number of an evaluation, as bits.
fn bits(e: &Evaluation) -> Vec<u64> {
    let mut v = vec![e.effort.to_bits(), e.miss.to_bits()];
    v.extend(e.grad_effort.iter().map(|x| x.to_bits()));
    v.extend(e.grad_miss.iter().map(|x| x.to_bits()));
    v.extend(e.gn_miss.iter().map(|x| x.to_bits()));
    v
}

/// `F`, `∇F` and the Gauss–Newton matrix at the deterministic controls and at a perturbation
/// of them, in a pool of `threads` threads (the outcome, or the error message).
fn evaluations(
    pf: &ProblemFile,
    measure: Measure,
    threads: usize,
) -> Vec<Result<Vec<u64>, String>> {
    let model = app::build(pf).unwrap();
    let samples = samples_of(pf).unwrap();
    let det = model
        .solve_ocp(SolverKind::Ipopt, &SolverSettings::default(), None)
        .unwrap();
    let u0 = det.controls_flat();
    let u1: Vec<f64> = u0
        .iter()
        .enumerate()
        .map(|(i, v)| v * (1.0 + 0.05 * (i as f64 * 0.7).sin()))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut obj = model.objectives(&samples);
        obj.set_measure(measure);
        let level = if measure == Measure::Mean {
            Level::GaussNewton
        } else {
            Level::Gradient
        };
        [u0, u1]
            .iter()
            .map(|u| {
                let mut e = Evaluation::new(u.len());
                obj.evaluate(u, level, &mut e)
                    .map(|_| bits(&e))
                    .map_err(|err| err.to_string())
            })
            .collect()
    })
}

#[test]
fn evaluations_are_bitwise_identical_for_1_2_3_4_and_8_threads() {
    let mut arm_var = problem("two_link");
    arm_var.pareto.get_or_insert_with(Default::default).measure = Measure::Variance;
    let cases = [
        ("two_link", problem("two_link"), Measure::Mean),
        ("two_link variance", arm_var.clone(), Measure::Variance),
        ("three_link", problem("three_link"), Measure::Mean),
        (
            "cart_double_pendulum",
            problem("cart_double_pendulum"),
            Measure::Mean,
        ),
    ];
    for (name, pf, measure) in &cases {
        let one = evaluations(pf, *measure, 1);
        assert!(one.iter().all(|r| r.is_ok()), "{name}: {one:?}");
        for threads in [2, 3, 4, 8] {
            assert!(
                evaluations(pf, *measure, threads) == one,
                "{name}: {threads} threads differ from 1"
            );
        }
    }
}

/// The case: a three-link arm, t_f = 1 s, 20 intervals, lengths N(1, 0.001²) cut to
/// [0.995, 1.005] on a 3 × 3 × 3 Gauss rule. At 20 intervals the last step of some samples
/// has no solution near the nominal trajectory (a fold of the discrete problem): the outcome
/// must be the same for every thread count, and a failure must say which sample and why,
/// never a value from a far-away root.
#[test]
fn the_twenty_interval_three_link_case_has_one_outcome_for_every_thread_count() {
    let mut pf = problem("three_link");
    pf.ocp.intervals = 20;
    let one = evaluations(&pf, Measure::Mean, 1);
    for threads in [2, 3, 4, 8] {
        assert_eq!(
            evaluations(&pf, Measure::Mean, threads),
            one,
            "{threads} threads"
        );
    }
    for r in &one {
        match r {
            Ok(bits) => {
                // a converged evaluation has a miss of the size the 1e-3 length spread gives
                let j2 = f64::from_bits(bits[1]);
                assert!(j2 < 1.0, "J2 = {j2}: a far-away root");
            }
            Err(msg) => assert!(
                msg.contains("sample") && msg.contains("step"),
                "unhelpful failure: {msg}"
            ),
        }
    }
}

fn front_points(file: &str, extra: &[&str], threads: usize) -> String {
    let dir = std::env::temp_dir().join(format!(
        "dmoc-det-{}-{threads}-{}",
        file.replace('/', "_"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_dmoc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("RAYON_NUM_THREADS", threads.to_string())
        .args(["pareto", file, "--no-figures", "--quiet", "--out"])
        .arg(&dir)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{file} with {threads} threads: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("front.json")).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    // the points and the deterministic point (times and thread counts excluded)
    let strip = |p: &serde_json::Value| {
        let mut p = p.clone();
        if let Some(o) = p.as_object_mut() {
            o.retain(|k, _| !k.contains("time") && k != "elapsed_s");
        }
        p
    };
    let pts: Vec<_> = v["points"].as_array().unwrap().iter().map(strip).collect();
    assert!(!pts.is_empty());
    serde_json::to_string(&(strip(&v["deterministic"]), pts)).unwrap()
}

#[test]
fn fronts_are_bitwise_identical_for_1_2_3_and_4_threads() {
    // a measure other than the mean: the CVaR of the miss, on the cart double pendulum
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("problems/cart_double_pendulum.toml"),
    )
    .unwrap();
    assert!(text.contains("[pareto]\n"));
    let text = text.replace(
        "[pareto]\n",
        "[pareto]\nmeasure = { kind = \"cvar\", beta = 0.8, smoothing = 0.0005 }\n",
    );
    let cvar_path = std::env::temp_dir().join(format!("dmoc-det-cvar-{}.toml", std::process::id()));
    std::fs::write(&cvar_path, text).unwrap();
    let cvar = cvar_path.to_str().unwrap().to_string();
    let cases: [(&str, &[&str]); 3] = [
        ("problems/two_link.toml", &[]),
        ("problems/three_link.toml", &["--points", "8"]),
        (&cvar, &["--points", "4"]),
    ];
    let mut differing = Vec::new();
    for (file, extra) in cases {
        let one = front_points(file, extra, 1);
        for threads in [2, 3, 4] {
            if front_points(file, extra, threads) != one {
                differing.push(format!("{file} with {threads} threads"));
            }
        }
    }
    let _ = std::fs::remove_file(&cvar_path);
    assert!(
        differing.is_empty(),
        "fronts that differ from the one with 1 thread: {differing:?}"
    );
}

/// The four-parameter arm (lengths and masses) on an 8^4 = 4096-sample tensor grid.
#[test]
fn the_four_parameter_arm_computes_its_front_on_an_8_to_the_4_grid() {
    let mut pf = problem("two_link_masses");
    let u = pf.uncertainty.as_mut().unwrap();
    u.rule = dmoc::uncertainty::SampleRule::Grid;
    u.level = None;
    for p in &mut u.parameters {
        p.nodes = 8;
    }
    pf.pareto.as_mut().unwrap().points = 6;
    let s = front_of(
        &pf,
        FrontMethod::ReferencePoint,
        SolverKind::Ipopt,
        &SolverSettings::default(),
    )
    .unwrap();
    assert_eq!(s.samples, 4096);
    assert_eq!(s.points.len(), 6, "{:?}", s.failed);
    assert!(s.points.iter().all(|p| p.solved()));
}
