//! Loading meshes from uploads and server-side paths: reading and preparing
//! run on a blocking thread; any problem with the file is INVALID_ARGUMENT
//! with the reader's message (file, line, element), which for a file on the
//! daemon's machine leaves out what it would quote from the file. The mesh
//! and its memory are reserved before the bytes are buffered.

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use polycube_api::pb::upload_mesh_request::Part;
use polycube_api::pb::{self, MeshFormat};
use polycube_mesh::io::{self, Format};
use polycube_mesh::{MeshError, MeshErrorKind, PreparedMesh, SurfaceMesh};
use polycube_pipeline::PipelineState;
use tonic::{Code, Status, Streaming};
use tracing::info;

use crate::exec::Daemon;
use crate::footprint;
use crate::import;
use crate::ledger::Reservation;
use crate::limits::parse_working_bytes;
use crate::names::check_mesh_name;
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

/// Whether a reader's message may quote the file: yes for an upload (the
/// caller sent those bytes), no for a file on the daemon's machine.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Echo {
    Allowed,
    Withheld,
}

/// Parses, validates and prepares `bytes`, then makes the mesh resident in
/// the mesh slot `reservation` holds. A surface (triangles, no tets) is
/// validated as a closed surface and waits for Tetrahedralize.
async fn load_bytes(
    daemon: &Arc<Daemon>,
    name: String,
    format: Option<Format>,
    bytes: Vec<u8>,
    mut reservation: Reservation,
    echo: Echo,
) -> Result<Arc<MeshEntry>, Status> {
    let parsing = parse_working_bytes(bytes.len() as u64);
    reservation.grow(parsing, &format!("reading mesh {name}"))?;
    let prepared = tokio::task::spawn_blocking(move || {
        let started = std::time::Instant::now();
        let status = |e: MeshError| match echo {
            Echo::Allowed => mesh_status(e),
            Echo::Withheld => withheld_mesh_status(e),
        };
        let raw = read(&name, format, &bytes).map_err(status)?;
        drop(bytes);
        if raw.is_surface() {
            let surface = SurfaceMesh::from_raw(&raw).map_err(status);
            drop(raw);
            footprint::give_back_freed_memory();
            let surface = surface?;
            info!(name = %name, triangles = surface.triangles.len(), seconds = started.elapsed().as_secs_f64(), "surface validated");
            return Ok::<_, Status>(PipelineState::new_surface(Arc::new(surface)));
        }
        let mesh = PreparedMesh::prepare(&raw).map_err(status);
        drop(raw);
        footprint::give_back_freed_memory();
        let mesh = mesh?;
        info!(name = %name, tets = mesh.mesh().tet_count(), seconds = started.elapsed().as_secs_f64(), "mesh prepared");
        Ok::<_, Status>(PipelineState::new(Arc::new(mesh)))
    })
    .await
    .map_err(join_status)??;
    let adder = daemon.clone();
    let entry = tokio::task::spawn_blocking(move || adder.store.add(prepared, reservation))
        .await
        .map_err(join_status)??;
    info!(
        mesh = %entry.id,
        booked_mb = daemon.store.ledger.usage().bytes >> 20,
        resident_mb = footprint::resident_bytes() >> 20,
        "mesh resident"
    );
    Ok(entry)
}

/// LoadMesh: a file on the daemon's machine, inside its import directory.
pub async fn load_path(
    daemon: &Arc<Daemon>,
    req: pb::LoadMeshRequest,
) -> Result<Arc<MeshEntry>, Status> {
    if daemon.import.is_none() {
        return Err(import::refused());
    }
    if req.path.is_empty() {
        return Err(Status::invalid_argument("LoadMesh needs a path"));
    }
    check_mesh_name(&req.name)?;
    let format = format_of(req.format)?;
    let name = if req.name.is_empty() {
        // The file name only: other clients see mesh names, not the daemon's directories.
        let file = Path::new(&req.path).file_name();
        file.map_or("mesh".into(), |f| f.to_string_lossy().into_owned())
    } else {
        req.name
    };
    check_mesh_name(&name)?;
    let reservation = daemon.store.ledger.reserve(1, 0, "LoadMesh")?;
    let reader = daemon.clone();
    let path = req.path.clone();
    let (bytes, reservation) = tokio::task::spawn_blocking(move || {
        let mut reservation = reservation;
        let import = reader.import.as_ref().ok_or_else(import::refused)?;
        let limits = reader.store.limits;
        let bytes = import.read(&path, &limits, &mut |n| {
            reservation.grow(n.saturating_sub(reservation.bytes()), "LoadMesh")
        })?;
        Ok::<_, Status>((bytes, reservation))
    })
    .await
    .map_err(join_status)??;
    load_bytes(daemon, name, format, bytes, reservation, Echo::Withheld).await
}

/// UploadMesh: a header, then the file in chunks (see [`receive`]).
pub async fn upload(
    daemon: &Arc<Daemon>,
    stream: Streaming<pb::UploadMeshRequest>,
) -> Result<Arc<MeshEntry>, Status> {
    let upload = receive(daemon, stream, 1).await?;
    load_bytes(
        daemon,
        upload.name,
        upload.format,
        upload.bytes,
        upload.reservation,
        Echo::Allowed,
    )
    .await
}

