//! A custom sparse NLP solved by Ipopt and by the built-in SQP: the hanging chain.
//!
//! A chain of `n` links of length `ℓ` hangs between `p₀ = (0, 0)` and `p_n = (a, 0)`, with
//! equal masses at its nodes. Its rest shape minimizes the potential energy over the interior
//! nodes `pᵢ = (xᵢ, yᵢ)`, `i = 1 … n−1`:
//!
//! ```text
//!   minimize    f(z) = Σᵢ yᵢ
//!   subject to  cₖ(z) = |pₖ − pₖ₋₁|² − ℓ² = 0,   k = 1 … n
//! ```
//!
//! Each constraint touches two nodes, so the Jacobian has at most four entries per row, and
//! the Hessian of the Lagrangian `Σₖ λₖ ∇²cₖ` is block tridiagonal: `2(λₖ + λₖ₊₁)` on the
//! diagonal and `−2λₖ` between `pₖ₋₁` and `pₖ` (the objective is linear).
//! Run: `cargo run --release --example custom_nlp`.

use dmoc::ipopt::IpoptSolver;
use dmoc::nlp::{EvalResult, Nlp, Pattern};
use dmoc::sqp::SqpSolver;
use dmoc::Error;

/// The chain: `n` links of length `link` between `(0, 0)` and `(span, 0)`.
struct Chain {
    n: usize,
    link: f64,
    span: f64,
}

impl Chain {
    /// Node `i` (`0 … n`) of the variables `z` (the ends are fixed).
    fn node(&self, z: &[f64], i: usize) -> [f64; 2] {
        match i {
            0 => [0.0, 0.0],
            i if i == self.n => [self.span, 0.0],
            i => [z[2 * (i - 1)], z[2 * (i - 1) + 1]],
        }
    }

    /// The variables `(x, y)` of node `i`, if it is an interior node.
    fn vars(&self, i: usize) -> Option<[usize; 2]> {
        (i > 0 && i < self.n).then(|| [2 * (i - 1), 2 * (i - 1) + 1])
    }
}

impl Nlp for Chain {
    fn num_variables(&self) -> usize {
        2 * (self.n - 1)
    }
    fn num_constraints(&self) -> usize {
        self.n
    }
    fn constraint_bounds(&self, lower: &mut [f64], upper: &mut [f64]) {
        lower.fill(0.0);
        upper.fill(0.0);
    }
    /// A parabola below the line between the ends.
    fn initial_point(&self, z: &mut [f64]) {
        for i in 1..self.n {
            let t = i as f64 / self.n as f64;
            z[2 * (i - 1)] = self.span * t;
            z[2 * (i - 1) + 1] = -2.0 * t * (1.0 - t);
        }
    }
    fn objective(&mut self, z: &[f64]) -> EvalResult<f64> {
        Ok(z.iter().skip(1).step_by(2).sum())
    }
    fn gradient(&mut self, _z: &[f64], grad: &mut [f64]) -> EvalResult {
        for (j, g) in grad.iter_mut().enumerate() {
            *g = if j % 2 == 1 { 1.0 } else { 0.0 };
        }
        Ok(())
    }
    fn constraints(&mut self, z: &[f64], c: &mut [f64]) -> EvalResult {
        for k in 1..=self.n {
            let (a, b) = (self.node(z, k - 1), self.node(z, k));
            c[k - 1] = (b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) - self.link * self.link;
        }
        Ok(())
    }
    /// Row `k − 1`: the variables of `pₖ₋₁`, then those of `pₖ` (interior nodes only).
    fn jacobian_structure(&self) -> Pattern {
        let mut p = Pattern::empty(self.n, self.num_variables());
        for k in 1..=self.n {
            for i in [k - 1, k] {
                if let Some(v) = self.vars(i) {
                    p.push(k - 1, v[0]);
                    p.push(k - 1, v[1]);
                }
            }
        }
        p
    }
    fn jacobian_values(&mut self, z: &[f64], values: &mut [f64]) -> EvalResult {
        let mut e = 0;
        for k in 1..=self.n {
            let (a, b) = (self.node(z, k - 1), self.node(z, k));
            let d = [b[0] - a[0], b[1] - a[1]];
            for (i, sign) in [(k - 1, -2.0), (k, 2.0)] {
                if self.vars(i).is_some() {
                    values[e] = sign * d[0];
                    values[e + 1] = sign * d[1];
                    e += 2;
                }
            }
        }
        Ok(())
    }
    /// Lower triangle: each variable's diagonal, then (for nodes `i ≥ 2`) the coupling of
    /// `xᵢ` with `xᵢ₋₁` and of `yᵢ` with `yᵢ₋₁`.
    fn hessian_structure(&self) -> Option<Pattern> {
        let mut p = Pattern::empty(self.num_variables(), self.num_variables());
        for j in 0..self.num_variables() {
            p.push(j, j);
        }
        for i in 2..self.n {
            let (prev, this) = (self.vars(i - 1)?, self.vars(i)?);
            p.push(this[0], prev[0]);
            p.push(this[1], prev[1]);
        }
        Some(p)
    }
    fn hessian_values(
        &mut self,
        _z: &[f64],
        _sigma: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) -> EvalResult {
        // node i (1 … n−1) is in the constraints k = i and k = i + 1
        for i in 1..self.n {
            let d = 2.0 * (lambda[i - 1] + lambda[i]);
            values[2 * (i - 1)] = d;
            values[2 * (i - 1) + 1] = d;
        }
        let mut e = self.num_variables();
        for i in 2..self.n {
            // the constraint k = i joins nodes i − 1 and i
            values[e] = -2.0 * lambda[i - 1];
            values[e + 1] = -2.0 * lambda[i - 1];
            e += 2;
        }
        Ok(())
    }
}

fn main() -> Result<(), Error> {
    let chain = || Chain {
        n: 40,
        link: 0.05,
        span: 1.5,
    };
    let ipopt = IpoptSolver::default().solve(&mut chain())?;
    let sqp = SqpSolver::default().solve(&mut chain())?;
    for (name, s) in [("Ipopt", &ipopt), ("SQP", &sqp)] {
        println!(
            "{name:5}: {}, f = {:.10}, {} iterations, violation {:.1e}, {:.1} ms",
            s.status,
            s.objective,
            s.iterations,
            s.constraint_violation,
            1e3 * s.time_s
        );
    }
    let dx = ipopt
        .x
        .iter()
        .zip(&sqp.x)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    println!("largest difference of the node positions: {dx:.1e} m");
    Ok(())
}
