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
/// optimum spins the wrists (wrist 3 by −37 rad, far beyond its 3.2 rad/s), with `edit`
/// (and the file's `limits = "none"` taken out: the URDF's limits are the default).
fn ur5_one_second(edit: &str) -> String {
    let urdf = root().join("tests/data/urdf/ur5_robot.urdf");
    std::fs::read_to_string(root().join("problems/ur5_reach.toml"))
        .unwrap()
        .replace("\nlimits = \"none\"\n", "\n")
        .replace("t_final = 0.5\n", "t_final = 1.0\n")
        .replace("intervals = 25\n", &format!("intervals = 20\n{edit}\n"))
        .replace(
            "file = \"../tests/data/urdf/ur5_robot.urdf\"",
            &format!("file = {:?}", urdf.display().to_string()),
        )
}

/// Every node of `r` within the URDF's position limits, every discrete velocity within its
/// velocity limits and every control within its effort limits (the URDF's own numbers, joint
/// by joint; Ipopt keeps bounds to its `bound_relax_factor`); returns how many intervals ride
/// a velocity limit.
fn assert_within_urdf_limits(urdf: &str, problem: &Problem, r: &dmoc::app::OcpResult) -> usize {
    let robot = dmoc::urdf::Robot::load(&root().join(urdf)).unwrap();
    let names = problem.model().coordinate_names();
    let h = problem.model().t_final() / problem.model().intervals() as f64;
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
    velocity_active
}

