//! Scalarizations of the bi-objective problem `min_u (s₁(u), s₂(u))` other than the reference
//! point, as NLPs over the controls (plus one scalar for NBI), on the same sampled objectives.
//!
//! `s = (F − o)/c` are the normalized objectives of the front (`s = F / F(u_det)`), with
//! `∇sᵢ = ∇Fᵢ/cᵢ` and `Hᵢ = ∇²sᵢ ≈ (aᵢ h I + bᵢ ∇²_GN Ŷ)/cᵢ` (effort exact, miss Gauss–Newton,
//! see [`super::objectives`]).
//!
//! ```text
//!   weighted sum        min_u  w₁s₁ + w₂s₂                                  (w ≥ 0)
//!                       ∇²L = σ (w₁H₁ + w₂H₂)
//!   epsilon-constraint  min_u  s₂   s.t.  s₁(u) ≤ ε
//!                       ∇²L = σ H₂ + λ H₁
//!   NBI (Das–Dennis)    max_{u,t} t s.t.  s(u) − t n = b       (b on the CHIM, n its normal)
//!                       ∇²L = λ₁H₁ + λ₂H₂   (the objective −t is linear)
//! ```
//!
//! The weighted sum reaches only points where the front is locally convex (supported
//! points); on non-convex parts its minimizers jump. The epsilon-constraint and NBI problems
//! reach every Pareto point of their region (NBI may also return weakly or non-Pareto points
//! on folds, which the front driver filters).

use super::refpoint::ReferencePointProblem;
use super::HessianChoice;
use crate::nlp::{EvalResult, Nlp, Pattern};
use crate::objectives::Level;

/// One scalarization, in normalized objective coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Scalarization {
    /// `min w·s`.
    WeightedSum { w: [f64; 2] },
    /// `min s₂ s.t. s₁ ≤ eps`.
    EpsilonConstraint { eps: f64 },
    /// `max t s.t. s(u) = base + t·normal` (variables `(u, t)`, `t` last).
    Nbi { base: [f64; 2], normal: [f64; 2] },
}

/// A [`Scalarization`] as an [`Nlp`]. Evaluations are cached (one pass over the samples
/// computes value, gradient and Gauss–Newton Hessian) through a [`ReferencePointProblem`].
pub(crate) struct ScalarizedProblem<'o> {
    pub eval: ReferencePointProblem<'o>,
    pub kind: Scalarization,
    /// Starting point (controls, then `t` for NBI).
    pub start: Vec<f64>,
}

impl<'o> ScalarizedProblem<'o> {
    /// The scalarization `kind` of the objectives of `eval` (its functions, normalization,
    /// start, bounds and Hessian choice; its target is not used). The start is `eval`'s
    /// controls; for NBI, `t` starts at `(s(u₀) − b)·n/|n|²`.
    pub(crate) fn new(
        mut eval: ReferencePointProblem<'o>,
        kind: Scalarization,
    ) -> EvalResult<Self> {
        let norm = eval.norm;
        let mut start = eval.start.clone();
        if let Scalarization::Nbi { base, normal } = kind {
            let f = eval.values(&start)?;
            let s = norm.apply(f);
            let nn = normal[0] * normal[0] + normal[1] * normal[1];
            start.push(((s[0] - base[0]) * normal[0] + (s[1] - base[1]) * normal[1]) / nn);
        }
        Ok(ScalarizedProblem { eval, kind, start })
    }

    fn nu(&self) -> usize {
        self.eval.start.len()
    }

    /// The scalarization's own constraints (the limit constraint of the reference-point
    /// problem, if any, comes after them).
    fn own_rows(&self) -> usize {
        match self.kind {
            Scalarization::WeightedSum { .. } => 0,
            Scalarization::EpsilonConstraint { .. } => 1,
            Scalarization::Nbi { .. } => 2,
        }
    }

    /// `(s, ∇s₁, ∇s₂)` at `u` (level at least `level`).
    fn s_grad(&mut self, u: &[f64], level: Level) -> EvalResult<([f64; 2], [Vec<f64>; 2])> {
        let fs = self.eval.functions;
        let norm = self.eval.norm;
        let e = self.eval.eval(u, level)?;
        let f = [e.value(&fs[0]), e.value(&fs[1])];
        let g = |i: usize| -> Vec<f64> {
            let o = &fs[i];
            e.grad_effort
                .iter()
                .zip(&e.grad_miss)
                .map(|(ge, gm)| (o.effort * ge + o.miss * gm) / norm.scale[i])
                .collect()
        };
        Ok((norm.apply(f), [g(0), g(1)]))
    }

    /// Add `Σᵢ cᵢ Hᵢ` (lower triangle, dense over the controls) into `values`.
    fn add_hessians(&mut self, u: &[f64], c: [f64; 2], values: &mut [f64]) -> EvalResult {
        let fs = self.eval.functions;
        let norm = self.eval.norm;
        let h = self.eval.objectives.step();
        let nu = self.nu();
        let e = self.eval.eval(u, Level::GaussNewton)?;
        let mut k = 0;
        for r in 0..nu {
            for col in 0..=r {
                let mut v = 0.0;
                for i in 0..2 {
                    let o = &fs[i];
                    let curv =
                        o.effort * if r == col { h } else { 0.0 } + o.miss * e.gn_miss[(r, col)];
                    v += c[i] * curv / norm.scale[i];
                }
                values[k] += v;
                k += 1;
            }
        }
        Ok(())
    }

