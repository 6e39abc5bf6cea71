//! The problem-file schema (TOML, serde): system, deterministic optimal control problem,
//! solver, uncertainty and Pareto-front settings. `problems/two_link.toml` is the paper's robot
//! arm and is embedded in the binary as the default ([`ProblemFile::builtin`]).
//!
//! This module only describes and checks the file: numbers finite and in range, sizes
//! consistent, names known — every message names its key. Turning a file into a system, a
//! transcription and a front is the application layer's job ([`crate::app`]).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::config::{MethodSettings, NewtonSettings, ParetoSettings};
use crate::error::Error;
use crate::solver::{SolverKind, SolverSettings};

/// The built-in default problem (the paper's two-link arm).
pub const TWO_LINK_TOML: &str = include_str!("../problems/two_link.toml");

/// A whole problem file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemFile {
    /// Where the file came from (a path, or a description for texts); set by
    /// [`ProblemFile::parse`], prefixed to the errors of building its system.
    #[serde(skip)]
    pub origin: String,
    /// Folder that relative paths in the file are relative to (`None` for texts).
    #[serde(skip)]
    pub base_dir: Option<std::path::PathBuf>,
    /// `name`: the problem's name (in outputs and `front.json`).
    pub name: String,
    /// `description`: free text (optional).
    #[serde(default)]
    pub description: String,
    /// `[system]`: the mechanical system.
    pub system: SystemSpec,
    /// `[ocp]`: the optimal control problem (horizon, intervals, boundary states, control bounds).
    pub ocp: OcpSection,
    /// `[solver]`: the NLP solver and its options (Ipopt by default).
    #[serde(default)]
    pub solver: SolverSection,
    /// `[uncertainty]`: the uncertain parameters and the sample rule (none: deterministic only).
    #[serde(default)]
    pub uncertainty: Option<crate::uncertainty::UncertaintySpec>,
    /// `[pareto]`: the front settings (the defaults when absent).
    #[serde(default)]
    pub pareto: Option<ParetoSettings>,
    /// Settings of the other front methods (`dmoc pareto --method`).
    #[serde(default)]
    pub methods: Option<MethodSettings>,
    /// `[classes]`: the search for homotopy classes (`dmoc classes`, `--global`).
    #[serde(default)]
    pub classes: Option<crate::config::ClassSettings>,
}

/// The mechanical system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SystemSpec {
    /// The two-link manipulator (see [`crate::mechanics::robot_arm`]).
    TwoLinkArm {
        /// Gravity in m/s².
        gravity: f64,
        /// Nominal link lengths `L₁, L₂` in m.
        lengths: [f64; 2],
        /// Link masses `m₁, m₂` in kg.
        masses: [f64; 2],
    },
    /// A cart-pole (see [`crate::mechanics::cart_pole`]); parameters `m_cart, m_pole, l_pole`.
    CartPole {
        /// Gravity in m/s².
        gravity: f64,
        /// Cart mass in kg.
        cart_mass: f64,
        /// Nominal pole mass in kg.
        pole_mass: f64,
        /// Pole length in m.
        pole_length: f64,
    },
    /// Any Lagrangian system written as expressions (see
    /// [`crate::mechanics::symbolic`]): `L = ½ q̇ᵀM(q; p)q̇ − V(q; p)`, `f = B(p) u`.
    Lagrangian {
        /// Names of the `n ≥ 1` generalized coordinates.
        coordinates: Vec<String>,
        /// Parameter names with their nominal values (any names; uncertain parameters refer
        /// to them).
        #[serde(default)]
        parameters: BTreeMap<String, f64>,
        /// `n × n` symmetric mass matrix: expressions of the coordinates and parameters.
        mass_matrix: Vec<Vec<Scalar>>,
        /// Potential energy: an expression of the coordinates and parameters.
        potential: Scalar,
        /// `n × m` input map `B` (`f = B u`): numbers or expressions of the parameters.
        input_matrix: Vec<Vec<Scalar>>,
        /// The coordinates that are angles (rad): their final configurations are wound by
        /// whole turns in the search for classes (`dmoc classes`). Default: none.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        angles: Vec<String>,
    },
    /// A robot described in URDF (see [`crate::mechanics::urdf`]): the coordinates are its
    /// movable joints in depth-first order; parameters `payload.mass` and the uncertain
    /// `LINK.mass`, `LINK.com_x|y|z`, `JOINT.origin_x|y|z`, nominal values from the file.
    Urdf {
        /// The URDF file, relative to the problem file.
        file: String,
        /// The end-effector link of `ocp.target` (default: the last link depth-first).
        #[serde(default)]
        frame: Option<String>,
        /// Gravity vector in m/s² (default `[0, 0, -9.81]`).
        #[serde(default = "default_gravity")]
        gravity: [f64; 3],
        /// Joints with a torque/force (default: every movable joint).
        #[serde(default)]
        actuated: Option<Vec<String>>,
        /// Nominal payload mass at the frame origin in kg (parameter `payload.mass`).
        #[serde(default)]
        payload: f64,
        /// Joints held fixed at a value, `{ joint_name = value, … }` (rad or m): each becomes
        /// a fixed joint at that value, so a 7-joint arm can be reduced without editing its
        /// URDF.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        locked: Option<std::collections::BTreeMap<String, f64>>,
    },
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// A number or an expression (text).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Scalar {
    /// A number.
    Number(f64),
    /// An expression (text) in the names the section allows.
    Expr(String),
}

