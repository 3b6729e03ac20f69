//! Small meshes built in code.

use polycube_mesh::{TetMesh, Vec3};

/// The unit cube as `k^3` cells, each cut into the six tets of its Kuhn
/// subdivision (around the cell's main diagonal), positively oriented.
/// Not split: many interior edges join two boundary vertices (see
/// `polycube_mesh::split_boundary_tets`).
pub fn kuhn_cube(k: usize) -> TetMesh {
    let id = |i: usize, j: usize, l: usize| i + (k + 1) * (j + (k + 1) * l);
    let mut positions = Vec::new();
    for l in 0..=k {
        for j in 0..=k {
            for i in 0..=k {
                positions.push(Vec3::new(i as f64, j as f64, l as f64) / k as f64);
            }
        }
    }
    let perms = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let mut tets = Vec::new();
    for l in 0..k {
        for j in 0..k {
            for i in 0..k {
                for p in perms {
                    let mut c = [i, j, l];
                    let mut tet = [id(c[0], c[1], c[2]), 0, 0, 0];
                    for (s, &axis) in p.iter().enumerate() {
                        c[axis] += 1;
                        tet[s + 1] = id(c[0], c[1], c[2]);
                    }
                    let [a, b, cc, d] = tet.map(|v| positions[v]);
                    if (b - a).cross(&(cc - a)).dot(&(d - a)) < 0.0 {
                        tet.swap(2, 3);
                    }
                    tets.push(tet);
                }
            }
        }
    }
    TetMesh::new(positions, tets).expect("a valid cube")
}
