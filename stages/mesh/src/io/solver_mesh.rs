//! The hex mesh as the solver formats see it: hexes, the boundary faces and
//! named sets of them (one per polycube patch, one per input facet
//! reference), and which sets each face is in.

use crate::hex_mesh::{BoundaryFace, HexMesh, NO_PATCH, patch_name};

/// A named set of boundary faces.
#[derive(Debug, Clone, PartialEq)]
pub struct FaceSet {
    /// The set's name, as a solver shows it (`patch_3_+x`, `ref_5`).
    pub name: String,
    /// Indices into [`SolverMesh::faces`], ascending.
    pub faces: Vec<usize>,
}

/// What the Gmsh and Abaqus writers write.
#[derive(Debug, Clone)]
pub struct SolverMesh<'a> {
    /// Vertex positions.
    pub positions: &'a [[f64; 3]],
    /// Hexahedra, Medit / VTK / Gmsh / Abaqus C3D8 vertex order.
    pub hexes: &'a [[usize; 8]],
    /// The boundary faces as (hex, local face of `HEX_FACES`).
    pub faces: Vec<(usize, u8)>,
    /// Named face sets.
    pub sets: Vec<FaceSet>,
    /// The name of the set of all hexes.
    pub solid: String,
}

impl<'a> SolverMesh<'a> {
    /// The mesh of `hex` (positions converted by the caller) with one set
    /// per polycube patch (`patch_3_+x`, ascending patch) and, when any face
    /// has an input reference, one per reference (`ref_5`, ascending).
    /// Faces of unknown patch go to a set `untagged`.
    pub fn of(hex: &'a HexMesh, positions: &'a [[f64; 3]]) -> Self {
        let boundary = hex.tagged_boundary();
        let faces = boundary.iter().map(|b| (b.hex, b.face)).collect();
        SolverMesh {
            positions,
            hexes: &hex.hexes,
            faces,
            sets: face_sets(&boundary),
            solid: "solid".into(),
        }
    }

    /// Checks indices and set members; the message says what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        let nv = self.positions.len();
        for (h, cell) in self.hexes.iter().enumerate() {
            if let Some(&v) = cell.iter().find(|&&v| v >= nv) {
                return Err(format!(
                    "hex {h} (0-based) uses vertex {v}, but there are {nv} positions"
                ));
            }
        }
        for &(h, k) in &self.faces {
            if h >= self.hexes.len() || k >= 6 {
                return Err(format!(
                    "boundary face ({h}, {k}) names no face of the {} hexes",
                    self.hexes.len()
                ));
            }
        }
        let mut names = std::collections::HashSet::new();
        for s in &self.sets {
            if s.name.is_empty() || s.name.contains(['"', '\n', ',']) || !names.insert(&s.name) {
                return Err(format!(
                    "face set name {:?} is empty, repeated or holds a quote, comma or newline",
                    s.name
                ));
            }
            if let Some(&f) = s.faces.iter().find(|&&f| f >= self.faces.len()) {
                return Err(format!(
                    "face set {:?} names face {f} of {}",
                    s.name,
                    self.faces.len()
                ));
            }
        }
        Ok(())
    }

    /// Per face, the indices of the sets it is in, ascending.
    pub fn memberships(&self) -> Vec<Vec<usize>> {
        let mut of = vec![Vec::new(); self.faces.len()];
        for (s, set) in self.sets.iter().enumerate() {
            for &f in &set.faces {
                of[f].push(s);
            }
        }
        of
    }

    /// The vertices of boundary face `i`, oriented outward.
    pub fn face_vertices(&self, i: usize) -> [usize; 4] {
        let (h, k) = self.faces[i];
        crate::hex_mesh::HEX_FACES[k as usize].map(|l| self.hexes[h][l])
    }
}

/// The patch sets, then the reference sets when any reference is set.
pub fn face_sets(boundary: &[BoundaryFace]) -> Vec<FaceSet> {
    let mut patches: std::collections::BTreeMap<(u32, u8), Vec<usize>> = Default::default();
    let mut refs: std::collections::BTreeMap<i64, Vec<usize>> = Default::default();
    for (i, b) in boundary.iter().enumerate() {
        let key = if b.patch == NO_PATCH {
            (NO_PATCH, b.label)
        } else {
            (b.patch, b.label)
        };
        patches.entry(key).or_default().push(i);
        refs.entry(b.reference).or_default().push(i);
    }
    let mut sets: Vec<FaceSet> = patches
        .into_iter()
        .map(|((patch, label), faces)| FaceSet {
            name: patch_name(patch, label),
            faces,
        })
        .collect();
    // Untagged faces of several labels would repeat the name: merge them.
    sets.sort_by_key(|s| s.name == "untagged");
    if let Some(first) = sets.iter().position(|s| s.name == "untagged") {
        let mut merged: Vec<usize> = sets[first..].iter().flat_map(|s| s.faces.clone()).collect();
        merged.sort_unstable();
        sets.truncate(first);
        sets.push(FaceSet {
            name: "untagged".into(),
            faces: merged,
        });
    }
    if refs.keys().any(|&r| r != 0) {
        sets.extend(refs.into_iter().map(|(r, faces)| FaceSet {
            name: format!("ref_{r}"),
            faces,
        }));
    }
    sets
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hex_mesh::NO_LABEL;

    #[test]
    fn patch_sets_then_reference_sets() {
        let face = |patch, label, reference| BoundaryFace {
            hex: 0,
            face: 0,
            patch,
            label,
            reference,
        };
        let sets = face_sets(&[
            face(1, 2, 0),
            face(0, 0, 0),
            face(1, 2, 0),
            face(NO_PATCH, NO_LABEL, 0),
            face(NO_PATCH, 0, 0),
        ]);
        let names: Vec<&str> = sets.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["patch_0_+x", "patch_1_+y", "untagged"]);
        assert_eq!(sets[1].faces, [0, 2]);
        assert_eq!(sets[2].faces, [3, 4]);
        let sets = face_sets(&[face(0, 0, 7), face(0, 0, 0)]);
        let names: Vec<&str> = sets.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["patch_0_+x", "ref_0", "ref_7"]);
    }
}