#[test]
fn the_ur5_within_its_urdf_limits_at_every_node_interval_and_control() {
    // the URDF's limits are the default of a urdf system
    let problem = Problem::from_toml(&ur5_one_second(""), "ur5.toml").unwrap();
    let r = problem.ocp().unwrap();
    assert_eq!(r.status, Status::Optimal, "{}", r.resolution.summary());
    let velocity_active = assert_within_urdf_limits("tests/data/urdf/ur5_robot.urdf", &problem, &r);
    // the limits shape the solution: velocity limits are reached, and the effort is higher
    // than without them (J1 201.6, wrist 3 at −37 rad)
    assert!(velocity_active > 0);
    let free = Problem::from_toml(&ur5_one_second("limits = \"none\""), "ur5.toml")
        .unwrap()
        .ocp()
        .unwrap();
    assert!(r.j1 > free.j1, "{} vs {}", r.j1, free.j1);
    // the README's figures: J1 475 within the limits, 201.6 without
    assert!(
        (r.j1 - 475.0).abs() < 0.5 && (free.j1 - 201.6).abs() < 0.1,
        "{} {}",
        r.j1,
        free.j1
    );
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

/// Issue 29, item 2: `[system] locked` holds joints at values. The Panda with joints 5, 6 and 7
/// locked has 4 coordinates, and its mass matrix and potential are the full arm's at the locked
/// values (the 4 × 4 block of `M`, `V` itself), to rounding.
#[test]
fn locked_joints_reduce_the_panda_to_the_full_arm_at_the_locked_values() {
    use dmoc::mechanics::urdf::{UrdfOptions, UrdfSystem};
    use dmoc::mechanics::LagrangianSystem;
    let path = root().join("tests/data/urdf/panda_arm7.urdf");
    let robot = || dmoc::urdf::Robot::load(&path).unwrap();
    let locked = [
        ("panda_joint5", 0.3),
        ("panda_joint6", 1.5),
        ("panda_joint7", -0.2),
    ];
    let full = UrdfSystem::new(robot(), &UrdfOptions::default()).unwrap();
    let reduced = UrdfSystem::new(
        robot(),
        &UrdfOptions {
            locked: locked.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
            ..UrdfOptions::default()
        },
    )
    .unwrap();
    assert_eq!(full.dof(), 7);
    assert_eq!(reduced.dof(), 4);
    assert_eq!(
        reduced.joint_names(),
        [
            "panda_joint1",
            "panda_joint2",
            "panda_joint3",
            "panda_joint4"
        ]
    );
    let q4 = [0.4, -0.7, 0.25, -2.1];
    let q7 = [q4[0], q4[1], q4[2], q4[3], 0.3, 1.5, -0.2];
    let p7 = LagrangianSystem::<7>::param_names(&full).len();
    let p4 = LagrangianSystem::<4>::param_names(&reduced).len();
    let m7 = LagrangianSystem::<7>::mass_matrix::<f64>(&full, &q7, &vec![0.0; p7]);
    let m4 = LagrangianSystem::<4>::mass_matrix::<f64>(&reduced, &q4, &vec![0.0; p4]);
    for i in 0..4 {
        for j in 0..4 {
            assert!(
                (m7[i][j] - m4[i][j]).abs() < 1e-12,
                "M[{i}][{j}]: {} vs {}",
                m7[i][j],
                m4[i][j]
            );
        }
    }
    let v7 = LagrangianSystem::<7>::potential::<f64>(&full, &q7, &vec![0.0; p7]);
    let v4 = LagrangianSystem::<4>::potential::<f64>(&reduced, &q4, &vec![0.0; p4]);
    assert!((v7 - v4).abs() < 1e-12, "{v7} vs {v4}");
    // bad locks name the joint
    for (name, value, wants) in [
        ("nope", 0.0, "there is no such joint"),
        ("panda_joint8", 0.0, "is a fixed joint already"),
        ("panda_joint4", 1.0, "cannot be locked at 1: its limits are"),
    ] {
        let e = UrdfSystem::new(
            robot(),
            &UrdfOptions {
                locked: vec![(name.to_string(), value)],
                ..UrdfOptions::default()
            },
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains(&format!("system.locked.{name}")) && e.contains(wants),
            "{e}"
        );
    }
}

/// `dmoc model` of a problem file with `[system] locked` shows the reduced joints.
#[test]
fn dmoc_model_shows_the_joints_left_by_system_locked() {
    let urdf = root().join("tests/data/urdf/panda_arm7.urdf");
    let text = std::fs::read_to_string(root().join("problems/panda_reach.toml"))
        .unwrap()
        .replace(
            "payload = 0.5\n",
            "payload = 0.5\nlocked = { panda_joint5 = 0.0, panda_joint6 = 1.5, panda_joint7 = 0.8 }\n",
        )
        .replace(
            "file = \"../tests/data/urdf/panda_arm7.urdf\"",
            &format!("file = {:?}", urdf.display().to_string()),
        );
    assert!(text.contains("locked = {"));
    let file = std::env::temp_dir().join(format!("dmoc-panda-locked-{}.toml", std::process::id()));
    std::fs::write(&file, text).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_dmoc"))
        .arg("model")
        .arg(&file)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&file);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.contains("(4 degrees of freedom)"), "{out}");
    assert!(
        out.contains("joints          panda_joint1, panda_joint2, panda_joint3, panda_joint4\n"),
        "{out}"
    );
}

/// Issue 29, item 4: `[ocp] terminal_weights` weighs the miss, `Y = Σ wᵢ rᵢ²`: the miss and its
/// adjoint gradient are linear in the weights (`J₂(a) + J₂(b) = J₂(a + b)`), weights of 4 give
/// four times the unweighted miss to the bit, and wrong weights are errors naming the key.
#[test]
fn terminal_weights_weigh_the_miss_linearly() {
    use dmoc::objectives::{Evaluation, Level};
    let text = std::fs::read_to_string(root().join("problems/two_link_symbolic.toml")).unwrap();
    let names = "terminal_names";
    assert!(text.contains(names));
    let with = |w: &str| {
        let t = if w.is_empty() {
            text.clone()
        } else {
            text.replacen(names, &format!("terminal_weights = [{w}]\n{names}"), 1)
        };
        Problem::from_toml(&t, "arm.toml")
    };
    let base = with("").unwrap();
    let u = base.ocp().unwrap().controls_flat();
    let eval = |p: &Problem| {
        let mut o = p.objectives().unwrap();
        let mut e = Evaluation::new(u.len());
        o.evaluate(&u, Level::Gradient, &mut e).unwrap();
        e
    };
    let one = eval(&base);
    let four = eval(&with("4.0, 4.0, 4.0, 4.0").unwrap());
    assert_eq!(four.miss, 4.0 * one.miss);
    let a = eval(&with("2.0, 1.0, 0.5, 1.0").unwrap());
    let b = eval(&with("1.0, 3.0, 0.5, 2.0").unwrap());
    let ab = eval(&with("3.0, 4.0, 1.0, 3.0").unwrap());
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-300);
    assert!(
        rel(a.miss + b.miss, ab.miss) < 1e-12,
        "{} + {} vs {}",
        a.miss,
        b.miss,
        ab.miss
    );
    for k in 0..u.len() {
        let (x, y) = (a.grad_miss[k] + b.grad_miss[k], ab.grad_miss[k]);
        assert!((x - y).abs() <= 1e-10 * ab.grad_miss.iter().fold(0.0_f64, |m, g| m.max(g.abs())));
    }
    assert_eq!(a.effort, one.effort);
    for (w, wants) in [
        ("1.0, 1.0", "ocp.terminal_weights needs 4 entries"),
        (
            "1.0, -1.0, 1.0, 1.0",
            "ocp.terminal_weights[1] must be positive",
        ),
        (
            "1.0, 0.0, 1.0, 1.0",
            "ocp.terminal_weights[1] must be positive",
        ),
    ] {
        let e = with(w).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains(wants), "{w}: {e}");
    }
}

