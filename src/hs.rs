//! Built-in test problems with published optima: Hock–Schittkowski problems (W. Hock,
//! K. Schittkowski, *Test Examples for Nonlinear Programming Codes*, 1981), coded from their
//! published statements with the closure builder, plus the classic Rosenbrock function and
//! one deliberately infeasible problem.
//!
//! Each entry carries the published optimal objective `f*` and the kind of constraints it
//! exercises. Used by the tests, by `dmoc compare` and by `dmoc check`.

use crate::ad::Real;
use crate::nlp::DenseProblem;

const INF: f64 = f64::INFINITY;

/// One problem of the built-in set.
#[derive(Clone, Copy)]
pub struct TestProblem {
    /// The problem's name (`rosenbrock`, `hs001`, …; `dmoc hs NAME`).
    pub name: &'static str,
    /// Published optimal objective value (`None` for the infeasible problem).
    pub fstar: Option<f64>,
    /// What the problem exercises: "unconstrained", "bounds", "equality", "inequality", "mixed".
    pub kind: &'static str,
    build: fn() -> DenseProblem,
}

impl TestProblem {
    /// Build a fresh instance.
    pub fn build(&self) -> DenseProblem {
        (self.build)()
    }
}

impl std::fmt::Debug for TestProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({}, f* = {:?})", self.name, self.kind, self.fstar)
    }
}

macro_rules! p {
    ($name:literal, $fstar:expr, $kind:literal, $build:expr) => {
        TestProblem {
            name: $name,
            fstar: $fstar,
            kind: $kind,
            build: $build,
        }
    };
}

