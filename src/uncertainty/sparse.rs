//! Tensor products and Smolyak sparse grids of one-dimensional Gauss rules.
//!
//! With `Q_i^{(k)}` the `i`-point Gauss rule of component `k`'s density (exact for degree
//! `2i − 1`), the Smolyak rule of level `ℓ ≥ 0` in `d` dimensions is the combination technique
//!
//! ```text
//!   A(ℓ, d) = Σ_{ℓ+1 ≤ |i| ≤ ℓ+d}  (−1)^{ℓ+d−|i|} C(d−1, ℓ+d−|i|)  Q_{i₁}^{(1)} ⊗ … ⊗ Q_{i_d}^{(d)},
//!   i ∈ ℕ^d, i_k ≥ 1.
//! ```
//!
//! The 1-D rules are *non-nested* (Gauss, growth `m(i) = i`); the exactness spaces
//! `P_{2i−1}` are nested, which is what Smolyak's exactness result needs: `A(ℓ, d)` integrates
//! every polynomial of total degree `≤ 2ℓ + 1` exactly (for each monomial `x^α`, `|α| ≤ 2ℓ+1`,
//! take `i_k = ⌈(α_k + 1)/2⌉`; then `|i| ≤ ℓ + d`). Coinciding nodes of the combined tensor
//! rules (e.g. the centre of symmetric densities) are merged by exact coordinate equality;
//! some weights are negative, all sum to one.
//!
//! Level `ℓ` in two dimensions has `O(ℓ²)` nodes like the full tensor rule, but in four it
//! has far fewer: ℓ = 2 is 21 distinct nodes for symmetric densities against 81 for the
//! 3⁴ tensor rule of the same 1-D degree.

use std::collections::HashMap;

use super::distribution::Distribution;
use super::quadrature::gauss_rule;

/// A rule in `d` dimensions: nodes (one vector per node) and weights.
pub(crate) type Rule = (Vec<Vec<f64>>, Vec<f64>);

/// Tensor product of 1-D rules (last component fastest).
pub(crate) fn tensor(rules: &[(Vec<f64>, Vec<f64>)]) -> Rule {
    let total: usize = rules.iter().map(|r| r.0.len()).product();
    let mut coords = Vec::with_capacity(total);
    let mut weights = Vec::with_capacity(total);
    for flat in 0..total {
        let mut rest = flat;
        let mut c = vec![0.0; rules.len()];
        let mut w = 1.0;
        for i in (0..rules.len()).rev() {
            let n = rules[i].0.len();
            let k = rest % n;
            rest /= n;
            c[i] = rules[i].0[k];
            w *= rules[i].1[k];
        }
        coords.push(c);
        weights.push(w);
    }
    (coords, weights)
}

fn binomial(n: usize, k: usize) -> f64 {
    if k > n {
        return 0.0;
    }
    (0..k).fold(1.0, |acc, j| acc * (n - j) as f64 / (j + 1) as f64)
}

/// Every multi-index `i ≥ 1` with `lo ≤ |i| ≤ hi` in `d` dimensions.
fn multi_indices(d: usize, lo: usize, hi: usize) -> Vec<Vec<usize>> {
    fn rec(d: usize, lo: usize, hi: usize, cur: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        let used: usize = cur.iter().sum();
        if cur.len() == d {
            if used >= lo && used <= hi {
                out.push(cur.clone());
            }
            return;
        }
        let left = d - cur.len() - 1; // components still to place after this one, each ≥ 1
        let mut i = 1;
        while used + i + left <= hi {
            cur.push(i);
            rec(d, lo, hi, cur, out);
            cur.pop();
            i += 1;
        }
    }
    let mut out = Vec::new();
    rec(d, lo, hi, &mut Vec::new(), &mut out);
    out
}

/// The Smolyak rule of level `ℓ` for independent components with densities `dists`.
pub(crate) fn smolyak(dists: &[Distribution], level: usize) -> Rule {
    let d = dists.len();
    assert!(d >= 1);
    // 1-D Gauss rules with 1..=ℓ+1 points, per component
    let one_d: Vec<Vec<(Vec<f64>, Vec<f64>)>> = dists
        .iter()
        .map(|dist| (1..=level + 1).map(|n| gauss_rule(dist, n)).collect())
        .collect();
    let mut index: HashMap<Vec<u64>, usize> = HashMap::new();
    let mut coords: Vec<Vec<f64>> = Vec::new();
    let mut weights: Vec<f64> = Vec::new();
    for i in multi_indices(d, (level + 1).max(d), level + d) {
        let q = level + d - i.iter().sum::<usize>();
        let coef = if q.is_multiple_of(2) { 1.0 } else { -1.0 } * binomial(d - 1, q);
        let rules: Vec<(Vec<f64>, Vec<f64>)> = (0..d).map(|k| one_d[k][i[k] - 1].clone()).collect();
        let (c, w) = tensor(&rules);
        for (x, wx) in c.into_iter().zip(w) {
            let key: Vec<u64> = x.iter().map(|v| v.to_bits()).collect();
            match index.get(&key) {
                Some(&j) => weights[j] += coef * wx,
                None => {
                    index.insert(key, coords.len());
                    coords.push(x);
                    weights.push(coef * wx);
                }
            }
        }
    }
    // drop nodes whose weights cancelled exactly
    let keep: Vec<usize> = (0..weights.len()).filter(|&j| weights[j] != 0.0).collect();
    (
        keep.iter().map(|&j| coords[j].clone()).collect(),
        keep.iter().map(|&j| weights[j]).collect(),
    )
}
