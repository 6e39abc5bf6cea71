//! Per-group partial sums and the fixed tree that reduces them, so that a sweep split over
//! threads or processes gives the same bits as one sweep.
//!
//! The samples are cut into groups of `GROUP` (`sampling/groups.rs`); group `g` contributes a
//! leaf vector `ℓ_g` (its weighted miss `Σ_{j∈g} wⱼYⱼ`, the gradient of it, its Gauss–Newton
//! block `2 Σ_{j∈g} wⱼ RⱼᵀRⱼ`, or for a non-mean measure `Σ_{j∈g} cⱼ∇Yⱼ`). The total is the
//! root of a fixed binary tree over the group indices `0 … n_g − 1`:
//!
//! ```text
//!   S(0, i) = ℓ_i
//!   S(k, i) = S(k−1, 2i) + S(k−1, 2i+1)    (the second term only if group (2i+1)·2^(k−1) exists)
//! ```
//!
//! Node `(k, i)` covers the groups `[i·2ᵏ, (i+1)·2ᵏ) ∩ [0, n_g)`. A process that evaluates a
//! contiguous range of groups computes the maximal nodes inside its range ([`cover`],
//! [`reduce_in_place`]) and sends those; [`combine`] finishes the tree from any such set of
//! nodes covering `[0, n_g)`. Every node's value is defined by the tree alone, so the root is
//! bitwise the same however the groups were split among ranks (and a single process, whose
//! range is everything, sends just the root).

use std::collections::HashMap;
use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::objectives::{Evaluation, Level, SampleReport, SweepStats, UncertainObjectives};
use crate::vi::SimError;

/// Objectives whose evaluation splits into sweeps over ranges of sample groups: the pieces of
/// [`UncertainObjectives::evaluate`] a process of a distributed run does, put together by the
/// tree of this module.
pub trait SplitObjectives: UncertainObjectives {
    /// Number of sample groups.
    fn groups(&self) -> usize;
    /// The predictor runs at `u`, then the groups `range`: their tree nodes into `part`
    /// (the `Yⱼ` of the range for a non-mean measure without `weights`).
    fn sweep(
        &mut self,
        u: &[f64],
        level: Level,
        weights: Option<&[f64]>,
        range: Range<usize>,
        part: &mut Part,
    );
    /// After a gradient sweep with a non-mean measure: `Σ cⱼ∇Yⱼ` over the swept groups, with
    /// `coef` the `cⱼ` of the swept samples.
    fn gradient_sweep(&mut self, coef: &[f64], part: &mut Part);
    /// Newton statistics of the predictor runs of the last sweep.
    fn predictor_stats(&self) -> SweepStats;
    /// `(name, value)` of every system parameter of sample `j`.
    fn sample_params(&self, j: usize) -> Vec<(String, f64)>;
    /// [`UncertainObjectives::check_samples`] for the samples `range` only.
    fn check_range(&mut self, u: &[f64], range: Range<usize>) -> Vec<SampleReport>;
}

/// A node of the reduction tree: groups `[index·2^level, (index+1)·2^level)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Node {
    /// Height above the leaves: a node of level `ℓ` sums `2^ℓ` consecutive groups.
    pub level: u32,
    /// Position among the nodes of its level.
    pub index: usize,
}

impl Node {
    fn start(&self) -> usize {
        self.index << self.level
    }

    /// End of the node's groups, clipped to `ng`.
    fn end(&self, ng: usize) -> usize {
        ((self.index + 1) << self.level).min(ng)
    }

    fn children(&self) -> (Node, Node) {
        let c = |index| Node {
            level: self.level - 1,
            index,
        };
        (c(2 * self.index), c(2 * self.index + 1))
    }
}

/// The root of the tree over `ng ≥ 1` groups.
pub fn root(ng: usize) -> Node {
    Node {
        level: ng.max(1).next_power_of_two().trailing_zeros(),
        index: 0,
    }
}

/// The maximal tree nodes inside the groups `range` (of `ng`), in group order.
pub fn cover(range: Range<usize>, ng: usize) -> Vec<Node> {
    fn walk(n: Node, r: &Range<usize>, ng: usize, out: &mut Vec<Node>) {
        let (s, e) = (n.start(), n.end(ng));
        if s >= e || e <= r.start || s >= r.end {
            return;
        }
        if r.start <= s && e <= r.end {
            out.push(n);
            return;
        }
        let (l, rt) = n.children();
        walk(l, r, ng, out);
        walk(rt, r, ng, out);
    }
    let mut out = Vec::new();
    if ng > 0 {
        walk(root(ng), &range, ng, &mut out);
    }
    out
}

