//! The URDF systems' recursive derivatives (`UrdfSystem::lagrangian_gradient` and
//! `lagrangian_derivatives`) against two independent routes: forward-mode AD of the CRBA mass
//! matrix and the potential (`derivatives_by_ad`, `lagrangian_dq`, `mass_times`), and central
//! finite differences of `L = ½vᵀM(c)v − V(c)`. On every vendored robot (the Panda's and
//! `mimic_gripper.urdf`'s mimic joints, SO-101's point mass, the finger's thin rod included), with parameters moved
//! away from their URDF values, at seeded random states. Over `Dual2` the comparison covers
//! the third derivatives the DMOC Hessian uses; the Panda's whole DMOC Jacobian and Hessian are
//! compared with the AD route's too.

use std::path::Path;

use dmoc::ad::{Dual2, Real};
use dmoc::dmoc::{DmocProblem, OcpSpec};
use dmoc::mechanics::urdf::{FinalVelocity, FrameTask, UrdfOptions, UrdfSystem};
use dmoc::mechanics::{derivatives_by_ad, lagrangian_dq, mass_times, LagDerivs, LagrangianSystem};
use dmoc::nlp::Nlp;
use dmoc::urdf::Robot;
use dmoc::vi::ld_blocks;

/// A small deterministic generator (uniform in [−1, 1)).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn system(file: &str, frame: &str, params: &[&str]) -> UrdfSystem {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/urdf")
        .join(file);
    let opts = UrdfOptions {
        frame: Some(frame.into()),
        payload: 0.7,
        parameters: params.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    };
    UrdfSystem::new(Robot::load(&path).unwrap(), &opts).unwrap()
}

fn lagrangian<const N: usize>(sys: &UrdfSystem, c: &[f64; N], v: &[f64; N], p: &[f64]) -> f64 {
    let m = LagrangianSystem::<N>::mass_matrix(sys, c, p);
    let mut kin = 0.0;
    for i in 0..N {
        for j in 0..N {
            kin += 0.5 * v[i] * m[i][j] * v[j];
        }
    }
    kin - LagrangianSystem::<N>::potential(sys, c, p)
}

/// Largest difference relative to `max(1, |largest reference entry|)`.
fn rel(got: &[f64], want: &[f64]) -> f64 {
    let scale = want.iter().fold(1.0f64, |a, x| a.max(x.abs()));
    got.iter()
        .zip(want)
        .fold(0.0, |a, (g, w)| a.max((g - w).abs() / scale))
}

fn flat<const N: usize>(d: &LagDerivs<N>) -> [Vec<f64>; 5] {
    [
        d.lq.to_vec(),
        d.lv.to_vec(),
        d.lqq.as_flattened().to_vec(),
        d.lqv.as_flattened().to_vec(),
        d.m.as_flattened().to_vec(),
    ]
}

