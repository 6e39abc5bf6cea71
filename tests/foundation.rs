//! The foundation through the library API: the built-in HS set solved by Ipopt against the
//! published optima, infeasibility as a status, misbehaving callbacks as clear errors, the
//! derivative checker, warm starts, the intermediate callback and option handling.

use dmoc::hs;
use dmoc::ipopt::{HessianMode, IpoptOptions, IpoptSolver};
use dmoc::nlp::{
    check_derivatives, CheckOptions, EvalError, EvalResult, Nlp, Pattern, Status, WarmStart,
};
use dmoc::Error;

/// HS071 written by hand against the trait (sparse Jacobian, lower-triangle Hessian), with
/// switches that inject faults.
#[derive(Default)]
struct Hs071 {
    panic_in_jacobian: bool,
    nan_in_gradient: bool,
    bad_jacobian_index: bool,
    wrong_gradient_entry: bool,
    /// Objective fails (EvalError) when x[0] > this.
    fail_above: Option<f64>,
}

impl Nlp for Hs071 {
    fn num_variables(&self) -> usize {
        4
    }
    fn num_constraints(&self) -> usize {
        2
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(1.0);
        upper.fill(5.0);
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&[25.0, 40.0]);
        upper.copy_from_slice(&[f64::INFINITY, 40.0]);
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&[1.0, 5.0, 5.0, 1.0]);
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        if let Some(t) = self.fail_above {
            if x[0] > t {
                return Err(EvalError::new(format!("x0 = {} beyond {t}", x[0])));
            }
        }
        Ok(x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2])
    }
    fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        g[0] = x[0] * x[3] + x[3] * (x[0] + x[1] + x[2]);
        g[1] = x[0] * x[3];
        g[2] = x[0] * x[3] + 1.0;
        g[3] = x[0] * (x[0] + x[1] + x[2]);
        if self.wrong_gradient_entry {
            g[2] += 0.01;
        }
        if self.nan_in_gradient {
            g[1] = f64::NAN;
        }
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        g[0] = x[0] * x[1] * x[2] * x[3];
        g[1] = x.iter().map(|v| v * v).sum();
        Ok(())
    }
    fn jacobian_structure(&self) -> Pattern {
        let mut p = Pattern::dense(2, 4);
        if self.bad_jacobian_index {
            p.cols[5] = 4;
        }
        p
    }
    fn jacobian_values(&mut self, x: &[f64], v: &mut [f64]) -> EvalResult {
        if self.panic_in_jacobian {
            panic!("deliberate panic in the Jacobian");
        }
        v[0] = x[1] * x[2] * x[3];
        v[1] = x[0] * x[2] * x[3];
        v[2] = x[0] * x[1] * x[3];
        v[3] = x[0] * x[1] * x[2];
        for i in 0..4 {
            v[4 + i] = 2.0 * x[i];
        }
        Ok(())
    }
    fn hessian_structure(&self) -> Option<Pattern> {
        Some(Pattern::dense_lower(4))
    }
    fn hessian_values(&mut self, x: &[f64], s: f64, l: &[f64], v: &mut [f64]) -> EvalResult {
        // rows: (0,0) (1,0) (1,1) (2,0) (2,1) (2,2) (3,0) (3,1) (3,2) (3,3)
        v[0] = s * 2.0 * x[3] + l[1] * 2.0;
        v[1] = s * x[3] + l[0] * x[2] * x[3];
        v[2] = l[1] * 2.0;
        v[3] = s * x[3] + l[0] * x[1] * x[3];
        v[4] = l[0] * x[0] * x[3];
        v[5] = l[1] * 2.0;
        v[6] = s * (2.0 * x[0] + x[1] + x[2]) + l[0] * x[1] * x[2];
        v[7] = s * x[0] + l[0] * x[0] * x[2];
        v[8] = s * x[0] + l[0] * x[0] * x[1];
        v[9] = l[1] * 2.0;
        Ok(())
    }
}

#[test]
fn hs_set_reaches_published_optima_with_ipopt() {
    let set = hs::all();
    assert!(set.len() >= 10);
    let kinds: std::collections::HashSet<_> = set.iter().map(|p| p.kind).collect();
    for k in ["unconstrained", "bounds", "equality", "inequality", "mixed"] {
        assert!(kinds.contains(k), "no {k} problem in the set");
    }
    let solver = IpoptSolver::default();
    for p in &set {
        let mut nlp = p.build();
        let s = solver.solve(&mut nlp).unwrap();
        let fstar = p.fstar.unwrap();
        assert_eq!(s.status, Status::Optimal, "{}: {}", p.name, s.message);
        let err = hs::relative_error(s.objective, fstar);
        assert!(
            err < 1e-5,
            "{}: f = {} vs f* = {fstar} (rel {err:e})",
            p.name,
            s.objective
        );
        assert!(
            s.constraint_violation < 1e-6,
            "{}: {}",
            p.name,
            s.constraint_violation
        );
    }
}

