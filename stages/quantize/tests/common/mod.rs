//! Helpers shared by the quantization tests: the real stage I and stage II
//! through the pipeline runner, and checks of a quantized state made
//! independently of the quantizer's own figures.
#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use polycube_mesh::{PreparedMesh, RawMesh, Vec3};
use polycube_pipeline::labeling::state_label_structure;
use polycube_pipeline::{
    Params, PipelineState, Progress, RunContext, Stage, StageCache, StageError, run_stage,
};

/// The shared models folder, relative to this crate.
pub fn models_dir() -> PathBuf {
    polycube_testkit::models_dir()
}

/// A model's raw mesh, or `None` (with a note) when the folder is missing.
pub fn raw(name: &str) -> Option<RawMesh> {
    let path = models_dir().join(name);
    if !path.exists() {
        eprintln!("skipping: {} is missing", path.display());
        return None;
    }
    Some(polycube_mesh::io::read_path(&path).expect("the model reads"))
}

/// Runs `stage` through the runner with its own cache.
pub fn run(
    stage: &dyn Stage,
    state: &PipelineState,
    params: &Params,
) -> Result<PipelineState, StageError> {
    let mut cache: StageCache = None;
    run_cached(stage, state, params, &mut cache)
}

/// Runs `stage` through the runner with `cache`.
pub fn run_cached(
    stage: &dyn Stage,
    state: &PipelineState,
    params: &Params,
    cache: &mut StageCache,
) -> Result<PipelineState, StageError> {
    let cancelled = AtomicBool::new(false);
    let sink = |_: Progress| {};
    run_stage(
        stage,
        state,
        params,
        &mut RunContext::new(&cancelled, &sink, cache),
    )
}

/// Cut, stage I (intrinsic field, successive rounding) and stage II
/// (gregson-poisson) on `raw`, all through the runner.
pub fn stage2_of(raw: &RawMesh) -> PipelineState {
    let mesh = Arc::new(PreparedMesh::prepare(raw).expect("the model validates"));
    let mut state = PipelineState::new(mesh);
    let none = Params::default();
    state = run(&polycube_cut::SpanningTreeCut, &state, &none).expect("cut");
    state = run(&polycube_soft_align::IntrinsicField, &state, &none).expect("field");
    state = run(&polycube_soft_align::SuccessiveRounding, &state, &none).expect("rounding");
    run(&polycube_hard_align::GregsonPoisson, &state, &none).expect("stage II")
}

/// [`stage2_of`] a shared model, or `None` when it is missing.
pub fn stage2(name: &str) -> Option<PipelineState> {
    raw(name).map(|r| stage2_of(&r))
}

/// `raw` rotated by `g` and moved by `t`.
pub fn moved(raw: &RawMesh, g: &nalgebra::Matrix3<f64>, t: Vec3) -> RawMesh {
    let mut out = raw.clone();
    for p in &mut out.positions {
        let v = g * Vec3::new(p[0], p[1], p[2]) + t;
        *p = [v.x, v.y, v.z];
    }
    out
}

/// The chart vertices of boundary facet `b`, in its tet.
pub fn facet_chart_vertices(state: &PipelineState, b: usize) -> [usize; 3] {
    let mesh = state.mesh.mesh();
    let facet = &mesh.conn().boundary[b];
    let cut = state.cut.as_deref().unwrap();
    facet.vertices.map(|v| {
        let k = mesh.tets()[facet.tet].iter().position(|&x| x == v).unwrap();
        cut.chart.tet_vertices[facet.tet][k]
    })
}

/// Checks what a quantized state must be, from the state alone: every
/// boundary facet on an integer plane of its axis, every translation
/// integral, every cut facet's sides related by its transition. Returns the
/// area of every patch (grid units squared) and the domain volume.
pub fn check_quantized(state: &PipelineState) -> (Vec<f64>, f64) {
    let mesh = state.mesh.mesh();
    let conn = mesh.conn();
    let cut = state.cut.as_deref().unwrap();
    let map = state.map.as_deref().unwrap();
    let transitions = state.transitions.as_deref().unwrap_or_default();
    assert_eq!(
        state.map_stage,
        Some(polycube_pipeline::StageKind::Quantize)
    );
    for (b, label) in state.labels.as_deref().unwrap().iter().enumerate() {
        let d = label.unwrap().dimension();
        for c in facet_chart_vertices(state, b) {
            let x = map[c][d];
            assert_eq!(
                x,
                x.round(),
                "boundary facet {b} lies off an integer plane: {x}"
            );
        }
    }
    for (p, t) in transitions.iter().enumerate() {
        for k in 0..3 {
            assert_eq!(
                t.translation[k],
                t.translation[k].round(),
                "translation of cut patch {p}: {:?}",
                t.translation
            );
        }
    }
    for (i, &f) in cut.cut_facets.iter().enumerate() {
        let [a, b] = cut.sides[i];
        let t = &transitions[cut.patch_of[i]];
        for v in conn.facets[f] {
            let ka = mesh.tets()[a].iter().position(|&x| x == v).unwrap();
            let kb = mesh.tets()[b].iter().position(|&x| x == v).unwrap();
            let (ca, cb) = (cut.chart.tet_vertices[a][ka], cut.chart.tet_vertices[b][kb]);
            let err = (map[cb] - (t.rotation.matrix() * map[ca] + t.translation)).amax();
            assert!(err < 1e-8, "cut facet {f}: sides {err:e} apart");
        }
    }
    let structure = state_label_structure(state).expect("labels");
    let mut areas = vec![0.0; structure.patch_count];
    for b in 0..conn.boundary.len() {
        let p = facet_chart_vertices(state, b).map(|c| map[c]);
        areas[structure.patch_of[b]] += 0.5 * (p[1] - p[0]).cross(&(p[2] - p[0])).norm();
    }
    let volume = cut
        .chart
        .tet_vertices
        .iter()
        .map(|c| {
            polycube_mesh::geometry::six_signed_volume(
                &map[c[0]], &map[c[1]], &map[c[2]], &map[c[3]],
            ) / 6.0
        })
        .sum();
    (areas, volume)
}

/// Stage II of a shared model, computed once per test binary.
pub fn shared_stage2(name: &'static str) -> Option<PipelineState> {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    type Slot = Arc<OnceLock<Option<PipelineState>>>;
    static STATES: OnceLock<Mutex<HashMap<&'static str, Slot>>> = OnceLock::new();
    let slot = STATES
        .get_or_init(Default::default)
        .lock()
        .unwrap()
        .entry(name)
        .or_default()
        .clone();
    slot.get_or_init(|| stage2(name)).clone()
}
