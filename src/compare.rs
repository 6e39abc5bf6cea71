//! Comparison runs: solve a set of problems with each solver and tabulate the outcomes.
//!
//! A [`Case`] is a named problem constructor plus an optional reference optimum `f*`; the
//! built-in Hock–Schittkowski set comes from [`builtin_cases`], and any other source (e.g.
//! `.nl` files) plugs in through [`Case::new`] with a closure that builds a boxed [`Nlp`].
//! [`run`] solves every case with every solver (a fresh instance per solve) and returns one
//! [`Row`] per pair; a solver error (invalid problem, too large for dense SQP, callback
//! failure) is recorded in its row, never aborts the run. With `repeats > 1` each solve is
//! repeated and the **median** wall time is reported (the other fields come from the first
//! solve; the solvers are deterministic). The relative error to `f*` is
//! `|f − f*| / max(1, |f*|)` ([`crate::hs::relative_error`]).

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::hs;
use crate::nlp::{Nlp, Status};
use crate::solver::{self, SolverKind, SolverSettings};

/// Builds a fresh instance of a problem.
pub type Constructor = Box<dyn Fn() -> Result<Box<dyn Nlp>, Error> + Send + Sync>;

/// One problem of a comparison run.
pub struct Case {
    pub name: String,
    /// Reference optimal objective, when known.
    pub reference: Option<f64>,
    make: Constructor,
}

impl Case {
    /// A case from any constructor (e.g. one that reads a `.nl` file).
    pub fn new(
        name: impl Into<String>,
        reference: Option<f64>,
        make: impl Fn() -> Result<Box<dyn Nlp>, Error> + Send + Sync + 'static,
    ) -> Self {
        Case {
            name: name.into(),
            reference,
            make: Box::new(make),
        }
    }

    /// A fresh instance.
    pub fn build(&self) -> Result<Box<dyn Nlp>, Error> {
        (self.make)()
    }
}

impl std::fmt::Debug for Case {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Case({}, f* = {:?})", self.name, self.reference)
    }
}

/// The built-in problems with a known optimum ([`hs::all`]).
pub fn builtin_cases() -> Vec<Case> {
    hs::all()
        .into_iter()
        .map(|p| {
            Case::new(p.name, p.fstar, move || {
                Ok(Box::new(p.build()) as Box<dyn Nlp>)
            })
        })
        .collect()
}

/// Outcome of one (problem, solver) solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub problem: String,
    pub n: usize,
    pub m: usize,
    pub solver: SolverKind,
    /// `None` when the solver returned an error (see `error`).
    pub status: Option<Status>,
    pub objective: Option<f64>,
    pub reference: Option<f64>,
    pub relative_error: Option<f64>,
    pub constraint_violation: Option<f64>,
    pub iterations: usize,
    /// Objective evaluations.
    pub function_evaluations: usize,
    pub gradient_evaluations: usize,
    /// Wall time of the solve in seconds (median over the repeats); `None` when the problem
    /// could not be built.
    pub time_s: Option<f64>,
    pub repeats: usize,
    pub message: String,
    pub error: Option<String>,
}

impl Row {
    /// Optimal or acceptable.
    pub fn solved(&self) -> bool {
        self.status.is_some_and(Status::is_success)
    }

    /// The reference optimum was reached within `tol` (relative).
    pub fn reached(&self, tol: f64) -> bool {
        self.relative_error.is_some_and(|e| e <= tol)
    }
}

fn median(v: &mut [f64]) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let k = v.len();
    if k == 0 {
        None
    } else if k % 2 == 1 {
        Some(v[k / 2])
    } else {
        Some(0.5 * (v[k / 2 - 1] + v[k / 2]))
    }
}

/// Solve every case with every solver; `repeats ≥ 1` solves per pair for the median time.
pub fn run(
    cases: &[Case],
    solvers: &[SolverKind],
    settings: &SolverSettings,
    repeats: usize,
) -> Vec<Row> {
    let repeats = repeats.max(1);
    let mut rows = Vec::with_capacity(cases.len() * solvers.len());
    let mut times = Vec::with_capacity(repeats);
    for case in cases {
        for &kind in solvers {
            times.clear();
            let mut row = Row {
                problem: case.name.clone(),
                n: 0,
                m: 0,
                solver: kind,
                status: None,
                objective: None,
                reference: case.reference,
                relative_error: None,
                constraint_violation: None,
                iterations: 0,
                function_evaluations: 0,
                gradient_evaluations: 0,
                time_s: None,
                repeats,
                message: String::new(),
                error: None,
            };
            for rep in 0..repeats {
                let mut nlp = match case.build() {
                    Ok(p) => p,
                    Err(e) => {
                        row.error = Some(e.to_string());
                        break;
                    }
                };
                row.n = nlp.num_variables();
                row.m = nlp.num_constraints();
                let t0 = std::time::Instant::now();
                let result = solver::solve(kind, settings, nlp.as_mut(), None, None);
                let elapsed = t0.elapsed().as_secs_f64();
                match result {
                    Ok(s) => {
                        times.push(s.time_s.min(elapsed));
                        if rep == 0 {
                            row.status = Some(s.status);
                            row.objective = Some(s.objective);
                            row.relative_error =
                                case.reference.map(|f| hs::relative_error(s.objective, f));
                            row.constraint_violation = Some(s.constraint_violation);
                            row.iterations = s.iterations;
                            row.function_evaluations = s.evaluations.objective;
                            row.gradient_evaluations = s.evaluations.gradient;
                            row.message = s.message;
                        }
                    }
                    Err(e) => {
                        times.push(elapsed);
                        row.error = Some(e.to_string());
                        break;
                    }
                }
            }
            row.time_s = median(&mut times);
            rows.push(row);
        }
    }
    rows
}

