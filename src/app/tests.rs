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
