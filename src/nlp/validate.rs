//! The checks every solver makes before it evaluates anything: sizes, bounds, sparsity
//! patterns and the starting point. Shared by the Ipopt driver and the SQP solver.

use super::{Bounds, Nlp, Pattern, WarmStart};
use crate::error::Error;

/// A problem's structure, checked.
#[derive(Debug, Clone)]
pub struct CheckedProblem {
    pub bounds: Bounds,
    pub jacobian: Pattern,
    /// The Hessian pattern, when asked for and provided.
    pub hessian: Option<Pattern>,
    /// Starting point: the warm start's `x` or the problem's own, all finite.
    pub x0: Vec<f64>,
}

fn check_bounds(what: &str, lower: &[f64], upper: &[f64]) -> Result<(), Error> {
    for (i, (&lo, &up)) in lower.iter().zip(upper).enumerate() {
        if lo.is_nan() || up.is_nan() || lo > up || lo == f64::INFINITY || up == f64::NEG_INFINITY {
            return Err(Error::InvalidProblem(format!(
                "{what} {i} has bounds [{lo}, {up}]"
            )));
        }
    }
    Ok(())
}

fn check_shape(what: &str, p: &Pattern, nrows: usize, ncols: usize) -> Result<(), Error> {
    if p.nrows != nrows || p.ncols != ncols {
        return Err(Error::Dimension {
            what: format!("{what} pattern shape (rows × cols)"),
            expected: nrows * ncols,
            got: p.nrows * p.ncols,
        });
    }
    Ok(())
}

/// Check `nlp` (and a warm start) before a solve. `use_hessian` asks for the Hessian pattern.
pub fn check_problem<P: Nlp + ?Sized>(
    nlp: &P,
    use_hessian: bool,
    warm: Option<&WarmStart>,
) -> Result<CheckedProblem, Error> {
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    if n == 0 {
        return Err(Error::InvalidProblem("the problem has no variables".into()));
    }
    let bounds = Bounds::of(nlp);
    check_bounds("variable", &bounds.x_lower, &bounds.x_upper)?;
    check_bounds("constraint", &bounds.g_lower, &bounds.g_upper)?;
    let jacobian = nlp.jacobian_structure();
    check_shape("Jacobian", &jacobian, m, n)?;
    jacobian.validate("jacobian", false)?;
    let hessian = if use_hessian {
        nlp.hessian_structure()
    } else {
        None
    };
    if let Some(h) = &hessian {
        check_shape("Hessian", h, n, n)?;
        h.validate("hessian", true)?;
    }
    let mut x0 = vec![0.0; n];
    match warm {
        Some(w) if w.x.len() != n => {
            return Err(Error::Dimension {
                what: "warm-start point".into(),
                expected: n,
                got: w.x.len(),
            })
        }
        Some(w) => x0.copy_from_slice(&w.x),
        None => nlp.initial_point(&mut x0),
    }
    if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite {
            callback: "initial_point",
            index: i,
            value: x0[i],
        });
    }
    Ok(CheckedProblem {
        bounds,
        jacobian,
        hessian,
        x0,
    })
}
