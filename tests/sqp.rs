//! The built-in SQP solver on the Hock–Schittkowski set, against Ipopt, and its error paths.

use dmoc::hs;
use dmoc::ipopt::IpoptSolver;
use dmoc::nlp::{EvalError, EvalResult, IterCallback, Nlp, Pattern, Status, WarmStart};
use dmoc::sqp::{SqpHessian, SqpOptions, SqpSolver};
use dmoc::Error;

fn sqp(hessian: SqpHessian) -> SqpSolver {
    SqpSolver::new(SqpOptions {
        hessian,
        ..Default::default()
    })
}

/// SQP reaches the published optimum (relative 1e-5) on the built-in set, with the exact
/// Hessian and with damped BFGS. Every problem passes, so the test pins that and names any
/// miss.
#[test]
fn hs_set_reaches_published_optima() {
    for mode in [SqpHessian::Exact, SqpHessian::Bfgs] {
        let mut misses = Vec::new();
        let problems = hs::all();
        for p in &problems {
            let mut nlp = p.build();
            let s = sqp(mode).solve(&mut nlp).unwrap();
            let err = hs::relative_error(s.objective, p.fstar.unwrap());
            if s.status != Status::Optimal || !(err <= 1e-5) {
                misses.push(format!("{} ({}, rel.err {err:.1e})", p.name, s.status));
            }
            // the returned multipliers satisfy the KKT conditions the status claims
            assert!(s.constraint_violation <= 1e-8, "{}: {s:?}", p.name);
        }
        let rate = 1.0 - misses.len() as f64 / problems.len() as f64;
        assert!(
            rate >= 0.9,
            "{mode:?}: success rate {rate:.2}, misses {misses:?}"
        );
        assert!(misses.is_empty(), "{mode:?}: misses {misses:?}");
    }
}

/// Wherever both solvers report optimal, objectives agree; so do the multipliers of HS071
/// (same sign convention as Ipopt).
#[test]
fn sqp_agrees_with_ipopt() {
    let mut both = 0;
    for p in hs::all() {
        let a = IpoptSolver::default().solve(&mut p.build()).unwrap();
        let b = sqp(SqpHessian::Exact).solve(&mut p.build()).unwrap();
        if a.status == Status::Optimal && b.status == Status::Optimal {
            both += 1;
            let rel = (a.objective - b.objective).abs() / a.objective.abs().max(1.0);
            assert!(
                rel < 1e-6,
                "{}: ipopt {} vs sqp {}",
                p.name,
                a.objective,
                b.objective
            );
        }
        if p.name == "hs071" {
            for (la, lb) in a
                .constraint_multipliers
                .iter()
                .zip(&b.constraint_multipliers)
            {
                assert!((la - lb).abs() < 1e-5, "hs071 λ: {la} vs {lb}");
            }
            for (za, zb) in a
                .lower_bound_multipliers
                .iter()
                .zip(&b.lower_bound_multipliers)
            {
                assert!((za - zb).abs() < 1e-5, "hs071 z_L: {za} vs {zb}");
            }
        }
    }
    assert!(both >= 22, "only {both} problems optimal with both solvers");
}

#[test]
fn infeasible_problem_is_reported() {
    for mode in [SqpHessian::Exact, SqpHessian::Bfgs] {
        let s = sqp(mode).solve(&mut hs::infeasible()).unwrap();
        assert_eq!(s.status, Status::Infeasible, "{mode:?}: {s:?}");
        // the point of locally minimal l1 infeasibility of x₁²+x₂² ≤ 1, x₁+x₂ ≥ 3 is
        // (1/√2, 1/√2) with violation 3 − √2 of the second constraint
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!(
            (s.x[0] - h).abs() < 1e-4 && (s.x[1] - h).abs() < 1e-4,
            "{:?}",
            s.x
        );
    }
}

#[test]
fn warm_start_from_solution_converges_at_once() {
    let p = hs::all().into_iter().find(|p| p.name == "hs071").unwrap();
    let s = sqp(SqpHessian::Exact).solve(&mut p.build()).unwrap();
    let w = s.warm_start();
    let s2 = sqp(SqpHessian::Exact)
        .solve_with(&mut p.build(), Some(&w), None)
        .unwrap();
    assert_eq!(s2.status, Status::Optimal);
    assert!(s2.iterations <= 1, "{} iterations", s2.iterations);
    let bad = WarmStart::primal(vec![1.0; 3]);
    assert!(matches!(
        sqp(SqpHessian::Exact).solve_with(&mut p.build(), Some(&bad), None),
        Err(Error::Dimension { .. })
    ));
}

/// `(x₀ − 3)² + (x₁ − 1)²`, no Hessian (so BFGS), with injectable misbehaviour.
#[derive(Clone, Copy, PartialEq)]
enum Mode {
    Fine,
    PanicInObjective,
    NanGradient,
    /// EvalError for x₀ > 5 (the first BFGS step lands at x₀ = 6)
    EvalErrorRegion,
    /// EvalError everywhere
    EvalErrorAlways,
}

