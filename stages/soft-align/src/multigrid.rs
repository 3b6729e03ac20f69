//! A smoothed-aggregation multigrid preconditioner for the quaternion field
//! matrix `M + s I` (Sec. 5.1-5.2), 4 unknowns per node.
//!
//! Why multigrid: a Cholesky factor of the 4n x 4n matrix costs seconds to
//! tens of seconds at 50K tets and must be redone whenever the constraints
//! change; the scalar Laplacian misses the penalty's anisotropy (it pins
//! two of four components per labelled tet), which is exactly what the
//! smooth low-energy fields consist of. Aggregates of tets with their 4x4
//! Galerkin blocks `P^T A P` keep the penalty's directions on every level,
//! and block Gauss-Seidel with exact 4x4 diagonal blocks resolves them
//! locally.
//!
//! Everything is determined by element indices and matrix values, and the
//! coarse spaces are aggregate-wise constants times the identity on R^4, so
//! turning the input (which conjugates every block by one orthogonal 4x4
//! matrix) turns the preconditioner the same way.

use polycube_pipeline::StageError;

use crate::aggregation::{aggregate, squared};
use crate::block_sparse::{Block, BlockMatrix, invert_block, scaled_identity};
pub use crate::multigrid_fine::FineMatrix;
use crate::multigrid_fine::{FineTransfer, PROLONGATION_DAMPING, breadth_first_order};
use crate::row_blocks::RowBlocks;
use crate::sparse_cholesky::CholeskyFactor;

/// A level's matrix: the structured finest one or a general block matrix.
#[derive(Debug)]
enum Operator {
    Fine(FineMatrix),
    Blocks(BlockMatrix),
}

impl Operator {
    fn rows(&self) -> usize {
        match self {
            Operator::Fine(f) => f.rows(),
            Operator::Blocks(b) => b.rows(),
        }
    }

    fn apply(&self, x: &[f64], y: &mut [f64]) {
        match self {
            Operator::Fine(f) => f.apply(x, y),
            Operator::Blocks(b) => b.apply(x, y),
        }
    }

    fn gauss_seidel(&self, inverses: &RowBlocks, b: &[f64], x: &mut [f64], forward: bool) {
        match self {
            Operator::Fine(f) => f.gauss_seidel(inverses, b, x, forward),
            Operator::Blocks(m) => m.gauss_seidel(inverses, b, x, forward),
        }
    }

    fn multiply(&self, b: &BlockMatrix) -> BlockMatrix {
        match self {
            Operator::Fine(f) => f.multiply(b),
            Operator::Blocks(m) => m.multiply(b),
        }
    }

    fn diagonal(&self) -> Vec<Block> {
        match self {
            Operator::Fine(f) => f.diagonal.blocks(),
            Operator::Blocks(b) => b.diagonal(),
        }
    }

    fn graph(&self) -> std::borrow::Cow<'_, BlockMatrix> {
        match self {
            Operator::Fine(f) => std::borrow::Cow::Owned(BlockMatrix {
                cols: f.rows(),
                offsets: f.offsets.clone(),
                indices: f.neighbors.clone(),
                blocks: Vec::new(),
            }),
            Operator::Blocks(b) => std::borrow::Cow::Borrowed(b),
        }
    }

    fn lower_entries(&self) -> Vec<(usize, usize, f64)> {
        match self {
            Operator::Fine(f) => f.as_blocks().lower_entries(),
            Operator::Blocks(b) => b.lower_entries(),
        }
    }
}

/// One level: its matrix, the inverses of its diagonal blocks, and the
/// prolongation from the next coarser level with its transpose.
#[derive(Debug)]
struct Level {
    a: Operator,
    /// The aggregate of each node and their number.
    aggregates: (Vec<usize>, usize),
    inverses: RowBlocks,
    p: BlockMatrix,
    r: BlockMatrix,
    /// On the finest level, `p` and `r` applied without their blocks.
    transfer: Option<FineTransfer>,
    /// On the finest level, `r a p` before symmetrizing, which a rebuild
    /// updates row by row.
    galerkin: Option<BlockMatrix>,
}

impl Level {
    fn restrict(&self, r: &[f64], out: &mut [f64]) {
        match (&self.transfer, &self.a) {
            (Some(t), Operator::Fine(f)) => t.restrict(f, r, out),
            _ => self.r.apply(r, out),
        }
    }

