//! Robots described in URDF as Lagrangian systems (`[system] kind = "urdf"`).
//!
//! The coordinates `q` are the movable joints in the tree's depth-first order
//! ([`crate::urdf::Robot::movable`]). Fixed joints are merged: every link belongs to the
//! *body* of its nearest movable ancestor joint (or to the fixed base). With the body frames
//! `(R_b(q), o_b(q))` from forward kinematics (`R_child = R_parent R_origin Rot(a, q)` for a
//! revolute joint, `o_child = o_joint + R_joint a q` for a prismatic one), the joint motion
//! axes as twists at the world origin,
//!
//! ```text
//!   S_b = (ω, v) = (z_b, o_b × z_b)   (revolute, z_b = world axis)      S_b = (0, z_b)   (prismatic)
//! ```
//!
//! and the composite spatial inertia `I^c_b` of the subtree of body `b` about the world
//! origin (mass `m`, first moment `h = Σ m c`, rotational inertia `I_O = Σ R I Rᵀ + m(|c|²E −
//! c cᵀ)`; its momentum for a twist is `p = m v + ω × h`, `L = h × v + I_O ω`), the mass
//! matrix is the composite-rigid-body one (CRBA),
//!
//! ```text
//!   M_ij = S_iᵀ I^c_j S_j   for i an ancestor of j or i = j,   M_ij = 0 otherwise,
//!   V(q) = −g · Σ_b h_b(q)                                      (all links and the payload)
//! ```
//!
//! equal to `Σ_links (J_vᵀ m J_v + J_ωᵀ R I Rᵀ J_ω)`. Everything is written over [`Real`].
//!
//! The derivatives the integrator and the transcription need are exact and recursive
//! ([`LagrangianSystem::lagrangian_gradient`]). With body twists `V_b = V_parent + S_b v_b`,
//! body momenta `h_b = I_b V_b` (`(L, p)` as above), their subtree sums `H_j = Σ_{b ⪰ j} h_b`,
//! the subtree mass `m_j` and first moment `c_j`, and the axis rate `Ṡ_j = [V_j, S_j] =
//! (ω × s_ω, ω × s_v − s_ω × v)` (`(ω, v) = V_j`),
//!
//! ```text
//!   L_v,j = S_j · H_j           (the generalized momentum M v)
//!   L_q,j = Ṡ_j · H_j + g · (m_j s_v + s_ω × c_j)
//! ```
//!
//! (`a · b = a_ω·b_L + a_v·b_p`), one pass out and one pass in, `O(N)`. The second
//! derivatives `L_qq`, `L_qv` and `M = ∂L_v/∂v` of one integrator step are `2N` dual-number
//! passes of it ([`LagrangianSystem::lagrangian_derivatives`]); the transcription's Hessian
//! evaluates it over second-order duals. [`super::derivatives_by_ad`] of the CRBA gives the
//! same numbers (tests) and is what this replaced. The input map is `B = I` restricted to the
//! actuated joints (default: all).
//!
//! Parameters (all `f64`, nominal values from the URDF): `payload.mass` (a point mass at the
//! origin of the system's frame, always present, nominal `[system] payload`, default 0) and
//! any of `LINK.mass`, `LINK.com_x|com_y|com_z` (centre of mass in the link frame),
//! `JOINT.origin_x|origin_y|origin_z` (joint origin translation, a link length) asked for.

use std::sync::Arc;

use super::{LagDerivs, LagrangianSystem, Task};
use crate::ad::{Dual, Real};
use crate::urdf::{JointType, Mat3, Robot};

/// What a parameter sets.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Quantity {
    Payload,
    LinkMass(usize),
    /// Link, axis.
    LinkCom(usize, usize),
    /// Joint, axis.
    JointOrigin(usize, usize),
}

/// How a URDF robot becomes a system (the `[system]` keys besides `file`).
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfOptions {
    /// The end-effector link (default: the last link in depth-first order).
    pub frame: Option<String>,
    /// m/s² (default `(0, 0, −9.81)`).
    pub gravity: [f64; 3],
    /// Joints with a torque/force (default: every movable joint).
    pub actuated: Option<Vec<String>>,
    /// Nominal payload mass at the frame origin (kg).
    pub payload: f64,
    /// Parameter names besides `payload.mass` (`LINK.mass`, `JOINT.origin_x`, …).
    pub parameters: Vec<String>,
}

impl Default for UrdfOptions {
    fn default() -> Self {
        UrdfOptions {
            frame: None,
            gravity: [0.0, 0.0, -9.81],
            actuated: None,
            payload: 0.0,
            parameters: Vec::new(),
        }
    }
}

#[derive(Debug)]
struct Body {
    /// The movable joint.
    joint: usize,
    parent: Option<usize>,
    /// Fixed joints from the parent body's frame to the joint's parent link.
    path: Vec<usize>,
}

#[derive(Debug)]
struct Inner {
    robot: Robot,
    bodies: Vec<Body>,
    /// Per link: its body and the fixed joints from the body frame to the link.
    link_body: Vec<(Option<usize>, Vec<usize>)>,
    frame: usize,
    gravity: [f64; 3],
    /// Actuated bodies, one control each.
    inputs: Vec<usize>,
    names: Vec<String>,
    quantities: Vec<Quantity>,
    nominal: Vec<f64>,
    /// Per joint: rotation of its origin.
    joint_rot: Vec<Mat3>,
    /// Per link: inertia about the centre of mass in the link frame (`R_rpy I R_rpyᵀ`).
    link_inertia: Vec<Mat3>,
}

