//! The paper's relaxed field (Sec. 5.1, eq. 3): one global unit norm, so
//! the field is the eigenvector of the smallest eigenvalue of `M`, found by
//! LOBPCG (preconditioned inverse iteration). Kept as an option
//! (`unit = false`); the rounding uses [`crate::unit_field`] by default,
//! see there for why.

use polycube_pipeline::StageError;

use crate::lobpcg::{EigenOptions, smallest_eigenpair};
use crate::quaternion::{Quat, normalized};
use crate::quaternion_field::{FieldSolution, FieldSystem};
use crate::sparse_cholesky::CholeskyFactor;

/// A factored approximation of `M^-1` for the eigensolver.
#[derive(Debug)]
pub enum FieldPreconditioner {
    /// The Cholesky factor of `M + shift I` itself: the solver becomes
    /// (accelerated) inverse iteration and converges in a few steps.
    Exact(CholeskyFactor),
    /// The factor of the scalar `L + c D + shift I`, `D` marking constrained
    /// tets, applied to each of the four components. Cheap (n x n), and the
    /// same in every frame, so it keeps results independent of orientation.
    Scalar(CholeskyFactor),
}

impl FieldPreconditioner {
    /// Factors `M + shift I` with a shift far below the spectral gaps but
    /// enough to keep the factorization defined when `M` is singular.
    pub fn exact(system: &FieldSystem) -> Result<Self, StageError> {
        let shift = 1e-9 * system.norm_bound();
        let entries = system.lower_entries(shift);
        Ok(FieldPreconditioner::Exact(CholeskyFactor::from_lower(
            system.dimension(),
            &entries,
            "quaternion field matrix",
        )?))
    }

    /// Factors the scalar stand-in of `M` (see [`FieldPreconditioner::Scalar`]):
    /// each constrained tet gets half the penalty weight on its diagonal (the
    /// mean over components of a rank-2 projector on R^4).
    pub fn scalar(system: &FieldSystem) -> Result<Self, StageError> {
        let shift = 1e-6 * system.norm_bound();
        let entries = system.scalar_entries(shift);
        Ok(FieldPreconditioner::Scalar(CholeskyFactor::from_lower(
            system.dimension() / 4,
            &entries,
            "scalar field Laplacian",
        )?))
    }

    /// `r <- P r`.
    pub fn apply(&self, r: &mut [f64], scratch: &mut Vec<f64>) {
        match self {
            FieldPreconditioner::Exact(f) => f.solve_in_place(r, 1),
            FieldPreconditioner::Scalar(f) => {
                // The four components as four right-hand sides.
                let n = f.n();
                scratch.resize(4 * n, 0.0);
                for t in 0..n {
                    for c in 0..4 {
                        scratch[c * n + t] = r[4 * t + c];
                    }
                }
                f.solve_in_place(scratch, 4);
                for t in 0..n {
                    for c in 0..4 {
                        r[4 * t + c] = scratch[c * n + t];
                    }
                }
            }
        }
    }
}