    fn prolong(&self, c: &[f64], x: &mut [f64]) {
        match (&self.transfer, &self.a) {
            (Some(t), Operator::Fine(f)) => t.prolong(f, c, x),
            _ => add_prolonged(&self.p, c, x),
        }
    }
}

/// The multigrid hierarchy of one matrix.
#[derive(Debug)]
pub struct Multigrid {
    /// `order[i]`: the tet numbered `i` inside the hierarchy.
    order: Vec<usize>,
    /// The input graph's offsets and neighbours, to recognise an update of
    /// the same graph.
    input: (Vec<usize>, Vec<usize>),
    levels: Vec<Level>,
    /// The coarsest matrix and its factor.
    coarsest: Operator,
    coarse: CholeskyFactor,
    /// Scratch vectors per level: right-hand side, solution, residual.
    scratch: std::cell::RefCell<Scratch>,
}

/// Work vectors of one cycle: per level right-hand side, solution and
/// residual, and the coarsest right-hand side.
#[derive(Debug)]
struct Scratch {
    levels: Vec<[Vec<f64>; 3]>,
    coarse: Vec<f64>,
}

/// Levels stop once a level has at most this many nodes; it is factored.
pub const COARSEST_NODES: usize = 400;

const COARSEST_MATRIX: &str = "coarsest multigrid matrix";

/// What a rebuild on the same graph keeps: the tet numbering, the aggregates
/// per level, and the coarsest factor, whose ordering and symbolic factor
/// serve again while the aggregates (hence the coarsest pattern) do.
struct Structure<'a> {
    order: Vec<usize>,
    aggregates: Vec<(Vec<usize>, usize)>,
    coarse: &'a CholeskyFactor,
}

impl Multigrid {
    /// Builds the hierarchy of the symmetric positive definite `fine`.
    pub fn new(fine: FineMatrix) -> Result<Self, StageError> {
        Self::build(fine, None)
    }

    fn build(fine: FineMatrix, structure: Option<Structure<'_>>) -> Result<Self, StageError> {
        let (order, known, previous) = match structure {
            Some(s) => (s.order, Some(s.aggregates), Some(s.coarse)),
            None => (breadth_first_order(&fine), None, None),
        };
        let mut position = vec![0; order.len()];
        for (i, &old) in order.iter().enumerate() {
            position[old] = i;
        }
        let input = (fine.offsets.clone(), fine.neighbors.clone());
        let fine = fine.permuted(&order, &position);
        // Weight of the near-null vectors (constants) per node.
        let weight = vec![1.0; fine.rows()];
        let mut levels = Vec::new();
        let coarsest = coarsen(&mut levels, Operator::Fine(fine), weight, known.as_deref());
        Self::finish(order, input, levels, coarsest, previous)
    }

    /// The hierarchy of `levels` above `coarsest`, which is factored anew
    /// (with the ordering and symbolic factor of `previous` when its
    /// pattern is the same).
    fn finish(
        order: Vec<usize>,
        input: (Vec<usize>, Vec<usize>),
        levels: Vec<Level>,
        coarsest: Operator,
        previous: Option<&CholeskyFactor>,
    ) -> Result<Self, StageError> {
        let (n, entries) = (4 * coarsest.rows(), coarsest.lower_entries());
        let coarse = match previous {
            Some(f) => f.refactor(n, &entries, COARSEST_MATRIX)?,
            None => CholeskyFactor::from_lower(n, &entries, COARSEST_MATRIX)?,
        };
        let scratch = levels
            .iter()
            .map(|l| {
                let n = 4 * l.a.rows();
                [vec![0.0; n], vec![0.0; n], vec![0.0; n]]
            })
            .collect();
        Ok(Multigrid {
            order,
            input,
            levels,
            coarsest,
            coarse,
            scratch: std::cell::RefCell::new(Scratch {
                levels: scratch,
                coarse: vec![0.0; n],
            }),
        })
    }

