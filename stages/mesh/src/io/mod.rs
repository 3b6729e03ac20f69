//! Reading and writing mesh files.
//!
//! # Reading
//!
//! [`read_path`] and [`read_bytes`] return a [`RawMesh`] (0-based indices,
//! unvalidated geometry). The format is recognised from the content when it has
//! a signature, otherwise from the extension:
//!
//! | format | extension | read |
//! |---|---|---|
//! | Medit ASCII | `.mesh` | `Vertices`, `Triangles`, `Tetrahedra`, `Hexahedra`; other sections skipped; `.meshb` refused |
//! | VTK legacy | `.vtk` | `UNSTRUCTURED_GRID`, ASCII and BINARY, classic and 5.1 cell layouts |
//! | VTK XML | `.vtu` | `UnstructuredGrid`, ascii and inline base64 binary; appended or compressed data refused |
//! | Gmsh | `.msh` | ASCII 4.1 and 2.x; binary and 4.0 refused |
//! | STL | `.stl` | ASCII and binary surfaces; vertices welded; solid k gives reference k |
//! | Wavefront | `.obj` | `v` and `f` (polygons as fans); group k gives reference k |
//! | PLY | `.ply` | ASCII and binary surfaces (`vertex` x y z, `face` vertex_indices) |
//! | OFF | `.off` | `OFF`, `COFF`, `NOFF`, `CNOFF` surfaces |
//!
//! A surface file gives a [`RawMesh`] with triangles and no tetrahedra
//! ([`RawMesh::is_surface`]); [`crate::SurfaceMesh::from_raw`] validates it.
//! Cells other than tetrahedra, hexahedra and triangles are skipped. Every
//! problem is a [`MeshError`] naming the file and, for text, the 1-based line;
//! no input makes a reader panic or allocate more than the file could describe.
//!
//! # Writing
//!
//! A [`MeshOutput`] (tets or hexes, optional boundary facets, per-cell and
//! per-facet data) is written by [`write_medit`], [`write_vtk`] (legacy ASCII,
//! for ParaView), [`write_vtu`], or [`write_path`] by extension. A hex mesh
//! for a solver, with named boundary face sets ([`SolverMesh`]), is written
//! by [`write_msh`] (Gmsh 4.1, ASCII or binary, physical groups) and
//! [`write_inp`] (Abaqus, element sets, node sets and element surfaces).

mod gmsh;
mod inp_write;
mod lexer;
mod medit;
mod msh_write;
mod obj;
mod off;
mod ply;
mod solver_mesh;
mod stl;
mod vtk;
mod vtu;
mod write;

use std::path::Path;

pub use inp_write::write_inp;
pub use msh_write::write_msh;
pub use solver_mesh::{FaceSet, SolverMesh, face_sets};
pub use write::{
    Cells, DataArray, DataValues, Facets, MeshOutput, write_medit, write_path, write_vtk, write_vtu,
};

use crate::{MeshError, MeshErrorKind, RawMesh};

/// A file format the readers understand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Medit / INRIA `.mesh`, ASCII.
    Medit,
    /// VTK legacy `.vtk`.
    Vtk,
    /// VTK XML unstructured grid `.vtu`.
    Vtu,
    /// Gmsh `.msh`.
    Gmsh,
    /// STL `.stl`, ASCII or binary (a surface).
    Stl,
    /// Wavefront `.obj` (a surface).
    Obj,
    /// PLY `.ply`, ASCII or binary (a surface).
    Ply,
    /// OFF `.off` (a surface).
    Off,
}

impl Format {
    /// The format a file name's extension (case-insensitive) stands for.
    pub fn from_name(name: &str) -> Option<Format> {
        let ext = Path::new(name).extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "mesh" | "meshb" => Some(Format::Medit),
            "vtk" => Some(Format::Vtk),
            "vtu" => Some(Format::Vtu),
            "msh" => Some(Format::Gmsh),
            "stl" => Some(Format::Stl),
            "obj" => Some(Format::Obj),
            "ply" => Some(Format::Ply),
            "off" => Some(Format::Off),
            _ => None,
        }
    }

    /// The format the content announces: a VTK or Gmsh header, a `<VTKFile>`
    /// element, the `ply` or `OFF` magic, a Medit keyword (or binary Medit
    /// magic) as the first token, an STL (`solid`, or a binary STL's exact
    /// size), or a statement only OBJ uses.
    pub fn sniff(bytes: &[u8]) -> Option<Format> {
        if vtk::sniff(bytes) {
            Some(Format::Vtk)
        } else if gmsh::sniff(bytes) {
            Some(Format::Gmsh)
        } else if vtu::sniff(bytes) {
            Some(Format::Vtu)
        } else if ply::sniff(bytes) {
            Some(Format::Ply)
        } else if off::sniff(bytes) {
            Some(Format::Off)
        } else if stl::is_binary(bytes) {
            // Before Medit: a binary header may hold anything, its size may not.
            Some(Format::Stl)
        } else if medit::is_meshb(bytes) || medit::sniff(bytes) {
            Some(Format::Medit)
        } else if stl::sniff(bytes) {
            Some(Format::Stl)
        } else if obj::sniff(bytes) {
            Some(Format::Obj)
        } else {
            None
        }
    }

    /// Whether files of this format hold a surface to tetrahedralize rather
    /// than a tet mesh.
    pub fn is_surface(self) -> bool {
        matches!(self, Format::Stl | Format::Obj | Format::Ply | Format::Off)
    }
}

/// Reads a mesh file; errors name the path as given.
pub fn read_path(path: &Path) -> Result<RawMesh, MeshError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path)
        .map_err(|e| MeshError::in_file(&name, MeshErrorKind::Io(e.to_string())))?;
    read_bytes(&name, &bytes)
}

/// Reads a mesh held in memory (an upload); `name` is used for the format
/// when the content does not tell, and in errors and [`RawMesh::source`].
pub fn read_bytes(name: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    // A UTF-8 byte order mark would hide the first keyword; it holds no newline,
    // so line numbers are unaffected.
    let bytes = bytes.strip_prefix("\u{feff}".as_bytes()).unwrap_or(bytes);
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(MeshError::in_file(name, MeshErrorKind::Empty));
    }
    match Format::sniff(bytes).or_else(|| Format::from_name(name)) {
        Some(format) => read_format(format, name, bytes),
        None => {
            let why = "expected a Medit .mesh, VTK .vtk or .vtu, or Gmsh .msh tet mesh, \
                       or an STL, OBJ, PLY or OFF surface, \
                       but neither the content nor the file name says which"
                .to_string();
            Err(MeshError::in_file(name, MeshErrorKind::NotAMesh(why)))
        }
    }
}

/// Reads `bytes` as `format`, without guessing.
pub fn read_format(format: Format, name: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    match format {
        Format::Medit => medit::read(name, bytes),
        Format::Vtk => vtk::read(name, bytes),
        Format::Vtu => vtu::read(name, bytes),
        Format::Gmsh => gmsh::read(name, bytes),
        Format::Stl => stl::read(name, bytes),
        Format::Obj => obj::read(name, bytes),
        Format::Ply => ply::read(name, bytes),
        Format::Off => off::read(name, bytes),
    }
}

#[cfg(test)]
#[path = "tests.rs"]
mod tests;

#[cfg(test)]
#[path = "solver_write_tests.rs"]
mod solver_write_tests;
