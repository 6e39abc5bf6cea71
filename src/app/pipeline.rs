//! The pipeline steps of a problem file: samples, the deterministic solve, fronts, the
//! chance-constrained problem, sample checks and the data behind the figures.

use serde::Serialize;

use super::{Model, OcpResult};
use crate::error::Error;
use crate::moo::chance::{chance_constrained_with, ChanceCaps, ChanceResult, ChanceStart};
use crate::moo::control::{capped_settings, Caps, Counted, Observer, Silent, Stage, StageKind};
use crate::moo::{
    FrontDriver, FrontMethod, FrontState, MethodDriver, MethodSettings, ObjectivePoint,
    ParetoPoint, ParetoSettings, RunControl, SweepStats,
};
use crate::problem_file::ProblemFile;
use crate::report::figures::{Cloud, FigureData, PanelSpec, Series};
use crate::solver::{SolverKind, SolverSettings};
use crate::uncertainty::Samples;

/// The sample set of a problem file (a single nominal sample without `[uncertainty]`).
pub fn samples(pf: &ProblemFile, model: &dyn Model) -> Result<Samples, Error> {
    let nominal = model.nominal_params();
    match &pf.uncertainty {
        Some(u) => {
            let names = model.param_names();
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            u.validate(&names)
                .and_then(|_| u.samples(&names, nominal))
                .map_err(|e| Error::InvalidProblem(format!("[uncertainty]: {e}")))
        }
        None => Ok(Samples::nominal(nominal)),
    }
}

/// [`samples`] of a problem file (builds its model).
pub fn samples_of(pf: &ProblemFile) -> Result<Samples, Error> {
    let model = super::build(pf)?;
    samples(pf, model.as_ref())
}

/// Solve the deterministic problem of a problem file (`dmoc ocp`).
pub fn solve_ocp(
    pf: &ProblemFile,
    kind: SolverKind,
    settings: &SolverSettings,
    warm: Option<&crate::nlp::WarmStart>,
) -> Result<OcpResult, Error> {
    super::build(pf)?.solve_ocp(kind, settings, warm)
}

