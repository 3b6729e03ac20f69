//! Both sides of the ABI in one process: stages exported with the plugin
//! helpers, read back through the loader's table checks and run through the
//! host's `PluginStage`, without building a shared library.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use polycube_pipeline::{
    Axis, Origin, Params, PipelineState, Progress, RunContext, Stage, StageCache, StageError,
    StageInfo, StageKind,
};

use crate::export::{ExportedPlugin, FnStage, entry};
use crate::host_stage::PluginStage;
use crate::loader::stages_from_table;
use crate::test_support::cube_state;

fn label_by_normals(mut state: PipelineState, _: &Params) -> Result<PipelineState, StageError> {
    state.labels = Some(
        state
            .mesh
            .mesh()
            .conn()
            .boundary
            .iter()
            .map(|b| Some(Axis::closest(&b.normal)))
            .collect(),
    );
    state.report.insert(
        "labeling".into(),
        serde_json::json!({ "implementation": "normals" }),
    );
    state
        .report
        .insert("model".into(), serde_json::json!("overwritten"));
    Ok(state)
}

fn panics(_: PipelineState, _: &Params) -> Result<PipelineState, StageError> {
    panic!("boom {}", 42)
}

fn refuses(_: PipelineState, params: &Params) -> Result<PipelineState, StageError> {
    params.usize("steps", 1)?;
    Err(StageError::precondition("run the cut first"))
}

fn wrong_length(mut state: PipelineState, _: &Params) -> Result<PipelineState, StageError> {
    state.quaternions = Some(vec![[1.0, 0.0, 0.0, 0.0]]);
    Ok(state)
}

/// Contexts destroyed so far (the counter's cache value counts its drops).
static DESTROYED: AtomicUsize = AtomicUsize::new(0);

struct Calls(u64);

impl Drop for Calls {
    fn drop(&mut self) {
        DESTROYED.fetch_add(1, Ordering::SeqCst);
    }
}

/// Counts calls in its cache, reports progress, waits for cancellation on request.
struct Counter;

impl Stage for Counter {
    fn info(&self) -> StageInfo {
        StageInfo {
            kind: StageKind::QuaternionField,
            name: "counter".into(),
            version: "2".into(),
            origin: Origin::Builtin,
        }
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        let calls = ctx
            .cache
            .get_or_insert_with(|| Box::new(Calls(0)))
            .downcast_mut::<Calls>()
            .unwrap();
        calls.0 += 1;
        let n = calls.0;
        ctx.progress(Some(0.25), format!("call {n}"));
        ctx.progress(None, "unknown");
        if params.bool("wait_for_cancel", false)? {
            let start = Instant::now();
            while start.elapsed() < Duration::from_secs(10) {
                ctx.check_cancelled()?;
                std::thread::sleep(Duration::from_millis(1));
            }
            return Err(StageError::Failed("never cancelled".into()));
        }
        let mut next = state.clone();
        next.report
            .insert("labeling".into(), serde_json::json!({ "calls": n }));
        Ok(next)
    }
}

fn exported() -> Vec<Box<dyn Stage>> {
    vec![
        Box::new(FnStage::new(
            StageKind::Rounding,
            "normals",
            "1",
            label_by_normals,
        )),
        Box::new(FnStage::new(StageKind::Rounding, "panics", "1", panics)),
        Box::new(FnStage::new(StageKind::Rounding, "refuses", "1", refuses)),
        Box::new(FnStage::new(
            StageKind::Rounding,
            "wrong-length",
            "1",
            wrong_length,
        )),
        Box::new(Counter),
    ]
}

fn plugin(name: &str) -> Arc<PluginStage> {
    static PLUGIN: OnceLock<Option<ExportedPlugin>> = OnceLock::new();
    let table = entry(&PLUGIN, exported);
    // SAFETY: the table lives in a static of this process.
    let stages = unsafe { stages_from_table(Path::new("in-process"), table, None) }.unwrap();
    stages.into_iter().find(|s| s.info().name == name).unwrap()
}

/// Runs `stage` with a cancel flag, a progress log and `cache`.
fn run(
    stage: &dyn Stage,
    state: &PipelineState,
    params: &Params,
    cache: &mut StageCache,
) -> (Result<PipelineState, StageError>, Vec<Progress>) {
    let cancelled = AtomicBool::new(false);
    let log = Mutex::new(Vec::new());
    let sink = |p: Progress| log.lock().unwrap().push(p);
    let result = stage.run(
        state,
        params,
        &mut RunContext::new(&cancelled, &sink, cache),
    );
    (result, log.into_inner().unwrap())
}

