//! The checks every solver makes before it evaluates anything: sizes, bounds, sparsity
//! patterns and the starting point. Shared by the Ipopt driver and the SQP solver.

use super::{Bounds, Nlp, Pattern, WarmStart};
use crate::error::Error;

/// A problem's structure, checked.
#[derive(Debug, Clone)]
pub(crate) struct CheckedProblem {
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
        return Err(Error::InvalidProblem(format!(
            "the {what} pattern is {}×{} (rows × cols), expected {nrows}×{ncols}",
            p.nrows, p.ncols
        )));
    }
    Ok(())
}

/// Check `nlp` (and a warm start) before a solve. `use_hessian` asks for the Hessian pattern.
pub(crate) fn check_problem<P: Nlp + ?Sized>(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nlp::{EvalResult, Nlp};

    /// Three variables, two constraints, with a Jacobian pattern of the given shape.
    struct Shaped(usize, usize);

    impl Nlp for Shaped {
        fn num_variables(&self) -> usize {
            3
        }
        fn num_constraints(&self) -> usize {
            2
        }
        fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
            lower.fill(0.0);
            upper.fill(1.0);
        }
        fn initial_point(&self, x: &mut [f64]) {
            x.fill(0.5);
        }
        fn objective(&mut self, _x: &[f64]) -> EvalResult<f64> {
            Ok(0.0)
        }
        fn gradient(&mut self, _x: &[f64], g: &mut [f64]) -> EvalResult {
            g.fill(0.0);
            Ok(())
        }
        fn jacobian_structure(&self) -> Pattern {
            Pattern::empty(self.0, self.1)
        }
    }

    #[test]
    fn transposed_pattern_names_both_shapes() {
        assert!(check_problem(&Shaped(2, 3), false, None).is_ok());
        let e = check_problem(&Shaped(3, 2), false, None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid problem: the Jacobian pattern is 3×2 (rows × cols), expected 2×3"
        );
    }
}
