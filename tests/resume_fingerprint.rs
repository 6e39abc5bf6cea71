//! `dmoc pareto --resume` checks the fingerprint saved in `front.json` (issue 27, item 2): a
//! changed parameter, sigma, bound or sample rule is refused with the first differing key, the
//! exit status 2 and `front.json` unchanged; an unchanged problem resumes, also with another
//! `--points`, `--max-time` or iteration cap; a `front.json` without a fingerprint is refused.
//!
//! The binary is the one cargo built; `DMOC_BIN=path` runs the same tests against another
//! build (that is how they were checked to fail on the code before the fingerprint).

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{dmoc, output_text as text};

fn tmp(name: &str) -> PathBuf {
    common::tmp_dir("resume-fp", name)
}

/// The pendulum with 3 Gauss nodes (3 samples: a 4-point front in well under a second),
/// edited by `edit`, written to `dir/f.toml`.
fn pendulum(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/pendulum.toml"),
    )
    .unwrap()
    .replace("nodes = 7", "nodes = 3");
    let edited = edit(text.clone());
    assert!(
        edited == text || !edited.is_empty(),
        "the edit must leave a file"
    );
    let path = dir.join("f.toml");
    std::fs::write(&path, edited).unwrap();
    path
}

fn run(file: &Path, args: &[&str]) -> Output {
    dmoc()
        .arg("pareto")
        .arg(file)
        .args(["--no-figures", "--quiet"])
        .args(args)
        .output()
        .unwrap()
}

fn points(out: &Path) -> usize {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("front.json")).unwrap()).unwrap();
    v["points"].as_array().unwrap().len()
}

