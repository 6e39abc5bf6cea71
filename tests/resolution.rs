//! Issue 28: "optimal" only for discrete motions the forward simulation reproduces
//! (`src/vi/resolution.rs`, `docs/resolution.md`).

use std::path::{Path, PathBuf};
use std::process::Command;

use dmoc::nlp::Status;
use dmoc::Problem;

const DMOC: &str = env!("CARGO_BIN_EXE_dmoc");

fn problems() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("problems")
}

/// Every problem file that solves today: its DMOC nodes are the forward simulation of its
/// controls to `1e-8` of the motion's range, and its status stays `optimal`.
#[test]
fn every_problem_file_solves_to_nodes_the_forward_simulation_reproduces() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(problems())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    for f in &files {
        let r = Problem::from_file(f).unwrap().ocp().unwrap();
        let res = &r.resolution;
        eprintln!(
            "{}: {} (solver {}), {}",
            f.display(),
            r.status,
            r.solution.status,
            res.summary()
        );
        assert_eq!(
            r.status,
            Status::Optimal,
            "{}: {}",
            f.display(),
            res.summary()
        );
        assert!(res.resolved, "{}: {}", f.display(), res.summary());
        assert!(
            res.max_node_gap <= res.tolerance && res.tolerance >= 1e-8,
            "{}: {}",
            f.display(),
            res.summary()
        );
        assert!(res.max_eta.is_finite(), "{}", res.summary());
    }
}

fn ocp_json(file: &Path, extra: &[&str]) -> serde_json::Value {
    let o = Command::new(DMOC)
        .arg("ocp")
        .arg(file)
        .arg("--json")
        .args(extra)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    serde_json::from_str(&out).unwrap_or_else(|e| {
        panic!(
            "ocp --json of {}: {e}\n{out}\n{}",
            file.display(),
            String::from_utf8_lossy(&o.stderr)
        )
    })
}

/// The largest change of a coordinate in one step of the nodes of `ocp --json`.
fn largest_step(v: &serde_json::Value) -> f64 {
    let q: Vec<Vec<f64>> = serde_json::from_value(v["q"].clone()).unwrap();
    q.windows(2)
        .flat_map(|w| w[0].iter().zip(&w[1]).map(|(a, b)| (b - a).abs()))
        .fold(0.0, f64::max)
}

/// The vertical four-link arm of issue 28 (`problems/four_link.toml`). Without a bound on the
/// steps its DMOC solution with 40 intervals used to be "optimal" with jumps of radians per
/// step that no forward simulation reproduces: now it is `unresolved`, with the advice. With
/// the file's `max_step_change = 0.3` it is optimal and a motion: every sample's simulation
/// under its controls succeeds.
#[test]
fn the_four_link_arm_is_optimal_only_as_a_motion_of_the_system() {
    let file = problems().join("four_link.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    assert_eq!(text.matches("max_step_change = 0.3\n").count(), 1);
    let free =
        std::env::temp_dir().join(format!("dmoc-four-link-free-{}.toml", std::process::id()));
    std::fs::write(&free, text.replace("max_step_change = 0.3\n", "")).unwrap();

    let v = ocp_json(&free, &[]);
    eprintln!(
        "four_link without a step bound: {}, J1 {}, largest step {:.3} rad, resolution {}",
        v["status"],
        v["J1"],
        largest_step(&v),
        v["resolution"]
    );
    if v["status"] == "optimal" || v["status"] == "acceptable" {
        // a motion after all: the forward simulation of the controls must succeed
        let o = Command::new(DMOC)
            .arg("check-samples")
            .arg(&free)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{}, but the forward simulation of its controls fails: {}{}",
            v["status"],
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
    } else {
        assert_eq!(v["status"], "unresolved", "{v}");
        assert_eq!(v["resolution"]["resolved"], false);
        let o = Command::new(DMOC).arg("ocp").arg(&free).output().unwrap();
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(!o.status.success());
        assert!(
            out.contains("(the solver said optimal)")
                && out.contains("NOT a motion")
                && out.contains("ocp.max_step_change"),
            "{out}"
        );
    }
    let _ = std::fs::remove_file(&free);

    let v = ocp_json(&file, &[]);
    assert_eq!(v["status"], "optimal", "{v}");
    assert_eq!(v["resolution"]["resolved"], true);
    assert!(largest_step(&v) <= 0.3 + 1e-7, "{}", largest_step(&v));
    let o = Command::new(DMOC)
        .arg("check-samples")
        .arg(&file)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.contains("9 samples, 0 failed"), "{out}");
}