impl Scalar {
    /// As expression text (numbers in full precision).
    pub fn text(&self) -> String {
        match self {
            Scalar::Number(v) => format!("{v:?}"),
            Scalar::Expr(s) => s.clone(),
        }
    }
}

/// The deterministic optimal control problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OcpSection {
    /// Final time in s.
    pub t_final: f64,
    /// Number of time intervals `K` (`K + 1` nodes).
    pub intervals: usize,
    /// Initial configuration (one entry per coordinate).
    pub q0: Vec<f64>,
    /// Initial velocity (default: at rest).
    #[serde(default)]
    pub qdot0: Option<Vec<f64>>,
    /// Tip goal position (m): `[x, y]` for the two-link arm, `[x, y, z]` of the frame of a
    /// `urdf` system.
    #[serde(default)]
    pub target: Option<Vec<f64>>,
    /// Tip goal velocity (m/s), as `target` (a `urdf` system: default at rest).
    #[serde(default)]
    pub target_velocity: Option<Vec<f64>>,
    /// Goal configuration (a configuration task `r = (q − q_final, q̇ − q̇_final)`); the
    /// cart-pole's task, or the task of a `lagrangian` system without `terminal`.
    #[serde(default)]
    pub q_final: Option<Vec<f64>>,
    /// Goal velocity (default: at rest); with `q_final`.
    #[serde(default)]
    pub qdot_final: Option<Vec<f64>>,
    /// Terminal residual `r(q_N, q̇_N; p)` of a `lagrangian` system: expressions of the
    /// coordinates, their velocities `NAME_dot` and the parameters. `r = 0` in the
    /// deterministic problem; `Y = |r|²` is the miss under uncertainty.
    #[serde(default)]
    pub terminal: Option<Vec<String>>,
    /// Weights `wᵢ > 0` of the terminal residual's components in the miss under uncertainty,
    /// `Y = Σ wᵢ rᵢ²` (default: every `wᵢ = 1`), one per component, in the inverse squared
    /// units of the component (1/m², s²/rad², …): they make a sum of metres and radians per
    /// second a chosen one. The deterministic problem keeps `r = 0`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub terminal_weights: Option<Vec<f64>>,
    /// The unit of each terminal residual component (`"m"`, `"rad/s"`, …), for `front.json`'s
    /// `objectives` and the figures; overrides what dmoc knows (URDF and built-in systems
    /// know theirs; a `lagrangian` system's are not declared otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub terminal_units: Option<Vec<String>>,
    /// The unit of each control (`"N m"`, `"N"`, …), as `terminal_units`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_units: Option<Vec<String>>,
    /// Short names of the `terminal` components for reports (default `r0`, `r1`, …).
    #[serde(default)]
    pub terminal_names: Option<Vec<String>>,
    /// Configuration the initial guess interpolates towards (default: `q_final`, else `q0`).
    #[serde(default)]
    pub q_guess: Option<Vec<f64>>,
    /// A bound on every coordinate's change in one step of the DMOC nodes (rad or m; default
    /// none): keeps the solver from the far roots of the discrete Euler–Lagrange equations
    /// (`docs/resolution.md`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_step_change: Option<f64>,
    /// Where the limits of the motion come from: `"urdf"` (the robot's `<limit>` elements:
    /// positions at every node, velocities of every interval, efforts of every control; the
    /// default for a `urdf` system) or `"none"` (the default for every other system).
    /// `q_lower` … `u_upper` override what the URDF says.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits: Option<LimitsSource>,
    /// A fraction of every limit kept free (default 0): position ranges shrink by it at both
    /// ends (`lower + δ(upper − lower)`, `upper − δ(upper − lower)`), velocity and effort
    /// limits scale by `1 − δ`; `0 ≤ δ < 0.5`. Applies to the URDF's limits.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit_margin: Option<f64>,
    /// Lower position limits, one per coordinate (rad or m; `-inf` for none).
    #[serde(default, skip_serializing_if = "Option::is_none", with = "limit_list")]
    pub q_lower: Option<Vec<f64>>,
    /// Upper position limits, one per coordinate (rad or m; `inf` for none).
    #[serde(default, skip_serializing_if = "Option::is_none", with = "limit_list")]
    pub q_upper: Option<Vec<f64>>,
    /// Velocity limits `|q_{k+1} − q_k|/h ≤ qdot_max`, one per coordinate (rad/s or m/s;
    /// `inf` for none).
    #[serde(default, skip_serializing_if = "Option::is_none", with = "limit_list")]
    pub qdot_max: Option<Vec<f64>>,
    /// Lower control limits, one per control (N m or N; `-inf` for none); the same as
    /// `control_bounds.lower` (give one of the two).
    #[serde(default, skip_serializing_if = "Option::is_none", with = "limit_list")]
    pub u_lower: Option<Vec<f64>>,
    /// Upper control limits, one per control (N m or N; `inf` for none).
    #[serde(default, skip_serializing_if = "Option::is_none", with = "limit_list")]
    pub u_upper: Option<Vec<f64>>,
    /// Path constraints `[[ocp.path]]`, on every interval (`lagrangian` and `urdf` systems; for
    /// `urdf` ones with the link positions `frame_x/y/z("LINK")`, `mechanics/frame_path.rs`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub path: Vec<PathEntry>,
    /// Inverse-kinematics branch the initial guess of the two-link arm interpolates towards:
    /// 0 (θ ≈ (0.848, 2.294) for the default goal) or 1 (the mirrored elbow).
    #[serde(default)]
    pub ik_branch: usize,
    /// Optional bounds on every control component, for every interval.
    #[serde(default)]
    pub control_bounds: Option<ControlBounds>,
    /// Newton settings of the integrator steps.
    #[serde(default)]
    pub newton: NewtonSettings,
}