/// Returns the largest relative differences (against AD, against finite differences).
fn check<const N: usize>(file: &str, frame: &str, params: &[&str], seed: u64) -> (f64, f64) {
    let sys = system(file, frame, params);
    assert_eq!(sys.dof(), N);
    let mut rng = Lcg(seed);
    // parameters moved by up to 10 % (the payload to 0.7 kg)
    let p: Vec<f64> = sys
        .nominal_params()
        .iter()
        .map(|&x| x * (1.0 + 0.1 * rng.next()))
        .collect();
    let names = ["L_q", "L_v", "L_qq", "L_qv", "M"];
    let (mut worst_ad, mut worst_fd) = (0.0f64, 0.0f64);
    for _ in 0..5 {
        let c: [f64; N] = std::array::from_fn(|_| 2.5 * rng.next());
        let v: [f64; N] = std::array::from_fn(|_| 2.0 * rng.next());
        let fast = LagrangianSystem::<N>::lagrangian_derivatives(&sys, &c, &v, &p);
        let ad = LagDerivs::from_mech(&derivatives_by_ad(&sys, &c, &p), &v);
        for (k, (a, b)) in flat(&fast).iter().zip(flat(&ad).iter()).enumerate() {
            let e = rel(a, b);
            assert!(e < 1e-11, "{file}: {} differs from AD by {e:e}", names[k]);
            worst_ad = worst_ad.max(e);
        }
        // M against the CRBA in f64
        let m = LagrangianSystem::<N>::mass_matrix(&sys, &c, &p);
        assert!(rel(fast.m.as_flattened(), m.as_flattened()) < 1e-12);
        // finite differences: L_q, L_v from L; L_qq, L_qv from L_q; M from L_v
        let h = 1e-6;
        for k in 0..N {
            let (mut cp, mut cm, mut vp, mut vm) = (c, c, v, v);
            cp[k] += h;
            cm[k] -= h;
            vp[k] += h;
            vm[k] -= h;
            let dl_c = (lagrangian(&sys, &cp, &v, &p) - lagrangian(&sys, &cm, &v, &p)) / (2.0 * h);
            let dl_v = (lagrangian(&sys, &c, &vp, &p) - lagrangian(&sys, &c, &vm, &p)) / (2.0 * h);
            let gp = LagrangianSystem::<N>::lagrangian_gradient(&sys, &cp, &v, &p);
            let gm = LagrangianSystem::<N>::lagrangian_gradient(&sys, &cm, &v, &p);
            let hp = LagrangianSystem::<N>::lagrangian_gradient(&sys, &c, &vp, &p);
            let hm = LagrangianSystem::<N>::lagrangian_gradient(&sys, &c, &vm, &p);
            let scale = fast
                .lq
                .iter()
                .chain(&fast.lv)
                .fold(1.0f64, |a, x| a.max(x.abs()));
            let mut e = ((dl_c - fast.lq[k]).abs()).max((dl_v - fast.lv[k]).abs()) / scale;
            for i in 0..N {
                let s2 = fast
                    .lqq
                    .iter()
                    .chain(&fast.lqv)
                    .chain(&fast.m)
                    .flatten()
                    .fold(1.0f64, |a, x| a.max(x.abs()));
                e = e.max((((gp.0[i] - gm.0[i]) / (2.0 * h)) - fast.lqq[i][k]).abs() / s2);
                e = e.max((((hp.0[i] - hm.0[i]) / (2.0 * h)) - fast.lqv[i][k]).abs() / s2);
                e = e.max((((hp.1[i] - hm.1[i]) / (2.0 * h)) - fast.m[i][k]).abs() / s2);
            }
            assert!(
                e < 1e-6,
                "{file}: finite differences in direction {k}: {e:e}"
            );
            worst_fd = worst_fd.max(e);
        }
        // over second-order duals (what the transcription Hessian evaluates): the recursion
        // against the default route through the CRBA
        let (i, j) = ((seed as usize) % N, (seed as usize + 1) % N);
        let cd: [Dual2; N] = std::array::from_fn(|a| {
            Dual2::seed(c[a], (a == i) as u8 as f64, 0.3 * (a == j) as u8 as f64)
        });
        let vd: [Dual2; N] = std::array::from_fn(|a| {
            Dual2::seed(v[a], 0.5 * (a == j) as u8 as f64, (a == i) as u8 as f64)
        });
        let (lq, lv) = LagrangianSystem::<N>::lagrangian_gradient(&sys, &cd, &vd, &p);
        let (lq0, lv0) = (
            lagrangian_dq(&sys, &cd, &vd, &p),
            mass_times(&sys, &cd, &vd, &p),
        );
        let parts = |x: &[Dual2; N]| -> Vec<f64> {
            x.iter()
                .flat_map(|d| {
                    let (a, b, c, e) = d.parts();
                    [a, b, c, e]
                })
                .collect()
        };
        let e = rel(&parts(&lq), &parts(&lq0)).max(rel(&parts(&lv), &parts(&lv0)));
        assert!(
            e < 1e-11,
            "{file}: over Dual2 the recursion differs by {e:e}"
        );
        worst_ad = worst_ad.max(e);
        // the integrator's blocks are finite
        let a: [f64; N] = std::array::from_fn(|k| c[k] - 0.01 * v[k]);
        let b: [f64; N] = std::array::from_fn(|k| c[k] + 0.01 * v[k]);
        let blk = ld_blocks(&sys, &a, &b, 0.02, &p);
        assert!(blk.d12.iter().all(|x| x.value().is_finite()));
    }
    (worst_ad, worst_fd)
}

