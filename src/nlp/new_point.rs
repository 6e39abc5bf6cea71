//! [`NewPointTracker`]: the [`Nlp::new_x`] contract for callers that do not track points
//! themselves (the SQP solver, the derivative checker).
//!
//! Before every evaluation at `x` the tracker compares `x` with the point of the previous
//! evaluation (bit for bit) and calls the inner problem's `new_x(x)` when they differ, or on
//! the first evaluation. Ipopt does not need it: it passes its own `new_x` flag through.

use super::{EvalResult, Nlp, Pattern};

/// An [`Nlp`] that forwards everything to `inner` and calls `inner.new_x(x)` before the first
/// evaluation at each new point. Allocates once (the last point), at construction.
pub struct NewPointTracker<'a, P: Nlp + ?Sized> {
    inner: &'a mut P,
    last: Vec<f64>,
    valid: bool,
}

impl<'a, P: Nlp + ?Sized> NewPointTracker<'a, P> {
    pub fn new(inner: &'a mut P) -> Self {
        let n = inner.num_variables();
        NewPointTracker {
            inner,
            last: vec![0.0; n],
            valid: false,
        }
    }

    /// Tell the inner problem about `x` if it is a new point.
    fn visit(&mut self, x: &[f64]) -> EvalResult {
        let same = self.valid
            && self.last.len() == x.len()
            && self
                .last
                .iter()
                .zip(x)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        if !same {
            // No allocation when x has the problem's length n (the capacity reserved).
            self.last.clear();
            self.last.extend_from_slice(x);
            // A failed `new_x` leaves the point unvisited, so the next call retries it.
            self.valid = false;
            self.inner.new_x(x)?;
            self.valid = true;
        }
        Ok(())
    }
}

impl<P: Nlp + ?Sized> Nlp for NewPointTracker<'_, P> {
    fn num_variables(&self) -> usize {
        self.inner.num_variables()
    }
    fn num_constraints(&self) -> usize {
        self.inner.num_constraints()
    }
    fn variable_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        self.inner.variable_bounds(lower, upper)
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        self.inner.constraint_bounds(lower, upper)
    }
    fn initial_point(&self, x: &mut [f64]) {
        self.inner.initial_point(x)
    }
    /// The tracker decides itself when a point is new.
    fn new_x(&mut self, _x: &[f64]) -> EvalResult {
        Ok(())
    }
    fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
        self.visit(x)?;
        self.inner.objective(x)
    }
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]) -> EvalResult {
        self.visit(x)?;
        self.inner.gradient(x, grad)
    }
    fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
        self.visit(x)?;
        self.inner.constraints(x, g)
    }
    fn jacobian_structure(&self) -> Pattern {
        self.inner.jacobian_structure()
    }
    fn jacobian_values(&mut self, x: &[f64], values: &mut [f64]) -> EvalResult {
        self.visit(x)?;
        self.inner.jacobian_values(x, values)
    }
    fn hessian_structure(&self) -> Option<Pattern> {
        self.inner.hessian_structure()
    }
    fn hessian_values(
        &mut self,
        x: &[f64],
        obj_factor: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> EvalResult {
        self.visit(x)?;
        self.inner.hessian_values(x, obj_factor, lambda, values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Counts `new_x` calls and fails evaluations at any point but the last announced one.
    struct Strict {
        announced: Option<Vec<f64>>,
        new_x_calls: usize,
    }

    impl Nlp for Strict {
        fn num_variables(&self) -> usize {
            2
        }
        fn initial_point(&self, x: &mut [f64]) {
            x.fill(1.0);
        }
        fn new_x(&mut self, x: &[f64]) -> EvalResult {
            self.new_x_calls += 1;
            self.announced = Some(x.to_vec());
            Ok(())
        }
        fn objective(&mut self, x: &[f64]) -> EvalResult<f64> {
            assert_eq!(self.announced.as_deref(), Some(x), "x was not announced");
            Ok(x[0] * x[0] + x[1] * x[1])
        }
        fn gradient(&mut self, x: &[f64], g: &mut [f64]) -> EvalResult {
            assert_eq!(self.announced.as_deref(), Some(x), "x was not announced");
            g.copy_from_slice(&[2.0 * x[0], 2.0 * x[1]]);
            Ok(())
        }
    }

    #[test]
    fn announces_each_new_point_once() {
        let mut p = Strict {
            announced: None,
            new_x_calls: 0,
        };
        let mut t = NewPointTracker::new(&mut p);
        let mut g = [0.0; 2];
        t.objective(&[1.0, 2.0]).unwrap();
        t.gradient(&[1.0, 2.0], &mut g).unwrap();
        t.objective(&[1.0, 3.0]).unwrap();
        t.objective(&[1.0, 2.0]).unwrap();
        t.gradient(&[1.0, 2.0], &mut g).unwrap();
        // -0.0 and 0.0 are different points for a cache keyed on the bits of x.
        t.objective(&[0.0, 0.0]).unwrap();
        t.objective(&[-0.0, 0.0]).unwrap();
        assert_eq!(p.new_x_calls, 5);
    }
}
