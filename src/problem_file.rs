//! The problem-file schema (TOML, serde): system, deterministic optimal control problem,
//! solver, uncertainty and Pareto-front settings. `problems/two_link.toml` is the paper's robot
//! arm and is embedded in the binary as the default ([`ProblemFile::builtin`]).

use serde::{Deserialize, Serialize};

use crate::dmoc::OcpSpec;
use crate::error::Error;
use crate::mechanics::robot_arm::{inverse_kinematics, TipTask, TwoLinkArm};
use crate::solver::{SolverKind, SolverSettings};
use crate::vi::NewtonSettings;

/// The built-in default problem (the paper's two-link arm).
pub const TWO_LINK_TOML: &str = include_str!("../problems/two_link.toml");

/// A whole problem file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub system: SystemSpec,
    pub ocp: OcpSection,
    #[serde(default)]
    pub solver: SolverSection,
    #[serde(default)]
    pub uncertainty: Option<crate::uncertainty::UncertaintySpec>,
    #[serde(default)]
    pub pareto: Option<crate::moo::ParetoSettings>,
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
}

/// The deterministic optimal control problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OcpSection {
    /// Final time in s.
    pub t_final: f64,
    /// Number of time intervals `K` (`K + 1` nodes).
    pub intervals: usize,
    /// Initial configuration (rad).
    pub q0: Vec<f64>,
    /// Initial velocity (rad/s).
    pub qdot0: Vec<f64>,
    /// Tip goal position (m).
    pub target: [f64; 2],
    /// Tip goal velocity (m/s).
    pub target_velocity: [f64; 2],
    /// Inverse-kinematics branch the initial guess interpolates towards: 0 (θ ≈ (0.848,
    /// 2.294) for the default goal) or 1 (the mirrored elbow).
    #[serde(default)]
    pub ik_branch: usize,
    /// Optional torque bounds (N·m) for every interval.
    #[serde(default)]
    pub control_bounds: Option<ControlBounds>,
    /// Newton settings of the integrator steps.
    #[serde(default)]
    pub newton: NewtonSettings,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlBounds {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

/// Which solver, with pass-through `key=value` options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SolverSection {
    #[serde(default)]
    pub name: SolverKind,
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

impl ProblemFile {
    /// Parse TOML text (`origin` names the source in errors).
    pub fn parse(text: &str, origin: &str) -> Result<Self, Error> {
        let pf: ProblemFile = toml::from_str(text).map_err(|e| Error::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        pf.validate().map_err(|message| Error::Parse {
            path: origin.to_string(),
            message,
        })?;
        Ok(pf)
    }

    /// Read a file.
    pub fn load(path: &std::path::Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// The embedded robot-arm problem.
    pub fn builtin() -> Self {
        Self::parse(TWO_LINK_TOML, "problems/two_link.toml (built in)")
            .expect("the built-in problem file is valid")
    }

    fn validate(&self) -> Result<(), String> {
        let o = &self.ocp;
        if o.q0.len() != 2 || o.qdot0.len() != 2 {
            return Err("ocp.q0 and ocp.qdot0 need 2 entries for the two-link arm".into());
        }
        if o.intervals < 2 || o.intervals > 100_000 {
            return Err(format!(
                "ocp.intervals = {} is out of range 2..=100000",
                o.intervals
            ));
        }
        if !(o.t_final > 0.0 && o.t_final.is_finite()) {
            return Err("ocp.t_final must be positive".into());
        }
        if o.ik_branch > 1 {
            return Err("ocp.ik_branch must be 0 or 1".into());
        }
        let SystemSpec::TwoLinkArm {
            lengths, masses, ..
        } = &self.system;
        if lengths.iter().chain(masses).any(|v| !(*v > 0.0)) {
            return Err("system lengths and masses must be positive".into());
        }
        if let Some(u) = &self.uncertainty {
            u.validate(self.system.param_names())?;
        }
        Ok(())
    }
}

impl SystemSpec {
    /// Parameter names of the system, in order.
    pub fn param_names(&self) -> &'static [&'static str] {
        match self {
            SystemSpec::TwoLinkArm { .. } => &["L1", "L2", "m1", "m2"],
        }
    }

    /// Nominal parameter vector.
    pub fn nominal_params(&self) -> Vec<f64> {
        match self {
            SystemSpec::TwoLinkArm {
                lengths, masses, ..
            } => vec![lengths[0], lengths[1], masses[0], masses[1]],
        }
    }

    /// The system object.
    pub fn two_link(&self) -> TwoLinkArm {
        match self {
            SystemSpec::TwoLinkArm { gravity, .. } => TwoLinkArm { g: *gravity },
        }
    }
}

impl OcpSection {
    /// The tip task of this problem.
    pub fn task(&self) -> TipTask {
        TipTask {
            target: self.target,
            target_velocity: self.target_velocity,
        }
    }
}

impl ProblemFile {
    /// The deterministic OCP as a transcription spec.
    pub fn ocp_spec(&self) -> Result<OcpSpec<2>, Error> {
        let o = &self.ocp;
        let params = self.system.nominal_params();
        let ik = inverse_kinematics(o.target, params[0], params[1]).ok_or_else(|| {
            Error::InvalidProblem(format!(
                "the target {:?} is out of the arm's reach",
                o.target
            ))
        })?;
        Ok(OcpSpec {
            q0: [o.q0[0], o.q0[1]],
            qdot0: [o.qdot0[0], o.qdot0[1]],
            t_final: o.t_final,
            intervals: o.intervals,
            params,
            control_bounds: o
                .control_bounds
                .as_ref()
                .map(|b| (b.lower.clone(), b.upper.clone())),
            guess_final: ik[o.ik_branch],
        })
    }
}
