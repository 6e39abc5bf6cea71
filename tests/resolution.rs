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
        .filter(|p| !p.ends_with("four_link.toml"))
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
        assert!(
            res.max_eta.is_finite() && res.max_eta < 1.0,
            "{}",
            res.summary()
        );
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

/// The vertical four-link arm of issue 28 (`problems/four_link.toml`): with 40 intervals its
/// DMOC solution used to be "optimal" with jumps of radians per step that no forward
/// simulation reproduces. Now it ends either as a motion (the nominal simulation of its
/// controls succeeds) or as `unresolved` with the advice of more intervals.
#[test]
fn the_four_link_arm_is_optimal_only_as_a_motion_of_the_system() {
    let file = problems().join("four_link.toml");
    let v = ocp_json(&file, &[]);
    let status = v["status"].as_str().unwrap().to_string();
    eprintln!(
        "four_link, 40 intervals: {status}, J1 {}, largest step {:.3} rad, resolution {}",
        v["J1"],
        largest_step(&v),
        v["resolution"]
    );
    if status == "optimal" || status == "acceptable" {
        // a motion: the forward simulation of the controls succeeds and ends at the target
        let o = Command::new(DMOC)
            .arg("check-samples")
            .arg(&file)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{status}, but the forward simulation of its controls fails: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(
            largest_step(&v) < 1.0,
            "{status} with steps of {} rad",
            largest_step(&v)
        );
    } else {
        assert_eq!(status, "unresolved", "{v}");
        let res = &v["resolution"];
        assert_eq!(res["resolved"], false);
        let k = res["advised_intervals"]
            .as_u64()
            .expect("advice of more intervals");
        assert!(k > 40, "{res}");
        // the advice is printed for people too
        let o = Command::new(DMOC).arg("ocp").arg(&file).output().unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(!o.status.success());
        assert!(
            text.contains("NOT a motion") && text.contains("try ocp.intervals >="),
            "{text}"
        );
    }
}
