//! Round trips on a real model with a real cut, and refusals of corrupt states.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use polycube_mesh::{HexMesh, PreparedMesh, Vec3};
use polycube_pipeline::{
    Axis, CubeRotation, Params, PipelineState, RoundingProgress, RunContext, StageKind, Transition,
    run_stage,
};
use prost::Message;

use super::*;

fn model(name: &str) -> Option<Arc<PreparedMesh>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/models")
        .join(name);
    if !path.exists() {
        eprintln!("skipping: {} is missing", path.display());
        return None;
    }
    let raw = polycube_mesh::io::read_path(&path).expect("model reads");
    Some(Arc::new(
        PreparedMesh::prepare(&raw).expect("model is valid"),
    ))
}

/// A state with every part filled: a real cut, synthetic values elsewhere.
fn full_state(mesh: Arc<PreparedMesh>) -> PipelineState {
    let cancel = AtomicBool::new(false);
    let mut cache = None;
    let mut ctx = RunContext::new(&cancel, &|_| {}, &mut cache);
    let mut s = run_stage(
        &polycube_cut::SpanningTreeCut,
        &PipelineState::new(mesh),
        &Params::default(),
        &mut ctx,
    )
    .expect("cut runs");
    let cut = s.cut.clone().unwrap();
    let tets = s.mesh.mesh().tet_count();
    let nb = s.boundary_facet_count();
    s.quaternions = Some(
        (0..tets)
            .map(|t| [1.0, t as f64 * 1e-3, -0.5, 0.25])
            .collect(),
    );
    s.labels = Some(
        (0..nb)
            .map(|b| {
                if b % 7 == 0 {
                    None
                } else {
                    Axis::from_index(b % 6)
                }
            })
            .collect(),
    );
    s.rounding = Some(RoundingProgress {
        iterations: 3,
        label_changes: (0..nb as u32).map(|b| b % 3).collect(),
        complete: false,
    });
    s.transitions = Some(
        (0..cut.patch_count)
            .map(|p| Transition {
                rotation: CubeRotation::from_index(p % 24).unwrap(),
                translation: Vec3::new(p as f64, -1.0, 0.5),
            })
            .collect(),
    );
    s.map = Some(
        (0..cut.chart.vertex_count())
            .map(|v| Vec3::new(v as f64, 0.1, -0.2))
            .collect(),
    );
    s.map_stage = Some(StageKind::Rounding);
    s.hex = Some(Arc::new(HexMesh {
        positions: (0..9).map(|i| Vec3::new(i as f64, 0.0, 1.0)).collect(),
        hexes: vec![[0, 1, 2, 3, 4, 5, 6, 7], [1, 2, 3, 4, 5, 6, 7, 8]],
        boundary: vec![polycube_mesh::hex_mesh::BoundaryFace {
            hex: 1,
            face: 3,
            patch: 2,
            label: 4,
            reference: -7,
        }],
    }));
    s.raw_hex = Some(Arc::new(HexMesh {
        positions: (0..8).map(|i| Vec3::new(i as f64, 1.0, 1.0)).collect(),
        hexes: vec![[0, 1, 2, 3, 4, 5, 6, 7]],
        boundary: Vec::new(),
    }));
    s.history
        .push((StageKind::QuaternionField, "test-field".into()));
    s
}

fn assert_same(a: &PipelineState, b: &PipelineState) {
    assert_eq!(a.mesh.name, b.mesh.name);
    assert_eq!(a.mesh.input_vertices, b.mesh.input_vertices);
    assert_eq!(a.mesh.input_tets, b.mesh.input_tets);
    assert_eq!(a.mesh.split, b.mesh.split);
    assert_eq!(a.mesh.topology, b.mesh.topology);
    assert_eq!(a.mesh.warnings, b.mesh.warnings);
    assert_eq!(a.cut, b.cut);
    assert_eq!(a.quaternions, b.quaternions);
    assert_eq!(a.labels, b.labels);
    assert_eq!(a.rounding, b.rounding);
    assert_eq!(a.transitions, b.transitions);
    assert_eq!(a.map, b.map);
    assert_eq!(a.map_stage, b.map_stage);
    assert_eq!(a.hex, b.hex);
    assert_eq!(a.raw_hex, b.raw_hex);
    assert_eq!(a.history, b.history);
    assert_eq!(a.report, b.report);
}

#[test]
fn a_full_state_survives_encoding_to_bytes_and_back() {
    let Some(mesh) = model("torus.mesh") else {
        return;
    };
    let state = full_state(mesh);
    let bytes = state_to_proto(&state).encode_to_vec();
    let decoded = pb::PipelineState::decode(bytes.as_slice()).unwrap();
    let back = state_from_proto(decoded).unwrap();
    assert_same(&state, &back);
    assert_eq!(
        back.report["cut"]["cut_patches"].as_u64(),
        Some(state.cut.as_ref().unwrap().patch_count as u64)
    );
    assert_eq!(back.mesh.topology.genus(), 1);
}

