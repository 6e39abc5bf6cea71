//! The [`Solver`] contract, for Ipopt and the SQP alike: `new_x` reaches the problem before
//! every evaluation at a new point, both solvers agree through `Box<dyn Solver>`, settings are
//! checked before a solve, and a nested Ipopt solve from inside an Ipopt callback is a typed
//! error, not a deadlock.

use std::sync::mpsc;
use std::time::Duration;

use dmoc::hs;
use dmoc::ipopt::{IpoptOptions, IpoptSolver};
use dmoc::nlp::{DenseProblem, EvalError, EvalResult, Nlp, Pattern, Status};
use dmoc::solver::{self, Solver, SolverKind, SolverSettings};
use dmoc::sqp::SqpOptions;
use dmoc::Error;

/// HS071 (the built-in one) that evaluates `f` and `g` in `new_x`, as a simulation-based
/// problem would, and answers from that cache: an evaluation at a point `new_x` did not
/// announce is an error, so a solver that drops `new_x` cannot solve it.
struct Cached {
    inner: DenseProblem,
    /// Point of the last `new_x` and `(f, g)` computed there.
    at: Option<(Vec<f64>, f64, Vec<f64>)>,
    new_x_calls: usize,
    evaluations: usize,
    /// Evaluations at a point `new_x` did not announce.
    unannounced: usize,
}

impl Default for Cached {
    fn default() -> Self {
        Cached {
            inner: hs::by_name("hs071").unwrap(),
            at: None,
            new_x_calls: 0,
            evaluations: 0,
            unannounced: 0,
        }
    }
}

impl Cached {
    fn announced(&mut self, x: &[f64]) -> EvalResult<(f64, &[f64])> {
        self.evaluations += 1;
        match &self.at {
            Some((p, f, g)) if p.as_slice() == x => Ok((*f, g)),
            _ => {
                self.unannounced += 1;
                Err(EvalError(
                    "evaluation at a point new_x did not announce".into(),
                ))
            }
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
    fn new_x(&mut self, x: &[f64]) -> EvalResult {
        self.new_x_calls += 1;
        let f = self.inner.objective(x)?;
        let mut g = vec![0.0; self.inner.num_constraints()];
        self.inner.constraints(x, &mut g)?;
        self.at = Some((x.to_vec(), f, g));
        Ok(())
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        Ok(self.announced(x)?.0)
    }
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]) -> EvalResult {
        self.announced(x)?;
        self.inner.gradient(x, grad)
    }
    fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        g.copy_from_slice(self.announced(x)?.1);
        Ok(())
    }
    fn jacobian_structure(&self) -> Pattern {
        self.inner.jacobian_structure()
    }
    fn jacobian_values(&mut self, x: &[f64], values: &mut [f64]) -> EvalResult {
        self.announced(x)?;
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
        self.announced(x)?;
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
fn new_x_reaches_the_problem_before_every_new_point() {
    for s in solvers() {
        let mut p = Cached::default();
        let sol = s.solve(&mut p).unwrap();
        println!(
            "{}: {} new_x calls for {} evaluations, {:?}",
            s.kind(),
            p.new_x_calls,
            p.evaluations,
            sol.status
        );
        assert_eq!(p.unannounced, 0, "{}", s.kind());
        assert_eq!(sol.status, Status::Optimal, "{}", s.kind());
        assert!((sol.objective - HS071).abs() < 1e-6, "{}", s.kind());
        // Several evaluations share a point: new_x is not simply called every time.
        assert!(
            p.new_x_calls > 1 && p.new_x_calls < p.evaluations,
            "{}: {} new_x calls, {} evaluations",
            s.kind(),
            p.new_x_calls,
            p.evaluations
        );
    }
}

#[test]
fn solver_solve_and_the_derivative_checker_keep_the_new_x_contract() {
    for &kind in SolverKind::ALL {
        let mut p = Cached::default();
        let sol = solver::solve(kind, &SolverSettings::default(), &mut p, None, None).unwrap();
        assert_eq!((p.unannounced, sol.status), (0, Status::Optimal), "{kind}");
    }
    let mut p = Cached::default();
    let r = dmoc::nlp::check_derivatives(&mut p, None, &Default::default()).unwrap();
    assert_eq!(p.unannounced, 0);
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
