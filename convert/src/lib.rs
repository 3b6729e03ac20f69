//! Conversions between [`polycube_pipeline::PipelineState`] and
//! [`pb::PipelineState`]: the daemon checkpoints with them and plugins
//! exchange states through them. Encoding is total; decoding checks every
//! length, index and number against the mesh, so it never panics and never
//! builds a state a stage could trip over.
//!
//! The messages themselves are `polycube-api`'s, re-exported here as [`pb`]
//! (without tonic) for the plugin ABI.

mod check;
pub mod error;
mod mesh;
#[cfg(test)]
mod tests;

use std::collections::BTreeMap;
use std::sync::Arc;

use polycube_mesh::{NONE, PreparedMesh};
use polycube_pipeline::{
    Axis, Chart, CubeRotation, Cut, Params, PipelineState, RoundingProgress, StageKind, Transition,
};

pub use mesh::{
    hex_from_proto, hex_to_proto, mesh_from_proto, mesh_to_proto, surface_from_proto,
    surface_to_proto, topology_summary,
};

pub use error::ConversionError;
pub use polycube_api::pb;

/// The protobuf enum value of a stage.
pub fn kind_to_proto(kind: StageKind) -> pb::Stage {
    match kind {
        StageKind::Tetrahedralize => pb::Stage::Tetrahedralize,
        StageKind::Cut => pb::Stage::Cut,
        StageKind::QuaternionField => pb::Stage::QuaternionField,
        StageKind::Rounding => pb::Stage::Rounding,
        StageKind::HardAlign => pb::Stage::HardAlign,
        StageKind::Quantize => pb::Stage::Quantize,
        StageKind::Repair => pb::Stage::Repair,
        StageKind::ExtractHex => pb::Stage::ExtractHex,
        StageKind::ImproveHex => pb::Stage::ImproveHex,
    }
}

/// The stage of a protobuf enum value; `None` for unspecified or unknown values.
pub fn kind_from_proto(value: i32) -> Option<StageKind> {
    match pb::Stage::try_from(value).ok()? {
        pb::Stage::Unspecified => None,
        pb::Stage::Tetrahedralize => Some(StageKind::Tetrahedralize),
        pb::Stage::Cut => Some(StageKind::Cut),
        pb::Stage::QuaternionField => Some(StageKind::QuaternionField),
        pb::Stage::Rounding => Some(StageKind::Rounding),
        pb::Stage::HardAlign => Some(StageKind::HardAlign),
        pb::Stage::Quantize => Some(StageKind::Quantize),
        pb::Stage::Repair => Some(StageKind::Repair),
        pb::Stage::ExtractHex => Some(StageKind::ExtractHex),
        pb::Stage::ImproveHex => Some(StageKind::ImproveHex),
    }
}

/// Parameters in protobuf form.
pub fn params_to_proto(params: &Params) -> pb::StageParams {
    pb::StageParams {
        values: params.0.clone(),
    }
}

/// Parameters from an optional protobuf field (absent means none).
pub fn params_from_proto(params: Option<pb::StageParams>) -> Params {
    Params(params.map(|p| p.values).unwrap_or_default())
}

/// Encodes a whole state, mesh included.
pub fn state_to_proto(state: &PipelineState) -> pb::PipelineState {
    state_to_proto_parts(state, true)
}

