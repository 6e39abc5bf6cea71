//! Glue from a problem file to a computed front (used by `dmoc pareto` and the tests).

use super::{
    FrontDriver, FrontMethod, FrontState, MethodDriver, ObjectivePoint, ParetoPoint,
    SampledObjectives,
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
/// `on_point` runs after every accepted point.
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

/// Compute the front of a problem file by any [`FrontMethod`] (only the reference-point
/// method can resume a saved run).
pub fn pareto_front_with(
    pf: &ProblemFile,
    method: FrontMethod,
    kind: SolverKind,
    settings: &SolverSettings,
    resume: Option<FrontState>,
    on_point: impl FnMut(&FrontState, &ParetoPoint) -> Result<(), Error>,
) -> Result<FrontState, Error> {
    if resume.is_some() && method != FrontMethod::ReferencePoint {
        return Err(Error::InvalidProblem(format!(
            "only the reference-point method can resume a run, not {method}"
        )));
    }
    crate::with_system!(pf, |sys, task| front_for(
        pf, sys, task, method, kind, settings, resume, on_point
    ))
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
    on_point: impl FnMut(&FrontState, &ParetoPoint) -> Result<(), Error>,
) -> Result<FrontState, Error> {
    let spec = pf.ocp_spec()?;
    let samples = samples_of(pf);
    let pareto = pf.pareto.clone().unwrap_or_default();
    let integ =
        VariationalIntegrator::new(sys, spec.t_final / spec.intervals as f64, pf.ocp.newton);
    pareto.measure.validate().map_err(Error::InvalidProblem)?;
    let mut objectives =
        SampledObjectives::new(integ, task, spec.q0, spec.qdot0, &samples, spec.intervals)
            .with_measure(pareto.measure);
    let mut point_settings = settings.clone();
    point_settings.set_tolerance(pareto.tol);
    let mut driver = FrontDriver::new(&mut objectives, kind, point_settings);
    driver.control_bounds = spec
        .control_bounds
        .as_ref()
        .map(|(lo, up)| (lo.repeat(spec.intervals), up.repeat(spec.intervals)));
    let mut state = match resume {
        Some(mut s) => {
            if s.samples != samples.len() || s.problem != pf.name {
                return Err(Error::InvalidProblem(format!(
                    "the saved front is for `{}` with {} samples, not `{}` with {}",
                    s.problem,
                    s.samples,
                    pf.name,
                    samples.len()
                )));
            }
            s.settings.points = pareto.points;
            s.complete = false;
            if s.points.len() < pareto.points {
                s.directions_done = s
                    .directions_done
                    .map(|d| d && s.points.len() >= pareto.points);
            }
            s
        }
        None => {
            let det = solve_ocp(pf, kind, settings, None)?;
            if !det.status.is_success() {
                return Err(Error::InvalidProblem(format!(
                    "the deterministic problem did not solve ({}): {}",
                    det.status, det.solution.message
                )));
            }
            let u = det.controls_flat();
            let f = driver.evaluate(&u)?;
            FrontState::new(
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
            )?
        }
    };
    let mut methods = MethodDriver::new(driver, pf.methods.clone().unwrap_or_default());
    methods.run(method, &mut state, on_point)?;
    Ok(state)
}
