//! Settings of the Pareto-front computation (the `[pareto]` section of a problem file).

use serde::{Deserialize, Serialize};

/// Second-order information given to the solver of each reference-point problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum HessianChoice {
    /// `2 Σᵢ (∇sᵢ∇sᵢᵀ + (sᵢ − Tᵢ)∇²sᵢ)` with `∇²Ĵ₁` exact (`h I`) and `∇²Ĵ₂` by Gauss–Newton
    /// `2 Σⱼ wⱼ J_rⱼᵀ J_rⱼ` (one adjoint sweep per residual component and sample).
    #[default]
    GaussNewton,
    /// No Hessian: the solver's quasi-Newton approximation (Ipopt's L-BFGS, SQP's BFGS).
    QuasiNewton,
}

/// How the front is computed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ParetoSettings {
    /// Number of Pareto points requested (the first one included).
    pub points: usize,
    /// Step along the front between consecutive targets, in normalized objective units
    /// (`h₁` of the target rule).
    pub step_along: f64,
    /// Distance of each target from the front, normalized units (`h₂`).
    pub step_away: f64,
    /// A solution with `|s(F) − T|` below this (normalized) means the target was reachable.
    pub reachable_tol: f64,
    /// Hessian of the reference-point problems.
    pub hessian: HessianChoice,
    /// Convergence tolerance of each reference-point solve (Ipopt's `tol`). The objectives
    /// carry the integrator's Newton tolerance as noise (about 1e-12 relative), which puts the
    /// attainable gradient accuracy near 1e-8; 1e-7 stays clear of that floor.
    pub tol: f64,
    /// Measure of the miss used as the second objective (default: the mean, the paper's
    /// `Ĵ₂`). Measures other than the mean have no Gauss–Newton Hessian: the solver then uses
    /// quasi-Newton whatever `hessian` says.
    pub measure: super::Measure,
}

impl Default for ParetoSettings {
    fn default() -> Self {
        ParetoSettings {
            points: 36,
            step_along: 0.05,
            step_away: 0.1,
            reachable_tol: 1e-4,
            hessian: HessianChoice::GaussNewton,
            tol: 1e-7,
            measure: super::Measure::Mean,
        }
    }
}

impl ParetoSettings {
    /// Check the values (a message naming the field).
    pub fn validate(&self) -> Result<(), String> {
        if self.points == 0 || self.points > 100_000 {
            return Err(format!("points = {} must be in 1..=100000", self.points));
        }
        for (key, v) in [
            ("step_along", self.step_along),
            ("step_away", self.step_away),
            ("reachable_tol", self.reachable_tol),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("{key} = {v} must be a positive finite number"));
            }
        }
        if !(self.tol > 0.0 && self.tol < 1.0) {
            return Err(format!("tol = {} must be in (0, 1)", self.tol));
        }
        self.measure.validate()
    }
}
