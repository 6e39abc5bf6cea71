//! The sparse SQP path on whole problems: the DMOC arm with more intervals against Ipopt,
//! path selection and the memory budget (its QP and factorization parts are tested inside
//! the crate, `src/sqp/tests.rs`).

mod common;
use common::ocp_of;
use dmoc::hs;
use dmoc::nlp::Status;
use dmoc::problem_file::ProblemFile;
use dmoc::solver::{SolverKind, SolverSettings};
use dmoc::sqp::{SqpLinearAlgebra, SqpOptions, SqpSolver};
use dmoc::Error;

/// The arm with 200 intervals (802 variables): the automatic choice is the sparse path, and
/// it reaches Ipopt's J1.
#[test]
fn dmoc_arm_200_intervals_sparse_matches_ipopt() {
    let mut pf = ProblemFile::builtin().unwrap();
    pf.ocp.intervals = 200;
    let settings = SolverSettings::default();
    let ip = ocp_of(&pf, SolverKind::Ipopt, &settings, None).unwrap();
    let sq = ocp_of(&pf, SolverKind::Sqp, &settings, None).unwrap();
    assert_eq!(sq.status, Status::Optimal, "{sq:?}");
    assert!(sq.max_violation < 1e-8);
    let rel = (sq.j1 - ip.j1).abs() / ip.j1;
    assert!(rel < 1e-6, "J1 {} vs Ipopt {}", sq.j1, ip.j1);
}

/// Both paths solve the built-in set; the message names the path taken.
#[test]
fn forced_sparse_path_solves_the_builtin_set() {
    let o = SqpOptions {
        linear_algebra: SqpLinearAlgebra::Sparse,
        ..Default::default()
    };
    let mut misses = Vec::new();
    let problems = hs::all();
    for p in &problems {
        let s = SqpSolver::new(o.clone()).solve(&mut p.build()).unwrap();
        assert!(s.message.contains("[sparse path"), "{}", s.message);
        let err = hs::relative_error(s.objective, p.fstar.unwrap());
        if !(s.status.is_success() && err <= 1e-5) {
            misses.push(format!("{} ({}, {err:.1e})", p.name, s.status));
        }
    }
    assert!(
        misses.len() * 10 <= problems.len(),
        "sparse path misses {misses:?}"
    );
    let s = SqpSolver::default()
        .solve(&mut problems[0].build())
        .unwrap();
    assert!(s.message.contains("[dense path"), "{}", s.message);
}

/// The memory budget refuses with the estimate and the budget in the message.
#[test]
fn memory_budget_refusal_names_estimate_and_budget() {
    let mut pf = ProblemFile::builtin().unwrap();
    pf.ocp.intervals = 300;
    let mut settings = SolverSettings::default();
    settings
        .set(SolverKind::Sqp, "memory_budget_mb=0.01")
        .unwrap();
    let e = ocp_of(&pf, SolverKind::Sqp, &settings, None).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("too large") && msg.contains("MiB") && msg.contains("memory_budget_mb = 0.01"),
        "{msg}"
    );
    // the dense path refuses for its own estimate, the sparse one for the factor size
    let o = SqpOptions {
        linear_algebra: SqpLinearAlgebra::Dense,
        memory_budget_mb: 1e-6,
        ..Default::default()
    };
    let e = SqpSolver::new(o)
        .solve(&mut hs::all()[0].build())
        .unwrap_err();
    assert!(
        matches!(e, Error::InvalidProblem(ref m) if m.contains("dense path")),
        "{e}"
    );
}
