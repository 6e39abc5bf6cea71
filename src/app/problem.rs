//! [`Problem`]: one optimal control problem under uncertainty, built once, and every step of
//! the pipeline on it.
//!
//! ```text
//!   Problem::from_file / from_toml / from_problem_file / from_model
//!     ├─ ocp()            the deterministic DMOC solve            → OcpResult   (dmoc ocp)
//!     ├─ front(method)    a Pareto front (J₁, J₂) over the samples → FrontState  (dmoc pareto)
//!     ├─ chance(...)      min J₁ s.t. smoothed P(|r| > τ) ≤ α     → ChanceResult (dmoc chance)
//!     ├─ check_samples(u) every sample's simulation under u       → CheckReport (dmoc check-samples)
//!     └─ figure_data(front) what the figures of a front show       → FigureData  (report/)
//! ```
//!
//! The problem owns its model (system, task, OCP; any dimension), its samples, the settings
//! of its file (`[solver]`, `[pareto]`, `[methods]`), the setup the serving ranks of an MPI
//! run build their model from, and the communication cost of its distributed evaluations.
//! Every step builds the sampled objectives through [`Problem::objectives`], the one place
//! that spreads them over MPI ranks when the process runs under a launcher.

use std::sync::Arc;

use rayon::prelude::*;
use serde::Serialize;

use super::classes::{self, Class, ClassReport, ClassSettings, Guess, Miss};
use super::fingerprint;
use super::model::{Model, MotionCheck, OcpResult};
use super::run::FrontRun;
use crate::config::{HessianChoice, Measure};
use crate::error::Error;
use crate::moo::chance::{chance_constrained_with, ChanceCaps, ChanceResult, ChanceStart};
use crate::moo::control::{capped_settings, Caps, Observer, Silent, Stage, StageKind};
use crate::moo::spread::{start_in_spread, try_values, Spread, SpreadSolver};
use crate::moo::state::{Component, ObjectiveDefinitions};
use crate::moo::{
    FrontDriver, FrontMethod, FrontState, MethodDriver, MethodSettings, ObjectivePoint,
    ParetoSettings, RunControl,
};
use crate::nlp::{Status, WarmStart};
use crate::objectives::limits::MotionViolation;
use crate::objectives::{SweepStats, UncertainObjectives};
use crate::problem_file::{ProblemFile, SolverSection};
use crate::sampling::memory::SweepShape;
use crate::sampling::{CommLog, CommTiming, WireProblem};
use crate::solver::{SolverKind, SolverSettings};
use crate::uncertainty::{Samples, UncertaintySpec};

/// An optimal control problem under uncertainty: a model (system, task, deterministic OCP),
/// its samples and its settings. Built once; every method works on it (see the module docs).
///
/// ```no_run
/// # fn main() -> Result<(), dmoc::Error> {
/// let problem = dmoc::Problem::builtin()?; // the paper's robot arm
/// let det = problem.ocp()?;
/// println!("J1 = {:.4} ({})", det.j1, det.status);
/// let front = problem.front(dmoc::moo::FrontMethod::ReferencePoint)?;
/// println!("{} Pareto points", front.points.len());
/// # Ok(())
/// # }
/// ```
#[derive(Clone)]
pub struct Problem {
    model: Arc<dyn Model>,
    samples: Samples,
    solver: SolverSection,
    pareto: ParetoSettings,
    methods: MethodSettings,
    /// The problem file it was built from (what the serving ranks of an MPI run rebuild).
    file: Option<Arc<WireProblem>>,
    /// The `uncertainty` key of the fingerprint: the sample rule the samples come from.
    uncertainty: serde_json::Value,
    comm: Arc<CommLog>,
    /// `[classes]`: the search for classes.
    classes: ClassSettings,
    /// The initial guess of the deterministic solve, when not the file's own (a class's
    /// front: [`Self::with_guess`]).
    guess: Option<Arc<Guess>>,
}

impl std::fmt::Debug for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Problem")
            .field("name", &self.model.name())
            .field("dof", &self.model.dof())
            .field("samples", &self.samples.len())
            .finish_non_exhaustive()
    }
}

/// The chance constraint of [`Problem::chance`]: `P(|r| > tolerance) ≤ alpha`, the indicator
/// smoothed over `width` (in the units of `|r|`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct ChanceSpec {
    /// Tolerance `τ` on the terminal miss `|r|`.
    pub tolerance: f64,
    /// Width `ε` of the logistic step at `τ` (units of `|r|`).
    pub width: f64,
    /// Largest admissible probability `α ∈ (0, 1)`.
    pub alpha: f64,
}

/// Every sample's simulation under one control sequence ([`Problem::check_samples`]).
#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    /// The problem's name.
    pub problem: String,
    /// Number of samples.
    pub samples: usize,
    /// Samples whose simulation failed or along whose motion the model fails.
    pub failed: usize,
    /// Samples that needed the continuation fallback.
    pub continued: usize,
    /// Over all samples.
    pub stats: SweepStats,
    /// One row per sample, in sample order.
    pub rows: Vec<CheckRow>,
}

