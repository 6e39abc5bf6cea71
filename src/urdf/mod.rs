//! The URDF reader: the part of a robot description that dynamics needs, checked.
//!
//! Read from `<robot>`: every `<link>` with its optional `<inertial>` (mass, centre-of-mass
//! `<origin xyz rpy>`, `<inertia ixx ixy ixz iyy iyz izz>` about the centre of mass in the
//! frame rotated by `rpy`) and every `<joint>` of type `revolute`, `continuous`, `prismatic`
//! or `fixed` with its `<parent>`, `<child>`, `<origin xyz rpy>` (the child frame in the
//! parent frame at `q = 0`), `<axis xyz>` (default `(1, 0, 0)`, normalized) and `<mimic
//! joint multiplier offset>` (defaults 1 and 0). Visuals, collisions, limits, dynamics and
//! transmissions are ignored.
//!
//! Rotations: `rpy = (r, p, y)` is `R = R_z(y) R_y(p) R_x(r)` (fixed-axis roll, pitch, yaw).
//!
//! Mimic joints: `<mimic joint="J" multiplier="a" offset="b"/>` on a movable joint `K` makes
//! `q_K = a q_J + b` ([`Mimic`]); `K` is then no coordinate of its own (as in Pinocchio's
//! `buildModelFromUrdf(..., mimic=True)`). A chain `K → J → I` is followed: `q_K = a_K (a_J
//! q_I + b_J) + b_K` (Pinocchio refuses chains); a loop of mimics, a mimic of an unknown or a
//! fixed joint are errors; a `<mimic>` on a fixed joint has no effect (a warning).
//!
//! Inertias (as Pinocchio accepts them): the inertia must be positive *semi*definite within a
//! relative tolerance — with `s = max |I_ij|` (0: a point mass, accepted when `mass > 0`) the
//! smallest eigenvalue of `I / s` must be at least `−`[`INERTIA_TOLERANCE`] times the largest
//! (so thin rods, with one principal moment 0, are accepted; scaling first keeps values like
//! `1e-300` from underflowing). Principal moments that violate the triangle inequality
//! `λ_max ≤ λ_a + λ_b` (by more than the tolerance) belong to no mass distribution: that is
//! a warning ([`Robot::warnings`]), not an error.
//!
//! Checks (each error names the element, numbers printed as `{:.6e}`): unknown or missing
//! joint types (`floating` and `planar` are not supported), a joint without
//! `<parent>`/`<child>` or naming an unknown link, a link with two parents, loops and
//! disconnected links, duplicate names, numbers that do not parse or are not finite, a
//! negative mass, a zero mass with a non-zero inertia, an `<inertial>` without `<mass>` or
//! `<inertia>`, a positive mass whose inertia is not positive semidefinite, a zero axis, the
//! mimic errors above. A link without `<inertial>` is massless (URDF allows it for frames
//! such as `world`).
//!
//! The tree: one root link (the link that is no joint's child); the coordinates are the
//! movable joints that mimic no other, in depth-first order from the root, the children of a
//! link taken in the byte order of their joints' names ([`Robot::coordinates`]). That is
//! Pinocchio's order: its reader (urdfdom) keeps the joints in a map sorted by name; checked
//! on a branched tree whose file order differs.
//!
//! Cost: linear in the links and joints (names looked up in hash maps, children listed once,
//! the tree walked with an explicit stack, so a chain of any depth does not recurse), plus
//! sorting each link's children by name.

use std::collections::HashMap;
use std::path::Path;

use crate::ad::Real;

/// A URDF element that could not be read, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{element}: {message}")]
pub struct UrdfError {
    /// The element (`link \`base\``, `joint \`elbow\``, `line 12`, …).
    pub element: String,
    /// What is wrong with it.
    pub message: String,
}

fn err<T>(element: impl Into<String>, message: impl Into<String>) -> Result<T, UrdfError> {
    Err(UrdfError {
        element: element.into(),
        message: message.into(),
    })
}

/// 3 × 3 matrices, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// A placement `xyz` (m) and `rpy` (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Translation (m).
    pub xyz: [f64; 3],
    /// Roll, pitch and yaw (rad), applied about the fixed `x`, `y`, `z` axes in that order.
    pub rpy: [f64; 3],
}

impl Pose {
    /// `R = R_z(yaw) R_y(pitch) R_x(roll)`.
    pub fn rotation(&self) -> Mat3 {
        rpy_matrix(self.rpy)
    }
}

/// `R_z(y) R_y(p) R_x(r)` for `rpy = (r, p, y)`.
pub fn rpy_matrix(rpy: [f64; 3]) -> Mat3 {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
}

/// `Rot(a, θ) = cos θ I + sin θ [a]× + (1 − cos θ) a aᵀ` (Rodrigues) about the unit axis `a`,
/// from `(sin θ, cos θ)`; over any [`Real`] (the kinematics differentiate through it).
pub fn axis_rotation<T: Real>(a: &[f64; 3], s: T, c: T) -> [[T; 3]; 3] {
    let one_c = T::one() - c;
    let kx = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]];
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let e = if i == j { c } else { T::zero() };
            e + s * kx[i][j] + one_c * (a[i] * a[j])
        })
    })
}

/// Roll, pitch and yaw of a rotation matrix (the inverse of [`rpy_matrix`]; at
/// `pitch = ±π/2` the roll is put into the yaw).
pub fn rpy_of(m: &Mat3) -> [f64; 3] {
    let pitch = (-m[2][0]).clamp(-1.0, 1.0).asin();
    if m[2][0].abs() < 1.0 - 1e-12 {
        [m[2][1].atan2(m[2][2]), pitch, m[1][0].atan2(m[0][0])]
    } else {
        [0.0, pitch, (-m[0][1]).atan2(m[1][1])]
    }
}

