//! The state of a front computation: what `front.json` holds (the schema), read back to
//! resume a run.
//!
//! [`FrontState`] carries the problem's name and sample count, the method and its settings,
//! the normalization `s = F / F(u_det)` (the deterministic DMOC solution at `(1, 1)`), the
//! deterministic point, every Pareto point with the target it was solved for and how its
//! solve ended ([`ParetoPoint`]), the failed attempts, timing and pass counts, where a method
//! other than the reference point stands ([`MethodProgress`]), why a session stopped
//! ([`StopReason`]), the finished front's quality ([`FrontQuality`]) and the fingerprint of
//! everything that determines the points (checked on resume). The types here only
//! describe; the drivers that fill them are `moo/front.rs` and `moo/methods.rs`.

use serde::{Deserialize, Serialize};

use super::indicators::{default_reference_point, FrontIndicators};
use super::nsga2::Nsga2Checkpoint;
use super::refpoint::Normalization;
use crate::config::{MethodSettings, ParetoSettings};
use crate::error::Error;
use crate::nlp::Status;
use crate::objectives::LimitViolation;
use crate::solver::SolverKind;

pub use crate::objectives::StopReason;

/// The front methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FrontMethod {
    /// The paper's reference-point walk.
    #[default]
    ReferencePoint,
    /// Weighted sums `w J₁ + (1 − w) J₂` of the normalized objectives.
    WeightedSum,
    /// Minimize `J₁` subject to `J₂ ≤ ε` (normalized).
    EpsilonConstraint,
    /// Normal boundary intersection (Das–Dennis).
    Nbi,
    /// NSGA-II (derivative-free baseline).
    Nsga2,
}

impl FrontMethod {
    /// Every method, in the order of `--method` help and comparison runs.
    pub const ALL: &'static [FrontMethod] = &[
        FrontMethod::ReferencePoint,
        FrontMethod::WeightedSum,
        FrontMethod::EpsilonConstraint,
        FrontMethod::Nbi,
        FrontMethod::Nsga2,
    ];
    /// The method's name in options, problem files and `front.json` (`reference-point`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            FrontMethod::ReferencePoint => "reference-point",
            FrontMethod::WeightedSum => "weighted-sum",
            FrontMethod::EpsilonConstraint => "epsilon-constraint",
            FrontMethod::Nbi => "nbi",
            FrontMethod::Nsga2 => "nsga2",
        }
    }
    /// Weighted sum, epsilon-constraint or NBI.
    pub fn is_scalarization(self) -> bool {
        matches!(
            self,
            FrontMethod::WeightedSum | FrontMethod::EpsilonConstraint | FrontMethod::Nbi
        )
    }
}

impl std::fmt::Display for FrontMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for FrontMethod {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        FrontMethod::ALL
            .iter()
            .copied()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| Error::InvalidOption {
                name: "method".into(),
                reason: format!(
                    "unknown method `{s}` (known: reference-point, weighted-sum, \
                     epsilon-constraint, nbi, nsga2)"
                ),
            })
    }
}

/// Where a run of a method other than the reference point stands (saved in `front.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MethodProgress {
    /// A scalarization: the anchors found so far (0, 1 or 2) and the number of scalarized
    /// solves done (each is in `points` or `failed`, `along` = its index).
    Scalarization {
        /// The guide front: reference points covering the region.
        #[serde(default)]
        guide: Vec<ParetoPoint>,
        /// The two anchors (minimum `J₁` and minimum `J₂`) found so far.
        anchors: Vec<ParetoPoint>,
        /// Scalarized solves done.
        attempts: usize,
    },
    /// NSGA-II after its last finished generation.
    Nsga2(Nsga2Checkpoint),
}

/// What a method run cost and how good its front is (`front.json`'s `quality`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontQuality {
    /// The method that made the front.
    pub method: FrontMethod,
    /// Indicators in normalized units `F / F(u_det)`.
    pub indicators: FrontIndicators,
    /// Passes over all samples (values, gradients, Gauss–Newton Hessians), anchors included.
    pub sample_passes: [usize; 3],
    /// Objective evaluations `F(u)` (one per pass).
    pub evaluations: usize,
    /// Points dropped because their solve failed or another point dominates them (each is in
    /// `failed` with the reason).
    pub discarded: usize,
    /// The anchors of the scalarizations, normalized.
    #[serde(default)]
    pub anchors: Option<[[f64; 2]; 2]>,
    /// Region of the scalarizations (units of `Ĵ₁(u_det)`).
    #[serde(default)]
    pub region: Option<[f64; 2]>,
}

