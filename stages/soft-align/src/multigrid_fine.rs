//! The finest level of the quaternion field multigrid ([`crate::multigrid`]):
//! the structured matrix `M + s I` (4x4 diagonal blocks, `-I` towards each
//! neighbour), a cache-friendly numbering of its tets, and its smoothed
//! prolongation applied in factored form.

use crate::block_sparse::{
    Block, BlockMatrix, block_mul, for_rows, rows_in_chunks, scaled_identity,
};
use crate::row_blocks::RowBlocks;

/// Jacobi damping of the prolongation smoother: `4 / (3 rho)` for the
/// spectral radius `rho ~ 2` of a block-diagonally scaled Laplacian. A
/// fixed value (rather than an estimate from a start vector) keeps the
/// preconditioner equivariant under rotations of the input.
pub(crate) const PROLONGATION_DAMPING: f64 = 2.0 / 3.0;

/// The finest level's matrix `M + s I`: a 4x4 diagonal block per tet and
/// `-I` towards each neighbour, applied without storing the identities.
#[derive(Debug, Clone)]
pub struct FineMatrix {
    /// Start of each tet's neighbours in `neighbors`.
    pub offsets: Vec<usize>,
    /// Neighbour tets.
    pub neighbors: Vec<usize>,
    /// Diagonal blocks.
    pub diagonal: RowBlocks,
}

impl FineMatrix {
    /// Number of tets.
    pub fn rows(&self) -> usize {
        self.diagonal.len()
    }

    pub(crate) fn neighbors(&self, i: usize) -> &[usize] {
        &self.neighbors[self.offsets[i]..self.offsets[i + 1]]
    }

    /// `y = A x`, rows on all threads: each row is its own sum, so the
    /// result is the same bit for bit whatever the number of threads.
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        rows_in_chunks(y, self.rows(), |i| self.row_times(i, x));
    }

    /// Row `i` of `A x`.
    #[inline]
    fn row_times(&self, i: usize, x: &[f64]) -> [f64; 4] {
        {
            let mut acc = [0.0; 4];
            for &j in self.neighbors(i) {
                for c in 0..4 {
                    acc[c] -= x[4 * j + c];
                }
            }
            let own = self.diagonal.times(i, &x[4 * i..4 * i + 4]);
            for r in 0..4 {
                acc[r] += own[r];
            }
            acc
        }
    }

    pub(crate) fn gauss_seidel(
        &self,
        inverses: &RowBlocks,
        b: &[f64],
        x: &mut [f64],
        forward: bool,
    ) {
        let n = self.rows();
        for step in 0..n {
            let i = if forward { step } else { n - 1 - step };
            let mut r = [b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]];
            for &j in self.neighbors(i) {
                for c in 0..4 {
                    r[c] += x[4 * j + c];
                }
            }
            x[4 * i..4 * i + 4].copy_from_slice(&inverses.times(i, &r));
        }
    }

    /// `A B`.
    pub(crate) fn multiply(&self, b: &BlockMatrix) -> BlockMatrix {
        let mut slot = vec![usize::MAX; b.cols];
        let mut offsets = Vec::with_capacity(self.rows() + 1);
        offsets.push(0);
        let mut indices: Vec<usize> = Vec::with_capacity(3 * b.indices.len());
        let mut blocks: Vec<Block> = Vec::with_capacity(3 * b.indices.len());
        for i in 0..self.rows() {
            self.push_product_row(i, b, &mut slot, &mut indices, &mut blocks);
            offsets.push(indices.len());
        }
        BlockMatrix {
            cols: b.cols,
            offsets,
            indices,
            blocks,
        }
    }

    /// Appends row `i` of `A B` to `indices` / `blocks`, which only ever
    /// grow while `slot` (one entry per column of `B`) is in use: row i is
    /// `D_i B_i` minus the rows of B of i's neighbours, accumulated per
    /// column through the slot table, columns in first-touch order.
    pub(crate) fn push_product_row(
        &self,
        i: usize,
        b: &BlockMatrix,
        slot: &mut [usize],
        indices: &mut Vec<usize>,
        blocks: &mut Vec<Block>,
    ) {
        let start = indices.len();
        for k in b.offsets[i]..b.offsets[i + 1] {
            slot[b.indices[k]] = indices.len();
            indices.push(b.indices[k]);
            blocks.push(block_mul(&self.diagonal.block(i), &b.blocks[k]));
        }
        for &j in self.neighbors(i) {
            for k in b.offsets[j]..b.offsets[j + 1] {
                let c = b.indices[k];
                let at = slot[c];
                if at == usize::MAX || at < start || indices[at] != c {
                    slot[c] = indices.len();
                    indices.push(c);
                    blocks.push(b.blocks[k].map(|v| -v));
                } else {
                    let dst = &mut blocks[at];
                    for q in 0..16 {
                        dst[q] -= b.blocks[k][q];
                    }
                }
            }
        }
    }

    /// The matrix with node `order[i]` renumbered `i`.
    pub(crate) fn permuted(&self, order: &[usize], position: &[usize]) -> FineMatrix {
        let mut offsets = Vec::with_capacity(self.rows() + 1);
        offsets.push(0);
        let mut neighbors = Vec::with_capacity(self.neighbors.len());
        for &old in order {
            let mut row: Vec<usize> = self.neighbors(old).iter().map(|&j| position[j]).collect();
            row.sort_unstable();
            neighbors.extend(row);
            offsets.push(neighbors.len());
        }
        FineMatrix {
            offsets,
            neighbors,
            diagonal: RowBlocks::new(order.iter().map(|&old| self.diagonal.block(old)).collect()),
        }
    }

    pub(crate) fn as_blocks(&self) -> BlockMatrix {
        let rows = (0..self.rows())
            .map(|i| {
                let mut row = vec![(i, self.diagonal.block(i))];
                row.extend(
                    self.neighbors(i)
                        .iter()
                        .map(|&j| (j, scaled_identity(-1.0))),
                );
                row
            })
            .collect();
        BlockMatrix::from_rows(self.rows(), rows)
    }
}

