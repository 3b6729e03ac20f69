//! Artifacts of a mesh as files: the labelled boundary, the polycube domain
//! (the cut-open mesh at the positions of the map f), the hex mesh, the
//! report, the input, the raw state, the pictures and the quality
//! histograms. What each holds is the stages' own: the hex quality arrays
//! are `polycube_hexex::hex_cell_data`, the domain is
//! `polycube_hard_align::domain_mesh`, the label codes are
//! `polycube_hard_align::domain::label_code`; meshes go through the
//! `polycube_mesh::io` writers. An artifact whose stage has not run is
//! FAILED_PRECONDITION naming the RPC that makes it.

use polycube_api::pb::{self, Artifact, MeshFormat};
use polycube_hard_align::domain::{domain_mesh, label_code};
use polycube_hexex::{hex_cell_data, hex_quality, histogram_svg, histogram_svg_of_section};
use polycube_mesh::hex_mesh::{NO_LABEL, NO_PATCH};
use polycube_mesh::io::{
    Cells, DataArray, Facets, MeshOutput, SolverMesh, write_inp, write_medit, write_msh, write_vtk,
    write_vtu,
};
use polycube_pipeline::{PipelineState, StageKind};
use polycube_render::{
    RenderError, Scene, domain_scene, hex_scene, input_scene, render_png, report_html,
};
use prost::Message;
use tonic::Status;