/// One sample of a [`CheckReport`].
#[derive(Debug, Clone, Serialize)]
pub struct CheckRow {
    /// Index of the sample.
    pub sample: usize,
    /// `(name, value)` of every system parameter of the sample.
    pub params: Vec<(String, f64)>,
    /// `ok`, or what failed.
    pub status: String,
    /// Whether the continuation fallback was needed.
    pub continued: bool,
    /// Newton iterations over all steps.
    pub newton_iterations: usize,
    /// Most Newton iterations of one step.
    pub max_newton_iterations: usize,
    /// Largest final residual of a step's Newton iteration.
    pub max_residual: f64,
    /// Steps that ended at the rounding floor.
    pub floor_steps: usize,
    /// Where the model fails along the sample's motion (a mass matrix that is not positive
    /// definite, a non-finite expression; [`crate::app::Model::check_motion`]): the sample
    /// then counts as failed even if its simulation went through.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_error: Option<String>,
    /// The sample's violation of the OCP's position and velocity limits
    /// (`objectives/limits.rs`: `Vⱼ` and the largest scaled violation of each kind, with its
    /// coordinate and node or interval); absent without limits or when the sample's motion
    /// cannot be simulated. The controls, shared by all samples, keep their bounds by
    /// construction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limits: Option<MotionViolation>,
}

impl Problem {
    /// Read and build a problem file (TOML; paths inside it are relative to its folder).
    pub fn from_file(path: impl AsRef<std::path::Path>) -> Result<Self, Error> {
        Self::from_problem_file(ProblemFile::load(path.as_ref())?)
    }

    /// Build a problem from the text of a problem file (`origin` names it in errors; paths
    /// inside it are relative to the working directory).
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, Error> {
        Self::from_problem_file(ProblemFile::parse(text, origin)?)
    }

    /// The built-in problem: the paper's robot arm (`problems/two_link.toml`).
    pub fn builtin() -> Result<Self, Error> {
        Self::from_problem_file(ProblemFile::builtin()?)
    }

    /// Build the model and the samples of a problem file (every expression parsed and
    /// checked, the dimension chosen).
    pub fn from_problem_file(pf: ProblemFile) -> Result<Self, Error> {
        let model: Arc<dyn Model> = Arc::from(super::build(&pf)?);
        let samples = match &pf.uncertainty {
            Some(u) => samples_of(model.as_ref(), u).map_err(|e| match e {
                e if pf.origin.is_empty() => e,
                e => Error::Parse {
                    path: pf.origin.clone(),
                    message: format!("[uncertainty]: {e}"),
                },
            })?,
            None => Samples::nominal(model.nominal_params()),
        };
        let uncertainty = fingerprint::uncertainty_part(pf.uncertainty.as_ref())?;
        Ok(Problem {
            model,
            samples,
            solver: pf.solver.clone(),
            pareto: pf.pareto.clone().unwrap_or_default(),
            methods: pf.methods.clone().unwrap_or_default(),
            classes: pf.classes.clone().unwrap_or_default(),
            file: Some(Arc::new(WireProblem::new(&pf))),
            uncertainty,
            comm: Arc::default(),
            guess: None,
        })
    }

    /// A problem of a model written in Rust (e.g. [`super::ModelImpl`] of a
    /// [`crate::mechanics::LagrangianSystem`]), with the nominal parameters as its only sample
    /// until [`Self::with_uncertainty`]. Under MPI its evaluations stay on rank 0 (the
    /// serving ranks build models from problem files only; a program of its own can serve
    /// its model with [`crate::sampling::serve`]).
    pub fn from_model(model: impl Model + 'static) -> Self {
        let model: Arc<dyn Model> = Arc::new(model);
        let samples = Samples::nominal(model.nominal_params());
        Problem {
            model,
            samples,
            solver: SolverSection::default(),
            pareto: ParetoSettings::default(),
            methods: MethodSettings::default(),
            file: None,
            uncertainty: serde_json::Value::Null,
            comm: Arc::default(),
            classes: ClassSettings::default(),
            guess: None,
        }
    }

    /// The same problem with the uncertain parameters of `spec` (names of the model's
    /// parameters, their distributions and the sample rule).
    pub fn with_uncertainty(&self, spec: &UncertaintySpec) -> Result<Self, Error> {
        let samples = samples_of(self.model.as_ref(), spec)?;
        let mut p = self.with_samples_unchecked(samples);
        p.uncertainty = fingerprint::uncertainty_part(Some(spec))?;
        Ok(p)
    }

    /// The same problem over other samples (full parameter vectors, in the model's order).
    pub fn with_samples(&self, samples: Samples) -> Result<Self, Error> {
        let np = self.model.param_names().len();
        if let Some(p) = samples.params.iter().find(|p| p.len() != np) {
            return Err(Error::Dimension {
                what: "sample parameter vector".into(),
                expected: np,
                got: p.len(),
            });
        }
        if samples.params.len() != samples.weights.len() || samples.is_empty() {
            return Err(Error::InvalidProblem(format!(
                "{} samples with {} weights (at least one sample, one weight each)",
                samples.params.len(),
                samples.weights.len()
            )));
        }
        let mut p = self.with_samples_unchecked(samples);
        p.uncertainty = serde_json::Value::from("given samples");
        Ok(p)
    }

    fn with_samples_unchecked(&self, samples: Samples) -> Self {
        Problem {
            samples,
            comm: Arc::default(),
            ..self.clone()
        }
    }

    /// The same problem with other front settings (checked).
    pub fn with_pareto(mut self, pareto: ParetoSettings) -> Result<Self, Error> {
        pareto.validate()?;
        self.pareto = pareto;
        Ok(self)
    }

    /// The same problem with other settings of the front methods (checked).
    pub fn with_methods(mut self, methods: MethodSettings) -> Result<Self, Error> {
        methods.validate()?;
        self.methods = methods;
        Ok(self)
    }

