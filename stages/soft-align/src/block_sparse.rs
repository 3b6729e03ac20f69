//! Sparse matrices of 4x4 blocks (one block row per tet or per aggregate,
//! one quaternion per row), the storage of the quaternion field multigrid:
//! products, transposes and block Gauss-Seidel sweeps.

use nalgebra::Matrix4;
/// Rows from which [`for_rows`] splits the rows over the threads
/// ([`threads`]). Below it a product is too short to pay for starting a thread:
/// row-parallel products did not make stage I faster at 50K tets on this
/// 2-core machine (rocker-50k, `RAYON_NUM_THREADS=1` against 2 alternately:
/// 9.3 / 8.2 s against 9.3 / 10.0 s); at 1M tets one product of the finest
/// matrix takes milliseconds against tens of microseconds to start a thread.
pub(crate) const PARALLEL_ROWS: usize = 1 << 17;

/// Threads [`for_rows`] uses for a long product: as many as rayon's pool
/// has, so `RAYON_NUM_THREADS` bounds stage I as it bounds the other
/// stages. Scoped threads of their own, not the pool's: a product is one
/// contiguous range per thread, which is what was measured.
fn threads() -> usize {
    rayon::current_num_threads()
}

/// Calls `row(i, y_i)` for every row `i < rows`, `y_i` the four entries of
/// row `i` of `y`; with [`PARALLEL_ROWS`] rows or more, contiguous ranges
/// of rows, one per thread. Each row is computed the same way on any thread,
/// so the result is the same bit for bit whatever the number of threads.
pub(crate) fn for_rows(y: &mut [f64], rows: usize, row: impl Fn(usize, &mut [f64]) + Sync) {
    let threads = if rows >= PARALLEL_ROWS { threads() } else { 1 };
    let run = |first: usize, chunk: &mut [f64]| {
        for (k, yi) in chunk.chunks_exact_mut(4).enumerate() {
            row(first + k, yi);
        }
    };
    if threads <= 1 {
        return run(0, &mut y[..4 * rows]);
    }
    let per = rows.div_ceil(threads);
    std::thread::scope(|scope| {
        let mut chunks = y[..4 * rows].chunks_mut(4 * per).enumerate();
        let own = chunks.next();
        for (c, chunk) in chunks {
            let run = &run;
            scope.spawn(move || run(c * per, chunk));
        }
        if let Some((_, chunk)) = own {
            run(0, chunk);
        }
    });
}

/// Writes `row(i)` into rows `i` of `y` (4 entries each) for `i < rows`
/// ([`for_rows`]).
pub(crate) fn rows_in_chunks(y: &mut [f64], rows: usize, row: impl Fn(usize) -> [f64; 4] + Sync) {
    for_rows(y, rows, |i, yi| yi.copy_from_slice(&row(i)));
}

/// A 4x4 block, row-major.
pub type Block = [f64; 16];

/// `a * b` for row-major 4x4 blocks.
pub fn block_mul(a: &Block, b: &Block) -> Block {
    let mut c = [0.0; 16];
    for r in 0..4 {
        for k in 0..4 {
            let v = a[4 * r + k];
            if v != 0.0 {
                for j in 0..4 {
                    c[4 * r + j] += v * b[4 * k + j];
                }
            }
        }
    }
    c
}

/// `c += a * b` for row-major 4x4 blocks.
#[inline]
fn block_mul_acc(a: &Block, b: &Block, c: &mut Block) {
    for r in 0..4 {
        for k in 0..4 {
            let v = a[4 * r + k];
            if v != 0.0 {
                for j in 0..4 {
                    c[4 * r + j] += v * b[4 * k + j];
                }
            }
        }
    }
}

/// `y += a x` for one block.
#[inline]
fn block_mul_add(a: &Block, x: &[f64], y: &mut [f64; 4]) {
    for r in 0..4 {
        y[r] += a[4 * r] * x[0] + a[4 * r + 1] * x[1] + a[4 * r + 2] * x[2] + a[4 * r + 3] * x[3];
    }
}

/// The transpose of a block.
pub fn transposed(a: &Block) -> Block {
    transpose(a)
}

fn transpose(a: &Block) -> Block {
    let mut t = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            t[4 * c + r] = a[4 * r + c];
        }
    }
    t
}

/// A block sparse row matrix: `rows x cols` blocks of 4x4, columns sorted
/// within each row.
#[derive(Debug, Clone)]
pub struct BlockMatrix {
    /// Number of block columns.
    pub cols: usize,
    /// Start of each block row in `indices` / `blocks`.
    pub offsets: Vec<usize>,
    /// Block column of each stored block.
    pub indices: Vec<usize>,
    /// The stored blocks.
    pub blocks: Vec<Block>,
}

