//! `kind = "urdf"` problem files: the UR5 reaches (6 joints; 3 joints with fixed wrists) and
//! the Panda reach (7 joints, fingers fixed) through `dmoc ocp` (optimal, the tool frame at the target at rest by a forward kinematics
//! written here from the URDF, independent of the library's), a front with two uncertain URDF
//! parameters (payload mass, upper-arm length), the transcription's derivatives, and
//! malformed files.

mod common;
use common::front_of;
use dmoc::moo::FrontMethod;
use std::path::PathBuf;
use std::process::Command;

use dmoc::app;
use dmoc::moo::indicators::non_dominated;
use dmoc::nlp::{check_derivatives, CheckOptions};
use dmoc::problem_file::ProblemFile;
use dmoc::solver::{SolverKind, SolverSettings};
use dmoc::urdf::{rpy_matrix, JointType, Robot};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

type Frame = ([[f64; 3]; 3], [f64; 3]);

fn compose(a: &Frame, b: &Frame) -> Frame {
    let mut r = [[0.0; 3]; 3];
    let mut t = a.1;
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| a.0[i][k] * b.0[k][j]).sum();
            t[i] += a.0[i][j] * b.1[j];
        }
    }
    (r, t)
}

/// World position of `link` at `q` (coordinates = movable joints in `order`): the product of
/// joint origins and joint motions from the root, as the URDF defines it.
fn forward_kinematics(robot: &Robot, coords: &[String], q: &[f64], link: &str) -> [f64; 3] {
    let mut chain = Vec::new();
    let mut l = robot.link(link).unwrap();
    while let Some(j) = robot.joints.iter().position(|j| j.child == l) {
        chain.push(j);
        l = robot.joints[j].parent;
    }
    let mut x: Frame = (
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [0.0; 3],
    );
    for &j in chain.iter().rev() {
        let joint = &robot.joints[j];
        x = compose(&x, &(rpy_matrix(joint.origin.rpy), joint.origin.xyz));
        let Some(k) = coords.iter().position(|c| *c == joint.name) else {
            continue;
        };
        let a = joint.axis;
        let motion: Frame = match joint.kind {
            JointType::Prismatic => (
                [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                [a[0] * q[k], a[1] * q[k], a[2] * q[k]],
            ),
            _ => {
                let (s, c) = q[k].sin_cos();
                let k_ = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]];
                let mut r = [[0.0; 3]; 3];
                for i in 0..3 {
                    for m in 0..3 {
                        let e = if i == m { 1.0 } else { 0.0 };
                        let kk: f64 = (0..3).map(|n| k_[i][n] * k_[n][m]).sum();
                        r[i][m] = e + s * k_[i][m] + (1.0 - c) * kk;
                    }
                }
                (r, [0.0; 3])
            }
        };
        x = compose(&x, &motion);
    }
    x.1
}

