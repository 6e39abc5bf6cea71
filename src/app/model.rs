//! [`Model`]: a system, its task and its deterministic OCP behind an object-safe trait, and
//! [`ModelImpl`], the model of a system `S`, a task `Tk` and a dimension `N`.

use serde::Serialize;

use super::model_check::{check_model_at, ExpressionTexts};
use crate::dmoc::{DmocProblem, OcpSpec};
use crate::error::Error;
use crate::mechanics::{LagrangianSystem, Task, Weighted};
use crate::nlp::{Nlp, Solution, Status, WarmStart};
use crate::objectives::limits::MotionViolation;
use crate::objectives::StateLimits;
use crate::sampling::groups::SampledObjectives;
use crate::sampling::SplitObjectives;
use crate::solver::{self, SolverKind, SolverSettings};
use crate::uncertainty::Samples;
use crate::vi::replay::{self, Replay};
use crate::vi::resolution::{self, Resolution};
use crate::vi::{NewtonSettings, Trajectory, VariationalIntegrator};

/// End effector `(x, y, vx, vy)` from `(q, q̇, p)`.
pub type EndEffector = fn(&[f64], &[f64], &[f64]) -> [f64; 4];

/// What a task asks for, where the figures can draw it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Goal {
    /// The final configuration and velocity, when the task is a configuration.
    pub configuration: Option<(Vec<f64>, Vec<f64>)>,
    /// The end effector's final position and velocity `(x, y, vx, vy)`, when the task is a
    /// point (the arm's tip).
    pub end_effector: Option<[f64; 4]>,
}

/// A system, its task and its deterministic optimal control problem, built once, with the
/// dimension hidden (see the module docs of [`super`]).
pub trait Model: Send + Sync {
    /// The problem's name (recorded in front.json).
    fn name(&self) -> &str;
    /// Degrees of freedom `n`.
    fn dof(&self) -> usize;
    /// Controls `m` per interval.
    fn num_controls(&self) -> usize;
    /// Intervals `K`.
    fn intervals(&self) -> usize;
    /// Final time `t_f` (s).
    fn t_final(&self) -> f64;
    /// Names of the coordinates.
    fn coordinate_names(&self) -> Vec<String>;
    /// The position and velocity limits of the OCP (`[ocp] limits`, `q_lower`, `q_upper`,
    /// `qdot_max`) that every sample's motion must keep in a front, if any.
    fn state_limits(&self) -> Option<StateLimits>;
    /// Names of the terminal residual components.
    fn residual_names(&self) -> Vec<String>;
    /// Units of the residual components and of the controls (`""` where not known).
    fn units(&self) -> &Units;
    /// `√wᵢ` of the miss's weights, one per residual component.
    fn sqrt_weights(&self) -> &[f64];
    /// Names of the system parameters, in order.
    fn param_names(&self) -> Vec<String>;
    /// Nominal parameter values.
    fn nominal_params(&self) -> &[f64];
    /// Bounds of one interval's controls (`m` entries each), if any.
    fn control_bounds(&self) -> Option<(Vec<f64>, Vec<f64>)>;
    /// The DMOC transcription of the deterministic problem.
    fn transcription(&self) -> Result<Box<dyn Nlp + '_>, Error>;
    /// Solve the deterministic problem.
    fn solve_ocp(
        &self,
        kind: SolverKind,
        settings: &SolverSettings,
        warm: Option<&WarmStart>,
    ) -> Result<OcpResult, Error>;
    /// The expectation objectives over `samples` (full parameter vectors), evaluated in this
    /// process in fixed sample groups (split over MPI ranks by [`super::Problem::objectives`]).
    fn objectives<'a>(&'a self, samples: &'a Samples) -> Box<dyn SplitObjectives + 'a>;
    /// Simulate the system under controls `u` with parameters `params`.
    fn simulate(&self, u: &[f64], params: &[f64]) -> Result<Motion, Error>;
    /// The model check (`M` positive definite, every expression
    /// finite) at every node and interval midpoint of the motion under controls `u` with
    /// parameters `params`, as far as it can be simulated: the first failure, naming the
    /// expression and the configuration, or `None`; and, from the same simulation, the
    /// motion's violation of [`Model::state_limits`] (when it reached the final time).
    fn check_motion(&self, u: &[f64], params: &[f64]) -> MotionCheck;
    /// The terminal residual `r(q, q̇; p)`.
    fn terminal_residual(&self, q: &[f64], qdot: &[f64], params: &[f64]) -> Vec<f64>;
    /// An end effector's position and velocity `(x, y, vx, vy)` for systems that have one
    /// (the arm's tip, the cart-pole's pole tip).
    fn end_effector(&self, q: &[f64], qdot: &[f64], params: &[f64]) -> Option<[f64; 4]>;
    /// What the task asks for, where it can be drawn in the figures.
    fn goal(&self) -> Goal;
    /// The initial configuration `q₀`.
    fn q0(&self) -> Vec<f64>;
    /// The final configuration the OCP's own initial guess goes to (`[ocp] q_guess`).
    fn guess_final(&self) -> Vec<f64>;
    /// The position limits of the nodes `(lower, upper)` (`±∞`: unbounded), if any.
    fn position_bounds(&self) -> Option<(Vec<f64>, Vec<f64>)>;
    /// Which coordinates are angles: those in rad ([`Model::units`]; a `lagrangian` file's
    /// `[system] angles`, URDF revolute and continuous joints, the built-in arm's joints).
    fn angles(&self) -> Vec<bool> {
        self.units()
            .coordinates
            .iter()
            .map(|u| u == "rad")
            .collect()
    }
    /// The DMOC starting point of a guess: nodes `q_k = (1 − s)q₀ + s q_f + sin(π s) b`,
    /// `s = k/K`, going to `q_final` with a bulge `bump` halfway, and zero controls.
    fn start_point(&self, q_final: &[f64], bump: &[f64]) -> WarmStart;
}

