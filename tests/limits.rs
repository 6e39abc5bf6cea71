//! Issue 29, item 1 (part): limits of the motion in the DMOC problem — positions at every node,
//! discrete velocities `(q_{k+1} − q_k)/h` of every interval and controls — from a URDF's
//! `<limit>` elements (`[ocp] limits = "urdf"`) or from `[ocp] q_lower`, `q_upper`,
//! `qdot_max`, `u_lower`, `u_upper`; and the errors of bad limit input.

use std::path::Path;

use dmoc::nlp::Status;
use dmoc::Problem;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The UR5 reach of `problems/ur5_reach.toml` over 1 s in 20 steps, where the unlimited
/// optimum spins the wrists (wrist 3 by −37 rad, far beyond its 3.2 rad/s), with `edit`.
fn ur5_one_second(edit: &str) -> String {
    let urdf = root().join("tests/data/urdf/ur5_robot.urdf");
    std::fs::read_to_string(root().join("problems/ur5_reach.toml"))
        .unwrap()
        .replace("t_final = 0.5\n", "t_final = 1.0\n")
        .replace("intervals = 25\n", &format!("intervals = 20\n{edit}\n"))
        .replace(
            "file = \"../tests/data/urdf/ur5_robot.urdf\"",
            &format!("file = {:?}", urdf.display().to_string()),
        )
}

#[test]
fn the_ur5_within_its_urdf_limits_at_every_node_interval_and_control() {
    let robot = dmoc::urdf::Robot::load(&root().join("tests/data/urdf/ur5_robot.urdf")).unwrap();
    let problem = Problem::from_toml(&ur5_one_second("limits = \"urdf\""), "ur5.toml").unwrap();
    let names = problem.model().coordinate_names();
    let r = problem.ocp().unwrap();
    assert_eq!(r.status, Status::Optimal, "{}", r.resolution.summary());
    let h = problem.model().t_final() / problem.model().intervals() as f64;
    // the URDF's own numbers, joint by joint (Ipopt keeps bounds to its bound_relax_factor)
    let slack = 1e-6;
    let mut velocity_active = 0;
    for (i, name) in names.iter().enumerate() {
        let j = robot.joint(name).unwrap();
        let l = robot.joints[j].limit.expect("a <limit>");
        let (lo, up) = (l.lower.unwrap(), l.upper.unwrap());
        for q in &r.q {
            assert!(
                lo - slack <= q[i] && q[i] <= up + slack,
                "{name}: {} outside [{lo}, {up}]",
                q[i]
            );
        }
        let vmax = l.velocity.unwrap();
        for w in r.q.windows(2) {
            let v = (w[1][i] - w[0][i]) / h;
            assert!(
                v.abs() <= vmax * (1.0 + slack),
                "{name}: velocity {v} beyond {vmax}"
            );
            if v.abs() > vmax * (1.0 - 1e-4) {
                velocity_active += 1;
            }
        }
        let e = l.effort.unwrap();
        for u in &r.controls {
            assert!(
                u[i].abs() <= e * (1.0 + slack),
                "{name}: effort {} beyond {e}",
                u[i]
            );
        }
    }
    // the limits shape the solution: velocity limits are reached, and the effort is higher
    // than without them (J1 201.6, wrist 3 at −37 rad)
    assert!(velocity_active > 0);
    let free = Problem::from_toml(&ur5_one_second(""), "ur5.toml")
        .unwrap()
        .ocp()
        .unwrap();
    assert!(r.j1 > free.j1, "{} vs {}", r.j1, free.j1);
    assert!(
        free.q.iter().any(|q| q[5] < -6.3),
        "the unlimited optimum no longer spins"
    );
}