/// Issue 29: the torque-limited pendulum (`problems/pendulum_limited.toml`, |u| ≤ 2 N m over
/// 6 s; the 2 s swing-up of `pendulum.toml` needs more than 3 N m): the optimum pumps (the
/// angle reverses several times) and never exceeds the limit; its front keeps the limit too
/// (the controls are bounds of every front problem).
#[test]
fn the_torque_limited_pendulum_pumps_within_its_limit() {
    let free = Problem::from_file(root().join("problems/pendulum.toml"))
        .unwrap()
        .ocp()
        .unwrap();
    assert!(free.controls.iter().any(|u| u[0].abs() > 3.0));
    let p = Problem::from_file(root().join("problems/pendulum_limited.toml")).unwrap();
    let r = p.ocp().unwrap();
    assert_eq!(r.status, Status::Optimal, "{}", r.resolution.summary());
    assert!(r.controls.iter().all(|u| u[0].abs() <= 2.0));
    let th: Vec<f64> = r.q.iter().map(|q| q[0]).collect();
    let d: Vec<f64> = th.windows(2).map(|w| w[1] - w[0]).collect();
    let reversals = d.windows(2).filter(|w| w[0] * w[1] < 0.0).count();
    assert!(reversals >= 3, "{reversals} reversals: {th:?}");
    let settings = dmoc::moo::ParetoSettings {
        points: 4,
        ..p.pareto_settings().clone()
    };
    let p = p.with_pareto(settings).unwrap();
    let front = p.front(dmoc::moo::FrontMethod::ReferencePoint).unwrap();
    assert!(front.points.len() >= 3, "{:?}", front.failed);
    for q in &front.points {
        assert!(q.controls.iter().all(|u| u.abs() <= 2.0 + 1e-9), "{q:?}");
    }
    // check-samples reports the effort kind: nothing at the optimum, and for the controls
    // scaled to a peak of 3 N m the bound's excess (scaled by the range 4 N m) with its interval
    let u = r.controls_flat();
    let within = p.check_samples(&u).unwrap();
    assert!(within
        .rows
        .iter()
        .all(|row| row.limits.unwrap().effort.amount <= 1e-8));
    let peak = u.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    let big: Vec<f64> = u.iter().map(|v| v * 3.0 / peak).collect();
    let (k, most) =
        big.iter().enumerate().fold(
            (0, 0.0_f64),
            |a, (k, v)| if v.abs() > a.1 { (k, v.abs()) } else { a },
        );
    let over = p.check_samples(&big).unwrap();
    for row in &over.rows {
        let e = row.limits.expect("limits per sample").effort;
        assert!(
            (e.amount - (most - 2.0) / 4.0).abs() < 1e-12 && e.step == k,
            "{e:?}"
        );
    }
}