#[test]
fn recursive_derivatives_agree_with_ad_and_finite_differences() {
    let cases: [(&str, (f64, f64)); 7] = [
        (
            "double_pendulum.urdf",
            check::<2>(
                "double_pendulum.urdf",
                "link2",
                &["link2.mass", "joint2.origin_z"],
                1,
            ),
        ),
        (
            "ur5_arm3.urdf",
            check::<3>(
                "ur5_arm3.urdf",
                "tool0",
                &["elbow_joint.origin_z", "forearm_link.com_y"],
                2,
            ),
        ),
        (
            "ur5_robot.urdf",
            check::<6>(
                "ur5_robot.urdf",
                "tool0",
                &[
                    "wrist_1_joint.origin_z",
                    "upper_arm_link.mass",
                    "wrist_2_link.com_x",
                ],
                3,
            ),
        ),
        (
            "panda.urdf",
            check::<8>(
                "panda.urdf",
                "panda_hand_tcp",
                &[
                    "panda_link4.mass",
                    "panda_joint5.origin_z",
                    "panda_hand.com_z",
                ],
                4,
            ),
        ),
        (
            // three mimic joints, one with movable joints below it; a fixed joint's origin
            "mimic_gripper.urdf",
            check::<3>(
                "mimic_gripper.urdf",
                "thumb",
                &[
                    "palm_joint.origin_x",
                    "palm.mass",
                    "wrist.origin_z",
                    "left_finger.com_y",
                ],
                5,
            ),
        ),
        (
            // a point-mass link (mass 1e-9, zero inertia) at the frame
            "so101.urdf",
            check::<6>(
                "so101.urdf",
                "gripper_frame_link",
                &["upper_arm_link.mass", "elbow_flex.origin_x"],
                6,
            ),
        ),
        (
            // a thin rod (izz = 0)
            "finger_edu.urdf",
            check::<3>(
                "finger_edu.urdf",
                "finger_tip_link",
                &[
                    "finger_lower_link.mass",
                    "finger_lower_to_tip_joint.origin_z",
                ],
                7,
            ),
        ),
    ];
    for (file, (ad, fd)) in cases {
        println!("{file}: recursion vs AD {ad:.1e}, vs finite differences {fd:.1e}");
    }
}

/// The URDF system through the generic route only: `M` and `V` by the CRBA, every derivative
/// by the default AD methods (what `UrdfSystem` overrides).
struct GenericRoute(UrdfSystem);

impl<const N: usize> LagrangianSystem<N> for GenericRoute {
    fn num_controls(&self) -> usize {
        LagrangianSystem::<N>::num_controls(&self.0)
    }
    fn param_names(&self) -> Vec<String> {
        LagrangianSystem::<N>::param_names(&self.0)
    }
    fn mass_matrix<T: Real>(&self, q: &[T; N], p: &[f64]) -> [[T; N]; N] {
        LagrangianSystem::<N>::mass_matrix(&self.0, q, p)
    }
    fn potential<T: Real>(&self, q: &[T; N], p: &[f64]) -> T {
        LagrangianSystem::<N>::potential(&self.0, q, p)
    }
    fn input_matrix(&self, p: &[f64], b: &mut [f64]) {
        LagrangianSystem::<N>::input_matrix(&self.0, p, b)
    }
}

/// The Panda's DMOC Jacobian and Hessian (frame task at rest, so the terminal block chains
/// `q̇ = M⁻¹p` too) equal those of the generic AD route entry by entry.
#[test]
fn panda_transcription_derivatives_equal_the_ad_route() {
    const N: usize = 7;
    let sys = system(
        "panda_arm7.urdf",
        "panda_hand_tcp",
        &["panda_joint5.origin_y"],
    );
    let generic = GenericRoute(sys.clone());
    let task = FrameTask {
        sys: sys.clone(),
        target: [0.3, 0.35, 0.5],
        velocity: FinalVelocity::Joints(vec![0.0; N]),
    };
    let q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    let goal = [0.6, -0.3, 0.2, -1.9, 0.1, 1.7, 0.785];
    let spec = OcpSpec::from_rest(q0, goal, 0.5, 6, sys.nominal_params().to_vec());
    let mut fast = DmocProblem::new(&sys, &task, spec.clone()).unwrap();
    let mut slow = DmocProblem::new(&generic, &task, spec).unwrap();
    let mut x = vec![0.0; fast.num_variables()];
    fast.initial_point(&mut x);
    let mut rng = Lcg(5);
    for v in x.iter_mut() {
        *v += 0.1 * rng.next();
    }
    let lambda: Vec<f64> = (0..fast.num_constraints()).map(|_| rng.next()).collect();
    let nj = fast.jacobian_structure().rows.len();
    let (mut ja, mut jb) = (vec![0.0; nj], vec![0.0; nj]);
    fast.jacobian_values(&x, &mut ja).unwrap();
    slow.jacobian_values(&x, &mut jb).unwrap();
    let e = rel(&ja, &jb);
    assert!(e < 1e-12, "Jacobian differs from the AD route by {e:e}");
    let nh = fast.hessian_structure().unwrap().rows.len();
    let (mut ha, mut hb) = (vec![0.0; nh], vec![0.0; nh]);
    fast.hessian_values(&x, 0.7, &lambda, &mut ha).unwrap();
    slow.hessian_values(&x, 0.7, &lambda, &mut hb).unwrap();
    let e = rel(&ha, &hb);
    assert!(e < 1e-11, "Hessian differs from the AD route by {e:e}");
    println!("Panda DMOC Hessian: recursion vs AD route {e:.1e}");
}
