//! Limited-memory damped BFGS for the sparse path: the QP Hessian as a diagonal plus a
//! low-rank matrix, never an `n × n` array.
//!
//! From the last `k ≤ memory` pairs `(sᵢ, rᵢ)` (oldest first) and `σ > 0`, the matrix is the
//! BFGS recursion started at `B₀ = σI`, written out ("unrolled", Nocedal & Wright §7.2):
//!
//! ```text
//!     B = σI + Σᵢ (aᵢaᵢᵀ − bᵢbᵢᵀ),   aᵢ = rᵢ / √(sᵢᵀrᵢ),   bᵢ = Bᵢsᵢ / √(sᵢᵀBᵢsᵢ),
//!     Bᵢ = σI + Σ_{j<i} (aⱼaⱼᵀ − bⱼbⱼᵀ)          (B after the first i pairs)
//! ```
//!
//! so `B = σI + G E Gᵀ` with the `2k` columns `G = [a₁ b₁ … a_k b_k]` and the signs `E =
//! diag(+1, −1, …)`: the interior-point QP factors the sparse KKT matrix with `σI` and adds
//! `G E Gᵀ` by Sherman–Morrison–Woodbury ([`super::ipqp`]). Each new pair is damped as in
//! the dense method ([`super::bfgs`], Powell): with `y = ∇ₓL(x₊, λ₊) − ∇ₓL(x, λ₊)` and the
//! current `B`,
//!
//! ```text
//!     r = θy + (1 − θ)Bs,   θ = 1 if sᵀy ≥ 0.2 sᵀBs,  else θ = 0.8 sᵀBs / (sᵀBs − sᵀy),
//! ```
//!
//! so `sᵀr ≥ 0.2 sᵀBs > 0`: every pair has positive curvature and `B` stays positive definite
//! whatever the Lagrangian's curvature. The scale is `σ = rᵀr / sᵀr` of the newest pair
//! (eq. 7.20 there), `σ = 1` before the first pair. When the memory is full the oldest pair
//! is dropped and the columns are recomputed (`O(k²n)` per update, `O(kn)` per product).

use super::bfgs::{BfgsUpdate, QuasiNewton};
use super::qp::dot;

/// The limited-memory matrix with its work vectors (all allocated in [`LimitedBfgs::new`]).
#[derive(Debug, Clone)]
pub struct LimitedBfgs {
    n: usize,
    memory: usize,
    /// Pairs in a ring: slot `(first + i) % memory` holds the i-th oldest.
    s: Vec<f64>,
    r: Vec<f64>,
    first: usize,
    pairs: usize,
    sigma: f64,
    /// Columns `a₁, b₁, …` (n each) of the pairs in use, and their signs.
    cols: Vec<f64>,
    signs: Vec<f64>,
    rank: usize,
    bs: Vec<f64>,
    coef: Vec<f64>,
    updates: usize,
}

impl LimitedBfgs {
    /// `memory ≥ 1` pairs for `n` variables.
    pub fn new(n: usize, memory: usize) -> Self {
        let memory = memory.max(1);
        LimitedBfgs {
            n,
            memory,
            s: vec![0.0; memory * n],
            r: vec![0.0; memory * n],
            first: 0,
            pairs: 0,
            sigma: 1.0,
            cols: vec![0.0; 2 * memory * n],
            signs: vec![0.0; 2 * memory],
            rank: 0,
            bs: vec![0.0; n],
            coef: vec![0.0; 2 * memory],
            updates: 0,
        }
    }

    /// Largest number of low-rank columns (`2·memory`).
    pub fn max_rank(&self) -> usize {
        2 * self.memory
    }

    /// The diagonal `σ`.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// Columns `G` (column-major, `n` rows, [`LimitedBfgs::signs`]`.len()` columns).
    pub fn columns(&self) -> &[f64] {
        &self.cols[..self.rank * self.n]
    }

