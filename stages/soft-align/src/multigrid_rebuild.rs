//! Rebuilding a multigrid hierarchy ([`crate::multigrid`]) for a matrix on
//! the same graph, as each rounding step's new constraints give: only the
//! diagonal blocks of the tets whose constraints changed differ.
//!
//! Row i of the smoothed prolongation depends on `D_i` alone, row i of
//! `A P` on the rows of `P` at i and its neighbours, and row I of the
//! Galerkin product `R (A P)` on the rows of `A P` in its support. So the
//! finest level's P, R and product change only near the changed tets;
//! those rows are recomputed by the same per-row code as a full build and
//! the others kept, which gives the full build's values bit for bit at a
//! fraction of its cost (the finest level's products were most of a
//! build). The coarser levels, 20 times smaller, are rebuilt whole.

use polycube_pipeline::StageError;

use super::{
    Level, Multigrid, Operator, Structure, coarse_weights, coarsen, smooth_row,
    tentative_prolongation,
};
use crate::block_sparse::{Block, BlockMatrix, invert_block, transposed};
use crate::multigrid_fine::FineMatrix;

impl Multigrid {
    /// A new hierarchy for `fine`, a matrix on the same graph as this one's
    /// (only the diagonal blocks differ, as when constraints change): the
    /// same as [`Multigrid::new`] would build, bit for bit, reusing the
    /// numbering, the aggregates and the coarsest ordering and symbolic
    /// factor, which depend on the graph alone, and every row of the finest
    /// level that the changed blocks do not reach. Falls back to
    /// [`Multigrid::new`] for another graph.
    pub fn rebuild(mut self, fine: FineMatrix) -> Result<Self, StageError> {
        if fine.offsets != self.input.0 || fine.neighbors != self.input.1 {
            return Self::new(fine);
        }
        let incremental = matches!(
            self.levels.first(),
            Some(Level {
                a: Operator::Fine(_),
                transfer: Some(_),
                galerkin: Some(_),
                ..
            })
        );
        let dirty = if incremental {
            self.update_finest(&fine)
        } else {
            None
        };
        let Some(dirty) = dirty else {
            let structure = Structure {
                order: self.order.clone(),
                aggregates: self.levels.iter().map(|l| l.aggregates.clone()).collect(),
                coarse: &self.coarse,
            };
            return Self::build(fine, Some(structure));
        };
        let known: Vec<(Vec<usize>, usize)> =
            self.levels.iter().map(|l| l.aggregates.clone()).collect();
        let (of, count) = &known[0];
        let weight = coarse_weights(of, *count, &vec![1.0; of.len()]);
        let below = if self.levels.len() > 1 {
            self.levels.truncate(2);
            self.levels.pop().map(|l| l.a)
        } else {
            None
        };
        let first = match below {
            Some(a) => a,
            None => std::mem::replace(&mut self.coarsest, Operator::Blocks(empty())),
        };
        let Operator::Blocks(mut first) = first else {
            return Err(StageError::Failed(
                "a coarse multigrid level is not a block matrix".into(),
            ));
        };
        let Some(galerkin) = self.levels[0].galerkin.as_ref() else {
            return Err(StageError::Failed(
                "the finest multigrid level lost its Galerkin product".into(),
            ));
        };
        for (i, j) in symmetrized_pairs(galerkin, &dirty) {
            set_symmetrized(&mut first, galerkin, i, j);
        }
        let coarsest = coarsen(
            &mut self.levels,
            Operator::Blocks(first),
            weight,
            Some(&known),
        );
        let Multigrid {
            order,
            input,
            levels,
            coarse,
            ..
        } = self;
        Self::finish(order, input, levels, coarsest, Some(&coarse))
    }