#[test]
fn a_plain_function_runs_across_the_abi_and_writes_only_its_own_results() {
    let stage = plugin("normals");
    assert_eq!(stage.info().origin, Origin::Plugin("in-process".into()));
    let mut state = cube_state();
    state.history.push((StageKind::Cut, "spanning-tree".into()));
    let (result, _) = run(stage.as_ref(), &state, &Params::default(), &mut None);
    let next = result.unwrap();
    assert!(
        Arc::ptr_eq(&next.mesh, &state.mesh),
        "the host keeps its mesh"
    );
    let labels = next.labels.unwrap();
    let expected: Vec<_> = state
        .mesh
        .mesh()
        .conn()
        .boundary
        .iter()
        .map(|b| Some(Axis::closest(&b.normal)))
        .collect();
    assert_eq!(labels, expected);
    assert_eq!(next.report["labeling"]["implementation"], "normals");
    assert_eq!(
        next.report["model"], state.report["model"],
        "other sections come from the input"
    );
    assert_eq!(next.history, state.history);
}

#[test]
fn a_panic_becomes_an_error_and_the_next_calls_work() {
    let stage = plugin("panics");
    let state = cube_state();
    for _ in 0..2 {
        let mut cache: StageCache = None;
        let (result, _) = run(stage.as_ref(), &state, &Params::default(), &mut cache);
        let Err(StageError::Failed(message)) = result else {
            panic!("expected a failure, got {result:?}")
        };
        assert!(
            message.contains("panicked") && message.contains("boom 42"),
            "{message}"
        );
        assert!(message.contains("rounding \"panics\""), "{message}");
        assert!(
            cache.is_none(),
            "the context of a panicked call is destroyed"
        );
    }
    let (result, _) = run(
        plugin("normals").as_ref(),
        &state,
        &Params::default(),
        &mut None,
    );
    assert!(result.is_ok());
}

#[test]
fn stage_errors_keep_their_kind_and_bad_answers_are_refused() {
    let state = cube_state();
    let (result, _) = run(
        plugin("refuses").as_ref(),
        &state,
        &Params::default(),
        &mut None,
    );
    assert_eq!(
        result.unwrap_err(),
        StageError::precondition("run the cut first")
    );
    let bad = Params::from_pairs([("steps", "many")]);
    let (result, _) = run(plugin("refuses").as_ref(), &state, &bad, &mut None);
    assert!(
        matches!(result, Err(StageError::InvalidParameter(m)) if m.to_string().contains("steps"))
    );
    let (result, _) = run(
        plugin("wrong-length").as_ref(),
        &state,
        &Params::default(),
        &mut None,
    );
    let Err(StageError::Failed(message)) = result else {
        panic!("expected a failure, got {result:?}")
    };
    assert!(
        message.contains("invalid answer") && message.contains("quaternions.values"),
        "{message}"
    );
}

#[test]
fn the_context_lives_in_the_cache_between_calls_and_is_destroyed_with_it() {
    let stage = plugin("counter");
    let state = cube_state();
    let mut cache: StageCache = None;
    for expected in 1..=3 {
        let (result, progress) = run(stage.as_ref(), &state, &Params::default(), &mut cache);
        assert_eq!(result.unwrap().report["labeling"]["calls"], expected);
        assert_eq!(
            progress,
            [
                Progress {
                    fraction: Some(0.25),
                    message: format!("call {expected}")
                },
                Progress {
                    fraction: None,
                    message: "unknown".into()
                },
            ]
        );
    }
    let (result, _) = run(stage.as_ref(), &state, &Params::default(), &mut None);
    assert_eq!(
        result.unwrap().report["labeling"]["calls"],
        1,
        "a fresh cache gets a fresh context"
    );
    let before = DESTROYED.load(Ordering::SeqCst);
    drop(cache);
    assert_eq!(
        DESTROYED.load(Ordering::SeqCst),
        before + 1,
        "dropping the cache destroys the context"
    );
}

#[test]
fn cancellation_reaches_the_plugin_through_the_flag() {
    let stage = plugin("counter");
    let state = cube_state();
    let cancelled = AtomicBool::new(false);
    let mut cache = None;
    let params = Params::from_pairs([("wait_for_cancel", "true")]);
    let start = Instant::now();
    let result = std::thread::scope(|s| {
        s.spawn(|| {
            std::thread::sleep(Duration::from_millis(50));
            cancelled.store(true, Ordering::Relaxed);
        });
        let sink = |_: Progress| {};
        stage.run(
            &state,
            &params,
            &mut RunContext::new(&cancelled, &sink, &mut cache),
        )
    });
    assert_eq!(result.unwrap_err(), StageError::Cancelled);
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "took {:?}",
        start.elapsed()
    );
}