    /// Signs `E` of the columns (`+1` for `aᵢ`, `−1` for `bᵢ`).
    pub fn signs(&self) -> &[f64] {
        &self.signs[..self.rank]
    }

    /// `out = B x`.
    pub fn apply(&mut self, x: &[f64], out: &mut [f64]) {
        let n = self.n;
        for l in 0..self.rank {
            self.coef[l] = self.signs[l] * dot(&self.cols[l * n..(l + 1) * n], x);
        }
        for j in 0..n {
            out[j] = self.sigma * x[j];
        }
        for l in 0..self.rank {
            let c = self.coef[l];
            if c != 0.0 {
                for (o, g) in out.iter_mut().zip(&self.cols[l * n..(l + 1) * n]) {
                    *o += c * g;
                }
            }
        }
    }

    /// Recompute the columns from the stored pairs and `σ`.
    fn rebuild(&mut self) {
        let n = self.n;
        self.rank = 0;
        for i in 0..self.pairs {
            let slot = (self.first + i) % self.memory;
            let (s, r) = (
                &self.s[slot * n..(slot + 1) * n],
                &self.r[slot * n..(slot + 1) * n],
            );
            // Bᵢsᵢ from the columns so far
            for l in 0..self.rank {
                self.coef[l] = self.signs[l] * dot(&self.cols[l * n..(l + 1) * n], s);
            }
            for j in 0..n {
                self.bs[j] = self.sigma * s[j];
            }
            for l in 0..self.rank {
                let c = self.coef[l];
                for (b, g) in self.bs.iter_mut().zip(&self.cols[l * n..(l + 1) * n]) {
                    *b += c * g;
                }
            }
            let sbs = dot(s, &self.bs);
            let sr = dot(s, r);
            if !(sbs > 0.0 && sr > 0.0 && sbs.is_finite() && sr.is_finite()) {
                continue; // numerically lost curvature: leave the pair out
            }
            let (ca, cb) = (1.0 / sr.sqrt(), 1.0 / sbs.sqrt());
            let k = self.rank;
            for j in 0..n {
                self.cols[k * n + j] = ca * r[j];
                self.cols[(k + 1) * n + j] = cb * self.bs[j];
            }
            self.signs[k] = 1.0;
            self.signs[k + 1] = -1.0;
            self.rank += 2;
        }
    }
}

impl QuasiNewton for LimitedBfgs {
    fn update(&mut self, s: &[f64], y: &[f64]) -> BfgsUpdate {
        let n = self.n;
        let ss = dot(s, s);
        let mut bs = std::mem::take(&mut self.bs);
        self.apply(s, &mut bs);
        let sbs = dot(s, &bs);
        if !(sbs > 1e-16 * ss.max(f64::MIN_POSITIVE)) || ss == 0.0 || !sbs.is_finite() {
            self.bs = bs;
            return BfgsUpdate::Skipped;
        }
        let sy = dot(s, y);
        let theta = if sy >= 0.2 * sbs {
            1.0
        } else {
            0.8 * sbs / (sbs - sy)
        };
        let slot = if self.pairs < self.memory {
            self.pairs += 1;
            (self.first + self.pairs - 1) % self.memory
        } else {
            let slot = self.first;
            self.first = (self.first + 1) % self.memory;
            slot
        };
        for j in 0..n {
            self.s[slot * n + j] = s[j];
            self.r[slot * n + j] = theta * y[j] + (1.0 - theta) * bs[j];
        }
        self.bs = bs;
        let r = &self.r[slot * n..(slot + 1) * n];
        let (rr, sr) = (dot(r, r), dot(s, r));
        let sigma = rr / sr;
        if sigma > 0.0 && sigma.is_finite() {
            self.sigma = sigma;
        }
        self.rebuild();
        self.updates += 1;
        BfgsUpdate::Updated { theta }
    }