/// Where the limits of a motion come from (`ocp.limits`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LimitsSource {
    /// The URDF's `<limit>` elements.
    Urdf,
    /// No limits but the ones given in `[ocp]`.
    None,
}

/// Bounds of the controls (`ocp.control_bounds`), one entry per input, in the input's units
/// (N or N m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlBounds {
    /// Lower bound of each input.
    #[serde(with = "limit_list::plain")]
    pub lower: Vec<f64>,
    /// Upper bound of each input.
    #[serde(with = "limit_list::plain")]
    pub upper: Vec<f64>,
}

/// Lists of limits keep `±inf` through JSON (the MPI setup message, fingerprints), which has
/// no infinite numbers (`serde_json` writes them as `null`, which then does not read back):
/// a non-finite entry is written as the string `"inf"`, `"-inf"` or `"NaN"` and read back from
/// it; TOML's own `inf` reads as a number.
mod limit_list {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    enum Entry {
        Number(f64),
        Text(String),
    }

    fn entries(v: &[f64]) -> Vec<Entry> {
        v.iter()
            .map(|&x| match x.is_finite() {
                true => Entry::Number(x),
                false => Entry::Text(x.to_string()),
            })
            .collect()
    }

    fn numbers<E: serde::de::Error>(v: Vec<Entry>) -> Result<Vec<f64>, E> {
        v.into_iter()
            .map(|e| match e {
                Entry::Number(x) => Ok(x),
                Entry::Text(t) => t
                    .parse()
                    .map_err(|_| E::custom(format!("expected a number or inf, found \"{t}\""))),
            })
            .collect()
    }

