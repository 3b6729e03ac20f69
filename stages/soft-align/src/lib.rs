//! Stage I (Sec. 4-5): quaternion field, Poisson map and successive rounding of axis labels.
//!
//! - [`quaternion`]: Hamilton quaternions and the alignment block `A` (Sec. 5.2).
//! - [`quaternion_field`]: the field's quadratic form `M` (Sec. 5.1-5.2).
//! - [`unit_field`]: the field of unit quaternions per tet, the default.
//! - [`field_eigenvector`], [`lobpcg`]: the paper's relaxed field (one global norm).
//! - [`multigrid`] ([`multigrid_fine`], [`aggregation`], [`block_sparse`],
//!   [`row_blocks`]) and
//!   [`pcg`]: the preconditioned solves with `M + s I`.
//! - [`sparse_cholesky`]: direct factorizations (Poisson matrix, the exact solver).
//! - [`poisson_map`]: the map f (Sec. 5.3), factored once per mesh.
//! - [`boundary_chart`]: chart adjacency of boundary facets, the seed edge, mapped normals, the front.
//! - [`field_solve`]: one solve of field and map for a set of labels.
//! - [`successive_rounding`]: the rounding loop (Sec. 5), resumable per iteration.
//! - [`stages`], [`stage_params`]: the `quaternion_field` ("intrinsic") and
//!   `rounding` ("successive") stages and their parameters.

pub mod aggregation;
pub mod block_sparse;
pub mod boundary_chart;
pub mod field_eigenvector;
pub mod field_solve;
pub mod lobpcg;
pub mod multigrid;
pub mod multigrid_fine;
pub mod pcg;
pub mod poisson_map;
pub mod quaternion;
pub mod quaternion_field;
pub mod row_blocks;
pub mod sparse_cholesky;
pub mod stage_params;
pub mod stages;
pub mod successive_rounding;
pub mod unit_field;

pub use stages::{IntrinsicField, SuccessiveRounding};
pub use successive_rounding::{FieldSolver, Labeling, RoundingParams, SolveStats, Workspace};

/// The stage implementations of this crate, for the engine's registry.
pub fn builtin_stages() -> Vec<std::sync::Arc<dyn polycube_pipeline::Stage>> {
    vec![
        std::sync::Arc::new(IntrinsicField),
        std::sync::Arc::new(SuccessiveRounding),
    ]
}

#[cfg(test)]
mod test_meshes;
