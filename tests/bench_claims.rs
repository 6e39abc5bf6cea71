//! The capabilities that `bench/results` and the README state, checked against the files
//! that state them, so that a change that breaks one fails `make test` (a benchmark alone
//! let an SQP regression through: N = 1000 in `sqp_dmoc_n.md`). Only what does not depend on
//! the machine is checked: statuses, objective values, iteration and evaluation counts, never
//! wall time.
//!
//! - `bench/results/robot_arm.md`: the paper's front (the built-in problem, 36 points) takes
//!   at most the stated number of passes over the samples, every point optimal, and the
//!   deterministic solve at most the stated Ipopt iterations.
//! - `bench/results/sqp_cute.md`: every row where a solver (Ipopt, the SQP with the exact
//!   Hessian, the SQP with BFGS) is optimal in well under a second is solved again: optimal,
//!   the same objective (1e-6 relative), iterations at most `1.5 × stated + 5`. The vendored
//!   files (`tests/data/nl/cute`) always, the whole corpus when `$DMOC_NL_CORPUS` or
//!   `../shared/nl` is present.
//! - `bench/results/sqp_dmoc_n.md`: `tests/sqp_dmoc.rs` (N = 500 and 1000).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use dmoc::moo::FrontMethod;
use dmoc::nlp::Status;
use dmoc::Problem;