struct Quad(Mode);

impl Nlp for Quad {
    fn num_variables(&self) -> usize {
        2
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.fill(0.0);
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        match self.0 {
            Mode::PanicInObjective => panic!("objective exploded"),
            Mode::EvalErrorRegion if x[0] > 5.0 => Err(EvalError::new("x₀ > 5")),
            Mode::EvalErrorAlways => Err(EvalError::new("never")),
            _ => Ok((x[0] - 3.0).powi(2) + (x[1] - 1.0).powi(2)),
        }
    }
    fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        g[0] = 2.0 * (x[0] - 3.0);
        g[1] = 2.0 * (x[1] - 1.0);
        if self.0 == Mode::NanGradient {
            g[1] = f64::NAN;
        }
        Ok(())
    }
}

#[test]
fn callback_failures_are_errors_not_crashes() {
    let e = SqpSolver::default()
        .solve(&mut Quad(Mode::PanicInObjective))
        .unwrap_err();
    assert!(
        matches!(&e, Error::CallbackPanic { callback: "objective", message } if message.contains("exploded")),
        "{e}"
    );
    let e = SqpSolver::default()
        .solve(&mut Quad(Mode::NanGradient))
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::NonFinite {
                callback: "gradient",
                index: 1,
                ..
            }
        ),
        "{e}"
    );
    // a panicking intermediate callback
    let cb: IterCallback = Box::new(|_| panic!("callback exploded"));
    let e = SqpSolver::default()
        .solve_with(&mut Quad(Mode::Fine), None, Some(cb))
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::CallbackPanic {
                callback: "intermediate",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn evaluation_errors_back_off_or_end_the_solve() {
    let s = SqpSolver::default()
        .solve(&mut Quad(Mode::EvalErrorRegion))
        .unwrap();
    assert_eq!(s.status, Status::Optimal, "{s:?}");
    assert!((s.x[0] - 3.0).abs() < 1e-6);
    let s = SqpSolver::default()
        .solve(&mut Quad(Mode::EvalErrorAlways))
        .unwrap();
    assert_eq!(s.status, Status::EvaluationError);
    assert!(s.message.contains("never"), "{}", s.message);
}

#[test]
fn user_stop_and_limits() {
    let mut calls = 0;
    let cb: IterCallback = Box::new(|info| {
        calls += 1;
        info.iteration < 2
    });
    let s = SqpSolver::default()
        .solve_with(&mut hs::all()[0].build(), None, Some(cb))
        .unwrap();
    assert_eq!(s.status, Status::UserStop);
    assert_eq!(s.iterations, 2);
    let s = SqpSolver::new(SqpOptions {
        max_iter: 3,
        ..Default::default()
    })
    .solve(&mut hs::all()[0].build())
    .unwrap();
    assert_eq!(s.status, Status::MaxIterations);
    assert_eq!(s.iterations, 3);
}

/// A problem too large for dense SQP is refused at once on the dense path (no allocation of
/// n² memory); the automatic choice takes the sparse path with limited-memory BFGS instead.
struct Big;
impl Nlp for Big {
    fn num_variables(&self) -> usize {
        1_000_000
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.fill(0.0);
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        Ok(x.iter().map(|v| v * v).sum())
    }
    fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        for (gi, xi) in g.iter_mut().zip(x) {
            *gi = 2.0 * xi;
        }
        Ok(())
    }
}

#[test]
fn too_large_is_a_clear_refusal() {
    let dense = SqpOptions {
        linear_algebra: dmoc::sqp::SqpLinearAlgebra::Dense,
        ..SqpOptions::default()
    };
    let e = SqpSolver::new(dense).solve(&mut Big).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, Error::InvalidProblem(_)) && msg.contains("too large"),
        "{msg}"
    );
    let s = SqpSolver::default().solve(&mut Big).unwrap();
    assert_eq!(s.status, Status::Optimal, "{}", s.message);
    assert!(s.message.contains("limited-memory BFGS"), "{}", s.message);
    assert!(s.x.iter().all(|v| v.abs() < 1e-8));
}

/// Invalid patterns are rejected before any evaluation.
struct BadPattern;
impl Nlp for BadPattern {
    fn num_variables(&self) -> usize {
        2
    }
    fn num_constraints(&self) -> usize {
        1
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        l[0] = 0.0;
        u[0] = 0.0;
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.fill(0.0);
    }
    fn objective(&mut self, _: &[f64]) -> EvalResult<f64> {
        unreachable!()
    }
    fn gradient(&mut self, _: &[f64], _: &mut [f64]) -> EvalResult {
        unreachable!()
    }
    fn jacobian_structure(&self) -> Pattern {
        let mut p = Pattern::empty(1, 2);
        p.push(0, 2);
        p
    }
}

#[test]
fn invalid_problems_are_rejected() {
    assert!(matches!(
        SqpSolver::default().solve(&mut BadPattern),
        Err(Error::SparsityIndex { .. })
    ));
    let mut o = SqpOptions::default();
    assert!(o.set("tol=-1").is_err());
    assert!(o.set("no_such_option=1").is_err());
    o.set("hessian=bfgs").unwrap();
    assert_eq!(o.hessian, SqpHessian::Bfgs);
}