/// Encodes a state; without the mesh when `include_mesh` is false, for
/// plugins returning a state whose mesh the caller already holds.
pub fn state_to_proto_parts(state: &PipelineState, include_mesh: bool) -> pb::PipelineState {
    pb::PipelineState {
        mesh: include_mesh.then(|| mesh_to_proto(&state.mesh)),
        surface: state.surface.as_deref().map(surface_to_proto),
        cut: state.cut.as_deref().map(cut_to_proto),
        quaternions: state.quaternions.as_ref().map(|q| pb::Quaternions {
            values: q.iter().flatten().copied().collect(),
        }),
        labels: state.labels.as_ref().map(|l| pb::Labels {
            values: l
                .iter()
                .map(|a| a.map_or(-1, |a| a.index() as i32))
                .collect(),
        }),
        rounding: state.rounding.as_ref().map(|r| pb::RoundingProgress {
            iterations: r.iterations as u64,
            label_changes: r.label_changes.clone(),
            complete: r.complete,
        }),
        transitions: state.transitions.as_ref().map(|ts| pb::Transitions {
            values: ts
                .iter()
                .map(|t| pb::Transition {
                    rotation: t.rotation.index() as u32,
                    translation: vec![t.translation.x, t.translation.y, t.translation.z],
                })
                .collect(),
        }),
        map: state.map.as_ref().map(|m| pb::Map {
            positions: check::flatten_vec3s(m),
            stage: state
                .map_stage
                .map_or(pb::Stage::Unspecified, kind_to_proto) as i32,
        }),
        hex: state.hex.as_deref().map(hex_to_proto),
        raw_hex: state.raw_hex.as_deref().map(hex_to_proto),
        history: state
            .history
            .iter()
            .map(|(k, name)| pb::HistoryEntry {
                stage: kind_to_proto(*k) as i32,
                implementation: name.clone(),
            })
            .collect(),
        report_json: serde_json::to_string(&state.report).unwrap_or_else(|_| "{}".into()),
    }
}

fn cut_to_proto(cut: &Cut) -> pb::Cut {
    pb::Cut {
        cut_facets: check::widen(&cut.cut_facets),
        sides: check::flatten_indices(&cut.sides),
        patch_of: check::widen(&cut.patch_of),
        patch_count: cut.patch_count as u64,
        cut_edges: check::widen(&cut.cut_edges),
        complex_edges: check::widen(&cut.complex_edges),
        chart: Some(pb::Chart {
            tet_vertices: check::flatten_indices(&cut.chart.tet_vertices),
            vertex_origin: check::widen(&cut.chart.vertex_origin),
        }),
    }
}

/// Decodes a whole state, rebuilding and validating the mesh from its
/// positions and tets.
pub fn state_from_proto(mut pb: pb::PipelineState) -> Result<PipelineState, ConversionError> {
    let mesh = pb
        .mesh
        .take()
        .ok_or_else(|| ConversionError::invalid("mesh", "is missing"))?;
    let mesh = Arc::new(mesh_from_proto(mesh)?);
    state_from_proto_with_mesh(pb, mesh)
}

