//! The whole pipeline on one state, in process: every stage in order, then
//! the refinement of [`polycube_pipeline::verdict::refinement`] while the
//! mesh is invalid, keeping the best result. The daemon's RunPipeline
//! streams the same sequence with its own locking; the benchmark and the
//! every-model test run this.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use polycube_pipeline::verdict::refinement;
use polycube_pipeline::{
    Params, PipelineState, Progress, Registry, RunContext, StageCache, StageError, StageKind,
    Verdict, run_stage, verdict,
};

/// An implementation and parameters for one stage; stages without one run
/// their default with no parameters.
#[derive(Debug, Clone, Default)]
pub struct Choice {
    /// The implementation's name; empty for the default.
    pub implementation: String,
    /// Its parameters.
    pub params: Params,
}

/// What [`run_pipeline`] did.
#[derive(Debug)]
pub struct PipelineRun {
    /// The state after the last stage that succeeded (the best attempt).
    pub state: PipelineState,
    /// The judgement of the kept result (invalid with the failing stage's
    /// reason when no hex mesh came out).
    pub verdict: Option<Verdict>,
    /// Quantizations at a finer size after the first.
    pub refinements: usize,
    /// The stage that failed in the kept attempt, with its error.
    pub failure: Option<(StageKind, StageError)>,
    /// Seconds per stage run, in order (refinements append theirs).
    pub seconds: Vec<(StageKind, f64)>,
}

/// How good an attempt is: a valid mesh, then any mesh, then a failure.
fn rank(v: &Option<Verdict>, failed: bool) -> u8 {
    match (v, failed) {
        (Some(v), false) if v.valid => 2,
        (Some(_), false) => 1,
        _ => 0,
    }
}

/// Runs `stages` (in pipeline order) on `state` with `choose` giving each
/// stage's implementation and parameters. `cancelled` stops it between and
/// inside stages (the error is then the failure, and nothing is refined).
pub fn run_pipeline(
    registry: &Registry,
    state: PipelineState,
    stages: &[StageKind],
    choose: &dyn Fn(StageKind) -> Choice,
    cancelled: &AtomicBool,
    progress: &(dyn Fn(StageKind, Progress) + Sync),
) -> PipelineRun {
    let mut run = PipelineRun {
        state,
        verdict: None,
        refinements: 0,
        failure: None,
        seconds: Vec::new(),
    };
    run.failure = run_stages(
        registry,
        &mut run,
        stages,
        choose,
        &|_| None,
        cancelled,
        progress,
    );
    run.verdict = judge(&run);
    let user_quantize = choose(StageKind::Quantize).params;
    let from_quantize: Vec<StageKind> = stages
        .iter()
        .copied()
        .filter(|k| *k >= StageKind::Quantize)
        .collect();
    // Why each refinement was tried: the verdict of the attempt before it
    // (which names a failed stage too), so a user sees what the first size
    // got wrong. The daemon's own loop (server/src/pipeline.rs) keeps the same list.
    let mut refinement_reasons: Vec<String> = Vec::new();
    while from_quantize.first() == Some(&StageKind::Quantize) {
        let failed = match &run.failure {
            None => false,
            Some((kind, StageError::Unusable { .. })) if *kind > StageKind::Quantize => true,
            Some(_) => break,
        };
        let Some(params) = refinement(&run.state.report, failed, &user_quantize, run.refinements)
        else {
            break;
        };
        refinement_reasons.push(
            run.verdict
                .as_ref()
                .map(|v| v.reasons.join("; "))
                .unwrap_or_default(),
        );
        let kept = (run.state.clone(), run.verdict.clone(), run.failure.take());
        run.refinements += 1;
        let quantize = params.clone();
        run.failure = run_stages(
            registry,
            &mut run,
            &from_quantize,
            choose,
            &|k| (k == StageKind::Quantize).then(|| quantize.clone()),
            cancelled,
            progress,
        );
        run.verdict = judge(&run);
        if rank(&run.verdict, run.failure.is_some()) < rank(&kept.1, kept.2.is_some()) {
            (run.state, run.verdict, run.failure) = kept;
        }
    }
    if let Some(v) = &run.verdict {
        let mut json = v.to_json();
        json["refinements"] = run.refinements.into();
        json["refinement_reasons"] = refinement_reasons.into();
        run.state.report.insert("verdict".into(), json);
    }
    run
}

fn judge(run: &PipelineRun) -> Option<Verdict> {
    match &run.failure {
        Some((_, e @ StageError::Unusable { .. })) => {
            Some(Verdict::failed(&run.state.report, e.to_string()))
        }
        Some(_) => None,
        None => verdict(&run.state.report),
    }
}

/// Runs `stages` in order until one fails; `override_params` replaces a
/// stage's parameters. Returns the failure.
fn run_stages(
    registry: &Registry,
    run: &mut PipelineRun,
    stages: &[StageKind],
    choose: &dyn Fn(StageKind) -> Choice,
    override_params: &dyn Fn(StageKind) -> Option<Params>,
    cancelled: &AtomicBool,
    progress: &(dyn Fn(StageKind, Progress) + Sync),
) -> Option<(StageKind, StageError)> {
    for &kind in stages {
        let choice = choose(kind);
        let params = override_params(kind).unwrap_or(choice.params);
        let stage = match registry.get(kind, &choice.implementation) {
            Ok(s) => s,
            Err(e) => return Some((kind, e)),
        };
        let mut cache: StageCache = None;
        let sink = |p: Progress| progress(kind, p);
        let start = Instant::now();
        let result = run_stage(
            stage.as_ref(),
            &run.state,
            &params,
            &mut RunContext::new(cancelled, &sink, &mut cache),
        );
        run.seconds.push((kind, start.elapsed().as_secs_f64()));
        match result {
            Ok(next) => run.state = next,
            Err(e) => return Some((kind, e)),
        }
    }
    None
}
