//! The validated tetrahedral mesh every stage works on.

use std::collections::HashMap;

use crate::connectivity::{Connectivity, NONE};
use crate::error::{MeshError, MeshErrorKind};
use crate::geometry::{Vec3, mean_edge_length, regular_tet_volume, signed_volume};
use crate::raw::RawMesh;
use crate::union_find::UnionFind;

/// Tets whose volume is below this fraction of a regular tet with the same
/// mean edge length are refused as degenerate. Far above the determinant's
/// rounding error (about 1e-15 relative), far below any usable sliver (1e-4).
pub const DEGENERATE_RELATIVE_VOLUME: f64 = 1e-10;

/// A tetrahedral mesh with f64 positions and positively oriented tets, whose
/// boundary is a closed 2-manifold; connectivity is built once on construction.
#[derive(Debug, Clone, PartialEq)]
pub struct TetMesh {
    positions: Vec<Vec3>,
    tets: Vec<[usize; 4]>,
    conn: Connectivity,
}

/// A mesh read from a file, with what validation changed on the way.
#[derive(Debug, Clone)]
pub struct Validated {
    /// The mesh.
    pub mesh: TetMesh,
    /// Things the user should know, such as "all tets were flipped".
    pub warnings: Vec<String>,
}

impl TetMesh {
    /// Builds a mesh from positively oriented tets, checking that facets are
    /// shared by at most two tets and that the boundary is a manifold.
    pub fn new(positions: Vec<Vec3>, tets: Vec<[usize; 4]>) -> Result<Self, MeshErrorKind> {
        let conn = Connectivity::build(&positions, &tets).map_err(|e| {
            MeshErrorKind::NonManifoldFacet {
                vertices: e.vertices,
                tets: e.tets,
            }
        })?;
        check_manifold_boundary(&conn, positions.len())?;
        Ok(TetMesh {
            positions,
            tets,
            conn,
        })
    }

    /// Validates a mesh as read from a file. Refuses non-finite coordinates,
    /// out-of-range indices, repeated vertices, duplicate and degenerate tets,
    /// mixed orientation and non-manifold facets, edges and vertices; flips a
    /// mesh whose tets are all negatively oriented, with a warning.
    pub fn from_raw(raw: &RawMesh) -> Result<Validated, MeshError> {
        let file = raw.source.as_str();
        let at = |tet: usize, kind: MeshErrorKind| match raw.tet_line(tet) {
            Some(line) => MeshError::at(file, line, kind),
            None => MeshError::in_file(file, kind),
        };
        if raw.tets.is_empty() {
            return Err(MeshError::in_file(file, MeshErrorKind::NoTetrahedra));
        }
        if let Some(v) = raw
            .positions
            .iter()
            .position(|p| p.iter().any(|x| !x.is_finite()))
        {
            return Err(MeshError::in_file(
                file,
                MeshErrorKind::NonFiniteCoordinate { vertex: v },
            ));
        }
        let n = raw.positions.len();
        for (t, tet) in raw.tets.iter().enumerate() {
            if let Some(&v) = tet.iter().find(|&&v| v >= n) {
                let kind = MeshErrorKind::IndexOutOfRange {
                    element: format!("tetrahedron {}", t + 1),
                    index: v as i64 + 1,
                    vertices: n,
                };
                return Err(at(t, kind));
            }
            let mut s = *tet;
            s.sort_unstable();
            if s.windows(2).any(|w| w[0] == w[1]) {
                return Err(at(t, MeshErrorKind::RepeatedVertex { tet: t }));
            }
        }
        let mut seen: HashMap<[usize; 4], usize> = HashMap::with_capacity(raw.tets.len());
        for (t, tet) in raw.tets.iter().enumerate() {
            let mut key = *tet;
            key.sort_unstable();
            if let Some(&first) = seen.get(&key) {
                return Err(at(t, MeshErrorKind::DuplicateTet { tet: t, first }));
            }
            seen.insert(key, t);
        }

        let positions: Vec<Vec3> = raw
            .positions
            .iter()
            .map(|p| Vec3::new(p[0], p[1], p[2]))
            .collect();
        let (mut positive, mut negative, mut first_negative) = (0, 0, NONE);
        for (t, tet) in raw.tets.iter().enumerate() {
            let p = tet.map(|v| &positions[v]);
            let volume = signed_volume(p[0], p[1], p[2], p[3]);
            let relative_volume = volume.abs() / regular_tet_volume(mean_edge_length(p));
            if !(relative_volume >= DEGENERATE_RELATIVE_VOLUME) {
                return Err(at(
                    t,
                    MeshErrorKind::DegenerateTet {
                        tet: t,
                        relative_volume,
                    },
                ));
            }
            if volume > 0.0 {
                positive += 1;
            } else {
                negative += 1;
                if first_negative == NONE {
                    first_negative = t;
                }
            }
        }
        let mut warnings = Vec::new();
        let mut tets = raw.tets.clone();
        if positive > 0 && negative > 0 {
            let kind = MeshErrorKind::MixedOrientation {
                positive,
                negative,
                first_negative,
            };
            return Err(at(first_negative, kind));
        }
        if negative > 0 {
            for tet in &mut tets {
                tet.swap(2, 3);
            }
            warnings.push(format!(
                "all {negative} tetrahedra were negatively oriented; flipped every one"
            ));
        }
        let mesh = TetMesh::new(positions, tets).map_err(|kind| MeshError::in_file(file, kind))?;
        Ok(Validated { mesh, warnings })
    }

