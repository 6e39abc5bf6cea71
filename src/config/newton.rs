//! Newton settings of one variational-integrator step (the `[ocp.newton]` table); the
//! iteration itself is [`crate::vi::integrator`].

use serde::{Deserialize, Serialize};

/// Newton settings of one integrator step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NewtonSettings {
    /// Stop when `‖p_k + D₁L_d(q_k, q_{k+1}) + f_k⁻‖∞ ≤ tol · max(1, ‖p_k‖∞)`
    /// (momentum units), or at the rounding floor (see the module docs). Default 1e-12.
    pub tol: f64,
    /// Maximum Newton iterations per step. Default 25.
    pub max_iter: usize,
    /// Largest accepted contraction factor `|δ_{j+1}|/|δ_j|` of an undamped Newton step
    /// (the branch test, see the module docs); a damped step `λ` must reach
    /// `1 − (1 − max_contraction) λ`. Default 0.75 (Deuflhard's `1 − λ/4`).
    pub max_contraction: f64,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        NewtonSettings {
            tol: 1e-12,
            max_iter: 25,
            max_contraction: 0.75,
        }
    }
}

impl NewtonSettings {
    /// Check the values (a message naming the field).
    pub fn validate(&self) -> Result<(), super::SettingError> {
        let bad = |key: &str, reason: String| Err(super::SettingError::new(key, reason));
        if !(self.tol > 0.0 && self.tol < 1.0) {
            return bad("newton.tol", format!("{} must be in (0, 1)", self.tol));
        }
        if self.max_iter == 0 || self.max_iter > 10_000 {
            return bad(
                "newton.max_iter",
                format!("{} must be in 1..=10000", self.max_iter),
            );
        }
        if !(self.max_contraction > 0.0 && self.max_contraction < 1.0) {
            return bad(
                "newton.max_contraction",
                format!("{} must be in (0, 1)", self.max_contraction),
            );
        }
        Ok(())
    }
}