/// `dmoc ocp PROBLEM --json`: optimal, violation < 1e-9, `frame` at the target (by
/// [`forward_kinematics`] from the URDF; the file's `ocp.target` unless `target` is given)
/// at rest.
fn reaches_the_target_at_rest(problem: &str, urdf: &str, frame: &str, target: Option<[f64; 3]>) {
    let file = root().join("problems").join(problem);
    let out = Command::new(env!("CARGO_BIN_EXE_dmoc"))
        .args(["ocp", file.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{problem}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "optimal", "{problem}");
    let viol = v["max_violation"].as_f64().unwrap();
    assert!(viol < 1e-9, "{problem}: violation {viol}");
    let floats = |k: &str| -> Vec<f64> {
        v[k].as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let coords: Vec<String> = v["coordinates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap().to_string())
        .collect();
    let pf = ProblemFile::load(&file).unwrap();
    let robot = Robot::load(&root().join("tests/data/urdf").join(urdf)).unwrap();
    let x = forward_kinematics(&robot, &coords, &floats("q_final"), frame);
    let target = target.map_or_else(|| pf.ocp.target.clone().unwrap(), |t| t.to_vec());
    for i in 0..3 {
        assert!(
            (x[i] - target[i]).abs() < 1e-9,
            "{problem}: {frame} at {x:?}, target {target:?}"
        );
    }
    let qdot = floats("qdot_final");
    assert!(
        qdot.iter().all(|w| w.abs() < 1e-9),
        "{problem}: not at rest: {qdot:?}"
    );
}

#[test]
fn ur5_reach_solves_and_gives_a_front() {
    reaches_the_target_at_rest("ur5_reach.toml", "ur5_robot.urdf", "tool0", None);
    front_dominates_the_deterministic_point("ur5_reach.toml", None);
}

#[test]
fn ur5_arm_reach_solves_and_gives_a_front() {
    reaches_the_target_at_rest("ur5_arm3_reach.toml", "ur5_arm3.urdf", "tool0", None);
    front_dominates_the_deterministic_point("ur5_arm3_reach.toml", None);
}

/// The file's front (with `points` points if given): every point solved, mutually
/// non-dominated, each dominating the deterministic control.
fn front_dominates_the_deterministic_point(problem: &str, points: Option<usize>) {
    let mut pf = ProblemFile::load(&root().join("problems").join(problem)).unwrap();
    if let (Some(n), Some(p)) = (points, pf.pareto.as_mut()) {
        p.points = n;
    }
    let want = pf.pareto.as_ref().map_or(0, |p| p.points);
    let s = front_of(
        &pf,
        FrontMethod::ReferencePoint,
        SolverKind::Ipopt,
        &SolverSettings::default(),
    )
    .unwrap();
    assert_eq!(s.points.len(), want, "{problem}");
    assert!(s.points.iter().all(|p| p.solved()), "{problem}");
    let pts: Vec<[f64; 2]> = s.points.iter().map(|p| [p.j1, p.j2]).collect();
    assert_eq!(
        non_dominated(&pts).len(),
        pts.len(),
        "{problem}: dominated points: {pts:?}"
    );
    let det = &s.deterministic;
    assert!(
        s.points.iter().all(|p| p.j1 < det.j1 && p.j2 < det.j2),
        "{problem}: the deterministic control ({}, {}) is not dominated: {pts:?}",
        det.j1,
        det.j2
    );
}

/// The Panda with fixed fingers reaches its goal posture at rest (the tool centre point where
/// Pinocchio 4.1's `framesForwardKinematics` puts it at that posture), and a 3-point front with
/// the uncertain payload mass and forearm length.
#[test]
fn panda_reach_solves_and_gives_a_front() {
    let tcp = [0.3162363690857414, 0.364264441024671, 0.5267368708703123];
    reaches_the_target_at_rest(
        "panda_reach.toml",
        "panda_arm7.urdf",
        "panda_hand_tcp",
        Some(tcp),
    );
    front_dominates_the_deterministic_point("panda_reach.toml", Some(3));
}

#[test]
fn ur5_transcription_passes_the_derivative_checker() {
    transcription_passes_the_derivative_checker(
        "ur5_reach.toml",
        6,
        &["payload.mass", "wrist_1_joint.origin_z"],
        &[0.5, 0.39225],
        0.02,
    );
}

#[test]
fn panda_transcription_passes_the_derivative_checker() {
    transcription_passes_the_derivative_checker(
        "panda_reach.toml",
        7,
        &["payload.mass", "panda_joint5.origin_y"],
        &[0.5, 0.384],
        0.02,
    );
}

/// The DMOC Jacobian and Hessian (through the URDF system's recursive derivatives) against
/// finite differences, away from the initial guess (by up to `amplitude`).
fn transcription_passes_the_derivative_checker(
    problem: &str,
    dof: usize,
    names: &[&str],
    nominal: &[f64],
    amplitude: f64,
) {
    let pf = ProblemFile::load(&root().join("problems").join(problem)).unwrap();
    let model = app::build(&pf).unwrap();
    assert_eq!(model.dof(), dof);
    assert_eq!(model.param_names(), names);
    assert_eq!(model.nominal_params(), nominal);
    let mut nlp = model.transcription().unwrap();
    let mut x = vec![0.0; nlp.num_variables()];
    nlp.initial_point(&mut x);
    // away from the straight-line guess
    for (i, v) in x.iter_mut().enumerate() {
        *v += amplitude * ((i as f64) * 0.7).sin();
    }
    let r = check_derivatives(nlp.as_mut(), Some(&x), &CheckOptions::default()).unwrap();
    eprintln!("{problem}: {r}");
    assert!(r.passed(), "{problem}: {r}");
    assert!(r.jacobian.is_some() && r.hessian.is_some());
}

fn error_of(text: &str) -> String {
    let dir = root().join("problems");
    let mut pf = match ProblemFile::parse(text, "test.toml") {
        Ok(pf) => pf,
        Err(e) => return e.to_string(),
    };
    pf.base_dir = Some(dir);
    match dmoc::Problem::from_problem_file(pf) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn malformed_urdf_problem_files_get_errors_naming_the_key() {
    let base = std::fs::read_to_string(root().join("problems/ur5_reach.toml")).unwrap();
    let with = |old: &str, new: &str| {
        assert!(base.contains(old), "`{old}`");
        error_of(&base.replacen(old, new, 1))
    };
    let e = with(
        "name = \"wrist_1_joint.origin_z\"",
        "name = \"wrist_9_joint.origin_z\"",
    );
    assert!(e.contains("`wrist_9_joint` is not a joint"), "{e}");
    let e = with("name = \"payload.mass\"", "name = \"forearm.mass\"");
    assert!(e.contains("`forearm` is not a link"), "{e}");
    let e = with(
        "q0 = [0.0, -1.2, 1.2, -1.57, -1.57, 0.0]",
        "q0 = [0.0, -1.2]",
    );
    assert!(e.contains("ocp.q0 needs 6 entries"), "{e}");
    let e = with("frame = \"tool0\"", "frame = \"hand\"");
    assert!(e.contains("system.frame") && e.contains("hand"), "{e}");
    let e = with("urdf/ur5_robot.urdf\"", "urdf/no_such_robot.urdf\"");
    assert!(
        e.contains("system.file") && e.contains("no_such_robot"),
        "{e}"
    );
    let e = with("target = [", "target = [1.0, ");
    assert!(e.contains("ocp.target needs 3 entries"), "{e}");
    let e = with("payload = 0.5", "payload = -1.0");
    assert!(e.contains("system.payload"), "{e}");
    let e = with("qdot_final", "target_velocity = [0, 0, 0]\nqdot_final");
    assert!(e.contains("not both"), "{e}");
    let e = with(
        "payload = 0.5",
        "payload = 0.5\nactuated = [\"ee_fixed_joint\"]",
    );
    assert!(
        e.contains("system.actuated") && e.contains("ee_fixed_joint"),
        "{e}"
    );
}

fn dmoc_model(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dmoc"))
        .arg("model")
        .args(args)
        .current_dir(root())
        .output()
        .unwrap()
}

#[test]
fn dmoc_model_prints_pinocchios_numbers() {
    let text =
        std::fs::read_to_string(root().join("tests/data/urdf/pinocchio_reference.json")).unwrap();
    let reference: serde_json::Value = serde_json::from_str(&text).unwrap();
    let sample = &reference["robots"]["ur5_robot.urdf"]["samples"][3];
    let q: Vec<String> = sample["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| format!("{:?}", x.as_f64().unwrap()))
        .collect();
    let q = q.join(",");
    let out = dmoc_model(&[
        "tests/data/urdf/ur5_robot.urdf",
        "--q",
        &q,
        "--frame",
        "tool0",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["dof"], 6);
    assert_eq!(v["joints"], reference["robots"]["ur5_robot.urdf"]["joints"]);
    let flat = |x: &serde_json::Value| -> Vec<f64> {
        let mut out = Vec::new();
        let mut stack = vec![x];
        while let Some(x) = stack.pop() {
            match x {
                serde_json::Value::Array(a) => stack.extend(a.iter().rev()),
                x => out.push(x.as_f64().unwrap()),
            }
        }
        out
    };
    for (key, want) in [
        ("mass_matrix", &sample["mass_matrix"]),
        ("gravity", &sample["gravity"]),
        ("frame_position", &sample["frames"]["tool0"]),
    ] {
        let (got, want) = (flat(&v[key]), flat(want));
        assert_eq!(got.len(), want.len(), "{key}");
        let scale = want.iter().fold(1e-12f64, |a, x| a.max(x.abs()));
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= 1e-9 * scale, "{key}: {g} vs {w}");
        }
    }
    // the problem file's frame and a velocity: the frame moves
    let out = dmoc_model(&[
        "problems/ur5_arm3_reach.toml",
        "--q",
        "0.6,-1.0,0.9",
        "--qdot",
        "1,0,0",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["frame"], "tool0");
    let pf = ProblemFile::load(&root().join("problems/ur5_arm3_reach.toml")).unwrap();
    let x = flat(&v["frame_position"]);
    let target = pf.ocp.target.unwrap();
    for i in 0..3 {
        assert!((x[i] - target[i]).abs() < 1e-12, "{x:?} vs {target:?}");
    }
    // rotating about the vertical pan axis: the frame velocity is ω ẑ × x
    let xd = flat(&v["frame_velocity"]);
    assert!((xd[0] + x[1]).abs() < 1e-12 && (xd[1] - x[0]).abs() < 1e-12 && xd[2].abs() < 1e-12);
    // bad input: clear errors, exit 2
    for (args, needle) in [
        (
            vec!["problems/ur5_arm3_reach.toml", "--q", "0.6,-1.0"],
            "--q needs 3 values",
        ),
        (vec!["problems/three_link.toml"], "reads URDF systems"),
        (
            vec!["tests/data/urdf/ur5_robot.urdf", "--frame", "hand"],
            "system.frame",
        ),
        (vec!["no/such.urdf"], "no/such.urdf"),
    ] {
        let out = dmoc_model(&args);
        assert!(!out.status.success(), "{args:?}");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains(needle), "{args:?}: {e}");
    }
}

/// `dmoc model` on the vendored SO-101 (a link with mass and zero inertia) agrees with
/// Pinocchio; on the mimic gripper it lists the mimic joints; the reader's warnings and a
/// singular mass matrix reach stderr.
#[test]
fn dmoc_model_reads_the_so101_and_the_mimic_gripper() {
    let text =
        std::fs::read_to_string(root().join("tests/data/urdf/pinocchio_reference.json")).unwrap();
    let reference: serde_json::Value = serde_json::from_str(&text).unwrap();
    let robot = &reference["robots"]["so101.urdf"];
    let sample = &robot["samples"][5];
    let q: Vec<String> = sample["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| format!("{:?}", x.as_f64().unwrap()))
        .collect();
    let out = dmoc_model(&[
        "tests/data/urdf/so101.urdf",
        "--q",
        &q.join(","),
        "--frame",
        "gripper_frame_link",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["dof"], 6);
    assert_eq!(v["joints"], robot["joints"]);
    assert_eq!(v["warnings"], serde_json::json!([]));
    let flat = |x: &serde_json::Value| -> Vec<f64> {
        let mut out = Vec::new();
        let mut stack = vec![x];
        while let Some(x) = stack.pop() {
            match x {
                serde_json::Value::Array(a) => stack.extend(a.iter().rev()),
                x => out.push(x.as_f64().unwrap()),
            }
        }
        out
    };
    for (key, want) in [
        ("mass_matrix", &sample["mass_matrix"]),
        ("gravity", &sample["gravity"]),
        ("frame_position", &sample["frames"]["gripper_frame_link"]),
    ] {
        let (got, want) = (flat(&v[key]), flat(want));
        assert_eq!(got.len(), want.len(), "{key}");
        let scale = want.iter().fold(1e-12f64, |a, x| a.max(x.abs()));
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= 1e-12 * scale, "{key}: {g} vs {w}");
        }
    }
    // the text form of the mimic gripper names its mimic joints
    let out = dmoc_model(&["tests/data/urdf/mimic_gripper.urdf", "--q", "0.1,0.2,0.01"]);
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("(3 degrees of freedom)"), "{s}");
    assert!(
        s.contains("mimic           wrist = -0.5 · elbow + 0.3"),
        "{s}"
    );
    assert!(
        s.contains("mimic           finger_thumb = 12.5 · finger_left + -0.1"),
        "{s}"
    );
    // warnings: principal moments against the triangle inequality; a last joint that
    // turns a point mass about its own position (M singular)
    let dir = std::env::temp_dir().join(format!("dmoc-urdf-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("warned.urdf");
    std::fs::write(
        &file,
        r#"<robot name="w"><link name="base"/>
        <link name="a"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.3"/></inertial></link>
        <link name="b"><inertial><mass value="0.2"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
        <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>
        <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint></robot>"#,
    )
    .unwrap();
    let out = dmoc_model(&[file.to_str().unwrap()]);
    assert!(out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("warning: link `a` <inertial>") && e.contains("triangle inequality"),
        "{e}"
    );
    assert!(
        e.contains("warning: the mass matrix is not positive definite") && e.contains("`j2`"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