/// Reduce the leaves of the groups `range` (stored one after another, `width` each, the first
/// being group `range.start`) in place: afterwards the sum of every node of
/// [`cover`]`(range, ng)` is stored at its first group's leaf. Allocates nothing.
pub fn reduce_in_place(leaves: &mut [f64], width: usize, range: Range<usize>, ng: usize) {
    for n in cover(range.clone(), ng) {
        let (s, e) = (n.start(), n.end(ng));
        for k in 1..=n.level {
            let half = 1usize << (k - 1);
            let mut left = s;
            while left < e {
                let right = left + half;
                if right < e {
                    let (a, b) = leaves.split_at_mut((right - range.start) * width);
                    let dst = &mut a[(left - range.start) * width..][..width];
                    for (x, y) in dst.iter_mut().zip(&b[..width]) {
                        *x += y;
                    }
                }
                left += 2 * half;
            }
        }
    }
}

/// The node sums of [`cover`]`(range, ng)` from leaves reduced by [`reduce_in_place`],
/// appended to `out` in the order of the cover.
pub fn node_sums(leaves: &[f64], width: usize, range: Range<usize>, ng: usize, out: &mut Vec<f64>) {
    for n in cover(range.clone(), ng) {
        let at = (n.start() - range.start) * width;
        out.extend_from_slice(&leaves[at..at + width]);
    }
}

/// Why [`combine`] could not finish the tree.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the partial sums do not cover the groups [0, {groups}): group {missing} is missing")]
pub struct MissingGroup {
    /// Number of groups the tree is over.
    pub groups: usize,
    /// The first group no node covers (or covers twice).
    pub missing: usize,
}

/// The root of the tree over `ng` groups from node sums (`width` each) that cover
/// `[0, ng)` without overlap, into `out` (`width` entries).
pub fn combine(
    ng: usize,
    width: usize,
    nodes: &[(Node, &[f64])],
    out: &mut [f64],
) -> Result<(), MissingGroup> {
    let map: HashMap<Node, &[f64]> = nodes.iter().copied().collect();
    fn eval(
        n: Node,
        ng: usize,
        map: &HashMap<Node, &[f64]>,
        out: &mut [f64],
    ) -> Result<(), MissingGroup> {
        if let Some(v) = map.get(&n) {
            out.copy_from_slice(v);
            return Ok(());
        }
        if n.level == 0 {
            return Err(MissingGroup {
                groups: ng,
                missing: n.start(),
            });
        }
        let (l, r) = n.children();
        eval(l, ng, map, out)?;
        if r.start() < ng {
            let mut right = vec![0.0; out.len()];
            eval(r, ng, map, &mut right)?;
            for (x, y) in out.iter_mut().zip(&right) {
                *x += y;
            }
        }
        Ok(())
    }
    if ng == 0 {
        out.fill(0.0);
        return Ok(());
    }
    debug_assert_eq!(out.len(), width);
    eval(root(ng), ng, &map, out)
}

/// The effort `E = h/2 |u|²` and `∇E = h u` into `out`.
pub fn effort(h: f64, u: &[f64], out: &mut Evaluation) {
    out.effort = 0.5 * h * u.iter().map(|v| v * v).sum::<f64>();
    for (g, v) in out.grad_effort.iter_mut().zip(u) {
        *g = h * v;
    }
}

/// The miss, its gradient and Gauss–Newton matrix (as far as the parts' level goes) from the
/// node sums of `parts` (mean or weighted miss, leaves `[Σ wY, ∇, G]`) covering all `ng`
/// groups. The Gauss–Newton matrix is made exactly symmetric from its lower triangle.
pub fn finish_sums(ng: usize, parts: &[&Part], out: &mut Evaluation) -> Result<(), MissingGroup> {
    let nu = out.grad_miss.len();
    let Some(first) = parts.first() else {
        return Err(MissingGroup {
            groups: ng,
            missing: 0,
        });
    };
    let width = first.width;
    let nodes: Vec<(Node, &[f64])> = parts.iter().flat_map(|p| p.node_slices()).collect();
    let mut root = vec![0.0; width];
    combine(ng, width, &nodes, &mut root)?;
    out.miss = root[0];
    if width > nu {
        out.grad_miss.copy_from_slice(&root[1..1 + nu]);
    }
    if width == 1 + nu + nu * nu {
        out.gn_miss.as_mut_slice().copy_from_slice(&root[1 + nu..]);
        for j in 0..nu {
            for i in 0..j {
                out.gn_miss[(i, j)] = out.gn_miss[(j, i)];
            }
        }
    }
    Ok(())
}

