//! The mesh as a file describes it, before any validation.

/// Where an element was read from, so validation errors can name the line.
pub type SourceLine = u64;

/// A mesh exactly as read: 0-based indices, unchecked geometry.
///
/// Readers fill this; [`crate::TetMesh::from_raw`] validates it. Only tetrahedra
/// matter to the pipeline; other cells are kept so a round trip loses nothing
/// the writers can express.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawMesh {
    /// The file name (or upload name) used in error messages.
    pub source: String,
    /// Vertex positions.
    pub positions: Vec<[f64; 3]>,
    /// Tetrahedra as 0-based vertex indices, in the file's order.
    pub tets: Vec<[usize; 4]>,
    /// The line each tetrahedron was read from (empty when the format has no lines).
    pub tet_lines: Vec<SourceLine>,
    /// Hexahedra, 0-based, in Medit / VTK vertex order.
    pub hexes: Vec<[usize; 8]>,
    /// Boundary triangles listed by the file, if any (the mesh recomputes its own),
    /// or the whole surface of a surface file (STL, OBJ, PLY, OFF).
    pub triangles: Vec<[usize; 3]>,
    /// The reference of each triangle as the file gives it (Medit reference,
    /// Gmsh physical tag, STL solid or OBJ group number); empty when it gives none.
    pub triangle_refs: Vec<i64>,
    /// The line each triangle was read from (empty when the format has no lines).
    pub triangle_lines: Vec<SourceLine>,
}

impl RawMesh {
    /// The unit cube as six tets around its main diagonal: the smallest
    /// solid with every feature the pipeline handles (edges, corners, all six
    /// axes), for examples and tests.
    pub fn unit_cube() -> RawMesh {
        RawMesh {
            source: "unit cube".into(),
            positions: (0..8)
                .map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64])
                .collect(),
            tets: vec![
                [0, 1, 3, 7],
                [0, 3, 2, 7],
                [0, 2, 6, 7],
                [0, 6, 4, 7],
                [0, 4, 5, 7],
                [0, 5, 1, 7],
            ],
            ..Default::default()
        }
    }

    /// The line of tetrahedron `tet`, when the reader recorded one.
    pub fn tet_line(&self, tet: usize) -> Option<SourceLine> {
        self.tet_lines.get(tet).copied()
    }

    /// The line of triangle `triangle`, when the reader recorded one.
    pub fn triangle_line(&self, triangle: usize) -> Option<SourceLine> {
        self.triangle_lines.get(triangle).copied()
    }

    /// The reference of triangle `triangle` (0 when the file gives none).
    pub fn triangle_ref(&self, triangle: usize) -> i64 {
        self.triangle_refs.get(triangle).copied().unwrap_or(0)
    }

    /// Whether this is a surface to tetrahedralize: triangles and no tetrahedra.
    pub fn is_surface(&self) -> bool {
        self.tets.is_empty() && !self.triangles.is_empty()
    }
}
