//! The density of one uncertain component on its bounds: a normal density truncated to them,
//! or a uniform one.

use serde::{Deserialize, Serialize};

/// Density of one uncertain component on its bounds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "distribution", rename_all = "snake_case")]
pub enum Distribution {
    /// `N(mean, sigma²)` cut to `[lower, upper]`.
    TruncatedNormal {
        /// The mean of the untruncated normal (the parameter's unit; may lie outside the
        /// bounds, but within 37 `sigma` of them).
        mean: f64,
        /// The standard deviation of the untruncated normal (> 0, the parameter's unit).
        sigma: f64,
        /// The lower bound (finite, < `upper`).
        lower: f64,
        /// The upper bound (finite).
        upper: f64,
    },
    /// Uniform on `[lower, upper]`.
    Uniform {
        /// The lower bound (finite, < `upper`).
        lower: f64,
        /// The upper bound (finite).
        upper: f64,
    },
}

impl Distribution {
    /// The bounds `(lower, upper)` of the support.
    pub fn bounds(&self) -> (f64, f64) {
        match *self {
            Distribution::TruncatedNormal { lower, upper, .. } => (lower, upper),
            Distribution::Uniform { lower, upper } => (lower, upper),
        }
    }

    /// Unnormalized density at `x` (zero outside the bounds).
    pub fn density(&self, x: f64) -> f64 {
        let (lo, up) = self.bounds();
        if x < lo || x > up {
            return 0.0;
        }
        match *self {
            Distribution::TruncatedNormal { mean, sigma, .. } => {
                let z = (x - mean) / sigma;
                (-0.5 * z * z).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt())
            }
            Distribution::Uniform { lower, upper } => 1.0 / (upper - lower),
        }
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        let (lo, up) = self.bounds();
        if !(lo < up) || !lo.is_finite() || !up.is_finite() {
            return Err(format!(
                "bounds [{lo}, {up}] must be finite with lower < upper"
            ));
        }
        if let Distribution::TruncatedNormal { sigma, mean, .. } = *self {
            if !(sigma > 0.0 && sigma.is_finite() && mean.is_finite()) {
                return Err(format!(
                    "sigma = {sigma} must be positive and finite and the mean = {mean} finite"
                ));
            }
            // the density must not vanish on the whole box (weights 0/0)
            let z = |x: f64| ((x - mean) / sigma).abs();
            let nearest = if (lo..=up).contains(&mean) {
                0.0
            } else {
                z(lo).min(z(up))
            };
            if nearest > 37.0 {
                return Err(format!(
                    "the density vanishes on the bounds [{lo}, {up}]: they lie more than 37 sigma (sigma = {sigma}) from the mean {mean}"
                ));
            }
        }
        Ok(())
    }
}