/// A 4-point front of the pendulum in `dir/O`, then the problem edited by `edit` and resumed
/// with `--points 8`: refused naming `key`, status 2, front.json byte for byte the same.
fn refused_after(name: &str, edit: impl Fn(String) -> String, key: &str) {
    let dir = tmp(name);
    let out = dir.join("O");
    let o = run(
        &pendulum(&dir, |t| t),
        &["--points", "4", "--out", out.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", text(&o));
    let before = std::fs::read(out.join("front.json")).unwrap();
    let file = pendulum(&dir, &edit);
    let o = run(&file, &["--points", "8", "--resume", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{name}: {}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    let saved_in = out.join("front.json").display().to_string();
    assert!(
        err.contains(&format!("{key}: ")) && err.contains(&format!(" in {saved_in}, ")),
        "{name}: expected the key {key} and {saved_in}: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(
        std::fs::read(out.join("front.json")).unwrap(),
        before,
        "{name}: front.json changed"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_changed_parameter_is_refused_naming_it() {
    // the probe: g = 9.81, then g = 3.0 (before: exit 0, points of both problems)
    refused_after(
        "g",
        |t| t.replace("g = 9.81", "g = 3.0"),
        "system.parameters.g",
    );
    let dir = tmp("g-message");
    let out = dir.join("O");
    assert!(run(
        &pendulum(&dir, |t| t),
        &["--points", "2", "--out", out.to_str().unwrap()]
    )
    .status
    .success());
    let file = pendulum(&dir, |t| t.replace("g = 9.81", "g = 3.0"));
    let o = run(&file, &["--resume", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    let expected = format!(
        "system.parameters.g: 9.81 in {}, 3.0 now",
        out.join("front.json").display()
    );
    assert!(err.contains(&expected), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_changed_sigma_is_refused_naming_it() {
    refused_after(
        "sigma",
        |t| t.replace("sigma = 0.01", "sigma = 0.02"),
        "uncertainty.parameters[0].sigma",
    );
}

#[test]
fn changed_bounds_are_refused_naming_them() {
    refused_after(
        "lower",
        |t| t.replace("lower = 0.95", "lower = 0.9"),
        "uncertainty.parameters[0].lower",
    );
    refused_after(
        "upper",
        |t| t.replace("upper = 1.05", "upper = 1.1"),
        "uncertainty.parameters[0].upper",
    );
}

#[test]
fn a_changed_sample_rule_with_the_same_sample_count_is_refused() {
    // 3 grid nodes instead of 3 Gauss nodes: 3 samples either way (the old check passed)
    refused_after(
        "rule",
        |t| t.replace("rule = \"gauss\"", "rule = \"grid\""),
        "uncertainty.rule",
    );
}

#[test]
fn a_changed_expression_and_a_changed_hessian_are_refused() {
    refused_after(
        "potential",
        |t| t.replace("-m*g*L/2*cos(th)", "-m*g*L/2*cos(th) + 0.01*th^2"),
        "system.potential",
    );
    // a setting of the run that changes the points, given on the command line
    let dir = tmp("hessian");
    let out = dir.join("O");
    let file = pendulum(&dir, |t| t);
    assert!(
        run(&file, &["--points", "2", "--out", out.to_str().unwrap()])
            .status
            .success()
    );
    let o = run(
        &file,
        &[
            "--hessian",
            "quasi-newton",
            "--points",
            "3",
            "--resume",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("pareto.hessian: \"gauss-newton\""),
        "{}",
        text(&o)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_unchanged_problem_resumes_with_other_points_time_and_iteration_caps() {
    let dir = tmp("same");
    let out = dir.join("O");
    let file = pendulum(&dir, |t| t);
    let o = run(
        &file,
        &[
            "--points",
            "4",
            "--max-time",
            "300",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("front.json")).unwrap()).unwrap();
    assert!(saved["fingerprint"].is_object(), "no fingerprint saved");
    let o = run(
        &file,
        &[
            "--points",
            "8",
            "--max-time",
            "200",
            "--max-iter",
            "2000",
            "--solve-time",
            "60",
            "--resume",
            out.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(points(&out), 8);
    let resumed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("front.json")).unwrap()).unwrap();
    assert_eq!(resumed["fingerprint"], saved["fingerprint"]);
    // a comment or the description is not part of the problem
    let file = pendulum(&dir, |t| {
        t.replace("description = \"", "description = \"edited: ") + "\n# a comment\n"
    });
    let o = run(&file, &["--points", "9", "--resume", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(points(&out), 9);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_front_without_a_fingerprint_is_refused_and_says_why() {
    let dir = tmp("old");
    let out = dir.join("O");
    let file = pendulum(&dir, |t| t);
    assert!(
        run(&file, &["--points", "2", "--out", out.to_str().unwrap()])
            .status
            .success()
    );
    // as an earlier dmoc wrote it
    let json = out.join("front.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("fingerprint");
    let old = serde_json::to_string_pretty(&v).unwrap();
    std::fs::write(&json, &old).unwrap();
    let o = run(&file, &["--points", "4", "--resume", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no fingerprint") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&json).unwrap(), old);
    // it stays readable (the other commands, the library)
    let s = dmoc::report::read_front_json(&json).unwrap();
    assert!(s.fingerprint.is_none() && s.points.len() == 2);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_fingerprint_of_a_urdf_problem_sees_the_urdf_file() {
    let dir = tmp("urdf");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let urdf = std::fs::read_to_string(root.join("tests/data/urdf/ur5_arm3.urdf")).unwrap();
    std::fs::write(dir.join("robot.urdf"), &urdf).unwrap();
    let toml = std::fs::read_to_string(root.join("problems/ur5_arm3_reach.toml")).unwrap();
    let file_line = toml
        .lines()
        .find(|l| l.trim_start().starts_with("file ="))
        .unwrap();
    let toml = toml.replace(file_line, "file = \"robot.urdf\"");
    std::fs::write(dir.join("p.toml"), toml).unwrap();
    let fingerprint = || {
        let p = dmoc::Problem::from_file(dir.join("p.toml")).unwrap();
        let run = p.front_run(dmoc::moo::FrontMethod::ReferencePoint).unwrap();
        p.fingerprint(&run).unwrap()
    };
    let before = fingerprint();
    assert_eq!(
        dmoc::app::fingerprint::first_difference(&before, &fingerprint()),
        None
    );
    // an inertia that is no parameter of the problem: only the file's digest sees it
    let i = urdf.find("ixx=\"").unwrap() + 5;
    let mut edited = urdf.clone();
    edited.insert(i, '1');
    std::fs::write(dir.join("robot.urdf"), edited).unwrap();
    let d = dmoc::app::fingerprint::first_difference(&before, &fingerprint()).unwrap();
    assert_eq!(d.key, "system.file_fnv1a64", "{d:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
