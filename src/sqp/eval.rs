//! Guarded evaluation of the user's problem for the SQP driver.
//!
//! Every callback runs inside `catch_unwind`: a panic becomes [`Error::CallbackPanic`], a NaN
//! or ±∞ in an output becomes [`Error::NonFinite`] (both naming the callback and stopping the
//! solve), and an [`crate::nlp::EvalError`] is *soft*: the call returns `Ok(false)` and the
//! driver backs off (shorter line-search step) or ends with
//! [`crate::nlp::Status::EvaluationError`]. Sparse Jacobian and Hessian values are scattered
//! into dense work matrices allocated once per solve.

use std::panic::{catch_unwind, AssertUnwindSafe};

use nalgebra::DMatrix;

use crate::error::{panic_message, Error};
use crate::nlp::{EvalCounts, EvalResult, Nlp, Pattern};

/// The problem plus its patterns, value buffers and call counts.
pub(crate) struct Evaluator<'a, P: Nlp + ?Sized> {
    nlp: &'a mut P,
    jac: Pattern,
    jac_values: Vec<f64>,
    hess: Option<Pattern>,
    hess_values: Vec<f64>,
    pub counts: EvalCounts,
    /// Message of the most recent soft evaluation failure.
    pub last_error: Option<String>,
}

fn finite(callback: &'static str, v: &[f64]) -> Result<(), Error> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(index) => Err(Error::NonFinite {
            callback,
            index,
            value: v[index],
        }),
    }
}

impl<'a, P: Nlp + ?Sized> Evaluator<'a, P> {
    pub(super) fn new(nlp: &'a mut P, jac: Pattern, hess: Option<Pattern>) -> Self {
        let jac_values = vec![0.0; jac.nnz()];
        let hess_values = vec![0.0; hess.as_ref().map_or(0, Pattern::nnz)];
        Evaluator {
            nlp,
            jac,
            jac_values,
            hess,
            hess_values,
            counts: EvalCounts::default(),
            last_error: None,
        }
    }

    /// Run user code: `Ok(true)` on success, `Ok(false)` on a soft failure.
    fn guard(
        last_error: &mut Option<String>,
        name: &'static str,
        f: impl FnOnce() -> EvalResult,
    ) -> Result<bool, Error> {
        match catch_unwind(AssertUnwindSafe(f)) {
            Ok(Ok(())) => Ok(true),
            Ok(Err(e)) => {
                *last_error = Some(format!("{name}: {}", e.message()));
                Ok(false)
            }
            Err(payload) => Err(Error::CallbackPanic {
                callback: name,
                message: panic_message(payload.as_ref()),
            }),
        }
    }

    /// `f(x)`, `None` on a soft failure.
    pub(super) fn objective(&mut self, x: &[f64]) -> Result<Option<f64>, Error> {
        self.counts.objective += 1;
        let mut v = 0.0;
        let nlp = &mut *self.nlp;
        let ok = Self::guard(&mut self.last_error, "objective", || {
            v = nlp.objective(x)?;
            Ok(())
        })?;
        if !ok {
            return Ok(None);
        }
        finite("objective", &[v])?;
        Ok(Some(v))
    }

    pub(super) fn gradient(&mut self, x: &[f64], grad: &mut [f64]) -> Result<bool, Error> {
        self.counts.gradient += 1;
        let nlp = &mut *self.nlp;
        let ok = Self::guard(&mut self.last_error, "gradient", || nlp.gradient(x, grad))?;
        if ok {
            finite("gradient", grad)?;
        }
        Ok(ok)
    }

    pub(super) fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> Result<bool, Error> {
        if g.is_empty() {
            return Ok(true);
        }
        self.counts.constraints += 1;
        let nlp = &mut *self.nlp;
        let ok = Self::guard(&mut self.last_error, "constraints", || {
            nlp.constraints(x, g)
        })?;
        if ok {
            finite("constraints", g)?;
        }
        Ok(ok)
    }

    /// Jacobian values in pattern order into `vals`.
    pub(super) fn jacobian_values(&mut self, x: &[f64], vals: &mut [f64]) -> Result<bool, Error> {
        if self.jac.nrows == 0 {
            return Ok(true);
        }
        self.counts.jacobian += 1;
        let nlp = &mut *self.nlp;
        let ok = Self::guard(&mut self.last_error, "jacobian_values", || {
            nlp.jacobian_values(x, vals)
        })?;
        if ok {
            finite("jacobian_values", vals)?;
        }
        Ok(ok)
    }

    /// Values of the lower triangle of `∇²L(x, 1, λ)` in pattern order into `vals`;
    /// `Ok(false)` also when the problem has no Hessian.
    pub(super) fn hessian_values(
        &mut self,
        x: &[f64],
        lambda: &[f64],
        vals: &mut [f64],
    ) -> Result<bool, Error> {
        if self.hess.is_none() {
            return Ok(false);
        }
        self.counts.hessian += 1;
        let nlp = &mut *self.nlp;
        let ok = Self::guard(&mut self.last_error, "hessian_values", || {
            nlp.hessian_values(x, 1.0, lambda, vals)
        })?;
        if ok {
            finite("hessian_values", vals)?;
        }
        Ok(ok)
    }

    /// Jacobian into `jt` (n × m, column `i` = ∇gᵢ).
    pub(super) fn jacobian(&mut self, x: &[f64], jt: &mut DMatrix<f64>) -> Result<bool, Error> {
        if self.jac.nrows == 0 {
            return Ok(true);
        }
        let mut vals = std::mem::take(&mut self.jac_values);
        let ok = self.jacobian_values(x, &mut vals);
        self.jac_values = vals;
        if !ok? {
            return Ok(false);
        }
        jt.fill(0.0);
        // a row-major m × n buffer is the column-major n × m transpose
        self.jac
            .add_to_dense(&self.jac_values, jt.as_mut_slice(), false);
        Ok(true)
    }

    /// Dense symmetric `∇²L(x, 1, λ)` into `h` (n × n).
    pub(super) fn hessian(
        &mut self,
        x: &[f64],
        lambda: &[f64],
        h: &mut DMatrix<f64>,
    ) -> Result<bool, Error> {
        let Some(pat) = self.hess.take() else {
            return Ok(false);
        };
        let mut vals = std::mem::take(&mut self.hess_values);
        self.hess = Some(pat);
        let ok = self.hessian_values(x, lambda, &mut vals);
        self.hess_values = vals;
        if !ok? {
            return Ok(false);
        }
        h.fill(0.0);
        if let Some(pat) = &self.hess {
            pat.add_to_dense(&self.hess_values, h.as_mut_slice(), true);
        }
        Ok(true)
    }
}
