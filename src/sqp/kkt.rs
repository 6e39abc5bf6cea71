//! Sparse symmetric indefinite linear systems of the SQP's QP subproblems: the KKT matrix
//!
//! ```text
//!     K = [ H + Σ_d + τI    Aᵀ  ]      (n + m) × (n + m), H the Hessian of the QP,
//!         [ A              −D   ]      A its constraint Jacobian, Σ_d, D ≥ 0 diagonal,
//! ```
//!
//! factored as `P K Pᵀ = L D̂ Lᵀ` (unit lower `L`, diagonal `D̂`) by `faer`'s sparse LDLᵀ
//! (simplicial or supernodal, faer's choice by the flop count of the symbolic analysis)
//! after an approximate-minimum-degree ordering `P`, without pivoting. A pivot smaller than
//! `pivot_tol` in magnitude is replaced by `±pivot_tol` and counted as *tiny*. By
//! Sylvester's law of inertia the numbers of positive and negative entries of `D̂` are those
//! of the eigenvalues of `K` (whatever the elimination order): `m` negative pivots and no
//! tiny one prove the inertia `(n, m, 0)`, i.e. that `H + Σ_d + τI + AᵀD⁻¹A` is positive
//! definite on the null space of the rows with `D = 0` (Gould's theorem) — the condition
//! under which the QP step is the unique minimizer. The caller (the interior-point QP,
//! [`super::ipqp`]) raises `τ` when the inertia is wrong. (Expected signs per position
//! would be wrong here: an ordering that eliminates a row before its variables moves the
//! negative pivots.)
//!
//! Rows with `D = 0` (equalities) get a static regularization `−δ_c` in the factored matrix
//! only; [`SparseLdlt::solve_refined`] removes its effect by iterative refinement against the
//! exact `K`: `x ← x + K̃⁻¹(b − Kx)` until `‖b − Kx‖_∞ ≤ 1e-14·(‖b‖_∞ + ‖K‖·‖x‖_∞)` or a few
//! steps.
//!
//! The symbolic analysis (ordering, elimination tree, supernodes) is done once per solve
//! ([`SparseLdlt::analyze`]); its factor size is the memory estimate of the sparse SQP
//! ([`SparseLdlt::factor_bytes`]). Numeric factorizations and solves do not allocate.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::{LdltParams, LdltRegularization};
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, simplicial, supernodal, CholeskySymbolicParams, LdltRef,
    SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side, Spec};

/// A symmetric matrix pattern with its LDLᵀ factor (see the module docs).
pub struct SparseLdlt {
    dim: usize,
    /// `perm[new] = old`.
    perm: Vec<usize>,
    /// Permuted CSC of the triangle the factorization reads (upper for simplicial, lower for
    /// supernodal), sorted, without duplicates.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    /// `(row, col)` of every stored entry, permuted coordinates (for products).
    entry_row: Vec<usize>,
    entry_col: Vec<usize>,
    /// Slot of the diagonal entry of each original index.
    diag_slot: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
    supernodal: bool,
    l_values: Vec<f64>,
    /// Position of each pivot `D̂ₖ` in `l_values`.
    pivot_pos: Vec<usize>,
    mem: MemBuffer,
    reg_saved: Vec<f64>,
    work: Vec<f64>,
    resid: Vec<f64>,
    corr: Vec<f64>,
}

/// Signs of the pivots of a factorization.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Inertia {
    /// Negative pivots.
    pub negative: usize,
    /// Pivots below the tolerance (replaced; the matrix is numerically singular).
    pub tiny: usize,
}

/// The numeric factorization broke down (zero or non-finite pivot).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FactorError;

/// The sparse analysis could not be done (faer's error, e.g. index overflow or memory).
#[derive(Debug, Clone, PartialEq)]
pub struct AnalyzeError(pub String);

