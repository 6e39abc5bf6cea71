//! Regression: the dense SQP with the exact Hessian solves the DMOC robot arm (the reduced
//! Hessian is indefinite after the first step; the convexification must not blow up).

mod common;
use common::ocp_of;
use dmoc::nlp::Status;
use dmoc::problem_file::ProblemFile;
use dmoc::solver::{SolverKind, SolverSettings};

/// J1 of Ipopt on the built-in problem (9 iterations).
const J1_IPOPT: f64 = 50.7533145582;

#[test]
fn exact_hessian_sqp_reaches_the_ipopt_optimum() {
    let pf = ProblemFile::builtin().unwrap();
    let r = ocp_of(&pf, SolverKind::Sqp, &SolverSettings::default(), None).unwrap();
    assert!(
        matches!(r.status, Status::Optimal | Status::Acceptable),
        "status {:?}",
        r.status
    );
    assert!(r.max_violation < 1e-8, "violation {}", r.max_violation);
    let rel = (r.j1 - J1_IPOPT).abs() / J1_IPOPT;
    assert!(
        rel < 1e-6,
        "J1 = {} (Ipopt {J1_IPOPT}), rel {rel:.2e}",
        r.j1
    );
    // and the same as a fresh Ipopt run
    let ip = ocp_of(&pf, SolverKind::Ipopt, &SolverSettings::default(), None).unwrap();
    assert!((r.j1 - ip.j1).abs() < 1e-6 * ip.j1, "{} vs {}", r.j1, ip.j1);
}