/// The artifact as `(file name, bytes)`; `stem` starts the file name.
pub fn artifact_file(
    state: &PipelineState,
    stem: &str,
    artifact: i32,
    format: i32,
) -> Result<(String, Vec<u8>), Status> {
    let artifact = Artifact::try_from(artifact).unwrap_or(Artifact::Unspecified);
    let format = MeshFormat::try_from(format)
        .map_err(|_| Status::invalid_argument(format!("unknown mesh format {format}")))?;
    let ext = match format {
        MeshFormat::Unspecified | MeshFormat::Medit => "mesh",
        MeshFormat::Vtk => "vtk",
        MeshFormat::Vtu => "vtu",
        MeshFormat::Msh | MeshFormat::MshBinary => "msh",
        MeshFormat::Inp => "inp",
        MeshFormat::Stl | MeshFormat::Obj | MeshFormat::Ply | MeshFormat::Off => {
            return Err(Status::invalid_argument(format!(
                "{} is a surface format the daemon reads, not one it writes; export as medit, vtk, vtu, msh, msh_binary or inp",
                format.as_str_name()
            )));
        }
    };
    let solver_format = matches!(
        format,
        MeshFormat::Msh | MeshFormat::MshBinary | MeshFormat::Inp
    );
    let mesh_artifact = matches!(
        artifact,
        Artifact::Labels | Artifact::Domain | Artifact::Input | Artifact::Unspecified
    );
    if solver_format && mesh_artifact {
        return Err(Status::invalid_argument(format!(
            "{} is written for the hex mesh only; export this artifact as medit, vtk or vtu",
            format.as_str_name()
        )));
    }
    let m = state.mesh.mesh();
    match artifact {
        Artifact::Unspecified => Err(Status::invalid_argument("choose an artifact to export")),
        Artifact::Report => {
            let text = serde_json::to_string_pretty(&state.report).unwrap_or_else(|_| "{}".into());
            Ok((format!("{stem}.report.json"), text.into_bytes()))
        }
        Artifact::InputPng => Ok((format!("{stem}.input.png"), png(&input_scene(state))?)),
        Artifact::DomainPng => {
            let scene = domain_scene(state).ok_or_else(|| {
                Status::failed_precondition(
                    "the polycube domain needs the map f: run SolveQuaternionField first",
                )
            })?;
            Ok((format!("{stem}.domain.png"), png(&scene)?))
        }
        Artifact::HexPng => {
            let hex = require_hex(state)?;
            Ok((format!("{stem}.hex.png"), png(&hex_scene(hex))?))
        }
        // Drawn from the report's sections, so each picture shows what its
        // section says: `hex` the mesh as written, `extraction` as extracted.
        Artifact::QualitySvg => {
            let hex = require_hex(state)?;
            let svg = state
                .report
                .get("hex")
                .and_then(histogram_svg_of_section)
                .unwrap_or_else(|| histogram_svg(&hex_quality(hex)));
            Ok((format!("{stem}.quality.svg"), svg.into_bytes()))
        }
        Artifact::QualityRawSvg => {
            let svg = match state
                .report
                .get("extraction")
                .and_then(histogram_svg_of_section)
            {
                Some(svg) => svg,
                None => {
                    let raw = state.raw_hex.as_ref().or(state.hex.as_ref());
                    histogram_svg(&hex_quality(raw.ok_or_else(no_hex)?))
                }
            };
            Ok((format!("{stem}.quality_raw.svg"), svg.into_bytes()))
        }
        Artifact::ReportHtml => {
            let mut pictures = vec![("input, coloured by label", png(&input_scene(state))?)];
            if let Some(scene) = domain_scene(state) {
                pictures.push(("polycube domain", png(&scene)?));
            }
            if let Some(hex) = &state.hex {
                pictures.push((
                    "hex mesh, cut away, by scaled Jacobian",
                    png(&hex_scene(hex))?,
                ));
            }
            let report = serde_json::Value::Object(state.report.clone().into_iter().collect());
            let html = report_html(&state.mesh.name, &pictures, state.hex.as_deref(), &report);
            Ok((format!("{stem}.report.html"), html.into_bytes()))
        }
        Artifact::State => Ok((
            format!("{stem}.state.pb"),
            polycube_convert::state_to_proto(state).encode_to_vec(),
        )),
        Artifact::Input => {
            // A surface not yet tetrahedralized: its triangles and references.
            if let (true, Some(surface)) = (state.mesh.is_empty(), &state.surface) {
                let mut out = MeshOutput::new(&surface.positions, Cells::Tets(&[]));
                out.facets = Facets::Triangles(&surface.triangles);
                out.facet_data = vec![DataArray::int("reference", surface.refs.clone())];
                return Ok((format!("{stem}.input.{ext}"), write(&out, format)?));
            }
            let positions = m.position_arrays();
            let triangles = m.boundary_triangles();
            let mut out = MeshOutput::new(&positions, Cells::Tets(m.tets()));
            out.facets = Facets::Triangles(&triangles);
            Ok((format!("{stem}.input.{ext}"), write(&out, format)?))
        }
        Artifact::Labels => {
            let labels = require_labels(state)?;
            let positions = m.position_arrays();
            let triangles = m.boundary_triangles();
            let mut out = MeshOutput::new(&positions, Cells::Tets(m.tets()));
            out.facets = Facets::Triangles(&triangles);
            out.facet_data = label_arrays(&labels, format);
            Ok((format!("{stem}.labels.{ext}"), write(&out, format)?))
        }
        Artifact::Domain => {
            if state.cut.is_none() || state.map.is_none() {
                return Err(Status::failed_precondition(
                    "the polycube domain needs the map f: run SolveQuaternionField first",
                ));
            }
            let domain = domain_mesh(state).map_err(|e| Status::internal(e.to_string()))?;
            let mut out = domain.output();
            if medit(format) {
                out.facet_data = vec![medit_references("label", &domain.facet_labels)];
            }
            Ok((format!("{stem}.domain.{ext}"), write(&out, format)?))
        }
        Artifact::Hex => {
            let hex = require_hex(state)?;
            let positions: Vec<[f64; 3]> = hex.positions.iter().map(|p| [p.x, p.y, p.z]).collect();
            let name = format!("{stem}.hex.{ext}");
            if solver_format {
                let solver = SolverMesh::of(hex, &positions);
                let mut bytes = Vec::new();
                let r = match format {
                    MeshFormat::Inp => write_inp(&solver, &mut bytes),
                    _ => write_msh(&solver, format == MeshFormat::MshBinary, &mut bytes),
                };
                r.map_err(|e| Status::internal(format!("writing the file failed: {e}")))?;
                return Ok((name, bytes));
            }
            let boundary = hex.tagged_boundary();
            let quads: Vec<[usize; 4]> = boundary
                .iter()
                .map(|b| hex.face_vertices(b.hex, b.face))
                .collect();
            let mut out = MeshOutput::new(&positions, Cells::Hexes(&hex.hexes));
            out.cell_data = hex_cell_data(&hex_quality(hex));
            out.facets = Facets::Quads(&quads);
            out.facet_data = boundary_arrays(&boundary, format);
            Ok((name, write(&out, format)?))
        }
    }
}

