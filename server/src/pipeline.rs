//! RunPipeline: every stage in order on one mesh, holding the mesh's lock
//! throughout so no other call interleaves, streaming an event per stage
//! start, progress and result through an [`Outbox`], so a client that stops
//! reading holds the mesh no longer than the stages take; then quantization
//! again at a finer size while the mesh is invalid, and the verdict.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use polycube_api::pb;
use polycube_api::pb::pipeline_event::Event;
use polycube_pipeline::verdict::refinement;
use polycube_pipeline::{Params, PipelineState, Progress, StageKind, Verdict};
use tokio::sync::{OwnedRwLockWriteGuard, mpsc};
use tonic::{Code, Status};

use crate::exec::{Daemon, ProgressSink, run_locked};
use crate::outbox::Outbox;
use crate::store::{MeshEntry, MeshSlot};

/// A progress sink that forwards to a channel, dropping reports when the
/// client reads slower than the stage reports (the stage never waits), and
/// while `backlog` says a stage's start or result waits to be sent.
pub fn channel_sink<T: Send + 'static>(
    tx: mpsc::Sender<Result<T, Status>>,
    kind: StageKind,
    implementation: String,
    wrap: fn(pb::Progress) -> T,
    backlog: Option<Arc<AtomicBool>>,
) -> ProgressSink {
    Arc::new(move |p: Progress| {
        if backlog.as_ref().is_some_and(|b| b.load(Ordering::SeqCst)) {
            return;
        }
        let msg = pb::Progress {
            stage: polycube_convert::kind_to_proto(kind) as i32,
            implementation: implementation.clone(),
            fraction: p.fraction,
            message: p.message,
        };
        let _ = tx.try_send(Ok(wrap(msg)));
    })
}

fn event(e: Event) -> Result<pb::PipelineEvent, Status> {
    Ok(pb::PipelineEvent { event: Some(e) })
}

/// How a run of stages ended.
enum Ended {
    /// Every stage ran.
    Completed,
    /// A stage's result was unusable (ABORTED): the stages before it stand.
    Unusable(StageKind, String),
    /// A stage has no implementation and the request asked to stop there.
    Unimplemented(Vec<i32>, String),
    /// Anything else: the call ends with this status.
    Failed(Status),
    /// The client went away, or the lock was lost with a dying task.
    Gone,
}

/// One RunPipeline call: the mesh's lock, held throughout, and the events,
/// which go out through the outbox without ever waiting for the client.
struct PipelineCall {
    daemon: Arc<Daemon>,
    entry: Arc<MeshEntry>,
    guard: Option<OwnedRwLockWriteGuard<MeshSlot>>,
    tx: mpsc::Sender<Result<pb::PipelineEvent, Status>>,
    out: Outbox<pb::PipelineEvent>,
    cancel: Arc<AtomicBool>,
    stop_at_unimplemented: bool,
}

impl PipelineCall {
    /// Runs `stages` in order, each with its choice (or `params_for`'s
    /// parameters where it gives some).
    async fn run(
        &mut self,
        stages: &[StageKind],
        choices: &[(StageKind, String, Params)],
        params_for: &(dyn Fn(StageKind) -> Option<Params> + Sync),
    ) -> Ended {
        for (i, &kind) in stages.iter().enumerate() {
            if self.out.is_gone() {
                return Ended::Gone;
            }
            let (implementation, params) = choices
                .iter()
                .find(|(k, _, _)| *k == kind)
                .map(|(_, n, p)| (n.clone(), p.clone()))
                .unwrap_or_default();
            let params = params_for(kind).unwrap_or(params);
            let stage = match self.daemon.plugins.get(kind, &implementation) {
                Ok(s) => s,
                Err(s) if s.code() == Code::Unimplemented && self.stop_at_unimplemented => {
                    let rest = stages[i..]
                        .iter()
                        .map(|k| polycube_convert::kind_to_proto(*k) as i32)
                        .collect();
                    let message = format!("stopped before stage {}: {}", kind.name(), s.message());
                    return Ended::Unimplemented(rest, message);
                }
                Err(s) => return Ended::Failed(s),
            };
            let name = stage.info().name;
            self.out.post(event(Event::Started(pb::StageChoice {
                stage: polycube_convert::kind_to_proto(kind) as i32,
                implementation: name.clone(),
                params: Some(polycube_convert::params_to_proto(&params)),
            })));
            let sink = channel_sink(
                self.tx.clone(),
                kind,
                name,
                |p| pb::PipelineEvent {
                    event: Some(Event::Progress(p)),
                },
                Some(self.out.backlog()),
            );
            let Some(g) = self.guard.take() else {
                return Ended::Gone;
            };
            let (g, result) = run_locked(
                self.daemon.clone(),
                self.entry.clone(),
                g,
                stage,
                params,
                self.cancel.clone(),
                Some(sink),
            )
            .await;
            self.guard = g;
            match result {
                Ok(r) => self.out.post(event(Event::StageDone(r))),
                Err(s) if s.code() == Code::Aborted => {
                    return Ended::Unusable(kind, s.message().to_string());
                }
                Err(s) => return Ended::Failed(s),
            }
        }
        Ended::Completed
    }