/// A URDF robot as a [`LagrangianSystem`] (cheap to clone: shared).
#[derive(Debug, Clone)]
pub struct UrdfSystem(Arc<Inner>);

fn matmul(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn matvec(a: &Mat3, v: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

const EYE: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `(R, t)` of a frame in another.
type Placement = (Mat3, [f64; 3]);

/// f64 quantities of one parameter vector, per body (body frame = its movable joint's child
/// link frame).
struct Placed<const N: usize> {
    /// The joint frame (at `q = 0`) in the parent body's frame.
    x_rot: [Mat3; N],
    x_pos: [[f64; 3]; N],
    mass: [f64; N],
    /// First moment `Σ m c` in the body frame.
    h: [[f64; 3]; N],
    /// Rotational inertia about the body origin, body frame.
    inertia: [Mat3; N],
    /// The system's frame in its body's frame.
    frame: Placement,
}

/// Body frames and motion axes at `q` (world).
struct Poses<T, const N: usize> {
    rot: [[[T; 3]; 3]; N],
    pos: [[T; 3]; N],
    /// Twist `(ω, v)` of each joint at the world origin.
    w: [[T; 3]; N],
    v: [[T; 3]; N],
}

/// What the recursion of [`UrdfSystem::gradient_at`] needs of a configuration: the joint
/// twists (as in [`Poses`]), each body's world first moment and inertia about the origin.
struct Kinematics<T, const N: usize> {
    w: [[T; 3]; N],
    v: [[T; 3]; N],
    first: [[T; 3]; N],
    inertia: [[[T; 3]; 3]; N],
}

impl<const N: usize> Kinematics<f64, N> {
    /// As constants of the dual numbers.
    fn lift(&self) -> Kinematics<Dual<f64>, N> {
        let l3 = |a: &[[f64; 3]; N]| a.map(|x| x.map(Dual::cst));
        Kinematics {
            w: l3(&self.w),
            v: l3(&self.v),
            first: l3(&self.first),
            inertia: self.inertia.map(|m| m.map(|r| r.map(Dual::cst))),
        }
    }
}

fn cross<T: Real>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot<T: Real>(a: &[T; 3], b: &[T; 3]) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn mul_tf<T: Real>(a: &[[T; 3]; 3], b: &Mat3) -> [[T; 3]; 3] {
    std::array::from_fn(|i| {
        std::array::from_fn(|j| a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j])
    })
}

fn mul_tt<T: Real>(a: &[[T; 3]; 3], b: &[[T; 3]; 3]) -> [[T; 3]; 3] {
    std::array::from_fn(|i| {
        std::array::from_fn(|j| a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j])
    })
}

