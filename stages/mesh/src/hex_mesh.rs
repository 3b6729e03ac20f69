//! The all-hex mesh the pipeline produces, with what it knows of its
//! boundary: which polycube patch and which input facet reference each
//! boundary face lies on, so solver formats can name the faces loads go on.

use crate::geometry::Vec3;

/// The six faces of a hex in [`HexMesh`] order, each ordered so its normal
/// (right-hand rule) points out of a positively oriented hex. Face `k` is
/// Abaqus' face `S(k+1)` of a C3D8 element.
pub const HEX_FACES: [[usize; 4]; 6] = [
    [0, 3, 2, 1],
    [4, 5, 6, 7],
    [0, 1, 5, 4],
    [1, 2, 6, 5],
    [2, 3, 7, 6],
    [3, 0, 4, 7],
];

/// [`BoundaryFace::patch`] of a face whose patch is not known.
pub const NO_PATCH: u32 = u32::MAX;

/// [`BoundaryFace::label`] of a face whose axis label is not known.
pub const NO_LABEL: u8 = u8::MAX;

/// The axis label names, by label index (0..6).
pub const LABEL_NAMES: [&str; 6] = ["+x", "-x", "+y", "-y", "+z", "-z"];

/// One boundary face of a hex mesh and where it lies on the input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoundaryFace {
    /// The hex it belongs to.
    pub hex: usize,
    /// Its local face, an index into [`HEX_FACES`].
    pub face: u8,
    /// The polycube patch it lies on ([`NO_PATCH`] when unknown).
    pub patch: u32,
    /// The axis label of that patch, 0..6 for +x, -x, +y, -y, +z, -z
    /// ([`NO_LABEL`] when unknown).
    pub label: u8,
    /// The reference of the input facet under it (Medit triangle reference,
    /// Gmsh physical surface, STL solid, OBJ group), 0 when the input had none.
    pub reference: i64,
}

impl BoundaryFace {
    /// The set name of its patch, `patch_3_+x`, or `untagged` when unknown.
    pub fn patch_name(&self) -> String {
        patch_name(self.patch, self.label)
    }
}

/// The set name of a patch: `patch_{patch}_{label}`, `untagged` when unknown.
pub fn patch_name(patch: u32, label: u8) -> String {
    if patch == NO_PATCH {
        return "untagged".into();
    }
    match LABEL_NAMES.get(label as usize) {
        Some(l) => format!("patch_{patch}_{l}"),
        None => format!("patch_{patch}"),
    }
}

/// Hexahedra in the Medit / VTK vertex order: the bottom quad (0, 1, 2, 3)
/// counter-clockwise seen from above, then the top quad (4, 5, 6, 7) above it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HexMesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Hexahedra as vertex indices.
    pub hexes: Vec<[usize; 8]>,
    /// The boundary faces with their patch, label and reference, in the
    /// order of [`HexMesh::boundary_faces`]; empty when the mesh was made
    /// without that knowledge (a plugin, a file).
    pub boundary: Vec<BoundaryFace>,
}

impl HexMesh {
    /// A mesh without boundary knowledge.
    pub fn new(positions: Vec<Vec3>, hexes: Vec<[usize; 8]>) -> Self {
        HexMesh {
            positions,
            hexes,
            boundary: Vec::new(),
        }
    }

    /// The vertices of local face `face` of hex `hex`, oriented outward.
    pub fn face_vertices(&self, hex: usize, face: u8) -> [usize; 4] {
        HEX_FACES[face as usize].map(|l| self.hexes[hex][l])
    }

    /// The faces that belong to exactly one hex, as (hex, local face),
    /// ascending.
    pub fn boundary_faces(&self) -> Vec<(usize, u8)> {
        let mut faces: Vec<([usize; 4], usize)> = Vec::with_capacity(6 * self.hexes.len());
        for (h, cell) in self.hexes.iter().enumerate() {
            for (k, face) in HEX_FACES.iter().enumerate() {
                let mut key = face.map(|l| cell[l]);
                key.sort_unstable();
                faces.push((key, 6 * h + k));
            }
        }
        faces.sort_unstable();
        let mut out = Vec::new();
        let mut i = 0;
        while i < faces.len() {
            let mut j = i + 1;
            while j < faces.len() && faces[j].0 == faces[i].0 {
                j += 1;
            }
            if j - i == 1 {
                out.push((faces[i].1 / 6, (faces[i].1 % 6) as u8));
            }
            i = j;
        }
        out.sort_unstable();
        out
    }

    /// The boundary faces with what is known of them: [`HexMesh::boundary`]
    /// when it covers exactly the boundary, else every boundary face untagged.
    pub fn tagged_boundary(&self) -> Vec<BoundaryFace> {
        let faces = self.boundary_faces();
        let matches = self.boundary.len() == faces.len()
            && self
                .boundary
                .iter()
                .zip(&faces)
                .all(|(b, f)| (b.hex, b.face) == *f);
        if matches {
            return self.boundary.clone();
        }
        faces
            .into_iter()
            .map(|(hex, face)| BoundaryFace {
                hex,
                face,
                patch: NO_PATCH,
                label: NO_LABEL,
                reference: 0,
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_cubes_have_ten_boundary_faces_and_names() {
        let positions = (0..12)
            .map(|i| Vec3::new((i % 3) as f64, ((i / 3) % 2) as f64, (i / 6) as f64))
            .collect();
        // Vertex (x, y, z) is x + 3 y + 6 z.
        let hexes = vec![[0, 1, 4, 3, 6, 7, 10, 9], [1, 2, 5, 4, 7, 8, 11, 10]];
        let mut m = HexMesh::new(positions, hexes);
        let faces = m.boundary_faces();
        assert_eq!(faces.len(), 10);
        assert!(!faces.contains(&(0, 3)) && !faces.contains(&(1, 5)));
        assert_eq!(m.face_vertices(0, 1), [6, 7, 10, 9]);
        assert!(
            m.tagged_boundary()
                .iter()
                .all(|b| b.patch_name() == "untagged")
        );
        m.boundary = faces
            .iter()
            .map(|&(hex, face)| BoundaryFace {
                hex,
                face,
                patch: 3,
                label: 0,
                reference: 5,
            })
            .collect();
        assert_eq!(m.tagged_boundary()[4].patch_name(), "patch_3_+x");
        m.boundary.pop();
        assert_eq!(m.tagged_boundary()[9].patch, NO_PATCH);
    }
}
