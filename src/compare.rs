//! Comparison runs: solve a set of problems with each solver and tabulate the outcomes.
//!
//! A [`Case`] is a named problem constructor plus an optional reference optimum `f*`; the
//! built-in Hock–Schittkowski set comes from [`builtin_cases`], AMPL `.nl` files (single files
//! or folders, with reference values from a `fstar.csv` next to them) from [`nl_cases`], and
//! any other source plugs in through [`Case::new`] with a closure that builds a boxed [`Nlp`].
//! [`run`] solves every case with every solver (a fresh instance per solve) and returns one
//! [`Row`] per pair; a solver error (invalid problem, too large for dense SQP, callback
//! failure) is recorded in its row, never aborts the run. With `repeats > 1` each solve is
//! repeated and the **median** wall time is reported (the other fields come from the first
//! solve; the solvers are deterministic). The relative error to `f*` is
//! `|f − f*| / max(1, |f*|)` ([`crate::hs::relative_error`]).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::hs;
use crate::nl::{self, NlOptions};
use crate::nlp::{Nlp, Status};
use crate::solver::{self, SolverKind, SolverSettings};

/// Builds a fresh instance of a problem, with the factor (±1) that turns the solver's
/// objective into the one to report (−1 for a maximization written as a minimization).
pub type Constructor = Box<dyn Fn() -> Result<(Box<dyn Nlp>, f64), Error> + Send + Sync>;

/// One problem of a comparison run.
pub struct Case {
    /// Name of the problem in the table (a built-in problem's name, or the `.nl` file's stem).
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
            make: Box::new(move || make().map(|p| (p, 1.0))),
        }
    }

    /// A case whose constructor also returns the objective's reporting sign (see
    /// [`Constructor`]).
    pub fn with_sign(
        name: impl Into<String>,
        reference: Option<f64>,
        make: impl Fn() -> Result<(Box<dyn Nlp>, f64), Error> + Send + Sync + 'static,
    ) -> Self {
        Case {
            name: name.into(),
            reference,
            make: Box::new(make),
        }
    }

    /// A fresh instance.
    pub fn build(&self) -> Result<Box<dyn Nlp>, Error> {
        (self.make)().map(|(p, _)| p)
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

/// Reference optima from a `fstar.csv` (`problem,fstar,source_line,disputed`): name →
/// `(f*, disputed)`. A missing file gives an empty map.
pub fn read_fstar_csv(path: &Path) -> Result<HashMap<String, (f64, bool)>, Error> {
    let mut out = HashMap::new();
    let text = match crate::input::read_text(path, crate::input::InputKind::Table) {
        Ok(t) => t,
        Err(crate::input::InputError::Io { source, .. })
            if source.kind() == std::io::ErrorKind::NotFound =>
        {
            return Ok(out)
        }
        Err(e) => return Err(e.into()),
    };
    for line in text.lines().skip(1) {
        let cols: Vec<&str> = line.split(',').collect();
        if cols.len() >= 4 {
            if let Ok(v) = cols[1].trim().parse::<f64>() {
                let disputed = cols[cols.len() - 1].trim() == "yes";
                out.insert(cols[0].trim().to_string(), (v, disputed));
            }
        }
    }
    Ok(out)
}

/// Cases from `.nl` files: each path is a file or a folder (all `*.nl` in it, sorted). The
/// reference optimum of `NAME.nl` is the non-disputed `f*` of `NAME` in the `fstar.csv` of
/// its folder, if any. Files are read when a solve needs them (errors land in the row).
pub fn nl_cases(paths: &[PathBuf]) -> Result<Vec<Case>, Error> {
    let io = |path: &Path, source| Error::Io {
        path: path.display().to_string(),
        source,
    };
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut in_dir: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| io(p, e))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|e| e == "nl"))
                .collect();
            in_dir.sort();
            files.extend(in_dir);
        } else if p.is_file() {
            files.push(p.clone());
        } else {
            return Err(io(
                p,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"),
            ));
        }
    }
    let mut fstar_by_dir: HashMap<PathBuf, HashMap<String, (f64, bool)>> = HashMap::new();
    let mut cases = Vec::with_capacity(files.len());
    for f in files {
        let dir = f.parent().map(Path::to_path_buf).unwrap_or_default();
        if !fstar_by_dir.contains_key(&dir) {
            let table = read_fstar_csv(&dir.join("fstar.csv"))?;
            fstar_by_dir.insert(dir.clone(), table);
        }
        let name = f
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| f.display().to_string());
        let reference = fstar_by_dir[&dir]
            .get(&name)
            .and_then(|&(v, disputed)| (!disputed).then_some(v));
        cases.push(Case::with_sign(name, reference, move || {
            let p = nl::load(&f, &NlOptions::default())?;
            let sign = p.file_objective(1.0);
            Ok((Box::new(p) as Box<dyn Nlp>, sign))
        }));
    }
    Ok(cases)
}