impl BlockMatrix {
    /// Number of block rows.
    pub fn rows(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Builds a matrix from rows of `(column, block)` entries; entries of
    /// one column in a row are summed.
    pub fn from_rows(cols: usize, rows: Vec<Vec<(usize, Block)>>) -> Self {
        let mut offsets = Vec::with_capacity(rows.len() + 1);
        offsets.push(0);
        let mut indices = Vec::new();
        let mut blocks: Vec<Block> = Vec::new();
        for mut row in rows {
            row.sort_by_key(|e| e.0);
            let start = indices.len();
            for (c, b) in row {
                if indices.len() > start && indices[indices.len() - 1] == c {
                    let last = blocks.last_mut().expect("a block per index");
                    for k in 0..16 {
                        last[k] += b[k];
                    }
                } else {
                    indices.push(c);
                    blocks.push(b);
                }
            }
            offsets.push(indices.len());
        }
        BlockMatrix {
            cols,
            offsets,
            indices,
            blocks,
        }
    }

    /// `y = A x`, rows on all threads: each row is its own sum, so the
    /// result is the same bit for bit whatever the number of threads.
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        rows_in_chunks(y, self.rows(), |i| {
            let mut acc = [0.0; 4];
            for k in self.offsets[i]..self.offsets[i + 1] {
                let j = self.indices[k];
                block_mul_add(&self.blocks[k], &x[4 * j..4 * j + 4], &mut acc);
            }
            acc
        });
    }

    /// `y = A^T x`.
    pub fn apply_transpose(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..self.rows() {
            let xi = &x[4 * i..4 * i + 4];
            for k in self.offsets[i]..self.offsets[i + 1] {
                let j = self.indices[k];
                let b = &self.blocks[k];
                for c in 0..4 {
                    y[4 * j + c] +=
                        b[c] * xi[0] + b[4 + c] * xi[1] + b[8 + c] * xi[2] + b[12 + c] * xi[3];
                }
            }
        }
    }

    /// The transpose.
    pub fn transpose(&self) -> BlockMatrix {
        let mut counts = vec![0usize; self.cols + 1];
        for &j in &self.indices {
            counts[j + 1] += 1;
        }
        for j in 0..self.cols {
            counts[j + 1] += counts[j];
        }
        let mut next = counts.clone();
        let nnz = self.indices.len();
        let mut indices = vec![0; nnz];
        let mut blocks = vec![[0.0; 16]; nnz];
        for i in 0..self.rows() {
            for k in self.offsets[i]..self.offsets[i + 1] {
                let j = self.indices[k];
                let at = next[j];
                next[j] += 1;
                indices[at] = i;
                blocks[at] = transpose(&self.blocks[k]);
            }
        }
        BlockMatrix {
            cols: self.rows(),
            offsets: counts,
            indices,
            blocks,
        }
    }

    /// `A B` (rows of the result in first-touch order, not sorted).
    pub fn multiply(&self, other: &BlockMatrix) -> BlockMatrix {
        let mut slot = vec![usize::MAX; other.cols];
        let mut offsets = Vec::with_capacity(self.rows() + 1);
        offsets.push(0);
        let mut indices: Vec<usize> = Vec::with_capacity(2 * self.indices.len());
        let mut blocks: Vec<Block> = Vec::with_capacity(2 * self.indices.len());
        let rows = |m: usize| {
            let range = other.offsets[m]..other.offsets[m + 1];
            (&other.indices[range.clone()], &other.blocks[range])
        };
        for i in 0..self.rows() {
            self.push_product_row(i, rows, &mut slot, &mut indices, &mut blocks);
            offsets.push(indices.len());
        }
        BlockMatrix {
            cols: other.cols,
            offsets,
            indices,
            blocks,
        }
    }