/// A URDF that writes `lower="0" upper="0" effort="0" velocity="0"` (an exporter's "no limits",
/// `tests/data/urdf/double_pendulum.urdf`) is read as unlimited, not as locked joints.
#[test]
fn zero_limits_of_an_exporter_are_no_limits() {
    let r = dmoc::urdf::Robot::load(&root().join("tests/data/urdf/double_pendulum.urdf")).unwrap();
    let movable = r.movable();
    assert_eq!(movable.len(), 2);
    for j in movable {
        let l = r.joints[j].limit.expect("the file has <limit>");
        assert_eq!(l, dmoc::urdf::JointLimit::default(), "{}", r.joints[j].name);
    }
}

/// Issue 29's UR3 (`problems/ur3_reach.toml`, the example-robot-data URDF, 1 s in 20 steps):
/// optimal within every URDF limit, with velocity limits reached; without the limits the
/// optimum spins a wrist beyond its ±2π.
#[test]
fn the_ur3_reach_is_optimal_within_its_urdf_limits() {
    let problem = Problem::from_file(root().join("problems/ur3_reach.toml")).unwrap();
    let r = problem.ocp().unwrap();
    assert_eq!(r.status, Status::Optimal, "{}", r.resolution.summary());
    assert!(r.resolution.resolved, "{}", r.resolution.summary());
    let active = assert_within_urdf_limits("tests/data/urdf/ur3_robot.urdf", &problem, &r);
    assert!(active > 0);
    let text = std::fs::read_to_string(root().join("problems/ur3_reach.toml"))
        .unwrap()
        .replace("limits = \"urdf\"", "limits = \"none\"")
        .replace("\"../tests/", &format!("\"{}/tests/", root().display()));
    let free = Problem::from_toml(&text, "ur3.toml")
        .unwrap()
        .ocp()
        .unwrap();
    let spun = free
        .q
        .iter()
        .flatten()
        .any(|x| x.abs() > std::f64::consts::TAU);
    assert!(spun && free.j1 < r.j1, "J1 {} vs {}", free.j1, r.j1);
}

/// The built-in arm as expressions with the elbow kept below `2.6` rad (the nominal optimum
/// touches it; the samples with longer links overshoot it), `nodes` per parameter, `pareto`
/// lines appended to `[pareto]`.
fn arm_below(nodes: usize, pareto: &str) -> String {
    std::fs::read_to_string(root().join("problems/two_link_symbolic.toml"))
        .unwrap()
        .replace("intervals = 19\n", "intervals = 19\nq_upper = [inf, 2.6]\n")
        .replace("nodes = 34", &format!("nodes = {nodes}"))
        .replace("[pareto]\n", &format!("[pareto]\n{pareto}\n"))
}

#[test]
fn the_adjoint_of_the_expected_violation_agrees_with_central_differences() {
    use dmoc::objectives::LimitEvaluation;
    let problem = Problem::from_toml(&arm_below(3, ""), "arm.toml").unwrap();
    let u0: Vec<f64> = problem.ocp().unwrap().controls.concat();
    let nu = u0.len();
    let mut obj = problem.objectives().unwrap();
    assert!(obj.state_limits().is_some());
    // the DMOC controls with a push that makes every sample overshoot
    let u: Vec<f64> = (0..nu).map(|j| u0[j] * 1.05).collect();
    let mut e = LimitEvaluation::default();
    obj.evaluate_limits(&u, true, &mut e).unwrap();
    assert!(e.expected > 1e-4 && e.worst > 0.0, "{e:?}");
    let mut worst_rel = 0.0_f64;
    for j in 0..nu {
        let d = 1e-6 * (1.0 + u[j].abs());
        let mut val = |x: f64| {
            let mut v = u.clone();
            v[j] = x;
            let mut f = LimitEvaluation::default();
            obj.evaluate_limits(&v, false, &mut f).unwrap();
            f.value
        };
        let fd = (val(u[j] + d) - val(u[j] - d)) / (2.0 * d);
        let scale = e.grad.iter().fold(0.0_f64, |a, g| a.max(g.abs()));
        worst_rel = worst_rel.max((fd - e.grad[j]).abs() / scale);
    }
    assert!(
        worst_rel < 1e-6,
        "largest relative difference {worst_rel:.3e}"
    );
}

