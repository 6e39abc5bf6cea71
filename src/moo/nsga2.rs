//! NSGA-II (Deb, Pratap, Agarwal, Meyarivan 2002), the derivative-free baseline: a population
//! of `P` control vectors in a box `[lo, hi]`, evolved for `G` generations by
//!
//! 1. binary tournaments on (non-domination rank, crowding distance),
//! 2. simulated binary crossover (SBX, distribution index `η_c`, probability `p_c`) and
//!    polynomial mutation (index `η_m`, probability `p_m` per variable, default `1/n`),
//! 3. elitist survival: parents ∪ offspring sorted into non-dominated fronts `F₁, F₂, …`
//!    (fast non-dominated sort), filled front by front, the last front cut by crowding
//!    distance (for each objective, sorted by it: end points `∞`, inner points
//!    `Σ (f_{i+1} − f_{i−1}) / (f_max − f_min)`).
//!
//! A candidate whose evaluation fails (a sample's simulation did not converge) gets objective
//! values `+∞` and sinks to the last front. Deterministic for a given seed.

use serde::{Deserialize, Serialize};

/// Settings of NSGA-II.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Nsga2Settings {
    pub population: usize,
    pub generations: usize,
    pub crossover_probability: f64,
    pub eta_crossover: f64,
    pub eta_mutation: f64,
    /// Mutation probability per variable (`None`: `1/n`).
    pub mutation_probability: Option<f64>,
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

/// One member of the population.
#[derive(Debug, Clone, PartialEq)]
pub struct Individual {
    pub x: Vec<f64>,
    pub f: [f64; 2],
    pub rank: usize,
    pub crowding: f64,
}

/// Result of a run: the final population's first front (sorted by `f₁`) and the number of
/// objective evaluations.
#[derive(Debug, Clone, PartialEq)]
pub struct Nsga2Result {
    pub front: Vec<Individual>,
    pub evaluations: usize,
    pub failed_evaluations: usize,
}

/// SplitMix64: small, seedable, good enough for a baseline.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

fn dominates(a: &[f64; 2], b: &[f64; 2]) -> bool {
    a[0] <= b[0] && a[1] <= b[1] && (a[0] < b[0] || a[1] < b[1])
}

/// Fast non-dominated sort: sets `rank` (0 = first front); returns the fronts as index lists.
pub fn non_dominated_sort(pop: &mut [Individual]) -> Vec<Vec<usize>> {
    let n = pop.len();
    let mut dominated_by: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut count = vec![0usize; n];
    let mut fronts = vec![Vec::new()];
    for i in 0..n {
        for j in 0..n {
            if dominates(&pop[i].f, &pop[j].f) {
                dominated_by[i].push(j);
            } else if dominates(&pop[j].f, &pop[i].f) {
                count[i] += 1;
            }
        }
        if count[i] == 0 {
            pop[i].rank = 0;
            fronts[0].push(i);
        }
    }
    let mut k = 0;
    while !fronts[k].is_empty() {
        let mut next = Vec::new();
        for &i in &fronts[k] {
            for &j in &dominated_by[i] {
                count[j] -= 1;
                if count[j] == 0 {
                    pop[j].rank = k + 1;
                    next.push(j);
                }
            }
        }
        k += 1;
        fronts.push(next);
    }
    fronts.pop();
    fronts
}

/// Crowding distances of the members `idx` of one front.
pub fn crowding(pop: &mut [Individual], idx: &[usize]) {
    for &i in idx {
        pop[i].crowding = 0.0;
    }
    if idx.len() <= 2 {
        for &i in idx {
            pop[i].crowding = f64::INFINITY;
        }
        return;
    }
    for m in 0..2 {
        let mut s = idx.to_vec();
        s.sort_by(|&a, &b| pop[a].f[m].total_cmp(&pop[b].f[m]));
        let (lo, hi) = (pop[s[0]].f[m], pop[*s.last().unwrap()].f[m]);
        pop[s[0]].crowding = f64::INFINITY;
        pop[*s.last().unwrap()].crowding = f64::INFINITY;
        let range = hi - lo;
        if !(range > 0.0) || !range.is_finite() {
            continue;
        }
        for w in 1..s.len() - 1 {
            let d = (pop[s[w + 1]].f[m] - pop[s[w - 1]].f[m]) / range;
            pop[s[w]].crowding += d;
        }
    }
}

