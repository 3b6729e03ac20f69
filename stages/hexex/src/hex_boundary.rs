//! The boundary of a hex mesh and the checks of a valid one (issue 6, item 4):
//! every quad face shared by at most two hexes, and the boundary quads a
//! closed, consistently oriented 2-manifold (each boundary edge in exactly two
//! boundary quads, one fan of quads around each boundary vertex).

use polycube_mesh::{HexMesh, union_find::UnionFind};

pub use polycube_mesh::hex_mesh::HEX_FACES;

/// The boundary of a hex mesh with what the checks found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HexBoundary {
    /// Boundary quads (faces of exactly one hex), oriented outward.
    pub quads: Vec<[usize; 4]>,
    /// The most hexes sharing one quad face.
    pub max_face_sharing: usize,
    /// Quad faces shared by more than two hexes.
    pub overfull_faces: usize,
    /// Boundary edges not in exactly two boundary quads.
    pub nonmanifold_edges: usize,
    /// Boundary edges in two quads that run the same way (inconsistent orientation).
    pub misoriented_edges: usize,
    /// Boundary vertices around which the quads form more than one fan.
    pub nonmanifold_vertices: usize,
    /// Connected components of the boundary surface.
    pub components: usize,
    /// V - E + F of the boundary surface (2 per sphere, 0 per torus).
    pub euler_characteristic: i64,
}

impl HexBoundary {
    /// Every face shared by at most two hexes and the boundary a closed,
    /// consistently oriented 2-manifold. An empty mesh is not.
    pub fn closed_manifold(&self) -> bool {
        !self.quads.is_empty()
            && self.overfull_faces == 0
            && self.nonmanifold_edges == 0
            && self.misoriented_edges == 0
            && self.nonmanifold_vertices == 0
    }
}

fn sorted4(mut q: [usize; 4]) -> [usize; 4] {
    q.sort_unstable();
    q
}