fn mv_tf<T: Real>(a: &[[T; 3]; 3], v: &[f64; 3]) -> [T; 3] {
    std::array::from_fn(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

fn add3<T: Real>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

impl UrdfSystem {
    /// The system of `robot` (errors name the `[system]` key or the URDF element).
    pub fn new(robot: Robot, opts: &UrdfOptions) -> Result<Self, String> {
        let movable = robot.movable();
        if movable.is_empty() {
            return Err(format!(
                "the robot `{}` has no movable joint (revolute, continuous or prismatic)",
                robot.name
            ));
        }
        let body_of_joint = |j: usize| movable.iter().position(|&m| m == j);
        // every link: walk up to the nearest movable joint
        let link_body: Vec<(Option<usize>, Vec<usize>)> = (0..robot.links.len())
            .map(|l| {
                let mut path = Vec::new();
                let mut cur = l;
                // bounded by the depth of the tree (checked acyclic by the reader)
                while let Some(j) = robot.parent_joint(cur) {
                    if robot.joints[j].kind.is_movable() {
                        path.reverse();
                        return (body_of_joint(j), path);
                    }
                    path.push(j);
                    cur = robot.joints[j].parent;
                }
                path.reverse();
                (None, path)
            })
            .collect();
        let bodies: Vec<Body> = movable
            .iter()
            .map(|&j| {
                let (parent, path) = link_body[robot.joints[j].parent].clone();
                Body {
                    joint: j,
                    parent,
                    path,
                }
            })
            .collect();
        let frame = match &opts.frame {
            Some(name) => robot.link(name).ok_or_else(|| {
                format!(
                    "system.frame = \"{name}\" is not a link of the robot (links: {:?})",
                    robot
                        .links
                        .iter()
                        .map(|l| l.name.as_str())
                        .collect::<Vec<_>>()
                )
            })?,
            None => robot.joints[*robot.order.last().expect("a movable joint")].child,
        };
        let inputs = match &opts.actuated {
            None => (0..movable.len()).collect(),
            Some(names) => {
                if names.is_empty() {
                    return Err("system.actuated: at least one joint is needed".into());
                }
                let mut v = Vec::new();
                for n in names {
                    let b = robot.joint(n).and_then(body_of_joint).ok_or_else(|| {
                        format!(
                            "system.actuated: `{n}` is not a movable joint of the robot (movable: {:?})",
                            movable.iter().map(|&j| robot.joints[j].name.as_str()).collect::<Vec<_>>()
                        )
                    })?;
                    if v.contains(&b) {
                        return Err(format!("system.actuated: `{n}` is listed twice"));
                    }
                    v.push(b);
                }
                v
            }
        };
        let mut names = vec!["payload.mass".to_string()];
        let mut quantities = vec![Quantity::Payload];
        let mut nominal = vec![opts.payload];
        for name in &opts.parameters {
            if names.contains(name) {
                continue;
            }
            let (q, v) = Self::quantity(&robot, name)?;
            names.push(name.clone());
            quantities.push(q);
            nominal.push(v);
        }
        let joint_rot = robot.joints.iter().map(|j| j.origin.rotation()).collect();
        let link_inertia = robot
            .links
            .iter()
            .map(|l| match &l.inertial {
                Some(i) => {
                    let r = i.origin.rotation();
                    let rt: Mat3 = std::array::from_fn(|a| std::array::from_fn(|b| r[b][a]));
                    matmul(&matmul(&r, &i.inertia), &rt)
                }
                None => [[0.0; 3]; 3],
            })
            .collect();
        let sys = UrdfSystem(Arc::new(Inner {
            robot,
            bodies,
            link_body,
            frame,
            gravity: opts.gravity,
            inputs,
            names,
            quantities,
            nominal,
            joint_rot,
            link_inertia,
        }));
        sys.check_masses()?;
        Ok(sys)
    }

    /// Parse a parameter name into the quantity it sets and its URDF value.
    fn quantity(robot: &Robot, name: &str) -> Result<(Quantity, f64), String> {
        let Some((owner, what)) = name.rsplit_once('.') else {
            return Err(format!(
                "parameter `{name}`: expected LINK.mass, LINK.com_x|com_y|com_z, JOINT.origin_x|origin_y|origin_z or payload.mass"
            ));
        };
        let axis = |s: &str| match s {
            "x" => Some(0),
            "y" => Some(1),
            "z" => Some(2),
            _ => None,
        };
        let link = || {
            robot
                .link(owner)
                .ok_or_else(|| format!("parameter `{name}`: `{owner}` is not a link of the robot"))
        };
        let inertial = |l: usize| {
            robot.links[l].inertial.ok_or_else(|| {
                format!("parameter `{name}`: link `{owner}` has no <inertial> to change")
            })
        };
        if what == "mass" {
            let l = link()?;
            return Ok((Quantity::LinkMass(l), inertial(l)?.mass));
        }
        if let Some(a) = what.strip_prefix("com_").and_then(axis) {
            let l = link()?;
            return Ok((Quantity::LinkCom(l, a), inertial(l)?.origin.xyz[a]));
        }
        if let Some(a) = what.strip_prefix("origin_").and_then(axis) {
            let j = robot.joint(owner).ok_or_else(|| {
                format!("parameter `{name}`: `{owner}` is not a joint of the robot")
            })?;
            return Ok((Quantity::JointOrigin(j, a), robot.joints[j].origin.xyz[a]));
        }
        Err(format!(
            "parameter `{name}`: unknown quantity `{what}` (mass, com_x, com_y, com_z for links; origin_x, origin_y, origin_z for joints)"
        ))
    }

    /// Every joint must move some mass.
    fn check_masses(&self) -> Result<(), String> {
        let inner = &*self.0;
        let n = inner.bodies.len();
        let mut moved = vec![0.0; n];
        for (l, (b, _)) in inner.link_body.iter().enumerate() {
            if let (Some(b), Some(i)) = (b, &inner.robot.links[l].inertial) {
                moved[*b] += i.mass;
            }
        }
        for b in (0..n).rev() {
            if let Some(p) = inner.bodies[b].parent {
                moved[p] += moved[b];
            }
        }
        match (0..n).find(|&b| !(moved[b] > 0.0)) {
            Some(b) => {
                let j = &inner.robot.joints[inner.bodies[b].joint];
                Err(format!(
                    "joint `{}` moves no mass: its child link `{}` and everything attached to it have no <inertial> (or mass 0)",
                    j.name, inner.robot.links[j.child].name
                ))
            }
            None => Ok(()),
        }
    }

    /// Degrees of freedom.
    pub fn dof(&self) -> usize {
        self.0.bodies.len()
    }

    /// Names of the movable joints in coordinate order.
    pub fn joint_names(&self) -> Vec<String> {
        self.0
            .bodies
            .iter()
            .map(|b| self.0.robot.joints[b.joint].name.clone())
            .collect()
    }

    /// Nominal parameter values (in the order of the parameter names).
    pub fn nominal_params(&self) -> &[f64] {
        &self.0.nominal
    }

    /// Name of the end-effector link.
    pub fn frame_name(&self) -> &str {
        &self.0.robot.links[self.0.frame].name
    }

    /// The translation of joint `j`'s origin under `p`.
    fn origin_xyz(&self, j: usize, p: &[f64]) -> [f64; 3] {
        let mut xyz = self.0.robot.joints[j].origin.xyz;
        for (k, q) in self.0.quantities.iter().enumerate() {
            if let Quantity::JointOrigin(jj, a) = *q {
                if jj == j {
                    xyz[a] = p[k];
                }
            }
        }
        xyz
    }

    /// Compose the fixed joints of `path` (a placement in the frame the path starts from).
    fn compose(&self, path: &[usize], p: &[f64]) -> Placement {
        let mut r = EYE;
        let mut t = [0.0; 3];
        for &j in path {
            let o = self.origin_xyz(j, p);
            let ro = matvec(&r, &o);
            t = [t[0] + ro[0], t[1] + ro[1], t[2] + ro[2]];
            r = matmul(&r, &self.0.joint_rot[j]);
        }
        (r, t)
    }

    fn placed<const N: usize>(&self, p: &[f64]) -> Placed<N> {
        let inner = &*self.0;
        debug_assert_eq!(N, inner.bodies.len());
        let mut out = Placed {
            x_rot: [EYE; N],
            x_pos: [[0.0; 3]; N],
            mass: [0.0; N],
            h: [[0.0; 3]; N],
            inertia: [[[0.0; 3]; 3]; N],
            frame: (EYE, [0.0; 3]),
        };
        for (b, body) in inner.bodies.iter().enumerate() {
            let (r, t) = self.compose(&body.path, p);
            let o = self.origin_xyz(body.joint, p);
            let ro = matvec(&r, &o);
            out.x_pos[b] = [t[0] + ro[0], t[1] + ro[1], t[2] + ro[2]];
            out.x_rot[b] = matmul(&r, &inner.joint_rot[body.joint]);
        }
        let mut add_mass = |b: usize, m: f64, c: [f64; 3], i_c: &Mat3| {
            out.mass[b] += m;
            let cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
            for a in 0..3 {
                out.h[b][a] += m * c[a];
                for e in 0..3 {
                    let d = if a == e { cc } else { 0.0 };
                    out.inertia[b][a][e] += i_c[a][e] + m * (d - c[a] * c[e]);
                }
            }
        };
        for (l, (body, path)) in inner.link_body.iter().enumerate() {
            let (Some(b), Some(i)) = (body, &inner.robot.links[l].inertial) else {
                continue;
            };
            let (mut m, mut com) = (i.mass, i.origin.xyz);
            for (k, q) in inner.quantities.iter().enumerate() {
                match *q {
                    Quantity::LinkMass(ll) if ll == l => m = p[k],
                    Quantity::LinkCom(ll, a) if ll == l => com[a] = p[k],
                    _ => {}
                }
            }
            let (r, t) = self.compose(path, p);
            let c = matvec(&r, &com);
            let c = [t[0] + c[0], t[1] + c[1], t[2] + c[2]];
            let rt: Mat3 = std::array::from_fn(|a| std::array::from_fn(|e| r[e][a]));
            // the inertia scales with the mass when the mass is a parameter
            let scale = if i.mass > 0.0 { m / i.mass } else { 0.0 };
            let mut ic = matmul(&matmul(&r, &inner.link_inertia[l]), &rt);
            ic.iter_mut().flatten().for_each(|x| *x *= scale);
            add_mass(*b, m, c, &ic);
        }
        let (fb, fpath) = &inner.link_body[inner.frame];
        out.frame = self.compose(fpath, p);
        if let Some(b) = fb {
            add_mass(*b, p[0], out.frame.1, &[[0.0; 3]; 3]);
        }
        out
    }

    fn poses<T: Real, const N: usize>(&self, pl: &Placed<N>, q: &[T; N]) -> Poses<T, N> {
        let inner = &*self.0;
        let z = T::zero();
        let mut out = Poses {
            rot: [[[z; 3]; 3]; N],
            pos: [[z; 3]; N],
            w: [[z; 3]; N],
            v: [[z; 3]; N],
        };
        for (b, body) in inner.bodies.iter().enumerate() {
            let (rj, oj) = match body.parent {
                Some(pb) => (
                    mul_tf(&out.rot[pb], &pl.x_rot[b]),
                    add3(&out.pos[pb], &mv_tf(&out.rot[pb], &pl.x_pos[b])),
                ),
                None => (pl.x_rot[b].map(|r| r.map(T::cst)), pl.x_pos[b].map(T::cst)),
            };
            let joint = &inner.robot.joints[body.joint];
            let a = joint.axis;
            let zw = mv_tf(&rj, &a);
            match joint.kind {
                JointType::Prismatic => {
                    out.rot[b] = rj;
                    out.pos[b] = [
                        oj[0] + zw[0] * q[b],
                        oj[1] + zw[1] * q[b],
                        oj[2] + zw[2] * q[b],
                    ];
                    out.w[b] = [z; 3];
                    out.v[b] = zw;
                }
                _ => {
                    // Rodrigues: Rot = c E + s [a]× + (1 − c) a aᵀ
                    let (s, c) = q[b].sin_cos();
                    let one_c = T::one() - c;
                    let kx = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]];
                    let rot: [[T; 3]; 3] = std::array::from_fn(|i| {
                        std::array::from_fn(|j| {
                            let e = if i == j { c } else { z };
                            e + s * kx[i][j] + one_c * (a[i] * a[j])
                        })
                    });
                    out.rot[b] = mul_tt(&rj, &rot);
                    out.pos[b] = oj;
                    out.w[b] = zw;
                    out.v[b] = cross(&oj, &zw);
                }
            }
        }
        out
    }

    /// World mass, first moment and inertia about the origin of each body at `q`.
    #[allow(clippy::type_complexity)]
    fn world_inertias<T: Real, const N: usize>(
        pl: &Placed<N>,
        ps: &Poses<T, N>,
    ) -> ([[T; 3]; N], [[[T; 3]; 3]; N]) {
        let z = T::zero();
        let mut h = [[z; 3]; N];
        let mut inertia = [[[z; 3]; 3]; N];
        for b in 0..N {
            let (r, o, m) = (&ps.rot[b], &ps.pos[b], pl.mass[b]);
            let hp = mv_tf(r, &pl.h[b]);
            h[b] = [o[0] * m + hp[0], o[1] * m + hp[1], o[2] * m + hp[2]];
            // R I Rᵀ + m(|o|²E − o oᵀ) + 2(o·h')E − o h'ᵀ − h' oᵀ
            let ri = mul_tf(r, &pl.inertia[b]);
            let oo = dot(o, o);
            let oh = dot(o, &hp);
            for i in 0..3 {
                for j in 0..3 {
                    let mut x = z;
                    for k in 0..3 {
                        x += ri[i][k] * r[j][k];
                    }
                    let d = if i == j { oo * m + oh * 2.0 } else { z };
                    inertia[b][i][j] = x + d - o[i] * o[j] * m - o[i] * hp[j] - hp[i] * o[j];
                }
            }
        }
        (h, inertia)
    }

    /// Position of the system's frame origin (world) at `q`.
    pub fn frame_position<T: Real, const N: usize>(&self, q: &[T; N], p: &[f64]) -> [T; 3] {
        let pl = self.placed::<N>(p);
        let ps = self.poses(&pl, q);
        self.frame_point(&pl, &ps)
    }

    fn frame_point<T: Real, const N: usize>(&self, pl: &Placed<N>, ps: &Poses<T, N>) -> [T; 3] {
        match self.0.link_body[self.0.frame].0 {
            Some(b) => add3(&ps.pos[b], &mv_tf(&ps.rot[b], &pl.frame.1)),
            None => pl.frame.1.map(T::cst),
        }
    }

    /// Position and velocity of the frame origin at `(q, q̇)`: `ẋ = Σ_a (v_a + ω_a × x) q̇_a`
    /// over the joints that move the frame.
    pub fn frame_motion<T: Real, const N: usize>(
        &self,
        q: &[T; N],
        qdot: &[T; N],
        p: &[f64],
    ) -> ([T; 3], [T; 3]) {
        let pl = self.placed::<N>(p);
        let ps = self.poses(&pl, q);
        let x = self.frame_point(&pl, &ps);
        let mut xd = [T::zero(); 3];
        let mut cur = self.0.link_body[self.0.frame].0;
        // bounded: one step per ancestor body
        while let Some(a) = cur {
            let t = add3(&ps.v[a], &cross(&ps.w[a], &x));
            for i in 0..3 {
                xd[i] += t[i] * qdot[a];
            }
            cur = self.0.bodies[a].parent;
        }
        (x, xd)
    }
}

