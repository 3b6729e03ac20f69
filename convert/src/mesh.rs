//! The prepared (validated, split) tet mesh and the hex mesh in protobuf form.
//! Decoding rebuilds the mesh through `polycube_mesh`, so connectivity and
//! topology are recomputed rather than trusted.

use polycube_mesh::hex_mesh::{BoundaryFace, NO_LABEL};
use polycube_mesh::{HexMesh, PreparedMesh, RawMesh, SplitMesh, SurfaceMesh, TetMesh, Topology};

use super::check;
use crate::error::ConversionError;
use crate::pb;

/// The topology numbers a client shows.
pub fn topology_summary(topology: &Topology) -> pb::TopologySummary {
    pb::TopologySummary {
        components: topology.components() as u64,
        boundary_components: topology.boundary_components.len() as u64,
        genus: topology.genus(),
        voids: topology.voids() as u64,
    }
}

/// Encodes a prepared mesh.
pub fn mesh_to_proto(mesh: &PreparedMesh) -> pb::PreparedMesh {
    let m = mesh.mesh();
    pb::PreparedMesh {
        name: mesh.name.clone(),
        input_vertices: mesh.input_vertices as u64,
        input_tets: mesh.input_tets as u64,
        positions: check::flatten_vec3s(m.positions()),
        tets: check::flatten_indices(m.tets()),
        tet_origin: check::widen(&mesh.split.tet_origin),
        split_tets: mesh.split.split_tets as u64,
        split_edges: mesh.split.split_edges as u64,
        split_facets: mesh.split.split_facets as u64,
        warnings: mesh.warnings.clone(),
        topology: Some(topology_summary(&mesh.topology)),
        boundary_refs: mesh.boundary_refs.clone(),
    }
}

/// Decodes a prepared mesh: validates the tets like a file's (orientation,
/// manifoldness, degeneracy), checks that the split of Sec. 3 holds (at most
/// one boundary facet per tet) and recomputes the topology.
pub fn mesh_from_proto(pb: pb::PreparedMesh) -> Result<PreparedMesh, ConversionError> {
    // The placeholder of a surface not yet tetrahedralized.
    if pb.positions.is_empty() && pb.tets.is_empty() {
        return Ok(PreparedMesh::empty(&pb.name));
    }
    let positions = check::finite_records::<3>("mesh.positions", &pb.positions)?;
    let tets = check::records::<4>("mesh.tets", &pb.tets, positions.len())?;
    let input_tets = usize::try_from(pb.input_tets)
        .map_err(|_| ConversionError::invalid("mesh.input_tets", "does not fit in memory"))?;
    let input_vertices = usize::try_from(pb.input_vertices)
        .map_err(|_| ConversionError::invalid("mesh.input_vertices", "does not fit in memory"))?;
    let tet_origin = check::indices("mesh.tet_origin", &pb.tet_origin, input_tets)?;
    check::length(
        "mesh.tet_origin",
        tet_origin.len(),
        tets.len(),
        "one per tet",
    )?;
    let split_tets = usize::try_from(pb.split_tets)
        .ok()
        .filter(|&s| s <= input_tets)
        .ok_or_else(|| {
            ConversionError::invalid(
                "mesh.split_tets",
                format!("{} exceeds input_tets", pb.split_tets),
            )
        })?;
    let raw = RawMesh {
        source: pb.name.clone(),
        positions,
        tets,
        ..RawMesh::default()
    };
    let validated = TetMesh::from_raw(&raw)?;
    if !validated.warnings.is_empty() {
        return Err(ConversionError::invalid(
            "mesh.tets",
            format!(
                "must be positively oriented as the daemon stores them ({})",
                validated.warnings.join("; ")
            ),
        ));
    }
    let mesh = validated.mesh;
    let conn = mesh.conn();
    for (t, facets) in conn.tet_facets.iter().enumerate() {
        if facets
            .iter()
            .filter(|&&f| conn.is_boundary_facet(f))
            .count()
            > 1
        {
            return Err(ConversionError::invalid(
                "mesh.tets",
                format!("tet {t} has more than one boundary facet: the mesh is not split (Sec. 3)"),
            ));
        }
    }
    let topology = Topology::of(&mesh);
    if !pb.boundary_refs.is_empty() {
        check::length(
            "mesh.boundary_refs",
            pb.boundary_refs.len(),
            mesh.conn().boundary.len(),
            "one per boundary facet",
        )?;
    }
    Ok(PreparedMesh {
        name: pb.name,
        input_vertices,
        input_tets,
        split: SplitMesh {
            mesh,
            tet_origin,
            split_tets,
            // Counts only (a client shows them); nothing depends on them.
            split_edges: usize::try_from(pb.split_edges).unwrap_or(usize::MAX),
            split_facets: usize::try_from(pb.split_facets).unwrap_or(usize::MAX),
        },
        topology,
        warnings: pb.warnings,
        boundary_refs: pb.boundary_refs,
    })
}

