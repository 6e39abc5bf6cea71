//! The [`Solver`] contract, for Ipopt and the SQP alike: both solvers agree through
//! `Box<dyn Solver>` and `solver::solve`, settings are
//! checked before a solve, and a nested Ipopt solve from inside an Ipopt callback is a typed
//! error, not a deadlock.

use std::sync::mpsc;
use std::time::Duration;

use dmoc::hs;
use dmoc::ipopt::{IpoptOptions, IpoptSolver};
use dmoc::nlp::{DenseProblem, EvalResult, Nlp, Pattern, Status};
use dmoc::solver::{self, Solver, SolverKind, SolverSettings};
use dmoc::sqp::SqpOptions;
use dmoc::Error;

/// HS071 (the built-in one) counting its evaluations.
struct Cached {
    inner: DenseProblem,
    evaluations: usize,
}

impl Default for Cached {
    fn default() -> Self {
        Cached {
            inner: hs::by_name("hs071").unwrap(),
            evaluations: 0,
        }
    }
}

impl Nlp for Cached {
    fn num_variables(&self) -> usize {
        self.inner.num_variables()
    }
    fn num_constraints(&self) -> usize {
        self.inner.num_constraints()
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        self.inner.variable_bounds(lower, upper)
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        self.inner.constraint_bounds(lower, upper)
    }
    fn initial_point(&self, x: &mut [f64]) {
        self.inner.initial_point(x)
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        self.evaluations += 1;
        self.inner.objective(x)
    }
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]) -> EvalResult {
        self.evaluations += 1;
        self.inner.gradient(x, grad)
    }
    fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        self.evaluations += 1;
        self.inner.constraints(x, g)
    }
    fn jacobian_structure(&self) -> Pattern {
        self.inner.jacobian_structure()
    }
    fn jacobian_values(&mut self, x: &[f64], values: &mut [f64]) -> EvalResult {
        self.evaluations += 1;
        self.inner.jacobian_values(x, values)
    }
    fn hessian_structure(&self) -> Option<Pattern> {
        self.inner.hessian_structure()
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        obj_factor: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> EvalResult {
        self.evaluations += 1;
        self.inner.hessian_values(x, obj_factor, lambda, values)
    }
}

const HS071: f64 = 17.014017145;

fn solvers() -> Vec<Box<dyn Solver>> {
    let settings = SolverSettings::default();
    SolverKind::ALL
        .iter()
        .map(|&k| settings.solver(k))
        .collect()
}

#[test]
fn both_solvers_solve_hs071_through_the_trait_object_and_solver_solve() {
    for s in solvers() {
        let mut p = Cached::default();
        let sol = s.solve(&mut p).unwrap();
        assert_eq!(sol.status, Status::Optimal, "{}", s.kind());
        assert!((sol.objective - HS071).abs() < 1e-6, "{}", s.kind());
        assert!(p.evaluations > 0);
    }
    for &kind in SolverKind::ALL {
        let mut p = Cached::default();
        let sol = solver::solve(kind, &SolverSettings::default(), &mut p, None, None).unwrap();
        assert_eq!(sol.status, Status::Optimal, "{kind}");
        assert!((sol.objective - HS071).abs() < 1e-6, "{kind}");
    }
    let mut p = Cached::default();
    let r = dmoc::nlp::check_derivatives(&mut p, None, &Default::default()).unwrap();
    assert!(r.passed(), "{r}");
}

#[test]
fn invalid_settings_are_refused_before_the_solve() {
    let ipopt = IpoptOptions {
        tol: -1.0,
        ..Default::default()
    };
    let mut p = Cached::default();
    let e = IpoptSolver::new(ipopt).solve(&mut p).unwrap_err();
    assert!(
        matches!(&e, Error::InvalidOption { name, .. } if name == "tol"),
        "{e}"
    );
    assert_eq!(p.evaluations, 0);
    let sqp = SqpOptions {
        armijo: 2.0,
        ..Default::default()
    };
    let e = dmoc::sqp::SqpSolver::new(sqp).solve(&mut p).unwrap_err();
    assert!(
        matches!(&e, Error::InvalidOption { name, .. } if name == "armijo"),
        "{e}"
    );
    assert_eq!(p.evaluations, 0);
}