impl SparseLdlt {
    /// Symbolic analysis of the symmetric `dim × dim` matrix whose lower-triangle entries are
    /// `(rows[k], cols[k])` (`rows[k] ≥ cols[k]`, duplicates summed; every diagonal entry is
    /// added). Returns the structure and, for each input entry, its slot in
    /// [`SparseLdlt::values_mut`]. The numeric factor is not allocated yet
    /// ([`SparseLdlt::allocate`]), so that [`SparseLdlt::factor_bytes`] can be checked first.
    pub fn analyze(
        dim: usize,
        rows: &[usize],
        cols: &[usize],
    ) -> Result<(Self, Vec<usize>), AnalyzeError> {
        debug_assert_eq!(rows.len(), cols.len());
        let err = |e: faer::sparse::FaerError| AnalyzeError(format!("{e:?}"));
        // upper-triangle CSC of the original pattern (entry (i, j), i ≤ j, in column j),
        // deduplicated, for the ordering
        let mut pairs: Vec<(usize, usize)> = Vec::with_capacity(rows.len() + dim);
        for (&r, &c) in rows.iter().zip(cols) {
            debug_assert!(r >= c && r < dim);
            pairs.push((c, r)); // (row, col) of the upper triangle
        }
        for i in 0..dim {
            pairs.push((i, i));
        }
        let upper = csc_from_pairs(dim, &pairs);
        let mut perm = vec![0usize; dim];
        let mut perm_inv = vec![0usize; dim];
        {
            let nnz = upper.1.len();
            let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(dim, nnz))
                .map_err(|_| AnalyzeError("out of memory in the ordering".into()))?;
            let a = SymbolicSparseColMatRef::new_checked(dim, dim, &upper.0, None, &upper.1);
            amd::order(
                &mut perm,
                &mut perm_inv,
                a,
                amd::Control::default(),
                MemStack::new(&mut mem),
            )
            .map_err(err)?;
        }
        // permuted pattern, upper triangle, to decide simplicial vs supernodal
        let permuted = |upper_side: bool| -> Vec<(usize, usize)> {
            pairs
                .iter()
                .map(|&(i, j)| {
                    let (a, b) = (perm_inv[i], perm_inv[j]);
                    let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
                    if upper_side {
                        (lo, hi)
                    } else {
                        (hi, lo)
                    }
                })
                .collect()
        };
        let up = csc_from_pairs(dim, &permuted(true));
        let symbolic = factorize_symbolic_cholesky(
            SymbolicSparseColMatRef::new_checked(dim, dim, &up.0, None, &up.1),
            Side::Upper,
            SymmetricOrdering::Identity,
            CholeskySymbolicParams::default(),
        )
        .map_err(err)?;
        let supernodal = matches!(symbolic.raw(), SymbolicCholeskyRaw::Supernodal(_));
        let (col_ptr, row_idx) = if supernodal {
            csc_from_pairs(dim, &permuted(false))
        } else {
            up
        };
        // slots: position of (row, col) in the CSC
        let slot_of = |r: usize, c: usize| -> usize {
            let range = col_ptr[c]..col_ptr[c + 1];
            let k = row_idx[range.clone()]
                .binary_search(&r)
                .expect("entry in the analyzed pattern");
            range.start + k
        };
        let place = |i: usize, j: usize| -> usize {
            let (a, b) = (perm_inv[i], perm_inv[j]);
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            if supernodal {
                slot_of(hi, lo)
            } else {
                slot_of(lo, hi)
            }
        };
        let slots: Vec<usize> = rows.iter().zip(cols).map(|(&r, &c)| place(r, c)).collect();
        let diag_slot: Vec<usize> = (0..dim).map(|i| place(i, i)).collect();
        let mut entry_row = vec![0; row_idx.len()];
        let mut entry_col = vec![0; row_idx.len()];
        for c in 0..dim {
            for k in col_ptr[c]..col_ptr[c + 1] {
                entry_row[k] = row_idx[k];
                entry_col[k] = c;
            }
        }
        let nnz = row_idx.len();
        Ok((
            SparseLdlt {
                dim,
                perm,
                col_ptr,
                row_idx,
                values: vec![0.0; nnz],
                entry_row,
                entry_col,
                diag_slot,
                symbolic,
                supernodal,
                l_values: Vec::new(),
                pivot_pos: Vec::new(),
                mem: MemBuffer::new(StackReq::EMPTY),
                reg_saved: vec![0.0; dim],
                work: vec![0.0; dim],
                resid: vec![0.0; dim],
                corr: vec![0.0; dim],
            },
            slots,
        ))
    }

    /// Bytes of the numeric factor and its workspace (the estimate the memory budget is
    /// checked against), before [`SparseLdlt::allocate`].
    pub fn factor_bytes(&self) -> f64 {
        let l = self.symbolic.len_val() as f64;
        let a = self.row_idx.len() as f64;
        // L values, matrix values + indices + entry coordinates, dense vectors
        8.0 * l + 8.0 * 4.0 * a + 8.0 * 12.0 * self.dim as f64
    }

    /// Number of stored entries of `L` (including the diagonal `D̂`).
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Whether faer chose the supernodal factorization.
    pub fn is_supernodal(&self) -> bool {
        self.supernodal
    }

    /// Allocate the numeric factor and the workspace (once).
    pub fn allocate(&mut self) -> Result<(), AnalyzeError> {
        let par = Par::Seq;
        let req = match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(_) => {
                simplicial::factorize_simplicial_numeric_ldlt_scratch::<usize, f64>(self.dim)
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                supernodal::factorize_supernodal_numeric_ldlt_scratch::<usize, f64>(
                    s,
                    par,
                    Spec::<LdltParams, f64>::default(),
                )
            }
        }
        .or(self.symbolic.solve_in_place_scratch::<f64>(1, par));
        self.mem = MemBuffer::try_new(req)
            .map_err(|_| AnalyzeError("out of memory for the factorization workspace".into()))?;
        let len = self.symbolic.len_val();
        let mut l = Vec::new();
        l.try_reserve_exact(len)
            .map_err(|_| AnalyzeError(format!("out of memory for {len} factor entries")))?;
        l.resize(len, 0.0);
        self.l_values = l;
        self.pivot_pos = match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => s.col_ptr()[..self.dim].to_vec(),
            SymbolicCholeskyRaw::Supernodal(s) => {
                let mut pos = Vec::with_capacity(self.dim);
                let (begin, end) = (s.supernode_begin(), s.supernode_end());
                let val_ptr = s.col_ptr_for_val();
                for k in 0..s.n_supernodes() {
                    let ncols = end[k] - begin[k];
                    let nrows = (val_ptr[k + 1] - val_ptr[k]) / ncols.max(1);
                    for c in 0..ncols {
                        pos.push(val_ptr[k] + c * nrows + c);
                    }
                }
                pos
            }
        };
        debug_assert_eq!(self.pivot_pos.len(), self.dim);
        Ok(())
    }

    /// The matrix values, in the slots returned by [`SparseLdlt::analyze`] (set them all before
    /// each factorization; entries not written keep their value).
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values
    }

    /// Slot of diagonal entry `i` (original index).
    pub fn diag_slot(&self, i: usize) -> usize {
        self.diag_slot[i]
    }

    /// Factor `K + diag(reg)`; returns its inertia as seen by the pivots. `Err` on a
    /// factorization with non-finite values.
    pub fn factor(&mut self, reg: &[f64], pivot_tol: f64) -> Result<Inertia, FactorError> {
        for i in 0..self.dim {
            let s = self.diag_slot[i];
            self.reg_saved[i] = self.values[s];
            self.values[s] += reg[i];
        }
        let regularization = LdltRegularization {
            dynamic_regularization_signs: None,
            dynamic_regularization_delta: pivot_tol,
            dynamic_regularization_epsilon: pivot_tol,
        };
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(
                self.dim,
                self.dim,
                &self.col_ptr,
                None,
                &self.row_idx,
            ),
            &self.values,
        );
        let stack = MemStack::new(&mut self.mem);
        let out = match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => simplicial::factorize_simplicial_numeric_ldlt(
                &mut self.l_values,
                a,
                regularization,
                s,
                stack,
            ),
            SymbolicCholeskyRaw::Supernodal(s) => supernodal::factorize_supernodal_numeric_ldlt(
                &mut self.l_values,
                a,
                regularization,
                s,
                Par::Seq,
                stack,
                Spec::<LdltParams, f64>::default(),
            ),
        };
        for i in 0..self.dim {
            self.values[self.diag_slot[i]] = self.reg_saved[i];
        }
        let finite = self.l_values.iter().all(|v| v.is_finite());
        match out {
            Ok(info) if finite => Ok(Inertia {
                negative: self
                    .pivot_pos
                    .iter()
                    .filter(|&&p| self.l_values[p] < 0.0)
                    .count(),
                tiny: info.dynamic_regularization_count,
            }),
            _ => Err(FactorError),
        }
    }

    /// `x = K̃⁻¹ b` with the last factorization (original order), in place.
    pub fn solve(&mut self, x: &mut [f64]) {
        for (k, &old) in self.perm.iter().enumerate() {
            self.work[k] = x[old];
        }
        let ldlt = LdltRef::<usize, f64>::new(&self.symbolic, &self.l_values);
        let stack = MemStack::new(&mut self.mem);
        ldlt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut self.work, self.dim, 1),
            Par::Seq,
            stack,
        );
        for (k, &old) in self.perm.iter().enumerate() {
            x[old] = self.work[k];
        }
    }

    /// `y = (K + diag(reg)) x` (original order): the exact matrix when `reg = 0`.
    pub fn multiply(&self, x: &[f64], reg: Option<&[f64]>, y: &mut [f64]) {
        y.fill(0.0);
        for k in 0..self.values.len() {
            let (i, j) = (self.perm[self.entry_row[k]], self.perm[self.entry_col[k]]);
            let v = self.values[k];
            y[i] += v * x[j];
            if i != j {
                y[j] += v * x[i];
            }
        }
        if let Some(r) = reg {
            for i in 0..self.dim {
                y[i] += r[i] * x[i];
            }
        }
    }

    /// Solve `(K + diag(reg_exact)) x = b` with the factor of `K + diag(reg)` and up to
    /// `max_refine` steps of iterative refinement (`reg_exact` = the part of the
    /// regularization that belongs to the system, e.g. `τ`, not the static `δ_c`). Returns
    /// the final relative residual.
    pub fn solve_refined(
        &mut self,
        b: &[f64],
        reg_exact: &[f64],
        x: &mut [f64],
        max_refine: usize,
    ) -> f64 {
        x.copy_from_slice(b);
        self.solve(x);
        let bnorm = inf_norm(b);
        let knorm = self.values.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let mut rel = f64::INFINITY;
        for step in 0..=max_refine {
            let mut resid = std::mem::take(&mut self.resid);
            self.multiply(x, Some(reg_exact), &mut resid);
            for i in 0..self.dim {
                resid[i] = b[i] - resid[i];
            }
            let rn = inf_norm(&resid);
            let scale = bnorm + knorm * inf_norm(x);
            rel = if scale > 0.0 { rn / scale } else { 0.0 };
            if rel <= 1e-15 || step == max_refine || !rel.is_finite() {
                self.resid = resid;
                break;
            }
            let mut corr = std::mem::take(&mut self.corr);
            corr.copy_from_slice(&resid);
            self.solve(&mut corr);
            for i in 0..self.dim {
                x[i] += corr[i];
            }
            self.corr = corr;
            self.resid = resid;
        }
        rel
    }
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

