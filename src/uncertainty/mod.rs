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
//!
//! Other rules (`rule = …` in the `[uncertainty]` section), all giving `(nodes, weights)` with
//! weights summing to one to the same evaluation code:
//!
//! | rule            | nodes                                                  | exact for            |
//! |-----------------|--------------------------------------------------------|----------------------|
//! | `grid`          | the paper's equidistant tensor grid, `nodes` per axis  | (first order)        |
//! | `gauss`         | tensor product of each component's own Gauss rule, `nodes` points per axis (`quadrature.rs`) | degree `2nᵢ−1` in each `ξᵢ` |
//! | `smolyak`       | Smolyak combination of those Gauss rules, `level` ℓ (`sparse.rs`) | total degree `2ℓ+1` |
//! | `halton`/`sobol`| `count` quasi-random points mapped by each component's quantile `Fᵢ⁻¹`, weights `1/count` (`sequences.rs`) | error `O(N⁻¹ logᵈN)` |
//! | `monte_carlo`   | `count` pseudo-random points (xoshiro256**, `seed`), same mapping | error `O(N^{−1/2})` |
//!
//! Smolyak weights can be negative (the expectation is still exact on its polynomial space,
//! but measures that assume nonnegative weights, like CVaR, lose their convexity there).

mod distribution;
pub(crate) mod quadrature;
pub(crate) mod sequences;
pub(crate) mod sparse;

pub use distribution::Distribution;

/// What is wrong with an `[uncertainty]` specification.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UncertaintyError {
    /// No uncertain parameter is given.
    #[error("uncertainty.parameters is empty")]
    Empty,
    /// A parameter is listed more than once.
    #[error("uncertain parameter `{0}` is listed twice in uncertainty.parameters")]
    Duplicate(String),
    /// A parameter is not one of the system's.
    #[error("uncertain parameter `{name}` is not a system parameter (known: {known:?})")]
    Unknown {
        /// The name given.
        name: String,
        /// The system's parameters.
        known: Vec<String>,
    },
    /// A parameter's distribution or node count is invalid.
    #[error("uncertain parameter `{name}`: {reason}")]
    Parameter {
        /// The parameter.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// The sample rule's settings are invalid, or its weights are not finite.
    #[error("{0}")]
    Rule(String),
}

use serde::{Deserialize, Serialize};

/// One uncertain parameter of the system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawParameter")]
pub struct UncertainParameter {
    /// Name of the system parameter (e.g. `L1`).
    pub name: String,
    /// Its density on its bounds (truncated normal or uniform; the file's `distribution` key).
    #[serde(flatten)]
    pub distribution: Distribution,
    /// Number of nodes of this component: `Mᵢ + 1` for the grid rule, the number of Gauss
    /// points for the Gauss rule (unused by the other rules).
    #[serde(default)]
    pub nodes: usize,
}

impl UncertainParameter {
    /// `name ~ N(mean, sigma²)` cut to `[lower, upper]`, with `nodes` nodes (grid, Gauss).
    pub fn normal(
        name: &str,
        mean: f64,
        sigma: f64,
        (lower, upper): (f64, f64),
        nodes: usize,
    ) -> Self {
        UncertainParameter {
            name: name.to_string(),
            distribution: Distribution::TruncatedNormal {
                mean,
                sigma,
                lower,
                upper,
            },
            nodes,
        }
    }

    /// `name` uniform on `[lower, upper]`, with `nodes` nodes (grid, Gauss).
    pub fn uniform(name: &str, (lower, upper): (f64, f64), nodes: usize) -> Self {
        UncertainParameter {
            name: name.to_string(),
            distribution: Distribution::Uniform { lower, upper },
            nodes,
        }
    }
}

/// The `[[uncertainty.parameters]]` table as written: every key known, unknown keys
/// rejected (serde cannot reject unknown keys of a flattened enum, so the distribution is
/// assembled here).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParameter {
    name: String,
    distribution: String,
    #[serde(default)]
    mean: Option<f64>,
    #[serde(default)]
    sigma: Option<f64>,
    lower: f64,
    upper: f64,
    #[serde(default)]
    nodes: usize,
}

impl TryFrom<RawParameter> for UncertainParameter {
    type Error = UncertaintyError;
    fn try_from(r: RawParameter) -> Result<Self, UncertaintyError> {
        let bad = |reason: &str| {
            Err(UncertaintyError::Parameter {
                name: r.name.clone(),
                reason: reason.to_string(),
            })
        };
        let distribution = match r.distribution.as_str() {
            "truncated_normal" => {
                let (Some(mean), Some(sigma)) = (r.mean, r.sigma) else {
                    return bad("truncated_normal needs mean and sigma");
                };
                Distribution::TruncatedNormal {
                    mean,
                    sigma,
                    lower: r.lower,
                    upper: r.upper,
                }
            }
            "uniform" => {
                if r.mean.is_some() || r.sigma.is_some() {
                    return bad("a uniform distribution has no mean or sigma");
                }
                Distribution::Uniform {
                    lower: r.lower,
                    upper: r.upper,
                }
            }
            other => {
                return bad(&format!(
                    "unknown distribution `{other}` (known: truncated_normal, uniform)"
                ))
            }
        };
        Ok(UncertainParameter {
            name: r.name,
            distribution,
            nodes: r.nodes,
        })
    }
}