/// CUTE BT1: the first multipliers are ~50× the optimal one; with a monotone penalty the
/// merit function rejected every step near the circle (stalled at f ≈ −0.84). Powell's
/// non-monotone penalty rule lets it reach f* = −1 (slowly: the l1 merit still limits the
/// tangential steps, see docs/sqp.md).
#[test]
fn bt1_inflated_penalty_recovers() {
    let mut p = dmoc::nlp::DenseProblem::builder("bt1", 2)
        .start(&[0.08, 0.06])
        .objective(|x| x[0] * x[0] * 100.0 + x[1] * x[1] * 100.0 - x[0] - 100.0)
        .constraint(0.0, 0.0, |x| x[0] * x[0] + x[1] * x[1] - 1.0)
        .build()
        .unwrap();
    let s = SqpSolver::default().solve(&mut p).unwrap();
    assert_eq!(s.status, Status::Optimal, "{s:?}");
    assert!((s.objective + 1.0).abs() < 1e-8);
    // λ* = −99.5 in Ipopt's convention (∇f + λ∇c = 0 at x* = (1, 0))
    assert!((s.constraint_multipliers[0] + 99.5).abs() < 1e-6);
    // from x = 0 the constraint gradient vanishes (a first-order stationary point of the
    // violation): not a proof of infeasibility, the elastic step moves away
    let s = SqpSolver::default()
        .solve_with(&mut p, Some(&WarmStart::primal(vec![0.0, 0.0])), None)
        .unwrap();
    assert_eq!(s.status, Status::Optimal, "{s:?}");
    assert!((s.objective + 1.0).abs() < 1e-8);
}

/// A dense convex quadratic `Σ(xⱼ − 1)² + (Σxⱼ)²/n`: with damped BFGS forced onto the dense
/// path its first QP alone (`J₀ = L⁻ᵀ`, `n³/6` multiply-adds) takes seconds.
struct DenseQuadratic(usize);
impl Nlp for DenseQuadratic {
    fn num_variables(&self) -> usize {
        self.0
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.fill(0.0);
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        let s: f64 = x.iter().sum();
        Ok(x.iter().map(|v| (v - 1.0) * (v - 1.0)).sum::<f64>() + s * s / self.0 as f64)
    }
    fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        let s: f64 = x.iter().sum();
        for (gi, xi) in g.iter_mut().zip(x) {
            *gi = 2.0 * (xi - 1.0) + 2.0 * s / self.0 as f64;
        }
        Ok(())
    }
}

/// `max_time_s` reaches inside the dense path's factorizations and QP: a solve whose first
/// iteration takes seconds ends with the time limit right after the deadline.
#[test]
fn dense_path_stops_at_the_time_limit() {
    let o = SqpOptions {
        hessian: SqpHessian::Bfgs,
        linear_algebra: dmoc::sqp::SqpLinearAlgebra::Dense,
        max_time_s: Some(0.1),
        ..Default::default()
    };
    let s = SqpSolver::new(o).solve(&mut DenseQuadratic(2500)).unwrap();
    assert_eq!(s.status, Status::MaxIterations, "{}", s.message);
    assert!(s.message.contains("time limit"), "{}", s.message);
    assert_eq!(s.iterations, 0);
    // generous for a loaded machine; without the checks inside the factorization and the QP
    // the first iteration ran on to its end (2.3 s measured on the 2-core test machine)
    assert!(s.time_s < 1.0, "{} s: {}", s.time_s, s.message);
}

/// `Auto` takes the sparse path with limited-memory BFGS above `max_dense_variables`, also
/// when the dense BFGS matrix would fit the memory budget; small problems stay dense.
#[test]
fn auto_takes_limited_memory_bfgs_above_the_dense_size() {
    let bfgs = || {
        SqpSolver::new(SqpOptions {
            hessian: SqpHessian::Bfgs,
            ..Default::default()
        })
    };
    let s = bfgs().solve(&mut DenseQuadratic(400)).unwrap();
    assert_eq!(s.status, Status::Optimal, "{}", s.message);
    assert!(s.message.contains("sparse path"), "{}", s.message);
    assert!(s.message.contains("limited-memory BFGS"), "{}", s.message);
    // the minimizer: all xⱼ equal, 2(x − 1) + 2x = 0, so xⱼ = 1/2
    assert!(
        s.x.iter().all(|v| (v - 0.5).abs() < 1e-6),
        "{:?}",
        &s.x[..3]
    );
    let s = bfgs().solve(&mut DenseQuadratic(100)).unwrap();
    assert_eq!(s.status, Status::Optimal, "{}", s.message);
    assert!(s.message.contains("dense path"), "{}", s.message);
    assert!(
        s.x.iter().all(|v| (v - 0.5).abs() < 1e-6),
        "{:?}",
        &s.x[..3]
    );
}
