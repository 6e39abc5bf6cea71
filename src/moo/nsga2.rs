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

pub(crate) use crate::config::Nsga2Settings;

/// One member of the population.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Individual {
    pub x: Vec<f64>,
    pub f: [f64; 2],
    pub rank: usize,
    pub crowding: f64,
}

/// SplitMix64: small, seedable, good enough for a baseline.
#[derive(Debug, Clone)]
pub(crate) struct Rng(pub u64);

impl Rng {
    pub(crate) fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub(crate) fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

fn dominates(a: &[f64; 2], b: &[f64; 2]) -> bool {
    a[0] <= b[0] && a[1] <= b[1] && (a[0] < b[0] || a[1] < b[1])
}

/// Fast non-dominated sort: sets `rank` (0 = first front); returns the fronts as index lists.
pub(crate) fn non_dominated_sort(pop: &mut [Individual]) -> Vec<Vec<usize>> {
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
pub(crate) fn crowding(pop: &mut [Individual], idx: &[usize]) {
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

/// A member of the population as saved in a checkpoint (`f = None`: the evaluation failed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SavedIndividual {
    /// The candidate's flattened controls `u` (`K·m` entries, inside the search box).
    pub x: Vec<f64>,
    /// Its two objectives `(J1, J2)` as normalized by the front's normalization.
    pub f: Option<[f64; 2]>,
}

/// Everything needed to continue a run after its last finished generation (saved in
/// `front.json` by the front driver): the population in order, the generator's state and the
/// counters. Ranks and crowding distances follow from the population.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Nsga2Checkpoint {
    /// Generations finished (0: the initial population only).
    pub generation: usize,
    /// The state of the SplitMix64 generator after that generation.
    pub rng: u64,
    /// The population after that generation, in order.
    pub population: Vec<SavedIndividual>,
    /// Objective evaluations so far (every candidate, failed ones included).
    pub evaluations: usize,
    /// Of those, the ones whose evaluation failed (`+∞` objectives).
    pub failed_evaluations: usize,
}

/// NSGA-II one generation at a time, so that a run can report progress, stop between
/// evaluations and resume from a [`Nsga2Checkpoint`] with the same result as an uninterrupted
/// run.
#[derive(Debug, Clone)]
pub(crate) struct Nsga2 {
    lo: Vec<f64>,
    hi: Vec<f64>,
    settings: Nsga2Settings,
    np: usize,
    pm: f64,
    rng: Rng,
    pop: Vec<Individual>,
    pub generation: usize,
    pub evaluations: usize,
    pub failed_evaluations: usize,
}

impl Nsga2 {
    fn empty(lo: &[f64], hi: &[f64], settings: &Nsga2Settings) -> Self {
        let n = lo.len();
        Nsga2 {
            lo: lo.to_vec(),
            hi: hi.to_vec(),
            settings: settings.clone(),
            np: settings.population.max(4) & !1, // even
            pm: settings
                .mutation_probability
                .unwrap_or(1.0 / n.max(1) as f64),
            rng: Rng::new(settings.seed),
            pop: Vec::new(),
            generation: 0,
            evaluations: 0,
            failed_evaluations: 0,
        }
    }

    fn individual(&mut self, x: Vec<f64>, f: Option<[f64; 2]>) -> Individual {
        self.evaluations += 1;
        let f = match f {
            Some(f) if f.iter().all(|v| v.is_finite()) => f,
            Some(_) => [f64::INFINITY; 2],
            None => {
                self.failed_evaluations += 1;
                [f64::INFINITY; 2]
            }
        };
        Individual {
            x,
            f,
            rank: 0,
            crowding: 0.0,
        }
    }

    fn rank(&mut self) {
        let fronts = non_dominated_sort(&mut self.pop);
        for f in &fronts {
            crowding(&mut self.pop, f);
        }
    }

