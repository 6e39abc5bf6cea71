//! Uncertain parameters: distributions on bounded boxes and sample rules that turn them into
//! `(nodes, weights)` for the expectation `E[Y] ≈ Σⱼ wⱼ Y(ξⱼ)`.
//!
//! The paper's rule ([`SampleRule::Grid`], its equations 8–10): each component `ξᵢ` gets an
//! equidistant grid of `Mᵢ + 1` nodes `ξᵢₖ = ξᵢˡ + k Δξᵢ` on its bounds `[ξᵢˡ, ξᵢᵘ]`; the samples are
//! the tensor grid, and the weight of a node is the density there, normalized to sum one:
//!
//! ```text
//!   P_{k₁…k_s} = ρ(ξ_{1k₁}, …, ξ_{sk_s}) / Σ_{l₁…l_s} ρ(ξ_{1l₁}, …, ξ_{sl_s}),   ρ = Πᵢ ρᵢ
//! ```
//!
//! Components are independent; each is a normal density truncated to its bounds or a uniform
//! density on them. (The truncation constant cancels in the normalization.)

use serde::{Deserialize, Serialize};

/// Density of one uncertain component on its bounds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "distribution", rename_all = "snake_case")]
pub enum Distribution {
    /// `N(mean, sigma²)` cut to `[lower, upper]`.
    TruncatedNormal {
        mean: f64,
        sigma: f64,
        lower: f64,
        upper: f64,
    },
    /// Uniform on `[lower, upper]`.
    Uniform { lower: f64, upper: f64 },
}

impl Distribution {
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

    fn validate(&self) -> Result<(), String> {
        let (lo, up) = self.bounds();
        if !(lo < up) || !lo.is_finite() || !up.is_finite() {
            return Err(format!(
                "bounds [{lo}, {up}] must be finite with lower < upper"
            ));
        }
        if let Distribution::TruncatedNormal { sigma, mean, .. } = *self {
            if !(sigma > 0.0) || !mean.is_finite() {
                return Err("sigma must be positive and the mean finite".into());
            }
        }
        Ok(())
    }
}

/// One uncertain parameter of the system. (Its table is flattened with the distribution's
/// fields, which serde cannot combine with rejecting unknown keys.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UncertainParameter {
    /// Name of the system parameter (e.g. `L1`).
    pub name: String,
    #[serde(flatten)]
    pub distribution: Distribution,
    /// Number of grid nodes `Mᵢ + 1` for the grid rule.
    pub nodes: usize,
}

/// How the expectation is discretized.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SampleRule {
    /// The paper's equidistant tensor grid with density weights.
    #[default]
    Grid,
}

/// The `[uncertainty]` section of a problem file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UncertaintySpec {
    #[serde(default)]
    pub rule: SampleRule,
    pub parameters: Vec<UncertainParameter>,
}

impl UncertaintySpec {
    /// Check names against the system's parameter names and the settings for consistency.
    pub fn validate(&self, param_names: &[&str]) -> Result<(), String> {
        if self.parameters.is_empty() {
            return Err("uncertainty.parameters is empty".into());
        }
        for p in &self.parameters {
            if !param_names.contains(&p.name.as_str()) {
                return Err(format!(
                    "uncertain parameter `{}` is not a system parameter (known: {param_names:?})",
                    p.name
                ));
            }
            p.distribution
                .validate()
                .map_err(|e| format!("uncertain parameter `{}`: {e}", p.name))?;
            if p.nodes < 1 || p.nodes > 10_000 {
                return Err(format!(
                    "uncertain parameter `{}`: nodes must be 1..=10000",
                    p.name
                ));
            }
        }
        let total: f64 = self.parameters.iter().map(|p| p.nodes as f64).product();
        if total > 1e7 {
            return Err(format!("{total} samples is too many"));
        }
        Ok(())
    }

    /// The samples: full parameter vectors (nominal values for the certain parameters) and
    /// their weights.
    pub fn samples(&self, param_names: &[&str], nominal: &[f64]) -> Samples {
        let index: Vec<usize> = self
            .parameters
            .iter()
            .map(|p| {
                param_names
                    .iter()
                    .position(|n| *n == p.name)
                    .expect("validated")
            })
            .collect();
        let (coords, weights) = match self.rule {
            SampleRule::Grid => grid_rule(&self.parameters),
        };
        let params = coords
            .iter()
            .map(|c| {
                let mut v = nominal.to_vec();
                for (k, &i) in index.iter().enumerate() {
                    v[i] = c[k];
                }
                v
            })
            .collect();
        Samples {
            names: self.parameters.iter().map(|p| p.name.clone()).collect(),
            coords,
            params,
            weights,
        }
    }
}