#[test]
fn hs071_by_hand_matches_builder_and_published_value() {
    let s = IpoptSolver::default().solve(&mut Hs071::default()).unwrap();
    assert_eq!(s.status, Status::Optimal);
    assert!((s.objective - 17.0140173).abs() / 17.0140173 < 1e-7);
    let expected = [1.0, 4.742999637, 3.821149984, 1.379408294];
    for (a, b) in s.x.iter().zip(expected) {
        assert!((a - b).abs() < 1e-6, "{:?}", s.x);
    }
    // KKT with Ipopt's sign convention: ∇f + Jᵀλ − z_L + z_U = 0.
    let mut p = Hs071::default();
    let mut g = [0.0; 4];
    p.gradient(&s.x, &mut g).unwrap();
    let mut jv = [0.0; 8];
    p.jacobian_values(&s.x, &mut jv).unwrap();
    for j in 0..4 {
        let r =
            g[j] + jv[j] * s.constraint_multipliers[0] + jv[4 + j] * s.constraint_multipliers[1]
                - s.lower_bound_multipliers[j]
                + s.upper_bound_multipliers[j];
        assert!(r.abs() < 1e-6, "stationarity residual {r} at {j}");
    }
    assert!(s.evaluations.objective > 0 && s.evaluations.hessian > 0);
    assert!(s.iterations > 0 && s.time_s > 0.0);
}

#[test]
fn limited_memory_hessian_also_converges() {
    let opts = IpoptOptions {
        hessian: HessianMode::LimitedMemory,
        ..Default::default()
    };
    let s = IpoptSolver::new(opts).solve(&mut Hs071::default()).unwrap();
    assert_eq!(s.status, Status::Optimal);
    assert_eq!(s.evaluations.hessian, 0);
    assert!((s.objective - 17.0140173).abs() < 1e-5);
}

#[test]
fn inconsistent_constraints_end_infeasible() {
    let s = IpoptSolver::default().solve(&mut hs::infeasible()).unwrap();
    assert_eq!(s.status, Status::Infeasible, "{}", s.message);
    assert!(s.constraint_violation > 0.1);
}

#[test]
fn panicking_callback_is_an_error_and_the_process_survives() {
    let mut p = Hs071 {
        panic_in_jacobian: true,
        ..Default::default()
    };
    let err = IpoptSolver::default().solve(&mut p).unwrap_err();
    match &err {
        Error::CallbackPanic { callback, message } => {
            assert_eq!(*callback, "jacobian");
            assert!(message.contains("deliberate panic"));
        }
        other => panic!("unexpected {other}"),
    }
    // Ipopt is still usable afterwards.
    let s = IpoptSolver::default().solve(&mut Hs071::default()).unwrap();
    assert_eq!(s.status, Status::Optimal);
}

#[test]
fn nan_from_callback_names_the_callback() {
    let mut p = Hs071 {
        nan_in_gradient: true,
        ..Default::default()
    };
    let err = IpoptSolver::default().solve(&mut p).unwrap_err();
    match err {
        Error::NonFinite {
            callback,
            index,
            value,
        } => {
            assert_eq!(callback, "gradient");
            assert_eq!(index, 1);
            assert!(value.is_nan());
        }
        other => panic!("unexpected {other}"),
    }
}

