//! The one error type of this crate: every problem names the file, the line
//! where it is known, and the element.

use std::fmt;

/// What went wrong, precise enough for a test to assert and for a user to act on.
#[derive(Debug, Clone, PartialEq)]
pub enum MeshErrorKind {
    /// The file could not be opened or read.
    Io(String),
    /// The file holds no bytes (or only whitespace and comments).
    Empty,
    /// The file is not a mesh in any format we read (binary noise, wrong magic).
    NotAMesh(String),
    /// The file's format or dialect is recognised but not supported.
    Unsupported(String),
    /// The file ends before a section is complete.
    Truncated {
        /// The section.
        section: String,
        /// Entries it declares.
        expected: usize,
        /// Entries present.
        found: usize,
    },
    /// A token that should be a number is not one.
    BadNumber {
        /// The token as read.
        token: String,
    },
    /// Anything else malformed in the syntax of the file.
    Syntax(String),
    /// A vertex coordinate is NaN or infinite.
    NonFiniteCoordinate {
        /// The vertex.
        vertex: usize,
    },
    /// An element refers to a vertex that does not exist.
    IndexOutOfRange {
        /// The element, in words.
        element: String,
        /// The index given.
        index: i64,
        /// Vertices in the mesh.
        vertices: usize,
    },
    /// A declared count cannot fit in the file (hostile or corrupt header).
    CountTooLarge {
        /// The section.
        section: String,
        /// The count declared.
        count: u64,
        /// The most that fits.
        limit: u64,
    },
    /// The mesh has no tetrahedra.
    NoTetrahedra,
    /// A tetrahedron repeats a vertex.
    RepeatedVertex {
        /// The tetrahedron.
        tet: usize,
    },
    /// Two tetrahedra have the same four vertices.
    DuplicateTet {
        /// The tetrahedron.
        tet: usize,
        /// The first element with the same vertices.
        first: usize,
    },
    /// A tetrahedron has (near) zero volume.
    DegenerateTet {
        /// The tetrahedron.
        tet: usize,
        /// Its volume relative to a regular tet with its mean edge length.
        relative_volume: f64,
    },
    /// Some tetrahedra are positively and some negatively oriented.
    MixedOrientation {
        /// Positively oriented tets.
        positive: usize,
        /// Negatively oriented tets.
        negative: usize,
        /// The first negatively oriented tet.
        first_negative: usize,
    },
    /// A triangle is shared by more than two tetrahedra.
    NonManifoldFacet {
        /// The triangle's vertices.
        vertices: [usize; 3],
        /// Tetrahedra sharing it.
        tets: usize,
    },
    /// A boundary edge has other than two boundary triangles.
    NonManifoldEdge {
        /// The edge's vertices.
        vertices: [usize; 2],
        /// Boundary triangles at it.
        boundary_facets: usize,
    },
    /// The boundary triangles around a vertex form more than one fan.
    NonManifoldVertex {
        /// The vertex.
        vertex: usize,
        /// The fans.
        fans: usize,
    },
    /// The pipeline needs one connected solid.
    SeveralComponents {
        /// Connected components.
        components: usize,
        /// Tets per component.
        sizes: Vec<usize>,
    },
    /// A surface triangle repeats a corner or has (near) zero area.
    DegenerateTriangle {
        /// The triangle.
        triangle: usize,
        /// Its area relative to an equilateral triangle with its mean edge length.
        relative_area: f64,
    },
    /// Two surface triangles have the same three corners.
    DuplicateTriangle {
        /// The triangle.
        triangle: usize,
        /// The first element with the same vertices.
        first: usize,
    },
    /// The surface has a hole: an edge that only one triangle has.
    OpenSurface {
        /// The edge, as its two end points.
        edge: [[f64; 3]; 2],
        /// The triangle.
        triangle: usize,
        /// Edges with one triangle.
        open_edges: usize,
    },
    /// More than two surface triangles share an edge.
    NonManifoldSurfaceEdge {
        /// The edge, as its two end points.
        edge: [[f64; 3]; 2],
        /// Triangles sharing it.
        triangles: usize,
    },
    /// The surface triangles around a point fall into separate fans.
    NonManifoldSurfaceVertex {
        /// The point.
        position: [f64; 3],
        /// The fans.
        fans: usize,
    },
    /// The surface cannot be oriented (it is one-sided, like a Moebius strip).
    NonOrientable {
        /// The triangle.
        triangle: usize,
    },
    /// Two surface triangles cross each other.
    SelfIntersection {
        /// The two triangles.
        triangles: [usize; 2],
        /// The second triangle's line in the file, when known.
        second_line: Option<u64>,
    },
    /// The surface bounds several separate solids.
    SeveralShells {
        /// Shells found.
        shells: usize,
        /// A triangle of each shell.
        triangles: Vec<usize>,
    },
}

/// A point as `(x, y, z)` in messages.
fn point(p: &[f64; 3]) -> String {
    format!("({}, {}, {})", p[0], p[1], p[2])
}

/// A mesh error with its location. Element and vertex numbers in messages are
/// 1-based like the file formats users read, unless the format is 0-based (VTK).
#[derive(Debug, Clone, PartialEq)]
pub struct MeshError {
    /// The file (or upload name) the mesh came from.
    pub file: String,
    /// The 1-based line, when the problem sits on one line of a text file.
    pub line: Option<u64>,
    /// What is wrong.
    pub kind: MeshErrorKind,
}