    /// The initial population over the box `[lo, hi]`: `seeds` (clamped to the box), then
    /// uniform random points. `eval` returning `Err` stops the run (nothing is kept).
    pub(crate) fn start<E>(
        lo: &[f64],
        hi: &[f64],
        seeds: &[Vec<f64>],
        settings: &Nsga2Settings,
        mut eval: impl FnMut(&[f64]) -> Result<Option<[f64; 2]>, E>,
    ) -> Result<Self, E> {
        let mut r = Nsga2::empty(lo, hi, settings);
        let n = lo.len();
        for i in 0..r.np {
            let x: Vec<f64> = match seeds.get(i) {
                Some(s) => s
                    .iter()
                    .zip(lo.iter().zip(hi))
                    .map(|(v, (l, h))| v.clamp(*l, *h))
                    .collect(),
                None => (0..n)
                    .map(|j| lo[j] + r.rng.uniform() * (hi[j] - lo[j]))
                    .collect(),
            };
            let f = eval(&x)?;
            let ind = r.individual(x, f);
            r.pop.push(ind);
        }
        r.rank();
        Ok(r)
    }

    /// Continue from a checkpoint (same box and settings as the run that saved it).
    pub(crate) fn resume(
        lo: &[f64],
        hi: &[f64],
        settings: &Nsga2Settings,
        c: &Nsga2Checkpoint,
    ) -> Result<Self, crate::Error> {
        let mut r = Nsga2::empty(lo, hi, settings);
        if c.population.len() != r.np {
            return Err(crate::Error::InvalidProblem(format!(
                "the saved NSGA-II population has {} members, the settings ask for {}",
                c.population.len(),
                r.np
            )));
        }
        if let Some(m) = c.population.iter().find(|m| m.x.len() != lo.len()) {
            return Err(crate::Error::InvalidProblem(format!(
                "a saved NSGA-II member has {} controls, the problem has {}",
                m.x.len(),
                lo.len()
            )));
        }
        r.rng = Rng::new(c.rng);
        r.generation = c.generation;
        r.evaluations = c.evaluations;
        r.failed_evaluations = c.failed_evaluations;
        r.pop = c
            .population
            .iter()
            .map(|m| Individual {
                x: m.x.clone(),
                f: m.f.unwrap_or([f64::INFINITY; 2]),
                rank: 0,
                crowding: 0.0,
            })
            .collect();
        r.rank();
        Ok(r)
    }

    /// The state after the last finished generation.
    pub(crate) fn checkpoint(&self) -> Nsga2Checkpoint {
        Nsga2Checkpoint {
            generation: self.generation,
            rng: self.rng.0,
            population: self
                .pop
                .iter()
                .map(|i| SavedIndividual {
                    x: i.x.clone(),
                    f: i.f[0].is_finite().then_some(i.f),
                })
                .collect(),
            evaluations: self.evaluations,
            failed_evaluations: self.failed_evaluations,
        }
    }

    /// Whether all generations of the settings are done.
    pub(crate) fn finished(&self) -> bool {
        self.generation >= self.settings.generations
    }

    /// One generation: tournaments, crossover, mutation, evaluation of the offspring and
    /// elitist survival. On `Err` from `eval` the generation is dropped (the state stays at
    /// the previous one).
    pub(crate) fn step<E>(
        &mut self,
        mut eval: impl FnMut(&[f64]) -> Result<Option<[f64; 2]>, E>,
    ) -> Result<(), E> {
        let np = self.np;
        let (lo, hi) = (self.lo.clone(), self.hi.clone());
        let mut rng = self.rng.clone();
        let mut children = Vec::with_capacity(np);
        while children.len() < np {
            let pop = &self.pop;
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
            if rng.uniform() < self.settings.crossover_probability {
                sbx(
                    &mut c1,
                    &mut c2,
                    &lo,
                    &hi,
                    self.settings.eta_crossover,
                    &mut rng,
                );
            }
            for c in [&mut c1, &mut c2] {
                mutate(c, &lo, &hi, self.settings.eta_mutation, self.pm, &mut rng);
            }
            children.push(c1);
            children.push(c2);
        }
        let mut values = Vec::with_capacity(np);
        for c in &children {
            values.push(eval(c)?);
        }
        self.rng = rng;
        for (c, f) in children.into_iter().zip(values) {
            let ind = self.individual(c, f);
            self.pop.push(ind);
        }
        let mut pop = std::mem::take(&mut self.pop);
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
        self.pop = pop
            .into_iter()
            .enumerate()
            .filter(|(i, _)| keep.binary_search(i).is_ok())
            .map(|(_, ind)| ind)
            .collect();
        self.rank();
        self.generation += 1;
        Ok(())
    }