    /// The same problem solved by `kind` with the `key=value` options `options` (checked).
    pub fn with_solver(mut self, kind: SolverKind, options: &[String]) -> Result<Self, Error> {
        let section = SolverSection {
            name: kind,
            options: options.to_vec(),
        };
        section.settings(kind)?;
        self.solver = section;
        Ok(self)
    }

    /// The problem's name.
    pub fn name(&self) -> &str {
        self.model.name()
    }

    /// The model: system, task and deterministic OCP.
    pub fn model(&self) -> &dyn Model {
        self.model.as_ref()
    }

    /// The samples of the uncertain parameters (one nominal sample without uncertainty).
    pub fn samples(&self) -> &Samples {
        &self.samples
    }

    /// The problem's solver (the file's `[solver] name`).
    pub fn solver(&self) -> SolverKind {
        self.solver.name
    }

    /// Settings of `kind`, with the problem's solver options when `kind` is its solver.
    pub fn solver_settings(&self, kind: SolverKind) -> Result<SolverSettings, Error> {
        self.solver.settings(kind)
    }

    /// The front's settings (the file's `[pareto]`).
    pub fn pareto_settings(&self) -> &ParetoSettings {
        &self.pareto
    }

    /// The settings of the front methods (the file's `[methods]`).
    pub fn method_settings(&self) -> &MethodSettings {
        &self.methods
    }

    /// The problem file this problem was built from, if any.
    pub fn problem_file(&self) -> Option<ProblemFile> {
        self.file.as_ref().map(|w| w.problem_file())
    }

    /// Communication cost of the distributed evaluations of this problem so far (zero in a
    /// one-process run).
    pub fn communication(&self) -> CommTiming {
        self.comm.get()
    }