/// A discretized distribution: nodes with weights summing to one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Samples {
    /// Names of the uncertain components.
    pub names: Vec<String>,
    /// Values of the uncertain components at each node.
    pub coords: Vec<Vec<f64>>,
    /// Full parameter vectors at each node.
    pub params: Vec<Vec<f64>>,
    /// Weights (sum 1).
    pub weights: Vec<f64>,
}

impl Samples {
    pub fn len(&self) -> usize {
        self.weights.len()
    }
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
    }
    /// A single sample at the nominal parameters (the deterministic case).
    pub fn nominal(nominal: &[f64]) -> Samples {
        Samples {
            names: Vec::new(),
            coords: vec![Vec::new()],
            params: vec![nominal.to_vec()],
            weights: vec![1.0],
        }
    }
}

/// Equidistant nodes of one component (a single node sits at the midpoint).
pub fn equidistant(lo: f64, up: f64, nodes: usize) -> Vec<f64> {
    if nodes == 1 {
        return vec![0.5 * (lo + up)];
    }
    let d = (up - lo) / (nodes - 1) as f64;
    (0..nodes).map(|k| lo + d * k as f64).collect()
}

/// The paper's tensor grid with weights `ρ(ξ) / Σρ` (equations 8–10).
fn grid_rule(params: &[UncertainParameter]) -> (Vec<Vec<f64>>, Vec<f64>) {
    let axes: Vec<Vec<f64>> = params
        .iter()
        .map(|p| {
            let (lo, up) = p.distribution.bounds();
            equidistant(lo, up, p.nodes)
        })
        .collect();
    let mut coords = Vec::new();
    let mut weights = Vec::new();
    let total: usize = axes.iter().map(Vec::len).product();
    for flat in 0..total {
        let mut rest = flat;
        let mut c = vec![0.0; axes.len()];
        let mut w = 1.0;
        // last component varies fastest
        for i in (0..axes.len()).rev() {
            let k = rest % axes[i].len();
            rest /= axes[i].len();
            c[i] = axes[i][k];
            w *= params[i].distribution.density(c[i]);
        }
        coords.push(c);
        weights.push(w);
    }
    let s: f64 = weights.iter().sum();
    for w in &mut weights {
        *w /= s;
    }
    (coords, weights)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> UncertaintySpec {
        let d = Distribution::TruncatedNormal {
            mean: 1.0,
            sigma: 0.001,
            lower: 0.995,
            upper: 1.005,
        };
        UncertaintySpec {
            rule: SampleRule::Grid,
            parameters: vec![
                UncertainParameter {
                    name: "L1".into(),
                    distribution: d,
                    nodes: 34,
                },
                UncertainParameter {
                    name: "L2".into(),
                    distribution: d,
                    nodes: 34,
                },
            ],
        }
    }

    #[test]
    fn paper_grid_has_1156_normalized_symmetric_samples() {
        let s = paper().samples(&["L1", "L2", "m1", "m2"], &[1.0, 1.0, 1.0, 1.0]);
        assert_eq!(s.len(), 1156);
        assert!((s.weights.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        // the grid spans the bounds
        assert_eq!(s.coords[0], vec![0.995, 0.995]);
        assert!((s.coords[1155][0] - 1.005).abs() < 1e-15);
        // mean is the centre by symmetry, masses stay nominal
        let mean: f64 = s.coords.iter().zip(&s.weights).map(|(c, w)| c[0] * w).sum();
        assert!((mean - 1.0).abs() < 1e-12);
        assert!(s.params.iter().all(|p| p[2] == 1.0 && p[3] == 1.0));
        // variance close to sigma² (the cut at ±5σ loses almost nothing)
        let var: f64 = s
            .coords
            .iter()
            .zip(&s.weights)
            .map(|(c, w)| (c[0] - 1.0).powi(2) * w)
            .sum();
        assert!((var / 1e-6 - 1.0).abs() < 0.02, "variance {var}");
    }

    #[test]
    fn unknown_parameter_is_refused() {
        let mut u = paper();
        u.parameters[0].name = "L3".into();
        assert!(u.validate(&["L1", "L2"]).unwrap_err().contains("L3"));
    }
}