    /// Replaces the finest matrix by `fine` (same graph; only diagonal
    /// blocks may differ, as when constraints change) and carries the change
    /// through every coarse level as `P^T (A' - A) P`, so each level stays
    /// the Galerkin product of its finer one with the prolongations built
    /// for the earlier matrix, and refactors the coarsest level. Only the
    /// prolongations' smoothing is then stale, which costs a little
    /// convergence. Returns false (and may leave the hierarchy unusable)
    /// when the graph differs; the caller must then build a new one.
    pub fn update_fine(&mut self, fine: &FineMatrix) -> Result<bool, StageError> {
        let mut delta: Vec<(usize, usize, Block)> = Vec::new();
        {
            let (a, inverses) = match self.levels.first_mut() {
                Some(level) => (&mut level.a, Some(&mut level.inverses)),
                None => (&mut self.coarsest, None),
            };
            let Operator::Fine(f) = a else {
                return Ok(false);
            };
            if self.input.0 != fine.offsets || self.input.1 != fine.neighbors {
                return Ok(false);
            }
            for (t, &source) in self.order.iter().enumerate() {
                let new = fine.diagonal.block(source);
                let old = f.diagonal.block(t);
                if old != new {
                    let mut d = [0.0; 16];
                    for q in 0..16 {
                        d[q] = new[q] - old[q];
                    }
                    delta.push((t, t, d));
                    f.diagonal.set(t, new);
                }
            }
            f.diagonal.pack();
            if let Some(inverses) = inverses {
                for &(t, _, _) in &delta {
                    inverses.set(t, invert_block(&f.diagonal.block(t)));
                }
                inverses.pack();
            }
        }
        if delta.is_empty() {
            return Ok(true);
        }
        // The prolongations stay those of the earlier matrix, so the finest
        // level no longer matches what a rebuild updates row by row.
        if let Some(level) = self.levels.first_mut() {
            level.galerkin = None;
        }
        for l in 0..self.levels.len() {
            delta = galerkin_delta(&self.levels[l].p, &delta);
            let (a, inverses) = match self.levels.get_mut(l + 1) {
                Some(level) => (&mut level.a, Some(&mut level.inverses)),
                None => (&mut self.coarsest, None),
            };
            let Operator::Blocks(m) = a else {
                return Ok(false);
            };
            for &(i, j, ref d) in &delta {
                let Some(k) = (m.offsets[i]..m.offsets[i + 1]).find(|&k| m.indices[k] == j) else {
                    return Ok(false);
                };
                for q in 0..16 {
                    m.blocks[k][q] += d[q];
                }
            }
            if let Some(inverses) = inverses {
                for &(i, j, _) in &delta {
                    if i == j {
                        let k = (m.offsets[i]..m.offsets[i + 1])
                            .find(|&k| m.indices[k] == i)
                            .expect("just updated");
                        inverses.set(i, invert_block(&m.blocks[k]));
                    }
                }
                inverses.pack();
            }
        }
        self.coarse = self.coarse.refactor(
            4 * self.coarsest.rows(),
            &self.coarsest.lower_entries(),
            COARSEST_MATRIX,
        )?;
        Ok(true)
    }

    /// Number of levels including the factored one.
    pub fn depth(&self) -> usize {
        self.levels.len() + 1
    }

    /// Per level: block rows and stored blocks of the prolongation.
    pub fn sizes(&self) -> Vec<(usize, usize)> {
        self.levels
            .iter()
            .map(|l| (l.a.rows(), l.p.blocks.len()))
            .collect()
    }

    /// Unknowns of the factored coarsest level.
    pub fn coarsest_size(&self) -> usize {
        4 * self.coarsest.rows()
    }

    /// The finest matrix `M + s I`, in the hierarchy's tet order.
    pub fn fine_matrix(&self) -> &FineMatrix {
        let a = self.levels.first().map_or(&self.coarsest, |l| &l.a);
        match a {
            Operator::Fine(f) => f,
            Operator::Blocks(_) => unreachable!("the finest level is always structured"),
        }
    }