/// A model instance (see [`super::build`]).
pub struct ModelImpl<S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> {
    /// Name of the problem (recorded in front.json and [`OcpResult::problem`]).
    pub name: String,
    /// The mechanical system `L = ½q̇ᵀM(q;p)q̇ − V(q;p)`, `f = B(p)u`.
    pub sys: S,
    /// The terminal task, the residual `r(q_K, q̇_K; p)` that the OCP drives to zero and `J2`
    /// measures under uncertainty.
    pub task: Tk,
    /// The deterministic OCP: `t_f`, intervals `K`, `q_0`, `q̇_0`, nominal parameters, bounds.
    pub spec: OcpSpec<N>,
    /// Newton settings of the variational integrator in simulations and sample sweeps.
    pub newton: NewtonSettings,
    /// Names of the `N` coordinates (tables, JSON and figures); `q1 … qN` by default.
    pub coordinates: Vec<String>,
    /// The end effector `(x, y, vx, vy)` drawn in the figures, if the system has one.
    pub end_effector: Option<EndEffector>,
    /// What the task asks for, drawn in the figures (from [`Task::goal`] by [`ModelImpl::new`]).
    pub goal: Goal,
    /// The expressions of a problem file's `lagrangian` system, named in the messages of the
    /// model checks along a failed solve or simulation (`None`: entries named by index).
    pub(crate) texts: Option<ExpressionTexts>,
    /// `√wᵢ` of the miss's weights `[ocp] terminal_weights`, one per residual component
    /// (ones by default): `Y = Σ wᵢ rᵢ²` ([`crate::mechanics::Weighted`]).
    pub(crate) sqrt_weights: Vec<f64>,
    /// The units of the residual components and of the controls (empty strings where they
    /// are not known).
    pub units: Units,
}

/// The units of a model's residual components and controls (`""`: not known).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Units {
    /// One per coordinate.
    pub coordinates: Vec<String>,
    /// One per terminal residual component.
    pub residuals: Vec<String>,
    /// One per control.
    pub controls: Vec<String>,
}

impl Units {
    /// Units from string slices.
    pub fn of(coordinates: &[&str], residuals: &[&str], controls: &[&str]) -> Self {
        let own = |v: &[&str]| v.iter().map(|s| s.to_string()).collect();
        Units {
            coordinates: own(coordinates),
            residuals: own(residuals),
            controls: own(controls),
        }
    }