/// Solves eq. 3 for `system` from the field `start`; `precondition`
/// replaces a vector by an approximation of `M^-1` applied to it.
pub fn solve_field(
    system: &FieldSystem,
    start: &[Quat],
    precondition: &mut dyn FnMut(&mut [f64]),
    tolerance: f64,
    max_iterations: usize,
    check: &dyn Fn() -> Result<(), StageError>,
) -> Result<FieldSolution, StageError> {
    let start_vec: Vec<f64> = start.iter().flat_map(|q| q.iter().copied()).collect();
    if start_vec.len() != system.dimension() {
        return Err(StageError::Failed(format!(
            "a start field of {} quaternions for a mesh of {} tets",
            start.len(),
            system.dimension() / 4
        )));
    }
    let options = EigenOptions {
        tolerance,
        max_iterations,
        scale: system.norm_bound().max(1.0),
    };
    let result = smallest_eigenpair(
        start_vec,
        &|x, y| system.apply(x, y),
        precondition,
        &options,
        check,
    )?;
    let quaternions = result
        .vector
        .chunks_exact(4)
        .map(|c| normalized(&[c[0], c[1], c[2], c[3]]))
        .collect();
    Ok(FieldSolution {
        quaternions,
        eigenvalue: result.value,
        iterations: result.iterations,
        relative_residual: result.relative_residual,
        converged: result.converged,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quaternion::{IDENTITY, rotate};
    use crate::quaternion_field::FieldGraph;
    use crate::test_meshes::{boundary_alignments, cube_mesh, rotated};
    use nalgebra::SymmetricEigen;
    use polycube_pipeline::Axis;

    #[test]
    fn agreeing_constraints_on_a_cube_give_a_constant_field() {
        // The cube turned so no constraint is trivially the identity.
        let g = nalgebra::Rotation3::from_euler_angles(0.3, -0.5, 1.1);
        let mesh = rotated(&cube_mesh(3), &g.into_inner());
        let graph = FieldGraph::new(&mesh, None);
        // Label every facet with the axis of the unrotated cube's normal.
        let alignments = boundary_alignments(&mesh, 1, |n| Axis::closest(&(g.inverse() * n)));
        let system = FieldSystem::new(&graph, &alignments, 10.0);
        let pre = FieldPreconditioner::exact(&system).unwrap();
        let start = vec![IDENTITY; mesh.tet_count()];
        let mut scratch = Vec::new();
        let sol = solve_field(
            &system,
            &start,
            &mut |r| pre.apply(r, &mut scratch),
            1e-10,
            200,
            &|| Ok(()),
        )
        .unwrap();
        assert!(sol.converged);
        assert!(sol.eigenvalue.abs() < 1e-8, "eigenvalue {}", sol.eigenvalue);
        let q0 = sol.quaternions[0];
        for q in &sol.quaternions {
            let same = (0..4).map(|k| (q[k] - q0[k]).abs()).sum::<f64>();
            let opposite = (0..4).map(|k| (q[k] + q0[k]).abs()).sum::<f64>();
            assert!(same.min(opposite) < 1e-6);
        }
        // And the constant rotation undoes g.
        for a in &alignments {
            assert!((rotate(&sol.quaternions[a.tet], &a.normal) - a.axis.vector()).norm() < 1e-6);
        }
    }

    #[test]
    fn the_eigensolver_agrees_with_a_dense_solve() {
        let mesh = cube_mesh(2);
        let graph = FieldGraph::new(&mesh, None);
        // Constraints that cannot all hold: every facet to +x, plus its own axis.
        let mut alignments = boundary_alignments(&mesh, 1, Axis::closest);
        alignments.truncate(alignments.len() / 2);
        for a in alignments.iter_mut().step_by(3) {
            a.axis = Axis::PosX;
        }
        let system = FieldSystem::new(&graph, &alignments, 10.0);
        let dense = system.dense();
        let eig = SymmetricEigen::new(dense);
        let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let (l0, l1) = (eig.eigenvalues[order[0]], eig.eigenvalues[order[1]]);
        assert!(l1 - l0 > 1e-6, "a simple smallest eigenvalue");
        let v0 = eig.eigenvectors.column(order[0]);
        let start = vec![system.constant_start(); mesh.tet_count()];
        let multigrid =
            crate::multigrid::Multigrid::new(system.fine_matrix(1e-9 * system.norm_bound()))
                .unwrap();
        let exact = FieldPreconditioner::exact(&system).unwrap();
        let scalar = FieldPreconditioner::scalar(&system).unwrap();
        for which in 0..3 {
            let mut scratch = Vec::new();
            let mut out = vec![0.0; system.dimension()];
            let mut precondition = |r: &mut [f64]| match which {
                0 => exact.apply(r, &mut scratch),
                1 => scalar.apply(r, &mut scratch),
                _ => {
                    multigrid.apply(r, &mut out);
                    r.copy_from_slice(&out);
                }
            };
            let sol =
                solve_field(&system, &start, &mut precondition, 1e-11, 2000, &|| Ok(())).unwrap();
            assert!(sol.converged, "preconditioner {which}");
            assert!(
                (sol.eigenvalue - l0).abs() < 1e-9 * l0.abs().max(1.0),
                "{} vs {l0}",
                sol.eigenvalue
            );
            // Compare directions: the solver normalises per tet at the end,
            // so compare the normalised dense vector tet by tet.
            let sign = if (0..4).map(|k| v0[k] * sol.quaternions[0][k]).sum::<f64>() >= 0.0 {
                1.0
            } else {
                -1.0
            };
            for t in 0..mesh.tet_count() {
                let d = normalized(&[v0[4 * t], v0[4 * t + 1], v0[4 * t + 2], v0[4 * t + 3]]);
                for k in 0..4 {
                    assert!((sign * d[k] - sol.quaternions[t][k]).abs() < 1e-5);
                }
            }
        }
    }
}
