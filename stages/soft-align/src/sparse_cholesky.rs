//! A sparse Cholesky factor (faer's LL^T, supernodal or simplicial as faer
//! chooses) of a symmetric positive definite matrix, factored once and
//! solved many times, and refactored cheaply when only the values change.
//!
//! Everything runs on the calling thread. faer's default (all threads)
//! costs more than it saves on these systems: the Poisson matrix's
//! supernodal solves (three right-hand sides, once per rounding step) spent
//! most of their time waking and waiting for the pool (measured on
//! `chair-50k`: 8% of stage I in `solve_in_place`, under 1% of it
//! arithmetic).

use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{LltRef, SymbolicCholesky, factorize_symbolic_cholesky};
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMatRef, Triplet};
use faer::{Conj, MatMut, Par, Side};

use polycube_pipeline::StageError;

/// The sparsity pattern of a factored matrix, shared by its refactorings:
/// the fill-reducing ordering and symbolic factor, the compressed columns
/// of the input's lower triangle, and where each input entry is stored.
struct Pattern {
    symbolic: SymbolicCholesky<usize>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// `(row, column)` of each input entry, in input order.
    coordinates: Vec<(usize, usize)>,
    /// The stored value each input entry adds to.
    slots: Vec<usize>,
}

/// The factor of an n x n SPD matrix.
#[derive(Clone)]
pub struct CholeskyFactor {
    n: usize,
    pattern: Arc<Pattern>,
    /// The values of the factor L.
    values: Vec<f64>,
}

impl std::fmt::Debug for CholeskyFactor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CholeskyFactor")
            .field("n", &self.n)
            .finish()
    }
}

impl CholeskyFactor {
    /// Factors the matrix whose lower triangle (row >= column) is given as
    /// `(row, column, value)` entries; repeated entries are summed. `what`
    /// names the matrix in the error of a failed factorization.
    pub fn from_lower(
        n: usize,
        entries: &[(usize, usize, f64)],
        what: &str,
    ) -> Result<Self, StageError> {
        let triplets: Vec<Triplet<usize, usize, f64>> = entries
            .iter()
            .map(|&(r, c, v)| Triplet::new(r, c, v))
            .collect();
        let mat = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
            .map_err(|e| StageError::Failed(format!("assembling the {what}: {e:?}")))?;
        let symbolic = factorize_symbolic_cholesky(
            mat.symbolic(),
            Side::Lower,
            Default::default(),
            Default::default(),
        )
        .map_err(|e| StageError::Failed(format!("ordering the {what}: {e:?}")))?;
        let col_ptr = mat.symbolic().col_ptr().to_vec();
        let row_idx = mat.symbolic().row_idx().to_vec();
        let slots = entries
            .iter()
            .map(|&(r, c, _)| {
                let column = &row_idx[col_ptr[c]..col_ptr[c + 1]];
                // Present: the matrix was assembled from these entries.
                col_ptr[c] + column.binary_search(&r).unwrap_or(0)
            })
            .collect();
        let pattern = Pattern {
            symbolic,
            col_ptr,
            row_idx,
            coordinates: entries.iter().map(|&(r, c, _)| (r, c)).collect(),
            slots,
        };
        factor(n, Arc::new(pattern), mat.val(), what)
    }

    /// The factor of another matrix given like [`CholeskyFactor::from_lower`]:
    /// when its entries have this one's coordinates in this one's order (as
    /// when only the values changed), it reuses this one's ordering and
    /// symbolic factor, and sums repeated entries in input order; otherwise
    /// it factors from scratch.
    pub fn refactor(
        &self,
        n: usize,
        entries: &[(usize, usize, f64)],
        what: &str,
    ) -> Result<Self, StageError> {
        let p = &self.pattern;
        let same = n == self.n
            && entries.len() == p.coordinates.len()
            && entries
                .iter()
                .zip(&p.coordinates)
                .all(|(&(r, c, _), &rc)| (r, c) == rc);
        if !same {
            return Self::from_lower(n, entries, what);
        }
        let mut values = vec![0.0; p.row_idx.len()];
        for (&(_, _, v), &s) in entries.iter().zip(&p.slots) {
            values[s] += v;
        }
        factor(n, self.pattern.clone(), &values, what)
    }

    /// Whether `other` shares this factor's ordering and symbolic factor.
    pub fn shares_pattern(&self, other: &CholeskyFactor) -> bool {
        Arc::ptr_eq(&self.pattern, &other.pattern)
    }

    /// Matrix size.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Solves in place for `cols` right-hand sides stored column after column.
    pub fn solve_in_place(&self, data: &mut [f64], cols: usize) {
        debug_assert_eq!(data.len(), self.n * cols);
        let rhs = MatMut::from_column_major_slice_mut(data, self.n, cols);
        let symbolic = &self.pattern.symbolic;
        let mut buffer = MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(cols, Par::Seq));
        LltRef::new(symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            MemStack::new(&mut buffer),
        );
    }
}

