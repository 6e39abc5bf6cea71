//! The DMOC transcription of the robot arm: derivatives, Ipopt solve, replay.

mod common;
use common::ocp_of;
use dmoc::app;
use dmoc::nlp::{check_derivatives, CheckOptions, Status};
use dmoc::problem_file::ProblemFile;
use dmoc::solver::{SolverKind, SolverSettings};

/// Optimal control effort `J1` of the paper's deterministic arm problem (N = 19). Not in the
/// paper; Ipopt (`tol=1e-12`) and the built-in SQP (exact Hessian and BFGS) all give
/// 50.753314558228 to 13 digits (`dmoc ocp --json -o tol=1e-12 [--solver sqp]`).
const J1_OPTIMAL: f64 = 50.753314558228;

#[test]
fn paper_dimensions() {
    let pf = ProblemFile::builtin().unwrap();
    let model = app::build(&pf).unwrap();
    let nlp = model.transcription().unwrap();
    assert_eq!(nlp.num_variables(), 78);
    assert_eq!(nlp.num_constraints(), 44);
}

#[test]
fn derivatives_pass_the_checker_at_random_points() {
    let pf = ProblemFile::builtin().unwrap();
    let model = app::build(&pf).unwrap();
    let mut nlp = model.transcription().unwrap();
    let n = nlp.num_variables();
    let mut x0 = vec![0.0; n];
    nlp.initial_point(&mut x0);
    let mut state = 99u64;
    for seed in 0..3 {
        let x: Vec<f64> = x0
            .iter()
            .map(|v| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let r = ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0;
                v + 0.3 * r + if seed > 0 { 3.0 * r } else { 0.0 }
            })
            .collect();
        let opts = CheckOptions {
            seed,
            ..Default::default()
        };
        let r = check_derivatives(nlp.as_mut(), Some(&x), &opts).unwrap();
        assert!(r.passed(), "point {seed}: {r}");
        assert!(r.hessian.is_some());
    }
}

/// `[ocp] max_step_change` (issue 28): `K·n` more rows `q_{k+1,i} − q_{k,i}` bounded by
/// `±Δ`, exact derivatives, and a solve that honours the bound.
#[test]
fn max_step_change_adds_bounded_rows_with_exact_derivatives() {
    let text = include_str!("../problems/two_link.toml")
        .replace("[ocp]\n", "[ocp]\nmax_step_change = 0.3\n");
    let pf = ProblemFile::parse(&text, "two_link.toml with max_step_change").unwrap();
    let model = app::build(&pf).unwrap();
    let mut nlp = model.transcription().unwrap();
    assert_eq!(nlp.num_variables(), 78);
    assert_eq!(nlp.num_constraints(), 44 + 19 * 2);
    let m = nlp.num_constraints();
    let (mut lo, mut up) = (vec![0.0; m], vec![0.0; m]);
    nlp.constraint_bounds(&mut lo, &mut up);
    assert_eq!((lo[44], up[m - 1]), (-0.3, 0.3));
    assert_eq!((lo[43], up[43]), (0.0, 0.0));
    let n = nlp.num_variables();
    let mut x = vec![0.0; n];
    nlp.initial_point(&mut x);
    for (i, v) in x.iter_mut().enumerate() {
        *v += 0.1 * ((i * 7 % 11) as f64 - 5.0);
    }
    let r = check_derivatives(nlp.as_mut(), Some(&x), &CheckOptions::default()).unwrap();
    assert!(r.passed(), "{r}");
    let o = ocp_of(&pf, SolverKind::Ipopt, &SolverSettings::default(), None).unwrap();
    assert_eq!(o.status, Status::Optimal, "{}", o.resolution.summary());
    assert!(
        o.resolution.max_step_change <= 0.3 + 1e-7,
        "{}",
        o.resolution.summary()
    );
    let free = ocp_of(
        &ProblemFile::builtin().unwrap(),
        SolverKind::Ipopt,
        &SolverSettings::default(),
        None,
    )
    .unwrap();
    // the bound binds (the free solution steps further) and costs effort
    assert!(
        free.resolution.max_step_change > 0.3,
        "{}",
        free.resolution.summary()
    );
    assert!(o.j1 > free.j1);
}

#[test]
fn ipopt_solves_the_robot_arm_and_replay_reproduces_the_trajectory() {
    let pf = ProblemFile::builtin().unwrap();
    let mut settings = SolverSettings::default();
    settings.set(SolverKind::Ipopt, "tol=1e-10").unwrap();
    let r = ocp_of(&pf, SolverKind::Ipopt, &settings, None).unwrap();
    assert_eq!(r.status, Status::Optimal);
    assert!(r.max_violation < 1e-9, "violation {}", r.max_violation);
    let tip = r.tip_final.unwrap();
    assert!((tip[0]).abs() < 1e-9 && (tip[1] - 1.5).abs() < 1e-9);
    assert!(tip[2].abs() < 1e-8 && tip[3].abs() < 1e-8);
    assert!(
        (r.j1 - J1_OPTIMAL).abs() <= 1e-10 * J1_OPTIMAL,
        "J1 = {} instead of {J1_OPTIMAL}",
        r.j1
    );
    // Replay the controls through the integrator.
    let model = app::build(&pf).unwrap();
    let motion = model
        .simulate(&r.controls_flat(), model.nominal_params())
        .unwrap();
    let worst = motion
        .q
        .iter()
        .zip(&r.q)
        .flat_map(|(a, b)| [(a[0] - b[0]).abs(), (a[1] - b[1]).abs()])
        .fold(0.0, f64::max);
    assert!(worst < 1e-10, "replay differs by {worst:e}");
}

#[test]
fn sqp_with_bfgs_reaches_the_ipopt_optimum() {
    let pf = ProblemFile::builtin().unwrap();
    let ipopt = ocp_of(&pf, SolverKind::Ipopt, &SolverSettings::default(), None).unwrap();
    let mut settings = SolverSettings::default();
    settings.set(SolverKind::Sqp, "hessian=bfgs").unwrap();
    let sqp = ocp_of(&pf, SolverKind::Sqp, &settings, None).unwrap();
    assert!(sqp.status.is_success(), "{}", sqp.status);
    assert!(sqp.max_violation < 1e-8, "violation {}", sqp.max_violation);
    assert!(
        (sqp.j1 - ipopt.j1).abs() < 1e-6 * ipopt.j1,
        "{} vs {}",
        sqp.j1,
        ipopt.j1
    );
}