fn better(a: &Individual, b: &Individual) -> bool {
    a.rank < b.rank || (a.rank == b.rank && a.crowding > b.crowding)
}

/// Run NSGA-II on `eval` over the box `[lo, hi]`, starting from `seeds` (completed by uniform
/// random points in the box).
pub fn nsga2(
    lo: &[f64],
    hi: &[f64],
    seeds: &[Vec<f64>],
    settings: &Nsga2Settings,
    mut eval: impl FnMut(&[f64]) -> Option<[f64; 2]>,
) -> Nsga2Result {
    let n = lo.len();
    let np = settings.population.max(4) & !1; // even
    let pm = settings
        .mutation_probability
        .unwrap_or(1.0 / n.max(1) as f64);
    let mut rng = Rng::new(settings.seed);
    let mut evaluations = 0;
    let mut failed = 0;
    let mut evaluate = |x: Vec<f64>, evaluations: &mut usize, failed: &mut usize| {
        *evaluations += 1;
        let f = eval(&x).unwrap_or_else(|| {
            *failed += 1;
            [f64::INFINITY; 2]
        });
        let f = if f.iter().all(|v| v.is_finite()) {
            f
        } else {
            [f64::INFINITY; 2]
        };
        Individual {
            x,
            f,
            rank: 0,
            crowding: 0.0,
        }
    };
    let mut pop: Vec<Individual> = Vec::with_capacity(2 * np);
    for i in 0..np {
        let x: Vec<f64> = match seeds.get(i) {
            Some(s) => s
                .iter()
                .zip(lo.iter().zip(hi))
                .map(|(v, (l, h))| v.clamp(*l, *h))
                .collect(),
            None => (0..n)
                .map(|j| lo[j] + rng.uniform() * (hi[j] - lo[j]))
                .collect(),
        };
        pop.push(evaluate(x, &mut evaluations, &mut failed));
    }
    let fronts = non_dominated_sort(&mut pop);
    for f in &fronts {
        crowding(&mut pop, f);
    }
    for _gen in 0..settings.generations {
        let mut children = Vec::with_capacity(np);
        while children.len() < np {
            let pick = |rng: &mut Rng| {
                let (a, b) = (rng.below(np), rng.below(np));
                if better(&pop[a], &pop[b]) {
                    a
                } else {
                    b
                }
            };
            let (pa, pb) = (pick(&mut rng), pick(&mut rng));
            let mut c1 = pop[pa].x.clone();
            let mut c2 = pop[pb].x.clone();
            if rng.uniform() < settings.crossover_probability {
                sbx(&mut c1, &mut c2, lo, hi, settings.eta_crossover, &mut rng);
            }
            for c in [&mut c1, &mut c2] {
                mutate(c, lo, hi, settings.eta_mutation, pm, &mut rng);
            }
            children.push(c1);
            children.push(c2);
        }
        for c in children {
            pop.push(evaluate(c, &mut evaluations, &mut failed));
        }
        let fronts = non_dominated_sort(&mut pop);
        let mut keep = Vec::with_capacity(np);
        for f in &fronts {
            crowding(&mut pop, f);
            if keep.len() + f.len() <= np {
                keep.extend_from_slice(f);
            } else {
                let mut last = f.clone();
                last.sort_by(|&a, &b| pop[b].crowding.total_cmp(&pop[a].crowding));
                keep.extend_from_slice(&last[..np - keep.len()]);
                break;
            }
        }
        keep.sort_unstable();
        let mut next = Vec::with_capacity(2 * np);
        for (i, ind) in pop.into_iter().enumerate() {
            if keep.binary_search(&i).is_ok() {
                next.push(ind);
            }
        }
        pop = next;
        let fronts = non_dominated_sort(&mut pop);
        for f in &fronts {
            crowding(&mut pop, f);
        }
    }
    let mut front: Vec<Individual> = pop
        .into_iter()
        .filter(|i| i.rank == 0 && i.f[0].is_finite())
        .collect();
    front.sort_by(|a, b| a.f[0].total_cmp(&b.f[0]));
    front.dedup_by(|a, b| a.f == b.f);
    Nsga2Result {
        front,
        evaluations,
        failed_evaluations: failed,
    }
}

