//! Performance measures of the terminal miss `Yⱼ = |r(ξⱼ)|²` over the samples (weights `wⱼ`).
//!
//! Every measure is a function `M(Y₁, …, Y_n)` of the per-sample misses, so its gradient
//! with respect to the controls is `∇M = Σⱼ (∂M/∂Yⱼ) ∇Yⱼ` with `∇Yⱼ` from one exact adjoint
//! sweep per sample (seeded with `2 J_rᵀ r`). [`Measure::evaluate`] returns `M` and the
//! coefficients `cⱼ = ∂M/∂Yⱼ`:
//!
//! - **Mean** (the paper's `Ĵ₂`): `M = Σ wⱼYⱼ`, `cⱼ = wⱼ`.
//! - **Variance**: `M = Σ wⱼYⱼ² − (Σ wⱼYⱼ)²`, `cⱼ = 2wⱼ (Yⱼ − E[Y])`.
//! - **CVaR at level β** (Rockafellar–Uryasev, smoothed): with the softplus
//!   `s_ε(z) = ε ln(1 + e^{z/ε})` in place of `max(z, 0)`,
//!
//!   ```text
//!     M = min_t  t + 1/(1−β) Σⱼ wⱼ s_ε(Yⱼ − t)
//!   ```
//!
//!   The inner problem is strictly convex in `t` (for `wⱼ ≥ 0`); its minimizer `t*` solves
//!   `Σⱼ wⱼ S((Yⱼ − t*)/ε) = 1 − β` (`S` the logistic function, `S = s_ε'`), found by
//!   safeguarded Newton to rounding. By the envelope theorem `cⱼ = wⱼ S((Yⱼ − t*)/ε)/(1−β)`
//!   (`Σ cⱼ = 1`); `t*` is the smoothed value-at-risk. As `ε → 0` `M` tends to the CVaR of
//!   the discrete distribution; `ε` is in the units of `Y` (m², m²/s²).
//! - **Smoothed probability of failure** `P(|r| > τ)`: the indicator of
//!   `Yⱼ > τ²` replaced by a logistic step of width `ε` in `|r|` units at the threshold
//!   (`√Y − τ ≈ (Y − τ²)/(2τ)`):
//!
//!   ```text
//!     M = Σⱼ wⱼ S(zⱼ),  zⱼ = (Yⱼ − τ²)/(2τε),   cⱼ = wⱼ S(zⱼ)(1 − S(zⱼ))/(2τε)
//!   ```
//!
//!   (smooth in `Y` everywhere, unlike a step in `√Y`).
//!
//! Second-order information: only the mean is a weighted sum of squares of the residuals, so
//! only it has the exact Gauss–Newton Hessian `2 Σ wⱼ Rⱼᵀ Rⱼ`. For a measure nondecreasing in
//! every miss (CVaR, the failure probability: `cⱼ = ∂M/∂Yⱼ ≥ 0`) the Gauss–Newton-like
//! `2 Σⱼ cⱼ RⱼᵀRⱼ` (positive semidefinite) drops the curvature of `M` in the `Yⱼ` and is used
//! ([`Measure::has_gauss_newton`], the weighted pass of `super::cache::EvalCache`); the
//! variance is indefinite in the `Yⱼ` (`cⱼ` of both signs), so with it the reference-point
//! problem uses the solver's quasi-Newton Hessian (`moo/refpoint.rs`).
//!
//! With negative weights (Smolyak rules) the variance can come out negative and the CVaR
//! inner problem may lose convexity; use nonnegative rules (grid, Gauss, QMC, MC) with them.

pub use crate::config::Measure;