/// Indicators of a finished front with the default reference point.
pub fn indicators_of(state: &FrontState) -> FrontIndicators {
    let pts = normalized_points(state);
    FrontIndicators::of(&pts, default_reference_point(&pts), "normalized")
}

/// The front's points in normalized units.
pub fn normalized_points(state: &FrontState) -> Vec<[f64; 2]> {
    state
        .points
        .iter()
        .map(|p| state.normalization.apply([p.j1, p.j2]))
        .collect()
}

/// A point of the objective plane with its controls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectivePoint {
    /// `J₁` (the control effort).
    #[serde(rename = "J1")]
    pub j1: f64,
    /// `J₂` (the measure of the miss).
    #[serde(rename = "J2")]
    pub j2: f64,
    /// The controls `u` (`nu` numbers, row `k` of the `K × m` controls at `m·k`).
    pub controls: Vec<f64>,
}

/// Where a point comes from; separate from the solver's [`Status`], which only a solver sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Origin {
    /// Solved by the solver as the method's own problem for this point (the status is that
    /// solve's).
    #[default]
    Solved,
    /// The method's own problem failed and the solution of another problem stands in for it
    /// (e.g. an anchor taken from a reference-point solve; the status is that solve's, the
    /// note says which).
    Fallback,
    /// A member of NSGA-II's final population: no solver ran (`status` is `None`).
    Evolutionary,
}

/// A number, or `null` (JSON has no NaN: a failed attempt's objectives are written as
/// `null`) read back as NaN.
fn number_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// One Pareto point (or a failed attempt at one, with NaN objectives) and how it was found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParetoPoint {
    /// `J₁` (the control effort); NaN (`null` in JSON) for a failed attempt.
    #[serde(rename = "J1", deserialize_with = "number_or_nan")]
    pub j1: f64,
    /// `J₂` (the measure of the miss); NaN for a failed attempt.
    #[serde(rename = "J2", deserialize_with = "number_or_nan")]
    pub j2: f64,
    /// Target `T` in objective units.
    pub target: [f64; 2],
    /// Target in normalized units.
    pub target_normalized: [f64; 2],
    /// Position along the walk: 0 for the first point, `+k` / `−k` for the k-th step towards
    /// more / less control effort.
    pub along: i32,
    /// The controls `u` of the point.
    pub controls: Vec<f64>,
    /// How the solve of this point's problem ended, as its solver said; `None` when no solver
    /// ran (NSGA-II).
    pub status: Option<Status>,
    /// Where the point comes from.
    #[serde(default)]
    pub origin: Origin,
    /// Why the attempt failed or the point was dropped, or what stands in for it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// Iterations of the point's solve.
    pub iterations: usize,
    /// Passes over all samples (values, gradients, Gauss–Newton Hessians).
    pub sample_passes: [usize; 3],
    /// Targets that were reachable and had to be pushed further.
    pub pushes: usize,
    /// Wall time of the point's solve (s).
    pub time_s: f64,
    /// The samples' violation of the OCP's position and velocity limits under the point's
    /// controls (`objectives/limits.rs`; absent without limits).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit_violation: Option<Box<LimitViolation>>,
    /// The homotopy class whose front the point belongs to: an index into
    /// [`FrontState::classes`] (a global front, `dmoc pareto --global`; absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<usize>,
}

impl ParetoPoint {
    /// A solver said this point's problem was solved (optimal or acceptable).
    pub fn solved(&self) -> bool {
        self.status.is_some_and(Status::is_success)
    }

    /// A failed attempt: no objective values, the start as controls.
    pub fn failed(status: Status, note: String, start: &[f64], time_s: f64) -> Self {
        ParetoPoint {
            j1: f64::NAN,
            j2: f64::NAN,
            target: [0.0; 2],
            target_normalized: [0.0; 2],
            along: 0,
            controls: start.to_vec(),
            status: Some(status),
            origin: Origin::Solved,
            note: Some(note),
            iterations: 0,
            sample_passes: [0; 3],
            pushes: 0,
            time_s,
            limit_violation: None,
            class: None,
        }
    }