    pub fn serialize<S: Serializer>(v: &Option<Vec<f64>>, s: S) -> Result<S::Ok, S::Error> {
        v.as_deref().map(entries).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
        Option::<Vec<Entry>>::deserialize(d)?
            .map(numbers)
            .transpose()
    }

    /// The same for a list that is always there.
    pub mod plain {
        use super::*;

        pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
            entries(v).serialize(s)
        }

        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
            numbers(Vec::<Entry>::deserialize(d)?)
        }
    }
}

/// One path constraint `lower ≤ expr ≤ upper` (either bound optional): an expression of the
/// coordinates, their `NAME_dot` velocities, the controls `u1 … um` and the parameters,
/// enforced on every interval at its midpoint `(q_k + q_{k+1})/2`, with the discrete velocity
/// `(q_{k+1} − q_k)/h` and the control `u_k`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathEntry {
    /// The expression.
    pub expr: String,
    /// Lower bound (none if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower: Option<f64>,
    /// Upper bound (none if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper: Option<f64>,
}

/// Which solver, with pass-through `key=value` options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SolverSection {
    /// `name`: `ipopt` or `sqp`.
    #[serde(default)]
    pub name: SolverKind,
    /// `options`: `key=value` strings passed to the solver (Ipopt options, or the SQP's).
    #[serde(default)]
    pub options: Vec<String>,
}

impl SolverSection {
    /// Solver settings for `kind` with this section's options applied (the options are only
    /// applied when `kind` is the file's own solver).
    pub fn settings(&self, kind: SolverKind) -> Result<SolverSettings, Error> {
        let mut s = SolverSettings::default();
        if kind == self.name {
            for o in &self.options {
                s.set(kind, o)?;
            }
        }
        Ok(s)
    }
}

/// `Err` naming `key` unless `v` is finite.
fn finite(key: &str, v: f64) -> Result<(), String> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(format!("{key} = {v} is not a finite number"))
    }
}

fn all_finite(key: &str, v: &[f64]) -> Result<(), String> {
    for (i, x) in v.iter().enumerate() {
        finite(&format!("{key}[{i}]"), *x)?;
    }
    Ok(())
}

/// `Err` naming `key` unless `v` has `len` finite entries.
fn fixed_len(key: &str, v: &[f64], len: usize) -> Result<(), String> {
    if v.len() != len {
        return Err(format!("{key} needs {len} entries, found {}", v.len()));
    }
    all_finite(key, v)
}

fn positive(key: &str, v: f64) -> Result<(), String> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(format!("{key} = {v} must be a positive finite number"))
    }
}

