//! One 4x4 block per row, for the diagonal blocks of the finest multigrid
//! level and their inverses. Only the tets an alignment constraint acts on
//! have a general block; every other one has a multiple of the identity
//! (its degree plus the shift, or the inverse of that), which is kept as
//! that one number, so a product with it reads 8 bytes instead of 128 and
//! makes 4 multiplications instead of 16. At 50K tets three tets in four or
//! more are unconstrained. The general blocks are kept packed in row order:
//! read from a full array by row, their loads missed the cache and stage I
//! got slower (torus-50k 6.9 -> 7.5 s).

use crate::block_sparse::{Block, scaled_identity};

/// Blocks by row, with the multiples of the identity recognised.
#[derive(Debug, Clone)]
pub struct RowBlocks {
    /// Per row: `s` when the block is exactly `s I`, else NaN.
    multiple: Vec<f64>,
    /// Per row with NaN in `multiple`: where its block is in `general`.
    general_at: Vec<u32>,
    /// The general blocks, in row order after [`RowBlocks::pack`]: a sweep
    /// over the rows reads them in order, as the prefetcher expects.
    general: Vec<Block>,
    /// Whether [`RowBlocks::set`] appended a block out of row order.
    unpacked: bool,
}

/// `s` when `b` is exactly `s I` (every entry off the diagonal zero, the
/// diagonal's four equal), else NaN.
fn identity_multiple(b: &Block) -> f64 {
    let scalar = (0..16).all(|k| {
        if k % 5 == 0 {
            b[k] == b[0]
        } else {
            b[k] == 0.0
        }
    });
    if scalar { b[0] } else { f64::NAN }
}

impl RowBlocks {
    /// The blocks `blocks`, row `i` the `i`-th.
    pub fn new(blocks: Vec<Block>) -> Self {
        let multiple: Vec<f64> = blocks.iter().map(identity_multiple).collect();
        let mut general = Vec::new();
        let general_at = blocks
            .iter()
            .zip(&multiple)
            .map(|(b, s)| {
                if s.is_nan() {
                    general.push(*b);
                    (general.len() - 1) as u32
                } else {
                    u32::MAX
                }
            })
            .collect();
        RowBlocks {
            multiple,
            general_at,
            general,
            unpacked: false,
        }
    }

    /// Puts the general blocks back in row order after [`RowBlocks::set`]
    /// appended some (nothing to do otherwise).
    pub fn pack(&mut self) {
        if self.unpacked {
            *self = RowBlocks::new(self.blocks());
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.multiple.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.multiple.is_empty()
    }

    /// The block of row `i`.
    pub fn block(&self, i: usize) -> Block {
        let s = self.multiple[i];
        if s.is_nan() {
            self.general[self.general_at[i] as usize]
        } else {
            scaled_identity(s)
        }
    }

    /// Every block, by row.
    pub fn blocks(&self) -> Vec<Block> {
        (0..self.len()).map(|i| self.block(i)).collect()
    }

    /// Replaces the block of row `i`. A row that becomes general gets its
    /// block appended out of row order; [`RowBlocks::pack`] after a batch
    /// of changes restores the order.
    pub fn set(&mut self, i: usize, block: Block) {
        let multiple = identity_multiple(&block);
        let was_general = self.multiple[i].is_nan();
        self.multiple[i] = multiple;
        if multiple.is_nan() {
            if was_general {
                self.general[self.general_at[i] as usize] = block;
            } else {
                self.general_at[i] = self.general.len() as u32;
                self.general.push(block);
                self.unpacked = true;
            }
        }
    }

    /// `B_i x` for the block `B_i` of row `i` and four entries `x`. For a
    /// multiple of the identity this is the general product's value (its
    /// zero terms add nothing), but for the sign of a zero.
    #[inline(always)]
    pub fn times(&self, i: usize, x: &[f64]) -> [f64; 4] {
        let s = self.multiple[i];
        if s.is_nan() {
            let d = &self.general[self.general_at[i] as usize];
            let mut y = [0.0; 4];
            for (r, yr) in y.iter_mut().enumerate() {
                *yr = d[4 * r] * x[0]
                    + d[4 * r + 1] * x[1]
                    + d[4 * r + 2] * x[2]
                    + d[4 * r + 3] * x[3];
            }
            y
        } else {
            [s * x[0], s * x[1], s * x[2], s * x[3]]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn general_times(b: &Block, x: &[f64]) -> [f64; 4] {
        let mut y = [0.0; 4];
        for r in 0..4 {
            y[r] =
                b[4 * r] * x[0] + b[4 * r + 1] * x[1] + b[4 * r + 2] * x[2] + b[4 * r + 3] * x[3];
        }
        y
    }

    #[test]
    fn products_equal_the_general_product_for_either_kind_of_block() {
        let mut general = scaled_identity(4.0);
        general[1] = 0.25;
        general[4] = 0.25;
        let mut equal_but_not_diagonal = scaled_identity(3.0);
        equal_but_not_diagonal[7] = 1e-300;
        let blocks = vec![
            scaled_identity(4.000_000_001),
            general,
            equal_but_not_diagonal,
            scaled_identity(-0.5),
        ];
        let mut rows = RowBlocks::new(blocks.clone());
        let x = [0.3, -1.7, 2.5e-9, 11.0];
        for (i, b) in blocks.iter().enumerate() {
            assert_eq!(rows.times(i, &x), general_times(b, &x), "row {i}");
        }
        assert!(rows.multiple[0] == 4.000_000_001 && rows.multiple[3] == -0.5);
        assert!(rows.multiple[1].is_nan() && rows.multiple[2].is_nan());
        // Setting a row re-classifies it.
        rows.set(0, general);
        rows.set(1, scaled_identity(2.0));
        assert_eq!(rows.times(0, &x), general_times(&general, &x));
        assert_eq!(rows.times(1, &x), [0.6, -3.4, 5e-9, 22.0]);
        assert!(rows.multiple[0].is_nan() && rows.multiple[1] == 2.0);
        assert_eq!(rows.block(1), scaled_identity(2.0));
        assert!(rows.unpacked);
        let expected = [general, scaled_identity(2.0), blocks[2], blocks[3]];
        assert_eq!(rows.blocks(), expected);
        rows.pack();
        assert!(!rows.unpacked);
        assert_eq!(rows.blocks(), expected);
        let fresh = RowBlocks::new(expected.to_vec());
        assert_eq!(
            (&rows.general_at, &rows.general),
            (&fresh.general_at, &fresh.general)
        );
        for i in 0..4 {
            assert_eq!(
                rows.times(i, &x),
                general_times(&rows.block(i), &x),
                "row {i}"
            );
        }
    }
}
