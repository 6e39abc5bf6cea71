//! One-dimensional Gauss rules for each component's own density, and its distribution
//! function (for quasi-Monte Carlo and Monte Carlo by inversion).
//!
//! **Gauss rule of a density.** For a probability density `ρ` on `[a, b]` the monic orthogonal
//! polynomials satisfy the three-term recurrence
//!
//! ```text
//!   π₋₁ = 0,  π₀ = 1,  π_{k+1}(t) = (t − α_k) π_k(t) − β_k π_{k−1}(t)
//!   α_k = ⟨t π_k, π_k⟩ / ⟨π_k, π_k⟩,   β_k = ⟨π_k, π_k⟩ / ⟨π_{k−1}, π_{k−1}⟩,   ⟨f, g⟩ = ∫ f g ρ
//! ```
//!
//! and the `n`-point Gauss rule (exact for polynomials of degree `≤ 2n − 1`) is the
//! Golub–Welsch eigen-decomposition of the Jacobi matrix `J = tridiag(√β_k, α_k, √β_k)`
//! (`n × n`): the nodes are its eigenvalues, the weights `β₀ v₀²` with `v₀` the first component
//! of each unit eigenvector (`β₀ = ∫ρ = 1`).
//!
//! - Uniform density: Gauss–Legendre, `α_k = 0`, `β_k = k² / (4k² − 1)` on `[−1, 1]`, mapped.
//! - Truncated normal: the recurrence coefficients come from the *discretized Stieltjes
//!   procedure* (Gautschi): the inner product is replaced by a composite Gauss–Legendre rule
//!   (20 nodes per panel, panels at most `σ/2` wide, at least 8) applied to `f g ρ` — exact to
//!   rounding for the polynomials times the (entire) Gaussian density at the degrees used
//!   here — and `α_k, β_k` are computed by running the recurrence on the discrete nodes. This
//!   avoids the ill-conditioned moment (Hankel) route. Everything runs in the standardized
//!   variable `t = (x − c)/h ∈ [−1, 1]` (`c`, `h` centre and half width of the bounds).
//!
//! **Distribution function.** `F(x) = ∫_a^x ρ / ∫_a^b ρ` by the same composite Gauss–Legendre
//! rule; the quantile `F⁻¹(u)` by safeguarded Newton (`F' = ρ/Z`) from a 257-point table,
//! with the increments of `F` integrated incrementally.

use nalgebra::{DMatrix, SymmetricEigen};

use super::distribution::Distribution;

/// Gauss nodes and weights of a symmetric tridiagonal Jacobi matrix (Golub–Welsch).
/// `alpha` has `n` entries, `beta` `n` entries with `beta[0]` the total mass.
pub(crate) fn golub_welsch(alpha: &[f64], beta: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = alpha.len();
    let mut j = DMatrix::<f64>::zeros(n, n);
    for k in 0..n {
        j[(k, k)] = alpha[k];
        if k + 1 < n {
            let off = beta[k + 1].sqrt();
            j[(k, k + 1)] = off;
            j[(k + 1, k)] = off;
        }
    }
    let eig = SymmetricEigen::new(j);
    let mut pairs: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let v0 = eig.eigenvectors[(0, k)];
            (eig.eigenvalues[k], beta[0] * v0 * v0)
        })
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    pairs.into_iter().unzip()
}

/// `n`-point Gauss–Legendre rule on `[−1, 1]` (weights sum to 2).
pub(crate) fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    assert!(n >= 1);
    let alpha = vec![0.0; n];
    let beta: Vec<f64> = (0..n)
        .map(|k| {
            if k == 0 {
                2.0
            } else {
                let k = k as f64;
                k * k / (4.0 * k * k - 1.0)
            }
        })
        .collect();
    let (mut x, w) = golub_welsch(&alpha, &beta);
    // symmetrize (the eigen-solver leaves rounding asymmetry), centre exactly zero
    for i in 0..n / 2 {
        let a = 0.5 * (x[n - 1 - i] - x[i]);
        x[i] = -a;
        x[n - 1 - i] = a;
    }
    if n % 2 == 1 {
        x[n / 2] = 0.0;
    }
    (x, w)
}

const PANEL_NODES: usize = 20;