    /// Not known: `n` coordinates, `dim` residual components, `m` controls.
    pub fn unknown(n: usize, dim: usize, m: usize) -> Self {
        Units {
            coordinates: vec![String::new(); n],
            residuals: vec![String::new(); dim],
            controls: vec![String::new(); m],
        }
    }
}

/// One motion checked ([`Model::check_motion`]).
#[derive(Debug, Clone, Default)]
pub struct MotionCheck {
    /// Where the model fails along the motion, if it does.
    pub model_error: Option<String>,
    /// The motion's violation of the limits (`None` without limits or when it could not be
    /// simulated to the end).
    pub limits: Option<MotionViolation>,
}

/// Outcome of a deterministic DMOC solve.
#[derive(Debug, Clone, Serialize)]
pub struct OcpResult {
    /// Name of the problem ([`Model::name`]).
    pub problem: String,
    /// The solver that was used (`ipopt` or `sqp`).
    pub solver: SolverKind,
    /// The solver's outcome (`optimal`, iteration limit, infeasible, …).
    pub status: Status,
    /// Control effort `J₁ = Σ h ½|u_k|²`.
    #[serde(rename = "J1")]
    pub j1: f64,
    /// Largest constraint violation (integrator equations, initial and terminal conditions).
    pub max_violation: f64,
    /// Names of the coordinates, in the order of [`OcpResult::q_final`] and of each row of
    /// [`OcpResult::q`].
    pub coordinates: Vec<String>,
    /// Final configuration `q_K` (rad or m per coordinate).
    pub q_final: Vec<f64>,
    /// Final velocity `q̇_K = M(q_K)⁻¹ p_K` (from the final discrete momentum).
    pub qdot_final: Vec<f64>,
    /// Names and values of the terminal residual `r(q_K, q̇_K)` at the solution.
    pub residual_names: Vec<String>,
    /// Values of the terminal residual `r(q_K, q̇_K)`, in the order of
    /// [`OcpResult::residual_names`].
    pub residual: Vec<f64>,
    /// Final end-effector position and velocity `(x, y, vx, vy)` (the arm's tip, the
    /// cart-pole's pole tip), for systems that have one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tip_final: Option<[f64; 4]>,
    /// Iterations of the solver.
    pub iterations: usize,
    /// Wall time of the solve (s).
    pub time_s: f64,
    /// Number of NLP variables (`(K + 1)·n` nodes plus `K·m` controls).
    pub n_variables: usize,
    /// Number of NLP equality constraints (`(K + 1)·n` initial conditions and discrete
    /// Euler–Lagrange equations plus `dim r` terminal conditions).
    pub n_constraints: usize,
    /// Nodes `q_0 … q_K`, one row of `n` per node.
    pub q: Vec<Vec<f64>>,
    /// Controls, one row (`m` entries) per interval.
    pub controls: Vec<Vec<f64>>,
    /// The check of the nodes against the forward simulation of the controls
    /// ([`crate::vi::resolution`]): when it fails, `status` is `unresolved` whatever the
    /// solver said, and the solver's own status is in `solution.status`.
    pub resolution: Resolution,
    /// The continuous-time replay of the controls ([`crate::vi::replay`]): its gap to the
    /// nodes and its end.
    pub replay: Replay,
    /// The terminal residual `r(q(t_f), q̇(t_f))` at the end of the continuous replay, in the
    /// order of [`OcpResult::residual_names`].
    pub replay_residual: Vec<f64>,
    /// The raw NLP solution (primal `x`, multipliers; not serialized), e.g. for a warm start.
    #[serde(skip)]
    pub solution: Solution,
}

impl OcpResult {
    /// `|r|∞` at the end of the continuous replay ([`OcpResult::replay_residual`]; `∞` when
    /// a component is NaN).
    pub fn replay_miss(&self) -> f64 {
        crate::vi::max_abs(self.replay_residual.iter().copied())
    }

    /// Controls as a flat vector (`K × m`).
    pub fn controls_flat(&self) -> Vec<f64> {
        self.controls.iter().flatten().copied().collect()
    }
}

