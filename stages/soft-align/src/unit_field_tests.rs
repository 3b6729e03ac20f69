//! Tests of [`crate::unit_field`].

use crate::multigrid::Multigrid;
use crate::quaternion::{IDENTITY, normalized, rotate};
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

/// Entries that look like an iteration's: unit quaternions per tet for the
/// iterate, an unnormalised image, earlier vectors of the same size.
fn pseudo_random(len: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    (0..len)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

#[test]
fn one_pass_iterate_equals_its_definition_entry_by_entry() {
    use super::plain_iterate;
    let tets = 1037;
    let mut x = pseudo_random(4 * tets, 1);
    for c in x.chunks_exact_mut(4) {
        let q = normalized(&[c[0], c[1], c[2], c[3]]);
        c.copy_from_slice(&q);
    }
    let y = pseudo_random(4 * tets, 2);
    let previous: [Vec<f64>; 3] = std::array::from_fn(|k| pseudo_random(4 * tets, 3 + k as u64));
    // The definition: g the image normalised per tet, f = g - x, the
    // column the differences to the previous (g, f, y).
    let g: Vec<f64> = y
        .chunks_exact(4)
        .flat_map(|c| normalized(&[c[0], c[1], c[2], c[3]]))
        .collect();
    let f: Vec<f64> = g.iter().zip(&x).map(|(a, b)| a - b).collect();
    let change = (0..tets)
        .map(|t| {
            let q = |v: &[f64]| [v[4 * t], v[4 * t + 1], v[4 * t + 2], v[4 * t + 3]];
            rotation_angle(&q(&x), &q(&g))
        })
        .fold(0.0, f64::max);
    let residual = f.iter().map(|v| v * v).sum::<f64>().sqrt();
    let expected_column = [
        g.iter()
            .zip(&previous[0])
            .map(|(a, b)| a - b)
            .collect::<Vec<_>>(),
        f.iter().zip(&previous[1]).map(|(a, b)| a - b).collect(),
        y.iter().zip(&previous[2]).map(|(a, b)| a - b).collect(),
    ];
    let mut column: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; 4 * tets]);
    let mut kept = previous.clone();
    let step = plain_iterate(&mut x, &y, &mut kept, Some(&mut column));
    assert!(step.finite);
    assert_eq!(step.change, change);
    assert_eq!(step.residual, residual);
    assert_eq!(column, expected_column);
    assert_eq!(kept, [g.clone(), f, y.clone()]);
    assert_eq!(x, g);
    // A non-finite image is reported.
    let mut bad = y.clone();
    bad[17] = f64::NAN;
    assert!(!plain_iterate(&mut x, &bad, &mut kept, None).finite);
}

#[test]
fn history_products_equal_separate_dot_products() {
    let len = 4 * 700 + 4;
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(u, v)| u * v).sum::<f64>();
    let mut history = super::AndersonHistory::default();
    let f = pseudo_random(len, 99);
    let mut columns: Vec<[Vec<f64>; 3]> = Vec::new();
    for k in 0..4u64 {
        let column: [Vec<f64>; 3] = std::array::from_fn(|j| pseudo_random(len, 10 * k + j as u64));
        columns.push(column.clone());
        let gamma = history.push_and_weigh(column, &f);
        let with_f: Vec<f64> = columns.iter().map(|c| dot(&c[1], &f)).collect();
        assert_eq!(gamma, history.weights(&with_f));
        assert!(gamma.is_some());
        for (i, ci) in columns.iter().enumerate() {
            for (j, cj) in columns.iter().enumerate() {
                assert_eq!(history.gram[i][j], dot(&ci[1], &cj[1]), "gram {i} {j}");
            }
        }
    }
    // The mixture, entry by entry: sums over the columns in order, then x
    // normalised per tet.
    let gamma = [0.3, -0.2, 0.05, 0.7];
    let (x0, y0) = (pseudo_random(len, 7), pseudo_random(len, 8));
    let mut expected_x: Vec<f64> = (0..len)
        .map(|i| {
            x0[i]
                - gamma
                    .iter()
                    .zip(&columns)
                    .fold(0.0, |s, (g, c)| s + g * c[0][i])
        })
        .collect();
    let expected_y: Vec<f64> = (0..len)
        .map(|i| {
            y0[i]
                - gamma
                    .iter()
                    .zip(&columns)
                    .fold(0.0, |s, (g, c)| s + g * c[2][i])
        })
        .collect();
    for c in expected_x.chunks_exact_mut(4) {
        let q = normalized(&[c[0], c[1], c[2], c[3]]);
        c.copy_from_slice(&q);
    }
    let (mut x, mut y) = (x0, y0);
    history.mix(&gamma, &mut x, &mut y);
    assert_eq!((x, y), (expected_x, expected_y));
}
