//! Performance measures beyond the mean: adjoint gradients of the variance, smoothed CVaR and
//! smoothed failure probability against central differences; a front with CVaR as the second
//! objective; the chance-constrained problem.

mod common;
use common::{front_of, ocp_of, problem_of, samples_of};
use dmoc::app;
use dmoc::moo::FrontMethod;
use dmoc::objectives::{Evaluation, Level, Measure};
use dmoc::problem_file::ProblemFile;
use dmoc::solver::{SolverKind, SolverSettings};

/// The robot arm with a 3 × 3 Gauss rule of the paper's length densities (9 samples).
fn gauss3() -> ProblemFile {
    let text = dmoc::problem_file::TWO_LINK_TOML
        .replace("rule = \"grid\"", "rule = \"gauss\"")
        .replace("nodes = 34", "nodes = 3");
    ProblemFile::parse(&text, "gauss3").unwrap()
}

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

#[test]
fn adjoint_gradients_of_the_new_measures_match_central_differences() {
    let pf = gauss3();
    let model = app::build(&pf).unwrap();
    let samples = samples_of(&pf).unwrap();
    assert_eq!(samples.len(), 9);
    let mut obj = model.objectives(&samples);
    let det = ocp_of(&pf, SolverKind::Ipopt, &SolverSettings::default(), None).unwrap();
    let nu = obj.num_controls();
    let mut out = Evaluation::new(nu);
    let mut state = 7u64;
    for trial in 0..2 {
        let u: Vec<f64> = det
            .controls_flat()
            .iter()
            .map(|v| v + 0.01 * (1.0 + trial as f64) * lcg(&mut state))
            .collect();
        // scales of the measures from the mean miss at this point
        obj.set_measure(Measure::Mean);
        obj.evaluate(&u, Level::Value, &mut out).unwrap();
        let ey = out.miss;
        let measures = [
            Measure::Variance,
            Measure::Cvar {
                beta: 0.7,
                smoothing: 0.2 * ey,
            },
            Measure::FailureProbability {
                tolerance: ey.sqrt(),
                width: 0.2 * ey.sqrt(),
            },
        ];
        for m in measures {
            obj.set_measure(m);
            obj.evaluate(&u, Level::Gradient, &mut out).unwrap();
            let grad = out.grad_miss.clone();
            let value = out.miss;
            // the Gauss–Newton level degrades to the gradient for these measures
            obj.evaluate(&u, Level::GaussNewton, &mut out).unwrap();
            assert_eq!(out.level, Level::Gradient);
            assert_eq!(out.grad_miss, grad);
            let scale = grad.iter().fold(0.0f64, |a, g| a.max(g.abs()));
            assert!(scale > 0.0 && value.is_finite(), "{m:?}: zero gradient");
            // fourth-order central differences (the measures are strongly curved in u)
            let mut worst: f64 = 0.0;
            for j in 0..nu {
                let step = 2e-6 * u[j].abs().max(1.0);
                let mut at = |s: f64| {
                    let mut up = u.clone();
                    up[j] += s;
                    obj.evaluate(&up, Level::Value, &mut out).unwrap();
                    out.miss
                };
                let d1 = at(step) - at(-step);
                let d2 = at(2.0 * step) - at(-2.0 * step);
                let fd = (8.0 * d1 - d2) / (12.0 * step);
                worst = worst.max((fd - grad[j]).abs() / scale);
            }
            assert!(
                worst < 1e-6,
                "trial {trial} {m:?}: worst relative error {worst:e}"
            );
        }
    }
}