/// Issue 29 item 5: with `[pareto] limits = "expected"` (the default) every point of the
/// arm's front keeps `E[V] ≤ ε` (the constraint active: the samples with longer links
/// overshoot the elbow's limit under the deterministic controls), and the report names the
/// worst sample's limit; with `"report"` the same front is unconstrained and its points
/// violate the limits in expectation by orders of magnitude more.
#[test]
fn the_front_keeps_the_expected_violation_of_the_limits_within_its_tolerance() {
    use dmoc::moo::FrontMethod;
    let run = |pareto: &str| {
        let text = arm_below(5, pareto).replace("points = 36\n", "points = 3\n");
        Problem::from_toml(&text, "arm.toml")
            .unwrap()
            .front(FrontMethod::ReferencePoint)
            .unwrap()
    };
    let kept = run("");
    assert_eq!(kept.points.len(), 3, "{:?}", kept.failed);
    let names = &kept
        .objectives
        .as_ref()
        .expect("front.json says what J1, J2 are")
        .residuals;
    assert_eq!(names[0].name, "tip_x");
    for p in &kept.points {
        assert!(p.solved(), "{}", p.outcome());
        let v = p.limit_violation.as_ref().expect("a report per point");
        // Ipopt keeps every row's c_r/(ε/R) ≤ 1 to its constraint tolerance, so E[V] ≤ ε;
        // the constraint binds: some rows at their share ε/R (R = 19 rows: t2 at 19 nodes)
        assert!(v.expected <= 1e-8 * (1.0 + 1e-6), "{v:?}");
        assert!(
            v.expected >= 1e-8 / 19.0 * (1.0 - 1e-6),
            "the constraint binds: {v:?}"
        );
        assert!(
            v.limit.as_deref().unwrap().starts_with("position of t2"),
            "{v:?}"
        );
    }
    let reported = run("limits = \"report\"");
    assert!(!reported.points.is_empty(), "{:?}", reported.failed);
    for p in &reported.points {
        let v = p.limit_violation.as_ref().expect("a report per point");
        assert!(v.expected > 1e-6, "{v:?}");
    }
    // the limit costs effort: the constrained front lies to the right
    let min_j1 =
        |f: &dmoc::moo::FrontState| f.points.iter().map(|p| p.j1).fold(f64::INFINITY, f64::min);
    assert!(min_j1(&kept) > min_j1(&reported));
}

