//! Lanes: `LANES = 4` numbers side by side (`L4 = [f64; 4]`), the unit of the vectorized
//! sample sweeps (structure of arrays: one `L4` per quantity, lane `l` belongs to sample `l`
//! of a chunk). The element-wise loops over `[f64; 4]` are left to the compiler's
//! autovectorizer (two SSE2 registers on the baseline x86-64 target, one AVX register where
//! enabled); no dependency, no `unsafe`.
//!
//! # sin and cos
//!
//! [`sin_cos`] is a lane-wise polynomial, written here so that the four lanes run without a
//! libm call each:
//!
//! ```text
//!   n = round(x · 2/π),   r = ((x − n P₁) − n P₂) − n P₃      (Cody–Waite, |r| ≤ π/4 + tiny)
//!   P₁ + P₂ + P₃ = π/2 to 2⁻¹²⁴ (P₁, P₂ of 33 bits: n Pᵢ is exact for |n| < 2²⁰)
//!   S(r) = r + r³ Σ_{k=1..8} (−1)ᵏ r^{2k−2}/(2k+1)!        (Taylor to r¹⁷)
//!   C(r) = 1 − r²/2 + r⁴ Σ_{k=2..9} (−1)ᵏ r^{2k−4}/(2k)!    (Taylor to r¹⁸)
//!   (sin x, cos x) = (S, C), (C, −S), (−S, −C), (−C, S)  for n mod 4 = 0, 1, 2, 3
//! ```
//!
//! The truncation errors on `|r| ≤ π/4` are below `(π/4)¹⁹/19! < 10⁻¹⁹` and
//! `(π/4)²⁰/20! < 10⁻²⁰`, so the error is the rounding of the Horner sums: within 2 ulp of
//! the correctly rounded value, and within 2 ulp of libm's (tested on 10⁶ points of
//! `[−100, 100]`). A lane outside `|x| ≤ 10⁵` (or not finite) takes libm's `sin_cos`.
//!
//! Near a point where they are known (a Newton correction away), [`sin_cos_near`] takes them
//! by the angle-addition formulas instead, with `d = x − x₀`, `|d| ≤ 2⁻⁶`:
//!
//! ```text
//!   sin x = s₀ + (s₀ (cos d − 1) + c₀ sin d),   cos x = c₀ + (c₀ (cos d − 1) − s₀ sin d)
//!   sin d = d − d³/3! + d⁵/5! − d⁷/7!,   cos d − 1 = −d²/2! + d⁴/4! − d⁶/6!
//! ```
//!
//! (truncation below `2⁻⁵⁴/9! < 2·10⁻²²` and `2⁻⁴⁸/8! < 10⁻¹⁹`): about a third of the
//! arithmetic of [`sin_cos`], within a few ulp of libm after a few such steps (tested).

/// Lanes per vectorized sweep.
pub const LANES: usize = 4;

/// One quantity for each of the lanes.
pub type L4 = [f64; LANES];

/// `[v; LANES]`.
#[inline(always)]
pub fn splat(v: f64) -> L4 {
    [v; LANES]
}

/// `f` applied lane by lane.
#[inline(always)]
pub fn map(a: L4, f: impl Fn(f64) -> f64) -> L4 {
    [f(a[0]), f(a[1]), f(a[2]), f(a[3])]
}

/// `f` applied lane by lane to two arguments.
#[inline(always)]
pub fn zip(a: L4, b: L4, f: impl Fn(f64, f64) -> f64) -> L4 {
    [f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])]
}

/// `a + b`.
#[inline(always)]
pub fn add(a: L4, b: L4) -> L4 {
    zip(a, b, |x, y| x + y)
}

/// `a − b`.
#[inline(always)]
pub fn sub(a: L4, b: L4) -> L4 {
    zip(a, b, |x, y| x - y)
}

/// `a · b`.
#[inline(always)]
pub fn mul(a: L4, b: L4) -> L4 {
    zip(a, b, |x, y| x * y)
}

/// `s · a` for a scalar `s`.
#[inline(always)]
pub fn scale(s: f64, a: L4) -> L4 {
    map(a, |x| s * x)
}

/// Largest lane of `|a|`, lane-wise maximum with `m`.
#[inline(always)]
pub fn max_abs(m: L4, a: L4) -> L4 {
    zip(m, a, |x, y| x.max(y.abs()))
}