/// Simulated binary crossover of two parents (bounded version of Deb & Agrawal).
fn sbx(c1: &mut [f64], c2: &mut [f64], lo: &[f64], hi: &[f64], eta: f64, rng: &mut Rng) {
    for j in 0..c1.len() {
        if rng.uniform() > 0.5 || (c1[j] - c2[j]).abs() < 1e-14 {
            continue;
        }
        let u = rng.uniform();
        let beta = if u <= 0.5 {
            (2.0 * u).powf(1.0 / (eta + 1.0))
        } else {
            (1.0 / (2.0 * (1.0 - u))).powf(1.0 / (eta + 1.0))
        };
        let (a, b) = (c1[j], c2[j]);
        c1[j] = (0.5 * ((1.0 + beta) * a + (1.0 - beta) * b)).clamp(lo[j], hi[j]);
        c2[j] = (0.5 * ((1.0 - beta) * a + (1.0 + beta) * b)).clamp(lo[j], hi[j]);
    }
}

/// Polynomial mutation.
fn mutate(c: &mut [f64], lo: &[f64], hi: &[f64], eta: f64, pm: f64, rng: &mut Rng) {
    for j in 0..c.len() {
        if rng.uniform() >= pm {
            continue;
        }
        let u = rng.uniform();
        let delta = if u < 0.5 {
            (2.0 * u).powf(1.0 / (eta + 1.0)) - 1.0
        } else {
            1.0 - (2.0 * (1.0 - u)).powf(1.0 / (eta + 1.0))
        };
        c[j] = (c[j] + delta * (hi[j] - lo[j])).clamp(lo[j], hi[j]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ZDT1 on 6 variables: front f₂ = 1 − √f₁, f₁ ∈ [0, 1] (g = 1 when x₂.. = 0).
    fn zdt1(x: &[f64]) -> [f64; 2] {
        let g = 1.0 + 9.0 * x[1..].iter().sum::<f64>() / (x.len() - 1) as f64;
        [x[0], g * (1.0 - (x[0] / g).sqrt())]
    }

    #[test]
    fn nsga2_approaches_the_zdt1_front_and_keeps_only_non_dominated_points() {
        let n = 6;
        let s = Nsga2Settings {
            population: 40,
            generations: 120,
            ..Default::default()
        };
        let r = nsga2(&vec![0.0; n], &vec![1.0; n], &[], &s, |x| Some(zdt1(x)));
        assert_eq!(r.evaluations, 40 * 121);
        assert!(r.front.len() >= 20, "{}", r.front.len());
        let f: Vec<[f64; 2]> = r.front.iter().map(|i| i.f).collect();
        assert_eq!(crate::moo::indicators::non_dominated(&f).len(), f.len());
        // close to the true front, and spread over most of it
        let worst = f
            .iter()
            .map(|p| p[1] - (1.0 - p[0].sqrt()))
            .fold(0.0f64, f64::max);
        assert!(worst < 0.1, "distance to the front {worst}");
        assert!(f[0][0] < 0.05 && f.last().unwrap()[0] > 0.9, "{f:?}");
        // Hypervolume of the true front in the box [0, 1.1]²: ∫₀¹ (0.1 + √f₁) df₁ + 0.1·1.1.
        let hv = crate::moo::indicators::hypervolume(&f, [1.1, 1.1]);
        let ideal = 0.1 + 2.0 / 3.0 + 0.11;
        assert!(hv > 0.9 * ideal, "hv {hv} vs {ideal}");
    }

    #[test]
    fn failed_evaluations_sink() {
        let s = Nsga2Settings {
            population: 8,
            generations: 3,
            ..Default::default()
        };
        let r = nsga2(&[0.0, 0.0], &[1.0, 1.0], &[], &s, |x| {
            (x[0] > 0.5).then(|| [x[0], 1.0 - x[0] + x[1]])
        });
        assert!(!r.front.is_empty());
        assert!(r.front.iter().all(|i| i.x[0] > 0.5 && i.f[0].is_finite()));
        assert!(r.failed_evaluations > 0);
        assert!(r.evaluations == 32);
    }
}