#[test]
fn cvar_front_and_chance_constraint_on_a_gauss_rule() {
    let mut pf = gauss3();
    let settings = SolverSettings::default();
    // CVaR_0.8 of the miss as second objective, a short front
    let mut pareto = pf.pareto.clone().unwrap();
    pareto.points = 5;
    let det = ocp_of(&pf, SolverKind::Ipopt, &settings, None).unwrap();
    // scale of the smoothing: the mean miss of the deterministic control (about 1e-5 here)
    let mut mean_pf = pf.clone();
    mean_pf.pareto = Some(dmoc::moo::ParetoSettings {
        points: 1,
        ..pareto.clone()
    });
    let ey = {
        let model = app::build(&pf).unwrap();
        let samples = samples_of(&pf).unwrap();
        let mut obj = model.objectives(&samples);
        let mut out = Evaluation::new(obj.num_controls());
        obj.evaluate(&det.controls_flat(), Level::Value, &mut out)
            .unwrap();
        out.miss
    };
    pareto.measure = Measure::Cvar {
        beta: 0.8,
        smoothing: 0.01 * ey,
    };
    pf.pareto = Some(pareto);
    let front = front_of(
        &pf,
        FrontMethod::ReferencePoint,
        SolverKind::Ipopt,
        &settings,
    )
    .unwrap();
    assert_eq!(front.points.len(), 5);
    // the CVaR of the deterministic control exceeds its mean miss, and the front improves on it
    assert!(front.deterministic.j2 > ey);
    assert!(front
        .points
        .iter()
        .any(|p| p.j1 < front.deterministic.j1 && p.j2 < front.deterministic.j2));
    let mut pts = front.points.clone();
    pts.sort_by(|a, b| a.j1.total_cmp(&b.j1));
    for w in pts.windows(2) {
        assert!(w[1].j2 < w[0].j2, "CVaR falls as effort rises");
    }
    // the CVaR's Gauss–Newton-like Hessian against the solver's quasi-Newton one: the same
    // front to the solves' tolerance, in fewer passes over the samples. At a wider smoothing:
    // at 0.1·ey the quasi-Newton (L-BFGS) solves end in a failed restoration or not with the
    // last bits of the rounding (a wild early step where a sample cannot be simulated; seen
    // on two builds at 0.1·ey·(1 ± 1e-7)); at 0.5·ey all of 8 perturbations of the smoothing
    // (1e-6 to 3e-2) succeeded on both builds, and the Gauss–Newton-like solves at every width
    let passes = |f: &dmoc::moo::FrontState| -> usize {
        f.points
            .iter()
            .map(|p| p.sample_passes.iter().sum::<usize>())
            .sum()
    };
    let mut gn = pf.clone();
    if let Some(p) = gn.pareto.as_mut() {
        p.points = 3;
        p.measure = Measure::Cvar {
            beta: 0.8,
            smoothing: 0.5 * ey,
        };
    }
    let mut qn = gn.clone();
    if let Some(p) = qn.pareto.as_mut() {
        p.hessian = dmoc::moo::HessianChoice::QuasiNewton;
    }
    let front_gn = front_of(
        &gn,
        FrontMethod::ReferencePoint,
        SolverKind::Ipopt,
        &settings,
    )
    .unwrap();
    let front_qn = front_of(
        &qn,
        FrontMethod::ReferencePoint,
        SolverKind::Ipopt,
        &settings,
    )
    .unwrap();
    assert_eq!((front_gn.points.len(), front_qn.points.len()), (3, 3));
    for (a, b) in front_gn.points.iter().zip(&front_qn.points) {
        let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
        assert!(
            rel(a.j1, b.j1) < 1e-5 && rel(a.j2, b.j2) < 1e-5,
            "Gauss–Newton-like {:?} vs quasi-Newton {:?}",
            (a.j1, a.j2),
            (b.j1, b.j2)
        );
    }
    assert!(
        passes(&front_gn) < passes(&front_qn),
        "passes: Gauss–Newton-like {} vs quasi-Newton {}",
        passes(&front_gn),
        passes(&front_qn)
    );

    // chance constraint on a 5 × 5 Gauss rule: failure is |r| > 0.3, P̃ ≤ 0.1
    let text = dmoc::problem_file::TWO_LINK_TOML
        .replace("rule = \"grid\"", "rule = \"gauss\"")
        .replace("nodes = 34", "nodes = 5");
    let pf = ProblemFile::parse(&text, "gauss5").unwrap();
    let (tol, alpha) = (0.3, 0.1);
    let spec = dmoc::app::ChanceSpec {
        tolerance: tol,
        width: 0.2 * tol,
        alpha,
    };
    let r = problem_of(&pf)
        .chance(
            spec,
            SolverKind::Ipopt,
            &settings,
            Default::default(),
            &dmoc::moo::RunControl::new(),
            &mut dmoc::moo::control::Silent,
        )
        .unwrap();
    let st = &r.probability_stage;
    assert!(st.status.is_success(), "{:?}", st.status);
    // active constraint (the unconstrained optimum is u = 0 with P = 1)
    assert!(
        (st.probability - alpha).abs() < 1e-6,
        "P = {}",
        st.probability
    );
    // the deterministic control violates it (smoothed), the result satisfies the sharp one too
    assert!(r.deterministic[1] > alpha && st.probability_sharp <= alpha);
}
