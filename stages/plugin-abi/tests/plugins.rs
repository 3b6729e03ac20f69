//! The plugin crates of the workspace, built as shared libraries and loaded
//! at run time: the extrinsic labeling on real models, panics, bad files,
//! cancellation, and the library's lifetime.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use polycube_pipeline::labeling::state_patch_rotations;
use polycube_pipeline::{
    Axis, CubeRotation, Origin, Params, PipelineState, Progress, RunContext, Stage, StageCache,
    StageError, StageKind, run_stage,
};
use polycube_plugin_abi::{PluginError, load_plugin, load_plugin_stages};

use common::{library, model};

mod common;

/// The stage `name` of `kind` in the plugin of `package`.
fn stage(package: &str, kind: StageKind, name: &str) -> Arc<dyn Stage> {
    let stages = load_plugin(&library(package)).unwrap_or_else(|e| panic!("{e}"));
    stages
        .into_iter()
        .find(|s| s.info().kind == kind && s.info().name == name)
        .expect("the plugin has the stage")
}

/// Runs `stage` directly with a fresh cancel flag, discarding progress.
fn run(
    stage: &dyn Stage,
    state: &PipelineState,
    params: &Params,
    cache: &mut StageCache,
) -> Result<PipelineState, StageError> {
    let cancelled = AtomicBool::new(false);
    let sink = |_: Progress| {};
    stage.run(
        state,
        params,
        &mut RunContext::new(&cancelled, &sink, cache),
    )
}

/// Runs `stage` through the pipeline's runner (order checks, history, timings).
fn run_in_pipeline(stage: &dyn Stage, state: &PipelineState) -> Result<PipelineState, StageError> {
    let cancelled = AtomicBool::new(false);
    let sink = |_: Progress| {};
    let mut cache = None;
    run_stage(
        stage,
        state,
        &Params::default(),
        &mut RunContext::new(&cancelled, &sink, &mut cache),
    )
}

/// The cut stage, the extrinsic field and the extrinsic labels on `name`,
/// checking that every label is the axis closest to its facet's normal.
fn extrinsic_pipeline(name: &str) -> Option<PipelineState> {
    let state = model(name)?;
    let field = stage(
        "polycube-plugin-extrinsic",
        StageKind::QuaternionField,
        "extrinsic",
    );
    let rounding = stage(
        "polycube-plugin-extrinsic",
        StageKind::Rounding,
        "extrinsic",
    );
    assert_eq!(
        rounding.info().origin,
        Origin::Plugin(
            library("polycube-plugin-extrinsic")
                .canonicalize()
                .unwrap()
                .display()
                .to_string()
        )
    );
    let cut = run_in_pipeline(&polycube_cut::SpanningTreeCut, &state).unwrap();
    let with_field = run_in_pipeline(field.as_ref(), &cut).unwrap();
    let labelled = run_in_pipeline(rounding.as_ref(), &with_field).unwrap();
    let boundary = &labelled.mesh.mesh().conn().boundary;
    let labels = labelled
        .labels
        .as_ref()
        .expect("the plugin labels the boundary");
    assert_eq!(labels.len(), boundary.len());
    for (b, label) in boundary.iter().zip(labels) {
        assert_eq!(*label, Some(Axis::closest(&b.normal)), "facet {}", b.facet);
    }
    let rounding_state = labelled.rounding.as_ref().unwrap();
    assert!(rounding_state.complete);
    assert_eq!(rounding_state.iterations, 0);
    let tets = labelled.mesh.mesh().tet_count();
    assert_eq!(
        labelled.quaternions.as_deref(),
        Some(&vec![[1.0, 0.0, 0.0, 0.0]; tets][..])
    );
    assert!(
        state_patch_rotations(&labelled)
            .iter()
            .all(|r| *r == CubeRotation::IDENTITY)
    );
    let chart = &labelled.cut.as_ref().unwrap().chart;
    let positions = labelled.mesh.mesh().positions();
    let map = labelled.map.as_ref().expect("the identity map");
    assert!(
        chart
            .vertex_origin
            .iter()
            .zip(map)
            .all(|(&v, p)| positions[v] == *p)
    );
    let report = &labelled.report["labeling"];
    assert_eq!(report["implementation"], "extrinsic");
    assert_eq!(report["iterations"], 0);
    let counted: u64 = Axis::ALL
        .iter()
        .map(|a| report["labels"][a.name()].as_u64().unwrap())
        .sum();
    assert_eq!(counted, boundary.len() as u64);
    assert_eq!(
        labelled
            .history
            .iter()
            .map(|(k, n)| (k.name(), n.as_str()))
            .collect::<Vec<_>>(),
        [
            ("cut", "spanning-tree"),
            ("quaternion_field", "extrinsic"),
            ("rounding", "extrinsic"),
        ]
    );
    assert!(
        Arc::ptr_eq(labelled.cut.as_ref().unwrap(), cut.cut.as_ref().unwrap()),
        "the host keeps its cut"
    );
    eprintln!("{name}: extrinsic labeling report {report}");
    Some(labelled)
}

