//! Ipopt on the CUTE files with published optima (`cute/fstar.csv`): the objective matches
//! within relative 2e-5 on every non-disputed row, except the two named cases where Ipopt
//! (default options) converges to another stationary point.

use std::path::{Path, PathBuf};

use dmoc::nl::{self, NlOptions};
use dmoc::solver::{self, SolverKind, SolverSettings};

fn cute() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/nl/cute")
}

fn solve(name: &str, options: &[&str]) -> (dmoc::nlp::Status, f64) {
    let mut p = nl::load(&cute().join(format!("{name}.nl")), &NlOptions::default()).unwrap();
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

#[test]
fn ipopt_matches_published_optima() {
    let text = std::fs::read_to_string(cute().join("fstar.csv")).unwrap();
    let mut rows = 0;
    let mut mismatches = Vec::new();
    for line in text.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let (name, fstar, disputed) = (c[0], c[1].parse::<f64>().unwrap(), c[c.len() - 1] == "yes");
        let (status, obj) = solve(name, &[]);
        let e = rel(obj, fstar);
        println!(
            "{name:<9} {status:<10} f = {obj:<22.14e} f* = {fstar:<18e} rel {e:.1e}{}",
            if disputed { " (disputed)" } else { "" }
        );
        rows += 1;
        if !disputed && !(status.is_success() && e <= 2e-5) {
            mismatches.push(name.to_string());
        }
    }
    assert_eq!(rows, 29);
    assert_eq!(mismatches, OTHER_LOCAL, "unexpected mismatches");
    // hs057 from the same start with a small initial barrier parameter reaches f*.
    let (status, obj) = solve("hs057", &["mu_init=1e-5"]);
    assert!(
        status.is_success() && rel(obj, 0.02845966972) <= 2e-5,
        "hs057 with mu_init=1e-5: {obj}"
    );
}