/// The numeric factorization of the matrix with `pattern`'s compressed
/// columns and the stored values `input`.
fn factor(
    n: usize,
    pattern: Arc<Pattern>,
    input: &[f64],
    what: &str,
) -> Result<CholeskyFactor, StageError> {
    let p = &*pattern;
    let structure = SymbolicSparseColMatRef::new_checked(n, n, &p.col_ptr, None, &p.row_idx);
    let mat = SparseColMatRef::new(structure, input);
    let mut values = vec![0.0; p.symbolic.len_val()];
    let scratch = p
        .symbolic
        .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default());
    let mut buffer = MemBuffer::try_new(scratch)
        .map_err(|_| StageError::Failed(format!("no memory to factor the {what}")))?;
    p.symbolic
        .factorize_numeric_llt(
            &mut values,
            mat,
            Side::Lower,
            Default::default(),
            Par::Seq,
            MemStack::new(&mut buffer),
            Default::default(),
        )
        .map_err(|e| {
            StageError::Failed(format!(
                "the {what} is not positive definite (Cholesky failed: {e:?})"
            ))
        })?;
    Ok(CholeskyFactor { n, pattern, values })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lower triangle of `diagonal` on the diagonal and -1 beside it.
    fn tridiagonal(n: usize, diagonal: f64) -> Vec<(usize, usize, f64)> {
        let mut e = Vec::new();
        for i in 0..n {
            e.push((i, i, diagonal));
            if i > 0 {
                e.push((i, i - 1, -1.0));
            }
        }
        e
    }

    /// `A x` for the tridiagonal matrix of `tridiagonal(n, diagonal)`.
    fn tridiagonal_times(x: &[f64], diagonal: f64) -> Vec<f64> {
        let n = x.len();
        (0..n)
            .map(|i| {
                diagonal * x[i]
                    - if i > 0 { x[i - 1] } else { 0.0 }
                    - if i + 1 < n { x[i + 1] } else { 0.0 }
            })
            .collect()
    }

    #[test]
    fn solves_a_small_spd_system() {
        let n = 5;
        let f = CholeskyFactor::from_lower(n, &tridiagonal(n, 3.0), "test matrix").unwrap();
        let x: Vec<f64> = (0..n).map(|i| i as f64 + 1.0).collect();
        let mut b = tridiagonal_times(&x, 3.0);
        f.solve_in_place(&mut b, 1);
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-12);
        }
        let bad = CholeskyFactor::from_lower(
            2,
            &[(0, 0, 1.0), (1, 0, 2.0), (1, 1, 1.0)],
            "indefinite matrix",
        );
        assert!(matches!(bad, Err(StageError::Failed(m)) if m.contains("indefinite matrix")));
    }

    #[test]
    fn a_refactored_pattern_solves_the_new_values() {
        // Large enough for a fill-reducing permutation; the diagonal split
        // into two entries checks that repeated entries are summed.
        let n = 300;
        let mut first = tridiagonal(n, 2.5);
        first.push((7, 7, 0.5));
        let f = CholeskyFactor::from_lower(n, &first, "test matrix").unwrap();
        let mut second = tridiagonal(n, 3.5);
        second.push((7, 7, 0.5));
        let g = f.refactor(n, &second, "test matrix").unwrap();
        assert!(g.shares_pattern(&f));
        let x: Vec<f64> = (0..n).map(|i| ((i * 17) % 23) as f64 - 11.0).collect();
        let mut b = tridiagonal_times(&x, 3.5);
        b[7] += 0.5 * x[7];
        // Two right-hand sides: x and 2x.
        let mut both: Vec<f64> = b.iter().chain(b.iter()).copied().collect();
        both[n..].iter_mut().for_each(|v| *v *= 2.0);
        g.solve_in_place(&mut both, 2);
        for i in 0..n {
            assert!((both[i] - x[i]).abs() < 1e-10, "{i}");
            assert!((both[n + i] - 2.0 * x[i]).abs() < 1e-10, "{i}");
        }
        // The same values give the same factor bit for bit.
        let h = f.refactor(n, &first, "test matrix").unwrap();
        assert_eq!(h.values, f.values);
    }

    #[test]
    fn another_pattern_is_factored_anew() {
        let n = 40;
        let f = CholeskyFactor::from_lower(n, &tridiagonal(n, 3.0), "test matrix").unwrap();
        let mut other = tridiagonal(n, 3.0);
        other.push((n - 1, 0, -0.5));
        let g = f.refactor(n, &other, "test matrix").unwrap();
        assert!(!g.shares_pattern(&f));
        let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let mut b = tridiagonal_times(&x, 3.0);
        b[n - 1] -= 0.5 * x[0];
        b[0] -= 0.5 * x[n - 1];
        g.solve_in_place(&mut b, 1);
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-10, "{i}");
        }
        // A smaller matrix, and a refactoring that fails.
        let small = f.refactor(3, &tridiagonal(3, 3.0), "small matrix").unwrap();
        assert_eq!(small.n(), 3);
        let bad = f.refactor(n, &tridiagonal(n, -3.0), "negated matrix");
        assert!(matches!(bad, Err(StageError::Failed(m)) if m.contains("negated matrix")));
    }
}
