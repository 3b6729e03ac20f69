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
}

impl PreparedMesh {
    /// Validates, splits (Sec. 3, then chords) and analyses `raw`.
    pub fn prepare(raw: &RawMesh) -> Result<Self, MeshError> {
        let validated = TetMesh::from_raw(raw)?;
        let split = split_chords(split_boundary_tets(&validated.mesh))
            .map_err(|kind| MeshError::in_file(&raw.source, kind))?;
        let topology = Topology::of(&split.mesh);
        Ok(PreparedMesh {
            name: raw.source.clone(),
            input_vertices: raw.positions.len(),
            input_tets: raw.tets.len(),
            split,
            topology,
            warnings: validated.warnings,
        })
    }

    /// The mesh every stage works on.
    pub fn mesh(&self) -> &TetMesh {
        &self.split.mesh
    }

    /// Refuses a mesh of several solids: the pipeline meshes one at a time.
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
