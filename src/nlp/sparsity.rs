//! Sparsity patterns in coordinate (triplet) form, the layout Ipopt and the `.nl` format use.
//!
//! Entry `k` of a pattern is the matrix position `(rows[k], cols[k])`; the values of a
//! Jacobian or Hessian evaluation come in the same order. Duplicate positions are allowed and
//! mean summation (as in Ipopt). Conversion to compressed storage goes through `sprs`.

use crate::error::Error;

/// A sparsity pattern of an `nrows × ncols` matrix in triplet form.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Pattern {
    /// Number of rows of the matrix.
    pub nrows: usize,
    /// Number of columns of the matrix.
    pub ncols: usize,
    /// Row index (0-based) of each entry.
    pub rows: Vec<usize>,
    /// Column index (0-based) of each entry (the same length as `rows`).
    pub cols: Vec<usize>,
}

impl Pattern {
    /// A pattern without entries.
    pub fn empty(nrows: usize, ncols: usize) -> Self {
        Pattern {
            nrows,
            ncols,
            rows: Vec::new(),
            cols: Vec::new(),
        }
    }

    /// All entries of a dense `nrows × ncols` matrix, row by row.
    pub fn dense(nrows: usize, ncols: usize) -> Self {
        let mut p = Pattern::empty(nrows, ncols);
        for i in 0..nrows {
            for j in 0..ncols {
                p.push(i, j);
            }
        }
        p
    }

    /// The lower triangle (`row ≥ col`) of a dense `n × n` matrix, row by row.
    pub fn dense_lower(n: usize) -> Self {
        let mut p = Pattern::empty(n, n);
        for i in 0..n {
            for j in 0..=i {
                p.push(i, j);
            }
        }
        p
    }

    /// Append the entry `(row, col)`.
    pub fn push(&mut self, row: usize, col: usize) {
        self.rows.push(row);
        self.cols.push(col);
    }

    /// Number of entries.
    pub fn nnz(&self) -> usize {
        self.rows.len()
    }

    /// Check that all indices are in range (and, for a Hessian, in the lower triangle).
    /// `what` names the matrix in the error message.
    pub fn validate(&self, what: &'static str, lower_triangle: bool) -> Result<(), Error> {
        if self.rows.len() != self.cols.len() {
            return Err(Error::InvalidProblem(format!(
                "{what} pattern has {} row indices but {} column indices",
                self.rows.len(),
                self.cols.len()
            )));
        }
        for (k, (&i, &j)) in self.rows.iter().zip(&self.cols).enumerate() {
            if i >= self.nrows || j >= self.ncols {
                return Err(Error::SparsityIndex {
                    what,
                    entry: k,
                    row: i,
                    col: j,
                    nrows: self.nrows,
                    ncols: self.ncols,
                });
            }
            if lower_triangle && j > i {
                return Err(Error::InvalidProblem(format!(
                    "{what} entry {k} at ({i}, {j}) is above the diagonal; give the lower triangle"
                )));
            }
        }
        Ok(())
    }

    /// Compressed sparse row matrix with the given values (duplicates summed).
    pub fn to_csr(&self, values: &[f64]) -> sprs::CsMat<f64> {
        assert_eq!(values.len(), self.nnz(), "values must match the pattern");
        let tri = sprs::TriMat::from_triplets(
            (self.nrows, self.ncols),
            self.rows.clone(),
            self.cols.clone(),
            values.to_vec(),
        );
        tri.to_csr()
    }

    /// Add the values into a dense row-major `nrows × ncols` buffer (`symmetric` mirrors
    /// off-diagonal entries, for a lower-triangle Hessian).
    pub fn add_to_dense(&self, values: &[f64], dense: &mut [f64], symmetric: bool) {
        debug_assert_eq!(dense.len(), self.nrows * self.ncols);
        for ((&i, &j), &v) in self.rows.iter().zip(&self.cols).zip(values) {
            dense[i * self.ncols + j] += v;
            if symmetric && i != j {
                dense[j * self.ncols + i] += v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_lower_has_triangle_count() {
        let p = Pattern::dense_lower(4);
        assert_eq!(p.nnz(), 10);
        p.validate("hessian", true).unwrap();
    }

    #[test]
    fn out_of_range_is_reported() {
        let mut p = Pattern::empty(2, 3);
        p.push(1, 3);
        let err = p.validate("jacobian", false).unwrap_err();
        assert!(err.to_string().contains("(1, 3)"), "{err}");
    }

    #[test]
    fn csr_sums_duplicates() {
        let mut p = Pattern::empty(2, 2);
        p.push(0, 1);
        p.push(0, 1);
        p.push(1, 0);
        let m = p.to_csr(&[1.0, 2.0, 5.0]);
        assert_eq!(m.get(0, 1), Some(&3.0));
        assert_eq!(m.get(1, 0), Some(&5.0));
        assert_eq!(m.get(0, 0), None);
    }
}
