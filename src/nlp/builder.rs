//! A closure builder for small dense problems, with exact derivatives for free.
//!
//! The objective and each constraint are written once as closures over hyper-dual numbers
//! ([`Dual2`]); gradients, the (dense) Jacobian and the exact Hessian of the Lagrangian follow
//! by forward-mode automatic differentiation (`n` passes for a gradient, `n(n+1)/2` for a
//! Hessian). Meant for problems with up to a few dozen variables.
//!
//! ```
//! use dmoc::nlp::DenseProblem;
//! // HS071
//! let p = DenseProblem::builder("hs071", 4)
//!     .start(&[1.0, 5.0, 5.0, 1.0])
//!     .bounds(&[1.0; 4], &[5.0; 4])
//!     .objective(|x| x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2])
//!     .constraint(25.0, f64::INFINITY, |x| x[0] * x[1] * x[2] * x[3])
//!     .constraint(40.0, 40.0, |x| x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3])
//!     .build()
//!     .unwrap();
//! # let _ = p;
//! ```

use super::{EvalResult, Nlp, Pattern};
use crate::ad::{Dual, Dual2, Real};
use crate::error::Error;

/// A scalar function written over hyper-dual numbers.
pub type ScalarFn = Box<dyn Fn(&[Dual2]) -> Dual2 + Send + Sync>;

struct Constraint {
    lower: f64,
    upper: f64,
    f: ScalarFn,
}

/// A small dense NLP assembled from closures.
pub struct DenseProblem {
    name: String,
    n: usize,
    x0: Vec<f64>,
    x_lower: Vec<f64>,
    x_upper: Vec<f64>,
    objective: ScalarFn,
    constraints: Vec<Constraint>,
    /// hyper-dual scratch, allocated once
    xd: Vec<Dual2>,
    /// dense Hessian scratch (n×n)
    hess: Vec<f64>,
}

/// Builder for [`DenseProblem`]; see the module docs.
pub struct DenseProblemBuilder {
    name: String,
    n: usize,
    x0: Option<Vec<f64>>,
    x_lower: Vec<f64>,
    x_upper: Vec<f64>,
    objective: Option<ScalarFn>,
    constraints: Vec<Constraint>,
}

impl DenseProblem {
    /// Start building a problem with `n` variables.
    pub fn builder(name: &str, n: usize) -> DenseProblemBuilder {
        DenseProblemBuilder {
            name: name.to_string(),
            n,
            x0: None,
            x_lower: vec![f64::NEG_INFINITY; n],
            x_upper: vec![f64::INFINITY; n],
            objective: None,
            constraints: Vec::new(),
        }
    }

    /// The problem's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    fn eval_plain(&mut self, f: usize, x: &[f64]) -> f64 {
        for (d, &v) in self.xd.iter_mut().zip(x) {
            *d = Dual2::cst(v);
        }
        self.call(f).value()
    }

    /// `f == usize::MAX` is the objective, otherwise constraint `f`.
    fn call(&self, f: usize) -> Dual2 {
        if f == usize::MAX {
            (self.objective)(&self.xd)
        } else {
            (self.constraints[f].f)(&self.xd)
        }
    }

    fn eval_gradient(&mut self, f: usize, x: &[f64], out: &mut [f64]) {
        for (d, &v) in self.xd.iter_mut().zip(x) {
            *d = Dual2::cst(v);
        }
        for i in 0..self.n {
            self.xd[i].eps.re = 1.0;
            out[i] = self.call(f).eps.re;
            self.xd[i].eps.re = 0.0;
        }
    }

    /// Add `weight · ∇²f` into the dense scratch Hessian.
    fn add_hessian(&mut self, f: usize, x: &[f64], weight: f64) {
        if weight == 0.0 {
            return;
        }
        let n = self.n;
        for (d, &v) in self.xd.iter_mut().zip(x) {
            *d = Dual2::seed(v, 0.0, 0.0);
        }
        for i in 0..n {
            for j in 0..=i {
                self.xd[i].eps.re = 1.0;
                self.xd[j].re.eps = 1.0;
                let h = self.call(f).eps.eps;
                self.hess[i * n + j] += weight * h;
                self.xd[i].eps.re = 0.0;
                self.xd[j].re.eps = 0.0;
            }
        }
    }
}