    /// The sampled objectives `(E, M(Y))` of this problem: over every rank of an MPI run on
    /// rank 0 (when the process runs distributed), in this process otherwise.
    pub fn objectives(&self) -> Result<Box<dyn UncertainObjectives + '_>, Error> {
        crate::sampling::wrap(
            self.model.objectives(&self.samples),
            &self.samples,
            self.file.as_deref(),
            self.comm.clone(),
        )
    }

    /// The deterministic DMOC solve with the problem's solver and settings.
    pub fn ocp(&self) -> Result<OcpResult, Error> {
        self.ocp_with(self.solver(), &self.solver_settings(self.solver())?, None)
    }

    /// The deterministic DMOC solve with `kind` and `settings`, from `warm` if given.
    pub fn ocp_with(
        &self,
        kind: SolverKind,
        settings: &SolverSettings,
        warm: Option<&WarmStart>,
    ) -> Result<OcpResult, Error> {
        let own = self.start_point();
        self.model.solve_ocp(kind, settings, warm.or(own.as_ref()))
    }

    /// The starting point of the deterministic solve when its guess is not the file's.
    fn start_point(&self) -> Option<WarmStart> {
        self.guess
            .as_ref()
            .filter(|g| !g.is_file())
            .map(|g| self.model.start_point(&g.q_final, &g.bump))
    }

    /// The same problem with its deterministic solve started from `guess` (a class's front:
    /// `dmoc pareto --global`); recorded in the fingerprint of its fronts.
    pub fn with_guess(&self, guess: Guess) -> Result<Self, Error> {
        let n = self.model.dof();
        if guess.q_final.len() != n || guess.bump.len() != n {
            return Err(Error::InvalidProblem(format!(
                "a guess needs {n} entries in q_final and bump, found {} and {}",
                guess.q_final.len(),
                guess.bump.len()
            )));
        }
        Ok(Problem {
            guess: Some(Arc::new(guess)),
            ..self.clone()
        })
    }

    /// The settings of the search for classes (`[classes]`).
    pub fn class_settings(&self) -> &ClassSettings {
        &self.classes
    }

    /// The same problem with other settings of the search for classes (checked).
    pub fn with_class_settings(mut self, s: ClassSettings) -> Result<Self, Error> {
        s.validate()?;
        self.classes = s;
        Ok(self)
    }

    /// The homotopy classes of the deterministic problem (`dmoc classes`; the guesses and
    /// the grouping in [`super::classes`]): every guess solved with the problem's solver,
    /// each capped at `[pareto] max_iter` iterations and `max_time_s` seconds, the classes
    /// sorted by `J1` with `J2` at their deterministic controls where there are samples.
    pub fn classes(&self) -> Result<ClassReport, Error> {
        self.classes_with(&mut |_| {})
    }

    /// [`Self::classes`] with `progress` called after every guess's solve (one line: the
    /// guess's number and label, its status, `J1`, iterations and time).
    pub fn classes_with(&self, progress: &mut dyn FnMut(&str)) -> Result<ClassReport, Error> {
        let s = &self.classes;
        s.validate()?;
        let model = self.model.as_ref();
        let kind = self.solver();
        let settings = capped_settings(
            &self.solver_settings(kind)?,
            Caps {
                max_iter: self.pareto.max_iter,
                max_time_s: self.pareto.max_time_s,
            },
        );
        // each class with whether the file's own guess landed there
        let mut found: Vec<(Class, bool)> = Vec::new();
        let mut no_class = Vec::new();
        let guesses = classes::guesses(model, s);
        for (order, g) in guesses.iter().enumerate() {
            let warm = (!g.is_file()).then(|| model.start_point(&g.q_final, &g.bump));
            let solved = model.solve_ocp(kind, &settings, warm.as_ref());
            progress(&match &solved {
                Ok(r) => format!(
                    "guess {}/{} ({}): {}, J1 {:.6}, {} iter, {:.2} s",
                    order + 1,
                    guesses.len(),
                    g.label,
                    r.status,
                    r.j1,
                    r.iterations,
                    r.time_s
                ),
                Err(e) => format!("guess {}/{} ({}): {e}", order + 1, guesses.len(), g.label),
            });
            let r = match solved {
                Ok(r) if r.status.is_success() => r,
                Ok(r) => {
                    no_class.push(Miss {
                        label: g.label.clone(),
                        outcome: r.status.to_string(),
                    });
                    continue;
                }
                Err(e) => {
                    no_class.push(Miss {
                        label: g.label.clone(),
                        outcome: e.to_string(),
                    });
                    continue;
                }
            };
            match found
                .iter_mut()
                .find(|(c, _)| classes::same_class(&c.solution.q, &r.q, s.tolerance))
            {
                Some((c, file)) => {
                    c.starts += 1;
                    *file |= g.is_file();
                }
                None => found.push((
                    Class {
                        q_final: r.q_final.clone(),
                        turns: None,
                        j1: r.j1,
                        j2_at_deterministic: None,
                        j2_note: None,
                        status: r.status,
                        iterations: r.iterations,
                        starts: 1,
                        guess: g.clone(),
                        solution: r,
                    },
                    g.is_file(),
                )),
            }
        }
        // by J1, ties in the order found (a stable sort)
        found.sort_by(|a, b| a.0.j1.total_cmp(&b.0.j1));
        let file_class = found.iter().position(|(_, file)| *file);
        let mut list: Vec<Class> = found.into_iter().map(|(c, _)| c).collect();
        let angles = model.angles();
        if let Some(f) = file_class {
            let reference = list[f].q_final.clone();
            for c in &mut list {
                c.turns = Some(classes::turns_from(&c.q_final, &reference, &angles));
            }
        }
        if !self.uncertainty.is_null() {
            let mut objectives = self.objectives()?;
            let mut e = crate::objectives::Evaluation::new(objectives.num_controls());
            for c in &mut list {
                match objectives.evaluate(
                    &c.solution.controls_flat(),
                    crate::objectives::Level::Value,
                    &mut e,
                ) {
                    Ok(()) => c.j2_at_deterministic = Some(e.miss),
                    Err(err) => c.j2_note = Some(err.to_string()),
                }
            }
        }
        Ok(ClassReport {
            problem: model.name().to_string(),
            coordinates: model.coordinate_names(),
            angles,
            classes: list,
            file_class,
            guesses: guesses.len(),
            no_class,
            settings: s.clone(),
        })
    }

    /// The cheap check after a plain deterministic solve `det` (`[classes] check_starts`
    /// structured guesses, each capped at `3 × det`'s iterations + 50): a better class's
    /// solve, if one is found (its `J1` below `det`'s by more than 1e-6 relative).
    pub fn better_class(&self, det: &OcpResult) -> Result<Option<OcpResult>, Error> {
        if !det.status.is_success() {
            return Ok(None);
        }
        let model = self.model.as_ref();
        let kind = self.solver();
        let settings = capped_settings(
            &self.solver_settings(kind)?,
            Caps {
                max_iter: 3 * det.iterations + 50,
                max_time_s: self.pareto.max_time_s,
            },
        );
        let mut best: Option<OcpResult> = None;
        for g in classes::check_guesses(model, det, &self.classes) {
            let warm = model.start_point(&g.q_final, &g.bump);
            let Ok(r) = model.solve_ocp(kind, &settings, Some(&warm)) else {
                continue;
            };
            let bar = best.as_ref().map_or(det.j1, |b| b.j1);
            if r.status.is_success() && r.j1 < bar * (1.0 - 1e-6) {
                best = Some(r);
            }
        }
        Ok(best)
    }

    /// The problem's own front run of `method`: its solver, settings, `[pareto]` and
    /// `[methods]`.
    pub fn front_run(&self, method: FrontMethod) -> Result<FrontRun, Error> {
        Ok(FrontRun {
            method,
            solver: self.solver(),
            settings: self.solver_settings(self.solver())?,
            pareto: self.pareto.clone(),
            methods: self.methods.clone(),
        })
    }

    /// The fingerprint of a front of this problem computed by `run`: everything that
    /// determines its points (the keys and what is left out: [`fingerprint`]). It is saved in
    /// `front.json` and compared when the run is resumed ([`Self::check_fingerprint`]).
    pub fn fingerprint(&self, run: &FrontRun) -> Result<serde_json::Value, Error> {
        let (system, ocp) = match self.problem_file() {
            Some(pf) => fingerprint::file_parts(&pf)?,
            None => (serde_json::Value::Null, serde_json::Value::Null),
        };
        let mut m = serde_json::Map::new();
        m.insert("version".into(), fingerprint::VERSION.into());
        m.insert("problem".into(), self.name().into());
        m.insert("system".into(), system);
        m.insert("ocp".into(), ocp);
        m.insert("uncertainty".into(), self.uncertainty.clone());
        m.insert("model".into(), fingerprint::model_summary(self.model()));
        m.insert(
            "samples".into(),
            fingerprint::samples_summary(&self.samples),
        );
        m.extend(fingerprint::run_parts(run)?);
        if let Some(g) = &self.guess {
            m.insert(
                "guess".into(),
                serde_json::to_value(g.as_ref())
                    .map_err(|e| Error::InvalidProblem(format!("the guess as JSON: {e}")))?,
            );
        }
        Ok(serde_json::Value::Object(m))
    }

    /// Whether the saved front `saved` (named `saved_in` in the message, e.g. its path) is a
    /// front of this problem computed by `run`: its fingerprint equals
    /// [`Self::fingerprint`]. The error names the first key that differs with both values
    /// (`system.parameters.g: 9.81 in O/front.json, 3.0 now`); a front without a fingerprint
    /// (written by an earlier version, whose resume compared only the name and the sample
    /// count) is an error too, as its points cannot be checked.
    pub fn check_fingerprint(
        &self,
        run: &FrontRun,
        saved: &FrontState,
        saved_in: &str,
    ) -> Result<(), Error> {
        compare_fingerprint(saved, &self.fingerprint(run)?, saved_in)
    }

    /// The front of `method` with the problem's own settings, without stop requests or
    /// progress reports ([`Self::front_with`] has those).
    pub fn front(&self, method: FrontMethod) -> Result<FrontState, Error> {
        self.front_with(
            &self.front_run(method)?,
            None,
            RunControl::new(),
            &mut Silent,
        )
    }

    /// Compute (or continue, from `resume`, which is checked against the problem first: its
    /// method, its [fingerprint](Self::check_fingerprint), its sizes) the front of
    /// `run.method`: the deterministic DMOC solution first (unless resumed), then the
    /// method's points, each handed to `observer` for saving. When `control` stops the run,
    /// the returned state has `stop` set and can be resumed.
    pub fn front_with(
        &self,
        run: &FrontRun,
        resume: Option<FrontState>,
        control: RunControl,
        observer: &mut dyn Observer,
    ) -> Result<FrontState, Error> {
        let FrontRun {
            method,
            solver: kind,
            ref settings,
            ref pareto,
            methods: ref method_settings,
        } = *run;
        pareto.validate()?;
        method_settings.validate()?;
        let fp = self.fingerprint(run)?;
        let model = self.model.as_ref();
        let samples = &self.samples;
        let nu = model.intervals() * model.num_controls();
        // what the sweeps will keep, against what the machine has (an error now, not an
        // abort in an allocation later)
        self.check_memory(
            nu,
            pareto.hessian == HessianChoice::GaussNewton && pareto.measure.has_gauss_newton(),
            pareto.measure != Measure::Mean,
        )?;
        let mut point_settings = settings.clone();
        point_settings.set_tolerance(pareto.tol);
        let observer = &mut Stamped {
            inner: observer,
            comm: &self.comm,
        };
        let mut state = match resume {
            Some(mut s) => {
                check_resume(&s, method, method_settings, pareto.points)?;
                compare_fingerprint(&s, &fp, "the saved front")?;
                s.check_against(model.name(), samples.len(), nu)?;
                if method == FrontMethod::ReferencePoint {
                    s.settings.points = pareto.points;
                    s.complete = false;
                }
                if method == FrontMethod::Nsga2 {
                    s.complete = false;
                }
                s.stop = None;
                s
            }
            None => {
                let mut s = self.start(run, &point_settings, &control, observer)?;
                s.method = method;
                s.fingerprint = Some(fp);
                s
            }
        };
        state.objectives = Some(self.objective_definitions(pareto.measure));
        let mut objectives = self.objectives()?;
        objectives.set_measure(pareto.measure);
        // the deadline and stop requests are looked at between groups of samples too
        objectives.set_cancel(control.cancel());
        let mut driver = FrontDriver::new(objectives.as_mut(), kind, point_settings);
        driver.control = control.clone();
        driver.control_bounds = all_bounds(model);
        let mut methods = MethodDriver::new(driver, method_settings.clone());
        if state.complete && method != FrontMethod::ReferencePoint && method != FrontMethod::Nsga2 {
            observer.end("the saved run is complete: nothing to do");
            return Ok(state);
        }
        match methods.run(method, &mut state, observer) {
            // an evaluation outside a solve (a trade-off slope) abandoned: stopped like a solve
            Err(Error::Stopped(r)) => state.stop = Some(r),
            r => r?,
        }
        // a plain run says where its method left the start's class (a class's own front,
        // --global, is merged with the others instead)
        if self.guess.is_none() {
            if let Some(line) = self.mark_other_classes(&mut state) {
                observer.end(&line);
                observer.save(&state)?;
            }
        }
        stamp(&mut state, &self.comm);
        Ok(state)
    }

    /// Mark the points of `state` whose nominal motion ends in another class than the
    /// front's start (some coordinate of the final configuration more than
    /// [`OTHER_CLASS`] from the start's: another winding or inverse-kinematics branch): a note
    /// on each, and the notice line, if there are any.
    pub(crate) fn mark_other_classes(&self, state: &mut FrontState) -> Option<String> {
        let end = |u: &[f64]| {
            self.model
                .simulate(u, self.model.nominal_params())
                .ok()
                .and_then(|m| m.q.last().cloned())
        };
        let reference = end(&state.deterministic.controls)?;
        let mut marked = 0;
        for p in &mut state.points {
            let Some(q) = end(&p.controls) else { continue };
            if q.iter()
                .zip(&reference)
                .any(|(a, b)| (a - b).abs() > OTHER_CLASS)
            {
                let list: Vec<String> = q.iter().map(|v| format!("{v:.4}")).collect();
                let note = format!(
                    "another class than the start's: the nominal motion ends at ({})",
                    list.join(", ")
                );
                p.note = Some(match p.note.take() {
                    Some(n) => format!("{n}; {note}"),
                    None => note,
                });
                marked += 1;
            }
        }
        let dropped = state
            .failed
            .iter()
            .filter(|p| p.note.as_deref().is_some_and(|n| n.starts_with("dropped:")))
            .count();
        let dropped = match dropped {
            0 => String::new(),
            n => format!("; {n} points they dominate were dropped"),
        };
        (marked > 0).then(|| {
            format!(
                "notice: {marked} of {} points are in another class than the deterministic \
                 solution (their nominal motions end elsewhere, see their notes){dropped}: \
                 `dmoc classes` lists the classes, `dmoc pareto --global` computes a front in \
                 each",
                state.points.len()
            )
        })
    }

    /// The start of a new front: the deterministic DMOC solution and its objectives under
    /// uncertainty, or, when some samples cannot be simulated at its controls, the start found
    /// by continuation in the uncertainty's spread ([`crate::moo::spread`]).
    fn start(
        &self,
        run: &FrontRun,
        point_settings: &SolverSettings,
        control: &RunControl,
        observer: &mut dyn Observer,
    ) -> Result<FrontState, Error> {
        let model = self.model.as_ref();
        let pareto = &run.pareto;
        let det = deterministic_stage(
            model,
            run.solver,
            &run.settings,
            pareto.max_time_s,
            self.start_point().as_ref(),
            observer,
        )?;
        // a class's front (--global) is where it is meant to be; a plain run says when a
        // better class exists
        if self.guess.is_none() {
            if let Some(b) = self.better_class(&det)? {
                observer.end(&better_class_notice(&det, &b, None));
            }
        }
        let u = det.controls_flat();
        let mut source = SpreadSource {
            problem: self,
            measure: pareto.measure,
            control,
        };
        let solver = SpreadSolver {
            kind: run.solver,
            settings: point_settings,
            caps: FrontDriver::caps(pareto),
            hessian: pareto.hessian,
            bounds: all_bounds(model),
            control,
        };
        let (start, spread) = match try_values(&mut source, 1.0, &u, &solver)? {
            Ok(f) => {
                observer.end(&format!(
                    "deterministic DMOC solution: J1 {:.6} J2 {:.6e}, {} iter, {:.2} s",
                    f[0], f[1], det.iterations, det.time_s
                ));
                (
                    ObjectivePoint {
                        j1: f[0],
                        j2: f[1],
                        controls: u,
                    },
                    None,
                )
            }
            Err(sample) => {
                // the model checked along the failed sample's motion: a lost definiteness or a
                // non-finite expression is named
                let mut reason = sample.to_string();
                let params = self.samples.params.get(sample.sample);
                if let Some(m) = params.and_then(|p| model.check_motion(&u, p).model_error) {
                    reason = format!("{reason}; {m}");
                }
                observer.end(&format!(
                    "deterministic DMOC solution: J1 {:.6}, {} iter, {:.2} s; {reason}: \
                     continuing in the uncertainty's spread",
                    det.j1, det.iterations, det.time_s
                ));
                let (u1, f1, record) =
                    start_in_spread(&mut source, &u, det.j1, reason, &solver, observer)?;
                observer.end(&format!(
                    "the front starts at J1 {:.6} J2 {:.6e} (continuation in {} stages)",
                    f1[0],
                    f1[1],
                    record.stages.len()
                ));
                let start = ObjectivePoint {
                    j1: f1[0],
                    j2: f1[1],
                    controls: u1,
                };
                (start, Some(record))
            }
        };
        let mut s = FrontState::new(
            model.name(),
            run.solver,
            self.samples.len(),
            pareto.clone(),
            start,
            det.time_s,
        )?;
        s.spread = spread;
        Ok(s)
    }

    /// What `J1` and `J2` of this problem's fronts are (`front.json`'s `objectives`).
    pub fn objective_definitions(&self, measure: Measure) -> ObjectiveDefinitions {
        let model = self.model();
        let units = model.units();
        let controls: Vec<Component> = (0..model.num_controls())
            .map(|i| Component {
                name: format!("u{}", i + 1),
                unit: units.controls.get(i).cloned().unwrap_or_default(),
                weight: None,
            })
            .collect();
        let residuals = model
            .residual_names()
            .into_iter()
            .enumerate()
            .map(|(i, name)| Component {
                name,
                unit: units.residuals.get(i).cloned().unwrap_or_default(),
                weight: model.sqrt_weights().get(i).map(|w| w * w),
            })
            .collect();
        // (N m)² s when every control shares a known unit
        let first = &controls.first().map_or(String::new(), |c| c.unit.clone());
        let j1_unit = match !first.is_empty() && controls.iter().all(|c| &c.unit == first) {
            true if first.contains(' ') => format!("({first})² s"),
            true => format!("{first}² s"),
            false => String::new(),
        };
        let y = "Yⱼ = Σᵢ wᵢ rᵢ(ξⱼ)² (the weighted squared miss of sample j)";
        let j2 = match measure {
            Measure::Mean => format!("J2 = Σⱼ ρⱼ Yⱼ, {y}"),
            Measure::Variance => format!("J2 = Σⱼ ρⱼ Yⱼ² − (Σⱼ ρⱼ Yⱼ)², {y}"),
            Measure::Cvar { beta, .. } => format!("J2 = smoothed CVaR at level {beta} of Yⱼ, {y}"),
            Measure::FailureProbability { tolerance, .. } => format!(
                "J2 = smoothed Σⱼ ρⱼ [|r(ξⱼ)| > {tolerance}] (the probability of missing by more than the tolerance)"
            ),
        };
        ObjectiveDefinitions {
            j1: "J1 = (h/2) Σ_k |u_k|², k = 0 … K−1 (the control effort)".into(),
            j1_unit,
            j2,
            step_s: model.t_final() / model.intervals() as f64,
            controls,
            residuals,
        }
    }

    /// An error when the sweeps over this process's share of the samples would keep more
    /// memory than the machine has ([`crate::sampling::memory`]).
    fn check_memory(&self, nu: usize, gauss_newton: bool, per_sample: bool) -> Result<(), Error> {
        crate::sampling::memory::check(&SweepShape {
            samples: self.samples.len().div_ceil(crate::sampling::ranks().max(1)),
            controls: nu,
            residuals: self.model.residual_names().len(),
            gauss_newton,
            per_sample,
            signed: self.samples.weights.iter().any(|&w| w < 0.0),
        })
    }

    /// The chance-constrained problem: minimize the effort subject to the smoothed
    /// `P(|r| > tolerance) ≤ alpha` (see [`chance_constrained_with`]), from the deterministic
    /// solution, with caps on every stage, the run's `control` and progress to `observer`.
    pub fn chance(
        &self,
        spec: ChanceSpec,
        kind: SolverKind,
        settings: &SolverSettings,
        caps: ChanceCaps,
        control: &RunControl,
        observer: &mut dyn Observer,
    ) -> Result<ChanceResult, Error> {
        let model = self.model.as_ref();
        let det = deterministic_stage(
            model,
            kind,
            settings,
            caps.max_time_s,
            self.start_point().as_ref(),
            observer,
        )?;
        observer.end(&format!(
            "deterministic DMOC solution: {} iter, {:.2} s",
            det.iterations, det.time_s
        ));
        let mut obj = self.objectives()?;
        self.check_memory(obj.num_controls(), true, false)?;
        let start = ChanceStart {
            controls: det.controls_flat(),
            bounds: all_bounds(model),
        };
        chance_constrained_with(
            obj.as_mut(),
            start,
            kind,
            settings,
            spec.tolerance,
            spec.width,
            spec.alpha,
            caps,
            control,
            observer,
        )
    }

    /// Simulate every sample under the controls `u` (`K·m`, interval by interval).
    pub fn check_samples(&self, u: &[f64]) -> Result<CheckReport, Error> {
        let nu = self.model.intervals() * self.model.num_controls();
        if u.len() != nu {
            return Err(Error::Dimension {
                what: "controls".into(),
                expected: nu,
                got: u.len(),
            });
        }
        let mut obj = self.objectives()?;
        let reports = obj.check_samples(u);
        // the model checked along every sample's motion (in parallel, in sample order)
        let model = self.model.as_ref();
        let checks: Vec<_> = reports
            .par_iter()
            .map(|r| model.check_motion(u, &self.samples.params[r.sample]))
            .collect();
        let mut stats = SweepStats::default();
        let rows: Vec<CheckRow> = reports
            .into_iter()
            .zip(checks)
            .map(
                |(
                    r,
                    MotionCheck {
                        model_error,
                        limits,
                    },
                )| {
                    stats.merge(&r.stats);
                    CheckRow {
                        sample: r.sample,
                        params: r.params,
                        status: match &r.result {
                            Ok(()) => "ok".into(),
                            Err(e) => e.to_string(),
                        },
                        continued: r.continued,
                        newton_iterations: r.stats.newton.iterations,
                        max_newton_iterations: r.stats.newton.max_iterations,
                        max_residual: r.stats.newton.max_residual,
                        floor_steps: r.stats.newton.floor_steps,
                        model_error,
                        limits,
                    }
                },
            )
            .collect();
        Ok(CheckReport {
            problem: self.name().to_string(),
            samples: self.samples.len(),
            failed: rows
                .iter()
                .filter(|r| r.status != "ok" || r.model_error.is_some())
                .count(),
            continued: rows.iter().filter(|r| r.continued).count(),
            stats,
            rows,
        })
    }
}

