//! The map f fitted to the rotation field (Sec. 5.3, eq. 5-6):
//! `min sum_i vol_i |grad_i f - R_i|^2`, i.e. `L f = G^T V R` with
//! `L = G^T V G` over the vertices of the cut-open chart, plus the Tikhonov
//! term `1e-6 trace(L) / n` that fixes the free translation. `L` does not
//! depend on the field, so it is factored once per mesh and every step only
//! back-substitutes.

use nalgebra::Matrix3;

use polycube_mesh::{TetMesh, Vec3};
use polycube_pipeline::{Chart, StageError};

use crate::quaternion::{Quat, rotation_matrix};
use crate::sparse_cholesky::CholeskyFactor;

/// The relative weight of the Tikhonov term (paper: 1e-6 of the mean eigenvalue).
pub const TIKHONOV: f64 = 1e-6;

/// The factored Poisson system of one mesh and chart.
#[derive(Debug)]
pub struct PoissonSystem {
    /// Gradients of the four barycentric coordinates per tet, scaled by volume.
    weighted_gradients: Vec<[Vec3; 4]>,
    tet_vertices: Vec<[usize; 4]>,
    factor: CholeskyFactor,
}

/// Gradients of the barycentric coordinates of tet `p`, and its volume.
pub fn barycentric_gradients(p: &[Vec3; 4]) -> Option<([Vec3; 4], f64)> {
    let d = Matrix3::from_columns(&[p[1] - p[0], p[2] - p[0], p[3] - p[0]]);
    let volume = d.determinant() / 6.0;
    let inv = d.try_inverse()?;
    let g1 = inv.row(0).transpose();
    let g2 = inv.row(1).transpose();
    let g3 = inv.row(2).transpose();
    Some(([-(g1 + g2 + g3), g1, g2, g3], volume))
}

impl PoissonSystem {
    /// Assembles and factors `L` for `mesh` opened into `chart`.
    pub fn new(mesh: &TetMesh, chart: &Chart) -> Result<Self, StageError> {
        let n = chart.vertex_count();
        if chart.tet_vertices.len() != mesh.tet_count() {
            return Err(StageError::precondition(format!(
                "the chart has {} tets but the mesh {}",
                chart.tet_vertices.len(),
                mesh.tet_count()
            )));
        }
        let mut weighted_gradients = Vec::with_capacity(mesh.tet_count());
        let mut entries = Vec::with_capacity(10 * mesh.tet_count() + n);
        let mut trace = 0.0;
        for (t, cv) in chart.tet_vertices.iter().enumerate() {
            let (g, volume) = barycentric_gradients(&mesh.tet_points(t)).ok_or_else(|| {
                StageError::Failed(format!("tet {t} is degenerate: no gradient operator"))
            })?;
            for a in 0..4 {
                for b in 0..4 {
                    if cv[a] >= n {
                        return Err(StageError::precondition(format!(
                            "chart vertex {} out of range",
                            cv[a]
                        )));
                    }
                    if cv[a] >= cv[b] {
                        let v = volume * g[a].dot(&g[b]);
                        entries.push((cv[a], cv[b], v));
                        if a == b {
                            trace += v;
                        }
                    }
                }
            }
            weighted_gradients.push(g.map(|gk| gk * volume));
        }
        let regularizer = TIKHONOV * trace / n.max(1) as f64;
        for v in 0..n {
            entries.push((v, v, regularizer));
        }
        let factor = CholeskyFactor::from_lower(n, &entries, "Poisson matrix")?;
        Ok(PoissonSystem {
            weighted_gradients,
            tet_vertices: chart.tet_vertices.clone(),
            factor,
        })
    }

    /// Number of chart vertices.
    pub fn vertices(&self) -> usize {
        self.factor.n()
    }

    /// f for the rotations of `quaternions` (one per tet, normalised here).
    pub fn solve(&self, quaternions: &[Quat]) -> Vec<Vec3> {
        let n = self.vertices();
        let mut rhs = vec![0.0; 3 * n];
        for (t, q) in quaternions.iter().enumerate() {
            let r = rotation_matrix(q);
            for (k, g) in self.weighted_gradients[t].iter().enumerate() {
                let v = self.tet_vertices[t][k];
                for d in 0..3 {
                    rhs[d * n + v] += r[(d, 0)] * g.x + r[(d, 1)] * g.y + r[(d, 2)] * g.z;
                }
            }
        }
        self.factor.solve_in_place(&mut rhs, 3);
        (0..n)
            .map(|v| Vec3::new(rhs[v], rhs[n + v], rhs[2 * n + v]))
            .collect()
    }
}

/// The chart of a mesh without cuts: chart vertex = mesh vertex.
pub fn uncut_chart(mesh: &TetMesh) -> Chart {
    Chart {
        tet_vertices: mesh.tets().to_vec(),
        vertex_origin: (0..mesh.vertex_count()).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quaternion::{IDENTITY, about};
    use crate::test_meshes::cube_mesh;

    #[test]
    fn a_constant_rotation_maps_rigidly() {
        let mesh = cube_mesh(3);
        let system = PoissonSystem::new(&mesh, &uncut_chart(&mesh)).unwrap();
        let f = system.solve(&vec![IDENTITY; mesh.tet_count()]);
        // Identity up to a translation (and the tiny Tikhonov shrink).
        let shift = f[0] - mesh.positions()[0];
        for (v, p) in mesh.positions().iter().enumerate() {
            assert!((f[v] - p - shift).norm() < 1e-4, "{v}");
        }
        let q = about(&Vec3::new(1.0, 2.0, 2.0).normalize(), 0.7);
        let g = rotation_matrix(&q);
        let f = system.solve(&vec![q; mesh.tet_count()]);
        let shift = f[0] - g * mesh.positions()[0];
        for (v, p) in mesh.positions().iter().enumerate() {
            assert!((f[v] - g * p - shift).norm() < 1e-4);
        }
    }
}