/// A TOML error as text, short whatever the file: toml's own form (the line, a caret under
/// the column, the message) when the line and the message are short, else the line, the
/// column, at most [`crate::input::EXCERPT_CHARS`] characters around it and the message cut
/// to [`LONG_TEXT`] characters (a 1 MiB expression with a stray quote would otherwise be
/// printed whole).
fn toml_error(text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim_end();
    let short_message = message.chars().count() <= LONG_TEXT;
    let Some(span) = e.span() else {
        return if short_message {
            e.to_string()
        } else {
            clip(message)
        };
    };
    let mut at = span.start.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let line_start = text[..at].rfind('\n').map_or(0, |k| k + 1);
    let line_end = text[at..].find('\n').map_or(text.len(), |k| at + k);
    if short_message && line_end - line_start <= LONG_TEXT {
        return e.to_string();
    }
    let line = text.as_bytes()[..line_start]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1;
    let column = text[line_start..at].chars().count() + 1;
    let near = crate::input::excerpt(&text[line_start..line_end], at - line_start)
        .unwrap_or_else(|| text[line_start..line_end].to_string());
    format!(
        "TOML parse error at line {line}, column {column}, near `{near}`: {}",
        clip(message)
    )
}

/// Lines and messages longer than this many characters are quoted in part.
const LONG_TEXT: usize = 160;

fn clip(text: &str) -> String {
    match text.char_indices().nth(LONG_TEXT) {
        None => text.to_string(),
        Some((k, _)) => format!("{}… ({} bytes in all)", &text[..k], text.len()),
    }
}

impl ProblemFile {
    /// A path named in the file (such as `system.file`), relative to the file's folder.
    pub fn path_of(&self, file: &str) -> std::path::PathBuf {
        match &self.base_dir {
            Some(dir) => dir.join(file),
            None => std::path::PathBuf::from(file),
        }
    }

    /// Parse TOML text (`origin` names the source in errors).
    pub fn parse(text: &str, origin: &str) -> Result<Self, Error> {
        let mut pf: ProblemFile = toml::from_str(text).map_err(|e| Error::Parse {
            path: origin.to_string(),
            message: toml_error(text, &e),
        })?;
        pf.origin = origin.to_string();
        pf.validate()?;
        Ok(pf)
    }

    /// Read a file.
    pub fn load(path: &std::path::Path) -> Result<Self, Error> {
        let text = crate::input::read_text(path, crate::input::InputKind::ProblemFile)?;
        let mut pf = Self::parse(&text, &path.display().to_string())?;
        pf.base_dir = Some(
            path.parent()
                .map(std::path::Path::to_path_buf)
                .unwrap_or_default(),
        );
        Ok(pf)
    }

    /// The embedded robot-arm problem (`problems/two_link.toml`; `tests/systems.rs` checks
    /// that it parses).
    pub fn builtin() -> Result<Self, Error> {
        Self::parse(TWO_LINK_TOML, "problems/two_link.toml (built in)")
    }

    /// Check every number and size that can be checked without building the system (the
    /// expressions are checked when the system is built, [`crate::app`]); the error
    /// ([`Error::Parse`] with the file's origin) names the key.
    pub fn validate(&self) -> Result<(), Error> {
        self.check().map_err(|message| Error::Parse {
            path: self.origin.clone(),
            message,
        })
    }

