//! Where the `.nl` test material is: the small vendored set in `tests/data/nl/` (always
//! present) and the full corpus (optional: `$DMOC_NL_CORPUS`, else `../shared/nl`).
// Each test binary uses a different subset of these helpers.
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `dmoc` binary of this build (`DMOC_BIN` names another one, to run a test against it).
pub fn dmoc() -> Command {
    Command::new(std::env::var_os("DMOC_BIN").unwrap_or_else(|| env!("CARGO_BIN_EXE_dmoc").into()))
}

/// A new, empty folder `dmoc-{test}-{name}-{pid}` in the temporary folder.
pub fn tmp_dir(test: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dmoc-{test}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A finished command's status, stdout and stderr, for assertion messages.
pub fn output_text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Environment variable naming the full corpus folder. When set, the folder must exist.
pub const CORPUS_VAR: &str = "DMOC_NL_CORPUS";

/// The vendored `.nl` files (`tests/data/nl/`, see its README).
pub fn vendored() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/nl")
}

/// One vendored file, relative to [`vendored`].
pub fn vendored_file(rel: &str) -> PathBuf {
    let p = vendored().join(rel);
    assert!(
        p.is_file(),
        "{} is missing from the repository",
        p.display()
    );
    p
}

/// The full corpus, if present: `$DMOC_NL_CORPUS` (which must then be a folder), else
/// `../shared/nl` beside the project. When absent, says so on the terminal (outside the
/// test harness's output capture, so it shows in every run) and returns `None`.
pub fn corpus(test: &str) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(CORPUS_VAR) {
        let p = PathBuf::from(p);
        assert!(
            p.is_dir(),
            "{CORPUS_VAR}={} is not a folder (unset it to skip the full-corpus tests)",
            p.display()
        );
        return Some(p);
    }
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/nl");
    if p.is_dir() {
        return Some(p);
    }
    // Written to the process's stderr directly: `eprintln!` would be captured and hidden.
    let _ = writeln!(
        std::io::stderr(),
        "note: {test}: full .nl corpus not found ({CORPUS_VAR} unset, no {}): skipped",
        p.display()
    );
    None
}

/// Every `.nl` file under `dir`, sorted, recursively.
pub fn nl_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    collect(dir, &mut out);
    out
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            collect(&p, out);
        } else if p.extension().is_some_and(|e| e == "nl") {
            out.push(p);
        }
    }
}

/// The problem of a problem file (built, its samples drawn).
pub fn problem_of(pf: &dmoc::problem_file::ProblemFile) -> dmoc::Problem {
    dmoc::Problem::from_problem_file(pf.clone()).expect("the problem file builds")
}

/// The deterministic DMOC solve of a problem file with `kind` and `settings`.
pub fn ocp_of(
    pf: &dmoc::problem_file::ProblemFile,
    kind: dmoc::solver::SolverKind,
    settings: &dmoc::solver::SolverSettings,
    warm: Option<&dmoc::nlp::WarmStart>,
) -> Result<dmoc::app::OcpResult, dmoc::Error> {
    dmoc::Problem::from_problem_file(pf.clone())?.ocp_with(kind, settings, warm)
}

/// The samples of a problem file.
pub fn samples_of(
    pf: &dmoc::problem_file::ProblemFile,
) -> Result<dmoc::uncertainty::Samples, dmoc::Error> {
    Ok(dmoc::Problem::from_problem_file(pf.clone())?
        .samples()
        .clone())
}

/// The front of a problem file by `method` with `kind` and `settings` (the file's
/// `[pareto]` and `[methods]`), without stop requests or progress.
pub fn front_of(
    pf: &dmoc::problem_file::ProblemFile,
    method: dmoc::moo::FrontMethod,
    kind: dmoc::solver::SolverKind,
    settings: &dmoc::solver::SolverSettings,
) -> Result<dmoc::moo::FrontState, dmoc::Error> {
    let problem = dmoc::Problem::from_problem_file(pf.clone())?;
    let run = dmoc::app::FrontRun {
        solver: kind,
        settings: settings.clone(),
        ..problem.front_run(method)?
    };
    problem.front_with(
        &run,
        None,
        dmoc::moo::RunControl::new(),
        &mut dmoc::moo::control::Silent,
    )
}
