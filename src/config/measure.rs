//! The second objective's measure of the miss `Y = |r|²` as data (the `measure` key of
//! `[pareto]`); the formulas and their gradients are [`crate::objectives::measures`].

use serde::{Deserialize, Serialize};

/// The second objective's measure of the miss `Y = |r|²`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Measure {
    /// `E[Y]` (the paper's `Ĵ₂`).
    #[default]
    Mean,
    /// `Var[Y] = E[Y²] − E[Y]²`.
    Variance,
    /// Smoothed CVaR at level `beta` (`0 < beta < 1`) with softplus width `smoothing` (units of `Y`).
    Cvar {
        /// The level `β`: the mean of the worst `1 − β` fraction of the misses.
        beta: f64,
        /// Width `ε` of the softplus `s_ε` replacing `max(Y − t, 0)` (units of `Y`: m², m²/s²).
        smoothing: f64,
    },
    /// Smoothed `P(|r| > tolerance)` with a logistic step of `width` (units of `|r|`).
    FailureProbability {
        /// The threshold `τ`: a sample fails when `|r| > τ` (units of `|r|`).
        tolerance: f64,
        /// Width `ε` of the logistic step at `|r| = τ` (units of `|r|`).
        width: f64,
    },
}

impl Measure {
    /// Check the measure's parameters (the error's key is `measure`).
    pub fn validate(&self) -> Result<(), super::SettingError> {
        let bad = |reason: &str| Err(super::SettingError::new("measure", reason));
        match *self {
            Measure::Mean | Measure::Variance => Ok(()),
            Measure::Cvar { beta, smoothing } => {
                if !(beta > 0.0 && beta < 1.0 && smoothing > 0.0 && smoothing.is_finite()) {
                    bad("cvar needs 0 < beta < 1 and smoothing > 0")
                } else {
                    Ok(())
                }
            }
            Measure::FailureProbability { tolerance, width } => {
                if !(tolerance > 0.0 && tolerance.is_finite() && width > 0.0 && width.is_finite()) {
                    bad("failure_probability needs tolerance > 0 and width > 0")
                } else {
                    Ok(())
                }
            }
        }
    }

    /// Whether a Gauss–Newton Hessian applies: the mean's, or the Gauss–Newton-like
    /// `2 Σ cⱼ RⱼᵀRⱼ` (`cⱼ = ∂M/∂Yⱼ ≥ 0`) of a measure nondecreasing in every miss (CVaR, the
    /// failure probability); not the variance, whose `cⱼ` take both signs.
    pub fn has_gauss_newton(&self) -> bool {
        !matches!(self, Measure::Variance)
    }

    /// Short name for tables.
    pub fn label(&self) -> String {
        match *self {
            Measure::Mean => "E[Y]".into(),
            Measure::Variance => "Var[Y]".into(),
            Measure::Cvar { beta, .. } => format!("CVaR_{beta}[Y]"),
            Measure::FailureProbability { tolerance, .. } => format!("P(|r|>{tolerance})"),
        }
    }
}
