//! Small meshes built in code for unit tests.

use nalgebra::Matrix3;
use polycube_mesh::{TetMesh, Vec3, split_boundary_tets};
use polycube_pipeline::Axis;

use crate::quaternion_field::Alignment;

/// Every `every`-th boundary facet of `mesh`, aligned with `axis_of` its
/// normal.
pub fn boundary_alignments(
    mesh: &TetMesh,
    every: usize,
    axis_of: impl Fn(&Vec3) -> Axis,
) -> Vec<Alignment> {
    mesh.conn()
        .boundary
        .iter()
        .step_by(every)
        .map(|b| Alignment {
            tet: b.tet,
            normal: b.normal,
            axis: axis_of(&b.normal),
        })
        .collect()
}

/// A unit cube of `k^3` cells, each cut into six tets around its diagonal,
/// split so every tet has at most one boundary facet.
pub fn cube_mesh(k: usize) -> TetMesh {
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
    let mesh = TetMesh::new(positions, tets).expect("a valid cube");
    split_boundary_tets(&mesh).mesh
}

/// `mesh` with every position multiplied by `g`.
pub fn rotated(mesh: &TetMesh, g: &Matrix3<f64>) -> TetMesh {
    let positions = mesh.positions().iter().map(|p| g * p).collect();
    TetMesh::new(positions, mesh.tets().to_vec()).expect("a rotation keeps a mesh valid")
}
