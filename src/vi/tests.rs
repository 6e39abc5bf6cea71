//! Variational integrator: order, energy behaviour, momentum map, Newton failure, adjoint.

use super::{
    terminal_jacobian, Adjoint, NewtonSettings, SimError, Trajectory, VariationalIntegrator,
};
use crate::mechanics::robot_arm::{TipTask, TwoLinkArm, NOMINAL};
use crate::mechanics::LagrangianSystem;

fn free_run(
    arm: &TwoLinkArm,
    t_end: f64,
    steps: usize,
    q0: [f64; 2],
    v0: [f64; 2],
) -> Trajectory<2> {
    let integ = VariationalIntegrator::new(arm, t_end / steps as f64, NewtonSettings::default());
    let mut traj = Trajectory::new(steps, 2);
    integ
        .simulate(&q0, &v0, &vec![0.0; 2 * steps], &NOMINAL, &mut traj)
        .unwrap();
    traj
}

#[test]
fn trajectory_converges_with_second_order() {
    let arm = TwoLinkArm::default();
    let (q0, v0) = ([-1.0, 0.3], [0.5, -1.0]);
    let reference = free_run(&arm, 1.0, 5120, q0, v0).q_final();
    let errors: Vec<f64> = [20, 40, 80, 160]
        .iter()
        .map(|&n| {
            let q = free_run(&arm, 1.0, n, q0, v0).q_final();
            ((q[0] - reference[0]).powi(2) + (q[1] - reference[1]).powi(2)).sqrt()
        })
        .collect();
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (1.8..2.3).contains(&order),
            "observed order {order} from {errors:?}"
        );
    }
}

#[test]
fn energy_error_stays_bounded_without_forcing() {
    let arm = TwoLinkArm::default();
    let steps = 20_000; // 200 s with h = 0.01
                        // A swing around the hanging position (large enough to be nonlinear, regular enough that
                        // the error envelope is comparable between windows).
    let traj = free_run(&arm, 200.0, steps, [-1.2, -2.2], [0.0, 0.0]);
    let integ = VariationalIntegrator::new(&arm, 0.01, NewtonSettings::default());
    let e: Vec<f64> = (0..=steps)
        .map(|k| integ.energy(&traj.q[k], &traj.p[k], &NOMINAL))
        .collect();
    let e0 = e[0];
    let dev = |r: std::ops::Range<usize>| e[r].iter().map(|x| (x - e0).abs()).fold(0.0, f64::max);
    let first = dev(0..steps / 10);
    let last = dev(9 * steps / 10..steps + 1);
    println!("e0 {e0}, first-tenth max error {first}, last-tenth max error {last}");
    assert!(first < 1e-3 * e0.abs().max(1.0), "energy error {first}");
    // No drift: the error envelope in the last tenth is not larger than a small multiple of
    // the first tenth (a non-symplectic method drifts linearly).
    assert!(last < 1.5 * first + 1e-12, "first {first}, last {last}");
}

#[test]
fn angular_momentum_is_conserved_when_gravity_is_off() {
    // Without gravity, L is invariant under θ ↦ θ + (c, c): the momentum map p₁ + p₂ is a
    // discrete Noether invariant of the variational integrator.
    let arm = TwoLinkArm { g: 0.0 };
    let traj = free_run(&arm, 10.0, 500, [0.2, 1.4], [2.0, -3.0]);
    let j0 = traj.p[0][0] + traj.p[0][1];
    for p in &traj.p {
        assert!((p[0] + p[1] - j0).abs() < 1e-10, "{} vs {j0}", p[0] + p[1]);
    }
    // With gravity it is not conserved (the check can fail).
    let traj = free_run(&TwoLinkArm::default(), 10.0, 500, [0.2, 1.4], [2.0, -3.0]);
    let j0 = traj.p[0][0] + traj.p[0][1];
    assert!(traj.p.iter().any(|p| (p[0] + p[1] - j0).abs() > 1e-2));
}