/// Decodes a state on a mesh the caller already holds (the mesh never
/// changes, so a plugin's result need not carry it). A mesh present in `pb`
/// must have the same numbers of vertices and tets; it is not decoded again.
pub fn state_from_proto_with_mesh(
    pb: pb::PipelineState,
    mesh: Arc<PreparedMesh>,
) -> Result<PipelineState, ConversionError> {
    let m = mesh.mesh();
    if let Some(given) = &pb.mesh {
        check::length(
            "mesh.positions",
            given.positions.len(),
            3 * m.vertex_count(),
            "3 per vertex of the mesh",
        )?;
        check::length(
            "mesh.tets",
            given.tets.len(),
            4 * m.tet_count(),
            "4 per tet of the mesh",
        )?;
    }
    let tets = m.tet_count();
    let boundary = m.conn().boundary.len();
    let cut = pb.cut.map(|c| cut_from_proto(c, &mesh)).transpose()?;
    let quaternions = match pb.quaternions {
        None => None,
        Some(q) => {
            let q = check::finite_records::<4>("quaternions.values", &q.values)?;
            check::length(
                "quaternions.values",
                q.len(),
                tets,
                "one quaternion per tet",
            )?;
            Some(q)
        }
    };
    let labels = pb
        .labels
        .map(|l| labels_from_proto(&l.values, boundary))
        .transpose()?;
    let rounding = match pb.rounding {
        None => None,
        Some(r) => {
            if !r.label_changes.is_empty() {
                check::length(
                    "rounding.label_changes",
                    r.label_changes.len(),
                    boundary,
                    "one per boundary facet",
                )?;
            }
            let iterations = usize::try_from(r.iterations).map_err(|_| {
                ConversionError::invalid("rounding.iterations", "does not fit in memory")
            })?;
            Some(RoundingProgress {
                iterations,
                label_changes: r.label_changes,
                complete: r.complete,
            })
        }
    };
    let transitions = match pb.transitions {
        None => None,
        Some(t) => {
            let c = cut
                .as_ref()
                .ok_or_else(|| ConversionError::invalid("transitions", "present without a cut"))?;
            Some(transitions_from_proto(&t.values, c.patch_count)?)
        }
    };
    let (map, map_stage) = match pb.map {
        None => (None, None),
        Some(map) => {
            let c = cut
                .as_ref()
                .ok_or_else(|| ConversionError::invalid("map", "present without a cut"))?;
            let positions = check::vec3s("map.positions", &map.positions)?;
            check::length(
                "map.positions",
                positions.len(),
                c.chart.vertex_count(),
                "one point per chart vertex",
            )?;
            let stage = kind_from_proto(map.stage).ok_or_else(|| {
                ConversionError::invalid("map.stage", format!("{} is not a stage", map.stage))
            })?;
            (Some(positions), Some(stage))
        }
    };
    let hex = pb
        .hex
        .as_ref()
        .map(mesh::hex_from_proto)
        .transpose()?
        .map(Arc::new);
    let raw_hex = pb
        .raw_hex
        .as_ref()
        .map(mesh::hex_from_proto)
        .transpose()?
        .map(Arc::new);
    let history = pb
        .history
        .into_iter()
        .enumerate()
        .map(|(i, h)| {
            let kind = kind_from_proto(h.stage).ok_or_else(|| {
                ConversionError::invalid(
                    format!("history[{i}].stage"),
                    format!("{} is not a stage", h.stage),
                )
            })?;
            Ok((kind, h.implementation))
        })
        .collect::<Result<Vec<_>, ConversionError>>()?;
    let report = report_from_json(&pb.report_json)?;
    let surface = pb
        .surface
        .map(surface_from_proto)
        .transpose()?
        .map(Arc::new);
    Ok(PipelineState {
        surface,
        mesh,
        cut: cut.map(Arc::new),
        quaternions,
        labels,
        rounding,
        transitions,
        map,
        map_stage,
        hex,
        raw_hex,
        history,
        report,
    })
}

