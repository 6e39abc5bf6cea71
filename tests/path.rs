//! Issue 29, item 3 (part) and item 5's path kind: `[[ocp.path]]` constraints
//! `lower ≤ g(q̄_k, (q_{k+1} − q_k)/h, u_k; p) ≤ upper` on every interval of the DMOC problem,
//! with exact Jacobian and Hessian, and robust over the samples in fronts.

use std::path::Path;

use dmoc::nlp::{check_derivatives, CheckOptions, Status};
use dmoc::problem_file::ProblemFile;
use dmoc::Problem;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The built-in arm as expressions whose tip must stay left of a wall `x ≤ 0.5` (the free
/// optimum swings it out to 0.64), `nodes` samples per parameter.
fn arm_with_wall(nodes: usize, path: &str) -> String {
    std::fs::read_to_string(root().join("problems/two_link_symbolic.toml"))
        .unwrap()
        .replace("terminal_names = [", &format!("{path}\nterminal_names = ["))
        .replace("nodes = 34", &format!("nodes = {nodes}"))
        .replace("points = 36\n", "points = 3\n")
}

const WALL: &str = "path = [{ expr = \"L1*cos(t1) + L2*cos(t2)\", upper = 0.5 }]";

/// The 3-point front of the arm with [`WALL`] on 25 samples under `[pareto] limits = mode`.
fn wall_front(mode: &str) -> (Problem, dmoc::moo::FrontState) {
    let text =
        arm_with_wall(5, WALL).replace("[pareto]\n", &format!("[pareto]\nlimits = {mode:?}\n"));
    let p = Problem::from_toml(&text, "arm.toml").unwrap();
    let front = p.front(dmoc::moo::FrontMethod::ReferencePoint).unwrap();
    assert_eq!(front.points.len(), 3, "{:?}", front.failed);
    (p, front)
}

/// Every point solved, with its violation report.
fn violations(front: &dmoc::moo::FrontState) -> Vec<&dmoc::objectives::LimitViolation> {
    front
        .points
        .iter()
        .map(|pt| {
            assert!(pt.solved(), "{}", pt.outcome());
            pt.limit_violation.as_deref().expect("a report per point")
        })
        .collect()
}

fn tip_x(a: &[f64], b: &[f64]) -> f64 {
    ((a[0] + b[0]) / 2.0).cos() + ((a[1] + b[1]) / 2.0).cos()
}

#[test]
fn the_arm_keeps_its_tip_left_of_a_wall_and_touches_it() {
    let p = Problem::from_toml(&arm_with_wall(3, WALL), "arm.toml").unwrap();
    let r = p.ocp().unwrap();
    assert_eq!(r.status, Status::Optimal, "{}", r.resolution.summary());
    let xs: Vec<f64> = r.q.windows(2).map(|w| tip_x(&w[0], &w[1])).collect();
    let most = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!(most <= 0.5 + 1e-7, "{xs:?}");
    assert!(most > 0.5 - 1e-7, "the wall is touched: {xs:?}");
    let free = Problem::from_toml(&arm_with_wall(3, ""), "arm.toml")
        .unwrap()
        .ocp()
        .unwrap();
    let free_most = free
        .q
        .windows(2)
        .map(|w| tip_x(&w[0], &w[1]))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        free_most > 0.6 && r.j1 > free.j1 + 1.0,
        "{free_most} {} {}",
        r.j1,
        free.j1
    );
}

#[test]
fn the_path_transcription_passes_the_derivative_checker() {
    // a constraint of velocities and controls too, so that every block of A is exercised
    let path = "path = [{ expr = \"L1*cos(t1) + L2*cos(t2)\", upper = 0.5 }, \
                { expr = \"t1_dot*u1 + sin(t2)*u2^2 - t2_dot^2\", lower = -30 }]";
    transcription_passes_the_checker(&arm_with_wall(3, path), 0.3);
}

/// The DMOC transcription of the problem `text` passes the derivative checker (Jacobian and
/// Hessian) away from its initial guess, by up to `amplitude`.
fn transcription_passes_the_checker(text: &str, amplitude: f64) {
    let pf = ProblemFile::parse(text, "problem.toml").unwrap();
    let model = dmoc::app::build(&pf).unwrap();
    let mut nlp = model.transcription().unwrap();
    let mut x = vec![0.0; nlp.num_variables()];
    nlp.initial_point(&mut x);
    for (i, v) in x.iter_mut().enumerate() {
        *v += amplitude * ((i as f64) * 0.7).sin();
    }
    let r = check_derivatives(nlp.as_mut(), Some(&x), &CheckOptions::default()).unwrap();
    assert!(r.passed(), "{r}");
    assert!(r.jacobian.is_some() && r.hessian.is_some());
}