    /// Appends row `i` of `A B` to `indices` / `blocks`, `B` given by its
    /// rows (columns and blocks); `indices` and `blocks` only ever grow
    /// while `slot` (one entry per column of `B`) is in use.
    pub(crate) fn push_product_row<'b>(
        &self,
        i: usize,
        other: impl Fn(usize) -> (&'b [usize], &'b [Block]),
        slot: &mut [usize],
        indices: &mut Vec<usize>,
        blocks: &mut Vec<Block>,
    ) {
        let start = indices.len();
        for k in self.offsets[i]..self.offsets[i + 1] {
            let a = &self.blocks[k];
            let (columns, row) = other(self.indices[k]);
            for (&j, b) in columns.iter().zip(row) {
                let at = slot[j];
                if at == usize::MAX || at < start || indices[at] != j {
                    slot[j] = indices.len();
                    indices.push(j);
                    blocks.push(block_mul(a, b));
                } else {
                    block_mul_acc(a, b, &mut blocks[at]);
                }
            }
        }
    }

    /// Replaces a structurally symmetric matrix by `(A + A^T) / 2`, which
    /// removes the rounding asymmetry of a triple product `P^T A P`.
    pub fn symmetrize(&mut self) {
        for i in 0..self.rows() {
            for k in self.offsets[i]..self.offsets[i + 1] {
                let j = self.indices[k];
                if j < i {
                    continue;
                }
                if j == i {
                    let t = transpose(&self.blocks[k]);
                    for q in 0..16 {
                        self.blocks[k][q] = 0.5 * (self.blocks[k][q] + t[q]);
                    }
                    continue;
                }
                let Some(m) =
                    (self.offsets[j]..self.offsets[j + 1]).find(|&m| self.indices[m] == i)
                else {
                    continue;
                };
                let t = transpose(&self.blocks[m]);
                let mut avg = [0.0; 16];
                for q in 0..16 {
                    avg[q] = 0.5 * (self.blocks[k][q] + t[q]);
                }
                self.blocks[k] = avg;
                self.blocks[m] = transpose(&avg);
            }
        }
    }

    /// The diagonal block of each row (zero if absent).
    pub fn diagonal(&self) -> Vec<Block> {
        (0..self.rows())
            .map(|i| {
                (self.offsets[i]..self.offsets[i + 1])
                    .find(|&k| self.indices[k] == i)
                    .map_or([0.0; 16], |k| self.blocks[k])
            })
            .collect()
    }

    /// The lower triangle (row >= column) as scalar `(row, column, value)`
    /// entries, for a direct factorization.
    pub fn lower_entries(&self) -> Vec<(usize, usize, f64)> {
        let mut e = Vec::new();
        for i in 0..self.rows() {
            for k in self.offsets[i]..self.offsets[i + 1] {
                let j = self.indices[k];
                if j > i {
                    continue;
                }
                for r in 0..4 {
                    for c in 0..4 {
                        if 4 * i + r >= 4 * j + c {
                            e.push((4 * i + r, 4 * j + c, self.blocks[k][4 * r + c]));
                        }
                    }
                }
            }
        }
        e
    }

    /// One Gauss-Seidel sweep on `A x = b` with the inverses of the
    /// diagonal blocks, rows in ascending (`forward`) or descending order;
    /// a forward sweep before and a backward one after a coarse correction
    /// keep the cycle symmetric.
    pub fn gauss_seidel(
        &self,
        inverses: &crate::row_blocks::RowBlocks,
        b: &[f64],
        x: &mut [f64],
        forward: bool,
    ) {
        let n = self.rows();
        for step in 0..n {
            let i = if forward { step } else { n - 1 - step };
            let mut r = [b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]];
            for k in self.offsets[i]..self.offsets[i + 1] {
                let j = self.indices[k];
                if j != i {
                    let a = &self.blocks[k];
                    let xj = &x[4 * j..4 * j + 4];
                    for q in 0..4 {
                        r[q] -= a[4 * q] * xj[0]
                            + a[4 * q + 1] * xj[1]
                            + a[4 * q + 2] * xj[2]
                            + a[4 * q + 3] * xj[3];
                    }
                }
            }
            x[4 * i..4 * i + 4].copy_from_slice(&inverses.times(i, &r));
        }
    }
}

/// The inverse of a symmetric positive definite block, or a scaled identity
/// when it is (numerically) singular, which only an isolated tet without
/// neighbours or constraints could give.
pub fn invert_block(b: &Block) -> Block {
    // Unconstrained tets have a multiple of the identity.
    let scalar = (0..16).all(|k| {
        if k % 5 == 0 {
            b[k] == b[0]
        } else {
            b[k] == 0.0
        }
    });
    if scalar && b[0] > 0.0 {
        return scaled_identity(1.0 / b[0]);
    }
    let m = Matrix4::from_row_slice(b);
    let inv = m
        .cholesky()
        .map(|c| c.inverse())
        .unwrap_or_else(|| Matrix4::identity() / m.trace().abs().max(1e-300));
    let mut out = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            out[4 * r + c] = inv[(r, c)];
        }
    }
    out
}

