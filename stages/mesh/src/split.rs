//! Preprocessing of Sec. 3: every tet gets at most one boundary facet.
//!
//! A tet with two or more boundary facets is split 1-to-4 at its centroid:
//! sub-tet k replaces corner k by the centroid, so it keeps the original face
//! k and gains three interior faces. Faces shared with neighbours are
//! untouched, so the mesh stays conforming and orientation stays positive.

use crate::geometry::Vec3;
use crate::tet_mesh::TetMesh;

/// The mesh after splitting, with the way back to the input.
#[derive(Debug, Clone, PartialEq)]
pub struct SplitMesh {
    /// The split mesh: input vertices keep their indices, centroids follow.
    pub mesh: TetMesh,
    /// The input tet each tet of `mesh` came from.
    pub tet_origin: Vec<usize>,
    /// How many input tets were split.
    pub split_tets: usize,
    /// How many interior edges joining two boundary vertices were split
    /// ([`crate::chords`]); 0 straight after [`split_boundary_tets`].
    pub split_edges: usize,
    /// How many interior facets with three boundary corners were split
    /// ([`crate::chords`]); 0 straight after [`split_boundary_tets`].
    pub split_facets: usize,
}

/// Splits every tet with more than one boundary facet.
pub fn split_boundary_tets(input: &TetMesh) -> SplitMesh {
    let conn = input.conn();
    let mut positions: Vec<Vec3> = input.positions().to_vec();
    let mut tets = Vec::with_capacity(input.tet_count());
    let mut tet_origin = Vec::with_capacity(input.tet_count());
    let mut split_tets = 0;
    for (t, tet) in input.tets().iter().enumerate() {
        let boundary_faces = conn.tet_facets[t]
            .iter()
            .filter(|&&f| conn.is_boundary_facet(f))
            .count();
        if boundary_faces <= 1 {
            tets.push(*tet);
            tet_origin.push(t);
            continue;
        }
        split_tets += 1;
        let centroid = positions.len();
        positions.push(input.tet_points(t).iter().sum::<Vec3>() / 4.0);
        for k in 0..4 {
            let mut sub = *tet;
            sub[k] = centroid;
            tets.push(sub);
            tet_origin.push(t);
        }
    }
    let mesh = TetMesh::new(positions, tets).expect("splitting keeps a valid mesh valid");
    SplitMesh {
        mesh,
        tet_origin,
        split_tets,
        split_edges: 0,
        split_facets: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raw::RawMesh;

    #[test]
    fn every_tet_ends_with_at_most_one_boundary_facet() {
        let input = TetMesh::from_raw(&RawMesh::unit_cube()).unwrap().mesh;
        let split = split_boundary_tets(&input);
        // Each of the six tets around the diagonal has two boundary facets.
        assert_eq!(split.split_tets, 6);
        assert_eq!(split.mesh.tet_count(), 24);
        let conn = split.mesh.conn();
        for t in 0..split.mesh.tet_count() {
            let n = conn.tet_facets[t]
                .iter()
                .filter(|&&f| conn.is_boundary_facet(f))
                .count();
            assert!(n <= 1);
            assert!(split.mesh.tet_volume(t) > 0.0);
        }
        assert_eq!(conn.boundary.len(), 12);
        assert!((split.mesh.volume() - 1.0).abs() < 1e-12);
        assert_eq!(split.tet_origin[0], 0);
        assert_eq!(split.tet_origin[23], 5);
    }
}