fn results(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("bench/results")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The number right before `word` in `line` (`"264 evaluations"` → 264).
fn number_before(line: &str, word: &str) -> usize {
    let head = &line[..line
        .find(word)
        .unwrap_or_else(|| panic!("no `{word}` in {line}"))];
    let digits: String = head
        .trim_end()
        .chars()
        .rev()
        .take_while(|c| c.is_ascii_digit())
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    digits
        .parse()
        .unwrap_or_else(|_| panic!("no number before `{word}` in {line}"))
}

#[test]
fn the_papers_front_takes_at_most_the_stated_passes() {
    let text = results("robot_arm.md");
    let line = text
        .lines()
        .find(|l| l.starts_with("reference-point:") && l.contains("evaluations"))
        .expect("robot_arm.md states the front's evaluations");
    let stated_passes = number_before(line, " evaluations");
    let stated_points = number_before(
        text.lines()
            .find(|l| l.contains("Pareto points (1156 samples)"))
            .expect("robot_arm.md states the points"),
        " Pareto points",
    );
    let iterations_line = text
        .lines()
        .find(|l| l.starts_with("iterations"))
        .expect("robot_arm.md states the DMOC iterations");
    let stated_iterations: usize = iterations_line
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .expect("a number of iterations");

    let problem = Problem::builtin().unwrap();
    let det = problem.ocp().unwrap();
    assert_eq!(det.status, Status::Optimal);
    assert!(
        det.iterations <= stated_iterations,
        "the deterministic solve took {} Ipopt iterations, robot_arm.md states {stated_iterations}",
        det.iterations
    );
    let front = problem.front(FrontMethod::ReferencePoint).unwrap();
    assert!(front.complete);
    assert_eq!(front.points.len(), stated_points);
    for p in &front.points {
        assert_eq!(p.status, Some(Status::Optimal), "point {}", p.along);
    }
    let passes: usize = front.sample_passes.iter().sum();
    assert!(
        passes <= stated_passes,
        "the paper's front took {passes} passes over the samples ({:?}), robot_arm.md states \
         {stated_passes}",
        front.sample_passes
    );
}

/// One row of `sqp_cute.md` for one solver: status, objective, iterations, time (s).
#[derive(Debug)]
struct Claim {
    status: String,
    objective: f64,
    iterations: usize,
    time_s: f64,
}

/// The solver columns of `sqp_cute.md` and the `dmoc solve` arguments of each.
const SOLVERS: [(&str, &[&str]); 3] = [
    ("ipopt", &["--solver", "ipopt"]),
    ("sqp", &["--solver", "sqp"]),
    (
        "sqp hessian=bfgs",
        &["--solver", "sqp", "-o", "hessian=bfgs"],
    ),
];

/// `file → [claim per solver]` from the table of `sqp_cute.md`.
fn cute_claims() -> Vec<(String, Vec<Claim>)> {
    let text = results("sqp_cute.md");
    let header = text
        .lines()
        .find(|l| l.starts_with("| file |"))
        .expect("the table");
    let cols: Vec<&str> = header.split('|').map(str::trim).collect();
    let col = |name: &str| {
        cols.iter()
            .position(|c| *c == name)
            .unwrap_or_else(|| panic!("no column `{name}`"))
    };
    let mut out = Vec::new();
    for line in text
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| file"))
    {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() != cols.len() {
            continue;
        }
        let claims = SOLVERS
            .iter()
            .map(|(s, _)| Claim {
                status: cells[col(&format!("{s} status"))].to_string(),
                objective: cells[col(&format!("{s} objective"))]
                    .parse()
                    .unwrap_or(f64::NAN),
                iterations: cells[col(&format!("{s} iter"))].parse().unwrap_or(0),
                time_s: cells[col(&format!("{s} time"))]
                    .trim_end_matches(" s")
                    .parse()
                    .unwrap_or(f64::INFINITY),
            })
            .collect();
        out.push((cells[1].to_string(), claims));
    }
    out
}

fn check_cute_claims(dir: &Path) -> usize {
    let claims = cute_claims();
    assert!(claims.len() > 100, "{} rows in sqp_cute.md", claims.len());
    let mut checked = 0;
    let mut broken = Vec::new();
    for (file, row) in &claims {
        let path = dir.join(format!("{file}.nl"));
        if !path.exists() {
            continue;
        }
        for ((solver, args), claim) in SOLVERS.iter().zip(row) {
            if claim.status != "optimal" || claim.time_s > 0.3 {
                continue;
            }
            let out = Command::new(env!("CARGO_BIN_EXE_dmoc"))
                .arg("solve")
                .arg(&path)
                .arg("--json")
                .args(*args)
                .args(["--max-time", "20"])
                .output()
                .unwrap();
            let v: serde_json::Value = match serde_json::from_slice(&out.stdout) {
                Ok(v) => v,
                Err(_) => {
                    broken.push(format!(
                        "{file} ({solver}): no JSON; {}",
                        String::from_utf8_lossy(&out.stderr)
                    ));
                    continue;
                }
            };
            let status = v["status"].as_str().unwrap_or("?");
            let f = v["objective"].as_f64().unwrap_or(f64::NAN);
            let it = v["iterations"].as_u64().unwrap_or(u64::MAX) as usize;
            let rel = (f - claim.objective).abs() / claim.objective.abs().max(1.0);
            let bound = claim.iterations + claim.iterations / 2 + 5;
            if status != "optimal" || !(rel <= 1e-6) || it > bound {
                broken.push(format!(
                    "{file} ({solver}): {status}, f = {f:.9e}, {it} iterations; sqp_cute.md: \
                     optimal, f = {:.9e}, {} iterations",
                    claim.objective, claim.iterations
                ));
            }
            checked += 1;
        }
    }
    assert!(
        broken.is_empty(),
        "{} of {checked} claims of sqp_cute.md no longer hold:\n{}",
        broken.len(),
        broken.join("\n")
    );
    checked
}

#[test]
fn the_sqp_cute_table_holds_on_the_vendored_files() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/nl/cute");
    let checked = check_cute_claims(&dir);
    println!("{checked} solver rows of sqp_cute.md hold on the vendored files");
    assert!(checked >= 30, "only {checked} rows checked");
}

#[test]
fn the_sqp_cute_table_holds_on_the_corpus() {
    let Some(corpus) = common::corpus("the_sqp_cute_table_holds_on_the_corpus") else {
        return;
    };
    let checked = check_cute_claims(&corpus.join("cute"));
    println!("{checked} solver rows of sqp_cute.md hold on the corpus");
    assert!(checked >= 200, "only {checked} rows checked");
}