    /// `v` (4 values per tet, input order) in the hierarchy's tet order.
    pub fn to_internal(&self, v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; v.len()];
        for (i, &old) in self.order.iter().enumerate() {
            out[4 * i..4 * i + 4].copy_from_slice(&v[4 * old..4 * old + 4]);
        }
        out
    }

    /// The inverse of [`Multigrid::to_internal`].
    pub fn to_external(&self, v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; v.len()];
        for (i, &old) in self.order.iter().enumerate() {
            out[4 * old..4 * old + 4].copy_from_slice(&v[4 * i..4 * i + 4]);
        }
        out
    }

    /// `x <- B b` for the symmetric V(1,1)-cycle `B ~ A^-1`, input order.
    pub fn apply(&self, b: &[f64], x: &mut [f64]) {
        let y = self.to_internal(b);
        let mut z = vec![0.0; b.len()];
        self.apply_internal(&y, &mut z);
        x.copy_from_slice(&self.to_external(&z));
    }

    /// [`Multigrid::apply`] on vectors in the hierarchy's tet order.
    pub fn apply_internal(&self, b: &[f64], x: &mut [f64]) {
        if self.levels.is_empty() {
            x.copy_from_slice(b);
            self.coarse.solve_in_place(x, 1);
            return;
        }
        let mut scratch = self.scratch.borrow_mut();
        scratch.levels[0][0].copy_from_slice(b);
        self.cycle(0, &mut scratch);
        x.copy_from_slice(&scratch.levels[0][1]);
    }

    /// Solves level `l` for the right-hand side in its scratch slot 0 into
    /// slot 1 (slot 2 holds the residual).
    fn cycle(&self, l: usize, scratch: &mut Scratch) {
        let level = &self.levels[l];
        {
            let [rhs, sol, res] = &mut scratch.levels[l];
            sol.iter_mut().for_each(|v| *v = 0.0);
            level.a.gauss_seidel(&level.inverses, rhs, sol, true);
            level.a.apply(sol, res);
            for (ri, bi) in res.iter_mut().zip(rhs.iter()) {
                *ri = bi - *ri;
            }
        }
        if l + 1 == self.levels.len() {
            level.restrict(&scratch.levels[l][2], &mut scratch.coarse);
            self.coarse.solve_in_place(&mut scratch.coarse, 1);
            level.prolong(&scratch.coarse, &mut scratch.levels[l][1]);
        } else {
            let (here, below) = scratch.levels.split_at_mut(l + 1);
            level.restrict(&here[l][2], &mut below[0][0]);
            self.cycle(l + 1, scratch);
            let (here, below) = scratch.levels.split_at_mut(l + 1);
            level.prolong(&below[0][1], &mut here[l][1]);
        }
        let [rhs, sol, _] = &mut scratch.levels[l];
        level.a.gauss_seidel(&level.inverses, rhs, sol, false);
    }
}

/// Adds levels to `levels` from `current` (with near-null weights
/// `weight`) until a level is small enough to factor, and returns that
/// one. `known` holds the aggregates of every level, if known; level `l`
/// is aggregated anew otherwise.
fn coarsen(
    levels: &mut Vec<Level>,
    mut current: Operator,
    mut weight: Vec<f64>,
    known: Option<&[(Vec<usize>, usize)]>,
) -> Operator {
    while current.rows() > COARSEST_NODES {
        // On the tet graph (degree 4) plain aggregates hold about 7
        // tets; aggregating within two steps gives about 20, which
        // measured 1.6x faster preconditioned solves at 50K tets (a
        // cycle 2x cheaper, 30% more iterations).
        let (of, count) = match known.and_then(|k| k.get(levels.len())) {
            Some(a) => a.clone(),
            None if levels.is_empty() => aggregate(&squared(&current.graph())),
            None => aggregate(&current.graph()),
        };
        if count * 10 > current.rows() * 9 {
            // Aggregation stalled (a graph without edges): stop here.
            break;
        }
        let coarse_weight = coarse_weights(&of, count, &weight);
        let scale: Vec<f64> = (0..of.len())
            .map(|i| weight[i] / coarse_weight[of[i]])
            .collect();
        let tentative = tentative_prolongation(&of, count, &scale);
        let inverses = RowBlocks::new(current.diagonal().iter().map(invert_block).collect());
        // P = (I - omega D^-1 A) P_tent.
        let mut p = current.multiply(&tentative);
        for i in 0..p.rows() {
            let range = p.offsets[i]..p.offsets[i + 1];
            let own = (of[i], scale[i]);
            smooth_row(
                &mut p.blocks[range.clone()],
                &p.indices[range],
                &inverses.block(i),
                own,
            );
        }
        let r = p.transpose();
        let mut coarse = r.multiply(&current.multiply(&p));
        let fine = matches!(current, Operator::Fine(_));
        let galerkin = fine.then(|| coarse.clone());
        coarse.symmetrize();
        let transfer = fine.then(|| FineTransfer {
            aggregate: of.clone(),
            weight: scale,
            inverses: inverses.clone(),
        });
        levels.push(Level {
            aggregates: (of, count),
            a: current,
            inverses,
            p,
            r,
            transfer,
            galerkin,
        });
        current = Operator::Blocks(coarse);
        weight = coarse_weight;
    }
    current
}