/// Solve the deterministic problem, with an error if it did not end successfully.
fn deterministic(
    model: &dyn Model,
    kind: SolverKind,
    settings: &SolverSettings,
) -> Result<OcpResult, Error> {
    let det = model.solve_ocp(kind, settings, None)?;
    if !det.status.is_success() {
        return Err(Error::InvalidProblem(format!(
            "the deterministic problem did not solve ({}): {}",
            det.status, det.solution.message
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
    deterministic(model, kind, &capped_settings(settings, caps))
}

/// Bounds of every control variable (the per-interval bounds repeated).
fn all_bounds(model: &dyn Model) -> Option<(Vec<f64>, Vec<f64>)> {
    let k = model.intervals();
    model
        .control_bounds()
        .map(|(lo, up)| (lo.repeat(k), up.repeat(k)))
}

/// Compute (or continue, from `resume`) the reference-point Pareto front of a problem file.
/// `on_point` runs after every change of the front with a point in it (the last point).
pub fn pareto_front(
    pf: &ProblemFile,
    kind: SolverKind,
    settings: &SolverSettings,
    resume: Option<FrontState>,
    on_point: impl FnMut(&FrontState, &ParetoPoint) -> Result<(), Error>,
) -> Result<FrontState, Error> {
    pareto_front_with(
        pf,
        FrontMethod::ReferencePoint,
        kind,
        settings,
        resume,
        on_point,
    )
}

/// Compute (or continue) the front of a problem file by any [`FrontMethod`], without stop
/// requests, deadline or progress report (see [`run_front`] for those).
pub fn pareto_front_with(
    pf: &ProblemFile,
    method: FrontMethod,
    kind: SolverKind,
    settings: &SolverSettings,
    resume: Option<FrontState>,
    on_point: impl FnMut(&FrontState, &ParetoPoint) -> Result<(), Error>,
) -> Result<FrontState, Error> {
    struct Hook<F>(F);
    impl<F: FnMut(&FrontState, &ParetoPoint) -> Result<(), Error>> Observer for Hook<F> {
        fn save(&mut self, state: &FrontState) -> Result<(), Error> {
            match state.points.last() {
                Some(p) => (self.0)(state, p),
                None => Ok(()),
            }
        }
    }
    run_front(
        pf,
        method,
        kind,
        settings,
        resume,
        RunControl::new(),
        &mut Hook(on_point),
    )
}

/// Compute (or continue, from `resume`, which is checked against the problem first) the
/// front of a problem file by `method`, under the run's `control`, reporting to `observer`.
/// When the control stops the run, the returned state has `stop` set and can be resumed.
pub fn run_front(
    pf: &ProblemFile,
    method: FrontMethod,
    kind: SolverKind,
    settings: &SolverSettings,
    resume: Option<FrontState>,
    control: RunControl,
    observer: &mut dyn Observer,
) -> Result<FrontState, Error> {
    let run = FrontRun {
        method,
        solver: kind,
        settings: settings.clone(),
        pareto: pf.pareto.clone().unwrap_or_default(),
        methods: pf.methods.clone().unwrap_or_default(),
    };
    let model = super::build(pf)?;
    let samples = samples(pf, model.as_ref())?;
    front(model.as_ref(), &samples, &run, resume, control, observer)
}

/// What a front run computes: the method, the solver, its settings and the front's settings
/// (the `[pareto]` and `[methods]` sections of a problem file).
#[derive(Debug, Clone, Default)]
pub struct FrontRun {
    pub method: FrontMethod,
    pub solver: SolverKind,
    pub settings: SolverSettings,
    pub pareto: ParetoSettings,
    pub methods: MethodSettings,
}

/// The front of any [`Model`] over `samples` (the library's entry; [`run_front`] is the
/// problem-file one): the deterministic DMOC solution first (unless resumed), then the
/// method's points, each saved through `observer`.
pub fn front(
    model: &dyn Model,
    samples: &Samples,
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
    let mut sampled = crate::distributed::wrap(model.objectives(samples), samples)?;
    sampled.set_measure(pareto.measure);
    let observer = &mut Distributed(observer);
    let nu = sampled.num_controls();
    let mut objectives = Counted::new(sampled.as_mut(), control.passes.clone());
    let mut point_settings = settings.clone();
    point_settings.set_tolerance(pareto.tol);
    let mut driver = FrontDriver::new(&mut objectives, kind, point_settings);
    driver.control = control.clone();
    driver.control_bounds = all_bounds(model);
    let mut state = match resume {
        Some(mut s) => {
            s.check_against(model.name(), samples.len(), nu)?;
            check_resume(&s, method, method_settings, pareto.points)?;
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
            let det = deterministic_stage(model, kind, settings, pareto.max_time_s, observer)?;
            let u = det.controls_flat();
            let f = driver.evaluate(&u)?;
            observer.end(&format!(
                "deterministic DMOC solution: J1 {:.6} J2 {:.6e}, {} iter, {:.2} s",
                f[0], f[1], det.iterations, det.time_s
            ));
            let mut s = FrontState::new(
                model.name(),
                kind,
                samples.len(),
                pareto.clone(),
                ObjectivePoint {
                    j1: f[0],
                    j2: f[1],
                    controls: u,
                },
                det.time_s,
            )?;
            s.method = method;
            s
        }
    };
    let mut methods = MethodDriver::new(driver, method_settings.clone());
    if state.complete && method != FrontMethod::ReferencePoint && method != FrontMethod::Nsga2 {
        observer.end("the saved run is complete: nothing to do");
        return Ok(state);
    }
    methods.run(method, &mut state, observer)?;
    Distributed::record(&mut state);
    Ok(state)
}

/// An observer that records the ranks and the communication time of a distributed run in
/// every state it saves.
struct Distributed<'o>(&'o mut dyn Observer);

impl Distributed<'_> {
    fn record(state: &mut FrontState) {
        let t = crate::distributed::timing();
        state.ranks = crate::distributed::ranks();
        state.timing.distributed_evaluations = t.evaluations;
        state.timing.communication_per_evaluation_s = t.per_evaluation_s();
    }
}

impl Observer for Distributed<'_> {
    fn begin(&mut self, stage: &Stage) {
        self.0.begin(stage)
    }
    fn tick(&mut self, iteration: usize, evaluations: usize) {
        self.0.tick(iteration, evaluations)
    }
    fn end(&mut self, line: &str) {
        self.0.end(line)
    }
    fn save(&mut self, state: &FrontState) -> Result<(), Error> {
        let mut s = state.clone();
        Self::record(&mut s);
        self.0.save(&s)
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

/// The chance-constrained problem of `pf`: minimize the effort subject to the smoothed
/// `P(|r| > tolerance) ≤ alpha` (see [`chance_constrained_with`]).
pub fn chance(
    pf: &ProblemFile,
    kind: SolverKind,
    settings: &SolverSettings,
    tolerance: f64,
    width: f64,
    alpha: f64,
) -> Result<ChanceResult, Error> {
    chance_with(
        pf,
        kind,
        settings,
        tolerance,
        width,
        alpha,
        ChanceCaps::default(),
        &RunControl::new(),
        &mut Silent,
    )
}

/// [`chance`] with caps on every stage, the run's `control` and progress to `observer`.
#[allow(clippy::too_many_arguments)]
pub fn chance_with(
    pf: &ProblemFile,
    kind: SolverKind,
    settings: &SolverSettings,
    tolerance: f64,
    width: f64,
    alpha: f64,
    caps: ChanceCaps,
    control: &RunControl,
    observer: &mut dyn Observer,
) -> Result<ChanceResult, Error> {
    let model = super::build(pf)?;
    let samples = samples(pf, model.as_ref())?;
    let det = deterministic_stage(model.as_ref(), kind, settings, caps.max_time_s, observer)?;
    observer.end(&format!(
        "deterministic DMOC solution: {} iter, {:.2} s",
        det.iterations, det.time_s
    ));
    let mut obj = crate::distributed::wrap(model.objectives(&samples), &samples)?;
    let start = ChanceStart {
        controls: det.controls_flat(),
        bounds: all_bounds(model.as_ref()),
    };
    chance_constrained_with(
        obj.as_mut(),
        start,
        kind,
        settings,
        tolerance,
        width,
        alpha,
        caps,
        control,
        observer,
    )
}

/// Every sample's simulation under one control sequence (`dmoc check-samples`).
#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    pub problem: String,
    pub samples: usize,
    pub failed: usize,
    /// Samples that needed the continuation fallback.
    pub continued: usize,
    /// Over all samples.
    pub stats: SweepStats,
    pub rows: Vec<CheckRow>,
}

/// One sample of a [`CheckReport`].
#[derive(Debug, Clone, Serialize)]
pub struct CheckRow {
    pub sample: usize,
    pub params: Vec<(String, f64)>,
    /// `ok`, or what failed.
    pub status: String,
    pub continued: bool,
    pub newton_iterations: usize,
    pub max_newton_iterations: usize,
    pub max_residual: f64,
    pub floor_steps: usize,
}

/// Simulate every sample of `pf` under `controls` (default: the deterministic solution).
pub fn check_samples(
    pf: &ProblemFile,
    controls: Option<Vec<f64>>,
    kind: SolverKind,
    settings: &SolverSettings,
) -> Result<CheckReport, Error> {
    let model = super::build(pf)?;
    let samples = samples(pf, model.as_ref())?;
    let u = match controls {
        Some(u) => u,
        None => deterministic(model.as_ref(), kind, settings)?.controls_flat(),
    };
    let nu = model.intervals() * model.num_controls();
    if u.len() != nu {
        return Err(Error::Dimension {
            what: "controls".into(),
            expected: nu,
            got: u.len(),
        });
    }
    let mut obj = crate::distributed::wrap(model.objectives(&samples), &samples)?;
    let reports = obj.check_samples(&u);
    let mut stats = SweepStats::default();
    let rows: Vec<CheckRow> = reports
        .into_iter()
        .map(|r| {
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
            }
        })
        .collect();
    Ok(CheckReport {
        problem: pf.name.clone(),
        samples: samples.len(),
        failed: rows.iter().filter(|r| r.status != "ok").count(),
        continued: rows.iter().filter(|r| r.continued).count(),
        stats,
        rows,
    })
}

/// Everything the figures of a front show, computed here so that the report only draws:
/// final-state clouds of the deterministic control and of PP1–PP3, and nominal motions of
/// PP1–PP3. Systems with an end effector (the arm, the cart-pole) show its position and
/// velocity, as in the paper; other systems show the terminal residual components in pairs
/// and every coordinate over time.
pub fn figure_data(pf: &ProblemFile, state: &FrontState) -> Result<FigureData, Error> {
    let model = super::build(pf)?;
    let samples = samples(pf, model.as_ref())?;
    if samples.len() != state.samples {
        return Err(Error::InvalidProblem(format!(
            "the front has {} samples, the problem file {}",
            state.samples,
            samples.len()
        )));
    }
    let marked = crate::report::figures::marked_points(state)
        .ok_or_else(|| Error::InvalidProblem("the front has no points to plot".into()))?;
    let nominal = model.nominal_params().to_vec();
    let end_effector =
        model.end_effector(&vec![0.0; model.dof()], &vec![0.0; model.dof()], &nominal);
    // the panels and the goal in each
    let residual_names = model.residual_names();
    let (panels, trajectory_names): (Vec<PanelSpec>, Vec<String>) = match end_effector {
        Some(_) => {
            let o = &pf.ocp;
            // the goal of the end effector: the arm's target, or the configuration goal mapped
            let goal = match (&o.target, &o.target_velocity) {
                (Some(t), Some(v)) if t.len() == 2 && v.len() == 2 => [t[0], t[1], v[0], v[1]],
                _ => {
                    let qf = o.q_final.clone().unwrap_or(vec![0.0; model.dof()]);
                    let vf = o.qdot_final.clone().unwrap_or(vec![0.0; model.dof()]);
                    model.end_effector(&qf, &vf, &nominal).expect("has one")
                }
            };
            (
                vec![
                    PanelSpec {
                        what: "tip positions".into(),
                        labels: ["tip x (m)".into(), "tip y (m)".into()],
                        goal: [goal[0], goal[1]],
                    },
                    PanelSpec {
                        what: "tip velocities".into(),
                        labels: ["tip velocity x (m/s)".into(), "tip velocity y (m/s)".into()],
                        goal: [goal[2], goal[3]],
                    },
                ],
                vec!["tip x".into(), "tip y".into()],
            )
        }
        None => {
            let panels = residual_names
                .chunks(2)
                .map(|pair| {
                    let y = pair.get(1).cloned().unwrap_or_else(|| "0".into());
                    PanelSpec {
                        what: format!("residual ({}, {y})", pair[0]),
                        labels: [pair[0].clone(), y],
                        goal: [0.0, 0.0],
                    }
                })
                .collect();
            (panels, model.coordinate_names())
        }
    };
    let project = |q: &[f64], qdot: &[f64], p: &[f64]| -> Vec<[f64; 2]> {
        match model.end_effector(q, qdot, p) {
            Some(e) => vec![[e[0], e[1]], [e[2], e[3]]],
            None => {
                let r = model.terminal_residual(q, qdot, p);
                r.chunks(2)
                    .map(|c| [c[0], c.get(1).copied().unwrap_or(0.0)])
                    .collect()
            }
        }
    };
    let mut obj = crate::distributed::wrap(model.objectives(&samples), &samples)?;
    let mut cloud = |u: &[f64]| -> Result<Cloud, Error> {
        let finals = obj
            .final_states(u)
            .map_err(|e| Error::Simulation(e.to_string()))?;
        let mut panels_pts: Vec<Vec<[f64; 2]>> =
            vec![Vec::with_capacity(finals.len()); panels.len()];
        for ((q, v), p) in finals.iter().zip(&samples.params) {
            for (k, pt) in project(q, v, p).into_iter().enumerate() {
                panels_pts[k].push(pt);
            }
        }
        Ok(Cloud { panels: panels_pts })
    };
    let deterministic = cloud(&state.deterministic.controls)?;
    let mut clouds = Vec::new();
    let mut motions = Vec::new();
    for &i in &marked {
        let u = &state.points[i].controls;
        clouds.push(cloud(u)?);
        let m = model.simulate(u, &nominal)?;
        let values: Vec<Vec<f64>> =
            m.q.iter()
                .zip(&m.qdot)
                .map(|(q, v)| match model.end_effector(q, v, &nominal) {
                    Some(e) => vec![e[0], e[1]],
                    None => q.clone(),
                })
                .collect();
        motions.push(Series { t: m.t, values });
    }
    drop(obj);
    let goal_values: Vec<Option<f64>> = match end_effector {
        Some(_) => vec![Some(panels[0].goal[0]), Some(panels[0].goal[1])],
        None => match &pf.ocp.q_final {
            Some(qf) => qf.iter().map(|v| Some(*v)).collect(),
            None => vec![None; model.dof()],
        },
    };
    Ok(FigureData {
        samples,
        marked,
        panels,
        deterministic,
        clouds,
        trajectory_axis: if end_effector.is_some() {
            "tip coordinate (m)".into()
        } else {
            "coordinate".into()
        },
        trajectory_names,
        trajectory_goals: goal_values,
        motions,
        t_final: model.t_final(),
    })
}