impl UrdfSystem {
    /// `(L_q, L_v)` at `(c, v)` by one recursion over the bodies (module docs: body twists
    /// outwards, momenta summed inwards), for the bodies placed by `pl`.
    fn gradient_at<T: Real, const N: usize>(
        &self,
        pl: &Placed<N>,
        c: &[T; N],
        v: &[T; N],
    ) -> ([T; N], [T; N]) {
        self.gradient_with(pl, &self.kinematics(pl, c), v)
    }

    /// The configuration-dependent part of [`Self::gradient_at`].
    fn kinematics<T: Real, const N: usize>(&self, pl: &Placed<N>, c: &[T; N]) -> Kinematics<T, N> {
        let ps = self.poses(pl, c);
        let (first, inertia) = Self::world_inertias(pl, &ps);
        Kinematics {
            w: ps.w,
            v: ps.v,
            first,
            inertia,
        }
    }

    /// [`Self::gradient_at`] from the kinematics at `c`.
    fn gradient_with<T: Real, const N: usize>(
        &self,
        pl: &Placed<N>,
        kin: &Kinematics<T, N>,
        v: &[T; N],
    ) -> ([T; N], [T; N]) {
        let bodies = &self.0.bodies;
        let ps = kin;
        let (mut first, inertia) = (kin.first, &kin.inertia);
        let z = T::zero();
        // twists V_b = V_parent + S_b v_b (angular, linear at the world origin)
        let mut om = [[z; 3]; N];
        let mut vel = [[z; 3]; N];
        for b in 0..N {
            let (mut o, mut l) = match bodies[b].parent {
                Some(pb) => (om[pb], vel[pb]),
                None => ([z; 3], [z; 3]),
            };
            for i in 0..3 {
                o[i] += ps.w[b][i] * v[b];
                l[i] += ps.v[b][i] * v[b];
            }
            om[b] = o;
            vel[b] = l;
        }
        // momenta (angular about the origin, linear), then summed over subtrees
        let mut ang = [[z; 3]; N];
        let mut lin = [[z; 3]; N];
        for b in 0..N {
            let hxv = cross(&first[b], &vel[b]);
            let wxh = cross(&om[b], &first[b]);
            let (w, m) = (&om[b], pl.mass[b]);
            for i in 0..3 {
                let iw =
                    inertia[b][i][0] * w[0] + inertia[b][i][1] * w[1] + inertia[b][i][2] * w[2];
                ang[b][i] = hxv[i] + iw;
                lin[b][i] = vel[b][i] * m + wxh[i];
            }
        }
        let mut mass = pl.mass;
        for b in (0..N).rev() {
            if let Some(pb) = bodies[b].parent {
                mass[pb] += mass[b];
                for i in 0..3 {
                    let (a, l, f) = (ang[b][i], lin[b][i], first[b][i]);
                    ang[pb][i] += a;
                    lin[pb][i] += l;
                    first[pb][i] += f;
                }
            }
        }
        let g = self.0.gravity;
        let mut lq = [z; N];
        let mut lv = [z; N];
        for j in 0..N {
            let (sw, sv) = (&ps.w[j], &ps.v[j]);
            lv[j] = dot(sw, &ang[j]) + dot(sv, &lin[j]);
            // Ṡ_j = [V_j, S_j] = (ω × s_ω, ω × s_v − s_ω × v)
            let dw = cross(&om[j], sw);
            let a = cross(&om[j], sv);
            let b = cross(sw, &vel[j]);
            let dv = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
            let dkin = dot(&ang[j], &dw) + dot(&lin[j], &dv);
            // ∂V/∂q_j = −g · (m_j s_v + s_ω × h_j) over the subtree of j
            let wh = cross(sw, &first[j]);
            let mut dpot = z;
            for i in 0..3 {
                dpot -= (sv[i] * mass[j] + wh[i]) * g[i];
            }
            lq[j] = dkin - dpot;
        }
        (lq, lv)
    }
}