impl MeshError {
    /// An error at a line of a file.
    pub fn at(file: &str, line: u64, kind: MeshErrorKind) -> Self {
        MeshError {
            file: file.to_string(),
            line: Some(line),
            kind,
        }
    }

    /// An error about a whole file or an element not tied to a line.
    pub fn in_file(file: &str, kind: MeshErrorKind) -> Self {
        MeshError {
            file: file.to_string(),
            line: None,
            kind,
        }
    }
}

impl fmt::Display for MeshError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}: {}", self.file, line, self.kind),
            None => write!(f, "{}: {}", self.file, self.kind),
        }
    }
}

impl std::error::Error for MeshError {}

impl fmt::Display for MeshErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use MeshErrorKind::*;
        match self {
            Io(e) => write!(f, "cannot read the file: {e}"),
            Empty => write!(f, "the file is empty"),
            NotAMesh(why) => write!(f, "not a mesh file: {why}"),
            Unsupported(what) => write!(f, "unsupported: {what}"),
            Truncated {
                section,
                expected,
                found,
            } => write!(
                f,
                "the file ends early: section {section} declares {expected} entries but has {found}"
            ),
            BadNumber { token } => write!(f, "expected a number, found {token:?}"),
            Syntax(what) => write!(f, "{what}"),
            NonFiniteCoordinate { vertex } => {
                write!(f, "vertex {} has a NaN or infinite coordinate", vertex + 1)
            }
            IndexOutOfRange {
                element,
                index,
                vertices,
            } => write!(
                f,
                "{element} refers to vertex {index}, but the mesh has {vertices} vertices"
            ),
            CountTooLarge {
                section,
                count,
                limit,
            } => write!(
                f,
                "section {section} declares {count} entries, more than the file could hold ({limit}); refusing to allocate"
            ),
            NoTetrahedra => write!(f, "the mesh has no tetrahedra"),
            RepeatedVertex { tet } => {
                write!(f, "tetrahedron {} uses the same vertex twice", tet + 1)
            }
            DuplicateTet { tet, first } => write!(
                f,
                "tetrahedron {} has the same four vertices as tetrahedron {}",
                tet + 1,
                first + 1
            ),
            DegenerateTet {
                tet,
                relative_volume,
            } => write!(
                f,
                "tetrahedron {} has (near) zero volume ({relative_volume:.3e} of a regular tetrahedron with its mean edge length)",
                tet + 1
            ),
            MixedOrientation {
                positive,
                negative,
                first_negative,
            } => write!(
                f,
                "tetrahedra have mixed orientation: {positive} positive, {negative} negative (first negative: tetrahedron {}); refusing to guess which is right",
                first_negative + 1
            ),
            NonManifoldFacet { vertices, tets } => write!(
                f,
                "triangle ({}, {}, {}) is shared by {tets} tetrahedra; at most two may share one",
                vertices[0] + 1,
                vertices[1] + 1,
                vertices[2] + 1
            ),
            NonManifoldEdge {
                vertices,
                boundary_facets,
            } => write!(
                f,
                "non-manifold boundary edge ({}, {}): {boundary_facets} boundary triangles meet there instead of 2",
                vertices[0] + 1,
                vertices[1] + 1
            ),
            NonManifoldVertex { vertex, fans } => write!(
                f,
                "non-manifold boundary vertex {}: the boundary around it falls into {fans} separate fans",
                vertex + 1
            ),
            SeveralComponents { components, sizes } => write!(
                f,
                "the mesh has {components} disconnected solids (tetrahedra per solid: {sizes:?}); the pipeline meshes one solid at a time, so split the file into one file per solid"
            ),
            DegenerateTriangle {
                triangle,
                relative_area,
            } => write!(
                f,
                "triangle {} has (near) zero area ({relative_area:.3e} of an equilateral triangle with its mean edge length) or repeats a corner",
                triangle + 1
            ),
            DuplicateTriangle { triangle, first } => write!(
                f,
                "triangle {} has the same three corners as triangle {}",
                triangle + 1,
                first + 1
            ),
            OpenSurface {
                edge,
                triangle,
                open_edges,
            } => write!(
                f,
                "the surface is not closed: the edge from {} to {} of triangle {} has no neighbouring triangle ({open_edges} such edges in all); close the holes in the CAD model",
                point(&edge[0]),
                point(&edge[1]),
                triangle + 1
            ),
            NonManifoldSurfaceEdge { edge, triangles } => write!(
                f,
                "non-manifold surface: {triangles} triangles share the edge from {} to {} (a closed surface has exactly 2)",
                point(&edge[0]),
                point(&edge[1])
            ),
            NonManifoldSurfaceVertex { position, fans } => write!(
                f,
                "non-manifold surface: the triangles around the point {} fall into {fans} separate fans (two parts touch there)",
                point(position)
            ),
            NonOrientable { triangle } => write!(
                f,
                "the surface cannot be oriented: going around it turns triangle {} over (it is one-sided)",
                triangle + 1
            ),
            SelfIntersection {
                triangles,
                second_line,
            } => {
                write!(
                    f,
                    "the surface intersects itself: triangles {} and {} cross",
                    triangles[0] + 1,
                    triangles[1] + 1
                )?;
                if let Some(l) = second_line {
                    write!(f, " (the second on line {l})")?;
                }
                Ok(())
            }
            SeveralShells { shells, triangles } => write!(
                f,
                "the surface bounds {shells} separate solids (triangles per solid: {triangles:?}); the pipeline meshes one solid at a time, so split the file into one file per solid"
            ),
        }
    }
}