/// Composite Gauss–Legendre discretization of `ρ` on `[lo, up]`: nodes and weights `wᵢρ(xᵢ)`.
fn discretize(d: &Distribution, lo: f64, up: f64) -> (Vec<f64>, Vec<f64>) {
    let panels = panel_count(d, up - lo);
    let (gx, gw) = gauss_legendre(PANEL_NODES);
    let width = (up - lo) / panels as f64;
    let mut xs = Vec::with_capacity(panels * PANEL_NODES);
    let mut ws = Vec::with_capacity(panels * PANEL_NODES);
    for p in 0..panels {
        let a = lo + width * p as f64;
        for (t, w) in gx.iter().zip(&gw) {
            let x = a + 0.5 * width * (t + 1.0);
            xs.push(x);
            ws.push(0.5 * width * w * d.density(x));
        }
    }
    (xs, ws)
}

fn panel_count(d: &Distribution, width: f64) -> usize {
    match *d {
        Distribution::TruncatedNormal { sigma, .. } => {
            ((width / (0.5 * sigma)).ceil() as usize).clamp(8, 100_000)
        }
        Distribution::Uniform { .. } => 1,
    }
}

/// `∫_a^b ρ` (unnormalized density) by composite Gauss–Legendre.
fn integral(d: &Distribution, gl: &(Vec<f64>, Vec<f64>), a: f64, b: f64) -> f64 {
    if a == b {
        return 0.0;
    }
    let panels = match *d {
        Distribution::TruncatedNormal { sigma, .. } => {
            (((b - a).abs() / (0.5 * sigma)).ceil() as usize).max(1)
        }
        Distribution::Uniform { .. } => 1,
    };
    let width = (b - a) / panels as f64;
    let mut s = 0.0;
    for p in 0..panels {
        let lo = a + width * p as f64;
        for (t, w) in gl.0.iter().zip(&gl.1) {
            s += 0.5 * width * w * d.density(lo + 0.5 * width * (t + 1.0));
        }
    }
    s
}

/// Three-term recurrence coefficients `(α_k, β_k)`, `k < n`, of the density of `d` in the
/// standardized variable `t = (x − c)/h` (discretized Stieltjes procedure; `β₀ = 1`).
pub(crate) fn recurrence(d: &Distribution, n: usize) -> (Vec<f64>, Vec<f64>) {
    let (lo, up) = d.bounds();
    let (c, h) = (0.5 * (lo + up), 0.5 * (up - lo));
    let (xs, mut ws) = discretize(d, lo, up);
    let total: f64 = ws.iter().sum();
    for w in &mut ws {
        *w /= total;
    }
    let ts: Vec<f64> = xs.iter().map(|x| (x - c) / h).collect();
    let mut prev = vec![0.0; ts.len()];
    let mut cur = vec![1.0; ts.len()];
    let mut alpha = Vec::with_capacity(n);
    let mut beta = Vec::with_capacity(n);
    let mut norm_prev = 1.0;
    for k in 0..n {
        let norm: f64 = cur.iter().zip(&ws).map(|(p, w)| p * p * w).sum();
        let a: f64 = cur
            .iter()
            .zip(&ws)
            .zip(&ts)
            .map(|((p, w), t)| t * p * p * w)
            .sum::<f64>()
            / norm;
        let b = if k == 0 { 1.0 } else { norm / norm_prev };
        alpha.push(a);
        beta.push(b);
        for i in 0..ts.len() {
            let next = (ts[i] - a) * cur[i] - if k == 0 { 0.0 } else { b * prev[i] };
            prev[i] = cur[i];
            cur[i] = next;
        }
        norm_prev = norm;
    }
    (alpha, beta)
}

/// The `n`-point Gauss rule of the density of `d` (nodes in `x`, weights summing to one).
pub(crate) fn gauss_rule(d: &Distribution, n: usize) -> (Vec<f64>, Vec<f64>) {
    assert!(n >= 1);
    let (lo, up) = d.bounds();
    let (c, h) = (0.5 * (lo + up), 0.5 * (up - lo));
    let (t, w) = match *d {
        Distribution::Uniform { .. } => {
            let (t, w) = gauss_legendre(n);
            (t, w.into_iter().map(|w| 0.5 * w).collect())
        }
        Distribution::TruncatedNormal { mean, .. } => {
            let (a, b) = recurrence(d, n);
            let (mut t, mut w) = golub_welsch(&a, &b);
            if (mean - c).abs() <= 1e-14 * h {
                // symmetric density: symmetric rule with the centre exactly at `c`
                for i in 0..n / 2 {
                    let (ti, wi) = (0.5 * (t[n - 1 - i] - t[i]), 0.5 * (w[i] + w[n - 1 - i]));
                    t[i] = -ti;
                    t[n - 1 - i] = ti;
                    w[i] = wi;
                    w[n - 1 - i] = wi;
                }
                if n % 2 == 1 {
                    t[n / 2] = 0.0;
                }
            }
            (t, w)
        }
    };
    let s: f64 = w.iter().sum();
    (
        t.iter().map(|t| c + h * t).collect(),
        w.iter().map(|w| w / s).collect(),
    )
}