/// The samples of `spec` over the model's parameters.
fn samples_of(model: &dyn Model, spec: &UncertaintySpec) -> Result<Samples, Error> {
    let names = model.param_names();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    Ok(spec.samples(&names, model.nominal_params())?)
}

/// [`Problem::check_fingerprint`] against the fingerprint `now`.
fn compare_fingerprint(
    saved: &FrontState,
    now: &serde_json::Value,
    saved_in: &str,
) -> Result<(), Error> {
    let Some(old) = &saved.fingerprint else {
        return Err(Error::InvalidProblem(format!(
            "cannot resume: {saved_in} has no fingerprint of its problem (it was written by \
             an earlier dmoc, whose resume compared only the name and the sample count), so \
             its points cannot be checked against this problem; compute the front again \
             (`dmoc pareto --force` overwrites it)"
        )));
    };
    match fingerprint::first_difference(old, now) {
        None => Ok(()),
        Some(d) => Err(Error::InvalidProblem(format!(
            "cannot resume: the problem is not the one of the saved front: {}; resume with \
             the problem and settings of the saved run, or compute this one in another \
             folder (or overwrite it with `dmoc pareto --force`)",
            d.describe(saved_in)
        ))),
    }
}

/// The objectives of a problem over its samples with their spread scaled
/// ([`Samples::scaled`]), for the continuation of [`crate::moo::spread`].
struct SpreadSource<'p> {
    problem: &'p Problem,
    measure: Measure,
    control: &'p RunControl,
}