impl<const N: usize> LagrangianSystem<N> for UrdfSystem {
    fn num_controls(&self) -> usize {
        self.0.inputs.len()
    }

    fn param_names(&self) -> Vec<String> {
        self.0.names.clone()
    }

    fn mass_matrix<T: Real>(&self, q: &[T; N], p: &[f64]) -> [[T; N]; N] {
        let pl = self.placed::<N>(p);
        let ps = self.poses(&pl, q);
        let (mut h, mut inertia) = Self::world_inertias(&pl, &ps);
        let mut mass = pl.mass;
        for b in (0..N).rev() {
            if let Some(pb) = self.0.bodies[b].parent {
                mass[pb] += mass[b];
                for i in 0..3 {
                    let hb = h[b][i];
                    h[pb][i] += hb;
                    for j in 0..3 {
                        let x = inertia[b][i][j];
                        inertia[pb][i][j] += x;
                    }
                }
            }
        }
        let mut m = [[T::zero(); N]; N];
        for b in 0..N {
            let (w, v) = (&ps.w[b], &ps.v[b]);
            // momentum of the composite body b moving with S_b
            let wxh = cross(w, &h[b]);
            let lin = [
                v[0] * mass[b] + wxh[0],
                v[1] * mass[b] + wxh[1],
                v[2] * mass[b] + wxh[2],
            ];
            let hxv = cross(&h[b], v);
            let ang: [T; 3] = std::array::from_fn(|i| {
                hxv[i] + inertia[b][i][0] * w[0] + inertia[b][i][1] * w[1] + inertia[b][i][2] * w[2]
            });
            let mut cur = Some(b);
            // bounded: one step per ancestor
            while let Some(a) = cur {
                let x = dot(&ps.w[a], &ang) + dot(&ps.v[a], &lin);
                m[a][b] = x;
                m[b][a] = x;
                cur = self.0.bodies[a].parent;
            }
        }
        m
    }

