//! Point sets in the unit cube for quasi-Monte Carlo and Monte Carlo.
//!
//! - **Halton**: point `i ≥ 1` has coordinates `φ_{p_d}(i)`, the radical inverse of `i` in the
//!   `d`-th prime base (`i = Σ a_k p^k ↦ Σ a_k p^{−k−1}`). Index 0 (the origin) is skipped.
//! - **Sobol**: point `i ≥ 1` (the origin skipped) has coordinate `x_d(i) = ⊕_{k: bit k of i} v_{d,k} / 2³²`
//!   (bitwise XOR of direction numbers; this is the original order — the Gray-code order of
//!   Antonov–Saleev gives the same first `2^m` points). Direction numbers
//!   `v_{d,k} = m_{d,k} 2^{32−k}` from the primitive polynomial of degree `s` with coefficients
//!   `a` and initial `m_{d,1..s}` of Joe & Kuo (new-joe-kuo-6.21201, dimensions 2–8;
//!   dimension 1 is the van der Corput sequence), extended by
//!   `m_k = 2a₁m_{k−1} ⊕ 4a₂m_{k−2} ⊕ … ⊕ 2^{s−1}a_{s−1}m_{k−s+1} ⊕ 2^s m_{k−s} ⊕ m_{k−s}`.
//!   The points `0 … 2^m − 1` form a `(t, m, d)`-net: each one-dimensional
//!   projection hits each interval `[k 2^{−m}, (k+1) 2^{−m})` exactly once.
//! - **Monte Carlo**: xoshiro256** seeded through splitmix64; `u = ⌊x / 2¹¹⌋ 2^{−53}`.
//!
//! QMC error for smooth integrands decays like `N^{−1} (log N)^d`, MC like `N^{−1/2}`.

/// First primes (Halton bases): up to 16 dimensions.
const PRIMES: [u64; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];

/// Largest dimension the Halton sequence supports here.
pub(crate) const HALTON_MAX_DIM: usize = PRIMES.len();

/// Radical inverse of `i` in base `b`.
pub(crate) fn radical_inverse(mut i: u64, b: u64) -> f64 {
    let inv = 1.0 / b as f64;
    let mut f = inv;
    let mut x = 0.0;
    while i > 0 {
        x += f * (i % b) as f64;
        i /= b;
        f *= inv;
    }
    x
}

/// The first `n` Halton points (from index 1) in `[0, 1)^dim`.
pub(crate) fn halton(n: usize, dim: usize) -> Vec<Vec<f64>> {
    assert!(
        dim <= HALTON_MAX_DIM,
        "Halton supports {HALTON_MAX_DIM} dimensions"
    );
    (1..=n as u64)
        .map(|i| {
            PRIMES[..dim]
                .iter()
                .map(|&p| radical_inverse(i, p))
                .collect()
        })
        .collect()
}

/// `(s, a, m₁…m_s)` of Joe & Kuo for dimensions 2–8.
const SOBOL_POLY: [(u32, u32, [u32; 5]); 7] = [
    (1, 0, [1, 0, 0, 0, 0]),
    (2, 1, [1, 3, 0, 0, 0]),
    (3, 1, [1, 3, 1, 0, 0]),
    (3, 2, [1, 1, 1, 0, 0]),
    (4, 1, [1, 1, 3, 3, 0]),
    (4, 4, [1, 3, 5, 13, 0]),
    (5, 2, [1, 1, 5, 5, 17]),
];

/// Largest dimension the Sobol sequence supports here.
pub(crate) const SOBOL_MAX_DIM: usize = SOBOL_POLY.len() + 1;