/// Mass properties of a link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// kg.
    pub mass: f64,
    /// Centre of mass and the orientation of the inertia's frame, in the link frame.
    pub origin: Pose,
    /// Inertia about the centre of mass in the `origin` frame (kg m², symmetric).
    pub inertia: Mat3,
}

/// A `<link>`: a body frame with optional mass properties (visual and collision elements are
/// not read).
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// The link's `name` attribute.
    pub name: String,
    /// `None` for a massless link (a frame only).
    pub inertial: Option<Inertial>,
}

/// The joint types dmoc reads (`floating` and `planar` are refused).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointType {
    /// Rotation about the axis (with `<limit lower upper>`).
    Revolute,
    /// Rotation about the axis without limits.
    Continuous,
    /// Translation along the axis.
    Prismatic,
    /// Rigidly attached (merged into the parent body).
    Fixed,
}

impl JointType {
    /// Whether the joint has a coordinate (or follows one through `<mimic>`): every type but
    /// `fixed`.
    pub fn is_movable(self) -> bool {
        self != JointType::Fixed
    }
}

/// A `<joint>` between two links.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The joint's `name` attribute.
    pub name: String,
    /// Its `type`.
    pub kind: JointType,
    /// Index into [`Robot::links`].
    pub parent: usize,
    /// Index into [`Robot::links`].
    pub child: usize,
    /// The child frame in the parent frame at `q = 0`.
    pub origin: Pose,
    /// Unit axis in the joint (child) frame.
    pub axis: [f64; 3],
    /// The joint this one follows (`None`: its own coordinate, or fixed).
    pub mimic: Option<Mimic>,
    /// Its `<limit>` (`None`: no such element).
    pub limit: Option<JointLimit>,
}

/// A joint's `<limit lower upper velocity effort>`; an attribute that is absent is `None`
/// (unbounded; URDF's default of 0 for `lower`/`upper` would lock a joint whose file forgot
/// them), and so are a velocity or effort of 0 or less and `lower = upper` (exporters write
/// `lower="0" upper="0" effort="0" velocity="0"` for no limits). A `continuous` joint has no
/// position limits whatever the element says.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointLimit {
    /// Lower position limit (rad or m).
    pub lower: Option<f64>,
    /// Upper position limit (rad or m).
    pub upper: Option<f64>,
    /// Velocity limit (rad/s or m/s).
    pub velocity: Option<f64>,
    /// Effort limit (N m or N).
    pub effort: Option<f64>,
}

/// A mimic joint's coupling `q = multiplier · q_joint + offset`, resolved to a joint with a
/// coordinate of its own (chains of mimics composed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mimic {
    /// Index into [`Robot::joints`]: a movable joint that mimics no other.
    pub joint: usize,
    /// Dimensionless (`1.0` when the URDF gives none).
    pub multiplier: f64,
    /// m or rad.
    pub offset: f64,
}

/// Relative tolerance of the inertia checks (module docs): the smallest principal moment
/// may be as low as `−INERTIA_TOLERANCE` times the largest (rounded CAD exports of thin
/// rods), and the triangle inequality may be off by as much before a warning.
pub const INERTIA_TOLERANCE: f64 = 1e-5;

/// A checked robot tree.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// The `<robot name>`.
    pub name: String,
    /// Every link, in file order.
    pub links: Vec<Link>,
    /// Every joint, in file order.
    pub joints: Vec<Joint>,
    /// The root link.
    pub root: usize,
    /// Every joint, depth-first from the root (parents before children).
    pub order: Vec<usize>,
    /// What was read but looks wrong without being fatal (principal moments that violate the
    /// triangle inequality, a `<mimic>` on a fixed joint), one sentence naming the element
    /// each; `dmoc model` prints them.
    pub warnings: Vec<String>,
}

impl Robot {
    /// Read a URDF file.
    pub fn load(path: &Path) -> Result<Self, UrdfError> {
        let text = crate::input::read_text(path, crate::input::InputKind::Urdf).map_err(|e| {
            UrdfError {
                element: path.display().to_string(),
                message: e.reason(),
            }
        })?;
        Self::parse(&text)
    }