/// How the expectation is discretized.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SampleRule {
    /// The paper's equidistant tensor grid with density weights.
    #[default]
    Grid,
    /// Tensor product of each component's Gauss rule (`nodes` points per component).
    Gauss,
    /// Smolyak sparse grid of the components' Gauss rules (`level`).
    Smolyak,
    /// Halton points (`count`) mapped through the quantile functions.
    Halton,
    /// Sobol points (`count`) mapped through the quantile functions.
    Sobol,
    /// Pseudo-random points (`count`, `seed`) mapped through the quantile functions.
    MonteCarlo,
}

/// The `[uncertainty]` section of a problem file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UncertaintySpec {
    /// How the density is discretized into samples (the file's `rule`; default the paper's grid).
    #[serde(default)]
    pub rule: SampleRule,
    /// Level of the Smolyak rule (exact for total degree `2 level + 1`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<usize>,
    /// Number of points of the Halton, Sobol and Monte Carlo rules.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub count: Option<usize>,
    /// Seed of the Monte Carlo rule (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// The uncertain parameters, each a component of the sample space (at least one).
    pub parameters: Vec<UncertainParameter>,
}

impl UncertaintySpec {
    /// The rule `rule` over `parameters` with the rule's default level, count and seed.
    pub fn new(rule: SampleRule, parameters: Vec<UncertainParameter>) -> Self {
        UncertaintySpec {
            rule,
            level: None,
            count: None,
            seed: None,
            parameters,
        }
    }

    /// Check names against the system's parameter names and the settings for consistency.
    pub fn validate(&self, param_names: &[&str]) -> Result<(), UncertaintyError> {
        let rule = |m: String| Err(UncertaintyError::Rule(m));
        if self.parameters.is_empty() {
            return Err(UncertaintyError::Empty);
        }
        for (i, p) in self.parameters.iter().enumerate() {
            if self.parameters[..i].iter().any(|q| q.name == p.name) {
                return Err(UncertaintyError::Duplicate(p.name.clone()));
            }
            if !param_names.contains(&p.name.as_str()) {
                return Err(UncertaintyError::Unknown {
                    name: p.name.clone(),
                    known: param_names.iter().map(|n| n.to_string()).collect(),
                });
            }
            p.distribution
                .validate()
                .map_err(|reason| UncertaintyError::Parameter {
                    name: p.name.clone(),
                    reason,
                })?;
            let per_axis = matches!(self.rule, SampleRule::Grid | SampleRule::Gauss);
            let max = if self.rule == SampleRule::Gauss {
                200
            } else {
                10_000
            };
            if per_axis && (p.nodes < 1 || p.nodes > max) {
                return Err(UncertaintyError::Parameter {
                    name: p.name.clone(),
                    reason: format!("nodes must be 1..={max} for rule {:?}", self.rule),
                });
            }
        }
        let d = self.parameters.len();
        match self.rule {
            SampleRule::Grid | SampleRule::Gauss => {
                let total: f64 = self.parameters.iter().map(|p| p.nodes as f64).product();
                if total > 1e7 {
                    return rule(format!("{total} samples is too many"));
                }
            }
            SampleRule::Smolyak => match self.level {
                Some(l) if l <= 30 && (l as f64 + 1.0).powi(d as i32) <= 1e7 => {}
                _ => {
                    return rule(
                        "rule smolyak needs level = 0..=30 (and not too many nodes)".into(),
                    )
                }
            },
            SampleRule::Halton | SampleRule::Sobol | SampleRule::MonteCarlo => {
                match self.count {
                    Some(n) if (1..=10_000_000).contains(&n) => {}
                    _ => return rule(format!("rule {:?} needs count = 1..=10000000", self.rule)),
                }
                let max = match self.rule {
                    SampleRule::Halton => sequences::HALTON_MAX_DIM,
                    SampleRule::Sobol => sequences::SOBOL_MAX_DIM,
                    _ => usize::MAX,
                };
                if d > max {
                    return rule(format!(
                        "rule {:?} supports at most {max} parameters",
                        self.rule
                    ));
                }
            }
        }
        if self.level.is_some() && self.rule != SampleRule::Smolyak {
            return rule("level is only used by rule smolyak".into());
        }
        if self.seed.is_some() && self.rule != SampleRule::MonteCarlo {
            return rule("seed is only used by rule monte_carlo".into());
        }
        Ok(())
    }

