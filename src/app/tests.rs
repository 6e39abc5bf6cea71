//! Tests of the layers below `app` on problems built from problem files (here, so that the
//! layers themselves need not import `app`).

use crate::moo::scalarize::{Scalarization, ScalarizedProblem};
use crate::moo::ReferencePointProblem;
use crate::moo::{HessianChoice, Normalization};
use crate::nlp::{check_derivatives, CheckOptions};
use crate::objectives::PAPER_OBJECTIVES;

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

#[test]
fn scalarized_problems_pass_the_derivative_checker_on_the_cart_pole() {
    let text = include_str!("../../problems/cart_pole.toml");
    let problem = crate::Problem::from_toml(text, "problems/cart_pole.toml").unwrap();
    assert_eq!(problem.samples().len(), 11);
    let det = problem.ocp().unwrap();
    let mut obj = problem.objectives().unwrap();
    let norm = Normalization {
        offset: [0.0; 2],
        scale: [50.0, 0.5],
    };
    let mut state = 11u64;
    let u: Vec<f64> = det
        .controls_flat()
        .iter()
        .map(|v| v + 0.5 * lcg(&mut state))
        .collect();
    for kind in [
        Scalarization::WeightedSum { w: [0.3, 0.7] },
        Scalarization::EpsilonConstraint { eps: 1.0 },
        Scalarization::Nbi {
            base: [0.8, 1.2],
            normal: [-0.5, -0.7],
        },
    ] {
        let eval = ReferencePointProblem::new(
            obj.as_mut(),
            PAPER_OBJECTIVES,
            norm,
            [0.0; 2],
            u.clone(),
            HessianChoice::GaussNewton,
        );
        let mut p = ScalarizedProblem::new(eval, kind).unwrap();
        let mut x = p.start.clone();
        if let Scalarization::Nbi { .. } = kind {
            *x.last_mut().unwrap() += 0.3;
        }
        // Gradient and Jacobian are exact; the Hessian is Gauss-Newton (not checked).
        let opts = CheckOptions {
            hessian: false,
            ..Default::default()
        };
        let r = check_derivatives(&mut p, Some(&x), &opts).unwrap();
        assert!(r.passed(), "{kind:?}: {r}");
    }
}

/// A front point whose nominal motion ends in another class than the front's start is
/// marked (the notice of a method that strays, e.g. NBI into the arm's best class).
#[test]
fn front_points_of_another_class_are_marked() {
    use crate::moo::{FrontState, ObjectivePoint, ParetoPoint, ParetoSettings};
    use crate::nlp::Status;
    let text = include_str!("../../problems/two_link_symbolic.toml");
    let problem = crate::Problem::from_toml(text, "problems/two_link_symbolic.toml").unwrap();
    let paper = problem.ocp().unwrap();
    let mut q = paper.q_final.clone();
    q[1] -= std::f64::consts::TAU;
    let guess = super::Guess {
        label: "winding".into(),
        q_final: q,
        bump: vec![0.0; 2],
    };
    let best = problem.with_guess(guess).unwrap().ocp().unwrap();
    assert!((best.j1 - 37.1763465).abs() < 1e-5, "{}", best.j1);
    let start = ObjectivePoint {
        j1: paper.j1,
        j2: 1.0,
        controls: paper.controls_flat(),
    };
    let mut state = FrontState::new(
        "arm",
        crate::solver::SolverKind::Ipopt,
        1,
        ParetoSettings::default(),
        start,
        0.0,
    )
    .unwrap();
    for u in [paper.controls_flat(), best.controls_flat()] {
        let mut p = ParetoPoint::failed(Status::Optimal, String::new(), &u, 0.0);
        p.note = None;
        state.points.push(p);
    }
    let notice = problem.mark_other_classes(&mut state).expect("a notice");
    assert!(notice.contains("1 of 2 points"), "{notice}");
    assert!(state.points[0].note.is_none());
    let note = state.points[1].note.as_deref().unwrap();
    assert!(
        note.contains("another class") && note.contains("-3.98"),
        "{note}"
    );
    state.points.pop();
    assert!(problem.mark_other_classes(&mut state).is_none());
}