/// A simulated motion: times, nodes and node velocities `q̇_k = M(q_k)⁻¹ p_k`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Motion {
    /// Node times `t_k = k h` (s), `k = 0 … K`.
    pub t: Vec<f64>,
    /// Nodes `q_0 … q_K`, one row of `n` per node.
    pub q: Vec<Vec<f64>>,
    /// Node velocities `q̇_k = M(q_k)⁻¹ p_k`, one row of `n` per node.
    pub qdot: Vec<Vec<f64>>,
}

fn array<const N: usize>(v: &[f64]) -> [f64; N] {
    std::array::from_fn(|i| v[i])
}

impl<S: LagrangianSystem<N>, Tk: Task<N>, const N: usize> ModelImpl<S, Tk, N> {
    /// A model of a system written in Rust (the library's route; problem files go through
    /// [`super::build`]): default Newton settings, coordinates named `q1 … qN`, no end
    /// effector.
    pub fn new(name: &str, sys: S, task: Tk, spec: OcpSpec<N>) -> Self {
        let configuration = task.goal();
        let sqrt_weights = vec![1.0; task.dim()];
        let sys_m = sys.num_controls();
        ModelImpl {
            name: name.to_string(),
            sys,
            task,
            spec,
            newton: NewtonSettings::default(),
            coordinates: (1..=N).map(|i| format!("q{i}")).collect(),
            end_effector: None,
            goal: Goal {
                configuration,
                end_effector: None,
            },
            units: Units::unknown(N, sqrt_weights.len(), sys_m),
            sqrt_weights,
            texts: None,
        }
    }

    /// The model check ([`super::model_check`]) at every node of `q` and at the midpoint of
    /// every interval (where the midpoint rule evaluates `L`): the message of the first
    /// failure, naming `what` the nodes are.
    fn diagnose(&self, q: &[[f64; N]], params: &[f64], what: &str) -> Option<String> {
        let at = |x: &[f64; N], place: String| match check_model_at(
            &self.sys,
            x,
            params,
            &self.coordinates,
            &place,
            self.texts.as_ref(),
        ) {
            Err(Error::InvalidProblem(m)) => Some(m),
            Err(e) => Some(e.to_string()),
            Ok(()) => None,
        };
        for (k, x) in q.iter().enumerate() {
            if let Some(m) = at(x, format!("node {k} of {what}")) {
                return Some(m);
            }
            if let Some(y) = q.get(k + 1) {
                let mid: [f64; N] = std::array::from_fn(|i| 0.5 * (x[i] + y[i]));
                if let Some(m) = at(&mid, format!("the midpoint of interval {k} of {what}")) {
                    return Some(m);
                }
            }
        }
        None
    }

    fn integrator(&self) -> VariationalIntegrator<'_, S, N> {
        VariationalIntegrator::new(&self.sys, self.step(), self.newton)
    }

    fn step(&self) -> f64 {
        self.spec.t_final / self.spec.intervals as f64
    }

    fn check_controls(&self, u: &[f64]) -> Result<(), Error> {
        let expected = self.spec.intervals * self.sys.num_controls();
        if u.len() != expected {
            return Err(Error::Dimension {
                what: "control vector".into(),
                expected,
                got: u.len(),
            });
        }
        Ok(())
    }
}