/// Encodes a hex mesh.
pub fn hex_to_proto(hex: &HexMesh) -> pb::HexMesh {
    pb::HexMesh {
        positions: check::flatten_vec3s(&hex.positions),
        hexes: check::flatten_indices(&hex.hexes),
        boundary_faces: hex
            .boundary
            .iter()
            .map(|b| 6 * b.hex as u64 + b.face as u64)
            .collect(),
        boundary_patches: hex.boundary.iter().map(|b| b.patch).collect(),
        boundary_labels: hex.boundary.iter().map(|b| b.label as u32).collect(),
        boundary_refs: hex.boundary.iter().map(|b| b.reference).collect(),
    }
}

/// Decodes a hex mesh, checking indices, coordinates and boundary tags.
pub fn hex_from_proto(pb: &pb::HexMesh) -> Result<HexMesh, ConversionError> {
    let positions = check::vec3s("hex.positions", &pb.positions)?;
    let hexes = check::records::<8>("hex.hexes", &pb.hexes, positions.len())?;
    let n = pb.boundary_faces.len();
    for (field, len) in [
        ("hex.boundary_patches", pb.boundary_patches.len()),
        ("hex.boundary_labels", pb.boundary_labels.len()),
        ("hex.boundary_refs", pb.boundary_refs.len()),
    ] {
        check::length(field, len, n, "one per boundary face")?;
    }
    let faces = check::indices("hex.boundary_faces", &pb.boundary_faces, 6 * hexes.len())?;
    let mut boundary = Vec::with_capacity(n);
    for (i, &f) in faces.iter().enumerate() {
        let label = pb.boundary_labels[i];
        if label >= 6 && label != NO_LABEL as u32 {
            return Err(ConversionError::invalid(
                "hex.boundary_labels",
                format!("entry {i} is {label}; labels are 0..5 or 255 (unknown)"),
            ));
        }
        boundary.push(BoundaryFace {
            hex: f / 6,
            face: (f % 6) as u8,
            patch: pb.boundary_patches[i],
            label: label as u8,
            reference: pb.boundary_refs[i],
        });
    }
    Ok(HexMesh {
        positions,
        hexes,
        boundary,
    })
}

/// Encodes an input surface.
pub fn surface_to_proto(surface: &SurfaceMesh) -> pb::SurfaceMesh {
    pb::SurfaceMesh {
        name: surface.name.clone(),
        positions: surface.positions.iter().flatten().copied().collect(),
        triangles: check::flatten_indices(&surface.triangles),
        refs: if surface.refs.iter().all(|&r| r == 0) {
            Vec::new()
        } else {
            surface.refs.clone()
        },
        lines: surface.lines.clone(),
        shells: surface.shells as u64,
        warnings: surface.warnings.clone(),
    }
}

/// Decodes an input surface, validating it again like a file's; it must
/// come back as it was (already welded and oriented).
pub fn surface_from_proto(pb: pb::SurfaceMesh) -> Result<SurfaceMesh, ConversionError> {
    let positions = check::finite_records::<3>("surface.positions", &pb.positions)?;
    let triangles = check::records::<3>("surface.triangles", &pb.triangles, positions.len())?;
    if !pb.refs.is_empty() {
        check::length(
            "surface.refs",
            pb.refs.len(),
            triangles.len(),
            "one per triangle",
        )?;
    }
    if !pb.lines.is_empty() {
        check::length(
            "surface.lines",
            pb.lines.len(),
            triangles.len(),
            "one per triangle",
        )?;
    }
    let raw = RawMesh {
        source: pb.name.clone(),
        positions,
        triangles,
        triangle_refs: pb.refs,
        triangle_lines: pb.lines,
        ..RawMesh::default()
    };
    let mut surface = SurfaceMesh::from_raw(&raw)?;
    if surface.triangles != raw.triangles || surface.positions != raw.positions {
        return Err(ConversionError::invalid(
            "surface",
            "is not welded and oriented outward as the daemon stores surfaces",
        ));
    }
    surface.warnings = pb.warnings;
    Ok(surface)
}