    /// Nodes (uncertain components only) and weights of the rule.
    pub fn rule_nodes(&self) -> (Vec<Vec<f64>>, Vec<f64>) {
        let dists: Vec<Distribution> = self.parameters.iter().map(|p| p.distribution).collect();
        let d = dists.len();
        let mapped = |unit: Vec<Vec<f64>>| {
            let q: Vec<quadrature::Quantile> = dists
                .iter()
                .map(|d| quadrature::Quantile::new(*d))
                .collect();
            let n = unit.len();
            let coords: Vec<Vec<f64>> = unit
                .into_iter()
                .map(|u| u.iter().zip(&q).map(|(u, q)| q.quantile(*u)).collect())
                .collect();
            (coords, vec![1.0 / n as f64; n])
        };
        match self.rule {
            SampleRule::Grid => grid_rule(&self.parameters),
            SampleRule::Gauss => {
                let rules: Vec<_> = self
                    .parameters
                    .iter()
                    .map(|p| quadrature::gauss_rule(&p.distribution, p.nodes))
                    .collect();
                sparse::tensor(&rules)
            }
            SampleRule::Smolyak => sparse::smolyak(&dists, self.level.unwrap_or(0)),
            SampleRule::Halton => mapped(sequences::halton(self.count.unwrap_or(1), d)),
            SampleRule::Sobol => mapped(sequences::sobol(self.count.unwrap_or(1), d)),
            SampleRule::MonteCarlo => mapped(sequences::monte_carlo(
                self.count.unwrap_or(1),
                d,
                self.seed.unwrap_or(0),
            )),
        }
    }

    /// The samples: full parameter vectors (nominal values for the certain parameters) and
    /// their weights. The spec is checked first ([`Self::validate`]); the weights must be
    /// finite with a positive sum (not, e.g., for a sigma far below the node spacing).
    pub fn samples(
        &self,
        param_names: &[&str],
        nominal: &[f64],
    ) -> Result<Samples, UncertaintyError> {
        self.validate(param_names)?;
        if nominal.len() != param_names.len() {
            return Err(UncertaintyError::Rule(format!(
                "{} nominal values for {} parameters",
                nominal.len(),
                param_names.len()
            )));
        }
        let mut index = Vec::with_capacity(self.parameters.len());
        for p in &self.parameters {
            match param_names.iter().position(|n| *n == p.name) {
                Some(i) => index.push(i),
                None => {
                    return Err(UncertaintyError::Unknown {
                        name: p.name.clone(),
                        known: param_names.iter().map(|n| n.to_string()).collect(),
                    })
                }
            }
        }
        let (coords, weights) = self.rule_nodes();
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
        let total: f64 = weights.iter().sum();
        if !(total.is_finite() && total > 0.0) || weights.iter().any(|w| !w.is_finite()) {
            return Err(UncertaintyError::Rule(format!(
                "the sample weights of rule {:?} are not finite (sum {total}): is a sigma far below the node spacing?",
                self.rule
            )));
        }
        Ok(Samples {
            names: self.parameters.iter().map(|p| p.name.clone()).collect(),
            coords,
            params,
            weights,
        })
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
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.weights.len()
    }
    /// `true` when there is no sample.
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
    }
    /// The samples with their spread around the nominal parameters scaled by `sigma`:
    /// `p̄ + σ (pⱼ − p̄)` for every parameter vector (and every uncertain component named in
    /// `param_names`), the weights unchanged. `σ = 1` returns the samples as they are (bit for
    /// bit); `σ = 0` puts every sample at `p̄`.
    pub fn scaled(&self, nominal: &[f64], param_names: &[String], sigma: f64) -> Samples {
        if sigma == 1.0 {
            return self.clone();
        }
        let scale = |p: f64, c: f64| c + sigma * (p - c);
        let centre: Vec<Option<f64>> = self
            .names
            .iter()
            .map(|n| {
                let i = param_names.iter().position(|m| m == n)?;
                nominal.get(i).copied()
            })
            .collect();
        Samples {
            names: self.names.clone(),
            coords: self
                .coords
                .iter()
                .map(|c| {
                    c.iter()
                        .zip(&centre)
                        .map(|(&v, m)| m.map_or(v, |m| scale(v, m)))
                        .collect()
                })
                .collect(),
            params: self
                .params
                .iter()
                .map(|p| p.iter().zip(nominal).map(|(&v, &m)| scale(v, m)).collect())
                .collect(),
            weights: self.weights.clone(),
        }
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
            level: None,
            count: None,
            seed: None,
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
        let s = paper()
            .samples(&["L1", "L2", "m1", "m2"], &[1.0, 1.0, 1.0, 1.0])
            .unwrap();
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
        assert!(u
            .validate(&["L1", "L2"])
            .unwrap_err()
            .to_string()
            .contains("L3"));
    }
}
