//! Running one stage on a state: order checks, invalidation of later results,
//! timing and history. The daemon, the CLI and the benchmarks all go through here.

use std::time::Instant;

use crate::stage::{Params, Precondition, RunContext, Stage, StageError, StageKind, check_params};
use crate::state::PipelineState;

impl StageKind {
    /// The stage that must have run before this one, if any.
    pub fn requires(self) -> Option<StageKind> {
        use StageKind::*;
        match self {
            // The cut needs a tet mesh, not the tetrahedralize stage: a tet
            // input has one from the start ([`check_order`] refuses a surface).
            Tetrahedralize | Cut => None,
            QuaternionField => Some(Cut),
            Rounding => Some(QuaternionField),
            HardAlign => Some(Rounding),
            Quantize => Some(HardAlign),
            Repair => Some(Quantize),
            ExtractHex => Some(Quantize),
            ImproveHex => Some(ExtractHex),
        }
    }

    /// The RPC (and CLI subcommand) that runs this stage, for messages.
    pub fn rpc_name(self) -> &'static str {
        use StageKind::*;
        match self {
            Tetrahedralize => "Tetrahedralize",
            Cut => "Cut",
            QuaternionField => "SolveQuaternionField",
            Rounding => "RunRounding",
            HardAlign => "HardAlign",
            Quantize => "Quantize",
            Repair => "RepairInjectivity",
            ExtractHex => "ExtractHex",
            ImproveHex => "ImproveHex",
        }
    }
}

/// Checks that `kind` may run on `state` now.
pub fn check_order(state: &PipelineState, kind: StageKind) -> Result<(), StageError> {
    if kind != StageKind::Tetrahedralize && state.mesh.is_empty() {
        return Err(StageError::precondition(format!(
            "stage {} needs a tet mesh, but {} is a surface: run {} first (a tetrahedralize plugin, e.g. tetgen)",
            kind.name(),
            state.mesh.name,
            StageKind::Tetrahedralize.rpc_name()
        )));
    }
    if kind == StageKind::Cut {
        state
            .mesh
            .require_single_solid()
            .map_err(|e| StageError::precondition(e.to_string()))?;
    }
    if let Some(before) = kind.requires() {
        if !state.has_run(before) {
            return Err(StageError::Precondition(Precondition::StageFirst {
                stage: kind.name(),
                needs: before.name(),
                run: before.rpc_name(),
            }));
        }
    }
    if kind == StageKind::HardAlign && !state.rounding.as_ref().is_some_and(|r| r.complete) {
        return Err(StageError::precondition(
            "stage hard_align needs every boundary facet labelled: run RunRounding to completion",
        ));
    }
    Ok(())
}

/// Runs `stage` on `state`: checks order, drops results of this and later
/// stages from a copy, runs, records the implementation and the time taken
/// under `timings_s`. On error the caller's state is untouched.
pub fn run_stage(
    stage: &dyn Stage,
    state: &PipelineState,
    params: &Params,
    ctx: &mut RunContext,
) -> Result<PipelineState, StageError> {
    let info = stage.info();
    check_order(state, info.kind)?;
    check_params(stage, params)?;
    let mut input = state.clone();
    // A rounding step continues the labelling, it does not restart it.
    let continues = info.kind == StageKind::Rounding && state.has_run(StageKind::Rounding);
    if !continues {
        input.invalidate_from(info.kind);
    } else {
        input.invalidate_from(StageKind::HardAlign);
    }
    ctx.check_cancelled()?;
    let start = Instant::now();
    let mut next = stage.run(&input, params, ctx)?;
    let seconds = start.elapsed().as_secs_f64();
    // Kept here, not by each implementation, so a re-run (built in or plugin)
    // always starts again from the extracted mesh.
    if info.kind == StageKind::ImproveHex {
        next.raw_hex = input.hex.clone();
    }
    if matches!(info.kind, StageKind::ExtractHex | StageKind::ImproveHex) {
        if let Some(v) = crate::verdict::verdict(&next.report) {
            next.report.insert("verdict".into(), v.to_json());
        }
    }
    if !next.history.iter().any(|(k, _)| *k == info.kind) {
        next.history.push((info.kind, info.name.clone()));
    }
    let timings = next
        .report
        .entry("timings_s".to_string())
        .or_insert_with(|| serde_json::json!({}));
    if let Some(obj) = timings.as_object_mut() {
        let key = timing_key(info.kind);
        let accumulates = continues || info.kind == StageKind::Rounding;
        let previous = if accumulates {
            obj.get(key).and_then(|v| v.as_f64()).unwrap_or(0.0)
        } else {
            0.0
        };
        obj.insert(key.to_string(), serde_json::json!(previous + seconds));
        let total: f64 = obj
            .iter()
            .filter(|(k, _)| *k != "total")
            .filter_map(|(_, v)| v.as_f64())
            .sum();
        obj.insert("total".to_string(), serde_json::json!(total));
    }
    Ok(next)
}

/// The `timings_s` key of a stage (README: report.json).
pub fn timing_key(kind: StageKind) -> &'static str {
    use StageKind::*;
    match kind {
        Tetrahedralize => "tetrahedralize",
        Cut => "cut",
        QuaternionField | Rounding => "stage1",
        HardAlign => "stage2",
        Quantize => "quantization",
        Repair => "repair",
        ExtractHex => "extraction",
        ImproveHex => "improve_hex",
    }
}
