//! A shared part's boundary filled again by TetGen, as a user's own mesher
//! would: TetGen puts points on the surface too, so its boundary facets
//! differ from the shared mesh's (thin facets along sharp rims), and the
//! intrinsic labels must still be realizable there.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use polycube_mesh::SurfaceMesh;
use polycube_pipeline::{Params, PipelineState, RunContext, StageCache, StageKind, run_stage};
use serde_json::Value;

/// TetGen's fill of `model`'s boundary with regular tets of about
/// `1 / target` of its volume each.
fn refilled(model: &str, target: f64) -> Option<PipelineState> {
    let path = polycube_testkit::models_dir().join(model);
    if !path.exists() {
        eprintln!("skipping {model}: {} is missing", path.display());
        return None;
    }
    let raw = polycube_mesh::io::read_path(&path).expect("the shared model reads");
    let surface = Arc::new(SurfaceMesh::from_raw(&raw).expect("its boundary is a surface"));
    // The edge of a regular tet of that volume.
    let edge = (surface.volume() / target * 6.0 * 2f64.sqrt()).cbrt();
    let params = Params::from_pairs([("edge_length", format!("{edge}").as_str())]);
    let cancelled = AtomicBool::new(false);
    let mut cache: StageCache = None;
    let filled = run_stage(
        &polycube_plugin_tetgen::Tetgen,
        &PipelineState::new_surface(surface),
        &params,
        &mut RunContext::new(&cancelled, &|_| {}, &mut cache),
    )
    .expect("TetGen fills the surface");
    Some(filled)
}

/// TetGen's fill of the small l_bracket at about 10K tets (15.6K after the
/// split) has thin boundary facets along its bores' rims. Their rings of
/// facets took the plate's label at the bores' 45-degree diagonals (a
/// corner inside a bore that no map opens), so stage II fell back on the
/// extrinsic labels (the intrinsic ones left 2 of 37 tets inverted after
/// their trial). Rings now stop at creases, and the intrinsic labels pass.
#[test]
fn the_l_bracket_refilled_by_tetgen_keeps_its_intrinsic_labels() {
    let Some(state) = refilled("l_bracket.mesh", 10_000.0) else {
        return;
    };
    let registry = polycube_engine::builtin_registry();
    let run = polycube_engine::run_pipeline(
        &registry,
        state,
        &StageKind::ALL[1..],
        &|_| polycube_engine::Choice::default(),
        &AtomicBool::new(false),
        &|_, _| {},
    );
    let report = Value::Object(run.state.report.clone().into_iter().collect());
    let verdict = run
        .verdict
        .unwrap_or_else(|| panic!("no verdict; failure {:?}", run.failure));
    let realizability = &report["alignment"]["realizability"];
    assert!(verdict.valid, "{}", verdict.line());
    assert_eq!(verdict.labels, "intrinsic", "{realizability}");
    assert_eq!(realizability["attempts"].as_array().map(Vec::len), Some(1));
    assert_eq!(run.refinements, 0, "{}", verdict.line());
}