/// Direction numbers `v_{d,k}`, `k = 1..=32`, as 32-bit integers.
fn sobol_directions(d: usize) -> [u32; 32] {
    let mut v = [0u32; 32];
    if d == 0 {
        for k in 0..32 {
            v[k] = 1u32 << (31 - k);
        }
        return v;
    }
    let (s, a, m0) = SOBOL_POLY[d - 1];
    let s = s as usize;
    let mut m = [0u32; 33];
    m[1..=s].copy_from_slice(&m0[..s]);
    for k in (s + 1)..=32 {
        let mut x = m[k - s] ^ (m[k - s] << s);
        for j in 1..s {
            if (a >> (s - 1 - j)) & 1 == 1 {
                x ^= m[k - j] << j;
            }
        }
        m[k] = x;
    }
    for k in 1..=32 {
        v[k - 1] = m[k] << (32 - k);
    }
    v
}

/// The first `n` Sobol points after the origin (indices `1..=n`) in `(0, 1)^dim`. The origin
/// is skipped: mapped through the quantile functions it is the corner of all lower bounds,
/// which carries weight `1/n` but (almost) no probability, an `O(1/n)` bias with a large
/// constant.
pub(crate) fn sobol(n: usize, dim: usize) -> Vec<Vec<f64>> {
    assert!(
        dim <= SOBOL_MAX_DIM,
        "Sobol supports {SOBOL_MAX_DIM} dimensions"
    );
    assert!((n as u64) < 1u64 << 32);
    let dirs: Vec<[u32; 32]> = (0..dim).map(sobol_directions).collect();
    (1..=n as u64)
        .map(|i| {
            dirs.iter()
                .map(|v| {
                    let mut x = 0u32;
                    let mut bits = i;
                    let mut k = 0;
                    while bits > 0 {
                        if bits & 1 == 1 {
                            x ^= v[k];
                        }
                        bits >>= 1;
                        k += 1;
                    }
                    x as f64 / 4294967296.0
                })
                .collect()
        })
        .collect()
}

/// xoshiro256** (Blackman & Vigna), seeded by splitmix64.
#[derive(Debug, Clone)]
pub(crate) struct Rng {
    s: [u64; 4],
}

impl Rng {
    pub(crate) fn new(seed: u64) -> Self {
        let mut z = seed;
        let mut next = || {
            z = z.wrapping_add(0x9E3779B97F4A7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D049BB133111EB);
            x ^ (x >> 31)
        };
        Rng {
            s: [next(), next(), next(), next()],
        }
    }

    pub(crate) fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in `[0, 1)`.
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// `n` independent uniform points in `[0, 1)^dim`.
pub(crate) fn monte_carlo(n: usize, dim: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| (0..dim).map(|_| rng.uniform()).collect())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sobol_projections_are_nets() {
        let m = 10;
        // points 0 .. 2^m − 1: the origin and the first 2^m − 1 after it
        let mut pts = vec![vec![0.0; SOBOL_MAX_DIM]];
        pts.extend(sobol((1 << m) - 1, SOBOL_MAX_DIM));
        for d in 0..SOBOL_MAX_DIM {
            let mut hit = vec![0u32; 1 << m];
            for p in &pts {
                hit[(p[d] * (1 << m) as f64) as usize] += 1;
            }
            assert!(hit.iter().all(|&h| h == 1), "dimension {d}");
        }
        // and the first point after the origin is 1/2 in every dimension
        assert!(pts[1].iter().all(|&x| x == 0.5));
    }

    #[test]
    fn halton_radical_inverse() {
        assert_eq!(radical_inverse(6, 2), 0.375);
        assert!((radical_inverse(5, 3) - (2.0 / 3.0 + 1.0 / 9.0)).abs() < 1e-15);
    }

    #[test]
    fn rng_is_reproducible_and_uniform() {
        let a = monte_carlo(1000, 2, 7);
        assert_eq!(a, monte_carlo(1000, 2, 7));
        assert_ne!(a, monte_carlo(1000, 2, 8));
        let mean: f64 = a.iter().map(|p| p[0]).sum::<f64>() / 1000.0;
        assert!((mean - 0.5).abs() < 0.05);
    }
}
