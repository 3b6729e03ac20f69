//! What the host accepts from a plugin's answer beyond what decoding checks
//! (lengths, indices, finite numbers): a stage writes only its own results.
//! The mesh (unless the stage is tetrahedralize), the input surface, the cut
//! (unless the stage is the cut), the history and the other stages' report
//! sections come back exactly as they were sent; the `model` section of a
//! new mesh is rebuilt by the host, and so is the `hex` section after an
//! improve_hex (the engine's `hosted`).

use polycube_pipeline::{PipelineState, StageKind};

/// Why the host refuses a plugin's answer: the part of the state it wrote
/// that its stage may not write.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AnswerError {
    /// The answer's state is on another mesh, and the stage is not tetrahedralize.
    #[error("its state is not on the mesh it was given")]
    OtherMesh,
    /// The input surface changed.
    #[error("it changed the input surface, which no stage may do")]
    SurfaceChanged,
    /// A tetrahedralize stage gave no tets for a surface.
    #[error("a tetrahedralize stage must return a tet mesh for a surface input")]
    NoTetMesh,
    /// A tetrahedralize stage replaced a tet input's mesh.
    #[error("it replaced a tet input's mesh; tetrahedralize passes tet meshes through")]
    ReplacedTetInput,
    /// A stage other than the cut changed the cut.
    #[error("it changed the cut, which only a cut stage may do (this is a {} stage)", .0.name())]
    CutChanged(StageKind),
    /// A cut stage returned no cut.
    #[error("a cut stage must return a cut")]
    NoCut,
    /// A stage other than extract_hex or improve_hex wrote a hex mesh.
    #[error("it wrote a hex mesh, which only an extract_hex or improve_hex stage may do (this is a {} stage)", .0.name())]
    HexWritten(StageKind),
    /// The map is marked as written by a later stage.
    #[error("it marked the map as written by stage {}, which runs after {}", .marked.name(), .stage.name())]
    MapFromLaterStage {
        /// The stage the map is marked with.
        marked: StageKind,
        /// The stage that answered.
        stage: StageKind,
    },
    /// The stage's own report section is not a JSON object.
    #[error("its report section {0:?} is not a JSON object")]
    SectionNotObject(&'static str),
}

/// Checks `next`, a plugin's answer for a stage of `kind` run on `input`, and
/// returns it with the parts the plugin may not touch taken from `input`
/// (shared, not copied).
pub fn check_answer(
    kind: StageKind,
    input: &PipelineState,
    mut next: PipelineState,
) -> Result<PipelineState, AnswerError> {
    let new_mesh = !std::sync::Arc::ptr_eq(&next.mesh, &input.mesh);
    if new_mesh && kind != StageKind::Tetrahedralize {
        return Err(AnswerError::OtherMesh);
    }
    if next.surface != input.surface {
        return Err(AnswerError::SurfaceChanged);
    }
    next.surface = input.surface.clone();
    if kind == StageKind::Tetrahedralize && input.surface.is_some() && next.mesh.is_empty() {
        return Err(AnswerError::NoTetMesh);
    }
    if kind == StageKind::Tetrahedralize && input.surface.is_none() && new_mesh {
        return Err(AnswerError::ReplacedTetInput);
    }
    if kind != StageKind::Cut {
        if next.cut.as_deref() != input.cut.as_deref() {
            return Err(AnswerError::CutChanged(kind));
        }
        next.cut = input.cut.clone();
    } else if next.cut.is_none() {
        return Err(AnswerError::NoCut);
    }
    if !matches!(kind, StageKind::ExtractHex | StageKind::ImproveHex) {
        if next.hex != input.hex {
            return Err(AnswerError::HexWritten(kind));
        }
        next.hex = input.hex.clone();
    }
    if let Some(stage) = next.map_stage
        && stage > kind
        && next.map_stage != input.map_stage
    {
        return Err(AnswerError::MapFromLaterStage {
            marked: stage,
            stage: kind,
        });
    }
    // run_stage keeps the extracted mesh; no plugin writes it.
    next.raw_hex = input.raw_hex.clone();
    next.history = input.history.clone();
    let mut report = input.report.clone();
    for own in own_sections(kind) {
        match next.report.remove(*own) {
            Some(section) if !section.is_object() => {
                return Err(AnswerError::SectionNotObject(own));
            }
            Some(section) => {
                report.insert(own.to_string(), section);
            }
            None => {
                report.remove(*own);
            }
        }
    }
    // An extraction written under one name describes the mesh under both.
    if kind == StageKind::ExtractHex {
        for (from, to) in [("hex", "extraction"), ("extraction", "hex")] {
            if !report.contains_key(to)
                && let Some(section) = report.get(from).cloned()
            {
                report.insert(to.into(), section);
            }
        }
    }
    if new_mesh {
        report.insert(
            "model".into(),
            polycube_pipeline::tetrahedralize::model_section(&next),
        );
    }
    next.report = report;
    Ok(next)
}