    /// Vertex positions.
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Tets as vertex indices, positively oriented.
    pub fn tets(&self) -> &[[usize; 4]] {
        &self.tets
    }

    /// Facets, adjacency, edges and boundary.
    pub fn conn(&self) -> &Connectivity {
        &self.conn
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of tets.
    pub fn tet_count(&self) -> usize {
        self.tets.len()
    }

    /// The four corner positions of tet `t`.
    pub fn tet_points(&self, t: usize) -> [Vec3; 4] {
        self.tets[t].map(|v| self.positions[v])
    }

    /// The (positive) volume of tet `t`.
    pub fn tet_volume(&self, t: usize) -> f64 {
        let p = self.tet_points(t);
        signed_volume(&p[0], &p[1], &p[2], &p[3])
    }

    /// The total volume.
    pub fn volume(&self) -> f64 {
        (0..self.tets.len()).map(|t| self.tet_volume(t)).sum()
    }

    /// Positions as plain arrays, for writers and the wire.
    pub fn position_arrays(&self) -> Vec<[f64; 3]> {
        self.positions.iter().map(|p| [p.x, p.y, p.z]).collect()
    }

    /// Boundary facets as vertex triples, oriented outward.
    pub fn boundary_triangles(&self) -> Vec<[usize; 3]> {
        self.conn.boundary.iter().map(|b| b.vertices).collect()
    }
}

/// Every boundary edge must have exactly two boundary facets, and the
/// boundary facets around every vertex must form a single fan.
fn check_manifold_boundary(conn: &Connectivity, vertices: usize) -> Result<(), MeshErrorKind> {
    // Union corners (vertex, boundary facet) across boundary edges: each
    // vertex's corners then fall into one class per fan.
    let mut uf = UnionFind::new(3 * conn.boundary.len());
    let corner = |b: usize, v: usize, conn: &Connectivity| {
        3 * b
            + conn.boundary[b]
                .vertices
                .iter()
                .position(|&x| x == v)
                .expect("vertex of facet")
    };
    for (e, &[u, v]) in conn.edges.iter().enumerate() {
        if !conn.edge_on_boundary[e] {
            continue;
        }
        let facets: Vec<usize> = conn.edge_boundary_facets(e).collect();
        if facets.len() != 2 {
            return Err(MeshErrorKind::NonManifoldEdge {
                vertices: [u, v],
                boundary_facets: facets.len(),
            });
        }
        for w in [u, v] {
            uf.union(corner(facets[0], w, conn), corner(facets[1], w, conn));
        }
    }
    let mut fan_roots: Vec<Vec<usize>> = vec![Vec::new(); vertices];
    for (b, facet) in conn.boundary.iter().enumerate() {
        for (k, &v) in facet.vertices.iter().enumerate() {
            let root = uf.find(3 * b + k);
            if !fan_roots[v].contains(&root) {
                fan_roots[v].push(root);
            }
        }
    }
    if let Some(v) = fan_roots.iter().position(|r| r.len() > 1) {
        return Err(MeshErrorKind::NonManifoldVertex {
            vertex: v,
            fans: fan_roots[v].len(),
        });
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn the_cube_validates_with_twelve_boundary_facets() {
        let v = TetMesh::from_raw(&RawMesh::unit_cube()).unwrap();
        assert!(v.warnings.is_empty());
        assert_eq!(v.mesh.conn().boundary.len(), 12);
        assert!((v.mesh.volume() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn all_flipped_is_flipped_with_a_warning() {
        let mut raw = RawMesh::unit_cube();
        for t in &mut raw.tets {
            t.swap(0, 1);
        }
        let v = TetMesh::from_raw(&raw).unwrap();
        assert_eq!(v.warnings.len(), 1);
        assert!((v.mesh.volume() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn mixed_orientation_is_refused() {
        let mut raw = RawMesh::unit_cube();
        raw.tets[2].swap(0, 1);
        let e = TetMesh::from_raw(&raw).unwrap_err();
        assert_eq!(
            e.kind,
            MeshErrorKind::MixedOrientation {
                positive: 5,
                negative: 1,
                first_negative: 2
            }
        );
    }

    #[test]
    fn degenerate_duplicate_and_repeated_are_refused() {
        let mut raw = RawMesh::unit_cube();
        raw.tets.push([0, 1, 2, 3]);
        assert!(matches!(
            TetMesh::from_raw(&raw).unwrap_err().kind,
            MeshErrorKind::DegenerateTet { tet: 6, .. }
        ));
        let mut raw = RawMesh::unit_cube();
        raw.tets.push([7, 3, 1, 0]);
        assert_eq!(
            TetMesh::from_raw(&raw).unwrap_err().kind,
            MeshErrorKind::DuplicateTet { tet: 6, first: 0 }
        );
        let mut raw = RawMesh::unit_cube();
        raw.tets[1] = [0, 3, 3, 7];
        assert_eq!(
            TetMesh::from_raw(&raw).unwrap_err().kind,
            MeshErrorKind::RepeatedVertex { tet: 1 }
        );
    }

    #[test]
    fn nan_and_out_of_range_are_refused() {
        let mut raw = RawMesh::unit_cube();
        raw.positions[4][1] = f64::NAN;
        assert_eq!(
            TetMesh::from_raw(&raw).unwrap_err().kind,
            MeshErrorKind::NonFiniteCoordinate { vertex: 4 }
        );
        let mut raw = RawMesh::unit_cube();
        raw.tets[5][3] = 8;
        assert!(matches!(
            TetMesh::from_raw(&raw).unwrap_err().kind,
            MeshErrorKind::IndexOutOfRange { index: 9, .. }
        ));
    }

    #[test]
    fn bowtie_vertex_and_edge_are_refused() {
        let p = |x: f64, y: f64, z: f64| [x, y, z];
        let vertex = RawMesh {
            source: "v".into(),
            positions: vec![
                p(0., 0., 0.),
                p(1., 0., 0.),
                p(0., 1., 0.),
                p(0., 0., 1.),
                p(-1., 0., 0.),
                p(0., -1., 0.),
                p(0., 0., -1.),
            ],
            tets: vec![[0, 1, 2, 3], [0, 4, 6, 5]],
            ..Default::default()
        };
        assert!(matches!(
            TetMesh::from_raw(&vertex).unwrap_err().kind,
            MeshErrorKind::NonManifoldVertex { vertex: 0, fans: 2 }
        ));
        let edge = RawMesh {
            source: "e".into(),
            positions: vec![
                p(0., 0., 0.),
                p(0., 0., 1.),
                p(1., 0., 0.),
                p(0., 1., 0.),
                p(-1., 0., 0.),
                p(0., -1., 0.),
            ],
            tets: vec![[0, 2, 3, 1], [0, 4, 5, 1]],
            ..Default::default()
        };
        assert!(matches!(
            TetMesh::from_raw(&edge).unwrap_err().kind,
            MeshErrorKind::NonManifoldEdge {
                vertices: [0, 1],
                boundary_facets: 4
            }
        ));
    }
}