    /// Brings the finest level to `fine`'s diagonal: its matrix, inverses,
    /// prolongation, restriction and unsymmetrized Galerkin product, and
    /// returns the rows of that product that changed. None (leaving the
    /// level unusable) if a recomputed row's pattern differs from the kept
    /// one, which a graph of the same offsets and neighbours cannot give.
    fn update_finest(&mut self, fine: &FineMatrix) -> Option<Vec<usize>> {
        let order = &self.order;
        let level = &mut self.levels[0];
        let (Operator::Fine(a), Some(transfer), Some(galerkin)) =
            (&mut level.a, &mut level.transfer, &mut level.galerkin)
        else {
            return None;
        };
        let mut changed = Vec::new();
        for (t, &source) in order.iter().enumerate() {
            if a.diagonal.block(t) != fine.diagonal.block(source) {
                a.diagonal.set(t, fine.diagonal.block(source));
                let inverse = invert_block(&a.diagonal.block(t));
                level.inverses.set(t, inverse);
                transfer.inverses.set(t, inverse);
                changed.push(t);
            }
        }
        a.diagonal.pack();
        level.inverses.pack();
        transfer.inverses.pack();
        let (p, r) = (&mut level.p, &mut level.r);
        // Rows of P: those of A P_tent at the changed tets, smoothed.
        let (of, count) = &level.aggregates;
        let tentative = tentative_prolongation(of, *count, &transfer.weight);
        let mut slot = vec![usize::MAX; *count];
        let (mut indices, mut blocks) = (Vec::new(), Vec::new());
        for &t in &changed {
            let start = indices.len();
            a.push_product_row(t, &tentative, &mut slot, &mut indices, &mut blocks);
            let range = p.offsets[t]..p.offsets[t + 1];
            if indices[start..] != p.indices[range.clone()] {
                return None;
            }
            let own = (of[t], transfer.weight[t]);
            smooth_row(
                &mut blocks[start..],
                &indices[start..],
                &level.inverses.block(t),
                own,
            );
            p.blocks[range.clone()].copy_from_slice(&blocks[start..]);
            for k in range {
                let column = p.indices[k];
                let row = r.offsets[column]..r.offsets[column + 1];
                let Ok(at) = r.indices[row.clone()].binary_search(&t) else {
                    return None;
                };
                r.blocks[row.start + at] = transposed(&p.blocks[k]);
            }
        }
        // Rows of A P change at the changed tets and their neighbours, and
        // rows of R A P at the columns of those rows of P.
        let mut touched = vec![false; a.rows()];
        for &t in &changed {
            touched[t] = true;
            a.neighbors(t).iter().for_each(|&j| touched[j] = true);
        }
        let mut dirty = vec![false; *count];
        for (k, _) in touched.iter().enumerate().filter(|e| *e.1) {
            p.indices[p.offsets[k]..p.offsets[k + 1]]
                .iter()
                .for_each(|&c| dirty[c] = true);
        }
        let dirty: Vec<usize> = (0..*count).filter(|&c| dirty[c]).collect();
        // The rows of A P in the support of the dirty rows, each computed once.
        let mut row_of = vec![usize::MAX; a.rows()];
        let mut offsets = vec![0];
        let (mut indices, mut blocks) = (Vec::new(), Vec::new());
        let mut slot = vec![usize::MAX; *count];
        for &c in &dirty {
            for &k in &r.indices[r.offsets[c]..r.offsets[c + 1]] {
                if row_of[k] == usize::MAX {
                    row_of[k] = offsets.len() - 1;
                    a.push_product_row(k, p, &mut slot, &mut indices, &mut blocks);
                    offsets.push(indices.len());
                }
            }
        }
        let ap_row = |k: usize| {
            let range = offsets[row_of[k]]..offsets[row_of[k] + 1];
            (&indices[range.clone()], &blocks[range])
        };
        let mut slot = vec![usize::MAX; *count];
        let (mut row_indices, mut row_blocks) = (Vec::new(), Vec::new());
        for &c in &dirty {
            let start = row_indices.len();
            r.push_product_row(c, ap_row, &mut slot, &mut row_indices, &mut row_blocks);
            let range = galerkin.offsets[c]..galerkin.offsets[c + 1];
            if row_indices[start..] != galerkin.indices[range.clone()] {
                return None;
            }
            galerkin.blocks[range].copy_from_slice(&row_blocks[start..]);
        }
        Some(dirty)
    }
}

/// The positions `(row, column)`, row <= column, of the symmetrized product
/// that a change of the rows `dirty` of the unsymmetrized `galerkin` reaches.
fn symmetrized_pairs(galerkin: &BlockMatrix, dirty: &[usize]) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(usize, usize)> = dirty
        .iter()
        .flat_map(|&i| {
            galerkin.indices[galerkin.offsets[i]..galerkin.offsets[i + 1]]
                .iter()
                .map(move |&j| (i.min(j), i.max(j)))
        })
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    pairs
}

/// Sets the blocks (i, j) and (j, i), i <= j, of `symmetric` to those of
/// [`BlockMatrix::symmetrize`] applied to `galerkin`, of the same pattern.
fn set_symmetrized(symmetric: &mut BlockMatrix, galerkin: &BlockMatrix, i: usize, j: usize) {
    let find = |m: &BlockMatrix, r: usize, c: usize| {
        (m.offsets[r]..m.offsets[r + 1]).find(|&k| m.indices[k] == c)
    };
    let Some(k) = find(galerkin, i, j) else {
        // Only (j, i) is stored: symmetrizing leaves it as it is.
        if let Some(m) = find(galerkin, j, i) {
            symmetric.blocks[m] = galerkin.blocks[m];
        }
        return;
    };
    let Some(m) = find(galerkin, j, i) else {
        symmetric.blocks[k] = galerkin.blocks[k];
        return;
    };
    let t = transposed(&galerkin.blocks[m]);
    let mut avg: Block = [0.0; 16];
    for q in 0..16 {
        avg[q] = 0.5 * (galerkin.blocks[k][q] + t[q]);
    }
    symmetric.blocks[k] = avg;
    if m != k {
        symmetric.blocks[m] = transposed(&avg);
    }
}

fn empty() -> BlockMatrix {
    BlockMatrix {
        cols: 0,
        offsets: vec![0],
        indices: Vec::new(),
        blocks: Vec::new(),
    }
}