#[test]
fn a_fresh_state_round_trips_with_nothing_computed() {
    let Some(mesh) = model("torus.mesh") else {
        return;
    };
    let state = PipelineState::new(mesh);
    let back = state_from_proto(state_to_proto(&state)).unwrap();
    assert_same(&state, &back);
    assert!(back.cut.is_none() && back.map.is_none() && back.labels.is_none());
}

#[test]
fn a_surface_state_round_trips_before_and_after_tetrahedralizing() {
    let Some(mesh) = model("torus.mesh") else {
        return;
    };
    let m = mesh.mesh();
    let raw = polycube_mesh::RawMesh {
        source: "torus.stl".into(),
        positions: m.position_arrays(),
        triangles: m.boundary_triangles(),
        triangle_refs: (0..m.conn().boundary.len() as i64).map(|i| i % 3).collect(),
        ..Default::default()
    };
    let surface = Arc::new(polycube_mesh::SurfaceMesh::from_raw(&raw).unwrap());
    let state = PipelineState::new_surface(surface.clone());
    let back = state_from_proto(state_to_proto(&state)).unwrap();
    assert!(back.mesh.is_empty());
    assert_eq!(back.surface.as_deref(), Some(&*surface));
    assert_eq!(back.report, state.report);
    let mut filled = state.clone();
    filled.mesh = mesh.clone();
    let back = state_from_proto(state_to_proto(&filled)).unwrap();
    assert_eq!(back.mesh.mesh().tets(), m.tets());
    assert_eq!(back.surface.as_deref(), Some(&*surface));
    // A surface that is not closed is refused on decoding too.
    let mut pb = state_to_proto(&state);
    let s = pb.surface.as_mut().unwrap();
    s.triangles.truncate(3 * 10);
    s.refs.truncate(10);
    let e = field_of(state_from_proto(pb).unwrap_err());
    assert!(e.contains("not closed"), "{e}");
}

#[test]
fn a_state_without_its_mesh_decodes_on_the_callers_mesh() {
    let Some(mesh) = model("torus.mesh") else {
        return;
    };
    let state = full_state(mesh.clone());
    let pb = state_to_proto_parts(&state, false);
    assert!(pb.mesh.is_none());
    let back = state_from_proto_with_mesh(pb, mesh).unwrap();
    assert_same(&state, &back);
    assert!(
        matches!(state_from_proto(state_to_proto_parts(&state, false)), Err(ConversionError::Invalid { field, .. }) if field == "mesh")
    );
}

/// Applies `corrupt` to the encoded full state and returns the decoding error.
fn refusal(corrupt: impl FnOnce(&mut pb::PipelineState)) -> ConversionError {
    let mesh = model("torus.mesh").expect("model present");
    let mut pb = state_to_proto(&full_state(mesh));
    corrupt(&mut pb);
    state_from_proto(pb).expect_err("corrupt state must be refused")
}

fn field_of(e: ConversionError) -> String {
    match e {
        ConversionError::Invalid { field, .. } => field,
        ConversionError::Mesh(m) => format!("mesh error: {m}"),
    }
}