    fn potential<T: Real>(&self, q: &[T; N], p: &[f64]) -> T {
        let pl = self.placed::<N>(p);
        let ps = self.poses(&pl, q);
        let g = self.0.gravity;
        let mut v = T::zero();
        for b in 0..N {
            let hp = mv_tf(&ps.rot[b], &pl.h[b]);
            for i in 0..3 {
                v -= (ps.pos[b][i] * pl.mass[b] + hp[i]) * g[i];
            }
        }
        v
    }

    fn input_matrix(&self, _p: &[f64], b: &mut [f64]) {
        let m = self.0.inputs.len();
        b.iter_mut().for_each(|x| *x = 0.0);
        for (c, &body) in self.0.inputs.iter().enumerate() {
            b[body * m + c] = 1.0;
        }
    }

    /// The recursion of [`UrdfSystem::gradient_at`] (exact first derivatives of `L`).
    fn lagrangian_gradient<T: Real>(&self, c: &[T; N], v: &[T; N], p: &[f64]) -> ([T; N], [T; N]) {
        self.gradient_at(&self.placed::<N>(p), c, v)
    }

    /// `L_qq`, `L_qv` and `M = ∂L_v/∂v` by one dual pass of the recursion per coordinate
    /// and per velocity (`2N` passes, the bodies placed once, the velocity passes on the
    /// kinematics at `c`).
    fn lagrangian_derivatives(&self, c: &[f64; N], v: &[f64; N], p: &[f64]) -> LagDerivs<N> {
        let pl = self.placed::<N>(p);
        let mut d = LagDerivs::zero();
        let cst: [Dual<f64>; N] = std::array::from_fn(|i| Dual::cst(c[i]));
        let vst: [Dual<f64>; N] = std::array::from_fn(|i| Dual::cst(v[i]));
        for k in 0..N {
            let mut cd = cst;
            cd[k].eps = 1.0;
            let (lq, lv) = self.gradient_at(&pl, &cd, &vst);
            for i in 0..N {
                d.lqq[i][k] = lq[i].eps;
            }
            if k == 0 {
                d.lq = lq.map(|x| x.re);
                d.lv = lv.map(|x| x.re);
            }
        }
        // the velocity passes share the kinematics at c
        let kin = self.kinematics(&pl, c).lift();
        for k in 0..N {
            let mut vd = vst;
            vd[k].eps = 1.0;
            let (lq, lv) = self.gradient_with(&pl, &kin, &vd);
            for i in 0..N {
                d.lqv[i][k] = lq[i].eps;
                d.m[i][k] = lv[i].eps;
            }
        }
        // symmetric to rounding already; make it exactly so
        for i in 0..N {
            for k in 0..i {
                let (a, b) = (
                    0.5 * (d.lqq[i][k] + d.lqq[k][i]),
                    0.5 * (d.m[i][k] + d.m[k][i]),
                );
                (d.lqq[i][k], d.lqq[k][i], d.m[i][k], d.m[k][i]) = (a, a, b, b);
            }
        }
        d
    }
}