    /// The current first front, sorted by `f₁`, duplicates and failed members removed.
    pub(crate) fn front(&self) -> Vec<Individual> {
        let mut front: Vec<Individual> = self
            .pop
            .iter()
            .filter(|i| i.rank == 0 && i.f[0].is_finite())
            .cloned()
            .collect();
        front.sort_by(|a, b| a.f[0].total_cmp(&b.f[0]));
        front.dedup_by(|a, b| a.f == b.f);
        front
    }
}

/// At most `n` members of a front (sorted by `f₁`), thinned by crowding: while too many, drop
/// the interior member with the smallest crowding distance (the end points stay).
pub(crate) fn thin(front: &mut Vec<Individual>, n: usize) {
    let n = n.max(2);
    while front.len() > n {
        let idx: Vec<usize> = (0..front.len()).collect();
        crowding(front, &idx);
        let (k, _) = front
            .iter()
            .enumerate()
            .skip(1)
            .take(front.len() - 2)
            .min_by(|a, b| a.1.crowding.total_cmp(&b.1.crowding))
            .expect("more than two members");
        front.remove(k);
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

    /// Result of a run: the final population's first front (sorted by `f₁`) and the number of
    /// objective evaluations.
    #[derive(Debug, Clone, PartialEq)]
    struct Nsga2Result {
        front: Vec<Individual>,
        evaluations: usize,
        failed_evaluations: usize,
    }

    /// Run NSGA-II on `eval` over the box `[lo, hi]`, starting from `seeds` (completed by uniform
    /// random points in the box).
    fn nsga2(
        lo: &[f64],
        hi: &[f64],
        seeds: &[Vec<f64>],
        settings: &Nsga2Settings,
        mut eval: impl FnMut(&[f64]) -> Option<[f64; 2]>,
    ) -> Nsga2Result {
        let ok = |f| Ok::<_, std::convert::Infallible>(f);
        let Ok(mut r) = Nsga2::start(lo, hi, seeds, settings, |x| ok(eval(x)));
        while !r.finished() {
            let Ok(()) = r.step(|x| ok(eval(x)));
        }
        Nsga2Result {
            front: r.front(),
            evaluations: r.evaluations,
            failed_evaluations: r.failed_evaluations,
        }
    }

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
    fn a_run_resumed_from_a_checkpoint_equals_an_uninterrupted_run() {
        let n = 4;
        let s = Nsga2Settings {
            population: 12,
            generations: 6,
            ..Default::default()
        };
        let (lo, hi) = (vec![0.0; n], vec![1.0; n]);
        let whole = nsga2(&lo, &hi, &[], &s, |x| Some(zdt1(x)));
        let ok = |x: &[f64]| Ok::<_, ()>(Some(zdt1(x)));
        let mut r = Nsga2::start(&lo, &hi, &[], &s, ok).unwrap();
        r.step(ok).unwrap();
        r.step(ok).unwrap();
        // a generation stopped half-way leaves the state at the last finished one
        let mut calls = 0;
        let stop = r.step(|x| {
            calls += 1;
            if calls > 5 {
                Err(())
            } else {
                Ok(Some(zdt1(x)))
            }
        });
        assert!(stop.is_err());
        let c: Nsga2Checkpoint =
            serde_json::from_str(&serde_json::to_string(&r.checkpoint()).unwrap()).unwrap();
        assert_eq!(c.generation, 2);
        let mut r = Nsga2::resume(&lo, &hi, &s, &c).unwrap();
        while !r.finished() {
            r.step(ok).unwrap();
        }
        let f: Vec<_> = r.front().iter().map(|i| (i.x.clone(), i.f)).collect();
        let g: Vec<_> = whole.front.iter().map(|i| (i.x.clone(), i.f)).collect();
        assert_eq!(f, g);
        assert_eq!(r.evaluations, whole.evaluations);
    }

    #[test]
    fn thinning_keeps_the_ends_and_the_requested_number() {
        let mut front: Vec<Individual> = (0..10)
            .map(|i| {
                let t = (i * i) as f64 / 81.0;
                Individual {
                    x: vec![t],
                    f: [t, 1.0 - t],
                    rank: 0,
                    crowding: 0.0,
                }
            })
            .collect();
        thin(&mut front, 4);
        assert_eq!(front.len(), 4);
        assert_eq!(front[0].f[0], 0.0);
        assert_eq!(front[3].f[0], 1.0);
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