/// The contiguous block of groups rank `rank` of `ranks` evaluates (balanced, in rank order).
pub fn block(ng: usize, rank: usize, ranks: usize) -> Range<usize> {
    let ranks = ranks.max(1);
    (rank * ng / ranks)..((rank + 1) * ng / ranks)
}

/// What one process's sweep over a range of groups hands over: the node sums of its range,
/// the per-sample values a non-mean measure needs, Newton statistics and the first failure.
#[derive(Debug, Clone, Default)]
pub struct Part {
    /// The groups evaluated.
    pub groups: Range<usize>,
    /// What was computed ([`Level::Gradient`] at most for a non-mean measure).
    pub level: Option<Level>,
    /// Entries per leaf: `1 + nu` (+ `nu²` with the Gauss–Newton block) for the mean or the
    /// weighted miss; `nu` for the gradient pass of a non-mean measure; 0 when only `Y` is
    /// handed over.
    pub width: usize,
    /// [`cover`]`(groups, ng)`: the tree nodes the range's groups make up.
    pub nodes: Vec<Node>,
    /// The node sums, `width` entries per node of `nodes`, in the order of `nodes`.
    pub sums: Vec<f64>,
    /// `Yⱼ` of the range's samples (non-mean measures), in sample order.
    pub y: Vec<f64>,
    /// Counts of the sweep (samples simulated, Newton iterations, …), summed over the range.
    pub stats: SweepStats,
    /// The first failed sample of the range (global index) and why.
    pub error: Option<(usize, SimError)>,
    /// Wall time of the sweep (s).
    pub compute_s: f64,
}

impl Part {
    /// `(node, sums)` pairs for [`combine`].
    pub fn node_slices(&self) -> Vec<(Node, &[f64])> {
        if self.width == 0 {
            return Vec::new();
        }
        self.nodes
            .iter()
            .copied()
            .zip(self.sums.chunks(self.width))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Leaves with values whose sums round differently in different orders.
    fn leaves(ng: usize, width: usize) -> Vec<f64> {
        (0..ng * width)
            .map(|i| {
                let x = (i as f64 * 0.7391).sin();
                x * 10f64.powi((i % 7) as i32 - 3)
            })
            .collect()
    }

    fn reduced(ng: usize, width: usize, splits: &[usize]) -> Vec<f64> {
        let all = leaves(ng, width);
        let mut parts: Vec<(Vec<Node>, Vec<f64>)> = Vec::new();
        let mut a = 0;
        for &b in splits.iter().chain(std::iter::once(&ng)) {
            let mut l = all[a * width..b * width].to_vec();
            reduce_in_place(&mut l, width, a..b, ng);
            let mut s = Vec::new();
            node_sums(&l, width, a..b, ng, &mut s);
            parts.push((cover(a..b, ng), s));
            a = b;
        }
        let nodes: Vec<(Node, &[f64])> = parts
            .iter()
            .flat_map(|(n, s)| n.iter().copied().zip(s.chunks(width)))
            .collect();
        let mut out = vec![0.0; width];
        combine(ng, width, &nodes, &mut out).unwrap();
        out
    }

    #[test]
    fn any_split_gives_the_same_bits_and_the_right_sum() {
        for ng in [1, 2, 3, 5, 8, 13, 37, 128] {
            let width = 3;
            let one = reduced(ng, width, &[]);
            let exact: Vec<f64> = (0..width)
                .map(|c| (0..ng).map(|g| leaves(ng, width)[g * width + c]).sum())
                .collect();
            for (a, b) in one.iter().zip(&exact) {
                assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{ng}: {a} vs {b}");
            }
            for ranks in 2..=7 {
                let splits: Vec<usize> = (1..ranks).map(|r| block(ng, r, ranks).start).collect();
                let got = reduced(ng, width, &splits);
                assert!(
                    got.iter()
                        .zip(&one)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{ng} groups on {ranks} ranks: {got:?} vs {one:?}"
                );
            }
        }
    }

    #[test]
    fn a_missing_group_is_an_error() {
        let ng = 5;
        let l = leaves(ng, 1);
        let nodes = [(Node { level: 0, index: 0 }, &l[0..1])];
        let mut out = [0.0];
        let e = combine(ng, 1, &nodes, &mut out).unwrap_err();
        assert_eq!(e.missing, 1);
    }

    #[test]
    fn blocks_cover_the_groups_in_order() {
        for ng in [0, 1, 7, 37] {
            for ranks in 1..=9 {
                let mut next = 0;
                for r in 0..ranks {
                    let b = block(ng, r, ranks);
                    assert_eq!(b.start, next);
                    next = b.end;
                }
                assert_eq!(next, ng);
            }
        }
    }
}