#[test]
fn extrinsic_labels_the_cube_by_its_normals_into_six_patches_and_eight_corners() {
    let Some(state) = extrinsic_pipeline("cube.mesh") else {
        return;
    };
    let report = &state.report["labeling"];
    assert_eq!(report["patches"], 6);
    assert_eq!(report["corners"], 8);
    assert_eq!(report["edges"], 12);
}

#[test]
fn extrinsic_labels_the_torus_by_its_normals() {
    let Some(state) = extrinsic_pipeline("torus.mesh") else {
        return;
    };
    assert_eq!(state.mesh.topology.genus(), 1);
    assert!(
        state.cut.as_ref().unwrap().patch_count >= 1,
        "a genus-1 solid needs a cut"
    );
    // The torus has no flat side: an extrinsic labeling splits it into many
    // patches with corners, the paper's case against the extrinsic approach.
    assert!(state.report["labeling"]["corners"].as_u64().unwrap() > 0);
}

#[test]
fn a_panicking_plugin_returns_an_error_and_the_host_keeps_working() {
    let Some(state) = model("cube.mesh") else {
        return;
    };
    let panicking = stage(
        "polycube-plugin-panicking-test",
        StageKind::Rounding,
        "panic",
    );
    for _ in 0..2 {
        let mut cache = None;
        let Err(StageError::Failed(message)) =
            run(panicking.as_ref(), &state, &Params::default(), &mut cache)
        else {
            panic!("a panic must become a failure")
        };
        assert!(
            message.contains("panicked") && message.contains("deliberate panic"),
            "{message}"
        );
        assert!(
            message.contains("libpolycube_plugin_panicking_test"),
            "the message names the plugin: {message}"
        );
        assert!(
            message.contains("panicking-test/src/lib.rs:"),
            "the message says where: {message}"
        );
        assert!(cache.is_none());
    }
    let good = stage(
        "polycube-plugin-extrinsic",
        StageKind::Rounding,
        "extrinsic",
    );
    let next = run(good.as_ref(), &state, &Params::default(), &mut None).unwrap();
    assert_eq!(next.labels.unwrap().len(), state.boundary_facet_count());
}

#[test]
fn an_answer_with_wrong_lengths_is_refused() {
    let Some(state) = model("cube.mesh") else {
        return;
    };
    let bad = stage(
        "polycube-plugin-panicking-test",
        StageKind::Rounding,
        "wrong-length",
    );
    let Err(StageError::Failed(message)) = run(bad.as_ref(), &state, &Params::default(), &mut None)
    else {
        panic!("a wrong-length answer must be refused")
    };
    assert!(
        message.contains("labels.values") && message.contains("expected"),
        "{message}"
    );
}

