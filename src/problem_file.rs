//! The problem-file schema (TOML, serde): system, deterministic optimal control problem,
//! solver, uncertainty and Pareto-front settings. `problems/two_link.toml` is the paper's robot
//! arm and is embedded in the binary as the default ([`ProblemFile::builtin`]).

use serde::{Deserialize, Serialize};

use crate::dmoc::OcpSpec;
use crate::error::Error;
use crate::mechanics::cart_pole::{pole_tip, CartPole};
use crate::mechanics::robot_arm::{inverse_kinematics, tip, tip_velocity, TipTask, TwoLinkArm};
use crate::mechanics::ConfigurationTask;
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
    /// Settings of the other front methods (`dmoc pareto --method`).
    #[serde(default)]
    pub methods: Option<crate::moo::MethodSettings>,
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
    /// Tip goal position (m); two-link arm only.
    #[serde(default)]
    pub target: Option<[f64; 2]>,
    /// Tip goal velocity (m/s); two-link arm only.
    #[serde(default)]
    pub target_velocity: Option<[f64; 2]>,
    /// Goal configuration; systems with a configuration task (the cart-pole). The initial
    /// guess interpolates towards it.
    #[serde(default)]
    pub q_final: Option<Vec<f64>>,
    /// Goal velocity (default: at rest); with `q_final`.
    #[serde(default)]
    pub qdot_final: Option<Vec<f64>>,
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
            return Err(
                "ocp.q0 and ocp.qdot0 need 2 entries (both systems have 2 degrees of freedom)"
                    .into(),
            );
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
        match &self.system {
            SystemSpec::TwoLinkArm {
                lengths, masses, ..
            } => {
                if lengths.iter().chain(masses).any(|v| !(*v > 0.0)) {
                    return Err("system lengths and masses must be positive".into());
                }
                if o.target.is_none() || o.target_velocity.is_none() {
                    return Err("the two-link arm needs ocp.target and ocp.target_velocity".into());
                }
                if o.q_final.is_some() || o.qdot_final.is_some() {
                    return Err("the two-link arm's task is ocp.target, not ocp.q_final".into());
                }
            }
            SystemSpec::CartPole {
                cart_mass,
                pole_mass,
                pole_length,
                ..
            } => {
                if [cart_mass, pole_mass, pole_length]
                    .iter()
                    .any(|v| !(**v > 0.0))
                {
                    return Err("cart mass, pole mass and pole length must be positive".into());
                }
                if o.q_final.as_ref().map(|q| q.len()) != Some(2)
                    || o.qdot_final.as_ref().is_some_and(|q| q.len() != 2)
                {
                    return Err(
                        "the cart-pole needs ocp.q_final (and optional ocp.qdot_final) \
                                with 2 entries (x, theta)"
                            .into(),
                    );
                }
                if o.target.is_some() || o.target_velocity.is_some() {
                    return Err("the cart-pole's task is ocp.q_final, not ocp.target".into());
                }
            }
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
            SystemSpec::CartPole { .. } => &["m_cart", "m_pole", "l_pole"],
        }
    }

    /// Nominal parameter vector.
    pub fn nominal_params(&self) -> Vec<f64> {
        match self {
            SystemSpec::TwoLinkArm {
                lengths, masses, ..
            } => vec![lengths[0], lengths[1], masses[0], masses[1]],
            SystemSpec::CartPole {
                cart_mass,
                pole_mass,
                pole_length,
                ..
            } => vec![*cart_mass, *pole_mass, *pole_length],
        }
    }

    /// The two-link arm, or an error naming the system for code that only supports the arm
    /// (generic code uses [`ProblemFile::system_and_task`]).
    pub fn two_link(&self) -> Result<TwoLinkArm, Error> {
        match self {
            SystemSpec::TwoLinkArm { gravity, .. } => Ok(TwoLinkArm { g: *gravity }),
            other => Err(Error::InvalidProblem(format!(
                "this needs the two-link arm, the problem file describes {}",
                other.kind_name()
            ))),
        }
    }

    /// The `kind` name of the system, as in problem files.
    pub fn kind_name(&self) -> &'static str {
        match self {
            SystemSpec::TwoLinkArm { .. } => "two_link_arm",
            SystemSpec::CartPole { .. } => "cart_pole",
        }
    }
}