#[test]
fn newton_failure_is_reported() {
    let arm = TwoLinkArm::default();
    let integ = VariationalIntegrator::new(
        &arm,
        0.05,
        NewtonSettings {
            tol: 1e-12,
            max_iter: 1,
            ..Default::default()
        },
    );
    let mut traj = Trajectory::new(10, 2);
    let u = vec![50.0; 20];
    let err = integ
        .simulate(&[-1.57, -1.57], &[0.0, 0.0], &u, &NOMINAL, &mut traj)
        .unwrap_err();
    assert!(
        matches!(err, SimError::NewtonFailed { step: 0, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("did not converge"));
}

#[test]
fn adjoint_gradient_matches_central_differences() {
    let arm = TwoLinkArm::default();
    let task = TipTask {
        target: [0.0, 1.5],
        target_velocity: [0.0, 0.0],
    };
    let k = 19;
    let h = 1.0 / k as f64;
    let integ = VariationalIntegrator::new(&arm, h, NewtonSettings::default());
    let params = [1.002, 0.997, 1.0, 1.0];
    let q0 = [-std::f64::consts::FRAC_PI_2; 2];
    let mut state = 12345u64;
    let mut rnd = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for _trial in 0..3 {
        let u: Vec<f64> = (0..2 * k).map(|_| 10.0 * rnd()).collect();
        let mut traj = Trajectory::new(k, 2);
        let phi = |u: &[f64], traj: &mut Trajectory<2>| {
            integ.simulate(&q0, &[0.0; 2], u, &params, traj).unwrap();
            let tj = terminal_jacobian(&arm, &task, &traj.q_final(), &traj.p_final(), &params);
            (tj.r[..4].iter().map(|r| r * r).sum::<f64>(), tj)
        };
        let (_, tj) = phi(&u, &mut traj);
        let mut dq = [0.0; 2];
        let mut dp = [0.0; 2];
        for i in 0..4 {
            for j in 0..2 {
                dq[j] += 2.0 * tj.r[i] * tj.dq[i][j];
                dp[j] += 2.0 * tj.r[i] * tj.dp[i][j];
            }
        }
        let mut grad = vec![0.0; 2 * k];
        Adjoint::backward(&integ, &traj, &dq, &dp, 1.0, &mut grad).unwrap();
        let mut worst: f64 = 0.0;
        for j in 0..2 * k {
            let step = 1e-6 * u[j].abs().max(1.0);
            let mut up = u.clone();
            up[j] += step;
            let fp = phi(&up, &mut traj).0;
            up[j] -= 2.0 * step;
            let fm = phi(&up, &mut traj).0;
            let fd = (fp - fm) / (2.0 * step);
            let err = (fd - grad[j]).abs() / grad[j].abs().max(fd.abs()).max(1e-3);
            worst = worst.max(err);
        }
        assert!(worst < 1e-6, "worst relative error {worst:e}");
    }
    assert_eq!(arm.num_controls(), 2);
}

/// The continuous replay ([`super::replay`]) of the arm's free motion agrees with the
/// variational integrator at a fine step, and its gap to the discrete nodes of a forced motion
/// shrinks with the discretization's second order.
#[test]
fn the_continuous_replay_is_the_limit_of_the_discrete_motion() {
    let arm = TwoLinkArm::default();
    let (q0, v0) = ([-1.0, 0.3], [0.5, -1.0]);
    let fine = free_run(&arm, 1.0, 5120, q0, v0);
    let r = super::replay::replay(&arm, &q0, &v0, &vec![0.0; 2 * 20], &NOMINAL, 0.05, &[]);
    let end = fine.q_final();
    let d = (r.q_final[0] - end[0])
        .abs()
        .max((r.q_final[1] - end[1]).abs());
    assert!(d < 1e-6, "replay end {:?} vs VI {end:?}", r.q_final);
    assert!(r.accuracy < 1e-9, "{}", r.accuracy);
    // a forced motion: u_k = (sin t_k, cos 2 t_k)
    let gaps: Vec<f64> = [20, 40, 80]
        .iter()
        .map(|&k| {
            let h = 1.0 / k as f64;
            let u: Vec<f64> = (0..k)
                .flat_map(|i| {
                    let t = i as f64 * h;
                    [t.sin(), (2.0 * t).cos()]
                })
                .collect();
            let integ = VariationalIntegrator::new(&arm, h, NewtonSettings::default());
            let mut traj = Trajectory::new(k, 2);
            integ.simulate(&q0, &v0, &u, &NOMINAL, &mut traj).unwrap();
            super::replay::replay(&arm, &q0, &v0, &u, &NOMINAL, h, &traj.q).max_node_gap
        })
        .collect();
    for w in gaps.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((1.7..2.4).contains(&order), "order {order} from {gaps:?}");
    }
}

/// A NaN difference is an infinite gap (not dropped, as `f64::max` would), so a NaN node never
/// passes the resolution check.
#[test]
fn a_nan_difference_is_an_infinite_gap() {
    assert_eq!(super::max_abs_difference(&[1.0, 2.0], &[1.5, 2.0]), 0.5);
    assert_eq!(
        super::max_abs_difference(&[1.0, f64::NAN], &[1.0, 2.0]),
        f64::INFINITY
    );
    assert_eq!(
        super::max_abs_difference(&[f64::NAN, 0.0], &[1.0, 9.0]),
        f64::INFINITY
    );
}