fn logistic(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

/// `ln(1 + eᶻ)` without overflow.
fn softplus(z: f64) -> f64 {
    z.max(0.0) + (-z.abs()).exp().ln_1p()
}

impl Measure {
    /// `M(Y)` for misses `y` with weights `w`; with `coef`, also `cⱼ = ∂M/∂Yⱼ`.
    pub fn evaluate(&self, y: &[f64], w: &[f64], coef: Option<&mut [f64]>) -> f64 {
        assert_eq!(y.len(), w.len());
        match *self {
            Measure::Mean => {
                if let Some(c) = coef {
                    c.copy_from_slice(w);
                }
                y.iter().zip(w).map(|(y, w)| y * w).sum()
            }
            Measure::Variance => {
                let mean: f64 = y.iter().zip(w).map(|(y, w)| y * w).sum();
                // centred form (less cancellation than E[Y²] − E[Y]²; equal when Σw = 1)
                let var = y
                    .iter()
                    .zip(w)
                    .map(|(y, w)| w * (y - mean) * (y - mean))
                    .sum();
                if let Some(c) = coef {
                    for ((c, y), w) in c.iter_mut().zip(y).zip(w) {
                        *c = 2.0 * w * (y - mean);
                    }
                }
                var
            }
            Measure::Cvar {
                beta,
                smoothing: eps,
            } => {
                let t = cvar_threshold(y, w, beta, eps);
                let k = 1.0 / (1.0 - beta);
                let value = t + k * y
                    .iter()
                    .zip(w)
                    .map(|(y, w)| w * eps * softplus((y - t) / eps))
                    .sum::<f64>();
                if let Some(c) = coef {
                    for ((c, y), w) in c.iter_mut().zip(y).zip(w) {
                        *c = k * w * logistic((y - t) / eps);
                    }
                }
                value
            }
            Measure::FailureProbability { tolerance, width } => {
                let scale = 2.0 * tolerance * width;
                let t2 = tolerance * tolerance;
                if let Some(c) = coef {
                    for ((c, y), w) in c.iter_mut().zip(y).zip(w) {
                        let s = logistic((y - t2) / scale);
                        *c = w * s * (1.0 - s) / scale;
                    }
                }
                y.iter()
                    .zip(w)
                    .map(|(y, w)| w * logistic((y - t2) / scale))
                    .sum()
            }
        }
    }
}

/// Minimizer `t*` of the smoothed Rockafellar–Uryasev function: the root of
/// `φ(t) = Σ wⱼ S((Yⱼ − t)/ε) − (1 − β)`, decreasing in `t` (safeguarded Newton).
fn cvar_threshold(y: &[f64], w: &[f64], beta: f64, eps: f64) -> f64 {
    let phi = |t: f64| -> (f64, f64) {
        let mut f = -(1.0 - beta);
        let mut df = 0.0;
        for (y, w) in y.iter().zip(w) {
            let s = logistic((y - t) / eps);
            f += w * s;
            df -= w * s * (1.0 - s) / eps;
        }
        (f, df)
    };
    let ymin = y.iter().copied().fold(f64::INFINITY, f64::min);
    let ymax = y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // φ(a) ≈ β > 0, φ(b) ≈ −(1 − β) < 0
    let (mut a, mut b) = (ymin - 60.0 * eps, ymax + 60.0 * eps);
    let mut t = 0.5 * (a + b);
    for _ in 0..200 {
        let (f, df) = phi(t);
        if f > 0.0 {
            a = t;
        } else {
            b = t;
        }
        let mut next = if df < 0.0 { t - f / df } else { f64::NAN };
        if !(next > a && next < b) {
            next = 0.5 * (a + b);
        }
        if (next - t).abs() <= 2.0 * f64::EPSILON * t.abs().max(eps)
            || b - a <= f64::EPSILON * t.abs()
        {
            return next;
        }
        t = next;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data() -> (Vec<f64>, Vec<f64>) {
        let y: Vec<f64> = (0..40)
            .map(|j| 1e-4 * (1.0 + ((j * 7) % 13) as f64 + 0.1 * j as f64))
            .collect();
        let mut w: Vec<f64> = (0..40).map(|j| 1.0 + (j % 5) as f64).collect();
        let s: f64 = w.iter().sum();
        w.iter_mut().for_each(|v| *v /= s);
        (y, w)
    }

    fn measures() -> Vec<Measure> {
        vec![
            Measure::Mean,
            Measure::Variance,
            Measure::Cvar {
                beta: 0.8,
                smoothing: 5e-5,
            },
            Measure::FailureProbability {
                tolerance: 0.03,
                width: 3e-3,
            },
        ]
    }

    #[test]
    fn coefficients_match_central_differences_in_y() {
        let (y, w) = data();
        for m in measures() {
            let mut c = vec![0.0; y.len()];
            let v = m.evaluate(&y, &w, Some(&mut c));
            assert!(v.is_finite());
            for j in 0..y.len() {
                let h = 1e-7 * y[j];
                let mut yp = y.clone();
                yp[j] += h;
                let mut ym = y.clone();
                ym[j] -= h;
                let fd = (m.evaluate(&yp, &w, None) - m.evaluate(&ym, &w, None)) / (2.0 * h);
                let scale = c.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                assert!(
                    (fd - c[j]).abs() <= 1e-6 * scale,
                    "{m:?} sample {j}: {fd} vs {}",
                    c[j]
                );
            }
        }
    }

    #[test]
    fn cvar_tends_to_the_tail_mean_and_variance_is_the_centred_moment() {
        // equal weights, 10 values 1..10: CVaR_0.8 is the mean of the top two, 9.5
        let y: Vec<f64> = (1..=10).map(|v| v as f64).collect();
        let w = vec![0.1; 10];
        let m = Measure::Cvar {
            beta: 0.8,
            smoothing: 1e-4,
        };
        assert!((m.evaluate(&y, &w, None) - 9.5).abs() < 1e-3);
        assert!((Measure::Variance.evaluate(&y, &w, None) - 8.25).abs() < 1e-12);
        let p = Measure::FailureProbability {
            tolerance: 7.5f64.sqrt(),
            width: 1e-4,
        };
        // Y > 7.5 for 8, 9, 10
        assert!((p.evaluate(&y, &w, None) - 0.3).abs() < 1e-9);
    }
}