fn cut_from_proto(pb: pb::Cut, mesh: &PreparedMesh) -> Result<Cut, ConversionError> {
    let m = mesh.mesh();
    let conn = m.conn();
    let cut_facets = check::indices("cut.cut_facets", &pb.cut_facets, conn.facets.len())?;
    check::strictly_ascending("cut.cut_facets", &cut_facets)?;
    let sides = check::records::<2>("cut.sides", &pb.sides, m.tet_count())?;
    check::length(
        "cut.sides",
        sides.len(),
        cut_facets.len(),
        "one pair per cut facet",
    )?;
    for (i, (&f, side)) in cut_facets.iter().zip(&sides).enumerate() {
        let [a, b] = conn.facet_tets[f];
        if b == NONE {
            return Err(ConversionError::invalid(
                "cut.cut_facets",
                format!("facet {f} is on the boundary"),
            ));
        }
        if !(*side == [a, b] || *side == [b, a]) {
            return Err(ConversionError::invalid(
                "cut.sides",
                format!("pair {i} is {side:?}, but facet {f} lies between tets {a} and {b}"),
            ));
        }
    }
    let patch_count = usize::try_from(pb.patch_count)
        .ok()
        .filter(|&p| p <= cut_facets.len())
        .ok_or_else(|| {
            ConversionError::invalid("cut.patch_count", "exceeds the number of cut facets")
        })?;
    let patch_of = check::indices("cut.patch_of", &pb.patch_of, patch_count)?;
    check::length(
        "cut.patch_of",
        patch_of.len(),
        cut_facets.len(),
        "one patch per cut facet",
    )?;
    let cut_edges = check::indices("cut.cut_edges", &pb.cut_edges, conn.edges.len())?;
    check::strictly_ascending("cut.cut_edges", &cut_edges)?;
    let complex_edges = check::indices("cut.complex_edges", &pb.complex_edges, conn.edges.len())?;
    check::strictly_ascending("cut.complex_edges", &complex_edges)?;
    if let Some(e) = complex_edges
        .iter()
        .find(|e| cut_edges.binary_search(e).is_err())
    {
        return Err(ConversionError::invalid(
            "cut.complex_edges",
            format!("edge {e} is not a cut edge"),
        ));
    }
    let chart = pb.chart.unwrap_or_default();
    let vertex_origin = check::indices(
        "cut.chart.vertex_origin",
        &chart.vertex_origin,
        m.vertex_count(),
    )?;
    let tet_vertices = check::records::<4>(
        "cut.chart.tet_vertices",
        &chart.tet_vertices,
        vertex_origin.len(),
    )?;
    check::length(
        "cut.chart.tet_vertices",
        tet_vertices.len(),
        m.tet_count(),
        "4 chart vertices per tet",
    )?;
    for (t, (corners, tet)) in tet_vertices.iter().zip(m.tets()).enumerate() {
        for k in 0..4 {
            if vertex_origin[corners[k]] != tet[k] {
                return Err(ConversionError::invalid(
                    "cut.chart.tet_vertices",
                    format!(
                        "corner {k} of tet {t} is chart vertex {}, which comes from mesh vertex {} instead of {}",
                        corners[k], vertex_origin[corners[k]], tet[k]
                    ),
                ));
            }
        }
    }
    Ok(Cut {
        cut_facets,
        sides,
        patch_of,
        patch_count,
        cut_edges,
        complex_edges,
        chart: Chart {
            tet_vertices,
            vertex_origin,
        },
    })
}

fn labels_from_proto(
    values: &[i32],
    boundary: usize,
) -> Result<Vec<Option<Axis>>, ConversionError> {
    check::length(
        "labels.values",
        values.len(),
        boundary,
        "one label per boundary facet",
    )?;
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| match v {
            -1 => Ok(None),
            _ => usize::try_from(v)
                .ok()
                .and_then(Axis::from_index)
                .map(Some)
                .ok_or_else(|| {
                    ConversionError::invalid(
                        "labels.values",
                        format!("entry {i} is {v}; labels are -1 (unset) or 0..5"),
                    )
                }),
        })
        .collect()
}

fn transitions_from_proto(
    values: &[pb::Transition],
    patches: usize,
) -> Result<Vec<Transition>, ConversionError> {
    check::length(
        "transitions.values",
        values.len(),
        patches,
        "one transition per cut patch",
    )?;
    values
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let rotation = CubeRotation::from_index(t.rotation as usize).ok_or_else(|| {
                ConversionError::invalid(
                    format!("transitions.values[{i}].rotation"),
                    format!("{} is not a cube rotation (0..23)", t.rotation),
                )
            })?;
            let field = format!("transitions.values[{i}].translation");
            let translation = check::vec3s(&field, &t.translation)?;
            check::length(&field, translation.len(), 1, "one 3-vector")?;
            Ok(Transition {
                rotation,
                translation: translation[0],
            })
        })
        .collect()
}

fn report_from_json(text: &str) -> Result<BTreeMap<String, serde_json::Value>, ConversionError> {
    if text.trim().is_empty() {
        return Ok(BTreeMap::new());
    }
    match serde_json::from_str::<serde_json::Value>(text) {
        Ok(serde_json::Value::Object(map)) => Ok(map.into_iter().collect()),
        Ok(_) => Err(ConversionError::invalid(
            "report_json",
            "is not a JSON object",
        )),
        Err(e) => Err(ConversionError::invalid(
            "report_json",
            format!("is not valid JSON: {e}"),
        )),
    }
}
