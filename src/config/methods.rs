//! Settings of the front methods other than the reference point (the `[methods]` section);
//! the methods themselves are [`crate::moo::methods`] and [`crate::moo::nsga2`].

use serde::{Deserialize, Serialize};

use super::SettingError;

/// Settings of the methods other than the reference point (the `[methods]` section). Their
/// inner solves are capped by `[pareto] max_iter` and `max_time_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MethodSettings {
    /// Region `Ĵ₁ ∈ [e_lo, e_hi] · Ĵ₁(u_det)` of the scalarizations.
    pub region: [f64; 2],
    /// NSGA-II settings.
    pub nsga2: Nsga2Settings,
    /// NSGA-II box: `u_det ± box_halfwidth · max(1, maxᵢ |u_det,i|)` (or the control bounds).
    pub box_halfwidth: f64,
}

impl Default for MethodSettings {
    fn default() -> Self {
        MethodSettings {
            region: [0.88, 1.22],
            nsga2: Nsga2Settings::default(),
            box_halfwidth: 0.5,
        }
    }
}

impl MethodSettings {
    /// Check every setting; the error names the key (as in the `[methods]` section).
    pub fn validate(&self) -> Result<(), SettingError> {
        let bad =
            |name: &str, reason: String| Err(SettingError::new(format!("methods.{name}"), reason));
        let [lo, hi] = self.region;
        if !(0.0 < lo && lo < hi && hi.is_finite()) {
            return bad(
                "region",
                format!("must satisfy 0 < lo < hi < ∞ (got [{lo}, {hi}])"),
            );
        }
        if !(self.box_halfwidth > 0.0 && self.box_halfwidth.is_finite()) {
            return bad(
                "box_halfwidth",
                format!("must be positive and finite (got {})", self.box_halfwidth),
            );
        }
        let g = &self.nsga2;
        if g.population < 4 {
            return bad(
                "nsga2.population",
                format!("must be at least 4 (got {})", g.population),
            );
        }
        if g.generations < 1 {
            return bad("nsga2.generations", "must be at least 1 (got 0)".into());
        }
        if !(0.0..=1.0).contains(&g.crossover_probability) {
            return bad(
                "nsga2.crossover_probability",
                format!("must be in [0, 1] (got {})", g.crossover_probability),
            );
        }
        if let Some(p) = g.mutation_probability {
            if !(0.0..=1.0).contains(&p) {
                return bad(
                    "nsga2.mutation_probability",
                    format!("must be in [0, 1] (got {p})"),
                );
            }
        }
        for (name, v) in [
            ("nsga2.eta_crossover", g.eta_crossover),
            ("nsga2.eta_mutation", g.eta_mutation),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(name, format!("must be positive and finite (got {v})"));
            }
        }
        Ok(())
    }
}

/// Settings of NSGA-II.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Nsga2Settings {
    /// Population size `P` (at least 4; an odd size is rounded down to even). Default 60.
    pub population: usize,
    /// Generations `G` after the initial population. Default 100.
    pub generations: usize,
    /// SBX crossover probability `p_c` per pair of parents. Default 0.9.
    pub crossover_probability: f64,
    /// SBX distribution index `η_c` (larger: children closer to their parents). Default 15.
    pub eta_crossover: f64,
    /// Polynomial-mutation distribution index `η_m` (larger: smaller mutations). Default 20.
    pub eta_mutation: f64,
    /// Mutation probability per variable (`None`: `1/n`).
    pub mutation_probability: Option<f64>,
    /// Seed of the random numbers (SplitMix64); a run is deterministic for a given seed.
    /// Default 1.
    pub seed: u64,
}

impl Default for Nsga2Settings {
    fn default() -> Self {
        Nsga2Settings {
            population: 60,
            generations: 100,
            crossover_probability: 0.9,
            eta_crossover: 15.0,
            eta_mutation: 20.0,
            mutation_probability: None,
            seed: 1,
        }
    }
}