/// A breadth-first order of the graph's nodes (from the lowest index,
/// neighbours in index order, each component in turn): neighbours get
/// nearby numbers, so the cycle's sweeps stay in cache. Input meshes are
/// numbered without regard to this (measured on `cube-50k`: 76% of the tet
/// neighbour pairs lie more than 2000 apart in index).
pub(crate) fn breadth_first_order(fine: &FineMatrix) -> Vec<usize> {
    let n = fine.rows();
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    for root in 0..n {
        if seen[root] {
            continue;
        }
        seen[root] = true;
        let mut head = order.len();
        order.push(root);
        while head < order.len() {
            let i = order[head];
            head += 1;
            for &j in fine.neighbors(i) {
                if !seen[j] {
                    seen[j] = true;
                    order.push(j);
                }
            }
        }
    }
    order
}

/// The finest level's smoothed prolongation in factored form:
/// `P = (1 - omega) P_t + omega D^-1 N P_t`, `P_t` the tentative one (a
/// weight per tet times the identity on its aggregate), `N` the neighbour
/// graph and `D` the diagonal blocks when it was built. Almost every block
/// of `P` is a multiple of the identity, so this reads a fraction of the
/// memory the stored blocks would.
#[derive(Debug)]
pub(crate) struct FineTransfer {
    pub(crate) aggregate: Vec<usize>,
    pub(crate) weight: Vec<f64>,
    pub(crate) inverses: RowBlocks,
}

impl FineTransfer {
    /// `x += P c`, rows on all threads ([`for_rows`]).
    pub(crate) fn prolong(&self, fine: &FineMatrix, c: &[f64], x: &mut [f64]) {
        let w = PROLONGATION_DAMPING;
        for_rows(x, fine.rows(), |i, xi| {
            let mut s = [0.0; 4];
            for &j in fine.neighbors(i) {
                let (g, cj) = (self.aggregate[j], self.weight[j]);
                for q in 0..4 {
                    s[q] += cj * c[4 * g + q];
                }
            }
            let (g, ci) = (self.aggregate[i], (1.0 - w) * self.weight[i]);
            let ds = self.inverses.times(i, &s);
            for r in 0..4 {
                xi[r] += ci * c[4 * g + r] + w * ds[r];
            }
        });
    }

    /// `out = P^T r`.
    pub(crate) fn restrict(&self, fine: &FineMatrix, r: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        let w = PROLONGATION_DAMPING;
        for i in 0..fine.rows() {
            let (g, ci) = (self.aggregate[i], (1.0 - w) * self.weight[i]);
            let ri = &r[4 * i..4 * i + 4];
            // D^-1 is symmetric.
            let dr = self.inverses.times(i, ri);
            let mut u = [0.0; 4];
            for q in 0..4 {
                out[4 * g + q] += ci * ri[q];
                u[q] = w * dr[q];
            }
            for &j in fine.neighbors(i) {
                let (g, cj) = (self.aggregate[j], self.weight[j]);
                for q in 0..4 {
                    out[4 * g + q] += cj * u[q];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_product_equals_the_rows_and_the_block_matrix() {
        // A ring of tets, each with four neighbours.
        let n = 6149;
        let mut offsets = vec![0];
        let mut neighbors = Vec::new();
        for i in 0..n {
            let mut row = vec![(i + 1) % n, (i + n - 1) % n, (i + 9) % n, (i + n - 9) % n];
            row.sort_unstable();
            neighbors.extend(row);
            offsets.push(neighbors.len());
        }
        let diagonal = RowBlocks::new(
            (0..n)
                .map(|i| {
                    let mut b = scaled_identity(4.5);
                    b[1] = 0.01 * (i % 13) as f64;
                    b[4] = b[1];
                    b
                })
                .collect(),
        );
        let fine = FineMatrix {
            offsets,
            neighbors,
            diagonal,
        };
        let x: Vec<f64> = (0..4 * n)
            .map(|k| ((k * 37) % 101) as f64 / 101.0 - 0.5)
            .collect();
        let mut y = vec![0.0; 4 * n];
        fine.apply(&x, &mut y);
        let mut z = vec![0.0; 4 * n];
        fine.as_blocks().apply(&x, &mut z);
        for i in 0..n {
            assert_eq!(fine.row_times(i, &x), y[4 * i..4 * i + 4], "row {i}");
            for c in 0..4 {
                assert!((y[4 * i + c] - z[4 * i + c]).abs() <= 1e-12, "row {i}");
            }
        }
    }
}
