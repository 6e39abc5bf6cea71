//! The model checked where it is evaluated: the potential `V(q; p)`, the mass matrix
//! `M(q; p)` and their first and second derivatives finite, and `M(q; p)` positive definite
//! (a Cholesky factorization `M = LLᵀ` that succeeds, so the kinetic energy `½q̇ᵀMq̇` is
//! positive for every `q̇ ≠ 0`), and the input matrix `B(p)` finite. Errors name the
//! expression (its key and text in the file for a `lagrangian` system), the value and the
//! configuration. [`super::build`] checks at `ocp.q0` and at the initial guess before any
//! solve, [`super::model`] along a solve's iterate or a sample's motion when they fail.

use crate::error::Error;
use crate::mechanics::{cholesky_check, LagrangianSystem};
use crate::problem_file::{ProblemFile, Scalar, SystemSpec};

/// `name = value, …` of a configuration, for messages.
pub(crate) fn configuration(names: &[String], q: &[f64]) -> String {
    q.iter()
        .enumerate()
        .map(|(i, v)| format!("{} = {v}", names.get(i).map_or("?", String::as_str)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The expressions of a `lagrangian` system's file (their text), quoted in messages.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExpressionTexts {
    mass: Vec<Vec<String>>,
    potential: String,
    input: Vec<Vec<String>>,
}

impl ExpressionTexts {
    /// The texts of a problem file's `lagrangian` system (`None` for other kinds).
    pub(crate) fn of(pf: &ProblemFile) -> Option<Self> {
        let texts = |m: &[Vec<Scalar>]| -> Vec<Vec<String>> {
            m.iter()
                .map(|row| row.iter().map(Scalar::text).collect())
                .collect()
        };
        match &pf.system {
            SystemSpec::Lagrangian {
                mass_matrix,
                potential,
                input_matrix,
                ..
            } => Some(ExpressionTexts {
                mass: texts(mass_matrix),
                potential: potential.text(),
                input: texts(input_matrix),
            }),
            _ => None,
        }
    }
}

/// `"text"` of an expression, at most a short excerpt of it.
fn quote(e: Option<&String>) -> String {
    let t = e.map_or("?", String::as_str);
    format!(
        "\"{}\"",
        crate::input::excerpt(t, 0).unwrap_or_else(|| t.to_string())
    )
}

/// The name of mass-matrix entry `(i, j)` (its key and text for a `lagrangian` system).
fn mass_key(texts: Option<&ExpressionTexts>, i: usize, j: usize) -> String {
    match texts {
        Some(t) => format!(
            "system.mass_matrix[{i}][{j}] = {}",
            quote(t.mass.get(i).and_then(|r| r.get(j)))
        ),
        None => format!("the mass matrix entry [{i}][{j}]"),
    }
}

/// The name of the potential (its key and text for a `lagrangian` system).
fn potential_key(texts: Option<&ExpressionTexts>) -> String {
    match texts {
        Some(t) => format!("system.potential = {}", quote(Some(&t.potential))),
        None => "the potential".to_string(),
    }
}

/// The input matrix `B(p)` (parameters only) finite, checked once at load time.
pub(crate) fn check_input_matrix<S: LagrangianSystem<N>, const N: usize>(
    sys: &S,
    params: &[f64],
    texts: Option<&ExpressionTexts>,
) -> Result<(), Error> {
    let m = sys.num_controls();
    let mut b = vec![0.0; N * m];
    sys.input_matrix(params, &mut b);
    if let Some((k, v)) = b.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        let (r, c) = (k / m, k % m);
        let key = match texts {
            Some(t) => format!(
                "system.input_matrix[{r}][{c}] = {}",
                quote(t.input.get(r).and_then(|row| row.get(c)))
            ),
            None => format!("the input matrix entry [{r}][{c}]"),
        };
        return Err(Error::InvalidProblem(format!(
            "{key} is {v} at the nominal parameters"
        )));
    }
    Ok(())
}

/// The potential, the mass matrix and their first and second derivatives finite at `q`, and
/// `M(q)` positive definite (a Cholesky factorization that succeeds); an error names the
/// expression (its key and text in the file for a `lagrangian` system), the value and the
/// configuration `at`.
pub(crate) fn check_model_at<S: LagrangianSystem<N>, const N: usize>(
    sys: &S,
    q: &[f64; N],
    params: &[f64],
    names: &[String],
    at: &str,
    texts: Option<&ExpressionTexts>,
) -> Result<(), Error> {
    let coordinate = |k: usize| names.get(k).map_or("?", String::as_str);
    let place = || format!("at {at} ({})", configuration(names, q));
    let fail =
        |what: String, v: f64| Err(Error::InvalidProblem(format!("{what} is {v} {}", place())));
    let v = sys.potential::<f64>(q, params);
    if !v.is_finite() {
        return fail(potential_key(texts), v);
    }
    let d = sys.derivatives(q, params);
    let entries = || (0..N).flat_map(|i| (0..N).map(move |j| (i, j)));
    if let Some((i, j)) = entries().find(|&(i, j)| !d.m[i][j].is_finite()) {
        return fail(mass_key(texts, i, j), d.m[i][j]);
    }
    for k in 0..N {
        if !d.dv[k].is_finite() {
            let what = format!(
                "the derivative in {} of {}",
                coordinate(k),
                potential_key(texts)
            );
            return fail(what, d.dv[k]);
        }
        if let Some((i, j)) = entries().find(|&(i, j)| !d.dm[k][i][j].is_finite()) {
            let what = format!(
                "the derivative in {} of {}",
                coordinate(k),
                mass_key(texts, i, j)
            );
            return fail(what, d.dm[k][i][j]);
        }
    }
    for (k, l) in entries() {
        if !d.d2v[k][l].is_finite() {
            return fail(
                format!("a second derivative of {}", potential_key(texts)),
                d.d2v[k][l],
            );
        }
        if let Some((i, j)) = entries().find(|&(i, j)| !d.d2m[k][l][i][j].is_finite()) {
            let what = format!("a second derivative of {}", mass_key(texts, i, j));
            return fail(what, d.d2m[k][l][i][j]);
        }
    }
    if let Err(k) = cholesky_check(&d.m) {
        let mass = if texts.is_some() {
            "system.mass_matrix"
        } else {
            "the mass matrix"
        };
        return Err(Error::InvalidProblem(format!(
            "{mass} is not positive definite {} (leading {k} × {k} minor ≤ 0: coordinate `{}` moves no inertia independently of the ones before it)",
            place(),
            coordinate(k - 1)
        )));
    }
    Ok(())
}
