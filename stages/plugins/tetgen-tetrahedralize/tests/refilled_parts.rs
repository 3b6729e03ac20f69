//! A shared part's boundary filled again by TetGen, as a user's own mesher
//! would: TetGen puts points on the surface too, so its boundary facets
//! differ from the shared mesh's (thin facets along sharp rims), and the
//! intrinsic labels must still be realizable there.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use polycube_mesh::io::{Cells, MeshOutput, read_bytes, write_medit};
use polycube_mesh::{PreparedMesh, SurfaceMesh};
use polycube_pipeline::{Params, PipelineState, RunContext, StageCache, StageKind, run_stage};
use serde_json::Value;

/// TetGen's fill of `model`'s boundary at about `target` tets, as a Medit
/// file read back.
fn refilled(model: &str, target: f64) -> Option<PipelineState> {
    let path = polycube_testkit::models_dir().join(model);
    if !path.exists() {
        eprintln!("skipping {model}: {} is missing", path.display());
        return None;
    }
    let raw = polycube_mesh::io::read_path(&path).expect("the shared model reads");
    let surface = Arc::new(SurfaceMesh::from_raw(&raw).expect("its boundary is a surface"));
    // The edge of a regular tet of that volume; TetGen's quality bound adds
    // tets beyond that count, so the edge is corrected by the cube root of
    // the miss, as the scaling benchmark does, until within 15%.
    let mut edge = (surface.volume() / target * 6.0 * 2f64.sqrt()).cbrt();
    let surface_state = PipelineState::new_surface(surface);
    let mut filled = None;
    for _ in 0..4 {
        let params = Params::from_pairs([("edge_length", format!("{edge}").as_str())]);
        let cancelled = AtomicBool::new(false);
        let mut cache: StageCache = None;
        let state = run_stage(
            &polycube_plugin_tetgen::Tetgen,
            &surface_state,
            &params,
            &mut RunContext::new(&cancelled, &|_| {}, &mut cache),
        )
        .expect("TetGen fills the surface");
        // TetGen's own count, before the split of Sec. 3.
        let tetgen_tets = state.report["tetrahedralize"]["tets"]
            .as_f64()
            .expect("the stage reports its tets");
        let miss = tetgen_tets / target;
        filled = Some(state);
        if (miss - 1.0).abs() < 0.15 {
            break;
        }
        edge *= miss.cbrt();
    }
    let filled = filled.expect("TetGen ran");
    // Written as a Medit file and read back, as a user hands a mesh from
    // their own mesher to `polycube run` (the scaling bench's SCALING_SAVE).
    let mesh = filled.mesh.mesh();
    let positions: Vec<[f64; 3]> = mesh.positions().iter().map(|p| [p.x, p.y, p.z]).collect();
    let mut medit = Vec::new();
    write_medit(
        &MeshOutput::new(&positions, Cells::Tets(mesh.tets())),
        &mut medit,
    )
    .expect("the fill writes");
    let raw = read_bytes("refill.mesh", &medit).expect("the fill reads back");
    let prepared = PreparedMesh::prepare(&raw).expect("the fill is a valid tet mesh");
    Some(PipelineState::new(Arc::new(prepared)))
}

/// `model` refilled at about `target` tets goes through the whole pipeline
/// to a valid mesh from its intrinsic labels, at the first try.
fn keeps_its_intrinsic_labels(model: &str, target: f64) {
    let Some(state) = refilled(model, target) else {
        return;
    };
    let registry = polycube_engine::builtin_registry();
    let run = polycube_engine::run_pipeline(
        &registry,
        state,
        &StageKind::ALL,
        &|_| polycube_engine::Choice::default(),
        &AtomicBool::new(false),
        &|_, _| {},
    );
    let report = Value::Object(run.state.report.clone().into_iter().collect());
    let verdict = run
        .verdict
        .unwrap_or_else(|| panic!("{model}: no verdict; failure {:?}", run.failure));
    let realizability = &report["alignment"]["realizability"];
    assert!(verdict.valid, "{model}: {}", verdict.line());
    assert_eq!(verdict.labels, "intrinsic", "{model}: {realizability}");
    assert_eq!(realizability["attempts"].as_array().map(Vec::len), Some(1));
    assert_eq!(run.refinements, 0, "{model}: {}", verdict.line());
}

/// TetGen's fill of the small l_bracket at about 10K tets (15.6K after the
/// split) has thin boundary facets along its bores' rims. Their rings of
/// facets took the plate's label at the bores' 45-degree diagonals (a
/// corner inside a bore that no map opens), so stage II fell back on the
/// extrinsic labels (the intrinsic ones left 2 of 14 tets inverted after
/// their trial). Rings now stop at creases, and the intrinsic labels pass.
#[test]
fn the_l_bracket_refilled_by_tetgen_keeps_its_intrinsic_labels() {
    keeps_its_intrinsic_labels("l_bracket.mesh", 10_000.0);
}

/// TetGen's fill of the sphere at about 10K tets (11.1K):
/// the intrinsic labels (a cube's 6 patches) have 1 of 5 tets left at the
/// trial's first cap, a fifth of them, beyond the fraction that lets a
/// trial go on, so they fell back on the extrinsic labels; a trial with
/// at most 2 left goes on too, and is injective.
#[test]
fn the_sphere_refilled_by_tetgen_keeps_its_intrinsic_labels() {
    keeps_its_intrinsic_labels("sphere.mesh", 10_000.0);
}