    /// Read URDF text.
    pub fn parse(text: &str) -> Result<Self, UrdfError> {
        let doc = roxmltree::Document::parse(text).map_err(|e| UrdfError {
            element: "XML".into(),
            message: e.to_string(),
        })?;
        let robot = doc.root_element();
        if robot.tag_name().name() != "robot" {
            return err(
                format!("<{}>", robot.tag_name().name()),
                "the root element of a URDF must be <robot>",
            );
        }
        // the line of an element, for errors only (`text_pos_at` scans the text from the start)
        let line = |n: roxmltree::Node| doc.text_pos_at(n.range().start).row;
        let mut warnings = Vec::new();
        let mut links: Vec<Link> = Vec::new();
        let mut link_names: HashMap<&str, usize> = HashMap::new();
        for node in elements(robot, "link") {
            let name = name_of(node, "link", line)?;
            let element = format!("link `{name}`");
            if link_names.contains_key(name) {
                return err(element, "a second link with this name");
            }
            let inertial = match child(node, "inertial") {
                Some(i) => Some(read_inertial(i, &element, &mut warnings)?),
                None => None,
            };
            link_names.insert(name, links.len());
            links.push(Link {
                name: name.to_string(),
                inertial,
            });
        }
        if links.is_empty() {
            return err("<robot>", "no <link> elements");
        }
        let mut joints: Vec<Joint> = Vec::new();
        let mut joint_names: HashMap<&str, usize> = HashMap::new();
        // the <mimic> elements as written: (joint named, multiplier, offset)
        let mut mimics: Vec<Option<(&str, f64, f64)>> = Vec::new();
        for node in elements(robot, "joint") {
            let name = name_of(node, "joint", line)?;
            let element = format!("joint `{name}`");
            if joint_names.contains_key(name) {
                return err(element, "a second joint with this name");
            }
            let kind = match node.attribute("type") {
                Some("revolute") => JointType::Revolute,
                Some("continuous") => JointType::Continuous,
                Some("prismatic") => JointType::Prismatic,
                Some("fixed") => JointType::Fixed,
                Some(t) => {
                    return err(
                        element,
                        format!(
                            "type `{t}` is not supported (revolute, continuous, prismatic, fixed)"
                        ),
                    )
                }
                None => return err(element, "no type attribute"),
            };
            let end = |tag: &'static str| -> Result<usize, UrdfError> {
                let Some(c) = child(node, tag) else {
                    return err(&element, format!("no <{tag}> element"));
                };
                let Some(l) = c.attribute("link") else {
                    return err(&element, format!("<{tag}> has no link attribute"));
                };
                link_names.get(l).copied().ok_or_else(|| UrdfError {
                    element: element.clone(),
                    message: format!("{tag} link `{l}` is not a link of the robot"),
                })
            };
            let parent = end("parent")?;
            let child_link = end("child")?;
            if parent == child_link {
                return err(element, "parent and child are the same link (a loop)");
            }
            let origin = match child(node, "origin") {
                Some(o) => read_pose(o, &format!("{element} <origin>"))?,
                None => Pose::default(),
            };
            let axis = match child(node, "axis") {
                Some(a) if kind.is_movable() => {
                    let v =
                        triple(a, "xyz", &format!("{element} <axis>"))?.unwrap_or([1.0, 0.0, 0.0]);
                    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                    if !(n > 1e-12) {
                        return err(element, "the axis is zero");
                    }
                    [v[0] / n, v[1] / n, v[2] / n]
                }
                _ => [1.0, 0.0, 0.0],
            };
            let mimic = match child(node, "mimic") {
                None => None,
                Some(_) if !kind.is_movable() => {
                    warnings.push(format!(
                        "{element}: a fixed joint with a <mimic> element: the <mimic> has no effect"
                    ));
                    None
                }
                Some(m) => {
                    let e = format!("{element} <mimic>");
                    let Some(of) = m.attribute("joint") else {
                        return err(e, "no joint attribute");
                    };
                    let attr = |a: &str, default: f64| match m.attribute(a) {
                        Some(t) => number(t, &e, a),
                        None => Ok(default),
                    };
                    Some((of, attr("multiplier", 1.0)?, attr("offset", 0.0)?))
                }
            };
            let limit = match child(node, "limit") {
                Some(l) if kind.is_movable() => {
                    let e = format!("{element} <limit>");
                    let attr = |a: &str| -> Result<Option<f64>, UrdfError> {
                        l.attribute(a).map(|t| number(t, &e, a)).transpose()
                    };
                    let positions = kind != JointType::Continuous;
                    // a velocity or effort of 0, or lower = upper (exporters write
                    // `lower="0" upper="0" effort="0" velocity="0"` when they know no limits),
                    // is no limit
                    let rate = |a: &str| -> Result<Option<f64>, UrdfError> {
                        Ok(attr(a)?.filter(|v| *v > 0.0))
                    };
                    let (lower, upper) = match (attr("lower")?, attr("upper")?) {
                        (Some(lo), Some(up)) if lo == up => (None, None),
                        (Some(lo), Some(up)) if lo > up => {
                            return err(e, format!("lower {lo} is above upper {up}"))
                        }
                        _ if !positions => (None, None),
                        bounds => bounds,
                    };
                    Some(JointLimit {
                        lower,
                        upper,
                        velocity: rate("velocity")?,
                        effort: rate("effort")?,
                    })
                }
                _ => None,
            };
            joint_names.insert(name, joints.len());
            mimics.push(mimic);
            joints.push(Joint {
                name: name.to_string(),
                kind,
                parent,
                child: child_link,
                origin,
                axis,
                mimic: None,
                limit,
            });
        }
        resolve_mimics(&mut joints, &mimics, &joint_names)?;
        // the tree: one parent per link, one root, everything reachable
        let mut parent_joint: Vec<Option<usize>> = vec![None; links.len()];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
        for (j, joint) in joints.iter().enumerate() {
            if let Some(other) = parent_joint[joint.child] {
                return err(
                    format!("link `{}`", links[joint.child].name),
                    format!(
                        "the child of two joints, `{}` and `{}` (a loop: URDF describes trees)",
                        joints[other].name, joint.name
                    ),
                );
            }
            parent_joint[joint.child] = Some(j);
            children[joint.parent].push(j);
        }
        let roots: Vec<usize> = (0..links.len())
            .filter(|&l| parent_joint[l].is_none())
            .collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] => return err("<robot>", "every link is some joint's child (a loop)"),
            many => {
                let names: Vec<&str> = many.iter().map(|&l| links[l].name.as_str()).collect();
                return err(
                    "<robot>",
                    format!("more than one root link (links that are no joint's child): {names:?}"),
                );
            }
        };
        let mut order = Vec::with_capacity(joints.len());
        let mut stack = vec![root];
        let mut seen = vec![false; links.len()];
        // bounded: every link is pushed at most once (one parent each)
        while let Some(l) = stack.pop() {
            seen[l] = true;
            let kids = &mut children[l];
            kids.sort_by(|&a, &b| joints[a].name.as_bytes().cmp(joints[b].name.as_bytes()));
            for &j in kids.iter().rev() {
                stack.push(joints[j].child);
            }
            if let Some(j) = parent_joint[l] {
                order.push(j);
            }
        }
        if let Some(l) = (0..links.len()).find(|&l| !seen[l]) {
            return err(
                format!("link `{}`", links[l].name),
                format!(
                    "not connected to the root link `{}` (its joints form a loop)",
                    links[root].name
                ),
            );
        }
        Ok(Robot {
            name: robot.attribute("name").unwrap_or("").to_string(),
            links,
            joints,
            root,
            order,
            warnings,
        })
    }

    /// Hold joint `name` fixed at `value` (rad or m): it becomes a `fixed` joint whose origin
    /// is the joint's origin moved by `value` about (revolute, continuous) or along (prismatic)
    /// its axis, `R' = R · Rot(a, value)` or `p' = p + R a value`, so the bodies it carries are
    /// merged like those of any fixed joint. Errors: no such joint, a fixed joint, a joint
    /// that mimics another or is mimicked (lock its leader and followers together is not
    /// supported), a value outside the joint's position limits.
    pub fn lock(&mut self, name: &str, value: f64) -> Result<(), UrdfError> {
        let e = format!("joint `{name}`");
        let Some(j) = self.joint(name) else {
            return err(
                e,
                format!(
                    "there is no such joint to lock (movable joints: {:?})",
                    self.movable()
                        .iter()
                        .map(|&j| self.joints[j].name.as_str())
                        .collect::<Vec<_>>()
                ),
            );
        };
        if !value.is_finite() {
            return err(e, format!("cannot be locked at {value}"));
        }
        let joint = &self.joints[j];
        if !joint.kind.is_movable() {
            return err(e, "is a fixed joint already");
        }
        if let Some(m) = joint.mimic {
            return err(
                e,
                format!(
                    "follows `{}` through <mimic>: lock that joint",
                    self.joints[m.joint].name
                ),
            );
        }
        if let Some(f) = self
            .joints
            .iter()
            .find(|k| k.mimic.is_some_and(|m| m.joint == j))
        {
            return err(e, format!("is followed by `{}` through <mimic>", f.name));
        }
        if let Some(l) = joint.limit {
            let (lo, up) = (
                l.lower.unwrap_or(f64::NEG_INFINITY),
                l.upper.unwrap_or(f64::INFINITY),
            );
            if !(lo <= value && value <= up) {
                return err(
                    e,
                    format!("cannot be locked at {value}: its limits are [{lo}, {up}]"),
                );
            }
        }
        let r = joint.origin.rotation();
        let a = joint.axis;
        let mut origin = joint.origin;
        match joint.kind {
            JointType::Prismatic => {
                for i in 0..3 {
                    origin.xyz[i] += (0..3).map(|k| r[i][k] * a[k]).sum::<f64>() * value;
                }
            }
            _ => {
                let (sn, cs) = value.sin_cos();
                let rot = axis_rotation(&a, sn, cs);
                let m: Mat3 = std::array::from_fn(|i| {
                    std::array::from_fn(|jj| (0..3).map(|l| r[i][l] * rot[l][jj]).sum())
                });
                origin.rpy = rpy_of(&m);
            }
        }
        let joint = &mut self.joints[j];
        joint.origin = origin;
        joint.kind = JointType::Fixed;
        joint.limit = None;
        Ok(())
    }

    /// The movable joints, mimic joints included, depth-first from the root (parents before
    /// children).
    pub fn movable(&self) -> Vec<usize> {
        self.order
            .iter()
            .copied()
            .filter(|&j| self.joints[j].kind.is_movable())
            .collect()
    }

    /// The joints with a coordinate of their own, in coordinate order: the movable joints
    /// that mimic no other, depth-first from the root.
    pub fn coordinates(&self) -> Vec<usize> {
        self.order
            .iter()
            .copied()
            .filter(|&j| self.joints[j].kind.is_movable() && self.joints[j].mimic.is_none())
            .collect()
    }

    /// Index of the link named `name`.
    pub fn link(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of the joint named `name`.
    pub fn joint(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The joint whose child is link `l` (`None` for the root).
    pub fn parent_joint(&self, l: usize) -> Option<usize> {
        self.joints.iter().position(|j| j.child == l)
    }
}

/// Resolve the `<mimic>` elements as written (`mimics[j]`: the joint named, multiplier,
/// offset) into [`Joint::mimic`]: each one's independent joint, chains composed. Linear: a
/// chain is walked once, its joints resolved on the way back.
fn resolve_mimics(
    joints: &mut [Joint],
    mimics: &[Option<(&str, f64, f64)>],
    names: &HashMap<&str, usize>,
) -> Result<(), UrdfError> {
    // the joint each one's <mimic> names, checked
    let mut leader: Vec<Option<(usize, f64, f64)>> = vec![None; joints.len()];
    for (j, m) in mimics.iter().enumerate() {
        let Some((of, a, b)) = *m else { continue };
        let element = format!("joint `{}` <mimic>", joints[j].name);
        let Some(&l) = names.get(of) else {
            return err(element, format!("`{of}` is not a joint of the robot"));
        };
        if l == j {
            return err(element, "the joint mimics itself");
        }
        if !joints[l].kind.is_movable() {
            return err(
                element,
                format!("`{of}` is a fixed joint (only revolute, continuous and prismatic joints can be mimicked)"),
            );
        }
        leader[j] = Some((l, a, b));
    }
    // 0: not resolved, 1: on the chain being walked, 2: resolved
    let mut state = vec![0u8; joints.len()];
    let mut chain = Vec::new();
    for start in 0..joints.len() {
        if state[start] == 2 || leader[start].is_none() {
            continue;
        }
        chain.clear();
        let mut cur = start;
        // bounded: every joint joins the chain at most once (state 1 stops a loop)
        let resolved = loop {
            match leader[cur] {
                None => break None,
                Some(_) if state[cur] == 2 => break joints[cur].mimic,
                Some((next, _, _)) => {
                    if state[cur] == 1 {
                        let from = chain.iter().position(|&k| k == cur).unwrap_or(0);
                        let names: Vec<&str> = chain[from..]
                            .iter()
                            .map(|&k: &usize| joints[k].name.as_str())
                            .collect();
                        return err(
                            format!("joint `{}` <mimic>", joints[start].name),
                            format!(
                                "the mimic joints {names:?} follow each other in a loop (no joint of the loop has a coordinate)"
                            ),
                        );
                    }
                    state[cur] = 1;
                    chain.push(cur);
                    cur = next;
                }
            }
        };
        // `cur` is independent (resolved = None) or resolved to `resolved`
        let (root, mut a0, mut b0) = match resolved {
            None => (cur, 1.0, 0.0),
            Some(m) => (m.joint, m.multiplier, m.offset),
        };
        for &k in chain.iter().rev() {
            let (_, a, b) = leader[k].expect("on the chain");
            // q_k = a q_next + b with q_next = a0 q_root + b0
            (a0, b0) = (a * a0, a * b0 + b);
            joints[k].mimic = Some(Mimic {
                joint: root,
                multiplier: a0,
                offset: b0,
            });
            state[k] = 2;
        }
    }
    Ok(())
}

fn elements<'a, 'i>(
    node: roxmltree::Node<'a, 'i>,
    tag: &'static str,
) -> impl Iterator<Item = roxmltree::Node<'a, 'i>> {
    node.children()
        .filter(move |n| n.is_element() && n.tag_name().name() == tag)
}

fn child<'a, 'i>(
    node: roxmltree::Node<'a, 'i>,
    tag: &'static str,
) -> Option<roxmltree::Node<'a, 'i>> {
    elements(node, tag).next()
}

fn name_of<'a, 'i>(
    node: roxmltree::Node<'a, 'i>,
    what: &str,
    line: impl Fn(roxmltree::Node<'a, 'i>) -> u32,
) -> Result<&'a str, UrdfError> {
    match node.attribute("name") {
        Some(n) if !n.is_empty() => Ok(n),
        _ => err(
            format!("<{what}> at line {}", line(node)),
            "no name attribute",
        ),
    }
}

