//! Derivative checker: central differences against a problem's own derivatives.
//!
//! For a step `hⱼ = step · max(1, |xⱼ|)`:
//! - gradient: `(f(x + hⱼeⱼ) − f(x − hⱼeⱼ)) / 2hⱼ` against `∂f/∂xⱼ`;
//! - Jacobian, column `j`: `(g(x + hⱼeⱼ) − g(x − hⱼeⱼ)) / 2hⱼ` against `∂g/∂xⱼ`;
//! - Hessian of the Lagrangian, column `j`: central differences of the *analytic*
//!   `∇ₓL = σ∇f + Jᵀλ` against the symmetric matrix assembled from the lower triangle, with
//!   `σ` and `λ` drawn pseudo-randomly (reproducibly) so that every constraint contributes.
//!
//! The error of an entry is `|analytic − fd| / max(1, |analytic|, |fd|)`: absolute for small
//! entries, relative for large ones. Entries the finite differences find but the pattern lacks
//! show up with `analytic = 0`. The report names the worst entry of each part.

use super::{Nlp, Pattern};
use crate::error::Error;

/// Settings of the derivative checker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckOptions {
    /// Relative finite-difference step (scaled by `max(1, |xⱼ|)`). Default `1e-6`.
    pub step: f64,
    /// Error above which an entry counts as wrong. Default `1e-6`.
    pub tolerance: f64,
    /// Seed of the multipliers used in the Hessian check.
    pub seed: u64,
    /// Check the Hessian when the problem has one. Default `true`.
    pub hessian: bool,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            step: 1e-6,
            tolerance: 1e-6,
            seed: 7,
            hessian: true,
        }
    }
}

/// The worst-matching entry of one derivative.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct WorstEntry {
    /// Row of the entry: the constraint (Jacobian), the variable (Hessian), 0 (gradient).
    pub row: usize,
    /// Column of the entry: the variable.
    pub col: usize,
    /// The problem's own value of the entry (0 where its pattern lacks the entry).
    pub analytic: f64,
    /// The central-difference value of the entry.
    pub finite_difference: f64,
    /// `|analytic − fd| / max(1, |analytic|, |fd|)` (∞ when either is NaN).
    pub error: f64,
}

impl WorstEntry {
    fn offer(&mut self, row: usize, col: usize, analytic: f64, fd: f64) {
        let err = (analytic - fd).abs() / 1f64.max(analytic.abs()).max(fd.abs());
        let err = if err.is_nan() { f64::INFINITY } else { err };
        if err >= self.error {
            *self = WorstEntry {
                row,
                col,
                analytic,
                finite_difference: fd,
                error: err,
            };
        }
    }
}

/// Outcome of [`check_derivatives`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DerivativeReport {
    /// The tolerance the entries were counted against ([`CheckOptions::tolerance`]).
    pub tolerance: f64,
    /// Worst gradient entry (`row` is always 0, `col` the variable).
    pub gradient: WorstEntry,
    /// Worst Jacobian entry, `None` without constraints.
    pub jacobian: Option<WorstEntry>,
    /// Worst Hessian entry, `None` when the problem has no exact Hessian.
    pub hessian: Option<WorstEntry>,
    /// Number of entries above the tolerance, over all parts.
    pub wrong_entries: usize,
}

impl DerivativeReport {
    /// All entries within tolerance.
    pub fn passed(&self) -> bool {
        self.wrong_entries == 0
    }

    /// Largest error over all parts.
    pub fn worst_error(&self) -> f64 {
        let j = self.jacobian.map_or(0.0, |w| w.error);
        let h = self.hessian.map_or(0.0, |w| w.error);
        self.gradient.error.max(j).max(h)
    }
}

impl std::fmt::Display for DerivativeReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let line = |f: &mut std::fmt::Formatter<'_>, name: &str, w: &WorstEntry| {
            writeln!(
                f,
                "  {name:<9} worst error {:.2e} at ({}, {}): analytic {:.10e}, finite difference {:.10e}",
                w.error, w.row, w.col, w.analytic, w.finite_difference
            )
        };
        writeln!(
            f,
            "derivative check ({} wrong entries, tolerance {:.0e}): {}",
            self.wrong_entries,
            self.tolerance,
            if self.passed() { "passed" } else { "FAILED" }
        )?;
        line(f, "gradient", &self.gradient)?;
        if let Some(w) = &self.jacobian {
            line(f, "jacobian", w)?;
        }
        match &self.hessian {
            Some(w) => line(f, "hessian", w),
            None => writeln!(f, "  hessian   (none: quasi-Newton)"),
        }
    }
}

/// Simple reproducible pseudo-random numbers in `[-1, 1]` (SplitMix64).
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

/// Per-column lists `(row, entry index)` of a pattern; `symmetric` also lists mirrored entries.
fn columns(p: &Pattern, symmetric: bool) -> Vec<Vec<(usize, usize)>> {
    let mut cols = vec![Vec::new(); p.ncols];
    for (k, (&i, &j)) in p.rows.iter().zip(&p.cols).enumerate() {
        cols[j].push((i, k));
        if symmetric && i != j {
            cols[i].push((j, k));
        }
    }
    cols
}