/// The system of a problem file with its task, for code generic over both
/// (see [`with_system!`](crate::with_system)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SystemAndTask {
    TwoLinkArm(TwoLinkArm, TipTask),
    CartPole(CartPole, ConfigurationTask<2>),
}

impl SystemAndTask {
    /// The end effector's final position and velocity `(x, y, vx, vy)`: the arm's tip, the
    /// pole's tip.
    pub fn tip_state(&self, q: &[f64; 2], qdot: &[f64; 2], p: &[f64]) -> [f64; 4] {
        match self {
            SystemAndTask::TwoLinkArm(..) => {
                let (t, v) = (tip(q, p), tip_velocity(q, qdot, p));
                [t[0], t[1], v[0], v[1]]
            }
            SystemAndTask::CartPole(..) => pole_tip(q, qdot, p),
        }
    }
}

/// Run `$body` with `$sys: &S` and `$task: &Tk` bound to the problem file's system and task
/// (`S: LagrangianSystem<2>`, `Tk: Task<2>`), whichever system it is.
#[macro_export]
macro_rules! with_system {
    ($pf:expr, |$sys:ident, $task:ident| $body:expr) => {
        match $pf.system_and_task() {
            $crate::problem_file::SystemAndTask::TwoLinkArm(s, t) => {
                let ($sys, $task) = (&s, &t);
                $body
            }
            $crate::problem_file::SystemAndTask::CartPole(s, t) => {
                let ($sys, $task) = (&s, &t);
                $body
            }
        }
    };
}

impl OcpSection {
    /// The tip task of the two-link arm (panics without `target`; validated at parse time).
    pub fn task(&self) -> TipTask {
        TipTask {
            target: self.target.expect("ocp.target (two-link arm)"),
            target_velocity: self.target_velocity.unwrap_or([0.0; 2]),
        }
    }

    /// The configuration task (panics without `q_final`; validated at parse time).
    pub fn configuration_task(&self) -> ConfigurationTask<2> {
        let q = self.q_final.as_ref().expect("ocp.q_final");
        let v = self.qdot_final.clone().unwrap_or(vec![0.0; 2]);
        ConfigurationTask {
            q: [q[0], q[1]],
            qdot: [v[0], v[1]],
        }
    }
}

impl ProblemFile {
    /// The system and its task.
    pub fn system_and_task(&self) -> SystemAndTask {
        match &self.system {
            SystemSpec::TwoLinkArm { gravity, .. } => {
                SystemAndTask::TwoLinkArm(TwoLinkArm { g: *gravity }, self.ocp.task())
            }
            SystemSpec::CartPole { gravity, .. } => {
                SystemAndTask::CartPole(CartPole { g: *gravity }, self.ocp.configuration_task())
            }
        }
    }

    /// The deterministic OCP as a transcription spec.
    pub fn ocp_spec(&self) -> Result<OcpSpec<2>, Error> {
        let o = &self.ocp;
        let params = self.system.nominal_params();
        let guess_final = match &self.system {
            SystemSpec::TwoLinkArm { .. } => {
                let target = o.task().target;
                let ik = inverse_kinematics(target, params[0], params[1]).ok_or_else(|| {
                    Error::InvalidProblem(format!(
                        "the target {target:?} is out of the arm's reach"
                    ))
                })?;
                ik[o.ik_branch]
            }
            SystemSpec::CartPole { .. } => o.configuration_task().q,
        };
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
            guess_final,
        })
    }
}