fn number(text: &str, element: &str, attr: &str) -> Result<f64, UrdfError> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => err(element, format!("{attr} = {v} is not a finite number")),
        Err(_) => err(element, format!("{attr} = `{text}` is not a number")),
    }
}

/// Three numbers in attribute `attr` (`None` if absent).
fn triple(node: roxmltree::Node, attr: &str, element: &str) -> Result<Option<[f64; 3]>, UrdfError> {
    let Some(text) = node.attribute(attr) else {
        return Ok(None);
    };
    let parts: Vec<&str> = text.split_whitespace().collect();
    if parts.len() != 3 {
        return err(element, format!("{attr} = `{text}` needs three numbers"));
    }
    let mut v = [0.0; 3];
    for (x, p) in v.iter_mut().zip(&parts) {
        *x = number(p, element, attr)?;
    }
    Ok(Some(v))
}

fn read_pose(node: roxmltree::Node, element: &str) -> Result<Pose, UrdfError> {
    Ok(Pose {
        xyz: triple(node, "xyz", element)?.unwrap_or_default(),
        rpy: triple(node, "rpy", element)?.unwrap_or_default(),
    })
}

fn read_inertial(
    node: roxmltree::Node,
    link: &str,
    warnings: &mut Vec<String>,
) -> Result<Inertial, UrdfError> {
    let element = format!("{link} <inertial>");
    let Some(m) = child(node, "mass") else {
        return err(element, "no <mass> element");
    };
    let Some(mv) = m.attribute("value") else {
        return err(element, "<mass> has no value attribute");
    };
    let mass = number(mv, &element, "mass")?;
    let origin = match child(node, "origin") {
        Some(o) => read_pose(o, &format!("{element} <origin>"))?,
        None => Pose::default(),
    };
    let Some(i) = child(node, "inertia") else {
        return err(element, "no <inertia> element");
    };
    let mut v = [0.0; 6];
    for (x, key) in v.iter_mut().zip(["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]) {
        let Some(t) = i.attribute(key) else {
            return err(element, format!("<inertia> has no {key} attribute"));
        };
        *x = number(t, &element, key)?;
    }
    let inertia = [[v[0], v[1], v[2]], [v[1], v[3], v[4]], [v[2], v[4], v[5]]];
    if mass < 0.0 {
        return err(element, format!("mass = {mass:.6e} is negative"));
    }
    if mass == 0.0 && v.iter().any(|x| *x != 0.0) {
        return err(
            element,
            "mass = 0 with a non-zero inertia (a massless frame has all inertia entries 0)",
        );
    }
    if mass > 0.0 {
        match check_inertia(&inertia) {
            InertiaCheck::Valid => {}
            InertiaCheck::NotSemidefinite(m) => {
                return err(
                    element,
                    format!(
                        "the inertia [[{:.6e}, {:.6e}, {:.6e}], [{:.6e}, {:.6e}, {:.6e}], [{:.6e}, {:.6e}, {:.6e}]] is not positive semidefinite: principal moments {:.6e}, {:.6e}, {:.6e} (the smallest may be at most {INERTIA_TOLERANCE:e} × the largest below 0)",
                        v[0], v[1], v[2], v[1], v[3], v[4], v[2], v[4], v[5], m[0], m[1], m[2]
                    ),
                );
            }
            InertiaCheck::NotTriangle(m) => warnings.push(format!(
                "{element}: the principal moments {:.6e}, {:.6e}, {:.6e} violate the triangle inequality ({:.6e} > {:.6e} + {:.6e}): no mass distribution has this inertia",
                m[0], m[1], m[2], m[2], m[0], m[1]
            )),
        }
    }
    Ok(Inertial {
        mass,
        origin,
        inertia,
    })
}

/// What [`check_inertia`] found; the principal moments in increasing order, in the units of
/// the inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
enum InertiaCheck {
    Valid,
    NotSemidefinite([f64; 3]),
    NotTriangle([f64; 3]),
}

/// The module docs' inertia test: the eigenvalues of `a / max |a_ij|` (so that no value
/// underflows or overflows), against [`INERTIA_TOLERANCE`] times the largest.
fn check_inertia(a: &Mat3) -> InertiaCheck {
    let s = a.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    if s == 0.0 {
        return InertiaCheck::Valid; // a point mass
    }
    let scaled = nalgebra::Matrix3::from_fn(|i, j| 0.5 * (a[i][j] + a[j][i]) / s);
    let ev = scaled.symmetric_eigenvalues();
    let mut e = [ev[0], ev[1], ev[2]];
    e.sort_by(f64::total_cmp);
    let moments = [e[0] * s, e[1] * s, e[2] * s];
    let tol = INERTIA_TOLERANCE * e[2].abs();
    if !(e[0] >= -tol) {
        InertiaCheck::NotSemidefinite(moments)
    } else if !(e[2] <= e[0] + e[1] + tol) {
        InertiaCheck::NotTriangle(moments)
    } else {
        InertiaCheck::Valid
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain(extra_joint: &str, inertial2: &str) -> String {
        format!(
            r#"<robot name="t">
  <link name="base"/>
  <link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="b">{inertial2}</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 2"/></joint>
  {extra_joint}
</robot>"#
        )
    }

    const GOOD_B: &str = r#"<inertial><origin xyz="0 0 0.5" rpy="0 1.5707963 0"/><mass value="2"/><inertia ixx="1" ixy="0" ixz="0" iyy="2" iyz="0" izz="3"/></inertial>"#;

    #[test]
    fn reads_a_chain() {
        let r = Robot::parse(&chain(
            r#"<joint name="j2" type="prismatic"><parent link="a"/><child link="b"/><origin xyz="1 0 0"/></joint>"#,
            GOOD_B,
        ))
        .unwrap();
        assert_eq!(r.links[r.root].name, "base");
        assert_eq!(r.movable(), vec![0, 1]);
        assert_eq!(r.joints[0].axis, [0.0, 0.0, 1.0]);
        assert_eq!(r.joints[1].axis, [1.0, 0.0, 0.0], "default axis");
        assert_eq!(r.joints[1].origin.xyz, [1.0, 0.0, 0.0]);
        let b = r.links[2].inertial.unwrap();
        assert_eq!((b.mass, b.origin.xyz[2], b.inertia[2][2]), (2.0, 0.5, 3.0));
        assert!(r.links[0].inertial.is_none());
    }

    #[test]
    fn rpy_is_z_y_x() {
        // yaw 90°: x → y
        let r = rpy_matrix([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        assert!((r[1][0] - 1.0).abs() < 1e-15 && r[0][0].abs() < 1e-15);
        // roll then pitch: R_y(p) R_x(r) e_y = R_y(p) (0, cos r, sin r)
        let (rr, pp) = (0.3, -0.7);
        let m = rpy_matrix([rr, pp, 0.0]);
        let e = [m[0][1], m[1][1], m[2][1]];
        let want = [rr.sin() * pp.sin(), rr.cos(), rr.sin() * pp.cos()];
        for i in 0..3 {
            assert!((e[i] - want[i]).abs() < 1e-15);
        }
    }

    fn bad(extra: &str, inertial2: &str) -> String {
        Robot::parse(&chain(extra, inertial2))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn bad_descriptions_name_the_element() {
        let j2 = |ty: &str| {
            format!(r#"<joint name="j2" type="{ty}"><parent link="a"/><child link="b"/></joint>"#)
        };
        let e = bad(&j2("floating"), GOOD_B);
        assert!(e.contains("joint `j2`") && e.contains("floating"), "{e}");
        let e = bad(&j2("planar"), GOOD_B);
        assert!(e.contains("joint `j2`") && e.contains("planar"), "{e}");
        let e = bad(
            r#"<joint name="j2" type="fixed"><child link="b"/></joint>"#,
            GOOD_B,
        );
        assert!(e.contains("joint `j2`") && e.contains("no <parent>"), "{e}");
        let e = bad(
            r#"<joint name="j2" type="fixed"><parent link="zz"/><child link="b"/></joint>"#,
            GOOD_B,
        );
        assert!(e.contains("`zz`") && e.contains("not a link"), "{e}");
        // a loop: b → a while a is already base's child
        let e = bad(
            &format!(
                "{}<joint name=\"j3\" type=\"fixed\"><parent link=\"b\"/><child link=\"a\"/></joint>",
                j2("fixed")
            ),
            GOOD_B,
        );
        assert!(e.contains("link `a`") && e.contains("loop"), "{e}");
        // a disconnected cycle
        let e = Robot::parse(
            r#"<robot name="t"><link name="r"/><link name="a"/><link name="b"/>
            <joint name="x" type="fixed"><parent link="a"/><child link="b"/></joint>
            <joint name="y" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("loop"), "{e}");
        let e = bad(
            &j2("fixed"),
            r#"<inertial><mass value="-1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#,
        );
        assert!(e.contains("link `b`") && e.contains("negative"), "{e}");
        let e = bad(
            &j2("fixed"),
            r#"<inertial><mass value="0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#,
        );
        assert!(e.contains("link `b`") && e.contains("mass = 0"), "{e}");
        let e = bad(
            &j2("fixed"),
            r#"<inertial><mass value="1"/><inertia ixx="1" ixy="2" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#,
        );
        assert!(
            e.contains("link `b`") && e.contains("not positive semidefinite"),
            "{e}"
        );
        let e = bad(
            &j2("fixed"),
            r#"<inertial><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#,
        );
        assert!(e.contains("link `b`") && e.contains("no <mass>"), "{e}");
        let e = bad(&j2("fixed"), r#"<inertial><mass value="1"/></inertial>"#);
        assert!(e.contains("link `b`") && e.contains("no <inertia>"), "{e}");
        let e = bad(
            &j2("fixed"),
            r#"<inertial><mass value="x1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#,
        );
        assert!(e.contains("`x1` is not a number"), "{e}");
        let e = bad(
            r#"<joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/></joint>"#,
            GOOD_B,
        );
        assert!(
            e.contains("joint `j2`") && e.contains("axis is zero"),
            "{e}"
        );
        let e = bad(
            r#"<joint name="j2" type="fixed"><parent link="a"/><child link="b"/><origin xyz="1 2"/></joint>"#,
            GOOD_B,
        );
        assert!(
            e.contains("joint `j2` <origin>") && e.contains("three numbers"),
            "{e}"
        );
        let e = bad(&j2("fixed").replace("j2", "j1"), GOOD_B);
        assert!(
            e.contains("joint `j1`") && e.contains("second joint"),
            "{e}"
        );
        let e = Robot::parse("<robot><link name='a'/><link name='b'/></robot>")
            .unwrap_err()
            .to_string();
        assert!(e.contains("more than one root"), "{e}");
        assert!(Robot::parse("<robot><link").is_err());
    }

    fn with_inertia(mass: &str, i: [&str; 6]) -> Result<Robot, UrdfError> {
        Robot::parse(&chain(
            r#"<joint name="j2" type="fixed"><parent link="a"/><child link="b"/></joint>"#,
            &format!(
                r#"<inertial><mass value="{mass}"/><inertia ixx="{}" ixy="{}" ixz="{}" iyy="{}" iyz="{}" izz="{}"/></inertial>"#,
                i[0], i[1], i[2], i[3], i[4], i[5]
            ),
        ))
    }

    #[test]
    fn semidefinite_inertias_are_accepted_as_pinocchio_accepts_them() {
        // a point mass, a thin rod along z, a rod along a diagonal (ixx = iyy = ixy)
        for i in [
            ["0", "0", "0", "0", "0", "0"],
            ["1e-4", "0", "0", "1e-4", "0", "0"],
            ["0.5", "-0.5", "0", "0.5", "0", "1"],
            // tiny and huge scales are tested on the scaled matrix
            ["1e-300", "0", "0", "2e-300", "0", "3e-300"],
            ["1e300", "0", "0", "1e300", "0", "1.5e300"],
            // rounding noise below the tolerance: λ_min = −1e-7 λ_max
            ["1", "0", "0", "1", "0", "-1e-7"],
        ] {
            let r = with_inertia("0.3", i).unwrap_or_else(|e| panic!("{i:?}: {e}"));
            assert!(r.warnings.is_empty(), "{i:?}: {:?}", r.warnings);
        }
        // a point mass of 1e-9 kg (SO-101's gripper frame)
        assert!(with_inertia("1e-9", ["0"; 6]).is_ok());
    }

    #[test]
    fn indefinite_inertias_are_errors_with_short_numbers() {
        let e = with_inertia("1", ["1e-300", "2e-300", "0", "1e-300", "0", "1e-300"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("link `b`") && e.contains("not positive semidefinite"),
            "{e}"
        );
        assert!(
            e.contains("1.000000e-300") && e.contains("-1.000000e-300"),
            "{e}"
        );
        assert!(e.len() < 400, "{} characters: {e}", e.len());
        let e = with_inertia("1", ["1", "0", "0", "1", "0", "-1e-3"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("-1.000000e-3"), "{e}");
        let e = with_inertia("-1e-300", ["0"; 6]).unwrap_err().to_string();
        assert!(e.contains("mass = -1.000000e-300 is negative"), "{e}");
    }

    #[test]
    fn the_triangle_inequality_is_a_warning() {
        let r = with_inertia("1", ["1", "0", "0", "1", "0", "3"]).unwrap();
        assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
        let w = &r.warnings[0];
        assert!(
            w.contains("link `b`") && w.contains("triangle inequality") && w.contains("3.000000e0"),
            "{w}"
        );
        // equality (a thin rod, a flat plate) is no violation
        assert!(with_inertia("1", ["1", "0", "0", "1", "0", "2"])
            .unwrap()
            .warnings
            .is_empty());
    }

    const J4_FIXED: &str =
        r#"<joint name="j4" type="fixed"><parent link="c"/><child link="d"/></joint>"#;

    /// base → a (j1, revolute) → b (j2, mimic) → c (j3) → d (the joint `j4`).
    fn mimic_robot(j2_mimic: &str, j3: &str, j4: &str) -> Result<Robot, UrdfError> {
        let inertial = r#"<inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#;
        Robot::parse(&format!(
            r#"<robot name="m"><link name="base"/><link name="a">{inertial}</link><link name="b">{inertial}</link><link name="c">{inertial}</link><link name="d">{inertial}</link>
            <joint name="j1" type="revolute"><parent link="base"/><child link="a"/></joint>
            <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>{j2_mimic}</joint>
            <joint name="j3" type="{j3}"><parent link="b"/><child link="c"/></joint>
            {j4}</robot>"#
        ))
    }

    #[test]
    fn mimic_joints_follow_their_leader() {
        let r = mimic_robot(r#"<mimic joint="j1"/>"#, "prismatic", J4_FIXED).unwrap();
        assert_eq!(
            r.joints[1].mimic,
            Some(Mimic {
                joint: 0,
                multiplier: 1.0,
                offset: 0.0
            }),
            "defaults 1 and 0"
        );
        assert_eq!(r.coordinates(), vec![0, 2]);
        assert_eq!(r.movable(), vec![0, 1, 2]);
        // a chain j4 → j2 → j1 is composed: q4 = 3 (−2 q1 + 0.5) + 0.1
        let r = mimic_robot(
            r#"<mimic joint="j1" multiplier="-2" offset="0.5"/>"#,
            "revolute",
            r#"<joint name="j4" type="continuous"><parent link="c"/><child link="d"/><mimic joint="j2" multiplier="3" offset="0.1"/></joint>"#,
        )
        .unwrap();
        let m = r.joints[3].mimic.unwrap();
        assert_eq!(m.joint, 0);
        assert!(
            (m.multiplier + 6.0).abs() < 1e-15 && (m.offset - 1.6).abs() < 1e-15,
            "{m:?}"
        );
        assert_eq!(r.coordinates(), vec![0, 2]);
        // a <mimic> on a fixed joint: a warning, no effect
        let r = mimic_robot(
            "",
            "revolute",
            &J4_FIXED.replace("</joint>", r#"<mimic joint="j1"/></joint>"#),
        )
        .unwrap();
        assert!(r.joints[3].mimic.is_none());
        assert_eq!(r.warnings.len(), 1);
        assert!(r.warnings[0].contains("joint `j4`") && r.warnings[0].contains("no effect"));
    }

    #[test]
    fn bad_mimics_are_errors_naming_the_joint() {
        let e = |m: &str, j3: &str| mimic_robot(m, j3, J4_FIXED).unwrap_err().to_string();
        let s = e(r#"<mimic joint="nope"/>"#, "revolute");
        assert!(
            s.contains("joint `j2` <mimic>") && s.contains("`nope` is not a joint"),
            "{s}"
        );
        let s = e(r#"<mimic joint="j3"/>"#, "fixed");
        assert!(
            s.contains("joint `j2` <mimic>") && s.contains("`j3` is a fixed joint"),
            "{s}"
        );
        let s = e(r#"<mimic joint="j2"/>"#, "revolute");
        assert!(s.contains("mimics itself"), "{s}");
        let s = e(r#"<mimic/>"#, "revolute");
        assert!(s.contains("no joint attribute"), "{s}");
        let s = e(r#"<mimic joint="j1" multiplier="two"/>"#, "revolute");
        assert!(s.contains("multiplier = `two` is not a number"), "{s}");
        // a loop of mimics: j2 → j3 → j2
        let s = Robot::parse(
            r#"<robot name="m"><link name="base"/><link name="a"/><link name="b"/><link name="c"/>
            <joint name="j1" type="revolute"><parent link="base"/><child link="a"/></joint>
            <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><mimic joint="j3"/></joint>
            <joint name="j3" type="revolute"><parent link="b"/><child link="c"/><mimic joint="j2"/></joint></robot>"#,
        )
        .unwrap_err()
        .to_string();
        assert!(
            s.contains("loop") && s.contains("\"j2\"") && s.contains("\"j3\""),
            "{s}"
        );
    }

    #[test]
    fn a_chain_ten_thousand_deep_is_read_without_recursion() {
        // alternating revolute and fixed joints, and a chain of 10^4 mimic joints
        let n = 10_000;
        let mut s = String::from("<robot name=\"deep\"><link name=\"l0\"/>");
        for i in 1..=n {
            s.push_str(&format!("<link name=\"l{i}\"/>"));
        }
        for i in 1..=n {
            let kind = if i % 2 == 1 { "revolute" } else { "fixed" };
            let mimic = if i > 2 && i % 2 == 1 {
                format!(
                    "<mimic joint=\"j{}\" multiplier=\"1\" offset=\"0.001\"/>",
                    i - 2
                )
            } else {
                String::new()
            };
            s.push_str(&format!(
                "<joint name=\"j{i}\" type=\"{kind}\"><parent link=\"l{}\"/><child link=\"l{i}\"/>{mimic}</joint>",
                i - 1
            ));
        }
        s.push_str("</robot>");
        let r = Robot::parse(&s).unwrap();
        assert_eq!(r.order.len(), n);
        assert_eq!(r.coordinates(), vec![0]);
        assert_eq!(r.movable().len(), n / 2);
        let last = r.joints[n - 2].mimic.unwrap();
        assert_eq!(last.joint, 0);
        assert!(
            (last.offset - 0.001 * (n / 2 - 1) as f64).abs() < 1e-9,
            "{last:?}"
        );
    }
}