const P1: f64 = 1.5707963267341256;
const P2: f64 = 6.077100506303966e-11;
const P3: f64 = 2.0222662487959506e-21;
/// `1.5 · 2⁵²`: adding and subtracting it rounds to the nearest integer (ties to even).
const ROUND: f64 = 6755399441055744.0;
/// Lanes beyond this magnitude take libm.
const REDUCE_LIMIT: f64 = 1e5;

/// `(−1)ᵏ/(2k+1)!`, `k = 1..8`, highest first.
const SIN_C: [f64; 8] = [
    2.8114572543455206e-15,
    -7.647163731819816e-13,
    1.6059043836821613e-10,
    -2.505210838544172e-08,
    2.7557319223985893e-06,
    -0.0001984126984126984,
    0.008333333333333333,
    -0.16666666666666666,
];

/// `(−1)ᵏ/(2k)!`, `k = 2..9`, highest first.
const COS_C: [f64; 8] = [
    -1.5619206968586225e-16,
    4.779477332387385e-14,
    -1.1470745597729725e-11,
    2.08767569878681e-09,
    -2.755731922398589e-07,
    2.48015873015873e-05,
    -0.001388888888888889,
    0.041666666666666664,
];

/// `(sin x, cos x)` lane by lane (see the module docs for the method and its accuracy).
/// Branch-free apart from the libm fallback: the quadrant is read from the low bits of
/// `x·2/π + 1.5·2⁵²` (whose mantissa holds `n` in two's complement), and the swap and the
/// signs are bit masks.
#[inline(always)]
pub fn sin_cos(x: L4) -> (L4, L4) {
    let t = map(x, |v| v * std::f64::consts::FRAC_2_PI + ROUND);
    let n = map(t, |t| t - ROUND);
    let r = zip(x, n, |v, k| ((v - k * P1) - k * P2) - k * P3);
    let z = mul(r, r);
    let mut ps = splat(SIN_C[0]);
    let mut pc = splat(COS_C[0]);
    for i in 1..8 {
        ps = zip(ps, z, |p, z| p * z + SIN_C[i]);
        pc = zip(pc, z, |p, z| p * z + COS_C[i]);
    }
    let mut s = [0.0; LANES];
    let mut c = [0.0; LANES];
    for l in 0..LANES {
        let (r, z) = (r[l], z[l]);
        let sv = (r + r * z * ps[l]).to_bits();
        let cv = ((1.0 - 0.5 * z) + z * z * pc[l]).to_bits();
        let q = t[l].to_bits();
        let swap = (q & 1).wrapping_neg();
        let (a, b) = ((sv & !swap) | (cv & swap), (cv & !swap) | (sv & swap));
        // sin negated in quadrants 2, 3; cos in quadrants 1, 2
        s[l] = f64::from_bits(a ^ ((q & 2) << 62));
        c[l] = f64::from_bits(b ^ (((q + 1) & 2) << 62));
    }
    if x.iter().any(|v| !(v.abs() <= REDUCE_LIMIT)) {
        for l in 0..LANES {
            if !(x[l].abs() <= REDUCE_LIMIT) {
                (s[l], c[l]) = x[l].sin_cos();
            }
        }
    }
    (s, c)
}

/// Largest `|x − x₀|` that [`sin_cos_near`] takes by the angle-addition formulas.
const NEAR: f64 = 1.0 / 64.0;

/// `sin` and `cos` of some lane angles `x`, kept for [`sin_cos_near`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinCos {
    /// The angles `x` of each lane (rad; NaN: none known).
    pub x: L4,
    /// `sin x` of each lane.
    pub s: L4,
    /// `cos x` of each lane.
    pub c: L4,
}

impl SinCos {
    /// Nothing known yet (every lane is far from a NaN).
    pub const EMPTY: SinCos = SinCos {
        x: [f64::NAN; LANES],
        s: [f64::NAN; LANES],
        c: [f64::NAN; LANES],
    };
}