impl Spread for SpreadSource<'_> {
    fn with(
        &mut self,
        sigma: f64,
        f: &mut dyn FnMut(&mut dyn UncertainObjectives) -> Result<(), Error>,
    ) -> Result<(), Error> {
        let scaled;
        let problem = if sigma == 1.0 {
            self.problem
        } else {
            let model = self.problem.model.as_ref();
            let samples =
                self.problem
                    .samples
                    .scaled(model.nominal_params(), &model.param_names(), sigma);
            scaled = self.problem.with_samples_unchecked(samples);
            &scaled
        };
        let mut objectives = problem.objectives()?;
        objectives.set_measure(self.measure);
        objectives.set_cancel(self.control.cancel());
        f(objectives.as_mut())
    }
}

/// How far (rad or m) a coordinate of a front point's final configuration may be from the
/// start's before the point counts as another class ([`Problem::front_with`]'s notice).
pub const OTHER_CLASS: f64 = 0.5;

/// The one-line notice of a better class `better` than `det` (`file`: the problem file's
/// path in the command it advises, if known).
pub fn better_class_notice(det: &OcpResult, better: &OcpResult, file: Option<&str>) -> String {
    let q: Vec<String> = better.q_final.iter().map(|v| format!("{v:.4}")).collect();
    let file = file.map(|f| format!(" {f}")).unwrap_or_default();
    format!(
        "notice: a better class exists: J1 {:.4} (final q ({})) against {:.4} from the file's \
         guess; `dmoc ocp{file} --global` solves it, `dmoc classes{file}` lists the classes, \
         `dmoc pareto{file} --global` gives the global front",
        better.j1,
        q.join(", "),
        det.j1
    )
}

