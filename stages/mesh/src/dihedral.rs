//! Dihedral angles of the solid at its boundary edges.

use std::f64::consts::PI;

use crate::connectivity::NONE;
use crate::tet_mesh::TetMesh;

/// The interior dihedral angle (inside the solid, in radians, in (0, 2 pi))
/// at each boundary edge, or NaN for edges off the boundary.
///
/// pi - theta at convex edges and pi + theta at concave ones, theta being the
/// angle between the two outward normals.
pub fn boundary_dihedral_angles(mesh: &TetMesh) -> Vec<f64> {
    let conn = mesh.conn();
    let p = mesh.positions();
    let mut angles = vec![f64::NAN; conn.edges.len()];
    for (e, &[u, v]) in conn.edges.iter().enumerate() {
        if !conn.edge_on_boundary[e] {
            continue;
        }
        let mut facets = conn.edge_boundary_facets(e);
        let (Some(a), Some(b)) = (facets.next(), facets.next()) else {
            continue;
        };
        let (fa, fb) = (&conn.boundary[a], &conn.boundary[b]);
        let theta = fa.normal.dot(&fb.normal).clamp(-1.0, 1.0).acos();
        let apex = fb
            .vertices
            .iter()
            .copied()
            .find(|&w| w != u && w != v)
            .unwrap_or(NONE);
        let convex = apex == NONE || (p[apex] - p[u]).dot(&fa.normal) <= 0.0;
        angles[e] = if convex { PI - theta } else { PI + theta };
    }
    angles
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raw::RawMesh;

    #[test]
    fn cube_edges_are_right_angles_and_face_diagonals_flat() {
        let mesh = TetMesh::from_raw(&RawMesh::unit_cube()).unwrap().mesh;
        let angles = boundary_dihedral_angles(&mesh);
        let (mut right, mut flat) = (0, 0);
        for a in angles.iter().filter(|a| !a.is_nan()) {
            if (a - PI / 2.0).abs() < 1e-12 {
                right += 1;
            } else if (a - PI).abs() < 1e-12 {
                flat += 1;
            }
        }
        assert_eq!((right, flat), (12, 6));
    }
}