/// The adjoint gradient of `E[V]` for a path constraint with a control term agrees with
/// central differences; a front reports the wall's violation per point, and `check-samples`
/// the same worst sample.
#[test]
fn the_walls_violation_over_the_samples_has_exact_gradients_and_is_reported() {
    use dmoc::objectives::LimitEvaluation;
    let path = "path = [{ expr = \"L1*cos(t1) + L2*cos(t2) + 0.01*u1\", upper = 0.5 }]";
    let p = Problem::from_toml(&arm_with_wall(5, path), "arm.toml").unwrap();
    let u0: Vec<f64> = p.ocp().unwrap().controls.concat();
    let mut obj = p.objectives().unwrap();
    let u: Vec<f64> = u0.iter().map(|v| v * 1.01).collect();
    let mut e = LimitEvaluation::default();
    obj.evaluate_limits(&u, true, &mut e).unwrap();
    assert!(e.expected > 1e-6, "{e:?}");
    let scale = e.grad.iter().fold(0.0_f64, |a, g| a.max(g.abs()));
    for j in 0..u.len() {
        let d = 1e-6 * (1.0 + u[j].abs());
        let mut val = |x: f64| {
            let mut v = u.clone();
            v[j] = x;
            let mut f = LimitEvaluation::default();
            obj.evaluate_limits(&v, false, &mut f).unwrap();
            f.value
        };
        let fd = (val(u[j] + d) - val(u[j] - d)) / (2.0 * d);
        assert!(
            (fd - e.grad[j]).abs() < 1e-6 * scale,
            "{j}: {fd} vs {}",
            e.grad[j]
        );
    }
    // the constraints of `expected`, one per row (`c_r = Σⱼ wⱼ⁺ e_{jr}²`): their gradients,
    // from the violating samples' node sensitivities, against central differences of `c_r`
    use dmoc::objectives::limits::{LimitRows, RowGradients};
    let limits = obj.state_limits().unwrap().clone();
    let rows = limits.rows_per_motion(limits.intervals);
    let (mut lo, mut up) = (vec![0.0; rows], vec![0.0; rows]);
    limits.row_bounds(limits.intervals, &mut lo, &mut up);
    let mut means = |v: &[f64], jac: Option<&mut [f64]>| {
        let mut r = LimitRows::default();
        let g = match jac.is_some() {
            true => RowGradients::Violating,
            false => RowGradients::None,
        };
        obj.evaluate_limit_rows(v, g, &mut r).unwrap();
        let mut c = vec![0.0; rows];
        r.means(&lo, &up, &mut c, jac);
        c
    };
    let nu = u.len();
    let mut jac = vec![0.0; rows * nu];
    let c = means(&u, Some(&mut jac));
    assert!((c.iter().sum::<f64>() - e.expected).abs() <= 1e-12 * e.expected);
    let active = c.iter().filter(|v| **v > 0.0).count();
    assert!(active >= 2, "several rows violated: {c:?}");
    let scale = jac.iter().fold(0.0_f64, |a, g| a.max(g.abs()));
    for j in 0..nu {
        let d = 1e-6 * (1.0 + u[j].abs());
        let mut v = u.clone();
        v[j] += d;
        let plus = means(&v, None);
        v[j] -= 2.0 * d;
        let minus = means(&v, None);
        for r in 0..rows {
            let fd = (plus[r] - minus[r]) / (2.0 * d);
            let an = jac[r * nu + j];
            assert!(
                (fd - an).abs() < 1e-6 * scale,
                "row {r}, control {j}: {fd} vs {an}"
            );
        }
    }
    drop(obj);
    // the front with the wall reported, not constrained
    let (p, front) = wall_front("report");
    for v in violations(&front) {
        assert!(v.expected > 1e-8, "{v:?}");
        assert!(
            v.limit.as_deref().unwrap().starts_with("path constraint"),
            "{v:?}"
        );
    }
    // check-samples reports the same worst sample
    let u = &front.points[0].controls;
    let report = p.check_samples(u).unwrap();
    let v = front.points[0].limit_violation.as_ref().unwrap();
    let row = &report.rows[v.worst_sample];
    let l = row.limits.expect("limits per sample");
    assert!(
        (l.v - v.worst).abs() <= 1e-8 * v.worst,
        "{} vs {}",
        l.v,
        v.worst
    );
    assert!(l.path.amount > 0.0);
}

