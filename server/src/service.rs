//! The `polycube.v1.PolycubeService` implementation: request validation and
//! dispatch to the modules that do the work.

use std::pin::Pin;
use std::sync::Arc;

use polycube_api::pb::polycube_service_server::PolycubeService;
use polycube_api::pb::{self, stage_event};
use polycube_pipeline::{Params, StageKind};
use tokio::sync::mpsc;
use tokio_stream::Stream;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status, Streaming};
use tracing::info;

use crate::cancel::{CancelOnDrop, GuardedStream};
use crate::exec::{Daemon, StageCall, run_call};
use crate::export::{artifact_file, chunks};
use crate::meshes;
use crate::pipeline::{channel_sink, run_pipeline};
use crate::status::join_status;

/// Bytes per export message: well under any message limit.
const EXPORT_CHUNK: usize = 1 << 20;

type EventStream<T> = Pin<Box<dyn Stream<Item = Result<T, Status>> + Send>>;

/// The service over the daemon's state.
pub struct Service {
    daemon: Arc<Daemon>,
}

impl Service {
    /// Serves `daemon`.
    pub fn new(daemon: Arc<Daemon>) -> Self {
        Service { daemon }
    }

    /// A unary stage RPC: runs, and cancels the stage if the call is dropped.
    async fn unary_stage(
        &self,
        kind: StageKind,
        req: pb::StageRequest,
        extra: &[(&str, &str)],
    ) -> Result<Response<pb::StageResult>, Status> {
        let mut params = polycube_convert::params_from_proto(req.params);
        for (k, v) in extra {
            params.0.insert((*k).into(), (*v).into());
        }
        let call = StageCall {
            kind,
            implementation: req.implementation,
            params,
        };
        let guard = CancelOnDrop::new();
        let result = run_call(&self.daemon, &req.mesh_id, call, guard.flag(), None).await;
        guard.disarm();
        result.map(Response::new)
    }
}

fn stage_of(value: i32, what: &str) -> Result<Option<StageKind>, Status> {
    if value == 0 {
        return Ok(None);
    }
    polycube_convert::kind_from_proto(value)
        .map(Some)
        .ok_or_else(|| Status::invalid_argument(format!("{what}: {value} is not a stage")))
}

#[tonic::async_trait]
impl PolycubeService for Service {
    async fn upload_mesh(
        &self,
        request: Request<Streaming<pb::UploadMeshRequest>>,
    ) -> Result<Response<pb::MeshInfo>, Status> {
        let entry = meshes::upload(&self.daemon, request.into_inner()).await?;
        Ok(Response::new(entry.info()))
    }

    async fn inspect(
        &self,
        request: Request<Streaming<pb::UploadMeshRequest>>,
    ) -> Result<Response<pb::InspectResponse>, Status> {
        let report = crate::inspect::inspect(&self.daemon, request.into_inner()).await?;
        Ok(Response::new(report))
    }

    async fn load_mesh(
        &self,
        request: Request<pb::LoadMeshRequest>,
    ) -> Result<Response<pb::MeshInfo>, Status> {
        let entry = meshes::load_path(&self.daemon, request.into_inner()).await?;
        Ok(Response::new(entry.info()))
    }

    async fn get_mesh_info(
        &self,
        request: Request<pb::GetMeshInfoRequest>,
    ) -> Result<Response<pb::MeshInfo>, Status> {
        Ok(Response::new(
            self.daemon.store.get(&request.into_inner().mesh_id)?.info(),
        ))
    }

    async fn list_meshes(
        &self,
        _: Request<pb::ListMeshesRequest>,
    ) -> Result<Response<pb::ListMeshesResponse>, Status> {
        let meshes = self.daemon.store.list().iter().map(|e| e.info()).collect();
        Ok(Response::new(pb::ListMeshesResponse { meshes }))
    }

    type ExportArtifactStream = EventStream<pb::ExportChunk>;

    async fn export_artifact(
        &self,
        request: Request<pb::ExportArtifactRequest>,
    ) -> Result<Response<Self::ExportArtifactStream>, Status> {
        let req = request.into_inner();
        let entry = self.daemon.store.get(&req.mesh_id)?;
        let slot = entry.slot.clone().read_owned().await;
        let stem = entry.id.clone();
        let (name, bytes) = tokio::task::spawn_blocking(move || {
            artifact_file(&slot.state, &stem, req.artifact, req.format)
        })
        .await
        .map_err(join_status)??;
        let stream = tokio_stream::iter(chunks(name, bytes, EXPORT_CHUNK).into_iter().map(Ok));
        Ok(Response::new(Box::pin(stream)))
    }

    async fn delete_mesh(
        &self,
        request: Request<pb::DeleteMeshRequest>,
    ) -> Result<Response<pb::DeleteMeshResponse>, Status> {
        self.daemon
            .store
            .delete(&request.into_inner().mesh_id)
            .await?;
        Ok(Response::new(pb::DeleteMeshResponse {}))
    }

    async fn tetrahedralize(
        &self,
        request: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        self.unary_stage(StageKind::Tetrahedralize, request.into_inner(), &[])
            .await
    }

    async fn cut(
        &self,
        request: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        self.unary_stage(StageKind::Cut, request.into_inner(), &[])
            .await
    }

    async fn solve_quaternion_field(
        &self,
        request: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        self.unary_stage(StageKind::QuaternionField, request.into_inner(), &[])
            .await
    }