/// `s` times the identity block.
pub fn scaled_identity(s: f64) -> Block {
    let mut b = [0.0; 16];
    for k in 0..4 {
        b[5 * k] = s;
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;
    use polycube_testkit::uniform;

    fn dense(m: &BlockMatrix) -> nalgebra::DMatrix<f64> {
        let mut d = nalgebra::DMatrix::zeros(4 * m.rows(), 4 * m.cols);
        for i in 0..m.rows() {
            for k in m.offsets[i]..m.offsets[i + 1] {
                let j = m.indices[k];
                for r in 0..4 {
                    for c in 0..4 {
                        d[(4 * i + r, 4 * j + c)] += m.blocks[k][4 * r + c];
                    }
                }
            }
        }
        d
    }

    fn sample(rows: usize, cols: usize, seed: u64) -> BlockMatrix {
        let mut s = seed;
        let mut next = || uniform(&mut s) - 0.5;
        let rows_v = (0..rows)
            .map(|i| {
                (0..cols)
                    .filter(|j| (i + 2 * j) % 3 != 1)
                    .map(|j| {
                        let mut b = [0.0; 16];
                        b.iter_mut().for_each(|v| *v = next());
                        (j, b)
                    })
                    .collect()
            })
            .collect();
        BlockMatrix::from_rows(cols, rows_v)
    }

    #[test]
    fn every_row_is_visited_once_with_its_own_index() {
        // Long enough to be split over the threads (on a machine with more than one).
        let rows = 2 * PARALLEL_ROWS + 3;
        let mut y = vec![-1.0; 4 * rows + 4];
        for_rows(&mut y, rows, |i, yi| {
            for (c, v) in yi.iter_mut().enumerate() {
                *v += (4 * i + c) as f64 + 1.0;
            }
        });
        for (k, v) in y[..4 * rows].iter().enumerate() {
            assert_eq!(*v, k as f64, "entry {k}");
        }
        assert_eq!(
            y[4 * rows..],
            [-1.0; 4],
            "rows past the count are left alone"
        );
    }

    #[test]
    fn the_product_equals_the_row_loop() {
        // Past PARALLEL_ROWS, so the rows are split over the threads: the
        // same bits as the loop on one thread.
        let rows = PARALLEL_ROWS + 7185;
        let mut s = 7u64;
        let mut next = || uniform(&mut s) - 0.5;
        let entries = (0..rows)
            .map(|i| {
                [i, (i * 7 + 3) % rows, (i * 31 + 11) % rows]
                    .into_iter()
                    .map(|j| {
                        let mut b = [0.0; 16];
                        b.iter_mut().for_each(|v| *v = next());
                        (j, b)
                    })
                    .collect()
            })
            .collect();
        let a = BlockMatrix::from_rows(rows, entries);
        let x: Vec<f64> = (0..4 * rows).map(|_| next()).collect();
        let mut y = vec![0.0; 4 * rows];
        a.apply(&x, &mut y);
        for i in 0..rows {
            let mut acc = [0.0; 4];
            for k in a.offsets[i]..a.offsets[i + 1] {
                let j = a.indices[k];
                block_mul_add(&a.blocks[k], &x[4 * j..4 * j + 4], &mut acc);
            }
            assert_eq!(acc, y[4 * i..4 * i + 4], "row {i}");
        }
    }

    #[test]
    fn products_and_transposes_match_dense_arithmetic() {
        let a = sample(5, 4, 1);
        let b = sample(4, 3, 2);
        let ab = a.multiply(&b);
        assert!((dense(&ab) - dense(&a) * dense(&b)).norm() < 1e-12);
        let mut s = a.transpose().multiply(&a);
        let before = dense(&s);
        s.symmetrize();
        assert!((dense(&s) - &before).norm() < 1e-12);
        assert!((dense(&s) - dense(&s).transpose()).norm() == 0.0);
        assert!((dense(&a.transpose()) - dense(&a).transpose()).norm() < 1e-15);
        let x: Vec<f64> = (0..16).map(|i| i as f64 * 0.3 - 2.0).collect();
        let mut y = vec![0.0; 20];
        a.apply(&x, &mut y);
        let yd = dense(&a) * nalgebra::DVector::from_vec(x.clone());
        assert!((nalgebra::DVector::from_vec(y.clone()) - yd).norm() < 1e-12);
        let mut z = vec![0.0; 16];
        a.apply_transpose(&y, &mut z);
        let zd = dense(&a).transpose() * nalgebra::DVector::from_vec(y);
        assert!((nalgebra::DVector::from_vec(z) - zd).norm() < 1e-12);
    }
}
