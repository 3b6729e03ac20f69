//! The quadratic form of the quaternion field (Sec. 5.1-5.2):
//! `q^T M q = sum_ij |q_i - q_j|^2 + omega (n_i / n_b) sum_i |A_i q_i|^2`
//! with `M = L (x) I_4 + w sum_i A_i^T A_i`. The first sum runs over
//! interior facets that are not cut facets (the cut-open chart lets the
//! field turn around a handle), with uniform weights; the second over
//! labelled boundary facets. [`crate::unit_field`] minimises it over unit
//! quaternions per tet, [`crate::field_eigenvector`] over unit vectors of
//! R^4n (the paper's relaxation, eq. 3).

use nalgebra::{Matrix4, SymmetricEigen};

use polycube_mesh::{NONE, TetMesh, Vec3};
use polycube_pipeline::{Axis, Cut};

use crate::quaternion::{IDENTITY, Quat, constraint_projector, normalized};

pub use crate::field_eigenvector::{FieldPreconditioner, solve_field};

/// The dual graph of the cut-open mesh: tets adjacent across interior facets
/// that are not cut.
#[derive(Debug, Clone)]
pub struct FieldGraph {
    offsets: Vec<usize>,
    neighbors: Vec<usize>,
    /// Number of smoothness terms (interior, non-cut facets): the paper's `n_i`.
    pub smooth_facets: usize,
    /// Number of boundary facets: the paper's `n_b`.
    pub boundary_facets: usize,
}

impl FieldGraph {
    /// The graph of `mesh` opened along `cut` (none: the whole mesh).
    pub fn new(mesh: &TetMesh, cut: Option<&Cut>) -> Self {
        let conn = mesh.conn();
        let mut is_cut = vec![false; conn.facets.len()];
        if let Some(cut) = cut {
            for &f in &cut.cut_facets {
                is_cut[f] = true;
            }
        }
        let n = mesh.tet_count();
        let mut offsets = vec![0; n + 1];
        let mut neighbors = Vec::with_capacity(4 * n);
        let mut smooth_facets = 0;
        for t in 0..n {
            for k in 0..4 {
                let other = conn.tet_neighbors[t][k];
                if other != NONE && !is_cut[conn.tet_facets[t][k]] {
                    neighbors.push(other);
                    if other > t {
                        smooth_facets += 1;
                    }
                }
            }
            offsets[t + 1] = neighbors.len();
        }
        FieldGraph {
            offsets,
            neighbors,
            smooth_facets,
            boundary_facets: conn.boundary.len(),
        }
    }

    /// Number of tets.
    pub fn tets(&self) -> usize {
        self.offsets.len() - 1
    }

    /// The neighbours of tet `t`.
    pub fn neighbors(&self, t: usize) -> &[usize] {
        &self.neighbors[self.offsets[t]..self.offsets[t + 1]]
    }

    /// The lower triangle of the scalar Laplacian plus `diagonal`.
    pub(crate) fn scalar_entries(&self, diagonal: &[f64]) -> Vec<(usize, usize, f64)> {
        let mut e = Vec::with_capacity(self.neighbors.len() / 2 + self.tets());
        for t in 0..self.tets() {
            e.push((t, t, self.neighbors(t).len() as f64 + diagonal[t]));
            for &s in self.neighbors(t) {
                if s < t {
                    e.push((t, s, -1.0));
                }
            }
        }
        e
    }
}

/// One alignment constraint: the tet of a labelled boundary facet, the
/// facet's unit normal and its axis.
#[derive(Debug, Clone, Copy)]
pub struct Alignment {
    /// The tet holding the facet.
    pub tet: usize,
    /// The facet's outward unit normal (input geometry).
    pub normal: Vec3,
    /// Its label.
    pub axis: Axis,
}

/// The matrix `M` of the eigenproblem for one set of constraints.
#[derive(Debug, Clone)]
pub struct FieldSystem<'a> {
    graph: &'a FieldGraph,
    /// `omega n_i / n_b`.
    pub weight: f64,
    /// Per tet: its penalty block (sum of `w A^T A`), or `None`.
    blocks: Vec<Option<Matrix4<f64>>>,
    constrained: usize,
}

impl<'a> FieldSystem<'a> {
    /// `M` for `alignments` with penalty factor `omega`.
    pub fn new(graph: &'a FieldGraph, alignments: &[Alignment], omega: f64) -> Self {
        let weight = omega * graph.smooth_facets as f64 / graph.boundary_facets.max(1) as f64;
        let mut blocks: Vec<Option<Matrix4<f64>>> = vec![None; graph.tets()];
        for a in alignments {
            let p = constraint_projector(&a.normal, a.axis) * weight;
            let b = blocks[a.tet].get_or_insert_with(Matrix4::zeros);
            *b += p;
        }
        let constrained = blocks.iter().filter(|b| b.is_some()).count();
        FieldSystem {
            graph,
            weight,
            blocks,
            constrained,
        }
    }

    /// Size of the problem (4 per tet).
    pub fn dimension(&self) -> usize {
        4 * self.graph.tets()
    }

    /// Number of tets with a constraint.
    pub fn constrained_tets(&self) -> usize {
        self.constrained
    }

