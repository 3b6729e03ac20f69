//! Small hand-made hex meshes for the unit tests, and what the tests ask of them.

use polycube_hexex::hex_boundary;
use polycube_mesh::quality::hex_scaled_jacobian;
use polycube_mesh::{HexMesh, Vec3};
use polycube_pipeline::StageError;

use crate::surface::{DEFAULT_FEATURE_ANGLE, Surface};

/// A cancellation check that never cancels.
pub fn no_cancel() -> Result<(), StageError> {
    Ok(())
}

fn scaled_jacobians(hex: &HexMesh) -> impl Iterator<Item = f64> + '_ {
    (0..hex.hexes.len()).map(|h| hex_scaled_jacobian(&hex.hexes[h].map(|v| hex.positions[v])))
}

/// The smallest scaled Jacobian of `hex`.
pub fn min_sj(hex: &HexMesh) -> f64 {
    scaled_jacobians(hex).fold(f64::INFINITY, f64::min)
}

/// The mean scaled Jacobian of `hex`.
pub fn mean_sj(hex: &HexMesh) -> f64 {
    scaled_jacobians(hex).sum::<f64>() / hex.hexes.len().max(1) as f64
}

/// The boundary of `hex` as an input surface (two triangles per quad).
pub fn surface_of(hex: &HexMesh) -> Surface {
    let triangles: Vec<[usize; 3]> = hex_boundary(hex)
        .quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    Surface::from_indexed(&hex.positions, &triangles, DEFAULT_FEATURE_ANGLE)
}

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
