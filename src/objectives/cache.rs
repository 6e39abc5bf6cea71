//! The evaluation cache every optimizer of the uncertain objectives goes through, and the
//! run's count of passes over the samples.
//!
//! A pass over the samples (every sample simulated, its adjoint swept) dominates the cost of
//! everything above it, and a solver asks for the value, the gradient and the Hessian at the
//! same point in separate calls. [`EvalCache::get`] keeps the last evaluation and its controls
//! `u` and recomputes only when `u` or the objectives' [`Measure`] changes (`u` compared bit
//! for bit: an evaluation is a pure function of `u` and the measure) or a higher [`Level`] is
//! asked for.
//!
//! For the mean of the miss, [`Level::GaussNewton`] is one pass that also forms
//! `∇²Ŷ ≈ 2 Σⱼ wⱼ RⱼᵀRⱼ`. For a measure `M(Y₁, …, Y_n)` other than the mean, it is a gradient
//! pass (which gives `cⱼ = ∂M/∂Yⱼ`) followed by a weighted pass with the weights
//! `max(cⱼ, 0)`, whose Gauss–Newton matrix `2 Σⱼ max(cⱼ, 0) RⱼᵀRⱼ` is the Gauss–Newton-like
//! Hessian of `M` (positive semidefinite; it drops the curvature of `M` in the `Yⱼ` and a
//! negative quadrature weight's term).
//!
//! Every pass is counted by level in the cache ([`EvalCache::passes`], per solve) and, when
//! the cache was given one, in the run's shared [`Passes`] (read by the progress report while
//! a solve runs).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use super::{Evaluation, Level, Measure, SampleError, UncertainObjectives};

/// Passes over all samples by level (values / + gradients / + Gauss–Newton Hessians), shared
/// by the caches of one run.
#[derive(Debug, Default)]
pub struct Passes([AtomicUsize; 3]);

impl Passes {
    /// Count one pass at `level`.
    pub fn add(&self, level: Level) {
        self.0[level as usize].fetch_add(1, Ordering::Relaxed);
    }
    /// The counts by level.
    pub fn get(&self) -> [usize; 3] {
        [0, 1, 2].map(|i| self.0[i].load(Ordering::Relaxed))
    }
    /// All passes.
    pub fn total(&self) -> usize {
        self.get().iter().sum()
    }
}

/// The last evaluation of some [`UncertainObjectives`] and its controls (see the module
/// docs). The cache does not hold the objectives: every call names them, so one optimizer can
/// keep its cache while lending the objectives to another.
#[derive(Debug)]
pub struct EvalCache {
    u: Vec<f64>,
    measure: Measure,
    eval: Evaluation,
    valid: bool,
    /// `max(cⱼ, 0)` of the last gradient pass with a measure other than the mean, and the
    /// weighted pass of its Gauss–Newton-like Hessian.
    weights: Vec<f64>,
    weighted: Evaluation,
    /// Passes of this cache by level.
    passes: [usize; 3],
    run: Option<Arc<Passes>>,
}

impl EvalCache {
    /// An empty cache for `nu` controls.
    pub fn new(nu: usize) -> Self {
        EvalCache {
            u: vec![f64::NAN; nu],
            measure: Measure::Mean,
            eval: Evaluation::new(nu),
            valid: false,
            weights: Vec::new(),
            weighted: Evaluation::new(nu),
            passes: [0; 3],
            run: None,
        }
    }

    /// Count every pass in the run's `passes` too.
    pub fn counting(mut self, passes: Option<Arc<Passes>>) -> Self {
        self.run = passes;
        self
    }

    fn count(&mut self, level: Level) {
        self.passes[level as usize] += 1;
        if let Some(p) = &self.run {
            p.add(level);
        }
    }

    /// The evaluation of `obj` at `u` up to `level` (see the module docs for
    /// [`Level::GaussNewton`] with a measure other than the mean).
    pub fn get(
        &mut self,
        obj: &mut dyn UncertainObjectives,
        u: &[f64],
        level: Level,
    ) -> Result<&Evaluation, SampleError> {
        let same = self.valid && self.u.as_slice() == u && self.measure == obj.measure();
        if same && self.eval.level >= level {
            return Ok(&self.eval);
        }
        let weighted = level == Level::GaussNewton && obj.measure() != Measure::Mean;
        if !(same && weighted) {
            // a new pass: at the level asked for, or the gradient pass that gives the cⱼ
            self.valid = false;
            let first = if weighted { Level::Gradient } else { level };
            obj.evaluate(u, first, &mut self.eval)?;
            self.count(first);
            if obj.measure() != Measure::Mean && first >= Level::Gradient {
                self.weights.clear();
                let c = obj.coefficients().iter().map(|c| c.max(0.0));
                self.weights.extend(c);
            }
            self.u.copy_from_slice(u);
            self.measure = obj.measure();
            self.valid = true;
        }
        if weighted {
            self.valid = false;
            obj.evaluate_weighted(u, Level::GaussNewton, &self.weights, &mut self.weighted)?;
            self.count(Level::GaussNewton);
            self.eval.gn_miss.copy_from(&self.weighted.gn_miss);
            self.eval.level = Level::GaussNewton;
            self.valid = true;
        }
        Ok(&self.eval)
    }