/// The boundary quads' patch, label and input reference. Medit holds one
/// integer per quad, its reference: the patch + 1 (0 for a face of unknown
/// patch); VTK gets all three (-1 where unknown).
fn boundary_arrays(
    boundary: &[polycube_mesh::hex_mesh::BoundaryFace],
    format: MeshFormat,
) -> Vec<DataArray> {
    let patch = |b: &polycube_mesh::hex_mesh::BoundaryFace| {
        if b.patch == NO_PATCH {
            -1
        } else {
            b.patch as i64
        }
    };
    match format {
        MeshFormat::Unspecified | MeshFormat::Medit => {
            let patches: Vec<i64> = boundary.iter().map(patch).collect();
            vec![medit_references("patch", &patches)]
        }
        _ => vec![
            DataArray::int("patch", boundary.iter().map(patch).collect()),
            DataArray::int(
                "label",
                boundary
                    .iter()
                    .map(|b| {
                        if b.label == NO_LABEL {
                            -1
                        } else {
                            b.label as i64
                        }
                    })
                    .collect(),
            ),
            DataArray::int("reference", boundary.iter().map(|b| b.reference).collect()),
        ],
    }
}

/// The renders' size: large enough to see hexes, small enough to be quick.
const PNG_SIZE: (u32, u32) = (960, 720);

fn png(scene: &Scene) -> Result<Vec<u8>, Status> {
    render_png(scene, PNG_SIZE.0, PNG_SIZE.1).map_err(|e| match e {
        RenderError::Empty(_) => Status::failed_precondition(e.to_string()),
        _ => Status::internal(e.to_string()),
    })
}

fn require_labels(state: &PipelineState) -> Result<Vec<Option<polycube_pipeline::Axis>>, Status> {
    state.labels.clone().ok_or_else(|| {
        Status::failed_precondition(
            "there are no labels yet: run SolveQuaternionField, then RoundingStep or RunRounding",
        )
    })
}

/// The facet arrays of labels: the code of
/// [`polycube_hard_align::domain::label_code`] (-1: unset, 0..5: +x..-z);
/// in Medit, where the first integer array is the triangles' reference,
/// that code + 1 (0: unset).
fn label_arrays(labels: &[Option<polycube_pipeline::Axis>], format: MeshFormat) -> Vec<DataArray> {
    let codes: Vec<i64> = labels.iter().map(|&a| label_code(a)).collect();
    if medit(format) {
        vec![medit_references("label", &codes)]
    } else {
        vec![DataArray::int("label", codes)]
    }
}

/// Whether `format` writes Medit (the default).
fn medit(format: MeshFormat) -> bool {
    matches!(format, MeshFormat::Unspecified | MeshFormat::Medit)
}

/// Codes that are -1 where unknown as Medit references, which are
/// non-negative: the code + 1.
fn medit_references(name: &str, codes: &[i64]) -> DataArray {
    DataArray::int(name, codes.iter().map(|c| c + 1).collect())
}

/// FAILED_PRECONDITION: there is no hex mesh yet.
fn no_hex() -> Status {
    Status::failed_precondition(format!(
        "there is no hex mesh yet: run {} first",
        StageKind::ExtractHex.rpc_name()
    ))
}

/// The hex mesh, or [`no_hex`].
fn require_hex(state: &PipelineState) -> Result<&polycube_mesh::HexMesh, Status> {
    state.hex.as_deref().ok_or_else(no_hex)
}

fn write(out: &MeshOutput, format: MeshFormat) -> Result<Vec<u8>, Status> {
    let mut bytes = Vec::new();
    let r = match format {
        MeshFormat::Vtk => write_vtk(out, &mut bytes),
        MeshFormat::Vtu => write_vtu(out, &mut bytes),
        _ => write_medit(out, &mut bytes),
    };
    r.map_err(|e| Status::internal(format!("writing the file failed: {e}")))?;
    Ok(bytes)
}

/// Splits a file into export messages of at most `chunk` bytes; the first
/// carries the file name. An empty file still yields one message.
pub fn chunks(name: String, bytes: Vec<u8>, chunk: usize) -> Vec<pb::ExportChunk> {
    let mut out: Vec<pb::ExportChunk> = bytes
        .chunks(chunk.max(1))
        .map(|c| pb::ExportChunk {
            file_name: String::new(),
            data: c.to_vec(),
        })
        .collect();
    if out.is_empty() {
        out.push(pb::ExportChunk::default());
    }
    out[0].file_name = name;
    out
}