    /// The status (or `none`) and the note, for messages.
    pub fn outcome(&self) -> String {
        let status = self.status.map_or("no solver status", Status::as_str);
        match &self.note {
            Some(n) => format!("{status} ({n})"),
            None => status.to_string(),
        }
    }
}

/// A failed solve as a failed point: evaluation errors as [`Status::EvaluationError`], the
/// rest as [`Status::Failure`], the error's text as the note.
pub(crate) fn error_point(e: &Error, start: &[f64], time_s: f64) -> ParetoPoint {
    let status = match e {
        Error::Simulation(_) | Error::Sample(_) | Error::NonFinite { .. } | Error::Eval(_) => {
            Status::EvaluationError
        }
        _ => Status::Failure,
    };
    ParetoPoint::failed(status, e.to_string(), start, time_s)
}

fn one_rank() -> usize {
    1
}

/// Timing of a front computation.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Wall time of the whole run so far (all sessions of a resumed run).
    pub total_s: f64,
    /// Deterministic DMOC solve.
    pub deterministic_s: f64,
    /// Mean time per reference point.
    pub per_point_s: f64,
    /// Distributed runs (MPI): evaluations of the latest session, and their mean wall time
    /// beyond the slowest rank's own sweep (broadcasts, reductions, waiting), in s.
    #[serde(default)]
    pub distributed_evaluations: usize,
    /// Mean communication time per evaluation (s), see `distributed_evaluations`.
    #[serde(default)]
    pub communication_per_evaluation_s: f64,
}

/// Everything a front computation produced so far (the content of `front.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontState {
    /// The problem's name (the problem file's `name`).
    pub problem: String,
    /// The front method of this run.
    #[serde(default)]
    pub method: FrontMethod,
    /// The solver of the inner problems.
    pub solver: SolverKind,
    /// Number of uncertainty samples.
    pub samples: usize,
    /// The `[pareto]` settings of the run.
    pub settings: ParetoSettings,
    /// Settings of the methods other than the reference point, as used by this run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method_settings: Option<MethodSettings>,
    /// The normalization `F / F(u_det)` of the objectives.
    pub normalization: Normalization,
    /// The deterministic DMOC solution evaluated under uncertainty: the start of the walk
    /// and the normalization's scale. When some samples could not be simulated at the
    /// deterministic controls, the start found by continuation in the uncertainty's spread
    /// instead (then [`FrontState::spread`] says how); when the start was dominated, the
    /// point the walk started from instead (then [`FrontState::dominated_starts`] lists the
    /// starts left).
    pub deterministic: ObjectivePoint,
    /// How the start was found when the deterministic controls could not start the front
    /// ([`crate::moo::spread`]); `None` when the front starts at the deterministic controls.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spread: Option<SpreadStart>,
    /// Starts the walk left, in order, because a point dominating them was found next to
    /// them (every target near them was reachable): the deterministic point first, then
    /// `deterministic` holds the start the walk went from. Empty when the walk started at
    /// the deterministic point.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub dominated_starts: Vec<ObjectivePoint>,
    /// Pareto points, ordered by `along` (increasing `J1`).
    pub points: Vec<ParetoPoint>,
    /// Attempts that failed or points that were dropped, each with its status and a note
    /// saying why (in the order they happened).
    #[serde(default)]
    pub failed: Vec<ParetoPoint>,
    /// Whether the walk towards more (`[0]`) and less (`[1]`) effort is finished.
    pub directions_done: [bool; 2],
    /// Wall times of the run.
    pub timing: Timing,
    /// MPI ranks of the latest session (1: one process).
    #[serde(default = "one_rank")]
    pub ranks: usize,
    /// Passes over all samples of the whole run (values / + gradients / + Gauss–Newton
    /// Hessians), all sessions of a resumed run.
    #[serde(default)]
    pub sample_passes: [usize; 3],
    /// Whether the front is finished (both directions of the walk, or the method's last point).
    pub complete: bool,
    /// Why the last session of the run stopped early (`None`: it ran to its end).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<StopReason>,
    /// Where a method other than the reference point stands (to resume it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub progress: Option<MethodProgress>,
    /// Method, indicators and cost of the finished front (see `moo/methods.rs`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quality: Option<FrontQuality>,
    /// Everything that determines the points — the problem file's system, OCP and
    /// uncertainty, the model, a digest of the samples, the measure, the settings of the
    /// method and of the solver — as a JSON object, compared key by key when the run is
    /// resumed ([`crate::app::fingerprint`], [`crate::app::Problem::check_fingerprint`]). `None`
    /// in the files of earlier versions, which cannot be resumed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<serde_json::Value>,
    /// What `J1` and `J2` are: formulas, the controls' and the residual components' names,
    /// units and weights (`None` in the files of earlier versions and for objectives built
    /// without a problem file's model).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub objectives: Option<ObjectiveDefinitions>,
    /// The homotopy classes of a global front (`dmoc pareto --global`; empty otherwise):
    /// every class the search found, by increasing deterministic `J1`, with the fronts
    /// computed in some of them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub classes: Vec<FrontClass>,
    /// Points of a class's front that the merge into the global front removed, each with a
    /// class whose point dominates it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub dominated_by_class: Vec<ClassDominated>,
}