/// Per-solver totals of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolverSummary {
    pub solver: SolverKind,
    pub problems: usize,
    /// Optimal or acceptable.
    pub solved: usize,
    /// Problems with a reference optimum, and how many of them were reached within `tol`.
    pub with_reference: usize,
    pub reached: usize,
    pub tol: f64,
    /// Sum of the (median) solve times in seconds.
    pub total_time_s: f64,
}

/// Totals per solver (in the order of first appearance).
pub fn summarize(rows: &[Row], tol: f64) -> Vec<SolverSummary> {
    let mut out: Vec<SolverSummary> = Vec::new();
    for r in rows {
        let i = match out.iter().position(|s| s.solver == r.solver) {
            Some(i) => i,
            None => {
                out.push(SolverSummary {
                    solver: r.solver,
                    problems: 0,
                    solved: 0,
                    with_reference: 0,
                    reached: 0,
                    tol,
                    total_time_s: 0.0,
                });
                out.len() - 1
            }
        };
        let s = &mut out[i];
        s.problems += 1;
        s.solved += usize::from(r.solved());
        s.with_reference += usize::from(r.reference.is_some());
        s.reached += usize::from(r.reached(tol));
        s.total_time_s += r.time_s.unwrap_or(0.0);
    }
    out
}

/// Problems where two solvers both report optimal but their objectives differ by more than
/// `tol` (relative, as [`hs::relative_error`]): `(problem, solver a, f_a, solver b, f_b)`.
pub fn disagreements(rows: &[Row], tol: f64) -> Vec<(String, SolverKind, f64, SolverKind, f64)> {
    let mut out = Vec::new();
    for (i, a) in rows.iter().enumerate() {
        for b in &rows[i + 1..] {
            if a.problem != b.problem || a.solver == b.solver {
                continue;
            }
            if let (Some(Status::Optimal), Some(Status::Optimal), Some(fa), Some(fb)) =
                (a.status, b.status, a.objective, b.objective)
            {
                if hs::relative_error(fa, fb) > tol {
                    out.push((a.problem.clone(), a.solver, fa, b.solver, fb));
                }
            }
        }
    }
    out
}

/// The rows as a fixed-width text table.
pub fn format_table(rows: &[Row]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:>4} {:>4} {:<6} {:<16} {:>17} {:>9} {:>6} {:>6} {:>10}",
        "problem", "n", "m", "solver", "status", "objective", "rel.err", "iter", "f-eval", "time"
    );
    for r in rows {
        let status = match (r.status, &r.error) {
            (Some(st), _) => st.as_str().to_string(),
            (None, Some(_)) => "error".to_string(),
            (None, None) => "-".to_string(),
        };
        let obj = r
            .objective
            .map_or_else(|| "-".to_string(), |f| format!("{f:.9e}"));
        let err = r
            .relative_error
            .map_or_else(|| "-".to_string(), |e| format!("{e:.1e}"));
        let time = r
            .time_s
            .map_or_else(|| "-".to_string(), |t| format!("{:.2}ms", t * 1e3));
        let _ = writeln!(
            s,
            "{:<12} {:>4} {:>4} {:<6} {:<16} {:>17} {:>9} {:>6} {:>6} {:>10}",
            r.problem,
            r.n,
            r.m,
            r.solver.as_str(),
            status,
            obj,
            err,
            r.iterations,
            r.function_evaluations,
            time
        );
        if let Some(e) = &r.error {
            let _ = writeln!(s, "    error: {e}");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_tabulates_every_pair_and_records_errors() {
        let mut cases = builtin_cases();
        cases.truncate(3);
        cases.push(Case::new("broken", None, || {
            Err(Error::InvalidProblem("cannot build".into()))
        }));
        let solvers = [SolverKind::Ipopt, SolverKind::Sqp];
        let rows = run(&cases, &solvers, &SolverSettings::default(), 3);
        assert_eq!(rows.len(), 8);
        for r in &rows[..6] {
            assert!(r.solved() && r.reached(1e-5), "{r:?}");
            assert!(r.time_s.unwrap() > 0.0 && r.function_evaluations > 0 && r.n == 2);
        }
        assert!(rows[6].error.as_deref().unwrap().contains("cannot build"));
        assert!(rows[7].status.is_none());
        let sum = summarize(&rows, 1e-5);
        assert_eq!(sum.len(), 2);
        assert_eq!((sum[1].problems, sum[1].solved, sum[1].reached), (4, 3, 3));
        assert!(disagreements(&rows, 1e-6).is_empty());
        let table = format_table(&rows);
        assert!(table.contains("rosenbrock") && table.contains("error: invalid problem"));
        let json = serde_json::to_string(&rows).unwrap();
        let back: Vec<Row> = serde_json::from_str(&json).unwrap();
        assert_eq!(back.len(), rows.len());
    }

    #[test]
    fn disagreement_is_detected() {
        let mk = |solver, f| Row {
            problem: "p".into(),
            n: 1,
            m: 0,
            solver,
            status: Some(Status::Optimal),
            objective: Some(f),
            reference: None,
            relative_error: None,
            constraint_violation: Some(0.0),
            iterations: 1,
            function_evaluations: 1,
            gradient_evaluations: 1,
            time_s: Some(1e-3),
            repeats: 1,
            message: String::new(),
            error: None,
        };
        let rows = [mk(SolverKind::Ipopt, 1.0), mk(SolverKind::Sqp, 1.1)];
        assert_eq!(disagreements(&rows, 1e-6).len(), 1);
        assert!(disagreements(&rows, 0.2).is_empty());
    }

    #[test]
    fn median_of_even_and_odd() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&mut []), None);
    }
}
