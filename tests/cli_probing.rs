//! What probing the command line found, each as a test: argument forms that
//! `--help` writes, settings that must be refused, an output folder that is locked and never
//! overwritten silently, resumed fronts checked against the problem, errors printed once with
//! their path, `dmoc solve --max-time`, `dmoc check --step 0`.

use std::path::{Path, PathBuf};
use std::process::Output;

use dmoc::moo::FrontState;

mod common;
use common::{dmoc, output_text as text};

fn tmp(name: &str) -> PathBuf {
    common::tmp_dir("cli-probing", name)
}

/// The arm with a 2 × 2 Gauss rule (4 samples): quick fronts. Files are named by the edit.
fn arm(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let base = dmoc::problem_file::TWO_LINK_TOML
        .replace("rule = \"grid\"", "rule = \"gauss\"")
        .replace("nodes = 34", "nodes = 2");
    let text = edit(base.clone());
    let n = std::fs::read_dir(dir).unwrap().count();
    let path = if text == base {
        dir.join("arm.toml")
    } else {
        dir.join(format!("arm-{n}.toml"))
    };
    std::fs::write(&path, text).unwrap();
    path
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn pareto(file: &Path, out: &Path, args: &[&str]) -> Output {
    dmoc()
        .arg("pareto")
        .arg(file)
        .args(["--no-figures", "--quiet"])
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn pairs_as_help_writes_them_are_accepted_and_nsga2_keeps_to_points() {
    let dir = tmp("pairs");
    let file = arm(&dir, |t| t);
    let o = pareto(
        &file,
        &dir.join("n"),
        &[
            "--method", "nsga2", "--nsga2", "8,3", "--region", "0.9,1.2", "--points", "4",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let s: FrontState = dmoc::report::read_front_json(&dir.join("n/front.json")).unwrap();
    assert!(
        !s.points.is_empty() && s.points.len() <= 4,
        "{}",
        s.points.len()
    );
    let ms = s.method_settings.unwrap();
    assert_eq!((ms.nsga2.population, ms.nsga2.generations), (8, 3));
    assert_eq!(ms.region, [0.9, 1.2]);
    // progress names generations of G, not points of the population
    let o = dmoc()
        .arg("pareto")
        .arg(&file)
        .args(["--no-figures", "--method", "nsga2", "--nsga2", "8,3"])
        .args(["--points", "4", "--force", "--out"])
        .arg(dir.join("n"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("generation   3/3"), "{out}");
    assert!(!out.contains("/4 along"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn settings_that_cannot_work_are_refused_with_their_name() {
    let dir = tmp("refused");
    let file = arm(&dir, |t| t);
    for (args, name) in [
        (&["--points", "0"][..], "points"),
        (&["--nsga2", "0,0", "--method", "nsga2"][..], "population"),
        (&["--region", "1.2,0.9", "--method", "nbi"][..], "region"),
        (&["--region", "0.9"][..], "region"),
        (&["--max-time", "0"][..], "max-time"),
        (&["--method", "nbi", "--points", "1"][..], "points"),
    ] {
        let o = pareto(&file, &dir.join("x"), args);
        assert!(!o.status.success(), "{args:?}: {}", text(&o));
        assert!(stderr(&o).contains(name), "{args:?}: {}", text(&o));
        assert!(!stderr(&o).contains("panicked"), "{}", text(&o));
    }
    for (key, value) in [
        ("step_along = 0.05", "step_along = 0.0"),
        ("step_away = 0.1", "step_away = -0.1"),
        ("tol = 1e-7 ", "tol = nan "),
        ("tol = 1e-7 ", "tol = 0.0 "),
    ] {
        let bad = arm(&dir, |t| t.replace(key, value));
        let o = pareto(&bad, &dir.join("y"), &[]);
        let name = key.split(' ').next().unwrap();
        assert_eq!(o.status.code(), Some(2), "{value}: {}", text(&o));
        assert!(
            stderr(&o).contains(&format!("pareto.{name}")),
            "{}",
            text(&o)
        );
    }
    let o = dmoc()
        .args(["check", "hs071", "--step", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(stderr(&o).contains("step"), "{}", text(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_output_folder_is_locked_and_a_front_is_not_overwritten_without_force() {
    let dir = tmp("lock");
    let file = arm(&dir, |t| t);
    let out = dir.join("out");
    let o = pareto(&file, &out, &["--points", "3"]);
    assert!(o.status.success(), "{}", text(&o));
    let first = std::fs::read_to_string(out.join("front.json")).unwrap();
    // a fresh run refuses to overwrite it
    let o = pareto(&file, &out, &["--points", "4"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(stderr(&o).contains("--force") && stderr(&o).contains("--resume"));
    assert_eq!(
        std::fs::read_to_string(out.join("front.json")).unwrap(),
        first
    );
    // another process holding the folder's lock: refused at once
    let lock = std::fs::File::create(out.join(".dmoc.lock")).unwrap();
    lock.try_lock().unwrap();
    let o = pareto(&file, &out, &["--points", "4", "--force"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(stderr(&o).contains("another dmoc run"), "{}", text(&o));
    drop(lock);
    // --force overwrites, and removes the figures of the earlier run
    std::fs::write(out.join("fig3_front.svg"), "<svg/>").unwrap();
    let o = pareto(&file, &out, &["--points", "4", "--force"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(!out.join("fig3_front.svg").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_resumed_front_is_checked_against_the_problem() {
    let dir = tmp("resume");
    let file = arm(&dir, |t| t);
    let out = dir.join("out");
    let o = pareto(&file, &out, &["--points", "3"]);
    assert!(o.status.success(), "{}", text(&o));
    // the problem changed under the saved front (before: a panic, "control vector length";
    // then "controls"; now the fingerprint names the key)
    let changed = arm(&dir, |t| t.replace("intervals = 19", "intervals = 18"));
    let o = dmoc()
        .arg("pareto")
        .arg(&changed)
        .args(["--no-figures", "--quiet", "--points", "5", "--resume"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(stderr(&o).contains("ocp.intervals: 19 in "), "{}", text(&o));
    assert!(!stderr(&o).contains("panicked"));
    // a hand-edited point
    let json = out.join("front.json");
    let original = std::fs::read_to_string(&json).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&original).unwrap();
    v["points"][1]["controls"].as_array_mut().unwrap().pop();
    std::fs::write(&json, v.to_string()).unwrap();
    let o = dmoc()
        .arg("pareto")
        .arg(&file)
        .args(["--no-figures", "--quiet", "--points", "5", "--resume"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(stderr(&o).contains("controls"), "{}", text(&o));
    // another method than the saved one
    std::fs::write(&json, original).unwrap();
    let o = dmoc()
        .arg("pareto")
        .arg(&file)
        .args(["--quiet", "--method", "nbi", "--resume"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(stderr(&o).contains("reference-point"), "{}", text(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_empty_front_is_a_failure_and_says_why() {
    let dir = tmp("empty");
    let file = arm(&dir, |t| t);
    let out = dir.join("out");
    // one iteration per solve: every solve hits its cap
    let o = pareto(&file, &out, &["--points", "3", "--max-iter", "1"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(stderr(&o).contains("no Pareto point"), "{}", text(&o));
    let s: FrontState = dmoc::report::read_front_json(&out.join("front.json")).unwrap();
    assert!(s.points.is_empty());
    let f = &s.failed[0];
    assert_eq!(f.status, Some(dmoc::nlp::Status::MaxIterations));
    assert!(
        f.note.as_deref().unwrap().contains("iteration cap of 1"),
        "{f:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn os_errors_name_the_path_once() {
    let dir = tmp("os");
    let file = arm(&dir, |t| t);
    let blocker = dir.join("plain-file");
    std::fs::write(&blocker, "").unwrap();
    let o = pareto(&file, &blocker.join("out"), &["--points", "2"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let e = stderr(&o);
    assert!(e.contains(&blocker.display().to_string()), "{e}");
    assert_eq!(e.matches("os error 20").count(), 1, "{e}");
    // a failed atomic write leaves no temporary file behind
    let target = dir.join("front.csv");
    std::fs::create_dir_all(&target).unwrap();
    assert!(dmoc::report::write_atomic(&target, b"x").is_err());
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `min (x₀ − 1)² + (x₁ − 2)²` s.t. `x₀ + x₁ ≤ 2` as a text `.nl` (written for the tests).
const TINY_NL: &str = "g3 1 1 0\n 2 1 1 0 0\n 0 1 0 0 0 0\n 0 0\n 0 2 0\n 0 0 0 1\n \
    0 0 0 0 0\n 2 2\n 0 0\n 0 0 0 0 0\nC0\nn0\nO0 0\no0\no5\no0\nv0\nn-1\nn2\no5\n\
    o0\nv1\nn-2\nn2\nr\n1 2\nb\n3\n3\nk1\n1\nJ0 2\n0 1\n1 1\nG0 2\n0 0\n1 0\n";

#[test]
fn solve_stops_at_max_time_with_a_status() {
    let dir = tmp("solve");
    let nl = dir.join("tiny.nl");
    std::fs::write(&nl, TINY_NL).unwrap();
    let o = dmoc().arg("solve").arg(&nl).arg("--json").output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["status"], "optimal");
    for solver in ["ipopt", "sqp"] {
        let o = dmoc()
            .arg("solve")
            .arg(&nl)
            .args(["--json", "--solver", solver, "--max-time", "1e-9"])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{solver}: {}", text(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["status"], "max_iterations", "{solver}: {v}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn study_refuses_an_unwritable_table_before_it_starts() {
    let dir = tmp("study");
    let blocker = dir.join("plain-file");
    std::fs::write(&blocker, "").unwrap();
    let t0 = std::time::Instant::now();
    let o = dmoc()
        .args(["study", "--quick", "--out"])
        .arg(blocker.join("table.md"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        stderr(&o).contains(&blocker.display().to_string()),
        "{}",
        text(&o)
    );
    // refused before any front was computed
    assert!(
        !String::from_utf8_lossy(&o.stdout).contains("front"),
        "{}",
        text(&o)
    );
    assert!(t0.elapsed().as_secs() < 60);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn max_time_stops_a_run_cleanly_and_it_resumes_from_there() {
    let dir = tmp("max-time");
    let file = arm(&dir, |t| t);
    let out = dir.join("out");
    let long = [
        "--method",
        "nsga2",
        "--nsga2",
        "40,100000",
        "--max-time",
        "1.5",
    ];
    let t0 = std::time::Instant::now();
    let o = pareto(&file, &out, &long);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(t0.elapsed().as_secs_f64() < 30.0);
    assert!(stderr(&o).contains("--resume"), "{}", text(&o));
    let s: FrontState = dmoc::report::read_front_json(&out.join("front.json")).unwrap();
    assert_eq!(s.stop, Some(dmoc::moo::StopReason::TimeLimit));
    let Some(dmoc::moo::MethodProgress::Nsga2(c)) = &s.progress else {
        panic!("no NSGA-II checkpoint: {:?}", s.progress)
    };
    let done = c.generation;
    assert!(done >= 1 && !s.points.is_empty());
    // the resumed run goes on from the saved generation
    let o = dmoc()
        .arg("pareto")
        .arg(&file)
        .args(["--no-figures", "--quiet", "--max-time", "1.5", "--resume"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let s: FrontState = dmoc::report::read_front_json(&out.join("front.json")).unwrap();
    let Some(dmoc::moo::MethodProgress::Nsga2(c)) = &s.progress else {
        panic!("no NSGA-II checkpoint")
    };
    assert!(c.generation > done, "{} after {done}", c.generation);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A front whose sweeps would keep more memory than the machine has ends before it starts
/// with the figures and the remedies (exit 2), not with an abort in an allocation: here the
/// paper's 34 × 34 grid (1156 samples, 38 controls, about 2.3 MB of Gauss–Newton rows and blocks) against
/// a limit of 1 MB set by `DMOC_MEMORY_LIMIT_GB`; quasi-Newton keeps no rows and runs.
#[test]
fn a_front_larger_than_the_memory_is_refused_before_it_starts() {
    let d = tmp("memory");
    let file = d.join("paper.toml");
    std::fs::write(&file, dmoc::problem_file::TWO_LINK_TOML).unwrap();
    let o = dmoc()
        .args(["pareto", "--no-figures", "--quiet", "--points", "2"])
        .arg(&file)
        .arg("--out")
        .arg(d.join("o"))
        .env("DMOC_MEMORY_LIMIT_GB", "0.001")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let e = stderr(&o);
    assert!(e.contains("not enough memory"), "{e}");
    assert!(e.contains("1156 samples"), "{e}");
    assert!(e.contains("1.0 MB available"), "{e}");
    assert!(e.contains("quasi-newton"), "{e}");
    assert!(!d.join("o").join("front.json").exists());
}