    fn check(&self) -> Result<(), String> {
        let o = &self.ocp;
        let dof = self.system.dof();
        if let SystemSpec::Lagrangian {
            coordinates,
            angles,
            ..
        } = &self.system
        {
            if coordinates.is_empty() {
                return Err("system.coordinates: at least one coordinate is needed".into());
            }
            for (i, c) in coordinates.iter().enumerate() {
                if coordinates[..i].contains(c) {
                    return Err(format!("system.coordinates: the name `{c}` is used twice"));
                }
            }
            for (i, a) in angles.iter().enumerate() {
                if !coordinates.contains(a) {
                    return Err(format!(
                        "system.angles: `{a}` is not a coordinate (coordinates: {})",
                        coordinates.join(", ")
                    ));
                }
                if angles[..i].contains(a) {
                    return Err(format!("system.angles: `{a}` is listed twice"));
                }
            }
        }
        if let Some(c) = &self.classes {
            c.validate().map_err(|e| e.to_string())?;
        }
        // a URDF system's dimension is known once its file is read (checked then)
        let sized = |key: &str, v: &[f64]| -> Result<(), String> {
            let Some(n) = dof else {
                return all_finite(key, v);
            };
            if v.len() != n {
                return Err(format!(
                    "{key} needs {n} entries (one per coordinate), found {}",
                    v.len()
                ));
            }
            all_finite(key, v)
        };
        sized("ocp.q0", &o.q0)?;
        if let Some(v) = &o.qdot0 {
            sized("ocp.qdot0", v)?;
        }
        if let Some(d) = o.max_step_change {
            if !(d > 0.0 && d.is_finite()) {
                return Err(format!(
                    "ocp.max_step_change = {d} must be a positive number (rad or m per step)"
                ));
            }
        }
        if let Some(v) = &o.q_guess {
            sized("ocp.q_guess", v)?;
        }
        if o.intervals < 2 || o.intervals > 100_000 {
            return Err(format!(
                "ocp.intervals = {} is out of range 2..=100000",
                o.intervals
            ));
        }
        positive("ocp.t_final", o.t_final)?;
        let h = o.t_final / o.intervals as f64;
        if !(1e-9..=1e6).contains(&h) {
            return Err(format!(
                "ocp.t_final / ocp.intervals = {h:e} s is outside the supported step range [1e-9, 1e6] s"
            ));
        }
        if o.ik_branch > 1 {
            return Err("ocp.ik_branch must be 0 or 1".into());
        }
        o.newton.validate().map_err(|e| format!("ocp.{e}"))?;
        if let Some(b) = &o.control_bounds {
            if b.lower.len() != b.upper.len() {
                return Err(format!(
                    "ocp.control_bounds: lower has {} entries, upper {}",
                    b.lower.len(),
                    b.upper.len()
                ));
            }
            for (i, (lo, up)) in b.lower.iter().zip(&b.upper).enumerate() {
                if lo.is_nan()
                    || up.is_nan()
                    || !(lo <= up)
                    || *lo == f64::INFINITY
                    || *up == f64::NEG_INFINITY
                {
                    return Err(format!(
                        "ocp.control_bounds[{i}]: [{lo}, {up}] is not an interval (lower ≤ upper, no NaN)"
                    ));
                }
            }
        }
        if o.limits == Some(LimitsSource::Urdf) && !matches!(self.system, SystemSpec::Urdf { .. }) {
            return Err(format!(
                "ocp.limits = \"urdf\" needs a urdf system (this one is {}); give ocp.q_lower, \
                 ocp.q_upper, ocp.qdot_max, ocp.u_lower or ocp.u_upper instead",
                self.system.kind_name()
            ));
        }
        if let Some(d) = o.limit_margin {
            if !(0.0..0.5).contains(&d) {
                return Err(format!(
                    "ocp.limit_margin = {d} is outside [0, 0.5) (a fraction of every limit)"
                ));
            }
        }
        if o.control_bounds.is_some() && (o.u_lower.is_some() || o.u_upper.is_some()) {
            return Err(
                "ocp.control_bounds and ocp.u_lower / ocp.u_upper both give control limits: \
                 give one of them"
                    .into(),
            );
        }
        for (key, v) in [
            ("q_lower", &o.q_lower),
            ("q_upper", &o.q_upper),
            ("qdot_max", &o.qdot_max),
            ("u_lower", &o.u_lower),
            ("u_upper", &o.u_upper),
        ] {
            if let Some(i) = v.iter().flatten().position(|x| x.is_nan()) {
                return Err(format!("ocp.{key}[{i}] is NaN"));
            }
        }
        if let Some(i) = o
            .terminal_weights
            .iter()
            .flatten()
            .position(|w| !(*w > 0.0 && w.is_finite()))
        {
            return Err(format!(
                "ocp.terminal_weights[{i}] must be positive and finite (a weight of the miss)"
            ));
        }
        if let Some(i) = o.qdot_max.iter().flatten().position(|x| !(*x > 0.0)) {
            return Err(format!(
                "ocp.qdot_max[{i}] must be positive (inf for no limit)"
            ));
        }
        let q_task = || -> Result<(), String> {
            let Some(q) = &o.q_final else {
                return Err(format!(
                    "the {} system needs ocp.q_final (and optional ocp.qdot_final){}",
                    self.system.kind_name(),
                    match self.system {
                        SystemSpec::Lagrangian { .. } => " or ocp.terminal",
                        SystemSpec::Urdf { .. } => " or ocp.target",
                        _ => "",
                    }
                ));
            };
            sized("ocp.q_final", q)?;
            if let Some(v) = &o.qdot_final {
                sized("ocp.qdot_final", v)?;
            }
            Ok(())
        };
        match &self.system {
            SystemSpec::TwoLinkArm {
                gravity,
                lengths,
                masses,
            } => {
                finite("system.gravity", *gravity)?;
                for i in 0..2 {
                    positive(&format!("system.lengths[{i}]"), lengths[i])?;
                    positive(&format!("system.masses[{i}]"), masses[i])?;
                }
                let (Some(t), Some(v)) = (&o.target, &o.target_velocity) else {
                    return Err("the two-link arm needs ocp.target and ocp.target_velocity".into());
                };
                fixed_len("ocp.target", t, 2)?;
                fixed_len("ocp.target_velocity", v, 2)?;
                if o.q_final.is_some() || o.qdot_final.is_some() || o.terminal.is_some() {
                    return Err(
                        "the two-link arm's task is ocp.target, not ocp.q_final or ocp.terminal"
                            .into(),
                    );
                }
            }
            SystemSpec::CartPole {
                gravity,
                cart_mass,
                pole_mass,
                pole_length,
            } => {
                finite("system.gravity", *gravity)?;
                positive("system.cart_mass", *cart_mass)?;
                positive("system.pole_mass", *pole_mass)?;
                positive("system.pole_length", *pole_length)?;
                if o.target.is_some() || o.target_velocity.is_some() || o.terminal.is_some() {
                    return Err("the cart-pole's task is ocp.q_final, not ocp.target".into());
                }
                q_task()?;
            }
            SystemSpec::Lagrangian {
                coordinates,
                parameters,
                ..
            } => {
                if coordinates.is_empty() {
                    return Err("system.coordinates: at least one coordinate is needed".into());
                }
                for (k, v) in parameters {
                    finite(&format!("system.parameters.{k}"), *v)?;
                }
                if o.target.is_some() || o.target_velocity.is_some() {
                    return Err(
                        "ocp.target is the two-link arm's task; a lagrangian system uses ocp.terminal or ocp.q_final"
                            .into(),
                    );
                }
                match (&o.terminal, &o.q_final) {
                    (Some(_), Some(_)) => {
                        return Err("give either ocp.terminal or ocp.q_final, not both".into())
                    }
                    (Some(t), None) if t.is_empty() => {
                        return Err(
                            "ocp.terminal: at least one residual expression is needed".into()
                        )
                    }
                    (Some(t), None) => {
                        if let Some(n) = &o.terminal_names {
                            if n.len() != t.len() {
                                return Err(format!(
                                    "ocp.terminal_names has {} names for {} ocp.terminal components",
                                    n.len(),
                                    t.len()
                                ));
                            }
                        }
                        if o.qdot_final.is_some() {
                            return Err(
                                "ocp.qdot_final goes with ocp.q_final, not ocp.terminal".into()
                            );
                        }
                    }
                    (None, _) => {
                        if o.terminal_names.is_some() {
                            return Err("ocp.terminal_names goes with ocp.terminal".into());
                        }
                        q_task()?
                    }
                }
            }
            SystemSpec::Urdf {
                file,
                frame,
                gravity,
                actuated,
                payload,
                ..
            } => {
                if file.trim().is_empty() {
                    return Err("system.file: the URDF file name is empty".into());
                }
                if frame.as_deref() == Some("") {
                    return Err("system.frame: the link name is empty".into());
                }
                all_finite("system.gravity", gravity)?;
                if actuated.as_ref().is_some_and(Vec::is_empty) {
                    return Err("system.actuated: at least one joint is needed".into());
                }
                if !(payload.is_finite() && *payload >= 0.0) {
                    return Err(format!(
                        "system.payload = {payload} must be a finite mass ≥ 0 (kg)"
                    ));
                }
                if o.terminal.is_some() || o.terminal_names.is_some() {
                    return Err(
                        "a urdf system's task is ocp.target (the frame position) or ocp.q_final, not ocp.terminal"
                            .into(),
                    );
                }
                match (&o.target, &o.q_final) {
                    (Some(_), Some(_)) => {
                        return Err("give either ocp.target or ocp.q_final, not both".into())
                    }
                    (Some(t), None) => {
                        fixed_len("ocp.target", t, 3)?;
                        if let Some(v) = &o.target_velocity {
                            fixed_len("ocp.target_velocity", v, 3)?;
                            if o.qdot_final.is_some() {
                                return Err(
                                    "give either ocp.target_velocity (the frame's) or ocp.qdot_final (the joints'), not both"
                                        .into(),
                                );
                            }
                        }
                        if let Some(v) = &o.qdot_final {
                            sized("ocp.qdot_final", v)?;
                        }
                    }
                    (None, _) => {
                        if o.target_velocity.is_some() {
                            return Err("ocp.target_velocity goes with ocp.target".into());
                        }
                        q_task()?
                    }
                }
            }
        }
        if let Some(u) = &self.uncertainty {
            if let Some(names) = self.system.param_names() {
                let names: Vec<&str> = names.iter().map(String::as_str).collect();
                u.validate(&names).map_err(|e| e.to_string())?;
            }
        }
        if let Some(p) = &self.pareto {
            p.validate().map_err(|e| e.to_string())?;
        }
        if let Some(m) = &self.methods {
            m.validate().map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

impl SystemSpec {
    /// Degrees of freedom (`None` for a URDF system: known once its file is read).
    pub fn dof(&self) -> Option<usize> {
        match self {
            SystemSpec::TwoLinkArm { .. } | SystemSpec::CartPole { .. } => Some(2),
            SystemSpec::Lagrangian { coordinates, .. } => Some(coordinates.len()),
            SystemSpec::Urdf { .. } => None,
        }
    }

    /// Parameter names of the system, in order (`None` for a URDF system: they are checked
    /// against its file when it is built).
    pub fn param_names(&self) -> Option<Vec<String>> {
        let names: Vec<&str> = match self {
            SystemSpec::Urdf { .. } => return None,
            SystemSpec::TwoLinkArm { .. } => vec!["L1", "L2", "m1", "m2"],
            SystemSpec::CartPole { .. } => vec!["m_cart", "m_pole", "l_pole"],
            SystemSpec::Lagrangian { parameters, .. } => {
                return Some(parameters.keys().cloned().collect())
            }
        };
        Some(names.into_iter().map(String::from).collect())
    }

    /// Nominal parameter vector (in the order of [`Self::param_names`]).
    pub fn nominal_params(&self) -> Option<Vec<f64>> {
        Some(match self {
            SystemSpec::TwoLinkArm {
                lengths, masses, ..
            } => vec![lengths[0], lengths[1], masses[0], masses[1]],
            SystemSpec::CartPole {
                cart_mass,
                pole_mass,
                pole_length,
                ..
            } => vec![*cart_mass, *pole_mass, *pole_length],
            SystemSpec::Lagrangian { parameters, .. } => parameters.values().copied().collect(),
            SystemSpec::Urdf { .. } => return None,
        })
    }

    /// The `kind` name of the system, as in problem files.
    pub fn kind_name(&self) -> &'static str {
        match self {
            SystemSpec::TwoLinkArm { .. } => "two_link_arm",
            SystemSpec::CartPole { .. } => "cart_pole",
            SystemSpec::Lagrangian { .. } => "lagrangian",
            SystemSpec::Urdf { .. } => "urdf",
        }
    }
}