    /// Normalized objectives at controls `u`.
    pub(crate) fn s(&mut self, u: &[f64]) -> EvalResult<[f64; 2]> {
        let f = self.eval.values(u)?;
        Ok(self.eval.norm.apply(f))
    }
}

impl Nlp for ScalarizedProblem<'_> {
    fn num_variables(&self) -> usize {
        self.start.len()
    }
    fn num_constraints(&self) -> usize {
        self.own_rows() + self.eval.limit_rows()
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(f64::NEG_INFINITY);
        upper.fill(f64::INFINITY);
        let nu = self.nu();
        if let Some((lo, up)) = &self.eval.bounds {
            lower[..nu].copy_from_slice(lo);
            upper[..nu].copy_from_slice(up);
        }
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        let own = self.own_rows();
        self.eval.limit_bounds(&mut lower[own..], &mut upper[own..]);
        let (lower, upper) = (&mut lower[..own], &mut upper[..own]);
        match self.kind {
            Scalarization::WeightedSum { .. } => {}
            Scalarization::EpsilonConstraint { eps } => {
                lower[0] = f64::NEG_INFINITY;
                upper[0] = eps;
            }
            Scalarization::Nbi { base, .. } => {
                lower.copy_from_slice(&base);
                upper.copy_from_slice(&base);
            }
        }
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.start);
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        let nu = self.nu();
        match self.kind {
            Scalarization::WeightedSum { w } => {
                let s = self.s(&x[..nu])?;
                Ok(w[0] * s[0] + w[1] * s[1])
            }
            Scalarization::EpsilonConstraint { .. } => Ok(self.s(&x[..nu])?[1]),
            Scalarization::Nbi { .. } => Ok(-x[nu]),
        }
    }
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]) -> EvalResult {
        let nu = self.nu();
        match self.kind {
            Scalarization::WeightedSum { w } => {
                let (_, g) = self.s_grad(&x[..nu], Level::Gradient)?;
                for j in 0..nu {
                    grad[j] = w[0] * g[0][j] + w[1] * g[1][j];
                }
            }
            Scalarization::EpsilonConstraint { .. } => {
                let (_, g) = self.s_grad(&x[..nu], Level::Gradient)?;
                grad.copy_from_slice(&g[1]);
            }
            Scalarization::Nbi { .. } => {
                grad.fill(0.0);
                grad[nu] = -1.0;
            }
        }
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        let nu = self.nu();
        let own = self.own_rows();
        self.eval.limit_values(&x[..nu], &mut g[own..])?;
        match self.kind {
            Scalarization::WeightedSum { .. } => {}
            Scalarization::EpsilonConstraint { .. } => g[0] = self.s(&x[..nu])?[0],
            Scalarization::Nbi { normal, .. } => {
                let s = self.s(&x[..nu])?;
                for i in 0..2 {
                    g[i] = s[i] - x[nu] * normal[i];
                }
            }
        }
        Ok(())
    }
    fn jacobian_structure(&self) -> Pattern {
        Pattern::dense(self.num_constraints(), self.num_variables())
    }
    fn jacobian_values(&mut self, x: &[f64], values: &mut [f64]) -> EvalResult {
        let nu = self.nu();
        let n = self.num_variables();
        let own = self.own_rows();
        let rows = self.eval.limit_rows();
        if rows > 0 {
            // the limit rows (dense over (u, t); t does not enter them)
            let mut jac = vec![0.0; rows * nu];
            self.eval.limit_jacobian(&x[..nu], &mut jac)?;
            for (dst, src) in values[own * n..].chunks_mut(n).zip(jac.chunks(nu)) {
                dst[..nu].copy_from_slice(src);
                dst[nu..].fill(0.0);
            }
        }
        match self.kind {
            Scalarization::WeightedSum { .. } => {}
            Scalarization::EpsilonConstraint { .. } => {
                let (_, g) = self.s_grad(&x[..nu], Level::Gradient)?;
                values[..nu].copy_from_slice(&g[0]);
            }
            Scalarization::Nbi { normal, .. } => {
                let (_, g) = self.s_grad(&x[..nu], Level::Gradient)?;
                let n = nu + 1;
                for i in 0..2 {
                    values[i * n..i * n + nu].copy_from_slice(&g[i]);
                    values[i * n + nu] = -normal[i];
                }
            }
        }
        Ok(())
    }
    fn hessian_structure(&self) -> Option<Pattern> {
        match self.eval.hessian {
            HessianChoice::GaussNewton => Some(Pattern::dense_lower(self.num_variables())),
            HessianChoice::QuasiNewton => None,
        }
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        sigma: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> EvalResult {
        let nu = self.nu();
        values.fill(0.0);
        let c = match self.kind {
            Scalarization::WeightedSum { w } => [sigma * w[0], sigma * w[1]],
            Scalarization::EpsilonConstraint { .. } => [lambda[0], sigma],
            Scalarization::Nbi { .. } => [lambda[0], lambda[1]],
        };
        // The dense lower triangle of (u, t) starts with that of u (row-major lower order):
        // rows 0..nu come first, the t row (all zero) last.
        self.add_hessians(&x[..nu], c, values)?;
        let own = self.own_rows();
        self.eval
            .add_limit_hessian(&x[..nu], &lambda[own..], values)
    }
}