/// Outcome of one (problem, solver) solve. `objective` is the problem's own objective (for
/// `.nl` files the file's, i.e. a maximization is reported as such).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The case's name ([`Case::name`]).
    pub problem: String,
    /// Number of variables (0 when the problem could not be built).
    pub n: usize,
    /// Number of constraints (0 when the problem could not be built).
    pub m: usize,
    /// The solver of this row.
    pub solver: SolverKind,
    /// `None` when the solver returned an error (see `error`).
    pub status: Option<Status>,
    /// The final objective, in the problem's own sense (`None` on an error).
    pub objective: Option<f64>,
    /// The reference optimum `f*` of the case, when known.
    pub reference: Option<f64>,
    /// `|f − f*| / max(1, |f*|)`, when both are known.
    pub relative_error: Option<f64>,
    /// Largest bound or constraint violation at the final point (`None` on an error).
    pub constraint_violation: Option<f64>,
    /// Solver iterations (of the first solve).
    pub iterations: usize,
    /// Objective evaluations.
    pub function_evaluations: usize,
    /// Objective gradient evaluations.
    pub gradient_evaluations: usize,
    /// Wall time of the solve in seconds (median over the repeats); `None` when the problem
    /// could not be built.
    pub time_s: Option<f64>,
    /// Solves of this pair for the median time (the run's `repeats`, at least 1).
    pub repeats: usize,
    /// The solver's own wording of the outcome (empty on an error).
    pub message: String,
    /// The error when the problem could not be built or the solver refused or failed it.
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
                let (mut nlp, sign) = match (case.make)() {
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
                            let objective = sign * s.objective;
                            row.status = Some(s.status);
                            row.objective = Some(objective);
                            row.relative_error =
                                case.reference.map(|f| hs::relative_error(objective, f));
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
    /// The solver these totals are of.
    pub solver: SolverKind,
    /// Rows (problems) run with this solver.
    pub problems: usize,
    /// Optimal or acceptable.
    pub solved: usize,
    /// Problems with a reference optimum, and how many of them were reached within `tol`.
    pub with_reference: usize,
    /// Of those, the ones whose relative error is at most `tol`.
    pub reached: usize,
    /// The relative tolerance of `reached`.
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
    fn nl_cases_read_files_and_reference_values() {
        let dir = std::env::temp_dir().join(format!("dmoc-compare-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // HS071 as written by Pyomo (vendored test material of the `.nl` reader)
        let sample =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/nl/samples/hs071.pyomo610.nl");
        std::fs::copy(&sample, dir.join("sq.nl")).unwrap();
        std::fs::write(dir.join("bad.nl"), "not an nl file").unwrap();
        std::fs::write(
            dir.join("fstar.csv"),
            "problem,fstar,source_line,disputed\nsq,17.0140173,x,no\nbad,1.0,x,yes\n",
        )
        .unwrap();
        let cases = nl_cases(std::slice::from_ref(&dir)).unwrap();
        let names: Vec<&str> = cases.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["bad", "sq"]);
        assert_eq!(
            cases[0].reference, None,
            "disputed values are not references"
        );
        assert_eq!(cases[1].reference, Some(17.0140173));
        let rows = run(&cases, &[SolverKind::Sqp], &SolverSettings::default(), 1);
        assert!(rows[0].error.is_some(), "{:?}", rows[0]);
        assert!(
            rows[1].reached(1e-7) && rows[1].n == 4 && rows[1].m == 2,
            "{:?}",
            rows[1]
        );
        assert!(nl_cases(&[dir.join("missing.nl")]).is_err());
        // a maximization (of a square, unbounded) is reported with the file's sign
        let max = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/nl/samples/amplnlreader/hs6max.nl");
        let rows = run(
            &nl_cases(&[max]).unwrap(),
            &[SolverKind::Sqp],
            &Default::default(),
            1,
        );
        assert!(rows[0].objective.unwrap() > 0.0, "{:?}", rows[0]);
        std::fs::remove_dir_all(&dir).ok();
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