#[test]
fn corrupt_states_are_refused_naming_the_field() {
    if model("torus.mesh").is_none() {
        return;
    }
    assert_eq!(
        field_of(refusal(|p| p.cut.as_mut().unwrap().cut_facets[0] = u64::MAX)),
        "cut.cut_facets"
    );
    assert_eq!(
        field_of(refusal(|p| p.cut.as_mut().unwrap().cut_facets.swap(0, 1))),
        "cut.cut_facets"
    );
    assert_eq!(
        field_of(refusal(|p| p.cut.as_mut().unwrap().sides.swap(0, 2))),
        "cut.sides"
    );
    assert_eq!(
        field_of(refusal(|p| {
            p.cut.as_mut().unwrap().sides.pop();
        })),
        "cut.sides"
    );
    assert_eq!(
        field_of(refusal(|p| p.cut.as_mut().unwrap().patch_of[0] = 1000)),
        "cut.patch_of"
    );
    assert_eq!(
        field_of(refusal(|p| p
            .cut
            .as_mut()
            .unwrap()
            .chart
            .as_mut()
            .unwrap()
            .tet_vertices
            .swap(0, 1))),
        "cut.chart.tet_vertices"
    );
    assert_eq!(
        field_of(refusal(|p| {
            p.quaternions.as_mut().unwrap().values.pop();
        })),
        "quaternions.values"
    );
    assert_eq!(
        field_of(refusal(
            |p| p.quaternions.as_mut().unwrap().values[5] = f64::NAN
        )),
        "quaternions.values"
    );
    assert_eq!(
        field_of(refusal(|p| p.labels.as_mut().unwrap().values[0] = 6)),
        "labels.values"
    );
    assert_eq!(
        field_of(refusal(|p| {
            p.labels.as_mut().unwrap().values.push(0);
        })),
        "labels.values"
    );
    assert_eq!(
        field_of(refusal(
            |p| p.transitions.as_mut().unwrap().values[0].rotation = 24
        )),
        "transitions.values[0].rotation"
    );
    assert_eq!(
        field_of(refusal(|p| {
            p.transitions.as_mut().unwrap().values[0].translation.pop();
        })),
        "transitions.values[0].translation"
    );
    assert_eq!(field_of(refusal(|p| p.cut = None)), "transitions");
    assert_eq!(
        field_of(refusal(|p| p.map.as_mut().unwrap().stage = 0)),
        "map.stage"
    );
    assert_eq!(
        field_of(refusal(|p| {
            p.map.as_mut().unwrap().positions.pop();
        })),
        "map.positions"
    );
    assert_eq!(
        field_of(refusal(|p| p.hex.as_mut().unwrap().hexes[3] = 9)),
        "hex.hexes"
    );
    assert_eq!(
        field_of(refusal(|p| p.history[0].stage = 42)),
        "history[0].stage"
    );
    assert_eq!(
        field_of(refusal(|p| p.report_json = "[1, 2]".into())),
        "report_json"
    );
    assert_eq!(
        field_of(refusal(|p| p.report_json = "{".into())),
        "report_json"
    );
    assert_eq!(
        field_of(refusal(|p| {
            p.mesh.as_mut().unwrap().tet_origin.pop();
        })),
        "mesh.tet_origin"
    );
    assert_eq!(
        field_of(refusal(|p| p.mesh.as_mut().unwrap().tets[0] = 1 << 40)),
        "mesh.tets"
    );
    assert_eq!(
        field_of(refusal(
            |p| p.mesh.as_mut().unwrap().positions[0] = f64::INFINITY
        )),
        "mesh.positions"
    );
}

#[test]
fn an_inverted_or_unsplit_mesh_is_refused() {
    let Some(mesh) = model("torus.mesh") else {
        return;
    };
    let mut pb = state_to_proto(&PipelineState::new(mesh));
    for tet in pb.mesh.as_mut().unwrap().tets.chunks_exact_mut(4) {
        tet.swap(2, 3);
    }
    assert_eq!(field_of(state_from_proto(pb).unwrap_err()), "mesh.tets");

    // A single tet has four boundary facets: not split.
    let single = pb::PreparedMesh {
        name: "one".into(),
        input_vertices: 4,
        input_tets: 1,
        positions: vec![0., 0., 0., 1., 0., 0., 0., 1., 0., 0., 0., 1.],
        tets: vec![0, 1, 2, 3],
        tet_origin: vec![0],
        ..Default::default()
    };
    let e = mesh_from_proto(single).unwrap_err();
    assert!(
        e.to_string().contains("more than one boundary facet"),
        "{e}"
    );
}

#[test]
fn stage_enum_and_params_convert_both_ways() {
    for kind in StageKind::ALL {
        assert_eq!(kind_from_proto(kind_to_proto(kind) as i32), Some(kind));
    }
    assert_eq!(kind_from_proto(0), None);
    assert_eq!(kind_from_proto(99), None);
    let params = Params::from_pairs([("max_iterations", "1"), ("alpha", "0.5")]);
    assert_eq!(params_from_proto(Some(params_to_proto(&params))), params);
    assert_eq!(params_from_proto(None), Params::default());
}

#[test]
fn the_api_names_and_orders_the_stages_as_the_pipeline_does() {
    for kind in StageKind::ALL {
        let stage = kind_to_proto(kind);
        assert_eq!(stage.name(), kind.name());
        assert_eq!(kind_from_proto(stage as i32), Some(kind));
    }
    let ends = [
        None,
        Some(StageKind::Tetrahedralize),
        Some(StageKind::Rounding),
        Some(StageKind::ImproveHex),
    ];
    for first in ends {
        for last in ends {
            let value = |k: Option<StageKind>| k.map_or(0, |k| kind_to_proto(k) as i32);
            let api: Vec<pb::Stage> = pb::Stage::range(value(first), value(last));
            let pipeline: Vec<pb::Stage> = StageKind::range(first, last)
                .into_iter()
                .map(kind_to_proto)
                .collect();
            assert_eq!(api, pipeline, "{first:?}..{last:?}");
        }
    }
}