#[test]
fn a_context_persists_between_calls_and_cancellation_crosses_the_abi() {
    let Some(state) = model("cube.mesh") else {
        return;
    };
    let counter = stage(
        "polycube-plugin-panicking-test",
        StageKind::QuaternionField,
        "counter",
    );
    let mut cache = None;
    let log = Mutex::new(Vec::new());
    let sink = |p: Progress| log.lock().unwrap().push(p);
    let cancelled = AtomicBool::new(false);
    for expected in 1..=2 {
        let next = counter
            .run(
                &state,
                &Params::default(),
                &mut RunContext::new(&cancelled, &sink, &mut cache),
            )
            .unwrap();
        assert_eq!(next.report["labeling"]["calls"], expected);
    }
    assert_eq!(
        log.lock().unwrap()[1],
        Progress {
            fraction: Some(0.5),
            message: "call 2".into()
        }
    );
    let params = Params::from_pairs([("wait_for_cancel", "true")]);
    let start = Instant::now();
    let result = std::thread::scope(|s| {
        s.spawn(|| {
            std::thread::sleep(Duration::from_millis(100));
            cancelled.store(true, Ordering::Relaxed);
        });
        counter.run(
            &state,
            &params,
            &mut RunContext::new(&cancelled, &sink, &mut cache),
        )
    });
    assert_eq!(result.unwrap_err(), StageError::Cancelled);
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "cancelled after {:?}",
        start.elapsed()
    );
}

#[test]
fn a_wrong_abi_version_is_refused_naming_both_versions() {
    let path = library("polycube-plugin-bad-abi-test");
    let e = load_plugin(&path)
        .err()
        .expect("a future ABI must be refused");
    assert!(
        matches!(
            e,
            PluginError::AbiVersion {
                found: 999,
                expected: 1,
                ..
            }
        ),
        "{e}"
    );
    let text = e.to_string();
    assert!(
        text.contains("libpolycube_plugin_bad_abi_test") && text.contains("version 999"),
        "{text}"
    );
}

#[test]
fn a_library_without_the_entry_symbol_and_a_non_library_are_refused() {
    let path = library("polycube-plugin-no-entry-test");
    let e = load_plugin(&path)
        .err()
        .expect("a library without the entry must be refused");
    assert!(matches!(e, PluginError::MissingEntry { .. }), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("libpolycube_plugin_no_entry_test") && text.contains("polycube_plugin_entry"),
        "{text}"
    );
    let not_a_library = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/ABI.md"));
    let e = load_plugin(not_a_library)
        .err()
        .expect("a text file is no library");
    assert!(
        matches!(e, PluginError::Open { .. }) && e.to_string().contains("ABI.md"),
        "{e}"
    );
    let e = load_plugin(Path::new("/nonexistent/plugin.so"))
        .err()
        .expect("a missing file");
    assert!(e.to_string().contains("/nonexistent/plugin.so"), "{e}");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let e = load_plugin(dir).err().expect("a directory is no library");
    assert!(matches!(e, PluginError::NotAFile { .. }), "{e}");
}

#[cfg(unix)]
#[test]
fn a_fifo_is_refused_at_once_instead_of_blocking_the_loader() {
    let fifo = std::env::temp_dir().join(format!("polycube-abi-fifo-{}", std::process::id()));
    let _ = std::fs::remove_file(&fifo);
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|s| s.success()) {
        eprintln!("skipping: mkfifo is not available");
        return;
    }
    let e = load_plugin(&fifo).err().expect("a FIFO is no library");
    let _ = std::fs::remove_file(&fifo);
    assert!(matches!(e, PluginError::NotAFile { .. }), "{e}");
    assert!(e.to_string().contains("not a regular file"), "{e}");
}

#[test]
fn the_library_stays_loaded_while_a_stage_or_a_context_from_it_lives() {
    let Some(state) = model("cube.mesh") else {
        return;
    };
    let mut stages = load_plugin_stages(&library("polycube-plugin-panicking-test")).unwrap();
    let counter = stages.remove(
        stages
            .iter()
            .position(|s| s.info().name == "counter")
            .unwrap(),
    );
    let library = counter.library().clone();
    assert_eq!(
        Arc::strong_count(&library),
        4,
        "three stages and this handle"
    );
    drop(stages);
    assert_eq!(
        Arc::strong_count(&library),
        2,
        "the kept stage and this handle"
    );
    drop(library);
    let mut cache = None;
    assert!(run(counter.as_ref(), &state, &Params::default(), &mut cache).is_ok());
    let library = counter.library().clone();
    assert_eq!(
        Arc::strong_count(&library),
        3,
        "the stage, its context and this handle"
    );
    drop(counter);
    drop(library);
    // Only the context holds the library now; destroying it calls into it.
    drop(cache);
}
