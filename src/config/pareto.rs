//! Settings of the Pareto-front computation (the `[pareto]` section of a problem file); the
//! front itself is [`crate::moo`].

use serde::{Deserialize, Serialize};

use super::SettingError;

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

/// How a front treats the state limits over the samples (`[pareto] limits`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LimitMode {
    /// `E[V] ≤ ε` in every front solve, as one constraint per limit row
    /// (`objectives/limits.rs`).
    #[default]
    Expected,
    /// Every sample within every limit at every node and interval: one constraint per
    /// sample, limit and node (`objectives/limits.rs`, the hard rows).
    Worst,
    /// No constraint: every point's violation is only reported.
    Report,
}

impl LimitMode {
    /// Whether the mode adds a constraint to the front's solves.
    pub fn constrains(self) -> bool {
        self != LimitMode::Report
    }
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
    /// Iteration cap of every inner solve of every front method (reference points, anchors,
    /// scalarizations; Ipopt's and the SQP's `max_iter`, whichever is lower). Default 3000
    /// (Ipopt's own): most solves need 5–150 iterations, but the cart-pole's first
    /// reference points need up to about 1500; on the paper's 1156 samples the wall-time cap
    /// binds first.
    pub max_iter: usize,
    /// Wall-time cap of every inner solve, seconds (Ipopt's `max_cpu_time` — which counts the
    /// CPU time of all threads, so it is set to this times the number of threads — the SQP's
    /// `max_time_s`, and a wall-clock check once per iteration). Default 120 s: on the paper's
    /// 1156 samples one iteration takes about 0.05 s on 2 cores.
    pub max_time_s: f64,
    /// How the position and velocity limits of the OCP (`[ocp] limits`, `q_lower`, `q_upper`,
    /// `qdot_max`) hold for every sample's motion (`objectives/limits.rs`): `expected`
    /// (default), `worst` or `report`.
    pub limits: LimitMode,
    /// `ε` of the limit constraint `E[V] ≤ ε`, `V` in squared scaled units
    /// (a violation of `10⁻⁴` of a limit's range gives `V = 10⁻⁸`). Default `1e-8`.
    pub limit_tolerance: f64,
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
            max_iter: 3000,
            max_time_s: 120.0,
            limits: LimitMode::Expected,
            limit_tolerance: 1e-8,
        }
    }
}

impl ParetoSettings {
    /// Check every setting; the error names the key (as in the `[pareto]` section).
    pub fn validate(&self) -> Result<(), SettingError> {
        let bad = |name: &str, reason: String| SettingError::new(format!("pareto.{name}"), reason);
        if self.points < 1 {
            return Err(bad("points", "at least 1 point is needed (got 0)".into()));
        }
        for (name, v) in [
            ("step_along", self.step_along),
            ("step_away", self.step_away),
            ("reachable_tol", self.reachable_tol),
            ("tol", self.tol),
            ("max_time_s", self.max_time_s),
            ("limit_tolerance", self.limit_tolerance),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(bad(
                    name,
                    format!("must be a positive finite number (got {v})"),
                ));
            }
        }
        if self.max_iter < 1 {
            return Err(bad("max_iter", "must be at least 1 (got 0)".into()));
        }
        self.measure
            .validate()
            .map_err(|e| bad("measure", e.reason))?;
        Ok(())
    }
}
