//! The plain-rounding plugin built as a shared library, loaded and run
//! through the pipeline runner against the built-in greedy-mip.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, OnceLock};

use polycube_mesh::PreparedMesh;
use polycube_pipeline::{
    Origin, Params, PipelineState, Progress, RunContext, Stage, StageError, StageKind, run_stage,
};

/// Builds this crate's cdylib with the cargo running the test, in the same
/// target directory and profile (the outer build has released its lock by
/// the time tests run), and returns its path.
fn library() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let exe = std::env::current_exe().expect("the test knows its executable");
        let profile_dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("target/<profile>/deps/<test>");
        let target_dir = profile_dir.parent().expect("target/<profile> has a parent");
        let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
            Some("debug") | None => "dev",
            Some(other) => other,
        };
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let output = Command::new(cargo)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["build", "--profile", profile])
            .args(polycube_testkit::WORKSPACE_BUILD)
            .arg("--target-dir")
            .arg(target_dir)
            .output()
            .expect("cargo starts");
        assert!(
            output.status.success(),
            "building the plugin failed:\n{}",
            String::from_utf8_lossy(&output.stderr)
        );
        let file = format!(
            "{}{}{}",
            std::env::consts::DLL_PREFIX,
            env!("CARGO_PKG_NAME").replace('-', "_"),
            std::env::consts::DLL_SUFFIX
        );
        let path = profile_dir.join(file);
        assert!(path.exists(), "{} was not built", path.display());
        path
    })
}

fn loaded() -> Arc<dyn Stage> {
    let stages = polycube_plugin_abi::load_plugin(library()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(stages.len(), 1);
    let stage = stages.into_iter().next().unwrap();
    let info = stage.info();
    assert_eq!(
        (info.kind, info.name.as_str()),
        (StageKind::Quantize, "plain-rounding")
    );
    assert!(matches!(info.origin, Origin::Plugin(_)));
    stage
}

fn run(
    stage: &dyn Stage,
    state: &PipelineState,
    params: &Params,
) -> Result<PipelineState, StageError> {
    let cancelled = AtomicBool::new(false);
    let sink = |_: Progress| {};
    let mut cache = None;
    run_stage(
        stage,
        state,
        params,
        &mut RunContext::new(&cancelled, &sink, &mut cache),
    )
}

/// The chair after the real stage I and stage II, once per test binary.
fn chair() -> Option<PipelineState> {
    static STATE: OnceLock<Option<PipelineState>> = OnceLock::new();
    STATE
        .get_or_init(|| {
            let path = polycube_testkit::model_path("chair.mesh")?;
            let raw = polycube_mesh::io::read_path(&path).expect("the chair reads");
            let mut state = PipelineState::new(Arc::new(
                PreparedMesh::prepare(&raw).expect("the chair validates"),
            ));
            let none = Params::default();
            state = run(&polycube_cut::SpanningTreeCut, &state, &none).expect("cut");
            state = run(&polycube_soft_align::IntrinsicField, &state, &none).expect("field");
            state = run(&polycube_soft_align::SuccessiveRounding, &state, &none).expect("rounding");
            Some(run(&polycube_hard_align::GregsonPoisson, &state, &none).expect("stage II"))
        })
        .clone()
}

/// Every boundary facet on an integer plane, every translation integral.
fn assert_integral(state: &PipelineState) {
    let mesh = state.mesh.mesh();
    let cut = state.cut.as_deref().unwrap();
    let map = state.map.as_deref().unwrap();
    for (b, facet) in mesh.conn().boundary.iter().enumerate() {
        let d = state.labels.as_ref().unwrap()[b].unwrap().dimension();
        for v in facet.vertices {
            let k = mesh.tets()[facet.tet].iter().position(|&x| x == v).unwrap();
            let x = map[cut.chart.tet_vertices[facet.tet][k]][d];
            assert_eq!(x, x.round(), "facet {b} off its integer plane");
        }
    }
    for t in state.transitions.as_deref().unwrap_or_default() {
        assert_eq!(t.translation, t.translation.map(f64::round));
    }
}

#[test]
fn the_loaded_plugin_collapses_the_coarse_chair_where_greedy_mip_does_not() {
    let Some(state) = chair() else { return };
    let coarse = Params::from_pairs([("scale", "0.5")]);
    let plain = run(loaded().as_ref(), &state, &coarse).expect("the plugin runs");
    let greedy = run(&polycube_quantize::GreedyMip, &state, &coarse).expect("greedy-mip runs");
    assert_integral(&plain);
    assert_integral(&greedy);
    let (p, g) = (
        &plain.report["quantization"],
        &greedy.report["quantization"],
    );
    eprintln!("plain-rounding: {p}\ngreedy-mip: {g}");
    assert_eq!(p["method"], "plain-rounding");
    assert_eq!(
        plain.history.last().map(|h| h.1.as_str()),
        Some("plain-rounding")
    );
    assert_eq!(p["scale"], g["scale"]);
    assert!(
        p["collapsed_patches"].as_u64().unwrap() >= 1,
        "plain rounding squashes thin parts"
    );
    assert_eq!(g["collapsed_patches"], 0);
    assert!(p["hexes_expected"].as_f64().unwrap() < g["hexes_expected"].as_f64().unwrap());

    // The library called directly gives the same answer as through the ABI.
    let direct = run(
        &polycube_plugin_plain_rounding::PlainRounding,
        &state,
        &coarse,
    )
    .expect("runs");
    assert_eq!(direct.map, plain.map);
    assert_eq!(direct.transitions, plain.transitions);
}

#[test]
fn the_plugin_refuses_unknown_parameters_and_a_state_before_stage_two() {
    let Some(state) = chair() else { return };
    let stage = loaded();
    let e = run(
        stage.as_ref(),
        &state,
        &Params::from_pairs([("keep_order", "true")]),
    );
    assert!(matches!(e, Err(StageError::InvalidParameter(_))), "{e:?}");
    let mut early = state.clone();
    early.invalidate_from(StageKind::HardAlign);
    assert!(matches!(
        run(stage.as_ref(), &early, &Params::default()),
        Err(StageError::Precondition(_))
    ));
    // At the default scale the chair's parts are thick enough for plain rounding.
    let fine = run(stage.as_ref(), &state, &Params::default()).expect("runs");
    assert_integral(&fine);
    assert_eq!(fine.report["quantization"]["collapsed_patches"], 0);
}
