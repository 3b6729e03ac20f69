//! Running stages on a resident mesh: the per-mesh lock is taken on the async
//! side (so queued calls wait without a thread), then a worker and the
//! stage's working memory; the stage itself runs on a blocking thread, for
//! at most `--max-stage-s`, and its result replaces the state only if the
//! stage succeeded, the call was not cancelled, and the limits allow it.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use polycube_api::pb;
use polycube_pipeline::{Params, Progress, RunContext, Stage, StageKind, run_stage};
use tokio::sync::OwnedRwLockWriteGuard;
use tonic::Status;
use tracing::{info, info_span, warn};

use crate::admission::{self, Workers};
use crate::footprint;
use crate::import::ImportDir;
use crate::ledger::Reservation;
use crate::limits::stage_working_bytes;
use crate::plugin_policy::PluginPolicy;
use crate::plugins::Plugins;
use crate::status::{join_status, stage_status};
use crate::store::{MeshEntry, MeshSlot, MeshStore};

/// Where a running stage's progress goes.
pub type ProgressSink = Arc<dyn Fn(Progress) + Send + Sync>;

/// The daemon's shared state.
pub struct Daemon {
    /// The resident meshes.
    pub store: MeshStore,
    /// The implementations.
    pub plugins: Plugins,
    /// The stage workers.
    pub workers: Workers,
    /// Where LoadMesh may read, if anywhere.
    pub import: Option<ImportDir>,
    /// Which plugins clients may load.
    pub plugin_policy: PluginPolicy,
}

/// One stage to run: which, by which implementation, with what parameters.
#[derive(Clone)]
pub struct StageCall {
    /// The stage.
    pub kind: StageKind,
    /// The implementation name; empty for the default.
    pub implementation: String,
    /// Its parameters.
    pub params: Params,
}

/// Runs `call` on mesh `mesh_id`, waiting for the mesh's lock first.
pub async fn run_call(
    daemon: &Arc<Daemon>,
    mesh_id: &str,
    call: StageCall,
    cancel: Arc<AtomicBool>,
    progress: Option<ProgressSink>,
) -> Result<pb::StageResult, Status> {
    let entry = daemon.store.get(mesh_id)?;
    let stage = daemon.plugins.get(call.kind, &call.implementation)?;
    let guard = entry.slot.clone().write_owned().await;
    let (_guard, result) = run_locked(
        daemon.clone(),
        entry,
        guard,
        stage,
        call.params,
        cancel,
        progress,
    )
    .await;
    result
}

/// Runs `stage` on the mesh whose lock `guard` holds and hands the lock back,
/// so a caller running several stages keeps the mesh to itself throughout.
pub async fn run_locked(
    daemon: Arc<Daemon>,
    entry: Arc<MeshEntry>,
    guard: OwnedRwLockWriteGuard<MeshSlot>,
    stage: Arc<dyn Stage>,
    params: Params,
    cancel: Arc<AtomicBool>,
    progress: Option<ProgressSink>,
) -> (
    Option<OwnedRwLockWriteGuard<MeshSlot>>,
    Result<pb::StageResult, Status>,
) {
    let worker = match daemon.workers.acquire(&cancel, progress.as_deref()).await {
        Ok(w) => w,
        Err(s) => return (Some(guard), Err(s)),
    };
    let kind = stage.info().kind;
    let what = format!("stage {} on mesh {}", kind.name(), entry.id);
    let work = match daemon.store.ledger.reserve(
        0,
        stage_working_bytes(kind, &guard.state, &params),
        &what,
    ) {
        Ok(w) => w,
        Err(s) => return (Some(guard), Err(s)),
    };
    let overran = Arc::new(AtomicBool::new(false));
    let limit = daemon.workers.max_stage;
    let (flag, stop) = (overran.clone(), cancel.clone());
    let mut task = tokio::task::spawn_blocking(move || {
        let _worker = worker;
        let mut guard = guard;
        let mut work = work;
        let result = run_blocking(
            &daemon,
            &entry,
            &mut guard,
            stage.as_ref(),
            &params,
            &cancel,
            progress,
            &mut work,
        );
        let result = match (result, limit) {
            (Err(s), Some(limit))
                if flag.load(Ordering::SeqCst) && s.code() == tonic::Code::Cancelled =>
            {
                Err(admission::overran(kind.name(), limit))
            }
            (r, _) => r,
        };
        (guard, result)
    });
    let joined = match limit {
        None => task.await,
        Some(limit) => tokio::select! {
            r = &mut task => r,
            _ = tokio::time::sleep(limit) => {
                // The stage stops at its next cancellation check.
                overran.store(true, Ordering::SeqCst);
                stop.store(true, Ordering::SeqCst);
                task.await
            }
        },
    };
    match joined {
        Ok((guard, result)) => (Some(guard), result),
        Err(e) => (None, Err(join_status(e))),
    }
}