    fn state(&self) -> Option<&PipelineState> {
        self.guard.as_ref().map(|g| &g.state)
    }

    fn verdict(&self, ended: &Ended) -> Option<Verdict> {
        let state = self.state()?;
        match ended {
            Ended::Unusable(_, reason) => Some(Verdict::failed(&state.report, reason.clone())),
            _ => polycube_pipeline::verdict(&state.report),
        }
    }

    /// Makes `state` the mesh's state again (a refinement that did worse).
    fn restore(&mut self, state: PipelineState) -> Result<(), Status> {
        let Some(g) = self.guard.as_mut() else {
            return Ok(());
        };
        let what = format!("restoring mesh {}", self.entry.id);
        let mut work = self.daemon.store.ledger.reserve(0, 0, &what)?;
        self.daemon
            .store
            .commit(&self.entry, g, StageKind::Quantize, state, &mut work)
    }

    /// Sets the `verdict` section of the mesh's report, with the number of
    /// refinements and why each was tried (the verdict of the attempt before
    /// it), so an exported report.json says what RunPipeline said.
    fn record(&mut self, verdict: &Verdict, refinement_reasons: &[String]) -> Result<(), Status> {
        let Some(g) = self.guard.as_mut() else {
            return Ok(());
        };
        let mut next = g.state.clone();
        let mut json = verdict.to_json();
        json["refinements"] = refinement_reasons.len().into();
        json["refinement_reasons"] = refinement_reasons.into();
        next.report.insert("verdict".into(), json);
        let what = format!("the verdict of mesh {}", self.entry.id);
        let mut work = self.daemon.store.ledger.reserve(0, 0, &what)?;
        self.daemon
            .store
            .commit(&self.entry, g, StageKind::ImproveHex, next, &mut work)
    }
}

/// How good a finished run is: a valid mesh, then any mesh, then a failure.
fn rank(v: &Option<Verdict>, ended: &Ended) -> u8 {
    match (v, ended) {
        (Some(v), Ended::Completed) if v.valid => 2,
        (Some(_), Ended::Completed) => 1,
        _ => 0,
    }
}