    async fn rounding_step(
        &self,
        request: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        self.unary_stage(
            StageKind::Rounding,
            request.into_inner(),
            &[("max_steps", "1")],
        )
        .await
    }

    type RunRoundingStream = EventStream<pb::StageEvent>;

    async fn run_rounding(
        &self,
        request: Request<pb::StageRequest>,
    ) -> Result<Response<Self::RunRoundingStream>, Status> {
        let req = request.into_inner();
        // Refuse what is refusable before the stream starts, so the error is the call's status.
        self.daemon.store.get(&req.mesh_id)?;
        let stage = self
            .daemon
            .plugins
            .get(StageKind::Rounding, &req.implementation)?;
        let (tx, rx) = mpsc::channel(64);
        let guard = CancelOnDrop::new();
        let cancel = guard.flag();
        let daemon = self.daemon.clone();
        let sink = channel_sink(
            tx.clone(),
            StageKind::Rounding,
            stage.info().name,
            |p| pb::StageEvent {
                event: Some(stage_event::Event::Progress(p)),
            },
            None,
        );
        tokio::spawn(async move {
            let call = StageCall {
                kind: StageKind::Rounding,
                implementation: req.implementation,
                params: polycube_convert::params_from_proto(req.params),
            };
            let event = run_call(&daemon, &req.mesh_id, call, cancel, Some(sink))
                .await
                .map(|r| pb::StageEvent {
                    event: Some(stage_event::Event::Result(r)),
                });
            let _ = tx.send(event).await;
        });
        Ok(Response::new(Box::pin(GuardedStream::new(
            ReceiverStream::new(rx),
            guard,
        ))))
    }

    async fn hard_align(
        &self,
        request: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        self.unary_stage(StageKind::HardAlign, request.into_inner(), &[])
            .await
    }

    async fn quantize(
        &self,
        request: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        self.unary_stage(StageKind::Quantize, request.into_inner(), &[])
            .await
    }

    async fn repair_injectivity(
        &self,
        request: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        self.unary_stage(StageKind::Repair, request.into_inner(), &[])
            .await
    }

    async fn extract_hex(
        &self,
        request: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        self.unary_stage(StageKind::ExtractHex, request.into_inner(), &[])
            .await
    }

    async fn improve_hex(
        &self,
        request: Request<pb::StageRequest>,
    ) -> Result<Response<pb::StageResult>, Status> {
        self.unary_stage(StageKind::ImproveHex, request.into_inner(), &[])
            .await
    }

    type RunPipelineStream = EventStream<pb::PipelineEvent>;

    async fn run_pipeline(
        &self,
        request: Request<pb::RunPipelineRequest>,
    ) -> Result<Response<Self::RunPipelineStream>, Status> {
        let req = request.into_inner();
        self.daemon.store.get(&req.mesh_id)?;
        stage_of(req.first, "first")?;
        stage_of(req.last, "last")?;
        let mut choices: Vec<(StageKind, String, Params)> = Vec::new();
        for c in &req.choices {
            let kind = stage_of(c.stage, "choices.stage")?.ok_or_else(|| {
                Status::invalid_argument("every stage choice must name its stage")
            })?;
            if choices.iter().any(|(k, _, _)| *k == kind) {
                return Err(Status::invalid_argument(format!(
                    "stage {} is chosen twice",
                    kind.name()
                )));
            }
            if !c.implementation.is_empty() {
                self.daemon.plugins.get(kind, &c.implementation)?;
            }
            choices.push((
                kind,
                c.implementation.clone(),
                polycube_convert::params_from_proto(c.params.clone()),
            ));
        }
        let (tx, rx) = mpsc::channel(64);
        let guard = CancelOnDrop::new();
        tokio::spawn(run_pipeline(
            self.daemon.clone(),
            req,
            choices,
            tx,
            guard.flag(),
        ));
        Ok(Response::new(Box::pin(GuardedStream::new(
            ReceiverStream::new(rx),
            guard,
        ))))
    }

    async fn list_implementations(
        &self,
        request: Request<pb::ListImplementationsRequest>,
    ) -> Result<Response<pb::ListImplementationsResponse>, Status> {
        let kind = stage_of(request.into_inner().stage, "stage")?;
        Ok(Response::new(self.daemon.plugins.list(kind)))
    }

    async fn load_plugin(
        &self,
        request: Request<pb::LoadPluginRequest>,
    ) -> Result<Response<pb::LoadPluginResponse>, Status> {
        let name = request.into_inner().file_name;
        let path = self.daemon.plugin_policy.admit("LoadPlugin", &name, true)?;
        let daemon = self.daemon.clone();
        let implementations = tokio::task::spawn_blocking(move || daemon.plugins.load(&path))
            .await
            .map_err(join_status)??;
        info!(plugin = %name, implementations = implementations.len(), "plugin loaded by LoadPlugin");
        Ok(Response::new(pb::LoadPluginResponse { implementations }))
    }

    async fn unload_plugin(
        &self,
        request: Request<pb::UnloadPluginRequest>,
    ) -> Result<Response<pb::UnloadPluginResponse>, Status> {
        let name = request.into_inner().file_name;
        let path = self
            .daemon
            .plugin_policy
            .admit("UnloadPlugin", &name, false)?;
        let removed = self.daemon.plugins.unload(&path)?;
        info!(plugin = %name, implementations = removed.len(), "plugin unloaded by UnloadPlugin");
        Ok(Response::new(pb::UnloadPluginResponse { removed }))
    }
}
