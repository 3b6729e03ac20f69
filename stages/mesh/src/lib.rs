//! Tetrahedral and hexahedral meshes for the polycube pipeline.
//!
//! - [`RawMesh`]: a mesh as a file describes it; [`io`] reads and writes files.
//! - [`TetMesh`]: a validated, positively oriented tet mesh ([`TetMesh::from_raw`]).
//! - [`SurfaceMesh`]: a validated closed surface to tetrahedralize ([`SurfaceMesh::from_raw`]).
//! - [`Connectivity`]: facets, tet adjacency, edges, boundary facets with normals.
//! - [`topology`]: components, boundary components, Euler characteristic, genus.
//! - [`split`]: the preprocessing of Sec. 3, at most one boundary facet per tet.
//! - [`chords`]: beyond Sec. 3, no interior edge or facet with only boundary vertices.
//! - [`dihedral`]: dihedral angles at boundary edges.
//! - [`quality`]: Verdict element quality (scaled Jacobian, shape, stretch).

pub mod chords;
pub mod connectivity;
pub mod dihedral;
pub mod error;
pub mod geometry;
pub mod hex_mesh;
pub mod io;
pub mod prepare;
pub mod quality;
pub mod raw;
pub mod self_intersection;
pub mod split;
pub mod surface;
pub mod tet_mesh;
pub mod topology;
pub mod union_find;

pub use chords::split_chords;
pub use connectivity::{BoundaryFacet, Connectivity, Csr, NONE};
pub use error::{MeshError, MeshErrorKind};
pub use geometry::Vec3;
pub use hex_mesh::HexMesh;
pub use prepare::PreparedMesh;
pub use raw::RawMesh;
pub use split::{SplitMesh, split_boundary_tets};
pub use surface::SurfaceMesh;
pub use tet_mesh::{TetMesh, Validated};
pub use topology::{BoundaryComponent, Topology};