/// The problems with a known optimum (the infeasible one excluded).
pub fn all() -> Vec<TestProblem> {
    vec![
        p!("rosenbrock", Some(0.0), "unconstrained", || {
            DenseProblem::builder("rosenbrock", 2)
                .start(&[-1.2, 1.0])
                .objective(|x| (x[1] - x[0] * x[0]).powi(2) * 100.0 + (1.0 - x[0]).powi(2))
                .build()
                .unwrap()
        }),
        p!("hs001", Some(0.0), "bounds", || {
            DenseProblem::builder("hs001", 2)
                .start(&[-2.0, 1.0])
                .bound(1, -1.5, INF)
                .objective(|x| (x[1] - x[0] * x[0]).powi(2) * 100.0 + (1.0 - x[0]).powi(2))
                .build()
                .unwrap()
        }),
        p!("hs003", Some(0.0), "bounds", || {
            DenseProblem::builder("hs003", 2)
                .start(&[10.0, 1.0])
                .bound(1, 0.0, INF)
                .objective(|x| x[1] + (x[1] - x[0]).powi(2) * 1e-5)
                .build()
                .unwrap()
        }),
        p!("hs004", Some(8.0 / 3.0), "bounds", || {
            DenseProblem::builder("hs004", 2)
                .start(&[1.125, 0.125])
                .bounds(&[1.0, 0.0], &[INF, INF])
                .objective(|x| (x[0] + 1.0).powi(3) / 3.0 + x[1])
                .build()
                .unwrap()
        }),
        p!(
            "hs005",
            Some(-0.5 * 3f64.sqrt() - std::f64::consts::PI / 3.0),
            "bounds",
            || {
                DenseProblem::builder("hs005", 2)
                    .start(&[0.0, 0.0])
                    .bounds(&[-1.5, -3.0], &[4.0, 3.0])
                    .objective(|x| {
                        (x[0] + x[1]).sin() + (x[0] - x[1]).powi(2) - x[0] * 1.5 + x[1] * 2.5 + 1.0
                    })
                    .build()
                    .unwrap()
            }
        ),
        p!("hs006", Some(0.0), "equality", || {
            DenseProblem::builder("hs006", 2)
                .start(&[-1.2, 1.0])
                .objective(|x| (1.0 - x[0]).powi(2))
                .constraint(0.0, 0.0, |x| (x[1] - x[0] * x[0]) * 10.0)
                .build()
                .unwrap()
        }),
        p!("hs007", Some(-3f64.sqrt()), "equality", || {
            DenseProblem::builder("hs007", 2)
                .start(&[2.0, 2.0])
                .objective(|x| (x[0] * x[0] + 1.0).ln() - x[1])
                .constraint(0.0, 0.0, |x| {
                    (x[0] * x[0] + 1.0).powi(2) + x[1] * x[1] - 4.0
                })
                .build()
                .unwrap()
        }),
        p!("hs010", Some(-1.0), "inequality", || {
            DenseProblem::builder("hs010", 2)
                .start(&[-10.0, 10.0])
                .objective(|x| x[0] - x[1])
                .constraint(0.0, INF, |x| {
                    x[0] * x[0] * -3.0 + x[0] * x[1] * 2.0 - x[1] * x[1] + 1.0
                })
                .build()
                .unwrap()
        }),
        p!("hs011", Some(-8.498464223), "inequality", || {
            DenseProblem::builder("hs011", 2)
                .start(&[4.9, 0.1])
                .objective(|x| (x[0] - 5.0).powi(2) + x[1] * x[1] - 25.0)
                .constraint(0.0, INF, |x| -(x[0] * x[0]) + x[1])
                .build()
                .unwrap()
        }),
        p!("hs012", Some(-30.0), "inequality", || {
            DenseProblem::builder("hs012", 2)
                .start(&[0.0, 0.0])
                .objective(|x| {
                    x[0] * x[0] * 0.5 + x[1] * x[1] - x[0] * x[1] - x[0] * 7.0 - x[1] * 7.0
                })
                .constraint(0.0, INF, |x| -(x[0] * x[0] * 4.0) - x[1] * x[1] + 25.0)
                .build()
                .unwrap()
        }),
        p!("hs014", Some(9.0 - 2.875 * 7f64.sqrt()), "mixed", || {
            DenseProblem::builder("hs014", 2)
                .start(&[2.0, 2.0])
                .objective(|x| (x[0] - 2.0).powi(2) + (x[1] - 1.0).powi(2))
                .constraint(0.0, INF, |x| -(x[0] * x[0] * 0.25) - x[1] * x[1] + 1.0)
                .constraint(0.0, 0.0, |x| x[0] - x[1] * 2.0 + 1.0)
                .build()
                .unwrap()
        }),
        p!("hs015", Some(306.5), "mixed", || {
            DenseProblem::builder("hs015", 2)
                .start(&[-2.0, 1.0])
                .bound(0, -INF, 0.5)
                .objective(|x| (x[1] - x[0] * x[0]).powi(2) * 100.0 + (1.0 - x[0]).powi(2))
                .constraint(0.0, INF, |x| x[0] * x[1] - 1.0)
                .constraint(0.0, INF, |x| x[0] + x[1] * x[1])
                .build()
                .unwrap()
        }),
        p!("hs026", Some(0.0), "equality", || {
            DenseProblem::builder("hs026", 3)
                .start(&[-2.6, 2.0, 2.0])
                .objective(|x| (x[0] - x[1]).powi(2) + (x[1] - x[2]).powi(4))
                .constraint(0.0, 0.0, |x| {
                    (x[1] * x[1] + 1.0) * x[0] + x[2].powi(4) - 3.0
                })
                .build()
                .unwrap()
        }),
        p!("hs028", Some(0.0), "equality", || {
            DenseProblem::builder("hs028", 3)
                .start(&[-4.0, 1.0, 1.0])
                .objective(|x| (x[0] + x[1]).powi(2) + (x[1] + x[2]).powi(2))
                .constraint(0.0, 0.0, |x| x[0] + x[1] * 2.0 + x[2] * 3.0 - 1.0)
                .build()
                .unwrap()
        }),
        p!("hs035", Some(1.0 / 9.0), "mixed", || {
            DenseProblem::builder("hs035", 3)
                .start(&[0.5, 0.5, 0.5])
                .bounds(&[0.0; 3], &[INF; 3])
                .objective(|x| {
                    -(x[0] * 8.0) - x[1] * 6.0 - x[2] * 4.0
                        + x[0] * x[0] * 2.0
                        + x[1] * x[1] * 2.0
                        + x[2] * x[2]
                        + x[0] * x[1] * 2.0
                        + x[0] * x[2] * 2.0
                        + 9.0
                })
                .constraint(0.0, INF, |x| -x[0] - x[1] - x[2] * 2.0 + 3.0)
                .build()
                .unwrap()
        }),
        p!("hs038", Some(0.0), "bounds", || {
            DenseProblem::builder("hs038", 4)
                .start(&[-3.0, -1.0, -3.0, -1.0])
                .bounds(&[-10.0; 4], &[10.0; 4])
                .objective(|x| {
                    (x[1] - x[0] * x[0]).powi(2) * 100.0
                        + (1.0 - x[0]).powi(2)
                        + (x[3] - x[2] * x[2]).powi(2) * 90.0
                        + (1.0 - x[2]).powi(2)
                        + ((x[1] - 1.0).powi(2) + (x[3] - 1.0).powi(2)) * 10.1
                        + (x[1] - 1.0) * (x[3] - 1.0) * 19.8
                })
                .build()
                .unwrap()
        }),
        p!("hs039", Some(-1.0), "equality", || {
            DenseProblem::builder("hs039", 4)
                .start(&[2.0; 4])
                .objective(|x| -x[0])
                .constraint(0.0, 0.0, |x| x[1] - x[0].powi(3) - x[2] * x[2])
                .constraint(0.0, 0.0, |x| x[0] * x[0] - x[1] - x[3] * x[3])
                .build()
                .unwrap()
        }),
        p!("hs040", Some(-0.25), "equality", || {
            DenseProblem::builder("hs040", 4)
                .start(&[0.8; 4])
                .objective(|x| -(x[0] * x[1] * x[2] * x[3]))
                .constraint(0.0, 0.0, |x| x[0].powi(3) + x[1] * x[1] - 1.0)
                .constraint(0.0, 0.0, |x| x[0] * x[0] * x[3] - x[2])
                .constraint(0.0, 0.0, |x| x[3] * x[3] - x[1])
                .build()
                .unwrap()
        }),
        p!("hs043", Some(-44.0), "inequality", || {
            DenseProblem::builder("hs043", 4)
                .start(&[0.0; 4])
                .objective(|x| {
                    x[0] * x[0] + x[1] * x[1] + x[2] * x[2] * 2.0 + x[3] * x[3]
                        - x[0] * 5.0
                        - x[1] * 5.0
                        - x[2] * 21.0
                        + x[3] * 7.0
                })
                .constraint(0.0, INF, |x| {
                    -(x[0] * x[0]) - x[1] * x[1] - x[2] * x[2] - x[3] * x[3] - x[0] + x[1] - x[2]
                        + x[3]
                        + 8.0
                })
                .constraint(0.0, INF, |x| {
                    -(x[0] * x[0]) - x[1] * x[1] * 2.0 - x[2] * x[2] - x[3] * x[3] * 2.0
                        + x[0]
                        + x[3]
                        + 10.0
                })
                .constraint(0.0, INF, |x| {
                    -(x[0] * x[0] * 2.0) - x[1] * x[1] - x[2] * x[2] - x[0] * 2.0
                        + x[1]
                        + x[3]
                        + 5.0
                })
                .build()
                .unwrap()
        }),
        p!("hs048", Some(0.0), "equality", || {
            DenseProblem::builder("hs048", 5)
                .start(&[3.0, 5.0, -3.0, 2.0, -2.0])
                .objective(|x| (x[0] - 1.0).powi(2) + (x[1] - x[2]).powi(2) + (x[3] - x[4]).powi(2))
                .constraint(0.0, 0.0, |x| x[0] + x[1] + x[2] + x[3] + x[4] - 5.0)
                .constraint(0.0, 0.0, |x| x[2] - (x[3] + x[4]) * 2.0 + 3.0)
                .build()
                .unwrap()
        }),
        p!("hs065", Some(0.9535288567), "mixed", || {
            DenseProblem::builder("hs065", 3)
                .start(&[-5.0, 5.0, 0.0])
                .bounds(&[-4.5, -4.5, -5.0], &[4.5, 4.5, 5.0])
                .objective(|x| {
                    (x[0] - x[1]).powi(2)
                        + (x[0] + x[1] - 10.0).powi(2) / 9.0
                        + (x[2] - 5.0).powi(2)
                })
                .constraint(0.0, INF, |x| {
                    -(x[0] * x[0]) - x[1] * x[1] - x[2] * x[2] + 48.0
                })
                .build()
                .unwrap()
        }),
        p!("hs071", Some(17.0140173), "mixed", || {
            DenseProblem::builder("hs071", 4)
                .start(&[1.0, 5.0, 5.0, 1.0])
                .bounds(&[1.0; 4], &[5.0; 4])
                .objective(|x| x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2])
                .constraint(25.0, INF, |x| x[0] * x[1] * x[2] * x[3])
                .constraint(40.0, 40.0, |x| {
                    x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3]
                })
                .build()
                .unwrap()
        }),
        p!("hs076", Some(-4.681818181), "mixed", || {
            DenseProblem::builder("hs076", 4)
                .start(&[0.5; 4])
                .bounds(&[0.0; 4], &[INF; 4])
                .objective(|x| {
                    x[0] * x[0] + x[1] * x[1] * 0.5 + x[2] * x[2] + x[3] * x[3] * 0.5 - x[0] * x[2]
                        + x[2] * x[3]
                        - x[0]
                        - x[1] * 3.0
                        + x[2]
                        - x[3]
                })
                .constraint(0.0, INF, |x| -x[0] - x[1] * 2.0 - x[2] - x[3] + 5.0)
                .constraint(0.0, INF, |x| -(x[0] * 3.0) - x[1] - x[2] * 2.0 + x[3] + 4.0)
                .constraint(0.0, INF, |x| x[1] + x[2] * 4.0 - 1.5)
                .build()
                .unwrap()
        }),
        p!("hs100", Some(680.6300573), "inequality", || {
            DenseProblem::builder("hs100", 7)
                .start(&[1.0, 2.0, 0.0, 4.0, 0.0, 1.0, 1.0])
                .objective(|x| {
                    (x[0] - 10.0).powi(2)
                        + (x[1] - 12.0).powi(2) * 5.0
                        + x[2].powi(4)
                        + (x[3] - 11.0).powi(2) * 3.0
                        + x[4].powi(6) * 10.0
                        + x[5] * x[5] * 7.0
                        + x[6].powi(4)
                        - x[5] * x[6] * 4.0
                        - x[5] * 10.0
                        - x[6] * 8.0
                })
                .constraint(0.0, INF, |x| {
                    -(x[0] * x[0] * 2.0)
                        - x[1].powi(4) * 3.0
                        - x[2]
                        - x[3] * x[3] * 4.0
                        - x[4] * 5.0
                        + 127.0
                })
                .constraint(0.0, INF, |x| {
                    -(x[0] * 7.0) - x[1] * 3.0 - x[2] * x[2] * 10.0 - x[3] + x[4] + 282.0
                })
                .constraint(0.0, INF, |x| {
                    -(x[0] * 23.0) - x[1] * x[1] - x[5] * x[5] * 6.0 + x[6] * 8.0 + 196.0
                })
                .constraint(0.0, INF, |x| {
                    -(x[0] * x[0] * 4.0) - x[1] * x[1] + x[0] * x[1] * 3.0
                        - x[2] * x[2] * 2.0
                        - x[5] * 5.0
                        + x[6] * 11.0
                })
                .build()
                .unwrap()
        }),
    ]
}

/// A problem whose constraints cannot hold together: `x₁² + x₂² ≤ 1` and `x₁ + x₂ ≥ 3`.
pub fn infeasible() -> DenseProblem {
    DenseProblem::builder("infeasible", 2)
        .start(&[0.5, 0.5])
        .objective(|x| x[0] * x[0] + x[1])
        .constraint(-INF, 1.0, |x| x[0] * x[0] + x[1] * x[1])
        .constraint(3.0, INF, |x| x[0] + x[1])
        .build()
        .unwrap()
}

/// Find a built-in problem by name (`infeasible` included).
pub fn by_name(name: &str) -> Option<DenseProblem> {
    if name == "infeasible" {
        return Some(infeasible());
    }
    all()
        .into_iter()
        .find(|p| p.name == name)
        .map(|p| p.build())
}

/// `|f − f*| / max(1, |f*|)`: relative error, absolute near zero.
pub fn relative_error(f: f64, fstar: f64) -> f64 {
    (f - fstar).abs() / fstar.abs().max(1.0)
}