/// The near-null weights of the aggregates `of` (`count` of them) of nodes
/// weighted `weight`: the norm of their nodes' weights.
fn coarse_weights(of: &[usize], count: usize, weight: &[f64]) -> Vec<f64> {
    let mut coarse_weight = vec![0.0; count];
    for (i, &g) in of.iter().enumerate() {
        coarse_weight[g] += weight[i] * weight[i];
    }
    coarse_weight.iter_mut().for_each(|w| *w = f64::sqrt(*w));
    coarse_weight
}

/// The tentative prolongation: node i's weight `scale[i]` times the
/// identity, in the column of its aggregate `of[i]`.
fn tentative_prolongation(of: &[usize], count: usize, scale: &[f64]) -> BlockMatrix {
    BlockMatrix {
        cols: count,
        offsets: (0..=of.len()).collect(),
        indices: of.to_vec(),
        blocks: scale.iter().map(|&s| scaled_identity(s)).collect(),
    }
}

/// Turns row i of `A P_tent` (`blocks` in columns `columns`) into row i of
/// `P = (I - omega D^-1 A) P_tent`, given `D_i^-1` and `own`: i's aggregate
/// and tentative weight.
fn smooth_row(blocks: &mut [Block], columns: &[usize], inverse: &Block, own: (usize, f64)) {
    for (b, &c) in blocks.iter_mut().zip(columns) {
        let mut s = crate::block_sparse::block_mul(inverse, b);
        s.iter_mut().for_each(|v| *v *= -PROLONGATION_DAMPING);
        if c == own.0 {
            for q in 0..4 {
                s[5 * q] += own.1;
            }
        }
        *b = s;
    }
}

/// `P^T D P` for a sparse `D` given as `(row, column, block)` entries,
/// returned the same way with one entry per position.
fn galerkin_delta(p: &BlockMatrix, delta: &[(usize, usize, Block)]) -> Vec<(usize, usize, Block)> {
    let mut out: std::collections::HashMap<(usize, usize), Block> =
        std::collections::HashMap::new();
    for &(i, j, ref d) in delta {
        for k1 in p.offsets[i]..p.offsets[i + 1] {
            let pa_t = crate::block_sparse::transposed(&p.blocks[k1]);
            let left = crate::block_sparse::block_mul(&pa_t, d);
            for k2 in p.offsets[j]..p.offsets[j + 1] {
                let b = crate::block_sparse::block_mul(&left, &p.blocks[k2]);
                let e = out
                    .entry((p.indices[k1], p.indices[k2]))
                    .or_insert([0.0; 16]);
                for q in 0..16 {
                    e[q] += b[q];
                }
            }
        }
    }
    let mut v: Vec<(usize, usize, Block)> = out.into_iter().map(|((i, j), b)| (i, j, b)).collect();
    // A fixed order keeps the sums below reproducible run to run.
    v.sort_by_key(|e| (e.0, e.1));
    v
}

/// `x += P c`.
fn add_prolonged(p: &BlockMatrix, c: &[f64], x: &mut [f64]) {
    for i in 0..p.rows() {
        for k in p.offsets[i]..p.offsets[i + 1] {
            let j = p.indices[k];
            let b = &p.blocks[k];
            for r in 0..4 {
                x[4 * i + r] += b[4 * r] * c[4 * j]
                    + b[4 * r + 1] * c[4 * j + 1]
                    + b[4 * r + 2] * c[4 * j + 2]
                    + b[4 * r + 3] * c[4 * j + 3];
            }
        }
    }
}

#[path = "multigrid_rebuild.rs"]
mod rebuild;

#[cfg(test)]
#[path = "multigrid_tests.rs"]
mod tests;
