//! Inspect: what the pipeline sees in a mesh file, without keeping it. The
//! file is read, validated and split as UploadMesh does, its topology
//! reported, and the cut computed when it holds one solid; the mesh is
//! dropped afterwards. Any problem with the file is INVALID_ARGUMENT with
//! the reader's message.

use std::sync::Arc;
use std::time::Instant;

use polycube_cut::{compute_cut, cut_report};
use polycube_mesh::{PreparedMesh, SurfaceMesh};
use polycube_pipeline::{model_report, surface_report};
use serde_json::{Value, json};
use tonic::{Status, Streaming};

use crate::exec::Daemon;
use crate::limits::parse_working_bytes;
use crate::meshes::{self, Upload};
use crate::status::{join_status, mesh_status, stage_status};
use polycube_api::pb;

/// Inspect: receives the file as an upload (no mesh slot), books the memory
/// reading it takes, and reports on it.
pub async fn inspect(
    daemon: &Arc<Daemon>,
    stream: Streaming<pb::UploadMeshRequest>,
) -> Result<pb::InspectResponse, Status> {
    let Upload {
        name,
        format,
        bytes,
        mut reservation,
    } = meshes::receive(daemon, stream, 0).await?;
    reservation.grow(
        parse_working_bytes(bytes.len() as u64),
        &format!("inspecting {name}"),
    )?;
    let report = tokio::task::spawn_blocking(move || {
        let started = Instant::now();
        let raw = meshes::read(&name, format, &bytes).map_err(mesh_status)?;
        drop(bytes);
        report(&raw, started.elapsed().as_secs_f64())
    })
    .await
    .map_err(join_status)??;
    drop(reservation);
    Ok(pb::InspectResponse {
        report_json: report.to_string(),
    })
}

/// The report on a file read in `read_s` seconds: the `model` section, the
/// boundary surfaces and the `cut` section (skipped, with the reason, for
/// several solids); for a surface the `model` section of its validation.
fn report(raw: &polycube_mesh::RawMesh, read_s: f64) -> Result<Value, Status> {
    if raw.is_surface() {
        // A surface: what validation finds; tets come from tetrahedralize.
        let surface = SurfaceMesh::from_raw(raw).map_err(mesh_status)?;
        return Ok(json!({ "model": surface_report(&surface), "read_s": read_s }));
    }
    let prepared = PreparedMesh::prepare(raw).map_err(mesh_status)?;
    let mesh = prepared.mesh();
    let mut report = json!({
        "model": model_report(&prepared),
        "boundary_surfaces": prepared.topology.boundary_components,
        "read_s": read_s,
    });
    match prepared.require_single_solid() {
        Ok(()) => {
            let cut = compute_cut(mesh).map_err(stage_status)?;
            report["cut"] = cut_report(mesh, &cut);
        }
        Err(e) => report["cut"] = json!({ "skipped": e.to_string() }),
    }
    Ok(report)
}