/// Issue 28, item 4: a front whose samples cannot all be simulated at the deterministic
/// controls starts by continuation in the uncertainty's spread (`src/moo/spread.rs`). The UR5
/// reach of `problems/ur5_reach.toml` over 1 s in 20 steps (the file's comment: the optimum
/// spins the wrists and samples fail) used to end "evaluation failed: sample 6 ...".
#[test]
fn a_front_whose_samples_fail_at_the_deterministic_controls_starts_in_the_spread() {
    let text = std::fs::read_to_string(problems().join("ur5_reach.toml")).unwrap();
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/urdf/ur5_robot.urdf");
    let changed = text
        .replace("t_final = 0.5\n", "t_final = 1.0\n")
        .replace("intervals = 25\n", "intervals = 20\n")
        .replace(
            "file = \"../tests/data/urdf/ur5_robot.urdf\"",
            &format!("file = {:?}", urdf.display().to_string()),
        )
        .replace("points = 5\n", "points = 3\n");
    assert_ne!(changed, text);
    let file = std::env::temp_dir().join(format!("dmoc-ur5-1s-{}.toml", std::process::id()));
    std::fs::write(&file, &changed).unwrap();
    let problem = Problem::from_file(&file).unwrap();
    let _ = std::fs::remove_file(&file);

    // the premise: a sample cannot be simulated under the deterministic controls
    let det = problem.ocp().unwrap();
    assert_eq!(det.status, Status::Optimal, "{}", det.resolution.summary());
    let check = problem.check_samples(&det.controls_flat()).unwrap();
    assert!(check.failed > 0, "every sample simulates: {check:?}");

    let front = problem
        .front(dmoc::moo::FrontMethod::ReferencePoint)
        .unwrap();
    let spread = front.spread.as_ref().expect("started by the continuation");
    eprintln!(
        "continuation: {} stages {:?}, start J1 {} J2 {}, {} points",
        spread.stages.len(),
        spread
            .stages
            .iter()
            .map(|s| (s.spread, s.j1, s.j2))
            .collect::<Vec<_>>(),
        front.deterministic.j1,
        front.deterministic.j2,
        front.points.len()
    );
    assert!(spread.reason.contains("sample"), "{}", spread.reason);
    assert_eq!(spread.deterministic_j1, det.j1);
    let last = spread.stages.last().unwrap();
    assert_eq!(last.spread, 1.0);
    assert!(spread.stages.iter().all(|s| s.status.is_success()));
    assert!(spread.stages.windows(2).all(|w| w[0].spread < w[1].spread));
    // the start is evaluated over the problem's own samples, every one simulated
    assert_eq!(front.deterministic.j1, last.j1);
    assert_eq!(front.deterministic.j2, last.j2);
    let start = problem
        .check_samples(&front.deterministic.controls)
        .unwrap();
    assert_eq!(start.failed, 0);
    assert_eq!(front.points.len(), 3, "{:?}", front.failed);
    assert!(front
        .points
        .iter()
        .all(|p| p.solved() && p.j1.is_finite() && p.j2.is_finite()));
}

/// The continuous-time replay of the controls (`src/vi/replay.rs`): the pendulum's discrete
/// optimum with 40 intervals misses its target by more than 0.1 in continuous time (the
/// discrete motion is a second-order approximation), `dmoc ocp` says so and advises the
/// intervals for 1e-3 from the `K⁻²` rate, and with that many the continuous miss is 1e-3.
#[test]
fn the_continuous_replay_measures_the_discretization_and_its_advice_holds() {
    let file = problems().join("pendulum.toml");
    let o = Command::new(DMOC).arg("ocp").arg(&file).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    let line = out
        .lines()
        .find(|l| l.starts_with("continuous"))
        .unwrap_or_else(|| panic!("{out}"));
    let k: usize = line
        .split("about ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    let miss = |r: &dmoc::app::OcpResult| {
        r.replay_residual
            .iter()
            .fold(0.0_f64, |m, v| m.max(v.abs()))
    };
    let coarse = Problem::from_file(&file).unwrap().ocp().unwrap();
    assert!(miss(&coarse) > 0.1, "{:?}", coarse.replay_residual);
    assert!(coarse.replay.accuracy < 1e-8);
    assert!((400..1000).contains(&k), "{line}");
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace("intervals = 40\n", &format!("intervals = {k}\n"));
    let fine = Problem::from_toml(&text, "pendulum.toml")
        .unwrap()
        .ocp()
        .unwrap();
    assert_eq!(fine.status, Status::Optimal);
    assert!(
        miss(&fine) <= 1.5e-3,
        "{k} intervals: {:?}",
        fine.replay_residual
    );
    assert!(
        fine.replay.max_node_gap < 1e-3,
        "{}",
        fine.replay.max_node_gap
    );
    // the README's figure: the paper's arm at its 19 intervals misses by 0.75 in continuous time
    let arm = Problem::from_file(problems().join("two_link_symbolic.toml"))
        .unwrap()
        .ocp()
        .unwrap();
    assert!(
        (0.7..0.8).contains(&miss(&arm)),
        "{:?}",
        arm.replay_residual
    );
}