/// Compare the problem's derivatives with central differences at `x` (default: its starting
/// point). Fails only if the problem cannot be evaluated or its patterns are invalid.
pub fn check_derivatives<P: Nlp + ?Sized>(
    nlp: &mut P,
    x: Option<&[f64]>,
    opts: &CheckOptions,
) -> Result<DerivativeReport, Error> {
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    let mut x0 = vec![0.0; n];
    match x {
        Some(x) if x.len() != n => {
            return Err(Error::Dimension {
                what: "derivative check point".into(),
                expected: n,
                got: x.len(),
            })
        }
        Some(x) => x0.copy_from_slice(x),
        None => nlp.initial_point(&mut x0),
    }
    let jac = nlp.jacobian_structure();
    jac.validate("jacobian", false)?;
    let hess = if opts.hessian {
        nlp.hessian_structure()
    } else {
        None
    };
    if let Some(h) = &hess {
        h.validate("hessian", true)?;
    }
    let steps: Vec<f64> = x0.iter().map(|v| opts.step * v.abs().max(1.0)).collect();
    let mut wrong = 0usize;
    let tolerance = opts.tolerance;
    let mut count = |w: &mut WorstEntry, row, col, a: f64, fd: f64| {
        w.offer(row, col, a, fd);
        let err = (a - fd).abs() / 1f64.max(a.abs()).max(fd.abs());
        if !(err <= tolerance) {
            wrong += 1;
        }
    };

    // Gradient.
    let mut grad = vec![0.0; n];
    nlp.gradient(&x0, &mut grad)?;
    let mut gw = WorstEntry::default();
    let mut xp = x0.clone();
    for j in 0..n {
        xp[j] = x0[j] + steps[j];
        let fp = nlp.objective(&xp)?;
        xp[j] = x0[j] - steps[j];
        let fm = nlp.objective(&xp)?;
        xp[j] = x0[j];
        count(&mut gw, 0, j, grad[j], (fp - fm) / (2.0 * steps[j]));
    }

    // Jacobian.
    let mut jw = None;
    let mut jvals = vec![0.0; jac.nnz()];
    if m > 0 {
        nlp.jacobian_values(&x0, &mut jvals)?;
        let cols = columns(&jac, false);
        let (mut gp, mut gm, mut col) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        let mut w = WorstEntry::default();
        for j in 0..n {
            xp[j] = x0[j] + steps[j];
            nlp.constraints(&xp, &mut gp)?;
            xp[j] = x0[j] - steps[j];
            nlp.constraints(&xp, &mut gm)?;
            xp[j] = x0[j];
            col.fill(0.0);
            for &(i, k) in &cols[j] {
                col[i] += jvals[k];
            }
            for i in 0..m {
                let fd = (gp[i] - gm[i]) / (2.0 * steps[j]);
                if fd != 0.0 || col[i] != 0.0 {
                    count(&mut w, i, j, col[i], fd);
                }
            }
        }
        jw = Some(w);
    }

    // Hessian of the Lagrangian.
    let mut hw = None;
    if let Some(hp) = hess {
        let mut state = opts.seed;
        let sigma = 1.0 + 0.5 * splitmix(&mut state);
        let lambda: Vec<f64> = (0..m).map(|_| splitmix(&mut state)).collect();
        let mut hvals = vec![0.0; hp.nnz()];
        nlp.hessian_values(&x0, sigma, &lambda, &mut hvals)?;
        let cols = columns(&hp, true);
        let (mut lp, mut lm, mut col) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut w = WorstEntry::default();
        let mut lagrangian_gradient = |nlp: &mut P, x: &[f64], out: &mut [f64]| {
            nlp.gradient(x, out)?;
            for v in out.iter_mut() {
                *v *= sigma;
            }
            if m > 0 {
                nlp.jacobian_values(x, &mut jvals)?;
                for ((&i, &j), &v) in jac.rows.iter().zip(&jac.cols).zip(&jvals) {
                    out[j] += lambda[i] * v;
                }
            }
            Ok::<(), Error>(())
        };
        for j in 0..n {
            xp[j] = x0[j] + steps[j];
            lagrangian_gradient(nlp, &xp, &mut lp)?;
            xp[j] = x0[j] - steps[j];
            lagrangian_gradient(nlp, &xp, &mut lm)?;
            xp[j] = x0[j];
            col.fill(0.0);
            for &(i, k) in &cols[j] {
                col[i] += hvals[k];
            }
            for i in 0..n {
                let fd = (lp[i] - lm[i]) / (2.0 * steps[j]);
                if fd != 0.0 || col[i] != 0.0 {
                    count(&mut w, i, j, col[i], fd);
                }
            }
        }
        hw = Some(w);
    }

    Ok(DerivativeReport {
        tolerance: opts.tolerance,
        gradient: gw,
        jacobian: jw,
        hessian: hw,
        wrong_entries: wrong,
    })
}
