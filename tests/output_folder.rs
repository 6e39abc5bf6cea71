//! The output folder of `dmoc pareto` (issue 27, item 3): its lock file is never followed
//! through a symbolic link (before: `ln -s ../victim O/.dmoc.lock` made a run truncate the
//! victim, or create the link's target), and the stale temporaries of a killed run
//! (`.front.csv.tmpPID`, dmoc's own naming) are removed at the start of the next run — only
//! those.
//!
//! The binary is the one cargo built; `DMOC_BIN=path` runs the same tests against another
//! build (that is how they were checked to fail on the code before).

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{dmoc, output_text as text};

fn tmp(name: &str) -> PathBuf {
    common::tmp_dir("output-folder", name)
}

/// The pendulum with 3 Gauss nodes: a front of a few points in well under a second.
fn pendulum(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/pendulum.toml"),
    )
    .unwrap()
    .replace("nodes = 7", "nodes = 3");
    let path = dir.join("f.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn pareto(file: &Path, args: &[&str]) -> Output {
    dmoc()
        .arg("pareto")
        .arg(file)
        .args(["--no-figures"])
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_lock_file_that_is_a_symbolic_link_is_refused_and_its_target_untouched() {
    let dir = tmp("symlink");
    let file = pendulum(&dir);
    let victim = dir.join("victim");
    std::fs::write(&victim, "precious").unwrap();
    let out = dir.join("O");
    std::fs::create_dir_all(&out).unwrap();
    let lock = out.join(".dmoc.lock");
    std::os::unix::fs::symlink("../victim", &lock).unwrap();
    for args in [
        &["--points", "2", "--quiet", "--out", out.to_str().unwrap()][..],
        &["--points", "2", "--resume", out.to_str().unwrap()][..],
    ] {
        let o = pareto(&file, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("symbolic link") && err.contains(&lock.display().to_string()),
            "{err}"
        );
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
        assert!(!out.join("front.json").exists());
    }
    // a dangling link: its target is not created
    std::fs::remove_file(&lock).unwrap();
    std::os::unix::fs::symlink("../created-outside", &lock).unwrap();
    let o = pareto(&file, &["--points", "2", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(!dir.join("created-outside").exists());
    // a folder in its place is refused too; removed, the run goes through
    std::fs::remove_file(&lock).unwrap();
    std::fs::create_dir(&lock).unwrap();
    let o = pareto(&file, &["--points", "2", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("not a regular file"),
        "{}",
        text(&o)
    );
    std::fs::remove_dir(&lock).unwrap();
    let o = pareto(&file, &["--points", "2", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(std::fs::symlink_metadata(&lock).unwrap().is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stale_temporaries_of_a_killed_run_are_removed_at_the_start_of_the_next_one() {
    let dir = tmp("stale");
    let file = pendulum(&dir);
    let out = dir.join("O");
    let o = pareto(
        &file,
        &["--points", "2", "--quiet", "--out", out.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", text(&o));
    // what a SIGKILL between a write and its rename leaves, and what is not dmoc's
    let victim = dir.join("victim");
    std::fs::write(&victim, "precious").unwrap();
    let stale = [
        ".front.csv.tmp4242",
        ".front.json.tmp1",
        ".fig3_front.svg.tmp77",
    ];
    let foreign = [
        "notes.tmp1",
        ".front.csv.tmpX",
        ".mine.tmp3",
        "front.csv.tmp5",
        ".front.json.tmp",
    ];
    for f in stale.iter().chain(&foreign) {
        std::fs::write(out.join(f), "x").unwrap();
    }
    std::os::unix::fs::symlink("../victim", out.join(".fig1_probability.svg.tmp9")).unwrap();
    let o = pareto(&file, &["--points", "3", "--resume", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    for f in stale.iter().chain(&[".fig1_probability.svg.tmp9"]) {
        assert!(
            std::fs::symlink_metadata(out.join(f)).is_err(),
            "{f} is still there"
        );
    }
    for f in foreign {
        assert!(out.join(f).exists(), "{f} was removed");
    }
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("stale temporary"), "{}", text(&o));
    // a temporary in a subfolder is not the run's
    std::fs::create_dir(out.join("sub")).unwrap();
    std::fs::write(out.join("sub/.front.csv.tmp1"), "x").unwrap();
    let o = pareto(
        &file,
        &[
            "--points",
            "2",
            "--quiet",
            "--force",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(out.join("sub/.front.csv.tmp1").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
