//! Quality indicators of a computed front in the objective plane (both objectives minimized).
//!
//! For a finite set `A ⊂ R²`:
//!
//! - **Dominance**: `a ⪯ b` (weakly dominates) iff `a₁ ≤ b₁` and `a₂ ≤ b₂`; `a ≺ b` iff also
//!   `a ≠ b`. [`non_dominated`] keeps the points no other point dominates.
//! - **Hypervolume** with reference point `r`: the area of `⋃_{a ∈ A} [a₁, r₁] × [a₂, r₂]`.
//!   Exact in 2-D: sort the non-dominated points that dominate `r` by `a₁` ascending (then
//!   `a₂` is descending) and sum the slabs `Σᵢ (a₁⁽ⁱ⁺¹⁾ − a₁⁽ⁱ⁾)(r₂ − a₂⁽ⁱ⁾)` with
//!   `a₁⁽ⁿ⁺¹⁾ = r₁`. Points not strictly better than `r` in both objectives add nothing.
//! - **Spacing** (Schott 1995): `dᵢ = min_{j≠i} |a₁ⁱ − a₁ʲ| + |a₂ⁱ − a₂ʲ|`,
//!   `S = √(Σᵢ (d̄ − dᵢ)² / (n − 1))`; `S = 0` for evenly spaced points.
//! - **Spread** (Deb et al. 2002, Δ): with `dᵢ` the Euclidean distances between consecutive
//!   points of the sorted front (`n − 1` of them) and `d_f`, `d_l` the distances of its end
//!   points to given extreme points (0 without them),
//!   `Δ = (d_f + d_l + Σᵢ |dᵢ − d̄|) / (d_f + d_l + (n − 1) d̄)`; 0 for an even spread.
//! - **Coverage** (Zitzler–Thiele): `C(A, B) = |{b ∈ B : ∃ a ∈ A, a ⪯ b}| / |B|`, the fraction
//!   of `B` weakly dominated by some point of `A` (not symmetric: report both directions).
//!
//! Spacing and spread depend on the scaling of the objectives: dmoc computes them (and the
//! hypervolume) in normalized units `s = F / F(u_det)` unless the caller passes other points.

use serde::{Deserialize, Serialize};

/// `a` weakly dominates `b`.
pub fn weakly_dominates(a: [f64; 2], b: [f64; 2]) -> bool {
    a[0] <= b[0] && a[1] <= b[1]
}

/// `a` dominates `b` (weakly, and better in at least one objective).
pub fn dominates(a: [f64; 2], b: [f64; 2]) -> bool {
    weakly_dominates(a, b) && (a[0] < b[0] || a[1] < b[1])
}

/// Indices of the points of `pts` that no other point dominates (duplicates are kept once:
/// the first occurrence), in the order of `pts`.
pub fn non_dominated(pts: &[[f64; 2]]) -> Vec<usize> {
    (0..pts.len())
        .filter(|&i| {
            pts[i].iter().all(|v| v.is_finite())
                && !pts
                    .iter()
                    .enumerate()
                    .any(|(j, q)| dominates(*q, pts[i]) || (j < i && *q == pts[i]))
        })
        .collect()
}

/// Exact 2-D hypervolume of `pts` with respect to the reference point `r`.
pub fn hypervolume(pts: &[[f64; 2]], r: [f64; 2]) -> f64 {
    let mut front: Vec<[f64; 2]> = non_dominated(pts)
        .into_iter()
        .map(|i| pts[i])
        .filter(|p| p[0] < r[0] && p[1] < r[1])
        .collect();
    front.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let mut hv = 0.0;
    for (i, p) in front.iter().enumerate() {
        let next = front.get(i + 1).map_or(r[0], |q| q[0]);
        hv += (next - p[0]) * (r[1] - p[1]);
    }
    hv
}

