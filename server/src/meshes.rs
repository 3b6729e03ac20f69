//! Loading meshes from uploads and server-side paths: reading and preparing
//! run on a blocking thread; any problem with the file is INVALID_ARGUMENT
//! with the reader's message (file, line, element).

use std::path::Path;
use std::sync::Arc;

use polycube_mesh::io::{self, Format};
use polycube_mesh::{PreparedMesh, SurfaceMesh};
use polycube_pipeline::PipelineState;
use polycube_proto::pb::upload_mesh_request::Part;
use polycube_proto::pb::{self, MeshFormat};
use tonic::{Code, Status, Streaming};
use tracing::info;

use crate::exec::Daemon;
use crate::status::{join_status, mesh_status};
use crate::store::MeshEntry;

fn format_of(format: i32) -> Result<Option<Format>, Status> {
    match MeshFormat::try_from(format) {
        Ok(MeshFormat::Unspecified) => Ok(None),
        Ok(MeshFormat::Medit) => Ok(Some(Format::Medit)),
        Ok(MeshFormat::Vtk) => Ok(Some(Format::Vtk)),
        Ok(MeshFormat::Vtu) => Ok(Some(Format::Vtu)),
        Ok(MeshFormat::Msh) => Ok(Some(Format::Gmsh)),
        Ok(MeshFormat::Stl) => Ok(Some(Format::Stl)),
        Ok(MeshFormat::Obj) => Ok(Some(Format::Obj)),
        Ok(MeshFormat::Ply) => Ok(Some(Format::Ply)),
        Ok(MeshFormat::Off) => Ok(Some(Format::Off)),
        Ok(f @ (MeshFormat::MshBinary | MeshFormat::Inp)) => {
            Err(Status::invalid_argument(format!(
                "{} is a format the daemon writes, not one it reads",
                f.as_str_name()
            )))
        }
        Err(_) => Err(Status::invalid_argument(format!(
            "unknown mesh format {format}"
        ))),
    }
}

/// Parses, validates and prepares `bytes`, then makes the mesh resident. A
/// surface (triangles, no tets) is validated as a closed surface and waits
/// for Tetrahedralize.
pub async fn load_bytes(
    daemon: &Arc<Daemon>,
    name: String,
    format: Option<Format>,
    bytes: Vec<u8>,
) -> Result<Arc<MeshEntry>, Status> {
    daemon
        .store
        .limits
        .check_mesh_count(daemon.store.list().len())?;
    let prepared = tokio::task::spawn_blocking(move || {
        let started = std::time::Instant::now();
        let raw = match format {
            Some(f) => io::read_format(f, &name, &bytes),
            None => io::read_bytes(&name, &bytes),
        }
        .map_err(mesh_status)?;
        if raw.is_surface() {
            let surface = SurfaceMesh::from_raw(&raw).map_err(mesh_status)?;
            info!(name = %name, triangles = surface.triangles.len(), seconds = started.elapsed().as_secs_f64(), "surface validated");
            return Ok::<_, Status>(PipelineState::new_surface(Arc::new(surface)));
        }
        let mesh = PreparedMesh::prepare(&raw).map_err(mesh_status)?;
        info!(name = %name, tets = mesh.mesh().tet_count(), seconds = started.elapsed().as_secs_f64(), "mesh prepared");
        Ok::<_, Status>(PipelineState::new(Arc::new(mesh)))
    })
    .await
    .map_err(join_status)??;
    let daemon = daemon.clone();
    let entry = tokio::task::spawn_blocking(move || daemon.store.add(prepared))
        .await
        .map_err(join_status)??;
    info!(mesh = %entry.id, "mesh resident");
    Ok(entry)
}

/// LoadMesh: a file on the daemon's machine.
pub async fn load_path(
    daemon: &Arc<Daemon>,
    req: pb::LoadMeshRequest,
) -> Result<Arc<MeshEntry>, Status> {
    if req.path.is_empty() {
        return Err(Status::invalid_argument("LoadMesh needs a path"));
    }
    let format = format_of(req.format)?;
    let path = Path::new(&req.path);
    let size = tokio::fs::metadata(path)
        .await
        .map_err(|e| Status::invalid_argument(format!("{}: cannot read the file: {e}", req.path)))?
        .len();
    daemon.store.limits.check_upload(size)?;
    let bytes = tokio::fs::read(path).await.map_err(|e| {
        Status::invalid_argument(format!("{}: cannot read the file: {e}", req.path))
    })?;
    let name = if req.name.is_empty() {
        req.path.clone()
    } else {
        req.name
    };
    load_bytes(daemon, name, format, bytes).await
}

/// UploadMesh: a header, then the file in chunks; the size limit is checked
/// as chunks arrive, so an oversized upload is refused without buffering it.
pub async fn upload(
    daemon: &Arc<Daemon>,
    mut stream: Streaming<pb::UploadMeshRequest>,
) -> Result<Arc<MeshEntry>, Status> {
    let limits = daemon.store.limits;
    let first = stream.message().await.map_err(oversized)?;
    let header = match first.and_then(|m| m.part) {
        Some(Part::Header(h)) => h,
        _ => {
            return Err(Status::invalid_argument(
                "an upload must start with an UploadHeader message",
            ));
        }
    };
    limits.check_upload(header.total_bytes)?;
    let format = format_of(header.format)?;
    let name = if header.name.is_empty() {
        "upload".to_string()
    } else {
        header.name
    };
    let mut bytes = Vec::new();
    while let Some(msg) = stream.message().await.map_err(oversized)? {
        match msg.part {
            Some(Part::Chunk(c)) => {
                limits.check_upload((bytes.len() + c.len()) as u64)?;
                bytes.extend_from_slice(&c);
            }
            Some(Part::Header(_)) => {
                return Err(Status::invalid_argument("an upload has one header, first"));
            }
            None => {}
        }
    }
    load_bytes(daemon, name, format, bytes).await
}

/// tonic reports a message over the decoding limit as OUT_OF_RANGE; the API
/// promises RESOURCE_EXHAUSTED for every size limit.
pub fn oversized(s: Status) -> Status {
    if s.code() == Code::OutOfRange {
        Status::resource_exhausted(format!("{} (--max-message-mb)", s.message()))
    } else {
        s
    }
}
