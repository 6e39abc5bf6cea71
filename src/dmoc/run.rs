//! Solving the deterministic problem of a problem file and reporting it (`dmoc ocp`).

use serde::Serialize;

use super::DmocProblem;
use crate::error::Error;
use crate::mechanics::{LagrangianSystem, Task};
use crate::nlp::{Nlp, Solution, Status, WarmStart};
use crate::problem_file::ProblemFile;
use crate::solver::{self, SolverKind, SolverSettings};
use crate::vi::VariationalIntegrator;

/// Outcome of a deterministic DMOC solve.
#[derive(Debug, Clone, Serialize)]
pub struct OcpResult {
    pub problem: String,
    pub solver: SolverKind,
    pub status: Status,
    /// Control effort `J₁ = Σ h ½|u_k|²`.
    #[serde(rename = "J1")]
    pub j1: f64,
    /// Largest constraint violation (integrator equations, initial and terminal conditions).
    pub max_violation: f64,
    pub q_final: [f64; 2],
    /// Final velocity `q̇_K` (from the final momentum).
    pub qdot_final: [f64; 2],
    /// Final end-effector position and velocity `(x, y, vx, vy)`: the arm's tip, or the
    /// cart-pole's pole tip.
    pub tip_final: [f64; 4],
    pub iterations: usize,
    pub time_s: f64,
    pub n_variables: usize,
    pub n_constraints: usize,
    /// Nodes `q_0 … q_K`.
    pub q: Vec<[f64; 2]>,
    /// Controls, one row (`m` entries, e.g. `(τ₁, τ₂)`) per interval.
    pub controls: Vec<Vec<f64>>,
    #[serde(skip)]
    pub solution: Solution,
}

impl OcpResult {
    /// Controls as a flat vector (`K × m`).
    pub fn controls_flat(&self) -> Vec<f64> {
        self.controls.iter().flatten().copied().collect()
    }
}

/// Solve the deterministic problem of `pf` with the given solver.
pub fn solve_ocp(
    pf: &ProblemFile,
    kind: SolverKind,
    settings: &SolverSettings,
    warm: Option<&WarmStart>,
) -> Result<OcpResult, Error> {
    let mut r = crate::with_system!(pf, |sys, task| solve_ocp_for(
        pf, sys, task, kind, settings, warm
    ))?;
    r.tip_final =
        pf.system_and_task()
            .tip_state(&r.q_final, &r.qdot_final, &pf.system.nominal_params());
    Ok(r)
}

/// [`solve_ocp`] for a given system and task (`tip_final` left zero).
pub fn solve_ocp_for<S: LagrangianSystem<2>, Tk: Task<2>>(
    pf: &ProblemFile,
    sys: &S,
    task: &Tk,
    kind: SolverKind,
    settings: &SolverSettings,
    warm: Option<&WarmStart>,
) -> Result<OcpResult, Error> {
    let spec = pf.ocp_spec()?;
    let params = spec.params.clone();
    let m = sys.num_controls();
    let mut nlp = DmocProblem::new(sys, task, spec)?;
    let sol = solver::solve(kind, settings, &mut nlp, warm, None)?;
    let (q, u) = nlp.unpack(&sol.x);
    let (_, pk) = nlp.terminal(&sol.x);
    let qf = *q.last().unwrap();
    let integ = VariationalIntegrator::new(sys, nlp.step(), pf.ocp.newton);
    let qdot = integ.velocity(&qf, &pk, &params);
    Ok(OcpResult {
        problem: pf.name.clone(),
        solver: kind,
        status: sol.status,
        j1: sol.objective,
        max_violation: sol.constraint_violation,
        q_final: qf,
        qdot_final: qdot,
        tip_final: [0.0; 4],
        iterations: sol.iterations,
        time_s: sol.time_s,
        n_variables: nlp.num_variables(),
        n_constraints: nlp.num_constraints(),
        q,
        controls: u.chunks(m).map(|c| c.to_vec()).collect(),
        solution: sol,
    })
}
