//! Plugin: extrinsic labeling, the classic approach the paper argues against
//! (Sec. 1-2) and our comparison baseline. Every boundary facet takes the
//! world axis closest to its input normal; the frame is the world frame, so
//! the rotation field is the identity and every transition comes out as one.
//!
//! Exports two stages named "extrinsic": a `rounding` stage (the labels) and
//! a `quaternion_field` stage (the identity field and map), so a whole
//! pipeline can run on the extrinsic baseline without the stage-I solver.

use polycube_pipeline::labeling::label_counts;
use polycube_pipeline::{
    Axis, Params, PipelineState, RoundingProgress, Stage, StageError, StageKind,
    state_label_structure,
};
use polycube_plugin_abi::FnStage;
use serde_json::json;

/// The name of both stages.
pub const NAME: &str = "extrinsic";

/// The identity rotation as a quaternion (w, x, y, z).
const IDENTITY: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

polycube_plugin_abi::export_plugin!(stages);

/// The stages this plugin exports.
pub fn stages() -> Vec<Box<dyn Stage>> {
    let version = env!("CARGO_PKG_VERSION");
    vec![
        Box::new(FnStage::new(
            StageKind::QuaternionField,
            NAME,
            version,
            identity_field,
        )),
        Box::new(FnStage::new(
            StageKind::Rounding,
            NAME,
            version,
            extrinsic_labels,
        )),
    ]
}

/// The label of every boundary facet: the axis closest to its normal.
pub fn closest_axis_labels(state: &PipelineState) -> Vec<Option<Axis>> {
    state
        .mesh
        .mesh()
        .conn()
        .boundary
        .iter()
        .map(|b| Some(Axis::closest(&b.normal)))
        .collect()
}

/// The `quaternion_field` stage: the identity field, and the input geometry
/// as the map (an extrinsic method deforms the input itself).
pub fn identity_field(
    mut state: PipelineState,
    _params: &Params,
) -> Result<PipelineState, StageError> {
    set_identity_field(&mut state, StageKind::QuaternionField);
    state.labels = None;
    state.rounding = None;
    state.report.insert(
        "labeling".into(),
        json!({ "implementation": NAME, "field": "identity" }),
    );
    Ok(state)
}

/// The `rounding` stage: labels every boundary facet at once, so rounding is
/// complete after zero iterations.
pub fn extrinsic_labels(
    mut state: PipelineState,
    _params: &Params,
) -> Result<PipelineState, StageError> {
    set_identity_field(&mut state, StageKind::Rounding);
    let labels = closest_axis_labels(&state);
    let facets = labels.len();
    state.labels = Some(labels);
    state.rounding = Some(RoundingProgress {
        iterations: 0,
        label_changes: vec![0; facets],
        complete: true,
    });
    let mut report = json!({
        "implementation": NAME,
        "iterations": 0,
        "labels": label_counts(state.labels.as_deref().unwrap_or_default()),
    });
    if let Some(structure) = state_label_structure(&state) {
        report["patches"] = json!(structure.patch_count);
        report["corners"] = json!(structure.corners.len());
        report["edges"] = json!(structure.edge_count());
    }
    state.report.insert("labeling".into(), report);
    Ok(state)
}

/// Identity quaternions per tet and, once the chart exists, the identity map
/// (each chart vertex at its mesh vertex), written by `stage`.
fn set_identity_field(state: &mut PipelineState, stage: StageKind) {
    state.quaternions = Some(vec![IDENTITY; state.mesh.mesh().tet_count()]);
    if let Some(cut) = state.cut.as_deref() {
        state.map = Some(cut.chart.identity_map(state.mesh.mesh().positions()));
        state.map_stage = Some(stage);
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use polycube_mesh::{PreparedMesh, RawMesh};

    use super::*;

    fn unit_cube() -> PipelineState {
        PipelineState::new(Arc::new(
            PreparedMesh::prepare(&RawMesh::unit_cube()).unwrap(),
        ))
    }

    #[test]
    fn the_unit_cube_gets_two_facets_per_axis_and_a_complete_rounding() {
        let state = unit_cube();
        let next = extrinsic_labels(state.clone(), &Params::default()).unwrap();
        let labels = next.labels.as_ref().unwrap();
        assert_eq!(labels.len(), state.boundary_facet_count());
        for a in Axis::ALL {
            assert_eq!(
                labels.iter().filter(|l| **l == Some(a)).count(),
                labels.len() / 6,
                "{}",
                a.name()
            );
        }
        let rounding = next.rounding.as_ref().unwrap();
        assert!(rounding.complete);
        assert_eq!(rounding.iterations, 0);
        assert!(
            next.quaternions
                .as_ref()
                .unwrap()
                .iter()
                .all(|q| *q == IDENTITY)
        );
        let report = &next.report["labeling"];
        assert_eq!(report["implementation"], "extrinsic");
        assert_eq!(report["patches"], 6);
        assert_eq!(report["corners"], 8);
        assert_eq!(report["edges"], 12);
        assert_eq!(report["labels"]["unset"], 0);
    }
}