/// What `dmoc model` prints: the model at one state `(q, q̇)` and the nominal parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelSummary {
    pub robot: String,
    pub dof: usize,
    /// Movable joints in coordinate order.
    pub joints: Vec<String>,
    pub q: Vec<f64>,
    pub qdot: Vec<f64>,
    /// `M(q)`, `n × n` rows.
    pub mass_matrix: Vec<Vec<f64>>,
    /// `∂V/∂q`, the generalized gravity torque (N m or N).
    pub gravity: Vec<f64>,
    pub frame: String,
    /// The frame origin in the world (m).
    pub frame_position: [f64; 3],
    /// Its velocity at `q̇` (m/s).
    pub frame_velocity: [f64; 3],
}

impl UrdfSystem {
    /// [`ModelSummary`] at `(q, q̇)` with the nominal parameters (`N` = [`Self::dof`]).
    pub fn summary<const N: usize>(&self, q: &[f64; N], qdot: &[f64; N]) -> ModelSummary {
        let p = self.nominal_params();
        let m = LagrangianSystem::<N>::mass_matrix(self, q, p);
        let gravity = (0..N)
            .map(|k| {
                let qd: [Dual<f64>; N] =
                    std::array::from_fn(|i| Dual::new(q[i], if i == k { 1.0 } else { 0.0 }));
                LagrangianSystem::<N>::potential(self, &qd, p).eps
            })
            .collect();
        let (x, xd) = self.frame_motion(q, qdot, p);
        ModelSummary {
            robot: self.0.robot.name.clone(),
            dof: N,
            joints: self.joint_names(),
            q: q.to_vec(),
            qdot: qdot.to_vec(),
            mass_matrix: m.iter().map(|r| r.to_vec()).collect(),
            gravity,
            frame: self.frame_name().to_string(),
            frame_position: x,
            frame_velocity: xd,
        }
    }
}

/// The velocity part of a [`FrameTask`].
#[derive(Debug, Clone, PartialEq)]
pub enum FinalVelocity {
    /// The frame's velocity (m/s).
    Frame([f64; 3]),
    /// Every joint velocity (`qdot_final`).
    Joints(Vec<f64>),
}

/// Task: the system's frame at `target` at `t_f`, `r = (x − target, ẋ − target_velocity)`
/// or `r = (x − target, q̇ − q̇_final)`.
#[derive(Debug, Clone)]
pub struct FrameTask {
    pub sys: UrdfSystem,
    pub target: [f64; 3],
    pub velocity: FinalVelocity,
}

impl<const N: usize> Task<N> for FrameTask {
    fn dim(&self) -> usize {
        3 + match &self.velocity {
            FinalVelocity::Frame(_) => 3,
            FinalVelocity::Joints(v) => v.len(),
        }
    }

    fn component_names(&self) -> Vec<String> {
        let mut n: Vec<String> = ["x", "y", "z"].iter().map(|s| s.to_string()).collect();
        match &self.velocity {
            FinalVelocity::Frame(_) => n.extend(["vx", "vy", "vz"].iter().map(|s| s.to_string())),
            FinalVelocity::Joints(_) => {
                n.extend(self.sys.joint_names().iter().map(|j| format!("{j}_dot")))
            }
        }
        n
    }