/// A file a client sent, with what it holds of the ledger.
pub struct Upload {
    /// The name it was sent under ("upload" when none).
    pub name: String,
    /// The format the client named, if any.
    pub format: Option<Format>,
    /// The file.
    pub bytes: Vec<u8>,
    /// The mesh slots asked for and the bytes received.
    pub reservation: Reservation,
}

/// Receives an upload stream: a header, then the file in chunks. `meshes`
/// mesh slots (1 to keep the mesh, 0 to only look at it) and the bytes
/// are reserved as they arrive, before they are buffered, and the size
/// limit is checked likewise, so an oversized upload is refused without
/// buffering it.
pub async fn receive(
    daemon: &Arc<Daemon>,
    mut stream: Streaming<pb::UploadMeshRequest>,
    meshes: usize,
) -> Result<Upload, Status> {
    let limits = daemon.store.limits;
    let first = next_part(&mut stream).await?;
    let header = match first.and_then(|m| m.part) {
        Some(Part::Header(h)) => h,
        _ => {
            return Err(Status::invalid_argument(
                "an upload must start with an UploadHeader message",
            ));
        }
    };
    check_mesh_name(&header.name)?;
    limits.check_upload(header.total_bytes)?;
    let format = format_of(header.format)?;
    let name = if header.name.is_empty() {
        "upload".to_string()
    } else {
        header.name
    };
    let what = format!("the upload of {name}");
    let mut reservation = daemon
        .store
        .ledger
        .reserve(meshes, header.total_bytes, &what)?;
    let mut bytes = Vec::new();
    while let Some(msg) = next_part(&mut stream).await? {
        match msg.part {
            Some(Part::Chunk(c)) => {
                let len = (bytes.len() + c.len()) as u64;
                limits.check_upload(len)?;
                if len > reservation.bytes() {
                    reservation.grow(len - reservation.bytes(), &what)?;
                }
                bytes.extend_from_slice(&c);
            }
            Some(Part::Header(_)) => {
                return Err(Status::invalid_argument("an upload has one header, first"));
            }
            None => {}
        }
    }
    Ok(Upload {
        name,
        format,
        bytes,
        reservation,
    })
}

/// Reads `bytes` as a mesh file: in `format`, else guessed from the name
/// and the content.
pub fn read(
    name: &str,
    format: Option<Format>,
    bytes: &[u8],
) -> Result<polycube_mesh::RawMesh, MeshError> {
    match format {
        Some(f) => io::read_format(f, name, bytes),
        None => io::read_bytes(name, bytes),
    }
}

/// An upload that sends nothing for this long is dropped: it holds a mesh
/// slot and memory, which a client must not keep by going quiet.
const UPLOAD_IDLE: Duration = Duration::from_secs(60);

async fn next_part(
    stream: &mut Streaming<pb::UploadMeshRequest>,
) -> Result<Option<pb::UploadMeshRequest>, Status> {
    match tokio::time::timeout(UPLOAD_IDLE, stream.message()).await {
        Ok(m) => m.map_err(oversized),
        Err(_) => Err(Status::deadline_exceeded(format!(
            "the upload sent nothing for {} s and was dropped",
            UPLOAD_IDLE.as_secs()
        ))),
    }
}

/// A reader's error on a file the caller did not send: file, line and what
/// is wrong, without the tokens, keywords or names the reader quotes from
/// the file (any readable file's head would leak through them).
fn withheld_mesh_status(e: MeshError) -> Status {
    use MeshErrorKind::*;
    let kind = match &e.kind {
        Io(_) => "cannot read the file".to_string(),
        NotAMesh(_) => "not a mesh file in any format read here".to_string(),
        Unsupported(_) => "a format or dialect that is not supported".to_string(),
        BadNumber { .. } => "expected a number".to_string(),
        Syntax(_) => "malformed".to_string(),
        Truncated {
            expected, found, ..
        } => format!("the file ends early: a section declares {expected} entries but has {found}"),
        CountTooLarge { count, limit, .. } => format!(
            "a section declares {count} entries, more than the file could hold ({limit}); refusing to allocate"
        ),
        // The surface checks name points of the file: say what without where.
        OpenSurface {
            triangle,
            open_edges,
            ..
        } => format!(
            "the surface is not closed: triangle {} has an edge with no neighbouring triangle ({open_edges} such edges in all); close the holes in the CAD model",
            triangle + 1
        ),
        NonManifoldSurfaceEdge { triangles, .. } => format!(
            "non-manifold surface: {triangles} triangles share an edge (a closed surface has exactly 2)"
        ),
        NonManifoldSurfaceVertex { fans, .. } => format!(
            "non-manifold surface: the triangles around a point fall into {fans} separate fans (two parts touch there)"
        ),
        other => other.to_string(),
    };
    let at = match e.line {
        Some(line) => format!("{}:{line}", e.file),
        None => e.file.clone(),
    };
    Status::invalid_argument(format!(
        "{at}: {kind} (LoadMesh does not quote the file; upload it for the details)"
    ))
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
