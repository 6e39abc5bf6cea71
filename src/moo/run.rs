//! Glue from a problem file to a computed front (used by `dmoc pareto` and the tests).

use super::control::{Caps, Counted, Observer, RunControl, Stage, StageKind};
use super::{
    FrontDriver, FrontMethod, FrontState, MethodDriver, ObjectivePoint, ParetoPoint,
    SampledObjectives, UncertainObjectives,
};
use crate::dmoc::solve_ocp;
use crate::error::Error;
use crate::mechanics::{LagrangianSystem, Task};
use crate::problem_file::ProblemFile;
use crate::solver::{SolverKind, SolverSettings};
use crate::uncertainty::Samples;
use crate::vi::VariationalIntegrator;

/// The sample set of a problem file (a single nominal sample without `[uncertainty]`).
pub fn samples_of(pf: &ProblemFile) -> Samples {
    let nominal = pf.system.nominal_params();
    match &pf.uncertainty {
        Some(u) => u.samples(pf.system.param_names(), &nominal),
        None => Samples::nominal(&nominal),
    }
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
    let pareto = pf.pareto.clone().unwrap_or_default();
    pareto.validate()?;
    pf.methods.clone().unwrap_or_default().validate()?;
    crate::with_system!(pf, |sys, task| front_for(
        pf, sys, task, method, kind, settings, resume, control, observer
    ))
}

/// Whether a saved run fits what is asked now (method, points, method settings).
fn check_resume(
    saved: &FrontState,
    method: FrontMethod,
    pf: &ProblemFile,
    points: usize,
) -> Result<(), Error> {
    let bad = |m: String| Err(Error::InvalidProblem(format!("cannot resume: {m}")));
    if saved.method != method {
        return bad(format!(
            "the saved front was computed by {}, not {method} (pass --method {})",
            saved.method, saved.method
        ));
    }
    let ms = pf.methods.clone().unwrap_or_default();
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

#[allow(clippy::too_many_arguments)]
fn front_for<S: LagrangianSystem<2>, Tk: Task<2>>(
    pf: &ProblemFile,
    sys: &S,
    task: &Tk,
    method: FrontMethod,
    kind: SolverKind,
    settings: &SolverSettings,
    resume: Option<FrontState>,
    control: RunControl,
    observer: &mut dyn Observer,
) -> Result<FrontState, Error> {
    let spec = pf.ocp_spec()?;
    let samples = samples_of(pf);
    let pareto = pf.pareto.clone().unwrap_or_default();
    let integ =
        VariationalIntegrator::new(sys, spec.t_final / spec.intervals as f64, pf.ocp.newton);
    let mut sampled =
        SampledObjectives::new(integ, task, spec.q0, spec.qdot0, &samples, spec.intervals)
            .with_measure(pareto.measure);
    let nu = sampled.num_controls();
    let mut objectives = Counted::new(&mut sampled, control.passes.clone());
    let mut point_settings = settings.clone();
    point_settings.set_tolerance(pareto.tol);
    let mut driver = FrontDriver::new(&mut objectives, kind, point_settings);
    driver.control = control.clone();
    driver.control_bounds = spec
        .control_bounds
        .as_ref()
        .map(|(lo, up)| (lo.repeat(spec.intervals), up.repeat(spec.intervals)));
    let mut state = match resume {
        Some(mut s) => {
            s.check_against(&pf.name, samples.len(), nu)?;
            check_resume(&s, method, pf, pareto.points)?;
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
                max_time_s: pareto.max_time_s,
            };
            let det_settings = super::control::capped_settings(settings, caps);
            let det = solve_ocp(pf, kind, &det_settings, None)?;
            if !det.status.is_success() {
                return Err(Error::InvalidProblem(format!(
                    "the deterministic problem did not solve ({}): {}",
                    det.status, det.solution.message
                )));
            }
            let u = det.controls_flat();
            let f = driver.evaluate(&u)?;
            observer.end(&format!(
                "deterministic DMOC solution: J1 {:.6} J2 {:.6e}, {} iter, {:.2} s",
                f[0], f[1], det.iterations, det.time_s
            ));
            let mut s = FrontState::new(
                &pf.name,
                kind,
                samples.len(),
                pareto,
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
    let mut methods = MethodDriver::new(driver, pf.methods.clone().unwrap_or_default());
    if state.complete && method != FrontMethod::ReferencePoint && method != FrontMethod::Nsga2 {
        observer.end("the saved run is complete: nothing to do");
        return Ok(state);
    }
    methods.run(method, &mut state, observer)?;
    Ok(state)
}
