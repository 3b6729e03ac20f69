//! Helpers shared by the integration tests and the benchmark: loading the
//! shared models, running stage I through the pipeline, and the extrinsic
//! labeling used as the comparison baseline.
#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use polycube_mesh::{PreparedMesh, RawMesh};
use polycube_pipeline::labeling::{LabelStructure, label_structure, state_label_structure};
use polycube_pipeline::{
    Axis, Params, PipelineState, RunContext, StageCache, StageKind, run_stage,
};
use polycube_soft_align::{IntrinsicField, SuccessiveRounding};

/// The shared models folder, relative to this crate.
pub fn models_dir() -> PathBuf {
    polycube_testkit::models_dir()
}

/// Reads and prepares a model, or `None` (with a note) when the folder is missing.
pub fn load(relative: &str) -> Option<Arc<PreparedMesh>> {
    let path = models_dir().join(relative);
    if !path.exists() {
        eprintln!("skipping: {} is missing", path.display());
        return None;
    }
    let raw = polycube_mesh::io::read_path(&path).expect("a readable model");
    Some(Arc::new(
        PreparedMesh::prepare(&raw).expect("a valid model"),
    ))
}

/// `raw` with every vertex multiplied by `g`.
pub fn rotate_raw(raw: &RawMesh, g: &nalgebra::Matrix3<f64>) -> RawMesh {
    let mut out = raw.clone();
    for p in &mut out.positions {
        let v = g * nalgebra::Vector3::new(p[0], p[1], p[2]);
        *p = [v.x, v.y, v.z];
    }
    out
}

/// A state after the cut stage (the spanning-tree cut, computed directly).
pub fn cut_state(mesh: Arc<PreparedMesh>) -> PipelineState {
    let cut = polycube_cut::compute_cut(mesh.mesh()).expect("a cut");
    let mut state = PipelineState::new(mesh);
    state.cut = Some(Arc::new(cut));
    state.history.push((StageKind::Cut, "spanning-tree".into()));
    state
}

/// Runs the quaternion field stage and rounding to completion with `params`.
pub fn run_stage1(state: &PipelineState, params: &Params) -> PipelineState {
    let cancelled = AtomicBool::new(false);
    let progress = |_p: polycube_pipeline::Progress| {};
    let mut field_cache: StageCache = None;
    let mut rounding_cache: StageCache = None;
    let mut ctx = RunContext::new(&cancelled, &progress, &mut field_cache);
    let s = run_stage(&IntrinsicField, state, params, &mut ctx).expect("the field stage");
    let mut ctx = RunContext::new(&cancelled, &progress, &mut rounding_cache);
    run_stage(&SuccessiveRounding, &s, params, &mut ctx).expect("rounding")
}

/// Patches and corners of a finished state.
pub fn structure(state: &PipelineState) -> LabelStructure {
    state_label_structure(state).expect("labels")
}

/// The extrinsic baseline: every facet takes the world axis closest to its
/// normal; compared without cuts (it has no transitions).
pub fn extrinsic_structure(mesh: &PreparedMesh) -> LabelStructure {
    let labels: Vec<Option<Axis>> = mesh
        .mesh()
        .conn()
        .boundary
        .iter()
        .map(|b| Some(Axis::closest(&b.normal)))
        .collect();
    label_structure(mesh.mesh(), None, &[], &labels)
}