/// The report sections a plugin of `kind` writes: its own, and for
/// extract_hex both `extraction` and `hex` (the same mesh at that point).
/// improve_hex's `hex` is the host's, measured on the mesh it returned
/// (`polycube_engine::hosted`), as the quality report is not a plugin's to give.
fn own_sections(kind: StageKind) -> &'static [&'static str] {
    let from = kind.report_sections_from();
    let count = if kind == StageKind::ExtractHex { 2 } else { 1 };
    &from[..count.min(from.len())]
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use polycube_pipeline::{Chart, Cut};

    use super::*;
    use crate::test_support::cube_state;

    #[test]
    fn foreign_sections_and_history_come_from_the_input() {
        let mut input = cube_state();
        input.history.push((StageKind::Cut, "spanning-tree".into()));
        let mut next = input.clone();
        next.history.clear();
        next.report
            .insert("model".into(), serde_json::json!({"forged": true}));
        next.report.insert(
            "labeling".into(),
            serde_json::json!({"implementation": "x"}),
        );
        next.report
            .insert("hex".into(), serde_json::json!({"hexes": 1}));
        let checked = check_answer(StageKind::Rounding, &input, next).unwrap();
        assert_eq!(checked.history, input.history);
        assert_eq!(checked.report["model"], input.report["model"]);
        assert_eq!(checked.report["labeling"]["implementation"], "x");
        assert!(!checked.report.contains_key("hex"));
    }

    #[test]
    fn extraction_is_written_under_both_names_and_improve_hex_leaves_hex_to_the_host() {
        let input = cube_state();
        let mut next = input.clone();
        next.report
            .insert("hex".into(), serde_json::json!({"hexes": 2}));
        let checked = check_answer(StageKind::ExtractHex, &input, next.clone()).unwrap();
        assert_eq!(checked.report["extraction"], checked.report["hex"]);
        let mut before = input.clone();
        before
            .report
            .insert("hex".into(), serde_json::json!({"hexes": 1}));
        next.report
            .insert("improve_hex".into(), serde_json::json!({"final": {}}));
        let checked = check_answer(StageKind::ImproveHex, &before, next).unwrap();
        assert_eq!(checked.report["hex"]["hexes"], 1);
        assert!(checked.report["improve_hex"]["final"].is_object());
    }

    #[test]
    fn a_changed_cut_or_a_foreign_mesh_is_refused() {
        let input = cube_state();
        let mut next = input.clone();
        next.cut = Some(Arc::new(Cut {
            chart: Chart::default(),
            ..Cut::default()
        }));
        let e = check_answer(StageKind::Rounding, &input, next.clone())
            .unwrap_err()
            .to_string();
        assert!(e.contains("changed the cut"), "{e}");
        assert!(check_answer(StageKind::Cut, &input, next).is_ok());
        let mut other = input.clone();
        other.mesh = Arc::new((*input.mesh).clone());
        let e = check_answer(StageKind::Rounding, &input, other)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not on the mesh"), "{e}");
    }

    #[test]
    fn only_tetrahedralize_replaces_the_mesh_of_a_surface_and_the_host_rebuilds_the_model() {
        let tets = cube_state();
        let m = tets.mesh.mesh();
        let raw = polycube_mesh::RawMesh {
            source: "cube.stl".into(),
            positions: m.position_arrays(),
            triangles: m.boundary_triangles(),
            ..Default::default()
        };
        let surface = Arc::new(polycube_mesh::SurfaceMesh::from_raw(&raw).unwrap());
        let input = PipelineState::new_surface(surface);
        let mut next = input.clone();
        next.mesh = tets.mesh.clone();
        next.report
            .insert("model".into(), serde_json::json!({"forged": true}));
        let checked = check_answer(StageKind::Tetrahedralize, &input, next.clone()).unwrap();
        assert!(Arc::ptr_eq(&checked.mesh, &tets.mesh));
        assert_eq!(
            checked.report["model"]["tets"],
            tets.report["model"]["tets"]
        );
        assert_eq!(checked.report["model"]["surface"]["surface_triangles"], 12);
        let e = check_answer(StageKind::Cut, &input, next.clone())
            .unwrap_err()
            .to_string();
        assert!(e.contains("not on the mesh"), "{e}");
        let e = check_answer(StageKind::Tetrahedralize, &input, input.clone())
            .unwrap_err()
            .to_string();
        assert!(e.contains("must return a tet mesh"), "{e}");
        let mut changed = next;
        changed.surface = None;
        let e = check_answer(StageKind::Tetrahedralize, &input, changed)
            .unwrap_err()
            .to_string();
        assert!(e.contains("input surface"), "{e}");
    }

    #[test]
    fn a_later_map_stage_is_refused() {
        let input = cube_state();
        let mut next = input.clone();
        next.map_stage = Some(StageKind::Quantize);
        let e = check_answer(StageKind::Rounding, &input, next)
            .unwrap_err()
            .to_string();
        assert!(e.contains("quantize"), "{e}");
    }
}