#[test]
fn out_of_range_sparsity_index_is_refused_before_ipopt() {
    let mut p = Hs071 {
        bad_jacobian_index: true,
        ..Default::default()
    };
    let err = IpoptSolver::default().solve(&mut p).unwrap_err();
    assert!(
        matches!(
            err,
            Error::SparsityIndex {
                what: "jacobian",
                entry: 5,
                col: 4,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("out of range"));
}

#[test]
fn evaluation_errors_make_ipopt_back_off() {
    // The optimum has x0 = 1; refusing x0 > 3 only blocks part of the box.
    let mut p = Hs071 {
        fail_above: Some(3.0),
        ..Default::default()
    };
    let s = IpoptSolver::default().solve(&mut p).unwrap();
    assert_eq!(s.status, Status::Optimal);
    assert!((s.objective - 17.0140173).abs() < 1e-5);
}

#[test]
fn derivative_checker_finds_a_wrong_gradient_entry() {
    let mut p = Hs071 {
        wrong_gradient_entry: true,
        ..Default::default()
    };
    let r = check_derivatives(&mut p, None, &CheckOptions::default()).unwrap();
    assert!(!r.passed());
    assert_eq!(r.gradient.col, 2);
    assert!((r.gradient.analytic - r.gradient.finite_difference - 0.01).abs() < 1e-6);
    assert!(r.jacobian.unwrap().error < 1e-6);
}

#[test]
fn derivative_checker_passes_correct_derivatives() {
    let r = check_derivatives(&mut Hs071::default(), None, &CheckOptions::default()).unwrap();
    assert!(r.passed(), "{r}");
    for p in hs::all() {
        let mut nlp = p.build();
        let r = check_derivatives(&mut nlp, None, &CheckOptions::default()).unwrap();
        assert!(r.passed(), "{}: {r}", p.name);
        assert!(r.hessian.is_some());
    }
}

#[test]
fn derivative_checker_finds_a_wrong_hessian_entry() {
    struct WrongHessian(Hs071);
    impl Nlp for WrongHessian {
        fn num_variables(&self) -> usize {
            4
        }
        fn num_constraints(&self) -> usize {
            2
        }
        fn variable_bounds(&self, l: &mut [f64], u: &mut [f64]) {
            self.0.variable_bounds(l, u)
        }
        fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
            self.0.constraint_bounds(l, u)
        }
        fn initial_point(&self, x: &mut [f64]) {
            self.0.initial_point(x)
        }
        fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
            self.0.objective(x)
        }
        fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
            self.0.gradient(x, g)
        }
        fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
            self.0.constraints(x, g)
        }
        fn jacobian_structure(&self) -> Pattern {
            self.0.jacobian_structure()
        }
        fn jacobian_values(&mut self, x: &[f64], v: &mut [f64]) -> EvalResult {
            self.0.jacobian_values(x, v)
        }
        fn hessian_structure(&self) -> Option<Pattern> {
            self.0.hessian_structure()
        }
        fn hessian_values(&mut self, x: &[f64], s: f64, l: &[f64], v: &mut [f64]) -> EvalResult {
            self.0.hessian_values(x, s, l, v)?;
            v[7] *= 1.5; // entry (3, 1)
            Ok(())
        }
    }
    let r = check_derivatives(
        &mut WrongHessian(Hs071::default()),
        None,
        &CheckOptions::default(),
    )
    .unwrap();
    assert!(!r.passed());
    let h = r.hessian.unwrap();
    assert!((h.row, h.col) == (3, 1) || (h.row, h.col) == (1, 3), "{r}");
}

#[test]
fn warm_start_from_a_solution_needs_fewer_iterations() {
    let solver = IpoptSolver::default();
    let cold = solver.solve(&mut Hs071::default()).unwrap();
    let warm = cold.warm_start();
    let mut p = Hs071::default();
    let again = solver.solve_with(&mut p, Some(&warm), None).unwrap();
    assert_eq!(again.status, Status::Optimal);
    assert!(
        again.iterations < cold.iterations,
        "{} vs {}",
        again.iterations,
        cold.iterations
    );
    assert!((again.objective - cold.objective).abs() < 1e-7);
    // A primal-only warm start of the wrong length is a dimension error.
    let bad = WarmStart::primal(vec![1.0; 3]);
    let mut p = Hs071::default();
    let err = solver.solve_with(&mut p, Some(&bad), None).unwrap_err();
    assert!(matches!(err, Error::Dimension { .. }));
}

#[test]
fn intermediate_callback_sees_progress_and_can_stop() {
    let mut seen = Vec::new();
    let mut p = Hs071::default();
    let s = IpoptSolver::default()
        .solve_with(
            &mut p,
            None,
            Some(Box::new(|info| {
                seen.push(info.iteration);
                info.iteration < 3
            })),
        )
        .unwrap();
    assert_eq!(s.status, Status::UserStop);
    assert_eq!(seen, vec![0, 1, 2, 3]);
    assert_eq!(s.x.len(), 4);
}

#[test]
fn options_pass_through_and_bad_options_are_errors() {
    let mut opts = IpoptOptions::default();
    opts.set("max_iter=2").unwrap();
    opts.set("mu_strategy=adaptive").unwrap();
    let s = IpoptSolver::new(opts).solve(&mut Hs071::default()).unwrap();
    assert_eq!(s.status, Status::MaxIterations);

    let mut opts = IpoptOptions::default();
    opts.set("no_such_option=3").unwrap();
    let err = IpoptSolver::new(opts)
        .solve(&mut Hs071::default())
        .unwrap_err();
    assert!(
        matches!(&err, Error::InvalidOption { name, .. } if name == "no_such_option"),
        "{err}"
    );

    let mut opts = IpoptOptions::default();
    assert!(opts.set("tol").is_err());
    assert!(opts.set("tol=abc").is_err());
}