    fn reset(&mut self) {
        self.pairs = 0;
        self.first = 0;
        self.rank = 0;
        self.sigma = 1.0;
        self.updates = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense_of(b: &mut LimitedBfgs, n: usize) -> Vec<f64> {
        let mut out = vec![0.0; n * n];
        let mut e = vec![0.0; n];
        let mut col = vec![0.0; n];
        for j in 0..n {
            e.fill(0.0);
            e[j] = 1.0;
            b.apply(&e, &mut col);
            for i in 0..n {
                out[i * n + j] = col[i];
            }
        }
        out
    }

    #[test]
    fn is_the_bfgs_recursion_from_sigma_i_and_stays_positive_definite() {
        let n = 4;
        let pairs: [([f64; 4], [f64; 4]); 3] = [
            ([1.0, 0.5, 0.0, -0.2], [2.0, 0.7, 0.1, -0.3]),
            ([0.0, 1.0, 0.3, 0.0], [0.1, -0.5, 0.2, 0.0]), // negative curvature: damped
            ([0.2, -0.1, 1.0, 0.4], [0.5, 0.0, 1.5, 0.6]),
        ];
        let mut lim = LimitedBfgs::new(n, 5);
        for (k, (s, y)) in pairs.iter().enumerate() {
            let u = lim.update(s, y);
            if k == 1 {
                assert!(
                    matches!(u, BfgsUpdate::Updated { theta } if theta < 1.0),
                    "{u:?}"
                );
            }
        }
        // B₀ = σI, then plain BFGS with the stored (damped) pairs, as dense matrices
        let mut dense = nalgebra::DMatrix::<f64>::identity(n, n) * lim.sigma();
        for slot in 0..lim.pairs {
            let s = nalgebra::DVector::from_column_slice(&lim.s[slot * n..(slot + 1) * n]);
            let r = nalgebra::DVector::from_column_slice(&lim.r[slot * n..(slot + 1) * n]);
            let bs = &dense * &s;
            let sbs = s.dot(&bs);
            dense += &r * r.transpose() / s.dot(&r) - &bs * bs.transpose() / sbs;
        }
        let b = dense_of(&mut lim, n);
        for i in 0..n {
            for j in 0..n {
                assert!(
                    (b[i * n + j] - dense[(i, j)]).abs() <= 1e-12 * dense.amax(),
                    "({i}, {j}): {} vs {}",
                    b[i * n + j],
                    dense[(i, j)]
                );
            }
        }
        let m = nalgebra::DMatrix::from_row_slice(n, n, &b);
        assert!(m.cholesky().is_some(), "not positive definite");
        // secant condition of the newest pair
        let (s, _) = pairs[2];
        let mut bs = vec![0.0; n];
        lim.apply(&s, &mut bs);
        let r = &lim.r[2 * n..3 * n];
        for j in 0..n {
            assert!((bs[j] - r[j]).abs() <= 1e-12 * r[j].abs().max(1.0));
        }
    }

    #[test]
    fn memory_drops_the_oldest_pair_and_reset_returns_to_identity() {
        let n = 3;
        let mut b = LimitedBfgs::new(n, 2);
        for k in 0..5 {
            let s = [1.0, k as f64 * 0.1, 0.5];
            let y = [2.0, 0.3, 1.0 + k as f64];
            assert!(matches!(b.update(&s, &y), BfgsUpdate::Updated { .. }));
            assert!(b.signs().len() <= 4);
        }
        assert_eq!(b.updates, 5);
        assert_eq!(b.columns().len(), 4 * n);
        // the newest pair's secant condition holds
        let (s, y) = ([1.0, 0.4, 0.5], [2.0, 0.3, 5.0]);
        let mut bs = vec![0.0; n];
        b.apply(&s, &mut bs);
        for j in 0..n {
            assert!((bs[j] - y[j]).abs() <= 1e-12 * y[j].abs().max(1.0));
        }
        assert_eq!(b.update(&[0.0; 3], &[1.0; 3]), BfgsUpdate::Skipped);
        b.reset();
        b.apply(&s, &mut bs);
        assert_eq!(bs, s);
    }
}