#[test]
fn limits_from_the_file_bound_positions_velocities_and_controls() {
    let pendulum = std::fs::read_to_string(root().join("problems/pendulum.toml")).unwrap();
    let with = |extra: &str| {
        Problem::from_toml(
            &pendulum.replace("intervals = 40\n", &format!("intervals = 40\n{extra}\n")),
            "pendulum.toml",
        )
    };
    let free = with("").unwrap().ocp().unwrap();
    let umax = free.controls.iter().fold(0.0_f64, |m, u| m.max(u[0].abs()));
    let vmax = free
        .q
        .windows(2)
        .fold(0.0_f64, |m, w| m.max((w[1][0] - w[0][0]).abs()))
        / 0.05;
    let lowest = free.q.iter().fold(0.0_f64, |m, q| m.min(q[0]));
    assert!(
        lowest < -0.05,
        "the free swing does not back up first: {lowest}"
    );
    // every limit below what the free optimum uses, one at a time
    for (extra, check) in [
        (
            format!("u_lower = [{}]\nu_upper = [{}]", -0.9 * umax, 0.9 * umax),
            Box::new(move |r: &dmoc::app::OcpResult| {
                r.controls
                    .iter()
                    .all(|u| u[0].abs() <= 0.9 * umax * (1.0 + 1e-6))
            }) as Box<dyn Fn(&dmoc::app::OcpResult) -> bool>,
        ),
        (
            format!("qdot_max = [{}]", 0.9 * vmax),
            Box::new(move |r: &dmoc::app::OcpResult| {
                r.q.windows(2)
                    .all(|w| (w[1][0] - w[0][0]).abs() / 0.05 <= 0.9 * vmax * (1.0 + 1e-6))
            }),
        ),
        (
            format!("q_lower = [{}]\nq_upper = [inf]", 0.5 * lowest),
            Box::new(move |r: &dmoc::app::OcpResult| {
                r.q.iter().all(|q| q[0] >= 0.5 * lowest - 1e-6)
            }),
        ),
    ] {
        let r = with(&extra).unwrap().ocp().unwrap();
        assert_eq!(
            r.status,
            Status::Optimal,
            "{extra}: {}",
            r.resolution.summary()
        );
        assert!(check(&r), "{extra}: a limit is exceeded");
        assert!(
            r.j1 > free.j1,
            "{extra}: J1 {} not above the free {}",
            r.j1,
            free.j1
        );
    }
}

#[test]
fn bad_limits_are_errors_naming_the_key() {
    let pendulum = std::fs::read_to_string(root().join("problems/pendulum.toml")).unwrap();
    let err = |extra: &str| -> String {
        Problem::from_toml(
            &pendulum.replace("intervals = 40\n", &format!("intervals = 40\n{extra}\n")),
            "pendulum.toml",
        )
        .map(|_| ())
        .expect_err(extra)
        .to_string()
    };
    for (extra, wants) in [
        (
            "limits = \"urdf\"",
            "ocp.limits = \"urdf\" needs a urdf system",
        ),
        (
            "limit_margin = 0.6",
            "ocp.limit_margin = 0.6 is outside [0, 0.5)",
        ),
        (
            "q_lower = [0.0, 1.0]",
            "ocp.q_lower needs 1 entries (one per coordinate), found 2",
        ),
        (
            "q_lower = [1.0]\nq_upper = [0.5]",
            "position limit 0: lower 1 is not below upper 0.5",
        ),
        (
            "q_lower = [0.5]",
            "q0[0] = 0 is outside its position limits [0.5, inf]",
        ),
        ("qdot_max = [0.0]", "ocp.qdot_max[0] must be positive"),
        (
            "u_lower = [1.0]\nu_upper = [-1.0]",
            "control limit 0: lower 1 is not below upper -1",
        ),
        (
            "u_upper = [1.0]\ncontrol_bounds = { lower = [-1.0], upper = [1.0] }",
            "give one of them",
        ),
        ("q_upper = [nan]", "ocp.q_upper[0] is NaN"),
    ] {
        let e = err(extra);
        assert!(e.contains(wants), "{extra}: `{wants}` missing from: {e}");
    }
    // a URDF limit with lower above upper is an error naming the joint
    let bad = dmoc::urdf::Robot::parse(
        r#"<robot name="r"><link name="a"/><link name="b"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
        <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="1" upper="-1" effort="1" velocity="1"/></joint></robot>"#,
    )
    .unwrap_err()
    .to_string();
    assert!(
        bad.contains("joint `j`") && bad.contains("lower 1 is above upper -1"),
        "{bad}"
    );
}