#[allow(clippy::too_many_arguments)]
fn run_blocking(
    daemon: &Daemon,
    entry: &MeshEntry,
    slot: &mut MeshSlot,
    stage: &dyn Stage,
    params: &Params,
    cancel: &AtomicBool,
    progress: Option<ProgressSink>,
    work: &mut Reservation,
) -> Result<pb::StageResult, Status> {
    let store = &daemon.store;
    let info = stage.info();
    let span = info_span!("stage", mesh = %entry.id, stage = info.kind.name(), implementation = %info.name);
    let _entered = span.enter();
    let running = daemon.workers.running();
    // The figures an operator (and the admission test) reads: stages at
    // once against the workers, memory booked and resident against the limit.
    info!(
        busy = running.busy,
        workers = daemon.workers.size(),
        peak = running.peak,
        booked_mb = store.ledger.usage().bytes >> 20,
        resident_mb = footprint::resident_bytes() >> 20,
        "stage started"
    );
    if cancel.load(Ordering::SeqCst) {
        return Err(stage_status(polycube_pipeline::StageError::Cancelled));
    }
    let key = (info.kind, info.name.clone());
    let mut cache = slot.caches.take(&key);
    let had_cache = cache.is_some();
    let sink = |p: Progress| {
        if let Some(s) = &progress {
            s(p)
        }
    };
    let start = Instant::now();
    let result = {
        let mut ctx = RunContext::new(cancel, &sink, &mut cache);
        run_stage(stage, &slot.state, params, &mut ctx)
    };
    let seconds = start.elapsed().as_secs_f64();
    let cache_changed = cache.is_some() != had_cache;
    slot.caches.put(key, cache);
    let failed = |slot: &mut MeshSlot, status: Status| {
        if cache_changed {
            store.rebook(entry, slot);
        }
        footprint::give_back_freed_memory();
        Err(status)
    };
    let next = match result {
        Ok(next) => next,
        Err(e) => {
            info!(seconds, error = %e, "stage refused or failed; state unchanged");
            return failed(slot, stage_status(e));
        }
    };
    if cancel.load(Ordering::SeqCst) {
        info!(
            seconds,
            "stage finished after the call was cancelled; result discarded"
        );
        return failed(slot, stage_status(polycube_pipeline::StageError::Cancelled));
    }
    if let Err(e) = store.commit(entry, slot, info.kind, next, work) {
        warn!(seconds, error = %e.message(), "stage result not kept");
        return failed(slot, e);
    }
    // Later stages' caches were built for the state this stage just replaced.
    slot.caches.keep_through(info.kind);
    footprint::give_back_freed_memory();
    info!(seconds, "stage done");
    let state = &slot.state;
    Ok(pb::StageResult {
        mesh_id: entry.id.clone(),
        stage: polycube_convert::kind_to_proto(info.kind) as i32,
        implementation: info.name,
        seconds,
        report_json: serde_json::to_string(&state.report).unwrap_or_else(|_| "{}".into()),
        history: entry.info().history,
    })
}