/// Sorted, deduplicated CSC `(col_ptr, row_idx)` of `(row, col)` pairs.
fn csc_from_pairs(dim: usize, pairs: &[(usize, usize)]) -> (Vec<usize>, Vec<usize>) {
    let mut count = vec![0usize; dim + 1];
    for &(_, c) in pairs {
        count[c + 1] += 1;
    }
    for c in 0..dim {
        count[c + 1] += count[c];
    }
    let mut rows = vec![0usize; pairs.len()];
    let mut next = count.clone();
    for &(r, c) in pairs {
        rows[next[c]] = r;
        next[c] += 1;
    }
    let mut col_ptr = vec![0usize; dim + 1];
    let mut out = Vec::with_capacity(pairs.len());
    for c in 0..dim {
        let col = &mut rows[count[c]..count[c + 1]];
        col.sort_unstable();
        let mut last = usize::MAX;
        for &r in col.iter() {
            if r != last {
                out.push(r);
                last = r;
            }
        }
        col_ptr[c + 1] = out.len();
    }
    (col_ptr, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// A random saddle-point matrix `[H Aᵀ; A −D]` with `H` positive definite: the sparse
    /// solve agrees with a dense LU solve, and the factorization reports no sign fix-up.
    #[test]
    fn saddle_point_solve_matches_dense() {
        let (n, m) = (7, 3);
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 33) as f64 / (1u64 << 31) as f64) - 0.5
        };
        let mut dense = DMatrix::<f64>::zeros(n + m, n + m);
        let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
        let mut push = |i: usize, j: usize, v: f64, dense: &mut DMatrix<f64>| {
            rows.push(i);
            cols.push(j);
            vals.push(v);
            dense[(i, j)] += v;
            if i != j {
                dense[(j, i)] += v;
            }
        };
        for i in 0..n {
            push(i, i, 3.0 + rnd(), &mut dense);
            if i > 0 {
                push(i, i - 1, rnd(), &mut dense);
            }
        }
        for r in 0..m {
            for c in [r, r + 2, r + 4] {
                push(n + r, c, rnd() + 1.0, &mut dense);
            }
        }
        push(n + 1, n + 1, -0.5, &mut dense); // one inequality-like row
        let (mut k, slots) = SparseLdlt::analyze(n + m, &rows, &cols).unwrap();
        k.allocate().unwrap();
        k.values_mut().fill(0.0);
        for (s, v) in slots.iter().zip(&vals) {
            k.values_mut()[*s] += v;
        }
        let mut reg = vec![0.0; n + m];
        reg[n..].fill(-1e-10);
        assert_eq!(
            k.factor(&reg, 1e-14),
            Ok(Inertia {
                negative: m,
                tiny: 0
            })
        );
        let b: Vec<f64> = (0..n + m).map(|i| (i as f64).sin()).collect();
        let mut x = vec![0.0; n + m];
        let rel = k.solve_refined(&b, &vec![0.0; n + m], &mut x, 5);
        assert!(rel < 1e-13, "{rel}");
        let xd = dense
            .clone()
            .lu()
            .solve(&nalgebra::DVector::from_vec(b))
            .unwrap();
        for i in 0..n + m {
            assert!((x[i] - xd[i]).abs() < 1e-10 * (1.0 + xd[i].abs()), "{i}");
        }
        // an indefinite (1,1) block on the null space: the wrong inertia is detected
        for i in 0..n {
            let s = k.diag_slot(i);
            k.values_mut()[s] -= 10.0;
        }
        let inertia = k.factor(&reg, 1e-14).unwrap();
        assert!(inertia.negative > m, "{inertia:?}");
    }
}
