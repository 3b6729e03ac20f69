//! Artifacts of a mesh as files: the labelled boundary, the polycube domain
//! (the cut-open mesh at the positions of the map f), the hex mesh, the
//! report, the input and the raw state. Meshes go through the
//! `polycube_mesh::io` writers; an artifact whose stage has not run is
//! FAILED_PRECONDITION naming the RPC that makes it.

use polycube_mesh::hex_mesh::{NO_LABEL, NO_PATCH};
use polycube_mesh::io::{
    Cells, DataArray, Facets, MeshOutput, SolverMesh, write_inp, write_medit, write_msh, write_vtk,
    write_vtu,
};
use polycube_pipeline::{PipelineState, StageKind};
use polycube_proto::pb::{self, Artifact, MeshFormat};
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
            let hex = state.hex.as_ref().ok_or_else(|| {
                Status::failed_precondition(format!(
                    "there is no hex mesh yet: run {} first",
                    StageKind::ExtractHex.rpc_name()
                ))
            })?;
            Ok((format!("{stem}.hex.png"), png(&hex_scene(hex))?))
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
            polycube_proto::state_to_proto(state).encode_to_vec(),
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
            let (Some(cut), Some(map)) = (&state.cut, &state.map) else {
                return Err(Status::failed_precondition(
                    "the polycube domain needs the map f: run SolveQuaternionField first",
                ));
            };
            let labels = state
                .labels
                .clone()
                .unwrap_or_else(|| vec![None; m.conn().boundary.len()]);
            let positions: Vec<[f64; 3]> = map.iter().map(|p| [p.x, p.y, p.z]).collect();
            let triangles = domain_triangles(state, &cut.chart.tet_vertices)?;
            let mut out = MeshOutput::new(&positions, Cells::Tets(&cut.chart.tet_vertices));
            out.facets = Facets::Triangles(&triangles);
            out.facet_data = label_arrays(&labels, format);
            Ok((format!("{stem}.domain.{ext}"), write(&out, format)?))
        }
        Artifact::Hex => {
            let hex = state.hex.as_ref().ok_or_else(|| {
                Status::failed_precondition(format!(
                    "there is no hex mesh yet: run {} first",
                    StageKind::ExtractHex.rpc_name()
                ))
            })?;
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
            out.cell_data = hex_quality_arrays(hex, format);
            out.facets = Facets::Quads(&quads);
            out.facet_data = boundary_arrays(&boundary, format);
            Ok((name, write(&out, format)?))
        }
    }
}

/// Per-hex quality (Verdict's scaled Jacobian, shape and stretch) as VTK
/// arrays. Medit holds one integer per element, its reference, so there it
/// is 1 for a hex with positive scaled Jacobian and 2 for any other, enough
/// to select the bad ones in a Medit viewer.
fn hex_quality_arrays(hex: &polycube_mesh::HexMesh, format: MeshFormat) -> Vec<DataArray> {
    use polycube_mesh::quality::{hex_scaled_jacobian, hex_shape, hex_stretch};
    let corners = |h: &[usize; 8]| h.map(|v| hex.positions[v]);
    let jacobian: Vec<f64> = hex
        .hexes
        .iter()
        .map(|h| hex_scaled_jacobian(&corners(h)))
        .collect();
    match format {
        MeshFormat::Unspecified | MeshFormat::Medit => vec![DataArray::int(
            "positive_one_else_two",
            jacobian
                .iter()
                .map(|&j| if j > 0.0 { 1 } else { 2 })
                .collect(),
        )],
        _ => vec![
            DataArray::float("scaled_jacobian", jacobian),
            DataArray::float(
                "shape",
                hex.hexes.iter().map(|h| hex_shape(&corners(h))).collect(),
            ),
            DataArray::float(
                "stretch",
                hex.hexes.iter().map(|h| hex_stretch(&corners(h))).collect(),
            ),
        ],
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
        MeshFormat::Unspecified | MeshFormat::Medit => vec![DataArray::int(
            "patch_plus_one",
            boundary.iter().map(|b| patch(b) + 1).collect(),
        )],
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

/// The facet arrays: in Medit the first integer array is the triangles'
/// reference, so it is the label + 1 (0: unset, 1..6: +x..-z); VTK gets the
/// label itself (-1: unset, 0..5).
fn label_arrays(labels: &[Option<polycube_pipeline::Axis>], format: MeshFormat) -> Vec<DataArray> {
    let label = |a: &Option<polycube_pipeline::Axis>| a.map_or(-1, |a| a.index() as i64);
    match format {
        MeshFormat::Unspecified | MeshFormat::Medit => {
            vec![DataArray::int(
                "label_plus_one",
                labels.iter().map(|a| label(a) + 1).collect(),
            )]
        }
        _ => vec![DataArray::int("label", labels.iter().map(label).collect())],
    }
}

/// Boundary triangles of the mesh in chart vertices: each corner becomes the
/// chart vertex of that corner in the tet the facet bounds.
fn domain_triangles(
    state: &PipelineState,
    chart: &[[usize; 4]],
) -> Result<Vec<[usize; 3]>, Status> {
    let m = state.mesh.mesh();
    m.conn()
        .boundary
        .iter()
        .map(|b| {
            let tet = m.tets()[b.tet];
            let mut tri = [0; 3];
            for (slot, v) in tri.iter_mut().zip(b.vertices) {
                let k = tet.iter().position(|&c| c == v).ok_or_else(|| {
                    Status::internal(format!(
                        "boundary facet {} is not a face of its tet {}",
                        b.facet, b.tet
                    ))
                })?;
                *slot = chart[b.tet][k];
            }
            Ok(tri)
        })
        .collect()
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