/// Schott's spacing (0 for fewer than two points).
pub fn spacing(pts: &[[f64; 2]]) -> f64 {
    let n = pts.len();
    if n < 2 {
        return 0.0;
    }
    let d: Vec<f64> = (0..n)
        .map(|i| {
            (0..n)
                .filter(|&j| j != i)
                .map(|j| (pts[i][0] - pts[j][0]).abs() + (pts[i][1] - pts[j][1]).abs())
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let mean = d.iter().sum::<f64>() / n as f64;
    (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
}

/// Deb's spread Δ of the front sorted by the first objective, with optional extreme points
/// (`[low-J1 end, high-J1 end]`) of the true front. 0 for fewer than three points.
pub fn spread(pts: &[[f64; 2]], extremes: Option<[[f64; 2]; 2]>) -> f64 {
    let mut s = pts.to_vec();
    s.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let dist = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    if s.len() < 3 {
        return 0.0;
    }
    let d: Vec<f64> = s.windows(2).map(|w| dist(w[0], w[1])).collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let (df, dl) = match extremes {
        Some([lo, hi]) => (dist(lo, s[0]), dist(hi, *s.last().unwrap())),
        None => (0.0, 0.0),
    };
    let den = df + dl + d.len() as f64 * mean;
    if den == 0.0 {
        return 0.0;
    }
    (df + dl + d.iter().map(|v| (v - mean).abs()).sum::<f64>()) / den
}

/// Coverage `C(A, B)`: the fraction of `B` weakly dominated by a point of `A` (0 for empty `B`).
pub fn coverage(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    if b.is_empty() {
        return 0.0;
    }
    let covered = b
        .iter()
        .filter(|q| a.iter().any(|p| weakly_dominates(*p, **q)))
        .count();
    covered as f64 / b.len() as f64
}

/// The indicators of one front, as reported in `front.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontIndicators {
    /// Units of the points the indicators were computed on (`"normalized"`: `F / F(u_det)`).
    pub units: String,
    /// Hypervolume reference point, in those units.
    pub reference_point: [f64; 2],
    /// Exact hypervolume of the points with respect to `reference_point` ([`hypervolume`];
    /// larger is better).
    pub hypervolume: f64,
    /// Schott's spacing `S` ([`spacing`]; 0 for evenly spaced points).
    pub spacing: f64,
    /// Deb's spread `Δ` without extreme points ([`spread`]; 0 for an even spread).
    pub spread: f64,
    /// Number of points, and of non-dominated ones among them.
    pub points: usize,
    /// Number of the points that no other point dominates ([`non_dominated`]).
    pub non_dominated: usize,
}

impl FrontIndicators {
    /// Indicators of `pts` with hypervolume reference point `r`.
    pub fn of(pts: &[[f64; 2]], r: [f64; 2], units: &str) -> Self {
        FrontIndicators {
            units: units.to_string(),
            reference_point: r,
            hypervolume: hypervolume(pts, r),
            spacing: spacing(pts),
            spread: spread(pts, None),
            points: pts.len(),
            non_dominated: non_dominated(pts).len(),
        }
    }
}

/// The default hypervolume reference point of a normalized front: `(1.1 max s₁, 1.1 max s₂)`
/// over the front and the deterministic point `(1, 1)` (so every point contributes).
pub fn default_reference_point(pts: &[[f64; 2]]) -> [f64; 2] {
    let mut r = [1.0f64, 1.0];
    for p in pts {
        r[0] = r[0].max(p[0]);
        r[1] = r[1].max(p[1]);
    }
    [1.1 * r[0], 1.1 * r[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hypervolume_of_hand_computed_fronts() {
        // One point: a rectangle.
        assert_eq!(hypervolume(&[[1.0, 2.0]], [3.0, 5.0]), 2.0 * 3.0);
        // Staircase (1,3), (2,2), (3,1) with r = (4,4): 3·1 + 2·1 + 1·1 = 6.
        let stairs = [[3.0, 1.0], [1.0, 3.0], [2.0, 2.0]];
        assert_eq!(hypervolume(&stairs, [4.0, 4.0]), 6.0);
        // A dominated point, a duplicate and a point outside the reference box add nothing.
        let noisy = [
            [3.0, 1.0],
            [1.0, 3.0],
            [2.0, 2.0],
            [2.5, 2.5],
            [2.0, 2.0],
            [0.5, 4.5],
        ];
        assert_eq!(hypervolume(&noisy, [4.0, 4.0]), 6.0);
        // Points on the boundary of the box have zero area.
        assert_eq!(hypervolume(&[[4.0, 0.0], [0.0, 4.0]], [4.0, 4.0]), 0.0);
        // Non-integer case: (0.5, 0.8), (0.7, 0.3) with r = (1, 1):
        // 0.2·0.2 + 0.3·0.7 = 0.04 + 0.21 = 0.25.
        let hv = hypervolume(&[[0.7, 0.3], [0.5, 0.8]], [1.0, 1.0]);
        assert!((hv - 0.25).abs() < 1e-15, "{hv}");
        // Points on the line s₁ + s₂ = 1: HV → ½ (area under the line in the unit box) as n grows.
        let line = |n: usize| -> Vec<[f64; 2]> {
            (0..=n)
                .map(|i| [i as f64 / n as f64, 1.0 - i as f64 / n as f64])
                .collect()
        };
        // Exactly ½ − 1/(2n) for n + 1 points on the line.
        for n in [1, 4, 10] {
            let hv = hypervolume(&line(n), [1.0, 1.0]);
            assert!((hv - (0.5 - 0.5 / n as f64)).abs() < 1e-14, "{n}: {hv}");
        }
    }

    #[test]
    fn non_dominated_filter() {
        let pts = [[1.0, 3.0], [2.0, 2.0], [2.0, 3.0], [3.0, 1.0], [2.0, 2.0]];
        assert_eq!(non_dominated(&pts), vec![0, 1, 3]);
        assert!(dominates([1.0, 1.0], [1.0, 2.0]) && !dominates([1.0, 1.0], [1.0, 1.0]));
    }

    #[test]
    fn spacing_and_spread() {
        let even: Vec<[f64; 2]> = (0..5).map(|i| [i as f64, 4.0 - i as f64]).collect();
        assert!(spacing(&even).abs() < 1e-15);
        assert!(spread(&even, None).abs() < 1e-15);
        // (0,3), (1,2), (3,0): L1 nearest distances 2, 2, 4 → mean 8/3,
        // S = √(((2/3)² + (2/3)² + (4/3)²)/2) = √(4/3).
        let uneven = [[0.0, 3.0], [1.0, 2.0], [3.0, 0.0]];
        assert!((spacing(&uneven) - (4.0f64 / 3.0).sqrt()).abs() < 1e-14);
        // consecutive distances √2 and 2√2: mean 1.5√2, Σ|dᵢ − d̄| = √2 → Δ = √2 / 3√2 = 1/3
        assert!((spread(&uneven, None) - 1.0 / 3.0).abs() < 1e-14);
        // With extremes at distance 1 from either end: (1 + 1 + √2) / (2 + 3√2).
        let with = spread(&uneven, Some([[0.0, 4.0], [4.0, 0.0]]));
        let want = (2.0 + 2f64.sqrt()) / (2.0 + 3.0 * 2f64.sqrt());
        assert!((with - want).abs() < 1e-14);
    }

    #[test]
    fn coverage_between_fronts() {
        let a = [[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]];
        let b = [[1.5, 3.0], [2.0, 2.0], [0.5, 4.0], [4.0, 0.5]];
        // b₀ is dominated by a₀, b₁ equals a₁ (weakly dominated), b₂ and b₃ are not covered.
        assert_eq!(coverage(&a, &b), 0.5);
        // a₁ = b₁ is covered by b; a₀ and a₂ are not.
        assert!((coverage(&b, &a) - 1.0 / 3.0).abs() < 1e-15);
        assert_eq!(coverage(&a, &a), 1.0);
        assert_eq!(coverage(&a, &[]), 0.0);
    }
}
