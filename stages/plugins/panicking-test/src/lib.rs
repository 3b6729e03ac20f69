//! Test plugin for the ABI's failure paths, loaded by the tests of
//! `polycube-plugin-abi` and the end-to-end tests of the daemon:
//!
//! - `rounding` "panic": panics on every run (a panic must not cross the ABI);
//! - `quaternion_field` "counter": counts its calls in its per-mesh context,
//!   reports progress, and with `wait_for_cancel=true` polls the host's
//!   cancel flag until it is set;
//! - `rounding` "wrong-length": answers with one label for the whole boundary.

use std::time::{Duration, Instant};

use polycube_pipeline::{
    Params, PipelineState, RunContext, Stage, StageError, StageInfo, StageKind,
};
use polycube_plugin_abi::FnStage;
use serde_json::json;

polycube_plugin_abi::export_plugin!(stages);

/// The stages this plugin exports.
pub fn stages() -> Vec<Box<dyn Stage>> {
    let version = env!("CARGO_PKG_VERSION");
    vec![
        Box::new(FnStage::new(
            StageKind::Rounding,
            "panic",
            version,
            panic_now,
        )),
        Box::new(Counter),
        Box::new(FnStage::new(
            StageKind::Rounding,
            "wrong-length",
            version,
            wrong_length,
        )),
    ]
}

fn panic_now(_state: PipelineState, _params: &Params) -> Result<PipelineState, StageError> {
    panic!("deliberate panic in the panicking test plugin");
}

fn wrong_length(mut state: PipelineState, _params: &Params) -> Result<PipelineState, StageError> {
    state.labels = Some(vec![None]);
    Ok(state)
}

/// Counts its calls per mesh, in the context the host keeps between calls.
struct Counter;

/// How long `wait_for_cancel` waits before giving up, so a broken host
/// cannot hang a test forever.
const CANCEL_WAIT: Duration = Duration::from_secs(20);

impl Stage for Counter {
    fn info(&self) -> StageInfo {
        StageInfo::builtin(
            StageKind::QuaternionField,
            "counter",
            env!("CARGO_PKG_VERSION"),
        )
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        let calls = ctx
            .cache
            .get_or_insert_with(|| Box::new(0u64))
            .downcast_mut::<u64>()
            .ok_or_else(|| StageError::Failed("the counter's cache holds something else".into()))?;
        *calls += 1;
        let calls = *calls;
        ctx.progress(Some(0.5), format!("call {calls}"));
        if params.bool("wait_for_cancel", false)? {
            let start = Instant::now();
            while start.elapsed() < CANCEL_WAIT {
                ctx.check_cancelled()?;
                std::thread::sleep(Duration::from_millis(5));
            }
            return Err(StageError::Failed("never cancelled".into()));
        }
        let mut next = state.clone();
        next.report.insert(
            "labeling".into(),
            json!({ "implementation": "counter", "calls": calls }),
        );
        Ok(next)
    }
}
