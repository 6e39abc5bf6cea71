//! Ipopt against published optima: the CUTE files listed in `cute/fstar.csv` (vendored copy
//! always, the full corpus's when present) match within relative 2e-5 on every non-disputed
//! row, except the two named cases where Ipopt (default options) converges to another
//! stationary point; the vendored sample files match `tests/data/nl/optima.csv`.

mod common;

use std::path::Path;

use common::{corpus, vendored};
use dmoc::nl::{self, NlOptions};
use dmoc::nlp::Status;
use dmoc::solver::{self, SolverKind, SolverSettings};

fn solve(file: &Path, options: &[&str]) -> (Status, f64) {
    let mut p = nl::load(file, &NlOptions::default()).unwrap();
    let mut settings = SolverSettings::default();
    for o in options {
        settings.set(SolverKind::Ipopt, o).unwrap();
    }
    let s = solver::solve(SolverKind::Ipopt, &settings, &mut p, None, None).unwrap();
    (s.status, p.file_objective(s.objective))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

/// Non-disputed rows where Ipopt with default options stops at another stationary point:
/// - hs057: the barrier path (mu_init = 0.1) leaves the active constraint and follows the
///   valley x₂ → ∞ (f → 0.0306476); with `mu_init=1e-5` Ipopt finds f* (checked below).
/// - hs070: Ipopt's point has f = 0.00940197; this file's model evaluates to 0.0095876 at
///   the published x* (an independent evaluator agrees), so f* = 0.007498464 belongs to a
///   different formulation or is not reached from this start.
const OTHER_LOCAL: &[&str] = &["hs057", "hs070"];

fn cute_matches_published_optima(cute: &Path) {
    let text = std::fs::read_to_string(cute.join("fstar.csv")).unwrap();
    let mut rows = 0;
    let mut mismatches = Vec::new();
    for line in text.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let (name, fstar, disputed) = (c[0], c[1].parse::<f64>().unwrap(), c[c.len() - 1] == "yes");
        let (status, obj) = solve(&cute.join(format!("{name}.nl")), &[]);
        let e = rel(obj, fstar);
        println!(
            "{name:<9} {status:<10} f = {obj:<22.14e} f* = {fstar:<18e} rel {e:.1e}{}",
            if disputed { " (disputed)" } else { "" }
        );
        rows += 1;
        // NaN-safe: a NaN error counts as a mismatch.
        let matches = status.is_success() && e <= 2e-5;
        if !disputed && !matches {
            mismatches.push(name.to_string());
        }
    }
    assert_eq!(rows, 29);
    assert_eq!(mismatches, OTHER_LOCAL, "unexpected mismatches");
    // hs057 from the same start with a small initial barrier parameter reaches f*.
    let (status, obj) = solve(&cute.join("hs057.nl"), &["mu_init=1e-5"]);
    assert!(
        status.is_success() && rel(obj, 0.02845966972) <= 2e-5,
        "hs057 with mu_init=1e-5: {obj}"
    );
}

#[test]
fn ipopt_matches_published_optima_on_the_vendored_cute_files() {
    cute_matches_published_optima(&vendored().join("cute"));
}

#[test]
fn ipopt_matches_published_optima_on_the_corpus() {
    if let Some(dir) = corpus("ipopt_matches_published_optima_on_the_corpus") {
        cute_matches_published_optima(&dir.join("cute"));
    }
}

/// Split one CSV line with double-quoted fields (no escaped quotes inside).
fn csv_fields(line: &str) -> Vec<String> {
    let (mut fields, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    for ch in line.chars() {
        match ch {
            '"' => quoted = !quoted,
            ',' if !quoted => fields.push(std::mem::take(&mut cur)),
            _ => cur.push(ch),
        }
    }
    fields.push(cur);
    fields
}

#[test]
fn ipopt_matches_published_optima_of_the_vendored_samples() {
    let root = vendored();
    let text = std::fs::read_to_string(root.join("optima.csv")).unwrap();
    let (mut checked, mut degenerate) = (Vec::new(), Vec::new());
    for line in text.lines().skip(1) {
        let c = csv_fields(line);
        assert_eq!(c.len(), 4, "{line}");
        let (file, fstar, note) = (&c[0], c[1].parse::<f64>().unwrap(), &c[3]);
        let (status, obj) = solve(&root.join(file), &[]);
        let e = rel(obj, fstar);
        println!("{file:<36} {status:<10} f = {obj:<22.14e} f* = {fstar:<20e} rel {e:.1e} {note}");
        if note.contains("degenerate") {
            // No constraint qualification at x*: a local method ends near it, within its
            // tolerances, but not at it.
            assert!(e <= 1e-2, "{file}: f = {obj}, f* = {fstar} (rel {e:.1e})");
            degenerate.push(file.clone());
        } else {
            assert!(status.is_success(), "{file}: {status}");
            assert!(e <= 1e-6, "{file}: f = {obj}, f* = {fstar} (rel {e:.1e})");
            checked.push(file.clone());
        }
    }
    assert_eq!(checked.len(), 12, "{checked:?}");
    assert_eq!(degenerate, ["samples/amplnlreader/hs13.nl"]);
}
