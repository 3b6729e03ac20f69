//! Small states for the unit tests.

use std::sync::Arc;

use polycube_mesh::{PreparedMesh, RawMesh};
use polycube_pipeline::PipelineState;

/// The unit cube as six tets around its diagonal, prepared (split).
pub fn cube_state() -> PipelineState {
    PipelineState::new(Arc::new(
        PreparedMesh::prepare(&RawMesh::unit_cube()).expect("the unit cube is valid"),
    ))
}