/// Solve the deterministic problem, with an error if it did not end successfully.
fn deterministic(
    model: &dyn Model,
    kind: SolverKind,
    settings: &SolverSettings,
    warm: Option<&WarmStart>,
) -> Result<OcpResult, Error> {
    let det = model.solve_ocp(kind, settings, warm)?;
    if !det.status.is_success() {
        let why = if det.status == Status::Unresolved {
            det.resolution.summary()
        } else {
            det.solution.message.clone()
        };
        return Err(Error::InvalidProblem(format!(
            "the deterministic problem did not solve ({}): {why}",
            det.status
        )));
    }
    Ok(det)
}

/// [`deterministic`] as the first stage of a run: reported to `observer`, capped at
/// `max_time_s` seconds of wall time (no iteration cap beyond the solver's own).
fn deterministic_stage(
    model: &dyn Model,
    kind: SolverKind,
    settings: &SolverSettings,
    max_time_s: f64,
    warm: Option<&WarmStart>,
    observer: &mut dyn Observer,
) -> Result<OcpResult, Error> {
    observer.begin(&Stage {
        kind: StageKind::Deterministic,
        k: 1,
        of: 1,
        unit: 0,
        units: 1,
        label: "DMOC".into(),
    });
    let caps = Caps {
        max_iter: usize::MAX,
        max_time_s,
    };
    deterministic(model, kind, &capped_settings(settings, caps), warm)
}