/// Runs the pipeline described by `req`, sending events to `tx`: every
/// stage in order, then, while the mesh is invalid and the user left the
/// size to the default, quantization again at a finer size
/// ([`polycube_pipeline::verdict::refinement`]), keeping the best result.
/// The choices have been validated by the caller. The mesh stays locked from
/// the first stage to the last, and nothing waits for the client meanwhile.
pub async fn run_pipeline(
    daemon: Arc<Daemon>,
    req: pb::RunPipelineRequest,
    choices: Vec<(StageKind, String, Params)>,
    tx: mpsc::Sender<Result<pb::PipelineEvent, Status>>,
    cancel: Arc<AtomicBool>,
) {
    let out = Outbox::new(tx.clone());
    let entry = match daemon.store.get(&req.mesh_id) {
        Ok(e) => e,
        Err(s) => return out.finish(Some(Err(s))).await,
    };
    let guard = Some(entry.slot.clone().write_owned().await);
    let mut call = PipelineCall {
        daemon,
        entry: entry.clone(),
        guard,
        tx,
        out,
        cancel,
        stop_at_unimplemented: req.stop_at_unimplemented,
    };
    // A surface not yet filled with tets starts where it must.
    let untetrahedralized = call.state().is_some_and(|s| s.mesh.is_empty());
    let first = polycube_convert::kind_from_proto(req.first)
        .or(untetrahedralized.then_some(StageKind::Tetrahedralize));
    let stages = StageKind::range(first, polycube_convert::kind_from_proto(req.last));
    let mut ended = call.run(&stages, &choices, &|_| None).await;
    let mut verdict = call.verdict(&ended);
    let user_quantize = choices
        .iter()
        .find(|(k, _, _)| *k == StageKind::Quantize)
        .map(|(_, _, p)| p.clone())
        .unwrap_or_default();
    let from_quantize: Vec<StageKind> = stages
        .iter()
        .copied()
        .filter(|k| *k >= StageKind::Quantize)
        .collect();
    let mut refinement_reasons: Vec<String> = Vec::new();
    while from_quantize.first() == Some(&StageKind::Quantize) {
        let failed = match &ended {
            Ended::Completed => false,
            Ended::Unusable(kind, _) if *kind > StageKind::Quantize => true,
            _ => break,
        };
        let next_try = call.state().and_then(|state| {
            refinement(
                &state.report,
                failed,
                &user_quantize,
                refinement_reasons.len(),
            )
            .map(|params| (params, state.clone()))
        });
        let Some((params, kept)) = next_try else {
            break;
        };
        refinement_reasons.push(
            verdict
                .as_ref()
                .map(|v| v.reasons.join("; "))
                .unwrap_or_default(),
        );
        let next = call
            .run(&from_quantize, &choices, &|k| {
                (k == StageKind::Quantize).then(|| params.clone())
            })
            .await;
        let next_verdict = call.verdict(&next);
        if rank(&next_verdict, &next) < rank(&verdict, &ended) {
            // The finer try did worse: the mesh goes back to the kept state.
            if let Err(s) = call.restore(kept) {
                ended = Ended::Failed(s);
            } else if matches!(next, Ended::Failed(_) | Ended::Gone) {
                ended = next;
            }
            break;
        }
        ended = next;
        verdict = next_verdict;
    }
    if let (Ended::Completed | Ended::Unusable(..), Some(v)) = (&ended, &verdict)
        && let Err(s) = call.record(v, &refinement_reasons)
    {
        ended = Ended::Failed(s);
    }
    let last = match ended {
        Ended::Gone => None,
        Ended::Failed(s) => Some(Err(s)),
        ended => {
            let (not_implemented, message) = match ended {
                Ended::Unimplemented(rest, message) => (rest, message),
                Ended::Unusable(_, message) => (Vec::new(), message),
                _ => (Vec::new(), String::new()),
            };
            let report_json = match call.state() {
                Some(s) => serde_json::to_string(&s.report).unwrap_or_else(|_| "{}".into()),
                None => entry.info().report_json,
            };
            Some(event(Event::Done(pb::PipelineDone {
                mesh_id: req.mesh_id.clone(),
                report_json,
                not_implemented,
                message,
                verdict: verdict.map(|v| pb::Verdict {
                    line: v.line(),
                    valid: v.valid,
                    reasons: v.reasons,
                    labels: v.labels,
                }),
            })))
        }
    };
    let out = call.out;
    drop(call.guard);
    out.finish(last).await;
}

#[cfg(test)]
mod tests {
    use std::path::Path;
    use std::sync::Arc;

    use polycube_pipeline::{PipelineState, Registry};
    use tonic::Code;

    use super::*;
    use crate::admission::Workers;
    use crate::ledger::Ledger;
    use crate::limits::Limits;
    use crate::plugin_policy::PluginPolicy;
    use crate::plugins::Plugins;
    use crate::store::MeshStore;