    /// The last evaluation and its controls, if any.
    pub fn last(&self) -> Option<(&[f64], &Evaluation)> {
        self.valid.then_some((self.u.as_slice(), &self.eval))
    }

    /// The evaluation of the last successful [`Self::get`] (all zeros before the first; after
    /// a failed one, whatever the failed pass left).
    pub fn evaluation(&self) -> &Evaluation {
        &self.eval
    }

    /// Passes of this cache so far, by level.
    pub fn passes(&self) -> [usize; 3] {
        self.passes
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objectives::{SampleReport, SweepStats};

    /// `Y = |u|²` for one sample, counting the calls; `M` is the mean or the variance.
    struct Quadratic {
        calls: usize,
        weighted_calls: usize,
        measure: Measure,
    }

    impl UncertainObjectives for Quadratic {
        fn num_controls(&self) -> usize {
            2
        }
        fn num_samples(&self) -> usize {
            1
        }
        fn step(&self) -> f64 {
            0.5
        }
        fn measure(&self) -> Measure {
            self.measure
        }
        fn set_measure(&mut self, measure: Measure) {
            self.measure = measure;
        }
        fn evaluate(
            &mut self,
            u: &[f64],
            level: Level,
            out: &mut Evaluation,
        ) -> Result<(), SampleError> {
            self.calls += 1;
            out.level = level;
            out.miss = u[0] * u[0] + u[1] * u[1];
            out.grad_miss = vec![2.0 * u[0], 2.0 * u[1]];
            out.gn_miss.fill(if level == Level::GaussNewton {
                2.0
            } else {
                0.0
            });
            Ok(())
        }
        fn evaluate_weighted(
            &mut self,
            u: &[f64],
            level: Level,
            weights: &[f64],
            out: &mut Evaluation,
        ) -> Result<(), SampleError> {
            self.weighted_calls += 1;
            self.evaluate(u, level, out)?;
            out.gn_miss *= weights[0];
            Ok(())
        }
        fn coefficients(&self) -> &[f64] {
            &[3.0]
        }
        fn last_stats(&self) -> SweepStats {
            SweepStats::default()
        }
        fn check_samples(&mut self, _u: &[f64]) -> Vec<SampleReport> {
            Vec::new()
        }
    }

    #[test]
    fn a_pass_is_reused_at_the_same_point_and_level_and_redone_elsewhere() {
        let mut obj = Quadratic {
            calls: 0,
            weighted_calls: 0,
            measure: Measure::Mean,
        };
        let run = Arc::new(Passes::default());
        let mut c = EvalCache::new(2).counting(Some(run.clone()));
        c.get(&mut obj, &[1.0, 2.0], Level::Gradient).unwrap();
        c.get(&mut obj, &[1.0, 2.0], Level::Value).unwrap();
        assert_eq!(obj.calls, 1);
        // a higher level at the same point, then a new point
        assert_eq!(
            c.get(&mut obj, &[1.0, 2.0], Level::GaussNewton)
                .unwrap()
                .gn_miss[(0, 0)],
            2.0
        );
        assert_eq!(
            c.get(&mut obj, &[1.0, 3.0], Level::Value).unwrap().miss,
            10.0
        );
        assert_eq!(obj.calls, 3);
        assert_eq!(c.passes(), [1, 1, 1]);
        assert_eq!(run.get(), [1, 1, 1]);
        assert_eq!(c.last().unwrap().0, &[1.0, 3.0]);
    }

    #[test]
    fn a_non_mean_measure_gets_the_weighted_gauss_newton_pass() {
        let mut obj = Quadratic {
            calls: 0,
            weighted_calls: 0,
            measure: Measure::Variance,
        };
        let mut c = EvalCache::new(2);
        let e = c.get(&mut obj, &[1.0, 2.0], Level::GaussNewton).unwrap();
        // 2 Σ max(cⱼ, 0) RⱼᵀRⱼ with c = 3
        assert_eq!(e.gn_miss[(1, 1)], 6.0);
        assert_eq!(e.level, Level::GaussNewton);
        assert_eq!((obj.calls, obj.weighted_calls), (2, 1));
        assert_eq!(c.passes(), [0, 1, 1]);
        // a gradient first, then the Hessian at the same point: only the weighted pass
        c.get(&mut obj, &[5.0, 2.0], Level::Gradient).unwrap();
        c.get(&mut obj, &[5.0, 2.0], Level::GaussNewton).unwrap();
        assert_eq!((obj.calls, obj.weighted_calls), (4, 2));
        assert_eq!(c.passes(), [0, 2, 2]);
        // another measure at the same point is another pass
        obj.measure = Measure::Mean;
        c.get(&mut obj, &[5.0, 2.0], Level::Gradient).unwrap();
        assert_eq!(c.passes(), [0, 3, 2]);
    }
}