impl<S, Tk, const N: usize> Model for ModelImpl<S, Tk, N>
where
    S: LagrangianSystem<N> + Send,
    Tk: Task<N> + Send,
{
    fn name(&self) -> &str {
        &self.name
    }
    fn dof(&self) -> usize {
        N
    }

    fn num_controls(&self) -> usize {
        self.sys.num_controls()
    }

    fn intervals(&self) -> usize {
        self.spec.intervals
    }

    fn t_final(&self) -> f64 {
        self.spec.t_final
    }

    fn coordinate_names(&self) -> Vec<String> {
        self.coordinates.clone()
    }

    fn residual_names(&self) -> Vec<String> {
        self.task.component_names()
    }

    fn units(&self) -> &Units {
        &self.units
    }

    fn sqrt_weights(&self) -> &[f64] {
        &self.sqrt_weights
    }

    fn param_names(&self) -> Vec<String> {
        self.sys.param_names()
    }

    fn nominal_params(&self) -> &[f64] {
        &self.spec.params
    }

    fn control_bounds(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        self.spec.control_bounds.clone()
    }

    fn transcription(&self) -> Result<Box<dyn Nlp + '_>, Error> {
        Ok(Box::new(DmocProblem::new(
            &self.sys,
            &self.task,
            self.spec.clone(),
        )?))
    }

    fn solve_ocp(
        &self,
        kind: SolverKind,
        settings: &SolverSettings,
        warm: Option<&WarmStart>,
    ) -> Result<OcpResult, Error> {
        let params = &self.spec.params;
        let m = self.sys.num_controls();
        let mut nlp = DmocProblem::new(&self.sys, &self.task, self.spec.clone())?;
        let solved = solver::solve(kind, settings, &mut nlp, warm, None);
        // where the solver met a non-finite value, the model says which expression and where
        let diagnosis = nlp
            .first_nonfinite_iterate()
            .and_then(|x| self.diagnose(&nlp.unpack(x).0, params, "an iterate of the solver"));
        let mut sol = match (solved, &diagnosis) {
            (Ok(sol), _) => sol,
            (Err(e), Some(d)) => {
                return Err(Error::InvalidProblem(format!(
                    "{d} (the solver stopped: {e})"
                )))
            }
            (Err(e), None) => return Err(e),
        };
        if let (false, Some(d)) = (sol.status.is_success(), diagnosis) {
            sol.message = format!("{}; {d}", sol.message);
        }
        let (q, u) = nlp.unpack(&sol.x);
        let (residual, pk) = nlp.terminal(&sol.x);
        let qf = *q.last().expect("at least two nodes");
        let integ = self.integrator();
        let qdot = integ.velocity(&qf, &pk, params);
        let mut resolution =
            resolution::check(&integ, &self.spec.q0, &self.spec.qdot0, &u, params, &q);
        let replay = replay::replay(
            &self.sys,
            &self.spec.q0,
            &self.spec.qdot0,
            &u,
            params,
            self.step(),
            &q,
        );
        let replay_residual = if replay.q_final.iter().all(|v| v.is_finite()) {
            self.terminal_residual(&replay.q_final, &replay.qdot_final, params)
        } else {
            vec![f64::NAN; self.task.dim()]
        };
        if !resolution.resolved || !sol.status.is_success() {
            resolution.model_error = self.diagnose(&q, params, "the DMOC solution");
            resolution.resolved &= resolution.model_error.is_none();
        }
        // a solver's success is only kept for a motion of the system (never a better status)
        let status = if sol.status.is_success() && !resolution.resolved {
            Status::Unresolved
        } else {
            sol.status
        };
        Ok(OcpResult {
            problem: self.name.clone(),
            solver: kind,
            status,
            j1: sol.objective,
            max_violation: sol.constraint_violation,
            coordinates: self.coordinates.clone(),
            q_final: qf.to_vec(),
            qdot_final: qdot.to_vec(),
            residual_names: self.task.component_names(),
            residual,
            tip_final: self.end_effector.map(|f| f(&qf, &qdot, params)),
            iterations: sol.iterations,
            time_s: sol.time_s,
            n_variables: nlp.num_variables(),
            n_constraints: nlp.num_constraints(),
            q: q.iter().map(|x| x.to_vec()).collect(),
            controls: u.chunks(m).map(|c| c.to_vec()).collect(),
            resolution,
            replay,
            replay_residual,
            solution: sol,
        })
    }

    fn objectives<'a>(&'a self, samples: &'a Samples) -> Box<dyn SplitObjectives + 'a> {
        let objectives = SampledObjectives::new(
            self.integrator(),
            Weighted {
                task: &self.task,
                sqrt_weights: &self.sqrt_weights,
            },
            self.spec.q0,
            self.spec.qdot0,
            samples,
            self.spec.intervals,
        );
        Box::new(match self.state_limits() {
            Some(l) => objectives.with_limits(l),
            None => objectives,
        })
    }

    fn state_limits(&self) -> Option<StateLimits> {
        let (lo, up) = self
            .spec
            .q_bounds
            .clone()
            .unwrap_or_else(|| (vec![f64::NEG_INFINITY; N], vec![f64::INFINITY; N]));
        let qdot_max = (self.spec.qdot_max.clone()).unwrap_or_else(|| vec![f64::INFINITY; N]);
        let limits = StateLimits {
            names: self.coordinates.clone(),
            q_lower: lo,
            q_upper: up,
            qdot_max,
            path: self.spec.path.as_ref().map(|p| p.0.clone()),
            intervals: self.spec.intervals,
        };
        limits.any().then_some(limits)
    }

    fn simulate(&self, u: &[f64], params: &[f64]) -> Result<Motion, Error> {
        self.check_controls(u)?;
        let integ = self.integrator();
        let mut traj = Trajectory::new(self.spec.intervals, self.sys.num_controls());
        if let Err(e) = integ.simulate(&self.spec.q0, &self.spec.qdot0, u, params, &mut traj) {
            // the nodes before the failed step, checked: a model that fails there is named
            let done = &traj.q[..=e.step().min(self.spec.intervals)];
            if let Some(d) = self.diagnose(done, params, "the simulated motion") {
                return Err(Error::InvalidProblem(format!(
                    "{d} (the simulation stopped: {e})"
                )));
            }
            return Err(Error::Simulation(e));
        }
        let h = self.step();
        Ok(Motion {
            t: (0..=self.spec.intervals).map(|k| k as f64 * h).collect(),
            q: traj.q.iter().map(|x| x.to_vec()).collect(),
            qdot: traj
                .q
                .iter()
                .zip(&traj.p)
                .map(|(q, p)| integ.velocity(q, p, params).to_vec())
                .collect(),
        })
    }

    fn check_motion(&self, u: &[f64], params: &[f64]) -> MotionCheck {
        if self.check_controls(u).is_err() {
            return MotionCheck::default();
        }
        let integ = self.integrator();
        let mut traj = Trajectory::new(self.spec.intervals, self.sys.num_controls());
        let (done, limits) =
            match integ.simulate(&self.spec.q0, &self.spec.qdot0, u, params, &mut traj) {
                Ok(()) => (
                    self.spec.intervals,
                    self.state_limits().map(|l| {
                        l.violation(traj.q.as_flattened(), u, params, integ.h, None, None)
                    }),
                ),
                Err(e) => (e.step().min(self.spec.intervals), None),
            };
        // the controls' bounds, the same for every sample
        let effort = self
            .spec
            .control_bounds
            .as_ref()
            .map(|(lo, up)| crate::objectives::limits::control_violation(u, lo, up));
        let limits = match (limits, effort) {
            (Some(l), Some(effort)) => Some(MotionViolation { effort, ..l }),
            (None, Some(effort)) if done == self.spec.intervals => Some(MotionViolation {
                effort,
                ..Default::default()
            }),
            (l, _) => l,
        };
        MotionCheck {
            model_error: self.diagnose(&traj.q[..=done], params, "the simulated motion"),
            limits,
        }
    }

    fn terminal_residual(&self, q: &[f64], qdot: &[f64], params: &[f64]) -> Vec<f64> {
        let mut r = vec![0.0; self.task.dim()];
        self.task
            .residual(&array::<N>(q), &array::<N>(qdot), params, &mut r);
        r
    }

    fn end_effector(&self, q: &[f64], qdot: &[f64], params: &[f64]) -> Option<[f64; 4]> {
        self.end_effector.map(|f| f(q, qdot, params))
    }

    fn q0(&self) -> Vec<f64> {
        self.spec.q0.to_vec()
    }

    fn guess_final(&self) -> Vec<f64> {
        self.spec.guess_final.to_vec()
    }

    fn position_bounds(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        self.spec.q_bounds.clone()
    }

    fn start_point(&self, q_final: &[f64], bump: &[f64]) -> WarmStart {
        let k_int = self.spec.intervals;
        let mut x = vec![0.0; (k_int + 1) * N + k_int * self.sys.num_controls()];
        let bump: [f64; N] = std::array::from_fn(|i| bump.get(i).copied().unwrap_or(0.0));
        self.spec.guess_point(&array(q_final), Some(&bump), &mut x);
        WarmStart::primal(x)
    }

    fn goal(&self) -> Goal {
        self.goal.clone()
    }
}
