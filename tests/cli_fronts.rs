//! `dmoc pareto` as a user runs it (child processes): every method on both problem files
//! finishes within its caps and reports progress; SIGINT / SIGTERM stop it cleanly and
//! `--resume` completes the run with the same points as an uninterrupted one.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use dmoc::moo::{FrontMethod, FrontState, Origin, StopReason};

mod common;
use common::{dmoc, output_text as text};

fn tmp(name: &str) -> PathBuf {
    common::tmp_dir("cli-fronts", name)
}

/// A problem file of the repository with another sample rule: `nodes` Gauss points per
/// parameter, or the file's own grid when `nodes` is `None`.
fn coarse(file: &str, nodes_from: usize, nodes: Option<usize>, dir: &Path) -> PathBuf {
    let mut text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap();
    if let Some(n) = nodes {
        text = text
            .replace("rule = \"grid\"", "rule = \"gauss\"")
            .replace(&format!("nodes = {nodes_from}"), &format!("nodes = {n}"));
    }
    let path = dir.join(Path::new(file).file_name().unwrap());
    std::fs::write(&path, text).unwrap();
    path
}

fn front_of(dir: &Path) -> FrontState {
    dmoc::report::read_front_json(&dir.join("front.json")).unwrap()
}

#[test]
fn every_method_on_both_problem_files_finishes_within_its_caps_and_reports_progress() {
    let dir = tmp("methods");
    let files = [
        (
            "two_link",
            coarse("problems/two_link.toml", 34, Some(2), &dir),
        ),
        (
            "cart_pole",
            coarse("problems/cart_pole.toml", 11, Some(2), &dir),
        ),
    ];
    let (max_time, solve_time) = (240.0, 60.0);
    for (name, file) in &files {
        for &m in FrontMethod::ALL {
            let out = dir.join(format!("{name}-{m}"));
            let t0 = Instant::now();
            let o = dmoc()
                .arg("pareto")
                .arg(file)
                .args(["--method", m.as_str(), "--points", "5", "--no-figures"])
                .args(["--nsga2", "12,4"])
                .args(["--max-time", &max_time.to_string()])
                .args(["--solve-time", &solve_time.to_string()])
                .arg("--out")
                .arg(&out)
                .output()
                .unwrap();
            let wall = t0.elapsed().as_secs_f64();
            let log = text(&o);
            assert!(o.status.success(), "{name} {m}: {log}");
            assert!(wall < max_time, "{name} {m}: {wall} s");
            // progress: one line per finished stage (stdout is a pipe here)
            let stdout = String::from_utf8_lossy(&o.stdout);
            let lines = stdout.lines().filter(|l| l.starts_with('[')).count();
            assert!(lines >= 5, "{name} {m}: {lines} progress lines\n{log}");
            match m {
                FrontMethod::Nsga2 => assert!(stdout.contains("generation   4/4"), "{log}"),
                _ => assert!(stdout.contains("point   5/5") || stdout.contains("point 5/5")),
            }
            let s = front_of(&out);
            assert_eq!(s.method, m);
            assert!(s.complete && s.stop.is_none(), "{name} {m}");
            // scalarizations: every one of the 5 is a point or a failed / dropped attempt
            if m.is_scalarization() {
                assert_eq!(s.points.len() + s.failed.len(), 5, "{name} {m}");
            }
            assert!(
                s.points.len() >= 3 && s.points.len() <= 5,
                "{name} {m}: {} points, failed {:?}",
                s.points.len(),
                s.failed.iter().map(|p| &p.note).collect::<Vec<_>>()
            );
            for p in &s.points {
                assert!(p.time_s < solve_time * 8.0, "{name} {m}: {} s", p.time_s);
                assert!(p.iterations <= s.settings.max_iter);
                if m == FrontMethod::Nsga2 {
                    assert_eq!((p.status, p.origin), (None, Origin::Evolutionary));
                } else {
                    assert!(
                        p.solved() && p.origin == Origin::Solved,
                        "{name} {m}: {p:?}"
                    );
                }
            }
            // every failed or dropped attempt says which and why
            for f in &s.failed {
                assert!(f.note.as_deref().is_some_and(|n| !n.is_empty()), "{f:?}");
            }
            let q = s.quality.as_ref().unwrap();
            assert!(q.indicators.hypervolume > 0.0 && q.evaluations > 0);
            if m.is_scalarization() {
                assert!(q.anchors.is_some());
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Start a run, send `signal` once front.json holds `after` points, check the clean stop.
fn interrupt(args: &[&str], file: &Path, out: &Path, after: usize, signal: &str) -> FrontState {
    let mut child = dmoc()
        .arg("pareto")
        .arg(file)
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let json = out.join("front.json");
    let t0 = Instant::now();
    loop {
        if let Ok(s) = dmoc::report::read_front_json(&json) {
            if s.points.len() >= after {
                break;
            }
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before the signal"
        );
        assert!(t0.elapsed() < Duration::from_secs(300), "no points written");
        std::thread::sleep(Duration::from_millis(10));
    }
    let kill = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let expected = if signal == "INT" { 130 } else { 143 };
    assert_eq!(o.status.code(), Some(expected), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("--resume"), "{stderr}");
    let s = front_of(out);
    assert_eq!(s.stop, Some(StopReason::Interrupted));
    assert!(!s.complete);
    s
}

/// The solver's results of two fronts agree exactly (timings aside).
fn same_points(a: &FrontState, b: &FrontState) {
    let key = |s: &FrontState| {
        s.points
            .iter()
            .map(|p| (p.along, p.j1, p.j2, p.controls.clone(), p.status))
            .collect::<Vec<_>>()
    };
    assert_eq!(key(a), key(b));
    assert_eq!(a.failed.len(), b.failed.len());
}

#[test]
fn sigint_stops_the_reference_point_walk_cleanly_and_resume_finishes_it_identically() {
    let dir = tmp("sigint");
    // the paper's 1156 samples: slow enough per point to be interrupted mid-run
    let file = coarse("problems/two_link.toml", 34, None, &dir);
    let args = ["--points", "8", "--no-figures"];
    let stopped = interrupt(&args, &file, &dir.join("run"), 2, "INT");
    assert!(stopped.points.len() < 8, "{}", stopped.points.len());
    let o = dmoc()
        .arg("pareto")
        .arg(&file)
        .args(["--no-figures", "--resume"])
        .arg(dir.join("run"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let resumed = front_of(&dir.join("run"));
    assert!(resumed.complete && resumed.stop.is_none());
    let o = dmoc()
        .arg("pareto")
        .arg(&file)
        .args(args)
        .arg("--out")
        .arg(dir.join("whole"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    same_points(&resumed, &front_of(&dir.join("whole")));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigterm_stops_each_scalarization_cleanly_and_resume_finishes_it_identically() {
    let dir = tmp("sigterm");
    let file = coarse("problems/cart_pole.toml", 11, Some(2), &dir);
    for m in [
        FrontMethod::WeightedSum,
        FrontMethod::EpsilonConstraint,
        FrontMethod::Nbi,
    ] {
        let args = ["--method", m.as_str(), "--points", "6", "--no-figures"];
        let run = dir.join(format!("{m}-run"));
        let stopped = interrupt(&args, &file, &run, 1, "TERM");
        assert!(stopped.progress.is_some(), "{m}");
        let o = dmoc()
            .arg("pareto")
            .arg(&file)
            .args(["--no-figures", "--resume"])
            .arg(&run)
            .output()
            .unwrap();
        assert!(o.status.success(), "{m}: {}", text(&o));
        let resumed = front_of(&run);
        assert!(resumed.complete && resumed.method == m, "{m}");
        let whole = dir.join(format!("{m}-whole"));
        let o = dmoc()
            .arg("pareto")
            .arg(&file)
            .args(args)
            .arg("--out")
            .arg(&whole)
            .output()
            .unwrap();
        assert!(o.status.success(), "{m}: {}", text(&o));
        same_points(&resumed, &front_of(&whole));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn quasi_newton_solves_only_follow_failed_gauss_newton_solves() {
    // The arm with 2 × 2 Gauss samples: every ε-constraint solve converges with Gauss–Newton,
    // some farther from their predecessor than a step and so tried from the other starts too.
    // Those converged solves need no quasi-Newton round (before: every start again with
    // quasi-Newton, 593839 gradient-only sample passes instead of 0, the same front).
    let dir = tmp("quasi-newton");
    let file = coarse("problems/two_link.toml", 34, Some(2), &dir);
    let out = dir.join("eps");
    let o = dmoc()
        .arg("pareto")
        .arg(&file)
        .args(["--method", "epsilon-constraint", "--no-figures", "--quiet"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let s = front_of(&out);
    let gauss_newton_failed = s
        .points
        .iter()
        .chain(&s.failed)
        .filter_map(|p| p.note.as_deref())
        .any(|n| n.contains("Gauss–Newton"));
    assert!(!gauss_newton_failed, "a Gauss–Newton solve failed");
    let q = s.quality.unwrap();
    assert!(s.points.len() >= 10, "{} points", s.points.len());
    assert_eq!(
        q.sample_passes[1], 0,
        "quasi-Newton passes {:?}",
        q.sample_passes
    );
    let _ = std::fs::remove_dir_all(&dir);
}