    fn residual<T: Real>(&self, q: &[T; N], qdot: &[T; N], p: &[f64], out: &mut [T]) {
        let (x, xd) = self.sys.frame_motion(q, qdot, p);
        for i in 0..3 {
            out[i] = x[i] - self.target[i];
        }
        match &self.velocity {
            FinalVelocity::Frame(v) => {
                for i in 0..3 {
                    out[3 + i] = xd[i] - v[i];
                }
            }
            FinalVelocity::Joints(v) => {
                for i in 0..N {
                    out[3 + i] = qdot[i] - v[i];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mechanics::derivatives_by_ad;

    /// A planar two-link arm in URDF: links of length `l` along x, rotating about y, masses
    /// as point-like rods; compared with the closed form.
    fn two_link() -> Robot {
        Robot::parse(
            r#"<robot name="arm">
  <link name="world"/>
  <link name="l1"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="0.0833333333333333" iyz="0" izz="0.0833333333333333"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="0.0833333333333333" iyz="0" izz="0.0833333333333333"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="continuous"><parent link="world"/><child link="l1"/><axis xyz="0 -1 0"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="1 0 0"/><axis xyz="0 -1 0"/></joint>
  <joint name="t" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="1 0 0"/></joint>
</robot>"#,
        )
        .unwrap()
    }

    #[test]
    fn the_planar_arm_has_the_textbook_mass_matrix() {
        let opts = UrdfOptions {
            frame: Some("tip".into()),
            parameters: vec!["j2.origin_x".into(), "l2.mass".into()],
            ..Default::default()
        };
        let sys = UrdfSystem::new(two_link(), &opts).unwrap();
        assert_eq!(sys.joint_names(), ["j1", "j2"]);
        assert_eq!(sys.nominal_params(), &[0.0, 1.0, 1.0]);
        let p = sys.nominal_params().to_vec();
        let i = 1.0 / 12.0;
        for q in [[0.3, -0.8], [1.9, 0.4]] {
            let m = LagrangianSystem::<2>::mass_matrix(&sys, &q, &p);
            // relative angle; rod of length 1, com at 0.5
            let c2 = q[1].cos();
            let m11 = 2.0 * i + 0.25 + 1.0 + 0.25 + c2;
            let m12 = i + 0.25 + 0.5 * c2;
            let m22 = i + 0.25;
            for (a, b) in [
                (m[0][0], m11),
                (m[0][1], m12),
                (m[1][0], m12),
                (m[1][1], m22),
            ] {
                assert!((a - b).abs() < 1e-14, "{a} vs {b}");
            }
            // axis −y: positive q lifts the arm (x → +z)
            let v = LagrangianSystem::<2>::potential(&sys, &q, &p);
            let want = 9.81 * (0.5 * q[0].sin() + q[0].sin() + 0.5 * (q[0] + q[1]).sin());
            assert!((v - want).abs() < 1e-13, "{v} vs {want}");
            let x = sys.frame_position(&q, &p);
            assert!((x[0] - (q[0].cos() + (q[0] + q[1]).cos())).abs() < 1e-15);
            assert!((x[2] - (q[0].sin() + (q[0] + q[1]).sin())).abs() < 1e-15);
        }
        // a payload at the tip and a longer second link
        let mut p2 = p.clone();
        p2[0] = 0.5;
        p2[1] = 1.2;
        let q = [0.0, 0.0];
        let m = LagrangianSystem::<2>::mass_matrix(&sys, &q, &p2);
        let m11 = 2.0 * i + 0.25 + (1.2f64 + 0.5).powi(2) + 0.5 * 2.2f64.powi(2);
        assert!((m[0][0] - m11).abs() < 1e-13, "{} vs {m11}", m[0][0]);
        let x = sys.frame_position(&q, &p2);
        assert!((x[0] - 2.2).abs() < 1e-15);
    }

    #[test]
    fn frame_velocity_is_the_derivative_of_the_position() {
        let sys = UrdfSystem::new(two_link(), &UrdfOptions::default()).unwrap();
        let p = sys.nominal_params().to_vec();
        let (q, qd) = ([0.4, -1.1], [0.7, 0.2]);
        let (_, v) = sys.frame_motion(&q, &qd, &p);
        let qdual: [Dual<f64>; 2] = std::array::from_fn(|i| Dual::new(q[i], qd[i]));
        let x = sys.frame_position(&qdual, &p);
        for i in 0..3 {
            assert!((v[i] - x[i].eps).abs() < 1e-14);
        }
    }

    #[test]
    fn ad_derivatives_match_finite_differences() {
        let sys = UrdfSystem::new(two_link(), &UrdfOptions::default()).unwrap();
        let p = sys.nominal_params().to_vec();
        let q = [0.4, -1.1];
        let d = derivatives_by_ad(&sys, &q, &p);
        let h = 1e-6;
        for k in 0..2 {
            let (mut qp, mut qm) = (q, q);
            qp[k] += h;
            qm[k] -= h;
            let mp = LagrangianSystem::<2>::mass_matrix(&sys, &qp, &p);
            let mm = LagrangianSystem::<2>::mass_matrix(&sys, &qm, &p);
            for i in 0..2 {
                for j in 0..2 {
                    let fd = (mp[i][j] - mm[i][j]) / (2.0 * h);
                    assert!((d.dm[k][i][j] - fd).abs() < 1e-8);
                }
            }
            let vp = LagrangianSystem::<2>::potential(&sys, &qp, &p);
            let vm = LagrangianSystem::<2>::potential(&sys, &qm, &p);
            assert!((d.dv[k] - (vp - vm) / (2.0 * h)).abs() < 1e-7);
        }
    }

    #[test]
    fn bad_options_are_errors_naming_them() {
        let e = |opts: UrdfOptions| UrdfSystem::new(two_link(), &opts).unwrap_err();
        let s = e(UrdfOptions {
            frame: Some("hand".into()),
            ..Default::default()
        });
        assert!(s.contains("system.frame") && s.contains("hand"), "{s}");
        let s = e(UrdfOptions {
            parameters: vec!["l9.mass".into()],
            ..Default::default()
        });
        assert!(s.contains("`l9` is not a link"), "{s}");
        let s = e(UrdfOptions {
            parameters: vec!["j9.origin_x".into()],
            ..Default::default()
        });
        assert!(s.contains("`j9` is not a joint"), "{s}");
        let s = e(UrdfOptions {
            parameters: vec!["l1.colour".into()],
            ..Default::default()
        });
        assert!(s.contains("unknown quantity `colour`"), "{s}");
        let s = e(UrdfOptions {
            parameters: vec!["tip.mass".into()],
            ..Default::default()
        });
        assert!(s.contains("no <inertial>"), "{s}");
        let s = e(UrdfOptions {
            actuated: Some(vec!["t".into()]),
            ..Default::default()
        });
        assert!(s.contains("system.actuated") && s.contains("`t`"), "{s}");
        // a joint that moves nothing
        let mut r = two_link();
        r.links[2].inertial = None;
        let s = UrdfSystem::new(r, &UrdfOptions::default()).unwrap_err();
        assert!(s.contains("joint `j2` moves no mass"), "{s}");
    }

    #[test]
    fn actuated_joints_select_columns() {
        let sys = UrdfSystem::new(
            two_link(),
            &UrdfOptions {
                actuated: Some(vec!["j2".into()]),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(LagrangianSystem::<2>::num_controls(&sys), 1);
        let mut b = [9.0; 2];
        LagrangianSystem::<2>::input_matrix(&sys, &[0.0], &mut b);
        assert_eq!(b, [0.0, 1.0]);
    }
}
