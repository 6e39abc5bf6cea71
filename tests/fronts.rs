//! Front methods, quality indicators and the second mechanical system (the cart-pole).

use std::path::PathBuf;
use std::process::Command;

mod common;
use common::front_of;
use dmoc::app;
use dmoc::moo::indicators::{dominates, non_dominated};
use dmoc::moo::{FrontMethod, FrontState, Origin};
use dmoc::nlp::{check_derivatives, CheckOptions};
use dmoc::problem_file::ProblemFile;
use dmoc::solver::{SolverKind, SolverSettings};

const CART_POLE: &str = include_str!("../problems/cart_pole.toml");

fn cart_pole() -> ProblemFile {
    ProblemFile::parse(CART_POLE, "problems/cart_pole.toml").unwrap()
}

fn coarse_arm(nodes: usize, points: usize) -> ProblemFile {
    let mut pf = ProblemFile::builtin().unwrap();
    for p in &mut pf.uncertainty.as_mut().unwrap().parameters {
        p.nodes = nodes;
    }
    pf.pareto.as_mut().unwrap().points = points;
    pf
}

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

fn dmoc_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_dmoc"))
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dmoc-fronts-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn cart_pole_transcription_passes_the_derivative_checker() {
    let pf = cart_pole();
    let model = app::build(&pf).unwrap();
    let mut nlp = model.transcription().unwrap();
    assert_eq!(nlp.num_variables(), 2 * 41 + 40);
    let n = nlp.num_variables();
    let mut x0 = vec![0.0; n];
    nlp.initial_point(&mut x0);
    let mut state = 5u64;
    for seed in 0..3 {
        let x: Vec<f64> = x0
            .iter()
            .map(|v| v + (0.3 + seed as f64) * lcg(&mut state))
            .collect();
        let opts = CheckOptions {
            seed,
            ..Default::default()
        };
        let r = check_derivatives(nlp.as_mut(), Some(&x), &opts).unwrap();
        assert!(r.passed(), "point {seed}: {r}");
        assert!(r.hessian.is_some() && r.jacobian.is_some());
    }
}

