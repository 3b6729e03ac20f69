//! A sparse Cholesky factor (faer's supernodal LL^T), factored once and
//! solved many times: the one factorization stage II and quantization share.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{MatMut, Side};

use polycube_pipeline::StageError;

/// The factor of an n x n symmetric positive definite matrix.
pub struct Factor {
    n: usize,
    llt: Llt<usize, f64>,
}

impl std::fmt::Debug for Factor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Factor").field("n", &self.n).finish()
    }
}

impl Factor {
    /// Factors the matrix whose lower triangle (row >= column) is given as
    /// entries; repeated entries are summed. The entries are taken by value
    /// so that they are summed in place and freed once compressed, before
    /// the factorization (with the entries of a 1M-tet part and faer's
    /// triplet copy of them alive, stage II's peak was 1.4 GB higher).
    pub fn from_lower(n: usize, entries: Vec<(usize, usize, f64)>) -> Result<Self, StageError> {
        let lower = LowerColumns::compress(n, entries)?;
        let structure =
            SymbolicSparseColMatRef::new_checked(n, n, &lower.col_ptr, None, &lower.row_idx);
        let symbolic = SymbolicLlt::try_new(structure, Side::Lower)
            .map_err(|e| StageError::Failed(format!("ordering the stage II system: {e:?}")))?;
        let mat = SparseColMatRef::new(structure, &lower.values);
        let llt = Llt::try_new_with_symbolic(symbolic, mat, Side::Lower).map_err(|e| {
            StageError::Failed(format!(
                "the stage II system is not positive definite (Cholesky failed: {e:?})"
            ))
        })?;
        Ok(Factor { n, llt })
    }

    /// Matrix size.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Solves in place for `cols` right-hand sides stored column after column.
    pub fn solve_in_place(&self, data: &mut [f64], cols: usize) {
        debug_assert_eq!(data.len(), self.n * cols);
        self.llt
            .solve_in_place(MatMut::from_column_major_slice_mut(data, self.n, cols));
    }
}

/// The lower triangle of a symmetric matrix in compressed columns: column
/// `c`'s rows, ascending, are `row_idx[col_ptr[c]..col_ptr[c + 1]]`.
struct LowerColumns {
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
}

impl LowerColumns {
    /// Compresses `(row, column, value)` entries, summing repeated ones.
    fn compress(n: usize, mut entries: Vec<(usize, usize, f64)>) -> Result<Self, StageError> {
        if let Some(&(r, c, _)) = entries.iter().find(|&&(r, c, _)| c > r || r >= n) {
            return Err(StageError::Failed(format!(
                "stage II system entry ({r}, {c}) is not in the lower triangle of a {n} x {n} matrix"
            )));
        }
        sum_repeated(&mut entries);
        let mut col_ptr = vec![0; n + 1];
        for &(_, c, _) in &entries {
            col_ptr[c + 1] += 1;
        }
        for c in 0..n {
            col_ptr[c + 1] += col_ptr[c];
        }
        let row_idx = entries.iter().map(|e| e.0).collect();
        let values = entries.iter().map(|e| e.2).collect();
        Ok(LowerColumns {
            col_ptr,
            row_idx,
            values,
        })
    }
}

/// Sorts `(row, column, value)` entries by column then row and sums
/// repeated ones, in place.
pub(crate) fn sum_repeated(entries: &mut Vec<(usize, usize, f64)>) {
    entries.sort_unstable_by_key(|&(r, c, _)| (c, r));
    let mut kept = 0;
    for i in 0..entries.len() {
        let (r, c, v) = entries[i];
        if kept > 0 && (entries[kept - 1].0, entries[kept - 1].1) == (r, c) {
            entries[kept - 1].2 += v;
        } else {
            entries[kept] = (r, c, v);
            kept += 1;
        }
    }
    entries.truncate(kept);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_entries_out_of_order_are_summed_and_solved_exactly() {
        // A = [[4, 1, 0], [1, 3, 1], [0, 1, 2]], each entry given in parts,
        // the columns out of order; A x = b for x = (1, -2, 3).
        let entries = vec![
            (2, 2, 1.5),
            (1, 0, 0.25),
            (0, 0, 4.0),
            (2, 1, 1.0),
            (1, 1, 3.0),
            (1, 0, 0.75),
            (2, 2, 0.5),
        ];
        let factor = Factor::from_lower(3, entries).expect("positive definite");
        let mut b = vec![4.0 - 2.0, 1.0 - 6.0 + 3.0, -2.0 + 6.0];
        factor.solve_in_place(&mut b, 1);
        for (got, want) in b.iter().zip([1.0, -2.0, 3.0]) {
            assert!((got - want).abs() < 1e-14, "{got} for {want}");
        }
    }

    #[test]
    fn an_entry_outside_the_lower_triangle_is_refused() {
        let upper = Factor::from_lower(2, vec![(0, 0, 1.0), (0, 1, 0.5), (1, 1, 1.0)]);
        let outside = Factor::from_lower(2, vec![(0, 0, 1.0), (2, 1, 0.5)]);
        for result in [upper, outside] {
            let message = result.expect_err("refused").to_string();
            assert!(message.contains("lower triangle"), "{message}");
        }
    }

    #[test]
    fn an_indefinite_matrix_is_refused() {
        let result = Factor::from_lower(2, vec![(0, 0, 1.0), (1, 0, 2.0), (1, 1, 1.0)]);
        let message = result.expect_err("indefinite").to_string();
        assert!(message.contains("not positive definite"), "{message}");
    }
}
