//! Mesh commands over the daemon: load (upload or server-side path),
//! inspect, list, info, export, delete. Results go to stdout, one mesh or file per line (or
//! JSON with `--json`).

use std::path::{Path, PathBuf};

use anyhow::Context;
use polycube_api::pb::{self, Artifact, MeshFormat};
use serde_json::{Value, json};

use crate::connect::Client;
use crate::exit::{Failure, INVALID_INPUT};
use crate::file_name::safe_file_name;

/// Upload messages carry this much of the file each.
const UPLOAD_CHUNK: usize = 1 << 20;

/// The upload messages of the file at `path`: its header, then its bytes
/// in chunks.
fn upload_messages(path: &Path) -> anyhow::Result<Vec<pb::UploadMeshRequest>> {
    let bytes = std::fs::read(path).map_err(|e| {
        Failure::new(
            INVALID_INPUT,
            format!("{}: cannot read the file: {e}", path.display()),
        )
    })?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "upload".into());
    let header = pb::UploadMeshRequest {
        part: Some(pb::upload_mesh_request::Part::Header(pb::UploadHeader {
            name,
            format: MeshFormat::Unspecified as i32,
            total_bytes: bytes.len() as u64,
        })),
    };
    let mut messages = vec![header];
    messages.extend(bytes.chunks(UPLOAD_CHUNK).map(|c| pb::UploadMeshRequest {
        part: Some(pb::upload_mesh_request::Part::Chunk(c.to_vec())),
    }));
    Ok(messages)
}

/// Streams the file at `path` to the daemon, which keeps it.
pub async fn upload(client: &mut Client, path: &Path) -> anyhow::Result<pb::MeshInfo> {
    let messages = upload_messages(path)?;
    Ok(client
        .upload_mesh(tonic::codegen::tokio_stream::iter(messages))
        .await?
        .into_inner())
}

/// Streams the file at `path` to the daemon's Inspect, which reports on it
/// without keeping it; returns the report.
pub async fn inspect(client: &mut Client, path: &Path) -> anyhow::Result<Value> {
    let messages = upload_messages(path)?;
    let response = client
        .inspect(tonic::codegen::tokio_stream::iter(messages))
        .await?
        .into_inner();
    serde_json::from_str(&response.report_json).context("the daemon's report is not JSON")
}

/// Loads a file the daemon can read itself.
pub async fn load_server_path(client: &mut Client, path: &str) -> anyhow::Result<pb::MeshInfo> {
    let req = pb::LoadMeshRequest {
        path: path.into(),
        format: MeshFormat::Unspecified as i32,
        name: String::new(),
    };
    Ok(client.load_mesh(req).await?.into_inner())
}

/// A mesh's info as JSON (the report parsed, stage numbers as names).
pub fn info_json(info: &pb::MeshInfo) -> Value {
    let stage = pb::Stage::name_of;
    let topology = info.topology.unwrap_or_default();
    json!({
        "mesh_id": info.mesh_id,
        "name": info.name,
        "input_vertices": info.input_vertices,
        "input_tets": info.input_tets,
        "vertices": info.vertices,
        "tets": info.tets,
        "boundary_facets": info.boundary_facets,
        "split_tets": info.split_tets,
        "components": topology.components,
        "boundary_components": topology.boundary_components,
        "genus": topology.genus,
        "voids": topology.voids,
        "warnings": info.warnings,
        "history": info.history.iter().map(|h| json!({"stage": stage(h.stage), "implementation": h.implementation})).collect::<Vec<_>>(),
        "runnable": info.runnable.iter().map(|s| stage(*s)).collect::<Vec<_>>(),
        "memory_bytes": info.memory_bytes,
        "report": serde_json::from_str::<Value>(&info.report_json).unwrap_or(Value::Null),
    })
}

