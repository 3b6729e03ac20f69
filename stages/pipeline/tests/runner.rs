//! The registry and `run_stage`: defaults, order checks, invalidation,
//! untouched state on failure, timings.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use polycube_mesh::{PreparedMesh, RawMesh};
use polycube_pipeline::{
    Origin, Params, PipelineState, Registry, RunContext, Stage, StageCache, StageError, StageInfo,
    StageKind, run_stage,
};

/// A unit cube split into six tets around its main diagonal.
fn cube_state() -> PipelineState {
    PipelineState::new(Arc::new(
        PreparedMesh::prepare(&RawMesh::unit_cube()).unwrap(),
    ))
}

/// A stage that records itself in the report, or fails when asked to.
struct Fake(StageKind, &'static str);

impl Stage for Fake {
    fn info(&self) -> StageInfo {
        StageInfo {
            kind: self.0,
            name: self.1.into(),
            version: "1".into(),
            origin: Origin::Builtin,
        }
    }
    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        _ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        if params.bool("fail", false)? {
            return Err(StageError::Failed("asked to fail".into()));
        }
        let mut next = state.clone();
        next.report.insert(
            self.0.report_sections_from()[0].to_string(),
            serde_json::json!({ "by": self.1 }),
        );
        Ok(next)
    }
}

fn run(
    stage: &dyn Stage,
    state: &PipelineState,
    params: &Params,
) -> Result<PipelineState, StageError> {
    let cancelled = AtomicBool::new(false);
    let mut cache: StageCache = None;
    let progress = |_| {};
    run_stage(
        stage,
        state,
        params,
        &mut RunContext::new(&cancelled, &progress, &mut cache),
    )
}

#[test]
fn registry_defaults_to_the_first_implementation_and_refuses_duplicates() {
    let mut r = Registry::new();
    r.register(Arc::new(Fake(StageKind::Cut, "a"))).unwrap();
    r.register(Arc::new(Fake(StageKind::Cut, "b"))).unwrap();
    assert!(r.register(Arc::new(Fake(StageKind::Cut, "a"))).is_err());
    assert_eq!(r.get(StageKind::Cut, "").unwrap().info().name, "a");
    assert_eq!(r.get(StageKind::Cut, "b").unwrap().info().name, "b");
    assert!(matches!(
        r.get(StageKind::Cut, "c"),
        Err(StageError::Precondition(_))
    ));
    assert!(matches!(
        r.get(StageKind::Quantize, ""),
        Err(StageError::Unimplemented(_))
    ));
    r.unregister(StageKind::Cut, "a");
    assert_eq!(r.default_name(StageKind::Cut), Some("b"));
    assert_eq!(r.list().len(), 1);
}

#[test]
fn out_of_order_stages_say_what_to_run_first() {
    let state = cube_state();
    let err = run(&Fake(StageKind::HardAlign, "x"), &state, &Params::default()).unwrap_err();
    let StageError::Precondition(message) = err else {
        panic!("expected a precondition error")
    };
    assert!(message.to_string().contains("RunRounding"), "{message}");
}

#[test]
fn a_failed_stage_leaves_the_state_as_it_was_and_rerunning_invalidates_later_results() {
    let state = cube_state();
    let cut = run(&Fake(StageKind::Cut, "x"), &state, &Params::default()).unwrap();
    let field = run(
        &Fake(StageKind::QuaternionField, "x"),
        &cut,
        &Params::default(),
    )
    .unwrap();
    assert!(field.has_run(StageKind::QuaternionField));
    assert!(field.report.contains_key("labeling"));
    assert!(field.report["timings_s"]["stage1"].as_f64().unwrap() >= 0.0);

    let fail = Params::from_pairs([("fail", "true")]);
    assert!(run(&Fake(StageKind::Cut, "x"), &field, &fail).is_err());
    assert!(field.has_run(StageKind::QuaternionField));

    let recut = run(&Fake(StageKind::Cut, "x"), &field, &Params::default()).unwrap();
    assert!(recut.has_run(StageKind::Cut));
    assert!(!recut.has_run(StageKind::QuaternionField));
    assert!(!recut.report.contains_key("labeling"));
    assert!(recut.report["timings_s"].get("stage1").is_none());
    assert!(recut.report.contains_key("model"));
}

#[test]
fn bad_parameters_are_refused_by_name() {
    let p = Params::from_pairs([("omega", "ten"), ("steps", "-1")]);
    assert!(
        matches!(p.f64("omega", 10.0), Err(StageError::InvalidParameter(m)) if m.to_string().contains("omega"))
    );
    assert!(p.usize("steps", 1).is_err());
    assert_eq!(p.f64("missing", 2.5).unwrap(), 2.5);
}
