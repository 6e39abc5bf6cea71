//! URDF systems against Pinocchio: the mass matrix, the generalized gravity torque `∂V/∂q`
//! and every link frame's position, for the vendored robots (`tests/data/urdf/`) at
//! the 20 random configurations of `pinocchio_reference.json` (written by
//! `scripts/pinocchio_reference.py` from Pinocchio's `crba`, `computeGeneralizedGravity` and
//! `framesForwardKinematics`; for the robots with mimic joints the mass matrix from `rnea`, see
//! the script). Agreement is required to 1e-12 relative (to the largest entry of the
//! reference matrix or vector). The robots: the double pendulum, the UR5 (also with its wrists
//! fixed), the Panda with its gripper (one finger mimics the other) and without, the SO-101
//! (a link with mass and zero inertia), the TriFinger finger (a thin rod, `izz = 0`) and
//! `mimic_gripper.urdf` (three mimic joints, one of them with movable joints below it).

use std::path::Path;

use dmoc::ad::Dual;
use dmoc::mechanics::urdf::{UrdfOptions, UrdfSystem};
use dmoc::mechanics::LagrangianSystem;
use dmoc::urdf::Robot;
use serde_json::Value;

const TOL: f64 = 1e-12;

fn data() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/urdf")
}

fn reference() -> Value {
    let text = std::fs::read_to_string(data().join("pinocchio_reference.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Largest error of `got` against `want` relative to the largest |want| (at least 1e-12, for
/// frames at the origin).
fn rel(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    let scale = want.iter().fold(1e-12f64, |a, x| a.max(x.abs()));
    got.iter()
        .zip(want)
        .fold(0.0f64, |a, (g, w)| a.max((g - w).abs() / scale))
}

/// Largest absolute error.
fn abs(got: &[f64], want: &[f64]) -> f64 {
    got.iter()
        .zip(want)
        .fold(0.0f64, |a, (g, w)| a.max((g - w).abs()))
}

fn check<const N: usize>(file: &str) -> [f64; 3] {
    let all = reference();
    let r = &all["robots"][file];
    let robot = Robot::load(&data().join(file)).unwrap();
    let base = UrdfSystem::new(robot.clone(), &UrdfOptions::default()).unwrap();
    let joints: Vec<String> = r["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j.as_str().unwrap().to_string())
        .collect();
    assert_eq!(base.joint_names(), joints, "{file}: coordinate order");
    assert_eq!(base.dof(), N);
    let samples = r["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 20);
    let frames: Vec<String> = samples[0]["frames"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    let systems: Vec<UrdfSystem> = frames
        .iter()
        .map(|f| {
            let opts = UrdfOptions {
                frame: Some(f.clone()),
                ..Default::default()
            };
            UrdfSystem::new(robot.clone(), &opts).unwrap()
        })
        .collect();
    let p = base.nominal_params().to_vec();
    let mut worst = [0.0f64; 3];
    let mut worst_abs = [0.0f64; 3];
    for s in samples {
        let q: [f64; N] = floats(&s["q"]).try_into().unwrap();
        let m = LagrangianSystem::<N>::mass_matrix(&base, &q, &p);
        let want: Vec<f64> = s["mass_matrix"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(floats)
            .collect();
        let (e, ea) = (rel(m.as_flattened(), &want), abs(m.as_flattened(), &want));
        assert!(
            e < TOL,
            "{file}: mass matrix at q = {q:?}: relative error {e:e}"
        );
        worst[0] = worst[0].max(e);
        worst_abs[0] = worst_abs[0].max(ea);
        // ∂V/∂q by one dual number per coordinate
        let g: Vec<f64> = (0..N)
            .map(|k| {
                let qd: [Dual<f64>; N] =
                    std::array::from_fn(|i| Dual::new(q[i], (i == k) as u8 as f64));
                LagrangianSystem::<N>::potential(&base, &qd, &p).eps
            })
            .collect();
        let (e, ea) = (
            rel(&g, &floats(&s["gravity"])),
            abs(&g, &floats(&s["gravity"])),
        );
        assert!(
            e < TOL,
            "{file}: gravity at q = {q:?}: relative error {e:e}"
        );
        worst[1] = worst[1].max(e);
        worst_abs[1] = worst_abs[1].max(ea);
        // the recursive route of the integrator: M = ∂L_v/∂v and ∂V/∂q = −L_q at rest
        let d = LagrangianSystem::<N>::lagrangian_derivatives(&base, &q, &[0.0; N], &p);
        let (e, ea) = (
            rel(d.m.as_flattened(), &want),
            abs(d.m.as_flattened(), &want),
        );
        assert!(
            e < TOL,
            "{file}: recursive M at q = {q:?}: relative error {e:e}"
        );
        worst[0] = worst[0].max(e);
        worst_abs[0] = worst_abs[0].max(ea);
        let minus_lq: Vec<f64> = d.lq.iter().map(|x| -x).collect();
        let (e, ea) = (
            rel(&minus_lq, &floats(&s["gravity"])),
            abs(&minus_lq, &floats(&s["gravity"])),
        );
        assert!(
            e < TOL,
            "{file}: recursive gravity at q = {q:?}: relative error {e:e}"
        );
        worst[1] = worst[1].max(e);
        worst_abs[1] = worst_abs[1].max(ea);
        for (f, sys) in frames.iter().zip(&systems) {
            let x = sys.frame_position(&q, &p);
            let (e, ea) = (
                rel(&x, &floats(&s["frames"][f])),
                abs(&x, &floats(&s["frames"][f])),
            );
            assert!(
                e < TOL,
                "{file}: frame {f} at q = {q:?}: relative error {e:e}"
            );
            worst[2] = worst[2].max(e);
            worst_abs[2] = worst_abs[2].max(ea);
        }
    }
    eprintln!(
        "{file}: largest differences to Pinocchio {} (relative / absolute): mass matrix {:.1e} / {:.1e} kg m², gravity {:.1e} / {:.1e} N m, frame positions {:.1e} / {:.1e} m ({} frames)",
        all["pinocchio"], worst[0], worst_abs[0], worst[1], worst_abs[1], worst[2], worst_abs[2], frames.len()
    );
    worst
}

#[test]
fn double_pendulum_matches_pinocchio() {
    check::<2>("double_pendulum.urdf");
}

#[test]
fn ur5_matches_pinocchio() {
    check::<6>("ur5_robot.urdf");
}

#[test]
fn ur5_with_fixed_wrists_matches_pinocchio() {
    check::<3>("ur5_arm3.urdf");
}

#[test]
fn panda_with_a_mimic_finger_matches_pinocchio() {
    check::<8>("panda.urdf");
}

#[test]
fn panda_with_fixed_fingers_matches_pinocchio() {
    check::<7>("panda_arm7.urdf");
}

#[test]
fn so101_with_a_point_mass_link_matches_pinocchio() {
    check::<6>("so101.urdf");
}

#[test]
fn trifinger_finger_with_a_thin_rod_matches_pinocchio() {
    check::<3>("finger_edu.urdf");
}

#[test]
fn mimic_gripper_matches_pinocchio() {
    check::<3>("mimic_gripper.urdf");
}