impl DenseProblemBuilder {
    /// Starting point (default: zeros, moved into the bounds).
    pub fn start(mut self, x0: &[f64]) -> Self {
        self.x0 = Some(x0.to_vec());
        self
    }
    /// Variable bounds.
    pub fn bounds(mut self, lower: &[f64], upper: &[f64]) -> Self {
        self.x_lower = lower.to_vec();
        self.x_upper = upper.to_vec();
        self
    }
    /// Bounds of one variable.
    pub fn bound(mut self, i: usize, lower: f64, upper: f64) -> Self {
        self.x_lower[i] = lower;
        self.x_upper[i] = upper;
        self
    }
    /// The objective `f(x)`.
    pub fn objective(mut self, f: impl Fn(&[Dual2]) -> Dual2 + Send + Sync + 'static) -> Self {
        self.objective = Some(Box::new(f));
        self
    }
    /// A constraint `lower ≤ g(x) ≤ upper` (use equal bounds for an equality).
    pub fn constraint(
        mut self,
        lower: f64,
        upper: f64,
        g: impl Fn(&[Dual2]) -> Dual2 + Send + Sync + 'static,
    ) -> Self {
        self.constraints.push(Constraint {
            lower,
            upper,
            f: Box::new(g),
        });
        self
    }

    /// Check sizes and assemble the problem.
    pub fn build(self) -> Result<DenseProblem, Error> {
        let n = self.n;
        let check = |what: &str, len: usize| {
            if len != n {
                Err(Error::Dimension {
                    what: format!("{} of `{}`", what, self.name),
                    expected: n,
                    got: len,
                })
            } else {
                Ok(())
            }
        };
        check("lower bounds", self.x_lower.len())?;
        check("upper bounds", self.x_upper.len())?;
        let x0 = match self.x0 {
            Some(x0) => {
                check("starting point", x0.len())?;
                x0
            }
            None => (0..n)
                .map(|i| 0.0_f64.clamp(self.x_lower[i], self.x_upper[i].max(self.x_lower[i])))
                .collect(),
        };
        let objective = self
            .objective
            .ok_or_else(|| Error::InvalidProblem(format!("`{}` has no objective", self.name)))?;
        Ok(DenseProblem {
            name: self.name,
            n,
            x0,
            x_lower: self.x_lower,
            x_upper: self.x_upper,
            objective,
            constraints: self.constraints,
            xd: vec![Dual::default(); n],
            hess: vec![0.0; n * n],
        })
    }
}

impl Nlp for DenseProblem {
    fn num_variables(&self) -> usize {
        self.n
    }
    fn num_constraints(&self) -> usize {
        self.constraints.len()
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.copy_from_slice(&self.x_lower);
        upper.copy_from_slice(&self.x_upper);
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        for (i, c) in self.constraints.iter().enumerate() {
            lower[i] = c.lower;
            upper[i] = c.upper;
        }
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x0);
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        Ok(self.eval_plain(usize::MAX, x))
    }
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]) -> EvalResult {
        self.eval_gradient(usize::MAX, x, grad);
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        for (i, gi) in g.iter_mut().enumerate() {
            *gi = self.eval_plain(i, x);
        }
        Ok(())
    }
    fn jacobian_structure(&self) -> Pattern {
        Pattern::dense(self.constraints.len(), self.n)
    }
    fn jacobian_values(&mut self, x: &[f64], values: &mut [f64]) -> EvalResult {
        let n = self.n;
        for i in 0..self.constraints.len() {
            self.eval_gradient(i, x, &mut values[i * n..(i + 1) * n]);
        }
        Ok(())
    }
    fn hessian_structure(&self) -> Option<Pattern> {
        Some(Pattern::dense_lower(self.n))
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        obj_factor: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> EvalResult {
        self.hess.fill(0.0);
        self.add_hessian(usize::MAX, x, obj_factor);
        for (i, &l) in lambda.iter().enumerate() {
            self.add_hessian(i, x, l);
        }
        let n = self.n;
        let mut k = 0;
        for i in 0..n {
            for j in 0..=i {
                values[k] = self.hess[i * n + j];
                k += 1;
            }
        }
        Ok(())
    }
}
