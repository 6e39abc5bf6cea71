//! Solving the deterministic problem of a problem file and reporting it (`dmoc ocp`).

use serde::Serialize;

use super::DmocProblem;
use crate::error::Error;
use crate::mechanics::robot_arm::{tip, tip_velocity};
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
    /// Final tip position and velocity `(x, y, vx, vy)`.
    pub tip_final: [f64; 4],
    pub iterations: usize,
    pub time_s: f64,
    pub n_variables: usize,
    pub n_constraints: usize,
    /// Nodes `q_0 … q_K`.
    pub q: Vec<[f64; 2]>,
    /// Controls, one row `(τ₁, τ₂)` per interval.
    pub controls: Vec<[f64; 2]>,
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
    let arm = pf.system.two_link();
    let task = pf.ocp.task();
    let spec = pf.ocp_spec()?;
    let params = spec.params.clone();
    let mut nlp = DmocProblem::new(&arm, &task, spec)?;
    let sol = solver::solve(kind, settings, &mut nlp, warm, None)?;
    let (q, u) = nlp.unpack(&sol.x);
    let (_, pk) = nlp.terminal(&sol.x);
    let qf = *q.last().unwrap();
    let integ = VariationalIntegrator::new(&arm, nlp.step(), pf.ocp.newton);
    let qdot = integ.velocity(&qf, &pk, &params);
    let t = tip(&qf, &params);
    let v = tip_velocity(&qf, &qdot, &params);
    Ok(OcpResult {
        problem: pf.name.clone(),
        solver: kind,
        status: sol.status,
        j1: sol.objective,
        max_violation: sol.constraint_violation,
        q_final: qf,
        tip_final: [t[0], t[1], v[0], v[1]],
        iterations: sol.iterations,
        time_s: sol.time_s,
        n_variables: nlp.num_variables(),
        n_constraints: nlp.num_constraints(),
        q,
        controls: u.chunks(2).map(|c| [c[0], c[1]]).collect(),
        solution: sol,
    })
}