/// One homotopy class of a global front (`dmoc classes`, `app/classes.rs`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontClass {
    /// The final configuration of the class's deterministic motion.
    pub q_final: Vec<f64>,
    /// The deterministic `J1` of the class.
    #[serde(rename = "J1")]
    pub j1: f64,
    /// `J2` at the class's deterministic controls (`None`: some sample cannot be simulated
    /// there).
    #[serde(rename = "J2_at_deterministic")]
    pub j2_at_deterministic: Option<f64>,
    /// The solver's status of the deterministic motion.
    pub status: Status,
    /// How many guesses of the search landed in the class.
    pub starts: usize,
    /// The subfolder of the output holding the class's own front (`None`: no front was
    /// computed in it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub front: Option<String>,
    /// Points of the class's front (0 without one).
    #[serde(default)]
    pub points: usize,
    /// Of those, the points in the global front.
    #[serde(default)]
    pub kept: usize,
    /// Sample passes of the class's front run (values, gradients and Gauss–Newton Hessians
    /// together).
    #[serde(default)]
    pub evaluations: usize,
}

/// A point of a class's front that another class's point dominates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassDominated {
    /// The class of the point (an index into [`FrontState::classes`]).
    pub class: usize,
    /// The class of a point that dominates it.
    pub by_class: usize,
    /// The point's `J1`.
    #[serde(rename = "J1")]
    pub j1: f64,
    /// The point's `J2`.
    #[serde(rename = "J2")]
    pub j2: f64,
}

/// The definitions of a front's two objectives, for readers of `front.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectiveDefinitions {
    /// `J1`'s formula.
    #[serde(rename = "J1")]
    pub j1: String,
    /// `J1`'s unit (from the controls' units; `""` where they are not known).
    #[serde(rename = "J1_unit")]
    pub j1_unit: String,
    /// `J2`'s formula (with the measure of the miss in use).
    #[serde(rename = "J2")]
    pub j2: String,
    /// The time step `h = t_f/K` (s).
    pub step_s: f64,
    /// The controls `u_{k,1} … u_{k,m}` of an interval.
    pub controls: Vec<Component>,
    /// The terminal residual components `rᵢ` and their weights `wᵢ`.
    pub residuals: Vec<Component>,
}

/// One control or residual component: its name, unit (`""`: not known) and weight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Component {
    /// Its name.
    pub name: String,
    /// Its unit (`"m"`, `"rad/s"`, `"N m"`; `""` where not known).
    pub unit: String,
    /// The weight `wᵢ` of a residual component in the miss (absent for a control).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weight: Option<f64>,
}

/// One solved stage of the continuation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpreadStage {
    /// The spread `σ` of this stage.
    pub spread: f64,
    /// `J₁` at the stage's solution.
    #[serde(rename = "J1")]
    pub j1: f64,
    /// `J₂` over the samples of spread `σ` at the stage's solution.
    #[serde(rename = "J2")]
    pub j2: f64,
    /// The solver's status.
    pub status: crate::nlp::Status,
    /// Iterations of the stage's solve.
    pub iterations: usize,
}

/// How the start of a front was found by continuation in the spread (recorded in
/// front.json as `spread`; [`crate::moo::spread`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpreadStart {
    /// Why the deterministic controls could not start the front (the first sample whose
    /// simulation failed there).
    pub reason: String,
    /// `J₁` of the deterministic DMOC solution.
    pub deterministic_j1: f64,
    /// The first spread `σ₀` at which every sample simulated at the deterministic controls.
    pub first_spread: f64,
    /// The scale `c₂` of the miss in the stages' weighted sum.
    pub miss_scale: f64,
    /// The stages, in order (the last one at `σ = 1`).
    pub stages: Vec<SpreadStage>,
}