#[test]
fn cart_pole_ocp_and_fronts_run_from_the_command_line() {
    let out = Command::new(dmoc_bin())
        .args(["ocp", "problems/cart_pole.toml", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "optimal");
    assert!(v["max_violation"].as_f64().unwrap() < 1e-9);
    let tip: Vec<f64> = serde_json::from_value(v["tip_final"].clone()).unwrap();
    // pole tip upright over the cart at x = 0, at rest
    assert!(
        tip[0].abs() < 1e-8 && (tip[1] - 1.0).abs() < 1e-8,
        "{tip:?}"
    );
    assert!(tip[2].abs() < 1e-8 && tip[3].abs() < 1e-8, "{tip:?}");
    assert_eq!(v["controls"][0].as_array().unwrap().len(), 1);
    // Every method, the scalarizations included (they failed here before the guide front
    // and the quasi-Newton fallback, see docs/fronts.md).
    for &m in FrontMethod::ALL {
        let method = m.as_str();
        let dir = tmp_dir(method);
        let out = Command::new(dmoc_bin())
            .args(["pareto", "problems/cart_pole.toml", "--points", "6"])
            .args(["--nsga2", "20,10", "--no-figures"])
            .args(["--method", method, "--out"])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{method}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        let state: FrontState = dmoc::report::read_front_json(&dir.join("front.json")).unwrap();
        assert_eq!(state.samples, 11);
        assert!(
            state.points.len() >= 4 && state.points.len() <= 6,
            "{method}: {} points, failed {:?}",
            state.points.len(),
            state.failed.iter().map(|p| &p.note).collect::<Vec<_>>()
        );
        let q = state.quality.as_ref().expect("quality in front.json");
        assert_eq!(q.method.as_str(), method);
        assert!(q.indicators.hypervolume > 0.0);
        // the deterministic solution is not Pareto optimal here either
        let det = [state.deterministic.j1, state.deterministic.j2];
        assert!(state.points.iter().any(|p| dominates([p.j1, p.j2], det)));
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// Piecewise-linear interpolation of a front (sorted by J1) at `x`, `None` outside.
fn interpolate(front: &[[f64; 2]], x: f64) -> Option<f64> {
    front.windows(2).find_map(|w| {
        (w[0][0] <= x && x <= w[1][0])
            .then(|| w[0][1] + (x - w[0][0]) / (w[1][0] - w[0][0]) * (w[1][1] - w[0][1]))
    })
}

#[test]
fn every_method_returns_non_dominated_points_and_nbi_agrees_with_the_reference_points() {
    let mut pf = coarse_arm(4, 9);
    let mut ms = pf.methods.clone().unwrap_or_default();
    ms.nsga2.population = 24;
    ms.nsga2.generations = 15;
    pf.methods = Some(ms);
    let settings = SolverSettings::default();
    // The arm reaches the target in several homotopy classes (the elbow wound either way);
    // the methods are local, and an anchor solve (NBI, epsilon-constraint) may settle in
    // another class, whose front can dominate this one. Points are compared across methods
    // only within the class of the deterministic solution: final nominal configuration
    // within 0.5 rad of the deterministic one.
    let model = app::build(&pf).unwrap();
    let nominal = model.nominal_params().to_vec();
    let final_q = |u: &[f64]| {
        model
            .simulate(u, &nominal)
            .unwrap()
            .q
            .last()
            .unwrap()
            .clone()
    };
    let mut fronts = Vec::new();
    let mut other_class = 0;
    for &m in FrontMethod::ALL {
        let s = front_of(&pf, m, SolverKind::Ipopt, &settings).unwrap();
        let pts: Vec<[f64; 2]> = s
            .points
            .iter()
            .map(|p| s.normalization.apply([p.j1, p.j2]))
            .collect();
        // NBI: when an anchor settled in the other elbow class, its points dominate most of
        // this class's NBI points (dropped as dominated); which of the remaining hard solves
        // (100+ iterations) land where depends on rounding, so NBI is held to 2 points plus
        // the reason below (a point in another class) when it has fewer than 3.
        let least = if m == FrontMethod::Nbi { 2 } else { 3 };
        assert!(pts.len() >= least, "{m}: {} points", pts.len());
        assert_eq!(
            non_dominated(&pts).len(),
            pts.len(),
            "{m}: dominated points"
        );
        // Only a solver labels a point: gradient methods' points were solved (or stand in
        // for a failed anchor, saying so), NSGA-II's carry no solver status at all.
        for p in &s.points {
            match m {
                FrontMethod::Nsga2 => {
                    assert_eq!(p.status, None, "{m}: {p:?}");
                    assert_eq!(p.origin, Origin::Evolutionary);
                }
                _ => {
                    assert!(p.solved(), "{m}: {:?} {:?}", p.status, p.note);
                    assert_eq!(p.origin, Origin::Solved, "{m}: {:?}", p.note);
                }
            }
        }
        for f in &s.failed {
            assert!(!f.solved() || f.note.is_some(), "{m}: {f:?}");
        }
        let q = s.quality.as_ref().unwrap();
        assert_eq!(q.method, m);
        assert!(q.evaluations > 0 && q.indicators.hypervolume > 0.0);
        let q_det = final_q(&s.deterministic.controls);
        let same_class: Vec<[f64; 2]> = s
            .points
            .iter()
            .zip(&pts)
            .filter(|(p, _)| {
                let qf = final_q(&p.controls);
                (0..2).all(|i| (qf[i] - q_det[i]).abs() < 0.5)
            })
            .map(|(_, x)| *x)
            .collect();
        other_class += pts.len() - same_class.len();
        if pts.len() < 3 {
            assert!(
                same_class.len() < pts.len(),
                "{m}: {} points, none in another homotopy class",
                pts.len()
            );
        }
        if m == FrontMethod::ReferencePoint {
            // the walk from the deterministic point stays in its class
            assert_eq!(same_class.len(), pts.len());
        }
        fronts.push((m, same_class));
    }
    // Gradient-based methods find (locally) Pareto-optimal points: none of them is dominated
    // by a point of another gradient-based method beyond the solver tolerance.
    let gradient_based: Vec<_> = fronts
        .iter()
        .filter(|(m, _)| *m != FrontMethod::Nsga2)
        .collect();
    for (ma, a) in &gradient_based {
        for (mb, b) in &gradient_based {
            for p in b.iter() {
                let shifted = [p[0] - 1e-5, p[1] - 1e-5];
                assert!(
                    !a.iter().any(|q| dominates(*q, shifted)),
                    "a {mb} point {p:?} is dominated by a {ma} point"
                );
            }
        }
    }
    // NBI and reference points lie on the same curve where both apply.
    let mut refp = fronts[0].1.clone();
    refp.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let nbi = &fronts[3].1;
    assert_eq!(fronts[3].0, FrontMethod::Nbi);
    let mut compared = 0;
    for p in nbi {
        if let Some(y) = interpolate(&refp, p[0]) {
            compared += 1;
            // tolerance: solver tolerance plus the chord error of the interpolation
            assert!(
                (p[1] - y).abs() < 1e-3 + 2e-3 * y,
                "NBI point {p:?} vs reference-point front {y}"
            );
            eprintln!("NBI {p:?} reference front {y} difference {:e}", p[1] - y);
        }
    }
    eprintln!("{other_class} points of the gradient methods in another homotopy class");
    // (NBI's anchors can leave the class; then fewer of its points are comparable)
    assert!(
        compared >= 3.min(nbi.len()),
        "only {compared} of {} NBI points inside the reference front",
        nbi.len()
    );
}