/// Bounds of every control variable (the per-interval bounds repeated).
fn all_bounds(model: &dyn Model) -> Option<(Vec<f64>, Vec<f64>)> {
    let k = model.intervals();
    model
        .control_bounds()
        .map(|(lo, up)| (lo.repeat(k), up.repeat(k)))
}

/// Record the ranks and the communication cost of a distributed run in `state`.
fn stamp(state: &mut FrontState, comm: &CommLog) {
    let t = comm.get();
    state.ranks = crate::sampling::ranks();
    state.timing.distributed_evaluations = t.evaluations;
    state.timing.communication_per_evaluation_s = t.per_evaluation_s();
}

/// An observer that [`stamp`]s every state it saves.
struct Stamped<'o> {
    inner: &'o mut dyn Observer,
    comm: &'o CommLog,
}

impl Observer for Stamped<'_> {
    fn begin(&mut self, stage: &Stage) {
        self.inner.begin(stage)
    }
    fn tick(&mut self, iteration: usize, evaluations: usize) {
        self.inner.tick(iteration, evaluations)
    }
    fn end(&mut self, line: &str) {
        self.inner.end(line)
    }
    fn save(&mut self, state: &FrontState) -> Result<(), Error> {
        let mut s = state.clone();
        stamp(&mut s, self.comm);
        self.inner.save(&s)
    }
}

/// Whether a saved run fits what is asked now (method, points, method settings).
fn check_resume(
    saved: &FrontState,
    method: FrontMethod,
    ms: &MethodSettings,
    points: usize,
) -> Result<(), Error> {
    let bad = |m: String| Err(Error::InvalidProblem(format!("cannot resume: {m}")));
    if saved.method != method {
        return bad(format!(
            "the saved front was computed by {}, not {method} (pass --method {})",
            saved.method, saved.method
        ));
    }
    if let Some(old) = &saved.method_settings {
        if method.is_scalarization() && old.region != ms.region {
            return bad(format!(
                "the saved run used the region {:?}, not {:?}",
                old.region, ms.region
            ));
        }
        if method == FrontMethod::Nsga2
            && (old.nsga2.population != ms.nsga2.population
                || old.nsga2.seed != ms.nsga2.seed
                || old.box_halfwidth != ms.box_halfwidth)
        {
            return bad(format!(
                "the saved NSGA-II run used population {} and seed {} (box {}), not {} and {} \
                 (box {})",
                old.nsga2.population,
                old.nsga2.seed,
                old.box_halfwidth,
                ms.nsga2.population,
                ms.nsga2.seed,
                ms.box_halfwidth
            ));
        }
    }
    if method.is_scalarization() && saved.settings.points != points && !saved.complete {
        return bad(format!(
            "the saved {method} run places {} points; --points {points} would change every \
             one of them (start a new run)",
            saved.settings.points
        ));
    }
    Ok(())
}
