//! Tests of [`crate::unit_field`].

use crate::multigrid::Multigrid;
use crate::quaternion::{IDENTITY, rotate};
use crate::quaternion_field::{Alignment, FieldGraph};
use crate::sparse_cholesky::CholeskyFactor;
use crate::test_meshes::{boundary_alignments, cube_mesh, rotated};
use crate::unit_field::*;
use polycube_mesh::TetMesh;
use polycube_pipeline::Axis;

/// Constraints that cannot all hold: half the facets by their own axis,
/// every third of those turned to +x.
fn frustrated(mesh: &TetMesh) -> Vec<Alignment> {
    let mut a = boundary_alignments(mesh, 1, Axis::closest);
    a.truncate(a.len() / 2);
    for x in a.iter_mut().step_by(3) {
        x.axis = Axis::PosX;
    }
    a
}

fn exact(system: &FieldSystem, shift: f64) -> ExactInverse {
    ExactInverse(
        CholeskyFactor::from_lower(
            system.dimension(),
            &system.lower_entries(shift),
            "test matrix",
        )
        .unwrap(),
    )
}

fn options(tolerance: f64, memory: usize) -> UnitFieldOptions {
    UnitFieldOptions {
        tolerance,
        max_iterations: 2000,
        memory,
    }
}

#[test]
fn agreeing_constraints_give_the_constant_field_that_undoes_the_rotation() {
    let g = nalgebra::Rotation3::from_euler_angles(0.3, -0.5, 1.1);
    let mesh = rotated(&cube_mesh(3), &g.into_inner());
    let graph = FieldGraph::new(&mesh, None);
    let alignments = boundary_alignments(&mesh, 1, |n| Axis::closest(&(g.inverse() * n)));
    let system = FieldSystem::new(&graph, &alignments, 10.0);
    let shift = 1e-9 * system.norm_bound();
    let start = vec![IDENTITY; mesh.tet_count()];
    let out = solve_unit_field(
        &start,
        initial_image(&system, &start),
        &mut exact(&system, shift),
        &options(1e-10, 5),
        &|| Ok(()),
    )
    .unwrap();
    assert!(out.solution.converged);
    let x: Vec<f64> = out.solution.quaternions.iter().flat_map(|q| *q).collect();
    let rq = rayleigh_quotient(&system, &x);
    assert!(rq < 1e-9, "{rq}");
    for a in &alignments {
        let e = rotate(&out.solution.quaternions[a.tet], &a.normal) - a.axis.vector();
        assert!(e.norm() < 1e-6, "{}", e.norm());
    }
}

#[test]
fn the_fixed_point_is_stationary_and_multigrid_finds_the_same() {
    let mesh = cube_mesh(5);
    let graph = FieldGraph::new(&mesh, None);
    let alignments = frustrated(&mesh);
    let system = FieldSystem::new(&graph, &alignments, 10.0);
    let shift = 1e-9 * system.norm_bound();
    let start = vec![system.constant_start(); mesh.tet_count()];
    let reference = solve_unit_field(
        &start,
        initial_image(&system, &start),
        &mut exact(&system, shift),
        &options(1e-11, 5),
        &|| Ok(()),
    )
    .unwrap();
    assert!(reference.solution.converged);
    // Stationary for E(z) = z^T (M + s I) z / 2 - sum_i |z_i| at the
    // image z: (M + s I) z = z_i / |z_i| = q_i in every tet.
    let z = &reference.image;
    let mut az = vec![0.0; z.len()];
    system.apply(z, &mut az);
    for t in 0..mesh.tet_count() {
        let q = reference.solution.quaternions[t];
        for k in 0..4 {
            let v = az[4 * t + k] + shift * z[4 * t + k];
            assert!((v - q[k]).abs() < 1e-8, "tet {t}: {v} vs {}", q[k]);
        }
    }
    let multigrid = Multigrid::new(system.fine_matrix(shift)).unwrap();
    assert!(multigrid.depth() >= 2, "a hierarchy, not one factor");
    // In the hierarchy's own order, as the rounding runs it.
    let image = multigrid.to_internal(&initial_image(&system, &start));
    let inner_start: Vec<Quat> = multigrid
        .to_internal(&start.iter().flat_map(|q| *q).collect::<Vec<f64>>())
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect();
    let mut inverse = MultigridInverse::new(multigrid, 1e-12, 2);
    let approximate = solve_unit_field(
        &inner_start,
        image,
        &mut inverse,
        &options(1e-9, 5),
        &|| Ok(()),
    )
    .unwrap();
    assert!(approximate.solution.converged);
    let flat: Vec<f64> = approximate
        .solution
        .quaternions
        .iter()
        .flat_map(|q| *q)
        .collect();
    let outer = inverse.multigrid.to_external(&flat);
    for (t, q) in reference.solution.quaternions.iter().enumerate() {
        let p = [
            outer[4 * t],
            outer[4 * t + 1],
            outer[4 * t + 2],
            outer[4 * t + 3],
        ];
        assert!(rotation_angle(&p, q) < 1e-6);
    }
}

#[test]
fn plain_iteration_decreases_the_energy_it_minimises() {
    let mesh = cube_mesh(4);
    let graph = FieldGraph::new(&mesh, None);
    let system = FieldSystem::new(&graph, &frustrated(&mesh), 10.0);
    let shift = 1e-3 * system.norm_bound();
    let start = vec![IDENTITY; mesh.tet_count()];
    let energy = |z: &[f64]| {
        let mut az = vec![0.0; z.len()];
        system.apply(z, &mut az);
        let quadratic: f64 = z.iter().zip(&az).map(|(a, b)| a * (b + shift * a)).sum();
        let magnitude: f64 = z
            .chunks_exact(4)
            .map(|c| c.iter().map(|v| v * v).sum::<f64>().sqrt())
            .sum();
        0.5 * quadratic - magnitude
    };
    let mut last = f64::INFINITY;
    for k in 1..12 {
        let out = solve_unit_field(
            &start,
            initial_image(&system, &start),
            &mut exact(&system, shift),
            &UnitFieldOptions {
                tolerance: 0.0,
                max_iterations: k,
                memory: 0,
            },
            &|| Ok(()),
        )
        .unwrap();
        let e = energy(&out.image);
        assert!(
            e <= last + 1e-9 * last.abs(),
            "iteration {k}: {e} after {last}"
        );
        last = e;
    }
}

#[test]
fn anderson_mixing_reaches_the_same_field_in_fewer_iterations() {
    let mesh = cube_mesh(4);
    let graph = FieldGraph::new(&mesh, None);
    let system = FieldSystem::new(&graph, &frustrated(&mesh), 10.0);
    let shift = 1e-9 * system.norm_bound();
    let start = vec![IDENTITY; mesh.tet_count()];
    let run = |memory| {
        solve_unit_field(
            &start,
            initial_image(&system, &start),
            &mut exact(&system, shift),
            &options(1e-9, memory),
            &|| Ok(()),
        )
        .unwrap()
        .solution
    };
    let (plain, mixed) = (run(0), run(5));
    assert!(plain.converged && mixed.converged);
    assert!(
        mixed.iterations < plain.iterations,
        "{} vs {}",
        mixed.iterations,
        plain.iterations
    );
    for (p, q) in plain.quaternions.iter().zip(&mixed.quaternions) {
        assert!(rotation_angle(p, q) < 1e-6);
    }
}
