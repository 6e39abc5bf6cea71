//! Robots described in URDF as Lagrangian systems (`[system] kind = "urdf"`).
//!
//! The coordinates `q` are the movable joints that mimic no other, in the tree's depth-first
//! order ([`crate::urdf::Robot::coordinates`]). Fixed joints are merged: every link belongs to
//! the *body* of its nearest movable ancestor joint (or to the fixed base); the links of a
//! body are lumped into one mass, first moment and inertia once, when the system is built
//! (so an evaluation costs `O(bodies)` however many fixed links there are; a
//! `JOINT.origin_*` parameter of a fixed joint translates the lump below it, `Group`).
//!
//! Mimic joints (`q_b = a q_k + b`, [`crate::urdf::Mimic`]) are bodies but no coordinates:
//! with the bodies' values `q_b = G q + o` (`G` the coupling Jacobian, one entry `a` or `1`
//! per row) everything below is computed for the bodies and reduced, `M = Gᵀ M_b G`,
//! `∂V/∂q = Gᵀ ∂V/∂q_b`, `L_q = Gᵀ L_q,b`, `L_v = Gᵀ L_v,b` (the Lagrangian is `L_b(Gq + o,
//! Gv)`), and the body rates are `v_b = a v_k` in the twists. With the body frames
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
//!
//! Building the system is linear in the links and joints (one depth-first pass places every
//! link in its body and lumps the masses).

use std::sync::Arc;

use super::{LagDerivs, LagrangianSystem, SystemError, Task};
use crate::ad::{Dual, Real};
use crate::urdf::{axis_rotation, JointType, Mat3, Robot};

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
    /// Joints held fixed at a value (rad or m; [`crate::urdf::Robot::lock`]).
    pub locked: Vec<(String, f64)>,
}

impl Default for UrdfOptions {
    fn default() -> Self {
        UrdfOptions {
            frame: None,
            gravity: [0.0, 0.0, -9.81],
            actuated: None,
            payload: 0.0,
            parameters: Vec::new(),
            locked: Vec::new(),
        }
    }
}

/// Most moving bodies (coordinates plus mimic joints) of a robot with mimic joints. Their
/// per-body work arrays have this fixed length (on the stack: nothing is allocated per
/// evaluation); robots without mimic joints use arrays of exactly `N`.
pub const MAX_BODIES: usize = 32;

#[derive(Debug)]
struct Body {
    /// The movable joint.
    joint: usize,
    parent: Option<usize>,
    /// The coordinate that moves it: `q_b = q[coord]`, or `a q[coord] + b` for a mimic joint
    /// with `mimic = Some((a, b))`.
    coord: usize,
    mimic: Option<(f64, f64)>,
}

/// Links rigidly attached to one body (or to the base) that move together when a parameter
/// `JOINT.origin_*` of a fixed joint changes: such a parameter translates everything below
/// its joint (in the same body) by `R_parent e_axis (p_k − p_k,nominal)`, `R_parent` the
/// rotation of the joint's parent link in the body frame. A group's shift is the sum over
/// the parameterized fixed joints above it, `d = Σ dir (p_k − nominal_k)`.
#[derive(Debug)]
struct Group {
    body: Option<usize>,
    /// `(parameter index, direction in the body frame)`.
    shifts: Vec<(usize, [f64; 3])>,
    /// Its links without a mass or centre-of-mass parameter, lumped at the URDF values:
    /// mass, first moment `Σ m c` and rotational inertia about the body origin (body frame).
    mass: f64,
    h: [f64; 3],
    inertia: Mat3,
}

/// A link with a `LINK.mass` or `LINK.com_*` parameter, added on its own.
#[derive(Debug)]
struct ParamLink {
    link: usize,
    group: usize,
    /// The link frame in the body frame (URDF values).
    place: Placement,
    /// `R I_c Rᵀ` in the body frame at the URDF mass.
    inertia: Mat3,
}

#[derive(Debug)]
struct Inner {
    robot: Robot,
    /// Every movable joint (mimic joints too), depth-first.
    bodies: Vec<Body>,
    /// The joint of each coordinate.
    coords: Vec<usize>,
    /// Per link: its body (`None`: the fixed base), its group and its placement in the body
    /// frame at the URDF values.
    link_body: Vec<Option<usize>>,
    link_group: Vec<usize>,
    link_place: Vec<Placement>,
    groups: Vec<Group>,
    param_links: Vec<ParamLink>,
    frame: usize,
    gravity: [f64; 3],
    /// Actuated coordinates, one control each.
    inputs: Vec<usize>,
    names: Vec<String>,
    quantities: Vec<Quantity>,
    nominal: Vec<f64>,
    /// Per joint: rotation of its origin.
    joint_rot: Vec<Mat3>,
}

/// The limits a URDF gives a robot's coordinates and controls ([`UrdfSystem::limits`]).
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfLimits {
    /// Lower position limit of every coordinate (rad or m; `−∞`: none).
    pub q_lower: Vec<f64>,
    /// Upper position limit of every coordinate (rad or m; `∞`: none).
    pub q_upper: Vec<f64>,
    /// Velocity limit of every coordinate (rad/s or m/s; `∞`: none).
    pub qdot_max: Vec<f64>,
    /// Effort limit of every control (N m or N; `∞`: none).
    pub effort: Vec<f64>,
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

fn transpose(a: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]))
}

const EYE: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `(R, t)` of a frame in another.
type Placement = (Mat3, [f64; 3]);

/// f64 quantities of one parameter vector, per body (body frame = its movable joint's child
/// link frame); `B ≥` the number of bodies, the entries past it unused.
struct Placed<const B: usize> {
    /// The joint frame (at `q = 0`) in the parent body's frame.
    x_rot: [Mat3; B],
    x_pos: [[f64; 3]; B],
    mass: [f64; B],
    /// First moment `Σ m c` in the body frame.
    h: [[f64; 3]; B],
    /// Rotational inertia about the body origin, body frame.
    inertia: [Mat3; B],
    /// The system's frame in its body's frame.
    frame: Placement,
}

/// Body frames and motion axes at `q` (world).
struct Poses<T, const B: usize> {
    rot: [[[T; 3]; 3]; B],
    pos: [[T; 3]; B],
    /// Twist `(ω, v)` of each joint at the world origin.
    w: [[T; 3]; B],
    v: [[T; 3]; B],
}

