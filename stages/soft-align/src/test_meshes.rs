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
    split_boundary_tets(&polycube_testkit::kuhn_cube(k)).mesh
}

/// `mesh` with every position multiplied by `g`.
pub fn rotated(mesh: &TetMesh, g: &Matrix3<f64>) -> TetMesh {
    let positions = mesh.positions().iter().map(|p| g * p).collect();
    TetMesh::new(positions, mesh.tets().to_vec()).expect("a rotation keeps a mesh valid")
}