/// The normalization `s = F / F(start)` of a front that starts at `start` (both objectives
/// positive and finite).
fn normalization_at(start: &ObjectivePoint) -> Result<Normalization, Error> {
    if !(start.j1 > 0.0 && start.j2 > 0.0 && start.j1.is_finite() && start.j2.is_finite()) {
        return Err(Error::InvalidProblem(format!(
            "cannot normalize by the deterministic point ({}, {})",
            start.j1, start.j2
        )));
    }
    Ok(Normalization {
        offset: [0.0, 0.0],
        scale: [start.j1, start.j2],
    })
}

impl FrontState {
    /// Start a front from the deterministic controls and their objective values.
    pub fn new(
        problem: &str,
        solver: SolverKind,
        samples: usize,
        settings: ParetoSettings,
        deterministic: ObjectivePoint,
        deterministic_s: f64,
    ) -> Result<Self, Error> {
        Ok(FrontState {
            problem: problem.to_string(),
            method: FrontMethod::ReferencePoint,
            solver,
            samples,
            normalization: normalization_at(&deterministic)?,
            settings,
            method_settings: None,
            deterministic,
            spread: None,
            dominated_starts: Vec::new(),
            points: Vec::new(),
            failed: Vec::new(),
            directions_done: [false, false],
            timing: Timing {
                deterministic_s,
                total_s: deterministic_s,
                ..Default::default()
            },
            ranks: 1,
            sample_passes: [0; 3],
            complete: false,
            stop: None,
            progress: None,
            quality: None,
            fingerprint: None,
            objectives: None,
            classes: Vec::new(),
            dominated_by_class: Vec::new(),
        })
    }

    /// Start the walk from `start` instead of the current start, which it dominates: the
    /// current one joins [`FrontState::dominated_starts`], the normalization becomes `F(start)`.
    pub(crate) fn restart_from(&mut self, start: ObjectivePoint) -> Result<(), Error> {
        self.normalization = normalization_at(&start)?;
        let old = std::mem::replace(&mut self.deterministic, start);
        self.dominated_starts.push(old);
        Ok(())
    }

    /// Check a saved state against the problem it is resumed on: the problem's name, number
    /// of samples and of controls, finite numbers everywhere a run reads them.
    pub fn check_against(
        &self,
        problem: &str,
        samples: usize,
        controls: usize,
    ) -> Result<(), Error> {
        let bad = |m: String| Err(Error::InvalidProblem(format!("the saved front {m}")));
        if self.problem != problem || self.samples != samples {
            return bad(format!(
                "is for `{}` with {} samples, not `{problem}` with {samples}",
                self.problem, self.samples
            ));
        }
        let n = |p: &[f64]| p.len() != controls || p.iter().any(|v| !v.is_finite());
        if n(&self.deterministic.controls) {
            return bad(format!(
                "has deterministic controls of length {} (or non-finite ones); the problem has \
                 {controls} controls (were `intervals` or the system changed?)",
                self.deterministic.controls.len()
            ));
        }
        let s = self.normalization.scale;
        if !(s[0] > 0.0 && s[1] > 0.0 && s[0].is_finite() && s[1].is_finite()) {
            return bad(format!("has an invalid normalization scale {s:?}"));
        }
        for p in &self.points {
            if n(&p.controls) || !p.j1.is_finite() || !p.j2.is_finite() {
                return bad(format!(
                    "has a point (along {:+}) with {} controls or non-finite values; the problem \
                     has {controls} controls",
                    p.along,
                    p.controls.len()
                ));
            }
        }
        if let Some(MethodProgress::Scalarization { anchors, .. }) = &self.progress {
            if anchors.iter().any(|a| n(&a.controls)) {
                return bad(format!("has an anchor without {controls} finite controls"));
            }
        }
        Ok(self.settings.validate()?)
    }

    /// The point furthest along direction `dir` (+1 or −1), or the first point.
    pub(crate) fn tip(&self, dir: i32) -> Option<&ParetoPoint> {
        if dir > 0 {
            self.points.iter().max_by_key(|p| p.along)
        } else {
            self.points.iter().min_by_key(|p| p.along)
        }
    }
}