/// The pendulum with every step bounded by 0.15 rad (`problems/pendulum.toml` plus
/// `max_step_change = 0.15`): the bound is active, and the deterministic point is dominated by
/// single-shooting motions, which have no bound.
fn bounded_pendulum() -> Problem {
    let text = std::fs::read_to_string(problems().join("pendulum.toml"))
        .unwrap()
        .replace(
            "intervals = 40\n",
            "intervals = 40\nmax_step_change = 0.15\n",
        )
        .replace(
            "[pareto]\npoints = 12\n",
            "[pareto]\npoints = 6\nstep_away = 0.05\n",
        );
    assert_eq!(text.matches("max_step_change").count(), 1);
    assert!(text.contains("step_away = 0.05"));
    Problem::from_toml(&text, "pendulum.toml").unwrap()
}

/// Resolution step by step (`src/vi/resolution.rs`): the upright end of the swing amplifies
/// the solver's residuals, so the forward simulation from `q0` parts from the nodes by more
/// than the tolerance; every single forward step from a node lands on the next one, so the
/// solution is a motion and stays optimal (it was `unresolved` before the step check).
#[test]
fn a_motion_that_amplifies_residuals_is_resolved_step_by_step() {
    let r = bounded_pendulum().ocp().unwrap();
    let res = &r.resolution;
    eprintln!("{}", res.summary());
    assert!(
        res.max_node_gap > res.tolerance,
        "the premise (the global gap above its tolerance) no longer holds: {}",
        res.summary()
    );
    assert!(
        res.max_step_gap <= 1e-3 * res.tolerance,
        "{}",
        res.summary()
    );
    assert!(res.resolved);
    assert_eq!(r.status, Status::Optimal);
    assert!(res.summary().contains("step by step"));
    // the far roots of the free four-link arm still fail step by step
    let text = std::fs::read_to_string(problems().join("four_link.toml"))
        .unwrap()
        .replace("max_step_change = 0.3\n", "");
    let free = Problem::from_toml(&text, "four_link.toml")
        .unwrap()
        .ocp()
        .unwrap();
    assert_eq!(free.status, Status::Unresolved);
    assert!(free.resolution.max_step_gap > free.resolution.tolerance);
}

/// A dominated start (`src/moo/front.rs`): every target near the bounded pendulum's
/// deterministic point is reachable, so the walk starts again from the solution that
/// dominates it, and the front is found there (before: "every target was reachable after 8
/// pushes").
#[test]
fn a_dominated_deterministic_point_restarts_the_walk_from_a_point_that_dominates_it() {
    let p = bounded_pendulum();
    let det = p.ocp().unwrap();
    let front = p.front(dmoc::moo::FrontMethod::ReferencePoint).unwrap();
    assert_eq!(
        front.dominated_starts.len(),
        1,
        "{:?}",
        front.dominated_starts
    );
    let left = &front.dominated_starts[0];
    assert_eq!(left.controls, det.controls_flat());
    assert!(front.deterministic.j1 < left.j1 && front.deterministic.j2 < left.j2);
    assert_eq!(front.points.len(), 6, "{:?}", front.failed);
    for q in &front.points {
        assert!(q.solved() && q.j1 < left.j1 && q.j2 < left.j2, "{q:?}");
    }
    assert_eq!(
        front.normalization.scale,
        [front.deterministic.j1, front.deterministic.j2]
    );
}