#[test]
fn more_variables_than_ipopt_can_index_is_an_error() {
    struct Huge;
    impl Nlp for Huge {
        fn num_variables(&self) -> usize {
            1 << 31
        }
        fn initial_point(&self, _x: &mut [f64]) {
            unreachable!("refused before any allocation")
        }
        fn objective(&mut self, _x: &[f64]) -> EvalResult<f64> {
            unreachable!()
        }
        fn gradient(&mut self, _x: &[f64], _g: &mut [f64]) -> EvalResult {
            unreachable!()
        }
    }
    let e = IpoptSolver::default().solve(&mut Huge).unwrap_err();
    assert!(e.to_string().contains("exceeds Ipopt's index range"), "{e}");
}

/// A problem whose objective runs a whole solve of `inner` with `kind` and records the
/// result of the first such nested solve.
struct Nested {
    kind: SolverKind,
    inner_result: Option<Result<f64, String>>,
}

impl Nlp for Nested {
    fn num_variables(&self) -> usize {
        1
    }
    fn initial_point(&self, x: &mut [f64]) {
        x[0] = 3.0;
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        if self.inner_result.is_none() {
            let mut inner = Cached::default();
            let r = solver::solve(
                self.kind,
                &SolverSettings::default(),
                &mut inner,
                None,
                None,
            );
            self.inner_result = Some(r.map(|s| s.objective).map_err(|e| e.to_string()));
        }
        Ok((x[0] - 1.0).powi(2))
    }
    fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        g[0] = 2.0 * (x[0] - 1.0);
        Ok(())
    }
}

#[test]
fn ipopt_inside_an_ipopt_callback_is_an_error_not_a_deadlock() {
    // Run in a thread so that a deadlock (the old behaviour) fails the test after a timeout
    // instead of hanging the test binary.
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut outer = Nested {
            kind: SolverKind::Ipopt,
            inner_result: None,
        };
        let sol = IpoptSolver::default().solve(&mut outer).map(|s| s.status);
        tx.send((sol.map_err(|e| e.to_string()), outer.inner_result))
            .unwrap();
    });
    let (outer, inner) = rx
        .recv_timeout(Duration::from_secs(60))
        .expect("the nested Ipopt solve deadlocked");
    assert_eq!(outer, Ok(Status::Optimal));
    let inner = inner.expect("the objective ran");
    let expected = Error::ReentrantIpopt.to_string();
    assert_eq!(inner, Err(expected));
    // The lock is free again afterwards, on this thread and on others.
    let mut p = Cached::default();
    assert!(IpoptSolver::default()
        .solve(&mut p)
        .unwrap()
        .status
        .is_success());
}

#[test]
fn sqp_inside_an_ipopt_callback_works() {
    let mut outer = Nested {
        kind: SolverKind::Sqp,
        inner_result: None,
    };
    let sol = IpoptSolver::default().solve(&mut outer).unwrap();
    assert_eq!(sol.status, Status::Optimal);
    let inner = outer.inner_result.unwrap().unwrap();
    assert!((inner - HS071).abs() < 1e-6, "{inner}");
}

#[test]
fn a_panicking_callback_releases_the_ipopt_lock() {
    struct Panics;
    impl Nlp for Panics {
        fn num_variables(&self) -> usize {
            1
        }
        fn initial_point(&self, x: &mut [f64]) {
            x[0] = 0.0;
        }
        fn objective(&mut self, _x: &[f64]) -> EvalResult<f64> {
            panic!("deliberate")
        }
        fn gradient(&mut self, _x: &[f64], _g: &mut [f64]) -> EvalResult {
            Ok(())
        }
    }
    let e = IpoptSolver::default().solve(&mut Panics).unwrap_err();
    assert!(matches!(e, Error::CallbackPanic { .. }), "{e}");
    let mut p = Cached::default();
    assert!(IpoptSolver::default()
        .solve(&mut p)
        .unwrap()
        .status
        .is_success());
}