/// `limits = "worst"`: the wall holds for every sample at every interval on every point;
/// `"expected"` (one constraint per row): `E[V] ≤ ε` on every point, the wall still left by
/// some samples (it binds in expectation), for less effort than `worst`. (One aggregated
/// constraint `E[V] ≤ ε` did not converge on this front in 3000 iterations.)
#[test]
fn the_wall_holds_for_every_sample_or_in_expectation_on_the_front() {
    let worst = wall_front("worst").1;
    for v in violations(&worst) {
        assert!(v.worst <= 1e-12 && v.amount <= 1e-6, "{v:?}");
    }
    let expected = wall_front("expected").1;
    for v in violations(&expected) {
        assert!(v.expected <= 1e-8 * (1.0 + 1e-6), "{v:?}");
        assert!(v.expected > 1e-10 && v.worst > 0.0, "the wall binds: {v:?}");
    }
    let min_j1 =
        |f: &dmoc::moo::FrontState| f.points.iter().map(|p| p.j1).fold(f64::INFINITY, f64::min);
    assert!(
        min_j1(&expected) < min_j1(&worst),
        "{} vs {}",
        min_j1(&expected),
        min_j1(&worst)
    );
}

#[test]
fn bad_path_constraints_are_errors_naming_the_key() {
    let err = |path: &str| match Problem::from_toml(&arm_with_wall(3, path), "arm.toml") {
        Ok(_) => panic!("accepted: {path}"),
        Err(e) => e.to_string(),
    };
    let e = err("path = [{ expr = \"L1*cos(t9)\", upper = 0.5 }]");
    assert!(e.contains("ocp.path[0].expr") && e.contains("t9"), "{e}");
    let e = err("path = [{ expr = \"t1\", lower = 1, upper = 0 }]");
    assert!(e.contains("ocp.path[0]") && e.contains("lower"), "{e}");
    let e = err("path = [{ expr = \"t1\" }]");
    assert!(e.contains("ocp.path[0]"), "{e}");
    let e = err("path = [{ expr = \"t1\", upper = 1, uper = 2 }]");
    assert!(e.contains("uper"), "{e}");
    // a built-in system has no names for path expressions
    let builtin = std::fs::read_to_string(root().join("problems/two_link.toml"))
        .unwrap()
        .replacen(
            "[ocp]\n",
            "[ocp]\npath = [{ expr = \"theta1\", upper = 1 }]\n",
            1,
        );
    let e = match Problem::from_toml(&builtin, "two_link.toml") {
        Ok(_) => panic!("accepted a path on a built-in system"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("ocp.path") && e.contains("lagrangian") && e.contains("urdf"),
        "{e}"
    );
}

/// The 3-joint UR5 arm of `problems/ur5_arm3_reach.toml` (URDF paths made absolute) with
/// `path` added to its `[ocp]` (the file sets `limits = "none"`: only the path constrains).
fn ur5_arm3_with(path: &str) -> String {
    let urdf = root().join("tests/data/urdf/ur5_arm3.urdf");
    std::fs::read_to_string(root().join("problems/ur5_arm3_reach.toml"))
        .unwrap()
        .replace(
            "file = \"../tests/data/urdf/ur5_arm3.urdf\"",
            &format!("file = {:?}", urdf.display().to_string()),
        )
        .replace("q_guess =", &format!("{path}\nq_guess ="))
        .replace("points = 5\n", "points = 3\n")
}

const FLOOR: &str = "path = [{ expr = \"frame_z(\\\"tool0\\\")\", lower = 0.35 }]";

/// Issue 29, item 3 for urdf systems: `frame_z("tool0") >= 0.35`, a floor under the tool
/// flange, holds at every interval's midpoint and is touched (the free motion goes below it
/// and costs J1 304.6; with the floor 648.8). The heights are checked with the system's own
/// frame (`FrameTask`'s `frame_position`, not the path's link lookup).
#[test]
fn the_ur5_arm_keeps_its_tool_flange_above_a_floor() {
    let p = Problem::from_toml(&ur5_arm3_with(FLOOR), "arm3.toml").unwrap();
    let r = p.ocp().unwrap();
    assert_eq!(r.status, Status::Optimal, "{}", r.resolution.summary());
    let pf = ProblemFile::parse(&ur5_arm3_with(""), "arm3.toml").unwrap();
    let dmoc::problem_file::SystemSpec::Urdf { file, .. } = &pf.system else {
        panic!("a urdf system")
    };
    let robot = dmoc::urdf::Robot::load(Path::new(file)).unwrap();
    let opts = dmoc::mechanics::urdf::UrdfOptions {
        frame: Some("tool0".into()),
        payload: 0.5,
        ..Default::default()
    };
    let sys = dmoc::mechanics::urdf::UrdfSystem::new(robot, &opts).unwrap();
    let params = sys.nominal_params().to_vec();
    let heights = |q: &[Vec<f64>]| -> Vec<f64> {
        q.windows(2)
            .map(|w| {
                let mid: [f64; 3] = std::array::from_fn(|i| 0.5 * (w[0][i] + w[1][i]));
                sys.frame_position(&mid, &params)[2]
            })
            .collect()
    };
    let lowest = |z: &[f64]| z.iter().copied().fold(f64::INFINITY, f64::min);
    let z = heights(&r.q);
    let lowest_z = lowest(&z);
    assert!(lowest_z >= 0.35 - 1e-7, "{z:?}");
    assert!(lowest_z < 0.35 + 1e-6, "the floor is touched: {z:?}");
    let free = Problem::from_toml(&ur5_arm3_with(""), "arm3.toml")
        .unwrap()
        .ocp()
        .unwrap();
    let free_z = heights(&free.q);
    assert!(
        lowest(&free_z) < 0.34,
        "the free motion goes below the floor: {free_z:?}"
    );
    // the README's figures
    assert!(
        (r.j1 - 648.77).abs() < 0.05 && (free.j1 - 304.56).abs() < 0.05,
        "{} vs {}",
        r.j1,
        free.j1
    );
}

/// The transcription with link positions of several links and axes, a velocity and a
/// control (every block of the chain rule through the forward kinematics) passes the
/// derivative checker.
#[test]
fn the_frame_path_transcription_passes_the_derivative_checker() {
    let path = "path = [{ expr = \"frame_z('tool0') + 0.05*shoulder_pan_joint_dot\", lower = 0.3 }, \
                { expr = \"(frame_x(tool0) - 0.3)^2 + frame_y(\\\"wrist_1_link\\\")^2 + 1e-4*u1^2\", lower = 0.01 }]";
    transcription_passes_the_checker(&ur5_arm3_with(path), 0.2);
}

/// The floor over the payload and upper-arm samples on the front: in expectation (every
/// point's `E[V] ≤ ε`, the floor binding) and for every sample (`worst`: no sample below).
#[test]
fn the_floor_holds_over_the_samples_on_the_ur5_arms_front() {
    for (mode, every) in [("expected", false), ("worst", true)] {
        let text =
            ur5_arm3_with(FLOOR).replace("[pareto]\n", &format!("[pareto]\nlimits = {mode:?}\n"));
        let front = Problem::from_toml(&text, "arm3.toml")
            .unwrap()
            .front(dmoc::moo::FrontMethod::ReferencePoint)
            .unwrap();
        assert_eq!(front.points.len(), 3, "{mode}: {:?}", front.failed);
        for v in violations(&front) {
            assert!(v.expected <= 1e-8 * (1.0 + 1e-6), "{mode}: {v:?}");
            if every {
                assert!(v.worst <= 1e-12 && v.amount <= 1e-6, "{v:?}");
            } else {
                assert!(v.expected > 1e-10, "the floor binds: {v:?}");
                assert!(v.limit.as_deref().unwrap().contains("frame_z"), "{v:?}");
            }
        }
    }
}

#[test]
fn bad_frame_paths_are_errors_naming_the_key() {
    let err = |path: &str| match Problem::from_toml(&ur5_arm3_with(path), "arm3.toml") {
        Ok(_) => panic!("accepted: {path}"),
        Err(e) => e.to_string(),
    };
    let e = err("path = [{ expr = \"frame_z(\\\"tool9\\\")\", lower = 0 }]");
    assert!(
        e.contains("ocp.path[0].expr") && e.contains("tool9") && e.contains("links"),
        "{e}"
    );
    let e = err("path = [{ expr = \"frame_w(tool0)\", lower = 0 }]");
    assert!(
        e.contains("ocp.path[0].expr") && e.contains("frame_w"),
        "{e}"
    );
    let e = err("path = [{ expr = \"frame_x(tool0\", lower = 0 }]");
    assert!(e.contains("closing parenthesis"), "{e}");
    let e = err("path = [{ expr = \"frame_x + 1\", lower = 0 }]");
    assert!(e.contains("frame_x needs a link name"), "{e}");
    let e = err("path = [{ expr = \"frame_x(tool0) + elbow_joint_dott\", lower = 0 }]");
    assert!(e.contains("elbow_joint_dott"), "{e}");
}