/// Prints a mesh's info: JSON, or lines of text.
pub fn print_info(info: &pb::MeshInfo, as_json: bool) {
    if as_json {
        println!("{:#}", info_json(info));
        return;
    }
    let j = info_json(info);
    println!("mesh {} ({})", info.mesh_id, info.name);
    println!(
        "  input: {} vertices, {} tets",
        info.input_vertices, info.input_tets
    );
    println!(
        "  split: {} vertices, {} tets ({} split), {} boundary facets",
        info.vertices, info.tets, info.split_tets, info.boundary_facets
    );
    println!(
        "  topology: {} components, {} boundary components, genus {}, {} voids",
        j["components"], j["boundary_components"], j["genus"], j["voids"]
    );
    let history: Vec<String> = j["history"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|h| {
            format!(
                "{} ({})",
                h["stage"].as_str().unwrap_or("?"),
                h["implementation"].as_str().unwrap_or("?")
            )
        })
        .collect();
    println!(
        "  stages run: {}",
        if history.is_empty() {
            "none".into()
        } else {
            history.join(", ")
        }
    );
    let runnable: Vec<&str> = j["runnable"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|s| s.as_str())
        .collect();
    println!("  may run now: {}", runnable.join(", "));
    for w in &info.warnings {
        println!("  warning: {w}");
    }
}

/// Parses an artifact name.
pub fn artifact(name: &str) -> anyhow::Result<Artifact> {
    Ok(match name {
        "labels" => Artifact::Labels,
        "domain" => Artifact::Domain,
        "hex" => Artifact::Hex,
        "report" => Artifact::Report,
        "input" => Artifact::Input,
        "state" => Artifact::State,
        "input-png" => Artifact::InputPng,
        "domain-png" => Artifact::DomainPng,
        "hex-png" => Artifact::HexPng,
        "report-html" => Artifact::ReportHtml,
        "quality-svg" => Artifact::QualitySvg,
        "quality-raw-svg" => Artifact::QualityRawSvg,
        _ => {
            return Err(Failure::new(
                crate::exit::USAGE,
                format!(
                    "unknown artifact {name:?}: use labels, domain, hex, report, input, state, input-png, domain-png, hex-png, report-html, quality-svg or quality-raw-svg"
                ),
            )
            .into());
        }
    })
}

/// Parses a format name.
pub fn format(name: &str) -> anyhow::Result<MeshFormat> {
    Ok(match name {
        "medit" | "mesh" => MeshFormat::Medit,
        "vtk" => MeshFormat::Vtk,
        "vtu" => MeshFormat::Vtu,
        "msh" | "gmsh" => MeshFormat::Msh,
        "msh-binary" | "msh_binary" => MeshFormat::MshBinary,
        "inp" | "abaqus" => MeshFormat::Inp,
        _ => {
            return Err(Failure::new(
                crate::exit::USAGE,
                format!("unknown format {name:?}: use medit, vtk, vtu, msh, msh-binary or inp"),
            )
            .into());
        }
    })
}

/// Downloads an artifact; returns the daemon's suggested file name and the bytes.
pub async fn fetch(
    client: &mut Client,
    mesh_id: &str,
    artifact: Artifact,
    format: MeshFormat,
) -> Result<(String, Vec<u8>), tonic::Status> {
    let req = pb::ExportArtifactRequest {
        mesh_id: mesh_id.into(),
        artifact: artifact as i32,
        format: format as i32,
    };
    let mut stream = client.export_artifact(req).await?.into_inner();
    let (mut name, mut bytes) = (String::new(), Vec::new());
    while let Some(chunk) = stream.message().await? {
        if name.is_empty() {
            name = chunk.file_name;
        }
        bytes.extend_from_slice(&chunk.data);
    }
    Ok((name, bytes))
}

/// Writes `bytes` to `out` (a file, or a directory to put the daemon's
/// suggested `name` in; none: the current directory) and returns the path.
/// The suggested name never leaves that directory.
pub fn save(out: Option<&Path>, name: &str, bytes: &[u8]) -> anyhow::Result<PathBuf> {
    let path = match out {
        Some(p) if p.is_dir() => p.join(safe_file_name(name)?),
        Some(p) => p.to_path_buf(),
        None => PathBuf::from(safe_file_name(name)?),
    };
    std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}
