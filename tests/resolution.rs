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