/// `(sin x, cos x)` lane by lane, from `at` by the angle-addition formulas (module docs) in
/// the lanes with `|x − at.x| ≤ 2⁻⁶`, by [`sin_cos`] in the others; `at` then holds `x`. A
/// lane's result depends on its own `x` and `at` alone.
#[inline(always)]
pub fn sin_cos_near(x: L4, at: &mut SinCos) -> (L4, L4) {
    let d = sub(x, at.x);
    let near = d.map(|d| d.abs() <= NEAR);
    let (s, c) = if near == [false; LANES] {
        sin_cos(x)
    } else {
        let z = mul(d, d);
        // the lowest terms of the same Taylor series (SIN_C, COS_C are highest first)
        let sd = zip(d, z, |d, z| {
            d + d * z * (SIN_C[7] + z * (SIN_C[6] + z * SIN_C[5]))
        });
        let cm1 = map(z, |z| z * (-0.5 + z * (COS_C[7] + z * COS_C[6])));
        let mut s: L4 = std::array::from_fn(|l| at.s[l] + (at.s[l] * cm1[l] + at.c[l] * sd[l]));
        let mut c: L4 = std::array::from_fn(|l| at.c[l] + (at.c[l] * cm1[l] - at.s[l] * sd[l]));
        if near != [true; LANES] {
            let (fs, fc) = sin_cos(x);
            for l in 0..LANES {
                if !near[l] {
                    (s[l], c[l]) = (fs[l], fc[l]);
                }
            }
        }
        (s, c)
    };
    *at = SinCos { x, s, c };
    (s, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place, measured at the larger magnitude.
    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        let m = a.abs().max(b.abs());
        let ulp = f64::EPSILON * 2f64.powi(m.log2().floor() as i32);
        (a - b).abs() / ulp
    }

    #[test]
    fn sin_cos_is_within_two_ulp_of_libm() {
        let mut worst = (0.0f64, 0.0f64);
        let mut state = 7u64;
        let n = 1_000_000;
        for k in 0..n / LANES {
            let mut x = [0.0; LANES];
            for v in x.iter_mut() {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                *v = ((state >> 11) as f64 / (1u64 << 53) as f64) * 200.0 - 100.0;
            }
            if k == 0 {
                // quadrant boundaries, zero and tiny arguments
                x = [
                    0.0,
                    std::f64::consts::FRAC_PI_4,
                    -1e-300,
                    3.0 * std::f64::consts::FRAC_PI_2,
                ];
            }
            let (s, c) = sin_cos(x);
            for l in 0..LANES {
                let (es, ec) = x[l].sin_cos();
                // near a zero of sin or cos, compare absolutely (libm is not exact there
                // either): relative to 1 ulp of 1
                let us = if es.abs() < 1e-3 {
                    (s[l] - es).abs() / f64::EPSILON
                } else {
                    ulps(s[l], es)
                };
                let uc = if ec.abs() < 1e-3 {
                    (c[l] - ec).abs() / f64::EPSILON
                } else {
                    ulps(c[l], ec)
                };
                worst = (worst.0.max(us), worst.1.max(uc));
            }
        }
        assert!(
            worst.0 <= 2.0 && worst.1 <= 2.0,
            "worst sin/cos error {worst:?} ulp"
        );
    }

    #[test]
    fn sin_cos_near_stays_within_a_few_ulp_of_libm_over_chained_corrections() {
        let mut worst = 0.0f64;
        let mut state = 11u64;
        let mut uniform = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..100_000 {
            let mut x: L4 = std::array::from_fn(|_| uniform() * 20.0 - 10.0);
            let mut at = SinCos::EMPTY;
            sin_cos_near(x, &mut at);
            // three Newton-like corrections of shrinking size (the last lanes: at the limit
            // and beyond it, taking sin_cos)
            for size in [NEAR, 1e-4, 1e-9] {
                for (l, v) in x.iter_mut().enumerate() {
                    let scale = if l == 3 { 3.0 } else { 1.0 };
                    *v += scale * size * (2.0 * uniform() - 1.0);
                }
                let (s, c) = sin_cos_near(x, &mut at);
                for l in 0..LANES {
                    let (es, ec) = x[l].sin_cos();
                    // relative to 1 ulp of 1 (absolute near the zeros, as above)
                    let us = (s[l] - es).abs() / (f64::EPSILON * es.abs().max(0.5));
                    let uc = (c[l] - ec).abs() / (f64::EPSILON * ec.abs().max(0.5));
                    worst = worst.max(us).max(uc);
                }
                assert_eq!(at.x, x);
            }
        }
        assert!(worst <= 4.0, "worst error {worst} ulp");
        // a lane that does not move keeps its values bitwise
        let x = [0.3, -1.2, 2.0, 1e-7];
        let mut at = SinCos::EMPTY;
        let first = sin_cos_near(x, &mut at);
        assert_eq!(sin_cos_near(x, &mut at), first);
        assert_eq!(first, sin_cos(x));
    }

    #[test]
    fn sin_cos_falls_back_to_libm_beyond_the_reduction_range() {
        let x = [1e6, -3e7, f64::NAN, f64::INFINITY];
        let (s, c) = sin_cos(x);
        for l in 0..2 {
            assert_eq!((s[l], c[l]), x[l].sin_cos());
        }
        assert!(s[2].is_nan() && c[3].is_nan());
    }
}