    #[test]
    fn the_pipeline_spans_the_requested_stages() {
        assert_eq!(StageKind::range(None, None), StageKind::ALL[1..].to_vec());
        assert_eq!(
            StageKind::range(Some(StageKind::Tetrahedralize), None),
            StageKind::ALL.to_vec()
        );
        assert_eq!(
            StageKind::range(Some(StageKind::Rounding), Some(StageKind::HardAlign)),
            vec![StageKind::Rounding, StageKind::HardAlign]
        );
        assert!(StageKind::range(Some(StageKind::ExtractHex), Some(StageKind::Cut)).is_empty());
    }

    /// A daemon whose only implementation is the cut, with the torus resident.
    fn cut_only_daemon() -> (Arc<Daemon>, String) {
        let mut registry = Registry::new();
        registry
            .register(Arc::new(polycube_cut::SpanningTreeCut))
            .unwrap();
        let limits = Limits {
            max_meshes: 4,
            max_memory_bytes: 1 << 30,
            max_message_bytes: 1 << 20,
            max_upload_bytes: 1 << 30,
        };
        let daemon = Arc::new(Daemon {
            store: MeshStore::new(limits, Ledger::new(limits, || 0), None),
            plugins: Plugins::new(registry),
            workers: Workers::new(2, None),
            import: None,
            plugin_policy: PluginPolicy::new(None, false).unwrap(),
        });
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/torus.mesh");
        let raw = polycube_mesh::io::read_path(&path).unwrap();
        let mesh = polycube_mesh::PreparedMesh::prepare(&raw).unwrap();
        let slot = daemon.store.ledger.reserve(1, 0, "test").unwrap();
        let id = daemon
            .store
            .add(PipelineState::new(Arc::new(mesh)), slot)
            .unwrap()
            .id
            .clone();
        (daemon, id)
    }

    async fn events(
        daemon: Arc<Daemon>,
        id: &str,
        stop: bool,
    ) -> Vec<Result<pb::PipelineEvent, Status>> {
        let req = pb::RunPipelineRequest {
            mesh_id: id.into(),
            stop_at_unimplemented: stop,
            ..Default::default()
        };
        let (tx, mut rx) = mpsc::channel(64);
        run_pipeline(
            daemon,
            req,
            Vec::new(),
            tx,
            Arc::new(AtomicBool::new(false)),
        )
        .await;
        let mut out = Vec::new();
        while let Some(e) = rx.recv().await {
            out.push(e);
        }
        out
    }

    #[tokio::test]
    async fn a_missing_stage_ends_the_pipeline_as_asked() {
        let (daemon, id) = cut_only_daemon();
        let stopped = events(daemon.clone(), &id, true).await;
        let Some(Ok(pb::PipelineEvent {
            event: Some(Event::Done(done)),
        })) = stopped.last()
        else {
            panic!("no final event: {stopped:?}")
        };
        let rest: Vec<i32> = StageKind::ALL[2..]
            .iter()
            .map(|k| polycube_convert::kind_to_proto(*k) as i32)
            .collect();
        assert_eq!(done.not_implemented, rest);
        assert!(
            done.message.contains("quaternion_field"),
            "{}",
            done.message
        );
        let report: serde_json::Value = serde_json::from_str(&done.report_json).unwrap();
        assert!(report["cut"]["cut_patches"].as_u64().unwrap() >= 1);

        let failed = events(daemon.clone(), &id, false).await;
        let kinds: Vec<&str> = failed
            .iter()
            .map(|e| match e {
                Ok(pb::PipelineEvent {
                    event: Some(Event::Started(_)),
                }) => "started",
                Ok(pb::PipelineEvent {
                    event: Some(Event::StageDone(_)),
                }) => "done",
                Ok(_) => "other",
                Err(s) if s.code() == Code::Unimplemented => "unimplemented",
                Err(_) => "error",
            })
            .filter(|k| *k != "other")
            .collect();
        assert_eq!(kinds, ["started", "done", "unimplemented"]);
        // The finished cut stays.
        assert_eq!(daemon.store.get(&id).unwrap().info().history.len(), 1);
    }
}
