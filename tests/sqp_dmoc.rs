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

/// The sparse path with the exact Hessian on the arm with many intervals
/// (`bench/results/sqp_dmoc_n.md`: optimal in 16 and 17 iterations, J1 equal to Ipopt's).
/// At N = 1000 the DEL rows have max |aᵢⱼ| ≈ 2.7e3; when the QP scaled them down to unit
/// size (commit 4993bcc) the static regularization grew 4e6-fold in their units and the solve
/// ended at max_iterations (1000 iterations, violation 1.5).
#[test]
fn sparse_exact_sqp_solves_the_arm_with_500_and_1000_intervals() {
    // Ipopt's J1 for these N (the same table; a fresh Ipopt run gives them to 1e-10)
    for (intervals, j1_ipopt) in [(500, 49.8258307313), (1000, 49.8247996085)] {
        let mut pf = ProblemFile::builtin().unwrap();
        pf.ocp.intervals = intervals;
        let r = ocp_of(&pf, SolverKind::Sqp, &SolverSettings::default(), None).unwrap();
        let what = format!(
            "N = {intervals}: {:?} after {} iterations, J1 = {}, violation {:.1e}, {}",
            r.status, r.iterations, r.j1, r.max_violation, r.solution.message
        );
        assert_eq!(r.status, Status::Optimal, "{what}");
        assert!(r.solution.message.contains("[sparse path"), "{what}");
        let rel = (r.j1 - j1_ipopt).abs() / j1_ipopt;
        assert!(rel < 1e-6, "{what}: rel. diff to Ipopt {rel:.1e}");
        assert!(r.iterations <= 30, "{what}");
    }
}