/// Finds the boundary quads of `hex` and checks them.
pub fn hex_boundary(hex: &HexMesh) -> HexBoundary {
    let mut faces: Vec<([usize; 4], usize)> = Vec::with_capacity(6 * hex.hexes.len());
    for (h, cell) in hex.hexes.iter().enumerate() {
        for (k, face) in HEX_FACES.iter().enumerate() {
            faces.push((sorted4(face.map(|l| cell[l])), 6 * h + k));
        }
    }
    faces.sort_unstable();
    let mut out = HexBoundary::default();
    let mut i = 0;
    while i < faces.len() {
        let mut j = i + 1;
        while j < faces.len() && faces[j].0 == faces[i].0 {
            j += 1;
        }
        out.max_face_sharing = out.max_face_sharing.max(j - i);
        if j - i > 2 {
            out.overfull_faces += 1;
        } else if j - i == 1 {
            let (h, k) = (faces[i].1 / 6, faces[i].1 % 6);
            out.quads.push(HEX_FACES[k].map(|l| hex.hexes[h][l]));
        }
        i = j;
    }

    // Directed boundary edges (a, b, quad, corner of a), grouped by undirected edge.
    let mut edges: Vec<([usize; 2], bool, usize)> = Vec::with_capacity(4 * out.quads.len());
    for (q, quad) in out.quads.iter().enumerate() {
        for c in 0..4 {
            let (a, b) = (quad[c], quad[(c + 1) % 4]);
            edges.push(([a.min(b), a.max(b)], a < b, q));
        }
    }
    edges.sort_unstable();
    let corner = |q: usize, v: usize, quads: &[[usize; 4]]| {
        4 * q + quads[q].iter().position(|&w| w == v).unwrap_or(0)
    };
    let mut fans = UnionFind::new(4 * out.quads.len());
    let mut quad_components = UnionFind::new(out.quads.len());
    let mut edge_count = 0i64;
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j].0 == edges[i].0 {
            j += 1;
        }
        edge_count += 1;
        if j - i != 2 {
            out.nonmanifold_edges += 1;
        } else {
            let (e0, e1) = (edges[i], edges[i + 1]);
            if e0.1 == e1.1 {
                out.misoriented_edges += 1;
            }
            for v in e0.0 {
                fans.union(corner(e0.2, v, &out.quads), corner(e1.2, v, &out.quads));
            }
            quad_components.union(e0.2, e1.2);
        }
        i = j;
    }

    let mut roots: Vec<(usize, usize)> = Vec::with_capacity(4 * out.quads.len());
    for (q, quad) in out.quads.iter().enumerate() {
        for (c, &v) in quad.iter().enumerate() {
            roots.push((v, fans.find(4 * q + c)));
        }
    }
    roots.sort_unstable();
    roots.dedup();
    let mut vertex_count = 0i64;
    let mut k = 0;
    while k < roots.len() {
        let mut l = k + 1;
        while l < roots.len() && roots[l].0 == roots[k].0 {
            l += 1;
        }
        vertex_count += 1;
        if l - k > 1 {
            out.nonmanifold_vertices += 1;
        }
        k = l;
    }
    out.components = quad_components.labels().1;
    out.euler_characteristic = vertex_count - edge_count + out.quads.len() as i64;
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use polycube_mesh::Vec3;

    /// A row of `n` unit cubes along x.
    fn row(n: usize) -> HexMesh {
        let mut positions = Vec::new();
        for i in 0..=n {
            for (y, z) in [(0., 0.), (1., 0.), (1., 1.), (0., 1.)] {
                positions.push(Vec3::new(i as f64, y, z));
            }
        }
        // Per slab i: vertices 4i + {0: (y0,z0), 1: (y1,z0), 2: (y1,z1), 3: (y0,z1)}.
        let hexes = (0..n)
            .map(|i| {
                let (a, b) = (4 * i, 4 * i + 4);
                [a, b, b + 1, a + 1, a + 3, b + 3, b + 2, a + 2]
            })
            .collect();
        HexMesh::new(positions, hexes)
    }

    #[test]
    fn faces_point_outward() {
        let cube = row(1);
        let p = &cube.positions;
        let h = cube.hexes[0];
        let centre: Vec3 = h.iter().map(|&v| p[v]).sum::<Vec3>() / 8.0;
        for face in HEX_FACES {
            let [a, b, c, _] = face.map(|l| p[h[l]]);
            assert!((b - a).cross(&(c - b)).dot(&(a - centre)) > 0.0);
        }
    }

    #[test]
    fn a_row_of_cubes_is_a_closed_sphere() {
        let b = hex_boundary(&row(3));
        assert_eq!(b.quads.len(), 14);
        assert_eq!(b.max_face_sharing, 2);
        assert_eq!((b.components, b.euler_characteristic), (1, 2));
        assert!(b.closed_manifold(), "{b:?}");
    }

    #[test]
    fn a_repeated_hex_and_an_edge_touching_pair_are_caught() {
        let mut m = row(1);
        m.hexes.push(m.hexes[0]);
        m.hexes.push(m.hexes[0]);
        let b = hex_boundary(&m);
        assert_eq!((b.overfull_faces, b.max_face_sharing), (6, 3));
        assert!(!b.closed_manifold());

        // Two cubes sharing only the edge x = 1, z = 1 of the first.
        let mut m = row(1);
        let base = m.positions.len();
        for (x, z) in [(1., 1.), (2., 1.), (2., 2.), (1., 2.)] {
            for y in [0., 1.] {
                m.positions.push(Vec3::new(x, y, z));
            }
        }
        // New vertex (x, y, z) at base + 2 * i + y for the i-th (x, z) pair;
        // reuse the first cube's edge vertices at x = 1, z = 1.
        let v = |i: usize, y: usize| if i == 0 { [7, 6][y] } else { base + 2 * i + y };
        m.hexes.push([
            v(0, 0),
            v(1, 0),
            v(1, 1),
            v(0, 1),
            v(3, 0),
            v(2, 0),
            v(2, 1),
            v(3, 1),
        ]);
        let b = hex_boundary(&m);
        assert_eq!(b.overfull_faces, 0);
        assert_eq!(b.nonmanifold_edges, 1);
        assert!(!b.closed_manifold());
    }
}
