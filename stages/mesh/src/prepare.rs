//! From a file's raw mesh to the mesh the pipeline runs on: validation, the
//! split of Sec. 3, the split of chords ([`crate::chords`]), and topology.

use crate::chords::split_chords;
use crate::error::{MeshError, MeshErrorKind};
use crate::raw::RawMesh;
use crate::split::{SplitMesh, split_boundary_tets};
use crate::tet_mesh::TetMesh;
use crate::topology::Topology;

/// A validated, split mesh with its topology: the pipeline's immutable input.
#[derive(Debug, Clone)]
pub struct PreparedMesh {
    /// The name the mesh was loaded under (file or upload name).
    pub name: String,
    /// Vertices in the input file.
    pub input_vertices: usize,
    /// Tets in the input file.
    pub input_tets: usize,
    /// The mesh after both splits, with the map back to input tets.
    pub split: SplitMesh,
    /// Components, boundary surfaces and genus of the split mesh.
    pub topology: Topology,
    /// What validation changed (e.g. flipped orientation).
    pub warnings: Vec<String>,
    /// The reference of the input triangle under each boundary facet of
    /// the split mesh (Medit triangle reference, Gmsh physical surface), 0
    /// where the file listed none; empty when it listed no references.
    pub boundary_refs: Vec<i64>,
}

impl PreparedMesh {
    /// Validates, splits (Sec. 3, then chords) and analyses `raw`.
    pub fn prepare(raw: &RawMesh) -> Result<Self, MeshError> {
        let validated = TetMesh::from_raw(raw)?;
        let split = split_chords(split_boundary_tets(&validated.mesh))
            .map_err(|kind| MeshError::in_file(&raw.source, kind))?;
        let topology = Topology::of(&split.mesh);
        let boundary_refs = boundary_refs(raw, &split.mesh);
        Ok(PreparedMesh {
            name: raw.source.clone(),
            input_vertices: raw.positions.len(),
            input_tets: raw.tets.len(),
            split,
            topology,
            warnings: validated.warnings,
            boundary_refs,
        })
    }

    /// The placeholder of a surface input before it is tetrahedralized:
    /// no vertices, no tets.
    pub fn empty(name: &str) -> Self {
        let mesh = TetMesh::new(Vec::new(), Vec::new()).expect("an empty mesh is valid");
        let topology = Topology::of(&mesh);
        PreparedMesh {
            name: name.to_string(),
            input_vertices: 0,
            input_tets: 0,
            split: SplitMesh {
                mesh,
                tet_origin: Vec::new(),
                split_tets: 0,
                split_edges: 0,
                split_facets: 0,
            },
            topology,
            warnings: Vec::new(),
            boundary_refs: Vec::new(),
        }
    }

    /// Whether this is the placeholder of [`PreparedMesh::empty`].
    pub fn is_empty(&self) -> bool {
        self.mesh().tet_count() == 0
    }

    /// The reference of boundary facet `b` (0 when none).
    pub fn boundary_ref(&self, b: usize) -> i64 {
        self.boundary_refs.get(b).copied().unwrap_or(0)
    }

    /// The mesh every stage works on.
    pub fn mesh(&self) -> &TetMesh {
        &self.split.mesh
    }

    /// Refuses a mesh of several solids (or none): the pipeline meshes one at a time.
    pub fn require_single_solid(&self) -> Result<(), MeshError> {
        let sizes = &self.topology.component_sizes;
        if sizes.len() == 1 {
            return Ok(());
        }
        let kind = MeshErrorKind::SeveralComponents {
            components: sizes.len(),
            sizes: sizes.clone(),
        };
        Err(MeshError::in_file(&self.name, kind))
    }
}

/// The file's triangle references on the boundary facets of `mesh`. Both
/// splits keep the input's boundary facets (they add points inside tets and
/// on interior edges and facets only), so the facets match by vertices.
fn boundary_refs(raw: &RawMesh, mesh: &TetMesh) -> Vec<i64> {
    if raw.triangle_refs.len() != raw.triangles.len() || raw.triangle_refs.iter().all(|&r| r == 0) {
        return Vec::new();
    }
    let by_vertices: std::collections::HashMap<[usize; 3], i64> = raw
        .triangles
        .iter()
        .zip(&raw.triangle_refs)
        .map(|(t, &r)| {
            let mut key = *t;
            key.sort_unstable();
            (key, r)
        })
        .collect();
    mesh.conn()
        .boundary
        .iter()
        .map(|b| {
            let mut key = b.vertices;
            key.sort_unstable();
            by_vertices.get(&key).copied().unwrap_or(0)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_references_reach_the_boundary_facets() {
        let mut raw = RawMesh::unit_cube();
        let prepared = PreparedMesh::prepare(&raw).unwrap();
        assert!(prepared.boundary_refs.is_empty());
        // Reference 7 on the two triangles of the face z = 0, 3 elsewhere.
        let tets = TetMesh::from_raw(&raw).unwrap().mesh;
        raw.triangles = tets.boundary_triangles();
        raw.triangle_refs = raw
            .triangles
            .iter()
            .map(|t| {
                if t.iter().all(|&v| raw.positions[v][2] == 0.0) {
                    7
                } else {
                    3
                }
            })
            .collect();
        let prepared = PreparedMesh::prepare(&raw).unwrap();
        let m = prepared.mesh();
        assert_eq!(prepared.boundary_refs.len(), m.conn().boundary.len());
        for (b, facet) in m.conn().boundary.iter().enumerate() {
            let bottom = facet.vertices.iter().all(|&v| m.positions()[v].z == 0.0);
            assert_eq!(prepared.boundary_ref(b), if bottom { 7 } else { 3 });
        }
        assert!(PreparedMesh::empty("s.stl").is_empty());
    }
}