#[test]
fn a_bad_limit_mode_or_tolerance_is_an_error_naming_the_key() {
    for (pareto, key) in [
        ("limits = \"maximum\"", "limits"),
        ("limit_tolerance = 0", "pareto.limit_tolerance"),
        ("limit_tolerance = -1e-8", "pareto.limit_tolerance"),
    ] {
        let e = match Problem::from_toml(&arm_below(3, pareto), "arm.toml") {
            Ok(_) => panic!("{pareto} accepted"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(key), "{pareto}: {e}");
    }
}

/// Infinite limits survive JSON (the MPI setup message carries the problem file as JSON, and
/// `serde_json` writes `inf` as `null`, which a serving rank could not read: `mpirun -n 2` on a
/// file with `q_upper = [inf, 2.6]` aborted).
#[test]
fn infinite_limits_survive_the_json_of_the_mpi_setup() {
    let text = arm_below(3, "").replace(
        "q_upper = [inf, 2.6]\n",
        "q_upper = [inf, 2.6]\nq_lower = [-inf, -inf]\nu_lower = [-inf, -50]\nu_upper = [inf, 50]\n",
    );
    let pf = dmoc::problem_file::ProblemFile::parse(&text, "arm.toml").unwrap();
    let json = serde_json::to_string(&pf).unwrap();
    let back: dmoc::problem_file::ProblemFile = serde_json::from_str(&json).unwrap();
    assert_eq!(back.ocp.q_upper, Some(vec![f64::INFINITY, 2.6]));
    assert_eq!(back.ocp.q_lower, Some(vec![f64::NEG_INFINITY; 2]));
    assert_eq!(back.ocp.u_lower, Some(vec![f64::NEG_INFINITY, -50.0]));
    assert_eq!(back.ocp.u_upper, pf.ocp.u_upper);
}

/// The hard rows of `limits = "worst"` (every sample, limit and node) and their Jacobian from
/// the node sensitivities, against central differences.
#[test]
fn the_hard_rows_jacobian_agrees_with_central_differences() {
    use dmoc::objectives::limits::LimitRows;
    let text = arm_below(3, "").replace(
        "q_upper = [inf, 2.6]\n",
        "q_upper = [inf, 2.6]\nqdot_max = [9, 9]\n",
    );
    let problem = Problem::from_toml(&text, "arm.toml").unwrap();
    let u: Vec<f64> = problem.ocp().unwrap().controls.concat();
    let mut obj = problem.objectives().unwrap();
    let mut r = LimitRows::default();
    obj.evaluate_limit_rows(&u, dmoc::objectives::limits::RowGradients::Every, &mut r)
        .unwrap();
    let nu = u.len();
    let rows = r.values.len();
    assert_eq!(rows, 9 * r.per_sample);
    assert_eq!(r.per_sample, 19 * 3);
    let mut worst = 0.0_f64;
    for j in 0..nu {
        let d = 1e-6 * (1.0 + u[j].abs());
        let mut at = |x: f64| {
            let mut v = u.clone();
            v[j] = x;
            let mut o = LimitRows::default();
            obj.evaluate_limit_rows(&v, dmoc::objectives::limits::RowGradients::None, &mut o)
                .unwrap();
            o.values
        };
        let (p, m) = (at(u[j] + d), at(u[j] - d));
        for i in 0..rows {
            let fd = (p[i] - m[i]) / (2.0 * d);
            worst = worst.max((fd - r.jac[i * nu + j]).abs() / (1.0 + fd.abs()));
        }
    }
    assert!(worst < 1e-6, "largest difference {worst:.3e}");
}

/// `limits = "worst"`: every sample within every limit at every node (the hard rows), on
/// every point of the arm's front; `check-samples` finds every sample inside too.
#[test]
fn the_worst_mode_keeps_every_sample_within_the_limits_on_every_point() {
    use dmoc::moo::FrontMethod;
    let text = arm_below(5, "limits = \"worst\"").replace("points = 36\n", "points = 3\n");
    let p = Problem::from_toml(&text, "arm.toml").unwrap();
    let front = p.front(FrontMethod::ReferencePoint).unwrap();
    assert_eq!(front.points.len(), 3, "{:?}", front.failed);
    let expected_front = Problem::from_toml(
        &arm_below(5, "").replace("points = 36\n", "points = 3\n"),
        "arm.toml",
    )
    .unwrap()
    .front(FrontMethod::ReferencePoint)
    .unwrap();
    for pt in &front.points {
        assert!(pt.solved(), "{}", pt.outcome());
        let v = pt.limit_violation.as_ref().unwrap();
        // every row within Ipopt's constraint tolerance (scaled 1e-8): V is its square
        assert!(v.worst <= 1e-12 && v.amount <= 1e-6, "{v:?}");
        let report = p.check_samples(&pt.controls).unwrap();
        for row in &report.rows {
            let l = row.limits.expect("limits per sample");
            assert!(l.v <= 1e-12, "sample {}: {l:?}", row.sample);
        }
    }
    // keeping the rare samples inside costs effort: the expected-mode front lies to the left
    let min_j1 =
        |f: &dmoc::moo::FrontState| f.points.iter().map(|p| p.j1).fold(f64::INFINITY, f64::min);
    assert!(min_j1(&front) > min_j1(&expected_front));
}

/// Issue 29, item 4: `front.json`'s `objectives` says what `J1` and `J2` are, with every
/// control's and residual component's name, unit and weight: the URDF's own units (a frame
/// target: m, then the joints' rad/s), those the arm's file declares, and errors naming the
/// key for lists of the wrong length.
#[test]
fn the_objectives_are_defined_with_names_units_and_weights() {
    use dmoc::config::Measure;
    let ur5 = Problem::from_toml(&ur5_one_second(""), "ur5.toml").unwrap();
    let d = ur5.objective_definitions(Measure::Mean);
    let units: Vec<&str> = d.residuals.iter().map(|c| c.unit.as_str()).collect();
    assert_eq!(
        units,
        ["m", "m", "m", "rad/s", "rad/s", "rad/s", "rad/s", "rad/s", "rad/s"]
    );
    assert_eq!(d.residuals[3].name, "shoulder_pan_joint_dot");
    assert!(d.controls.iter().all(|c| c.unit == "N m") && d.controls.len() == 6);
    assert_eq!(d.j1_unit, "(N m)² s");
    assert!((d.step_s - 0.05).abs() < 1e-15);
    let text = std::fs::read_to_string(root().join("problems/two_link_symbolic.toml")).unwrap();
    let weighted = text.replacen(
        "terminal_names",
        "terminal_weights = [1.0, 1.0, 0.25, 0.25]\nterminal_names",
        1,
    );
    let arm = Problem::from_toml(&weighted, "arm.toml").unwrap();
    let d = arm.objective_definitions(Measure::Mean);
    let got: Vec<(&str, &str, f64)> = d
        .residuals
        .iter()
        .map(|c| (c.name.as_str(), c.unit.as_str(), c.weight.unwrap()))
        .collect();
    assert_eq!(
        got,
        [
            ("tip_x", "m", 1.0),
            ("tip_y", "m", 1.0),
            ("tip_vx", "m/s", 0.25),
            ("tip_vy", "m/s", 0.25)
        ]
    );
    assert!(d.j2.starts_with("J2 = Σⱼ ρⱼ Yⱼ") && d.j1.starts_with("J1 = (h/2)"));
    for (from, to, key) in [
        (
            "terminal_units = [\"m\", \"m\", \"m/s\", \"m/s\"]",
            "terminal_units = [\"m\"]",
            "ocp.terminal_units needs 4",
        ),
        (
            "control_units = [\"N m\", \"N m\"]",
            "control_units = [\"N m\"]",
            "ocp.control_units needs 2",
        ),
    ] {
        assert!(text.contains(from));
        let e = Problem::from_toml(&text.replace(from, to), "arm.toml")
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(e.contains(key), "{e}");
    }
}

/// Issue 29: the 7-joint Panda to a frame target (its tool centre point where the goal
/// posture of `problems/panda_reach.toml` puts it) within its URDF limits, the default:
/// optimal with every node, discrete velocity and control within the URDF's numbers (J1
/// 166.0); without the limits the redundant arm swings joint 7 past its ±2.9 rad (J1 136.5).
#[test]
fn the_panda_reaches_a_frame_target_within_its_urdf_limits() {
    let text = std::fs::read_to_string(root().join("problems/panda_reach.toml"))
        .unwrap()
        .replace("\nlimits = \"none\"\n", "\n")
        .replace(
            "q_final = [0.6, -0.3, 0.2, -1.9, 0.1, 1.7, 0.785]",
            "target = [0.3162363690857414, 0.364264441024671, 0.5267368708703123]",
        )
        .replace("\"../tests/", &format!("\"{}/tests/", root().display()));
    assert!(text.contains("target = [") && !text.lines().any(|l| l.starts_with("limits")));
    let problem = Problem::from_toml(&text, "panda.toml").unwrap();
    let r = problem.ocp().unwrap();
    assert_eq!(r.status, Status::Optimal, "{}", r.resolution.summary());
    assert_within_urdf_limits("tests/data/urdf/panda_arm7.urdf", &problem, &r);
    assert!((r.j1 - 166.0).abs() < 0.1, "{}", r.j1);
    let free = Problem::from_toml(
        &text.replace("[ocp]\n", "[ocp]\nlimits = \"none\"\n"),
        "panda.toml",
    )
    .unwrap()
    .ocp()
    .unwrap();
    assert!((free.j1 - 136.5).abs() < 0.1, "{}", free.j1);
    assert!(
        free.q.iter().any(|q| q[6].abs() > 2.9),
        "joint 7 stays within its limit"
    );
}