/// Distribution function and quantiles of one component.
#[derive(Debug, Clone)]
pub(crate) struct Quantile {
    dist: Distribution,
    gl: (Vec<f64>, Vec<f64>),
    /// Total mass `Z = ∫_a^b ρ` of the unnormalized density.
    z: f64,
    /// Table `(xᵢ, F(xᵢ))`, equidistant in `x`.
    table: Vec<(f64, f64)>,
}

impl Quantile {
    pub(crate) fn new(dist: Distribution) -> Self {
        let gl = gauss_legendre(PANEL_NODES);
        let (lo, up) = dist.bounds();
        let n = 256;
        let mut table = Vec::with_capacity(n + 1);
        let mut acc = 0.0;
        let mut x_prev = lo;
        for i in 0..=n {
            let x = if i == n {
                up
            } else {
                lo + (up - lo) * i as f64 / n as f64
            };
            acc += integral(&dist, &gl, x_prev, x);
            table.push((x, acc));
            x_prev = x;
        }
        let z = acc;
        for e in &mut table {
            e.1 /= z;
        }
        table[n].1 = 1.0;
        Quantile { dist, gl, z, table }
    }

    /// `F(x)` (the tests' check of [`Self::quantile`]).
    #[cfg(test)]
    fn cdf(&self, x: f64) -> f64 {
        let (lo, up) = self.dist.bounds();
        if x <= lo {
            return 0.0;
        }
        if x >= up {
            return 1.0;
        }
        let n = self.table.len() - 1;
        let i = (((x - lo) / (up - lo) * n as f64) as usize).min(n - 1);
        let (xi, fi) = self.table[i];
        fi + integral(&self.dist, &self.gl, xi, x) / self.z
    }

    /// `F⁻¹(u)` for `u ∈ [0, 1]`.
    pub(crate) fn quantile(&self, u: f64) -> f64 {
        let (lo, up) = self.dist.bounds();
        if !(u > 0.0) {
            return lo;
        }
        if u >= 1.0 {
            return up;
        }
        // bracket from the table
        let k = self
            .table
            .partition_point(|e| e.1 <= u)
            .clamp(1, self.table.len() - 1);
        let (mut a, fa) = self.table[k - 1];
        let (mut b, fb) = self.table[k];
        // start by linear interpolation, then safeguarded Newton
        let mut x = a + (b - a) * ((u - fa) / (fb - fa)).clamp(0.0, 1.0);
        let mut fx = fa + integral(&self.dist, &self.gl, a, x) / self.z;
        for _ in 0..60 {
            let r = fx - u;
            if r > 0.0 {
                b = x;
            } else {
                a = x;
            }
            let dens = self.dist.density(x) / self.z;
            let mut next = x - r / dens;
            if !(next > a && next < b) {
                next = 0.5 * (a + b);
            }
            if (next - x).abs() <= 4.0 * f64::EPSILON * x.abs().max(1e-300) {
                return next;
            }
            fx += integral(&self.dist, &self.gl, x, next) / self.z;
            x = next;
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_matches_the_known_three_point_rule() {
        let (x, w) = gauss_legendre(3);
        let r = (0.6f64).sqrt();
        assert!((x[0] + r).abs() < 1e-15 && x[1] == 0.0 && (x[2] - r).abs() < 1e-15);
        assert!((w[0] - 5.0 / 9.0).abs() < 1e-14 && (w[1] - 8.0 / 9.0).abs() < 1e-14);
    }

    #[test]
    fn quantile_inverts_the_distribution_function() {
        let d = Distribution::TruncatedNormal {
            mean: 1.0,
            sigma: 0.001,
            lower: 0.997,
            upper: 1.005,
        };
        let q = Quantile::new(d);
        for &u in &[1e-9, 0.01, 0.3, 0.5, 0.77, 0.999999] {
            let x = q.quantile(u);
            assert!((q.cdf(x) - u).abs() < 1e-12, "u {u}: F(x) {}", q.cdf(x));
        }
        // the median of an asymmetric cut lies right of the mean
        assert!(q.quantile(0.5) > 1.0);
    }
}