/// What the recursion of [`UrdfSystem::gradient_at`] needs of a configuration: the joint
/// twists (as in [`Poses`]), each body's world first moment and inertia about the origin.
struct Kinematics<T, const B: usize> {
    w: [[T; 3]; B],
    v: [[T; 3]; B],
    first: [[T; 3]; B],
    inertia: [[[T; 3]; 3]; B],
}

impl<const B: usize> Kinematics<f64, B> {
    /// As constants of the dual numbers.
    fn lift(&self) -> Kinematics<Dual<f64>, B> {
        let l3 = |a: &[[f64; 3]; B]| a.map(|x| x.map(Dual::cst));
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

/// `x` as `Display` writes it where that is short, else in exponent form (`1e-300`, not 300
/// digits).
fn short(x: f64) -> String {
    if x == 0.0 || (1e-4..1e6).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Add a mass `m` at `c` with rotational inertia `i_c` about `c` to `(mass, h, inertia)`
/// (about the origin: `I_c + m(|c|²E − c cᵀ)`).
fn add_point(
    (mass, h, inertia): (&mut f64, &mut [f64; 3], &mut Mat3),
    m: f64,
    c: [f64; 3],
    i_c: &Mat3,
) {
    *mass += m;
    let cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
    for a in 0..3 {
        h[a] += m * c[a];
        for e in 0..3 {
            let d = if a == e { cc } else { 0.0 };
            inertia[a][e] += i_c[a][e] + m * (d - c[a] * c[e]);
        }
    }
}

/// `$self.$f::<T.., N, B>(args)` with the body capacity `B = N` without mimic joints, else
/// [`MAX_BODIES`].
macro_rules! by_bodies {
    ($self:ident . $f:ident :: <$($t:ty,)* @ $N:ident> ($($arg:expr),*)) => {
        if $self.0.bodies.len() == $N {
            $self.$f::<$($t,)* $N, $N>($($arg),*)
        } else {
            $self.$f::<$($t,)* $N, MAX_BODIES>($($arg),*)
        }
    };
}

impl UrdfSystem {
    /// The URDF's `<limit>`s of the coordinates (in coordinate order) and of the controls (in
    /// input order): `±∞` where a joint has no limit (`continuous` joints have no position
    /// limits).
    pub fn limits(&self) -> UrdfLimits {
        let inner = &self.0;
        let of = |k: usize| {
            inner.robot.joints[inner.coords[k]]
                .limit
                .unwrap_or_default()
        };
        let n = inner.coords.len();
        UrdfLimits {
            q_lower: (0..n)
                .map(|k| of(k).lower.unwrap_or(f64::NEG_INFINITY))
                .collect(),
            q_upper: (0..n)
                .map(|k| of(k).upper.unwrap_or(f64::INFINITY))
                .collect(),
            qdot_max: (0..n)
                .map(|k| of(k).velocity.unwrap_or(f64::INFINITY))
                .collect(),
            effort: inner
                .inputs
                .iter()
                .map(|&k| of(k).effort.unwrap_or(f64::INFINITY))
                .collect(),
        }
    }

    /// The system of `robot` (errors name the `[system]` key or the URDF element). Linear in
    /// the links and joints.
    pub fn new(robot: Robot, opts: &UrdfOptions) -> Result<Self, SystemError> {
        Self::build(robot, opts).map_err(SystemError::from)
    }

    fn build(mut robot: Robot, opts: &UrdfOptions) -> Result<Self, String> {
        for (name, value) in &opts.locked {
            robot
                .lock(name, *value)
                .map_err(|e| format!("system.locked.{name}: {e}"))?;
        }
        if robot.coordinates().is_empty() {
            return Err("system.locked: every movable joint is locked".into());
        }
        let coords = robot.coordinates();
        if coords.is_empty() {
            return Err(format!(
                "the robot `{}` has no movable joint (revolute, continuous or prismatic) that mimics no other",
                robot.name
            ));
        }
        let nj = robot.joints.len();
        let mut coord_of = vec![usize::MAX; nj];
        for (k, &j) in coords.iter().enumerate() {
            coord_of[j] = k;
        }
        let nbodies = robot.movable().len();
        if nbodies > coords.len() && nbodies > MAX_BODIES {
            return Err(format!(
                "the robot `{}` has {nbodies} movable joints ({} coordinates and {} mimic joints): with mimic joints at most {MAX_BODIES} are supported",
                robot.name,
                coords.len(),
                nbodies - coords.len()
            ));
        }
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
            None => (0..coords.len()).collect(),
            Some(names) => {
                if names.is_empty() {
                    return Err("system.actuated: at least one joint is needed".into());
                }
                let mut v = Vec::new();
                for n in names {
                    let j = robot.joint(n);
                    if let Some(m) = j.and_then(|j| robot.joints[j].mimic) {
                        return Err(format!(
                            "system.actuated: `{n}` is a mimic joint (it follows `{}`), not a coordinate",
                            robot.joints[m.joint].name
                        ));
                    }
                    let k = j.map(|j| coord_of[j]).filter(|&k| k != usize::MAX).ok_or_else(|| {
                        format!(
                            "system.actuated: `{n}` is not a movable joint of the robot (movable: {:?})",
                            coords.iter().map(|&j| robot.joints[j].name.as_str()).collect::<Vec<_>>()
                        )
                    })?;
                    if v.contains(&k) {
                        return Err(format!("system.actuated: `{n}` is listed twice"));
                    }
                    v.push(k);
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
        let joint_rot: Vec<Mat3> = robot.joints.iter().map(|j| j.origin.rotation()).collect();
        // the tree in depth-first order: bodies, link placements in their body, groups
        let nl = robot.links.len();
        let mut bodies: Vec<Body> = Vec::with_capacity(nbodies);
        let mut link_body: Vec<Option<usize>> = vec![None; nl];
        let mut link_group = vec![0usize; nl];
        let mut link_place: Vec<Placement> = vec![(EYE, [0.0; 3]); nl];
        let mut groups = vec![Group {
            body: None,
            shifts: Vec::new(),
            mass: 0.0,
            h: [0.0; 3],
            inertia: [[0.0; 3]; 3],
        }];
        for &j in &robot.order {
            let joint = &robot.joints[j];
            let (pl, c) = (joint.parent, joint.child);
            if joint.kind.is_movable() {
                let (coord, mimic) = match joint.mimic {
                    Some(m) => (coord_of[m.joint], Some((m.multiplier, m.offset))),
                    None => (coord_of[j], None),
                };
                let b = bodies.len();
                bodies.push(Body {
                    joint: j,
                    parent: link_body[pl],
                    coord,
                    mimic,
                });
                link_body[c] = Some(b);
                link_group[c] = groups.len();
                groups.push(Group {
                    body: Some(b),
                    shifts: Vec::new(),
                    mass: 0.0,
                    h: [0.0; 3],
                    inertia: [[0.0; 3]; 3],
                });
            } else {
                let (r, t) = link_place[pl];
                let ro = matvec(&r, &joint.origin.xyz);
                link_place[c] = (
                    matmul(&r, &joint_rot[j]),
                    [t[0] + ro[0], t[1] + ro[1], t[2] + ro[2]],
                );
                link_body[c] = link_body[pl];
                let moved: Vec<(usize, [f64; 3])> = quantities
                    .iter()
                    .enumerate()
                    .filter_map(|(k, q)| match *q {
                        Quantity::JointOrigin(jj, a) if jj == j => {
                            Some((k, [r[0][a], r[1][a], r[2][a]]))
                        }
                        _ => None,
                    })
                    .collect();
                link_group[c] = if moved.is_empty() {
                    link_group[pl]
                } else {
                    let parent = &groups[link_group[pl]];
                    let mut shifts = parent.shifts.clone();
                    shifts.extend(moved);
                    groups.push(Group {
                        body: parent.body,
                        shifts,
                        mass: 0.0,
                        h: [0.0; 3],
                        inertia: [[0.0; 3]; 3],
                    });
                    groups.len() - 1
                };
            }
        }
        debug_assert_eq!(bodies.len(), nbodies);
        // the links' mass: lumped per group, or on their own when a parameter changes it
        let mut param_links = Vec::new();
        for (l, link) in robot.links.iter().enumerate() {
            let (Some(_), Some(i)) = (link_body[l], &link.inertial) else {
                continue;
            };
            let (r, t) = link_place[l];
            let ri = i.origin.rotation();
            let i_c = matmul(
                &matmul(&r, &matmul(&matmul(&ri, &i.inertia), &transpose(&ri))),
                &transpose(&r),
            );
            let has_param = quantities.iter().any(
                |q| matches!(*q, Quantity::LinkMass(ll) | Quantity::LinkCom(ll, _) if ll == l),
            );
            if has_param {
                param_links.push(ParamLink {
                    link: l,
                    group: link_group[l],
                    place: (r, t),
                    inertia: i_c,
                });
            } else {
                let rc = matvec(&r, &i.origin.xyz);
                let c = [t[0] + rc[0], t[1] + rc[1], t[2] + rc[2]];
                let g = &mut groups[link_group[l]];
                add_point((&mut g.mass, &mut g.h, &mut g.inertia), i.mass, c, &i_c);
            }
        }
        let sys = UrdfSystem(Arc::new(Inner {
            robot,
            bodies,
            coords,
            link_body,
            link_group,
            link_place,
            groups,
            param_links,
            frame,
            gravity: opts.gravity,
            inputs,
            names,
            quantities,
            nominal,
            joint_rot,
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

    /// Every coordinate must move some mass.
    fn check_masses(&self) -> Result<(), String> {
        let inner = &*self.0;
        let n = inner.bodies.len();
        let mut moved = vec![0.0; n];
        for (l, b) in inner.link_body.iter().enumerate() {
            if let (Some(b), Some(i)) = (b, &inner.robot.links[l].inertial) {
                moved[*b] += i.mass;
            }
        }
        for b in (0..n).rev() {
            if let Some(p) = inner.bodies[b].parent {
                moved[p] += moved[b];
            }
        }
        let mut by_coord = vec![0.0; inner.coords.len()];
        for (b, body) in inner.bodies.iter().enumerate() {
            if body.mimic.is_none_or(|(a, _)| a != 0.0) {
                by_coord[body.coord] += moved[b];
            }
        }
        match (0..inner.coords.len()).find(|&k| !(by_coord[k] > 0.0)) {
            Some(k) => {
                let j = &inner.robot.joints[inner.coords[k]];
                Err(format!(
                    "joint `{}` moves no mass: its child link `{}` and everything attached to it have no <inertial> (or mass 0)",
                    j.name, inner.robot.links[j.child].name
                ))
            }
            None => Ok(()),
        }
    }

    /// Degrees of freedom (the coordinates; mimic joints are none).
    pub fn dof(&self) -> usize {
        self.0.coords.len()
    }

    /// Names of the coordinates' joints in coordinate order.
    pub fn joint_names(&self) -> Vec<String> {
        self.0
            .coords
            .iter()
            .map(|&j| self.0.robot.joints[j].name.clone())
            .collect()
    }

    /// The unit of each coordinate: `"m"` for a prismatic joint, `"rad"` otherwise.
    pub fn joint_units(&self) -> Vec<&'static str> {
        self.0.coords.iter().map(|&j| self.unit_of(j)).collect()
    }

    /// The unit of each control (in input order): `"N"` on a prismatic joint, `"N m"`
    /// otherwise.
    pub fn control_units(&self) -> Vec<&'static str> {
        let inner = &self.0;
        let units = |k: usize| match self.unit_of(inner.coords[k]) {
            "m" => "N",
            _ => "N m",
        };
        inner.inputs.iter().map(|&k| units(k)).collect()
    }

    fn unit_of(&self, joint: usize) -> &'static str {
        match self.0.robot.joints[joint].kind {
            JointType::Prismatic => "m",
            _ => "rad",
        }
    }

    /// The mimic joints as `name = a · leader + b` (rad or m), depth-first.
    pub fn mimic_joints(&self) -> Vec<String> {
        let r = &self.0.robot;
        self.0
            .bodies
            .iter()
            .filter_map(|b| {
                let m = r.joints[b.joint].mimic?;
                Some(format!(
                    "{} = {} · {} + {}",
                    r.joints[b.joint].name,
                    short(m.multiplier),
                    r.joints[m.joint].name,
                    short(m.offset)
                ))
            })
            .collect()
    }

    /// What the URDF reader warned about ([`Robot::warnings`]).
    pub fn warnings(&self) -> &[String] {
        &self.0.robot.warnings
    }

    /// Nominal parameter values (in the order of the parameter names).
    pub fn nominal_params(&self) -> &[f64] {
        &self.0.nominal
    }

    /// Name of the end-effector link.
    pub fn frame_name(&self) -> &str {
        &self.0.robot.links[self.0.frame].name
    }

    /// The number of bodies the work arrays of capacity `B` hold (the constant `N` without
    /// mimic joints, so that those loops have a constant bound).
    fn nb<const N: usize, const B: usize>(&self) -> usize {
        let nb = if B == N { N } else { self.0.bodies.len() };
        debug_assert!(nb == self.0.bodies.len() && nb <= B && N == self.0.coords.len());
        nb
    }

    /// Body `b`'s joint value from the coordinates.
    #[inline]
    fn body_q<T: Real, const N: usize>(&self, b: usize, q: &[T; N]) -> T {
        let body = &self.0.bodies[b];
        match body.mimic {
            None => q[body.coord],
            Some((a, o)) => q[body.coord] * a + o,
        }
    }

    /// Body `b`'s joint rate from the coordinates' rates.
    #[inline]
    fn body_rate<T: Real, const N: usize>(&self, b: usize, v: &[T; N]) -> T {
        let body = &self.0.bodies[b];
        match body.mimic {
            None => v[body.coord],
            Some((a, _)) => v[body.coord] * a,
        }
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

    /// Group `g`'s translation under `p` (the [`Group`] docs).
    fn shift(&self, g: usize, p: &[f64]) -> [f64; 3] {
        let mut d = [0.0; 3];
        for &(k, dir) in &self.0.groups[g].shifts {
            let x = p[k] - self.0.nominal[k];
            for i in 0..3 {
                d[i] += dir[i] * x;
            }
        }
        d
    }

    /// Link `l`'s placement in its body frame under `p`.
    fn link_placement(&self, l: usize, p: &[f64]) -> Placement {
        let (r, mut t) = self.0.link_place[l];
        if !self.0.groups[self.0.link_group[l]].shifts.is_empty() {
            let d = self.shift(self.0.link_group[l], p);
            t = [t[0] + d[0], t[1] + d[1], t[2] + d[2]];
        }
        (r, t)
    }

    /// The bodies' placements and mass properties under `p`: `O(bodies + groups +
    /// parameters)`, whatever the number of links.
    fn placed<const N: usize, const B: usize>(&self, p: &[f64]) -> Placed<B> {
        let inner = &*self.0;
        let nb = self.nb::<N, B>();
        let mut out = Placed {
            x_rot: [EYE; B],
            x_pos: [[0.0; 3]; B],
            mass: [0.0; B],
            h: [[0.0; 3]; B],
            inertia: [[[0.0; 3]; 3]; B],
            frame: (EYE, [0.0; 3]),
        };
        for (b, body) in inner.bodies[..nb].iter().enumerate() {
            let j = body.joint;
            let (r, t) = self.link_placement(inner.robot.joints[j].parent, p);
            let o = self.origin_xyz(j, p);
            let ro = matvec(&r, &o);
            out.x_pos[b] = [t[0] + ro[0], t[1] + ro[1], t[2] + ro[2]];
            out.x_rot[b] = matmul(&r, &inner.joint_rot[j]);
        }
        for (g, group) in inner.groups.iter().enumerate() {
            let Some(b) = group.body else { continue };
            if group.mass == 0.0 {
                continue;
            }
            let slot = (&mut out.mass[b], &mut out.h[b], &mut out.inertia[b]);
            if group.shifts.is_empty() {
                *slot.0 += group.mass;
                for a in 0..3 {
                    slot.1[a] += group.h[a];
                    for e in 0..3 {
                        slot.2[a][e] += group.inertia[a][e];
                    }
                }
                continue;
            }
            // translated by d: h + m d, I + 2(h·d)E − h dᵀ − d hᵀ + m(|d|²E − d dᵀ)
            let d = self.shift(g, p);
            let (m, h) = (group.mass, group.h);
            let hd = h[0] * d[0] + h[1] * d[1] + h[2] * d[2];
            let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            *slot.0 += m;
            for a in 0..3 {
                slot.1[a] += h[a] + m * d[a];
                for e in 0..3 {
                    let diag = if a == e { 2.0 * hd + m * dd } else { 0.0 };
                    slot.2[a][e] +=
                        group.inertia[a][e] + diag - h[a] * d[e] - d[a] * h[e] - m * d[a] * d[e];
                }
            }
        }
        for pl in &inner.param_links {
            let l = pl.link;
            let (Some(b), Some(i)) = (inner.link_body[l], &inner.robot.links[l].inertial) else {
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
            let (r, mut t) = pl.place;
            if !inner.groups[pl.group].shifts.is_empty() {
                let d = self.shift(pl.group, p);
                t = [t[0] + d[0], t[1] + d[1], t[2] + d[2]];
            }
            let c = matvec(&r, &com);
            let c = [t[0] + c[0], t[1] + c[1], t[2] + c[2]];
            // the inertia scales with the mass when the mass is a parameter
            let scale = if i.mass > 0.0 { m / i.mass } else { 0.0 };
            let mut ic = pl.inertia;
            ic.iter_mut().flatten().for_each(|x| *x *= scale);
            add_point(
                (&mut out.mass[b], &mut out.h[b], &mut out.inertia[b]),
                m,
                c,
                &ic,
            );
        }
        out.frame = self.link_placement(inner.frame, p);
        if let Some(b) = inner.link_body[inner.frame] {
            let c = out.frame.1;
            add_point(
                (&mut out.mass[b], &mut out.h[b], &mut out.inertia[b]),
                p[0],
                c,
                &[[0.0; 3]; 3],
            );
        }
        out
    }

    fn poses<T: Real, const N: usize, const B: usize>(
        &self,
        pl: &Placed<B>,
        q: &[T; N],
    ) -> Poses<T, B> {
        let inner = &*self.0;
        let z = T::zero();
        let mut out = Poses {
            rot: [[[z; 3]; 3]; B],
            pos: [[z; 3]; B],
            w: [[z; 3]; B],
            v: [[z; 3]; B],
        };
        for (b, body) in inner.bodies[..self.nb::<N, B>()].iter().enumerate() {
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
            let qb = self.body_q(b, q);
            match joint.kind {
                JointType::Prismatic => {
                    out.rot[b] = rj;
                    out.pos[b] = [oj[0] + zw[0] * qb, oj[1] + zw[1] * qb, oj[2] + zw[2] * qb];
                    out.w[b] = [z; 3];
                    out.v[b] = zw;
                }
                _ => {
                    let (s, c) = qb.sin_cos();
                    out.rot[b] = mul_tt(&rj, &axis_rotation(&a, s, c));
                    out.pos[b] = oj;
                    out.w[b] = zw;
                    out.v[b] = cross(&oj, &zw);
                }
            }
        }
        out
    }

    /// World first moment and inertia about the origin of the first `nb` bodies at `q`.
    #[allow(clippy::type_complexity)]
    fn world_inertias<T: Real, const B: usize>(
        nb: usize,
        pl: &Placed<B>,
        ps: &Poses<T, B>,
    ) -> ([[T; 3]; B], [[[T; 3]; 3]; B]) {
        let z = T::zero();
        let mut h = [[z; 3]; B];
        let mut inertia = [[[z; 3]; 3]; B];
        for b in 0..nb {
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

    /// Index of the link named `name`, if the robot has it.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.0.robot.link(name)
    }

    /// Names of the robot's links.
    pub fn link_names(&self) -> Vec<&str> {
        self.0.robot.links.iter().map(|l| l.name.as_str()).collect()
    }

    /// Position of link `link`'s origin (world) at `q` (links merged into a body by fixed or
    /// locked joints keep their placement in it).
    pub fn link_position<T: Real, const N: usize>(
        &self,
        link: usize,
        q: &[T; N],
        p: &[f64],
    ) -> [T; 3] {
        by_bodies!(self.link_position_in::<T, @ N>(link, q, p))
    }

    fn link_position_in<T: Real, const N: usize, const B: usize>(
        &self,
        link: usize,
        q: &[T; N],
        p: &[f64],
    ) -> [T; 3] {
        let pl = self.placed::<N, B>(p);
        let ps = self.poses(&pl, q);
        let place = self.link_placement(link, p);
        match self.0.link_body[link] {
            Some(b) => add3(&ps.pos[b], &mv_tf(&ps.rot[b], &place.1)),
            None => place.1.map(T::cst),
        }
    }

    /// Position of the system's frame origin (world) at `q`.
    pub fn frame_position<T: Real, const N: usize>(&self, q: &[T; N], p: &[f64]) -> [T; 3] {
        self.link_position(self.0.frame, q, p)
    }

    fn frame_point<T: Real, const B: usize>(&self, pl: &Placed<B>, ps: &Poses<T, B>) -> [T; 3] {
        match self.0.link_body[self.0.frame] {
            Some(b) => add3(&ps.pos[b], &mv_tf(&ps.rot[b], &pl.frame.1)),
            None => pl.frame.1.map(T::cst),
        }
    }

    /// Position and velocity of the frame origin at `(q, q̇)`: `ẋ = Σ_a (v_a + ω_a × x) q̇_a`
    /// over the joints that move the frame (`q̇_a` of a mimic joint: `multiplier · q̇_leader`).
    pub fn frame_motion<T: Real, const N: usize>(
        &self,
        q: &[T; N],
        qdot: &[T; N],
        p: &[f64],
    ) -> ([T; 3], [T; 3]) {
        by_bodies!(self.frame_motion_in::<T, @ N>(q, qdot, p))
    }

    fn frame_motion_in<T: Real, const N: usize, const B: usize>(
        &self,
        q: &[T; N],
        qdot: &[T; N],
        p: &[f64],
    ) -> ([T; 3], [T; 3]) {
        let pl = self.placed::<N, B>(p);
        let ps = self.poses(&pl, q);
        let x = self.frame_point(&pl, &ps);
        let mut xd = [T::zero(); 3];
        let mut cur = self.0.link_body[self.0.frame];
        // bounded: one step per ancestor body
        while let Some(a) = cur {
            let t = add3(&ps.v[a], &cross(&ps.w[a], &x));
            let rate = self.body_rate(a, qdot);
            for i in 0..3 {
                xd[i] += t[i] * rate;
            }
            cur = self.0.bodies[a].parent;
        }
        (x, xd)
    }
}

impl UrdfSystem {
    /// `(L_q, L_v)` at `(c, v)` by one recursion over the bodies (module docs: body twists
    /// outwards, momenta summed inwards), for the bodies placed by `pl`.
    fn gradient_at<T: Real, const N: usize, const B: usize>(
        &self,
        pl: &Placed<B>,
        c: &[T; N],
        v: &[T; N],
    ) -> ([T; N], [T; N]) {
        self.gradient_with(pl, &self.kinematics(pl, c), v)
    }

    fn gradient_in<T: Real, const N: usize, const B: usize>(
        &self,
        c: &[T; N],
        v: &[T; N],
        p: &[f64],
    ) -> ([T; N], [T; N]) {
        self.gradient_at(&self.placed::<N, B>(p), c, v)
    }

    /// The configuration-dependent part of [`Self::gradient_at`].
    fn kinematics<T: Real, const N: usize, const B: usize>(
        &self,
        pl: &Placed<B>,
        c: &[T; N],
    ) -> Kinematics<T, B> {
        let ps = self.poses(pl, c);
        let (first, inertia) = Self::world_inertias(self.nb::<N, B>(), pl, &ps);
        Kinematics {
            w: ps.w,
            v: ps.v,
            first,
            inertia,
        }
    }

    /// [`Self::gradient_at`] from the kinematics at `c`. With mimic joints the recursion runs
    /// over every body with `v_b = a_b v_coord` and the result is reduced, `L_q = Gᵀ L_q,b`,
    /// `L_v = Gᵀ L_v,b` (`G` the coupling Jacobian `∂q_b/∂q`).
    fn gradient_with<T: Real, const N: usize, const B: usize>(
        &self,
        pl: &Placed<B>,
        kin: &Kinematics<T, B>,
        v: &[T; N],
    ) -> ([T; N], [T; N]) {
        let bodies = &self.0.bodies;
        let nb = self.nb::<N, B>();
        let ps = kin;
        let (mut first, inertia) = (kin.first, &kin.inertia);
        let z = T::zero();
        // twists V_b = V_parent + S_b v_b (angular, linear at the world origin)
        let mut om = [[z; 3]; B];
        let mut vel = [[z; 3]; B];
        for b in 0..nb {
            let (mut o, mut l) = match bodies[b].parent {
                Some(pb) => (om[pb], vel[pb]),
                None => ([z; 3], [z; 3]),
            };
            let vb = self.body_rate(b, v);
            for i in 0..3 {
                o[i] += ps.w[b][i] * vb;
                l[i] += ps.v[b][i] * vb;
            }
            om[b] = o;
            vel[b] = l;
        }
        // momenta (angular about the origin, linear), then summed over subtrees
        let mut ang = [[z; 3]; B];
        let mut lin = [[z; 3]; B];
        for b in 0..nb {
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
        for b in (0..nb).rev() {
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
        for j in 0..nb {
            let (sw, sv) = (&ps.w[j], &ps.v[j]);
            let lvj = dot(sw, &ang[j]) + dot(sv, &lin[j]);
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
            let lqj = dkin - dpot;
            let body = &bodies[j];
            match body.mimic {
                // without mimic joints every coordinate is one body, written once
                None if B == N => {
                    lq[body.coord] = lqj;
                    lv[body.coord] = lvj;
                }
                None => {
                    lq[body.coord] += lqj;
                    lv[body.coord] += lvj;
                }
                Some((s, _)) => {
                    lq[body.coord] += lqj * s;
                    lv[body.coord] += lvj * s;
                }
            }
        }
        (lq, lv)
    }

    /// The CRBA (module docs) over the bodies, reduced to the coordinates: `M = Gᵀ M_b G`.
    fn mass_matrix_in<T: Real, const N: usize, const B: usize>(
        &self,
        q: &[T; N],
        p: &[f64],
    ) -> [[T; N]; N] {
        let bodies = &self.0.bodies;
        let nb = self.nb::<N, B>();
        let pl = self.placed::<N, B>(p);
        let ps = self.poses(&pl, q);
        let (mut h, mut inertia) = Self::world_inertias(nb, &pl, &ps);
        let mut mass = pl.mass;
        for b in (0..nb).rev() {
            if let Some(pb) = bodies[b].parent {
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
        let scale = |b: usize| bodies[b].mimic.map_or(1.0, |(s, _)| s);
        let mut m = [[T::zero(); N]; N];
        for b in 0..nb {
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
            let cb = bodies[b].coord;
            let mut cur = Some(b);
            // bounded: one step per ancestor
            while let Some(a) = cur {
                let x = dot(&ps.w[a], &ang) + dot(&ps.v[a], &lin);
                let ca = bodies[a].coord;
                if B == N {
                    m[ca][cb] = x;
                    m[cb][ca] = x;
                } else {
                    let x = x * (scale(a) * scale(b));
                    m[ca][cb] += x;
                    if a != b {
                        m[cb][ca] += x;
                    }
                }
                cur = bodies[a].parent;
            }
        }
        m
    }

    fn potential_in<T: Real, const N: usize, const B: usize>(&self, q: &[T; N], p: &[f64]) -> T {
        let pl = self.placed::<N, B>(p);
        let ps = self.poses(&pl, q);
        let g = self.0.gravity;
        let mut v = T::zero();
        for b in 0..self.nb::<N, B>() {
            let hp = mv_tf(&ps.rot[b], &pl.h[b]);
            for i in 0..3 {
                v -= (ps.pos[b][i] * pl.mass[b] + hp[i]) * g[i];
            }
        }
        v
    }

    fn derivatives_in<const N: usize, const B: usize>(
        &self,
        c: &[f64; N],
        v: &[f64; N],
        p: &[f64],
    ) -> LagDerivs<N> {
        let pl = self.placed::<N, B>(p);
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
        let kin = self.kinematics::<f64, N, B>(&pl, c).lift();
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

impl<const N: usize> LagrangianSystem<N> for UrdfSystem {
    fn num_controls(&self) -> usize {
        self.0.inputs.len()
    }

    fn param_names(&self) -> Vec<String> {
        self.0.names.clone()
    }

    fn mass_matrix<T: Real>(&self, q: &[T; N], p: &[f64]) -> [[T; N]; N] {
        by_bodies!(self.mass_matrix_in::<T, @ N>(q, p))
    }

    fn potential<T: Real>(&self, q: &[T; N], p: &[f64]) -> T {
        by_bodies!(self.potential_in::<T, @ N>(q, p))
    }

    fn input_matrix(&self, _p: &[f64], b: &mut [f64]) {
        let m = self.0.inputs.len();
        b.iter_mut().for_each(|x| *x = 0.0);
        for (c, &k) in self.0.inputs.iter().enumerate() {
            b[k * m + c] = 1.0;
        }
    }

    /// The recursion of the module docs (exact first derivatives of `L`, `O(bodies)`).
    fn lagrangian_gradient<T: Real>(&self, c: &[T; N], v: &[T; N], p: &[f64]) -> ([T; N], [T; N]) {
        by_bodies!(self.gradient_in::<T, @ N>(c, v, p))
    }

    /// `L_qq`, `L_qv` and `M = ∂L_v/∂v` by one dual pass of the recursion per coordinate
    /// and per velocity (`2N` passes, the bodies placed once, the velocity passes on the
    /// kinematics at `c`).
    fn lagrangian_derivatives(&self, c: &[f64; N], v: &[f64; N], p: &[f64]) -> LagDerivs<N> {
        by_bodies!(self.derivatives_in::<@ N>(c, v, p))
    }
}

/// What `dmoc model` prints: the model at one state `(q, q̇)` and the nominal parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelSummary {
    /// The robot's name (the URDF's `<robot name>`).
    pub robot: String,
    /// Degrees of freedom `n`: the movable joints that are not mimic joints.
    pub dof: usize,
    /// Movable joints in coordinate order.
    pub joints: Vec<String>,
    /// The configuration `q` the model is evaluated at (rad or m per joint).
    pub q: Vec<f64>,
    /// The joint velocities `q̇` (rad/s or m/s per joint).
    pub qdot: Vec<f64>,
    /// `M(q)`, `n × n` rows.
    pub mass_matrix: Vec<Vec<f64>>,
    /// `∂V/∂q`, the generalized gravity torque (N m or N).
    pub gravity: Vec<f64>,
    /// The link whose origin is the task frame (`system.frame`).
    pub frame: String,
    /// The frame origin in the world (m).
    pub frame_position: [f64; 3],
    /// Its velocity at `q̇` (m/s).
    pub frame_velocity: [f64; 3],
    /// The mimic joints, `name = multiplier · leader + offset` (no coordinates of their own).
    pub mimic_joints: Vec<String>,
    /// The URDF reader's warnings, and one if `M(q)` is not positive definite.
    pub warnings: Vec<String>,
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
        let mut warnings = self.warnings().to_vec();
        if let Err(k) = super::cholesky_check(&m) {
            warnings.push(format!(
                "the mass matrix is not positive definite at this q (leading {k} × {k} minor ≤ 0: joint `{}` moves no inertia independently of the joints before it)",
                self.joint_names()[k - 1]
            ));
        }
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
            mimic_joints: self.mimic_joints(),
            warnings,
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
    /// The robot whose frame is placed (a clone of the system being controlled).
    pub sys: UrdfSystem,
    /// The frame's target position `x(t_f)` in the world (m).
    pub target: [f64; 3],
    /// What the final velocity must be: the frame's or every joint's.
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
        let e = |opts: UrdfOptions| UrdfSystem::new(two_link(), &opts).unwrap_err().message;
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
        let s = UrdfSystem::new(r, &UrdfOptions::default())
            .unwrap_err()
            .message;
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

    const MIMIC: &str = include_str!("../../tests/data/urdf/mimic_gripper.urdf");
    const UR5_ARM3: &str = include_str!("../../tests/data/urdf/ur5_arm3.urdf");

    /// `(G, o)` of `sys` (coordinates `N`) against the system `full` (`M` coordinates) read
    /// without the `<mimic>` elements: `q_full = G q + o`.
    fn coupling<const N: usize, const M: usize>(
        sys: &UrdfSystem,
        full: &UrdfSystem,
    ) -> ([[f64; N]; M], [f64; M]) {
        let r = &sys.0.robot;
        let names = sys.joint_names();
        let mut g = [[0.0; N]; M];
        let mut o = [0.0; M];
        for (row, name) in full.joint_names().iter().enumerate() {
            let j = r.joint(name).unwrap();
            let (leader, a, b) = match r.joints[j].mimic {
                Some(m) => (m.joint, m.multiplier, m.offset),
                None => (j, 1.0, 0.0),
            };
            let k = names
                .iter()
                .position(|n| *n == r.joints[leader].name)
                .unwrap();
            g[row][k] = a;
            o[row] = b;
        }
        (g, o)
    }

    fn close(a: &[f64], b: &[f64], tol: f64) -> f64 {
        let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let e = a
            .iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(e <= tol * scale, "{a:?} vs {b:?}: {e:e}");
        e
    }

    /// The mimic system against the reduction written out: `M = Gᵀ M_full G`, `V = V_full`,
    /// frames, frame velocities, and every derivative of one integrator step.
    fn mimic_equals_reduction<const N: usize, const M: usize>(text: &str, params: &[&str]) {
        let opts = |frame: &str| UrdfOptions {
            frame: Some(frame.into()),
            payload: 0.2,
            parameters: params.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        };
        let robot = Robot::parse(text).unwrap();
        let mut plain = robot.clone();
        plain.joints.iter_mut().for_each(|j| j.mimic = None);
        let sys = UrdfSystem::new(robot.clone(), &opts("thumb")).unwrap();
        let full = UrdfSystem::new(plain.clone(), &opts("thumb")).unwrap();
        assert_eq!((sys.dof(), full.dof()), (N, M));
        let (g, o) = coupling::<N, M>(&sys, &full);
        let p: Vec<f64> = sys
            .nominal_params()
            .iter()
            .enumerate()
            .map(|(k, x)| x * (1.0 + 0.05 * k as f64))
            .collect();
        let lift = |q: &[f64; N], off: f64| -> [f64; M] {
            std::array::from_fn(|r| (0..N).map(|k| g[r][k] * q[k]).sum::<f64>() + off * o[r])
        };
        // Gᵀ A G and Gᵀ x
        let red = |a: &[[f64; M]; M]| -> Vec<f64> {
            let mut out = vec![0.0; N * N];
            for i in 0..N {
                for j in 0..N {
                    for r in 0..M {
                        for c in 0..M {
                            out[i * N + j] += g[r][i] * a[r][c] * g[c][j];
                        }
                    }
                }
            }
            out
        };
        let redv = |x: &[f64; M]| -> Vec<f64> {
            (0..N)
                .map(|i| (0..M).map(|r| g[r][i] * x[r]).sum())
                .collect()
        };
        for t in 0..4 {
            let q: [f64; N] = std::array::from_fn(|k| 0.3 + 0.4 * k as f64 - 0.5 * t as f64);
            let v: [f64; N] = std::array::from_fn(|k| 0.7 - 0.3 * k as f64 + 0.2 * t as f64);
            let (qf, vf) = (lift(&q, 1.0), lift(&v, 0.0));
            let m = LagrangianSystem::<N>::mass_matrix(&sys, &q, &p);
            let mf = LagrangianSystem::<M>::mass_matrix(&full, &qf, &p);
            close(m.as_flattened(), &red(&mf), 1e-14);
            let vq = LagrangianSystem::<N>::potential(&sys, &q, &p);
            let vqf = LagrangianSystem::<M>::potential(&full, &qf, &p);
            close(&[vq], &[vqf], 1e-14);
            let d = LagrangianSystem::<N>::lagrangian_derivatives(&sys, &q, &v, &p);
            let df = LagrangianSystem::<M>::lagrangian_derivatives(&full, &qf, &vf, &p);
            close(&d.lq, &redv(&df.lq), 1e-13);
            close(&d.lv, &redv(&df.lv), 1e-13);
            close(d.lqq.as_flattened(), &red(&df.lqq), 1e-13);
            close(d.lqv.as_flattened(), &red(&df.lqv), 1e-13);
            close(d.m.as_flattened(), &red(&df.m), 1e-14);
            for link in [
                "upper_arm",
                "wrist_link",
                "palm",
                "left_finger",
                "right_finger",
                "thumb",
            ] {
                let (s1, s2) = (
                    UrdfSystem::new(robot.clone(), &opts(link)).unwrap(),
                    UrdfSystem::new(plain.clone(), &opts(link)).unwrap(),
                );
                let (x, xd) = s1.frame_motion(&q, &v, &p);
                let (xf, xdf) = s2.frame_motion(&qf, &vf, &p);
                close(&x, &xf, 1e-15);
                close(&xd, &xdf, 1e-14);
            }
        }
    }

    #[test]
    fn mimic_joints_are_the_reduced_dynamics() {
        let params = [
            "palm_joint.origin_x",
            "palm.mass",
            "wrist.origin_y",
            "thumb.com_z",
        ];
        mimic_equals_reduction::<3, 6>(MIMIC, &params);
        // the thumb through a chain (thumb → right finger → left finger): the same system
        let chain = MIMIC.replace(
            r#"<mimic joint="finger_left" multiplier="12.5" offset="-0.1"/>"#,
            r#"<mimic joint="finger_right" multiplier="12.5" offset="-0.1"/>"#,
        );
        assert_ne!(chain, MIMIC);
        mimic_equals_reduction::<3, 6>(&chain, &params);
        // the leader after its mimic joints in depth-first order (children by name)
        let late = MIMIC.replace("\"finger_left\"", "\"finger_z_left\"");
        let r = Robot::parse(&late).unwrap();
        let movable: Vec<&str> = r
            .movable()
            .iter()
            .map(|&j| r.joints[j].name.as_str())
            .collect();
        assert_eq!(
            movable,
            [
                "shoulder",
                "elbow",
                "wrist",
                "finger_right",
                "finger_thumb",
                "finger_z_left"
            ]
        );
        mimic_equals_reduction::<3, 6>(&late, &params);
    }

    #[test]
    fn mimic_joints_are_not_coordinates_or_inputs() {
        let r = Robot::parse(MIMIC).unwrap();
        let sys = UrdfSystem::new(r.clone(), &UrdfOptions::default()).unwrap();
        assert_eq!(sys.joint_names(), ["shoulder", "elbow", "finger_left"]);
        assert_eq!(
            sys.mimic_joints(),
            [
                "wrist = -0.5 · elbow + 0.3",
                "finger_right = 1 · finger_left + 0",
                "finger_thumb = 12.5 · finger_left + -0.1"
            ]
        );
        let e = UrdfSystem::new(
            r.clone(),
            &UrdfOptions {
                actuated: Some(vec!["wrist".into()]),
                ..Default::default()
            },
        )
        .unwrap_err()
        .message;
        assert!(
            e.contains("`wrist` is a mimic joint") && e.contains("`elbow`"),
            "{e}"
        );
        let sys = UrdfSystem::new(
            r,
            &UrdfOptions {
                actuated: Some(vec!["finger_left".into(), "shoulder".into()]),
                ..Default::default()
            },
        )
        .unwrap();
        let mut b = [9.0; 6];
        LagrangianSystem::<3>::input_matrix(&sys, &[0.0], &mut b);
        assert_eq!(b, [0.0, 1.0, 0.0, 0.0, 1.0, 0.0]);
        // more than MAX_BODIES moving bodies with mimic joints: refused, not truncated
        let mut s = String::from(r#"<robot name="many"><link name="l0"/>"#);
        for i in 1..=40 {
            s.push_str(&format!(
                r#"<link name="l{i}"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link><joint name="j{i}" type="revolute"><parent link="l{}"/><child link="l{i}"/>{}</joint>"#,
                i - 1,
                if i > 1 { "<mimic joint=\"j1\"/>" } else { "" }
            ));
        }
        s.push_str("</robot>");
        let e = UrdfSystem::new(Robot::parse(&s).unwrap(), &UrdfOptions::default())
            .unwrap_err()
            .message;
        assert!(
            e.contains("40 movable joints") && e.contains("at most 32"),
            "{e}"
        );
    }

    /// A parameter equals the URDF edited to its value: fixed joints' origins (nested, so
    /// their shifts add up), a movable joint's origin, link masses (the inertia scales) and
    /// centres of mass, each body's lump rebuilt from the edited links.
    #[test]
    fn parameters_equal_the_edited_urdf() {
        let names = [
            "wrist_1_joint.origin_z",
            "wrist_3_joint.origin_y",
            "wrist_3_joint.origin_x",
            "ee_fixed_joint.origin_y",
            "wrist_2_link.mass",
            "wrist_3_link.com_x",
            "elbow_joint.origin_z",
        ];
        let robot = Robot::parse(UR5_ARM3).unwrap();
        assert!(names[..4].iter().all(|n| {
            let j = robot.joint(n.split('.').next().unwrap()).unwrap();
            robot.joints[j].kind == JointType::Fixed
        }));
        let opts = UrdfOptions {
            frame: Some("tool0".into()),
            payload: 0.3,
            parameters: names.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        };
        let sys = UrdfSystem::new(robot.clone(), &opts).unwrap();
        let p: Vec<f64> = sys
            .nominal_params()
            .iter()
            .enumerate()
            .map(|(k, x)| x + 0.01 * (k as f64 + 1.0) * if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let mut edited = robot.clone();
        for (name, &value) in names.iter().zip(&p[1..]) {
            let (owner, what) = name.split_once('.').unwrap();
            match what {
                "mass" => {
                    let l = edited.link(owner).unwrap();
                    let i = edited.links[l].inertial.as_mut().unwrap();
                    let s = value / i.mass;
                    i.mass = value;
                    i.inertia.iter_mut().flatten().for_each(|x| *x *= s);
                }
                "com_x" => {
                    let l = edited.link(owner).unwrap();
                    edited.links[l].inertial.as_mut().unwrap().origin.xyz[0] = value;
                }
                _ => {
                    let j = edited.joint(owner).unwrap();
                    let a = (what.as_bytes()[7] - b'x') as usize;
                    edited.joints[j].origin.xyz[a] = value;
                }
            }
        }
        let plain = UrdfSystem::new(
            edited,
            &UrdfOptions {
                parameters: Vec::new(),
                ..opts.clone()
            },
        )
        .unwrap();
        let p0 = [p[0]];
        for q in [[0.3, -0.8, 1.2], [2.0, 0.4, -1.0]] {
            let v = [0.5, -0.2, 0.9];
            let m = LagrangianSystem::<3>::mass_matrix(&sys, &q, &p);
            let m0 = LagrangianSystem::<3>::mass_matrix(&plain, &q, &p0);
            close(m.as_flattened(), m0.as_flattened(), 1e-14);
            let d = LagrangianSystem::<3>::lagrangian_derivatives(&sys, &q, &v, &p);
            let d0 = LagrangianSystem::<3>::lagrangian_derivatives(&plain, &q, &v, &p0);
            close(&d.lq, &d0.lq, 1e-14);
            close(d.lqq.as_flattened(), d0.lqq.as_flattened(), 1e-14);
            let (x, xd) = sys.frame_motion(&q, &v, &p);
            let (x0, xd0) = plain.frame_motion(&q, &v, &p0);
            close(&x, &x0, 1e-15);
            close(&xd, &xd0, 1e-15);
        }
    }
}