    /// `y = M x`, rows on all threads for a large mesh (the same bits).
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        crate::block_sparse::for_rows(y, self.graph.tets(), |t, yt| {
            let nb = self.graph.neighbors(t);
            let d = nb.len() as f64;
            let mut acc = [
                d * x[4 * t],
                d * x[4 * t + 1],
                d * x[4 * t + 2],
                d * x[4 * t + 3],
            ];
            for &s in nb {
                for c in 0..4 {
                    acc[c] -= x[4 * s + c];
                }
            }
            if let Some(b) = &self.blocks[t] {
                for r in 0..4 {
                    for c in 0..4 {
                        acc[r] += b[(r, c)] * x[4 * t + c];
                    }
                }
            }
            yt.copy_from_slice(&acc);
        });
    }

    /// An upper bound of the largest eigenvalue (Gershgorin).
    pub fn norm_bound(&self) -> f64 {
        let max_degree = (0..self.graph.tets())
            .map(|t| self.graph.neighbors(t).len())
            .max()
            .unwrap_or(0);
        let max_block = self
            .blocks
            .iter()
            .flatten()
            .map(|b| b.abs().row_sum().max())
            .fold(0.0, f64::max);
        2.0 * max_degree as f64 + max_block
    }

    /// The lower triangle of the scalar stand-in `L + D' + shift I` of `M`,
    /// `D'` the mean over components of each tet's penalty block.
    pub(crate) fn scalar_entries(&self, shift: f64) -> Vec<(usize, usize, f64)> {
        let diag: Vec<f64> = self
            .blocks
            .iter()
            .map(|b| shift + b.map(|m| 0.25 * m.trace()).unwrap_or(0.0))
            .collect();
        self.graph.scalar_entries(&diag)
    }

    /// The lower triangle of `M + shift I` in tet-major order (row `4t + c`).
    pub fn lower_entries(&self, shift: f64) -> Vec<(usize, usize, f64)> {
        let mut e = Vec::with_capacity(4 * self.graph.neighbors.len() / 2 + 16 * self.graph.tets());
        for t in 0..self.graph.tets() {
            let nb = self.graph.neighbors(t);
            for r in 0..4 {
                let mut diag = nb.len() as f64 + shift;
                if let Some(b) = &self.blocks[t] {
                    diag += b[(r, r)];
                    for c in 0..r {
                        e.push((4 * t + r, 4 * t + c, b[(r, c)]));
                    }
                }
                e.push((4 * t + r, 4 * t + r, diag));
                for &s in nb {
                    if s < t {
                        e.push((4 * t + r, 4 * s + r, -1.0));
                    }
                }
            }
        }
        e
    }

    /// `M + shift I` for the multigrid: its diagonal blocks and the graph.
    pub fn fine_matrix(&self, shift: f64) -> crate::multigrid::FineMatrix {
        let diagonal = (0..self.graph.tets())
            .map(|t| {
                let mut d = crate::block_sparse::scaled_identity(
                    self.graph.neighbors(t).len() as f64 + shift,
                );
                if let Some(b) = &self.blocks[t] {
                    for r in 0..4 {
                        for c in 0..4 {
                            d[4 * r + c] += b[(r, c)];
                        }
                    }
                }
                d
            })
            .collect();
        crate::multigrid::FineMatrix {
            offsets: self.graph.offsets.clone(),
            neighbors: self.graph.neighbors.clone(),
            diagonal: crate::row_blocks::RowBlocks::new(diagonal),
        }
    }

    /// The dense matrix, for tests on tiny meshes.
    pub fn dense(&self) -> nalgebra::DMatrix<f64> {
        let n = self.dimension();
        let mut m = nalgebra::DMatrix::zeros(n, n);
        for (r, c, v) in self.lower_entries(0.0) {
            m[(r, c)] += v;
            if r != c {
                m[(c, r)] += v;
            }
        }
        m
    }

    /// A constant field that best meets the constraints: the smallest
    /// eigenvector of the summed penalty blocks. It turns with the input, so
    /// it is a start vector that keeps the solve independent of orientation.
    pub fn constant_start(&self) -> Quat {
        let sum: Matrix4<f64> = self.blocks.iter().flatten().sum();
        if self.constrained == 0 {
            return IDENTITY;
        }
        let eig = SymmetricEigen::new(sum);
        let k = (0..4)
            .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
            .unwrap_or(0);
        let v = eig.eigenvectors.column(k);
        normalized(&[v[0], v[1], v[2], v[3]])
    }
}

/// A solved field.
#[derive(Debug, Clone)]
pub struct FieldSolution {
    /// Unit quaternion per tet.
    pub quaternions: Vec<Quat>,
    /// The Rayleigh quotient `q^T M q / q^T q` (for the relaxed field, the
    /// eigenvalue).
    pub eigenvalue: f64,
    /// Outer iterations (eigensolver or unit field iterations).
    pub iterations: usize,
    /// The relaxed field: the final residual relative to the matrix norm
    /// bound; the unit field: the largest rotation change (radians) in the
    /// last iteration.
    pub relative_residual: f64,
    /// Whether the tolerance was met.
    pub converged: bool,
}
