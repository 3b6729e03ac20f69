//! Small hand-made hex meshes for the unit tests.

use polycube_mesh::{HexMesh, Vec3};

/// A block of `dims` unit cubes scaled by `spacing`, positively oriented.
pub fn grid(dims: [usize; 3], spacing: f64) -> HexMesh {
    let [nx, ny, nz] = dims;
    let index = |i: usize, j: usize, k: usize| i + (nx + 1) * (j + (ny + 1) * k);
    let mut positions = Vec::new();
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                positions.push(Vec3::new(i as f64, j as f64, k as f64) * spacing);
            }
        }
    }
    let mut hexes = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                hexes.push([
                    index(i, j, k),
                    index(i + 1, j, k),
                    index(i + 1, j + 1, k),
                    index(i, j + 1, k),
                    index(i, j, k + 1),
                    index(i + 1, j, k + 1),
                    index(i + 1, j + 1, k + 1),
                    index(i, j + 1, k + 1),
                ]);
            }
        }
    }
    HexMesh::new(positions, hexes)
}
