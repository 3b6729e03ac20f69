//! Tests of [`crate::multigrid`].

use crate::multigrid::*;
use crate::quaternion_field::{Alignment, FieldGraph, FieldSystem};
use crate::test_meshes::{boundary_alignments, cube_mesh};
use polycube_pipeline::Axis;

/// Every `every`-th boundary facet aligned with its closest axis.
fn alignments(mesh: &polycube_mesh::TetMesh, every: usize) -> Vec<Alignment> {
    boundary_alignments(mesh, every, Axis::closest)
}

#[test]
fn the_cycle_is_symmetric_and_preconditions_conjugate_gradients() {
    let mesh = cube_mesh(6);
    let graph = FieldGraph::new(&mesh, None);
    let system = FieldSystem::new(&graph, &alignments(&mesh, 2), 10.0);
    let shift = 1e-6 * system.norm_bound();
    let mg = Multigrid::new(system.fine_matrix(shift)).unwrap();
    assert!(mg.depth() >= 2, "depth {}", mg.depth());
    let n = system.dimension();
    let u: Vec<f64> = (0..n)
        .map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0)
        .collect();
    let v: Vec<f64> = (0..n)
        .map(|i| ((i * 104729) % 97) as f64 / 48.0 - 1.0)
        .collect();
    let (mut bu, mut bv) = (vec![0.0; n], vec![0.0; n]);
    mg.apply(&u, &mut bu);
    mg.apply(&v, &mut bv);
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let (uv, vu) = (dot(&u, &bv), dot(&v, &bu));
    assert!((uv - vu).abs() < 1e-10 * uv.abs().max(1.0), "{uv} vs {vu}");
    assert!(dot(&u, &bu) > 0.0);
    let apply = |x: &[f64], y: &mut [f64]| {
        system.apply(x, y);
        for (yi, xi) in y.iter_mut().zip(x) {
            *yi += shift * xi;
        }
    };
    let mut x = vec![0.0; n];
    let (iterations, residual) = crate::pcg::pcg(
        &mut crate::pcg::PcgScratch::default(),
        &apply,
        &mut |r, z| mg.apply(r, z),
        &u,
        &mut x,
        1e-10,
        200,
    );
    assert!(
        residual <= 1e-10 && iterations < 60,
        "{iterations}: {residual}"
    );
    let exact = CholeskyFactor::from_lower(n, &system.lower_entries(shift), "test").unwrap();
    let mut y = u.clone();
    exact.solve_in_place(&mut y, 1);
    let err = x
        .iter()
        .zip(&y)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(err < 1e-6 * dot(&y, &y).sqrt(), "{err}");
}

#[test]
fn updating_the_finest_matrix_keeps_every_level_a_galerkin_product() {
    let mesh = cube_mesh(6);
    let graph = FieldGraph::new(&mesh, None);
    let before = FieldSystem::new(&graph, &alignments(&mesh, 7), 10.0);
    let after = FieldSystem::new(&graph, &alignments(&mesh, 2), 10.0);
    let shift = 1e-6 * before.norm_bound();
    let mut mg = Multigrid::new(before.fine_matrix(shift)).unwrap();
    assert!(mg.update_fine(&after.fine_matrix(shift)).unwrap());
    // Recompute every level from the updated finest one and the kept
    // prolongations.
    let Operator::Fine(fine) = &mg.levels[0].a else {
        panic!("the finest level is structured")
    };
    let mut a = fine.as_blocks();
    for l in 0..mg.levels.len() {
        let p = &mg.levels[l].p;
        a = p.transpose().multiply(&a.multiply(p));
        let kept = match mg.levels.get(l + 1) {
            Some(level) => &level.a,
            None => &mg.coarsest,
        };
        let Operator::Blocks(kept) = kept else {
            panic!("coarse levels are block matrices")
        };
        for i in 0..a.rows() {
            for k in a.offsets[i]..a.offsets[i + 1] {
                let j = a.indices[k];
                let m = (kept.offsets[i]..kept.offsets[i + 1])
                    .find(|&m| kept.indices[m] == j)
                    .expect("the same pattern");
                for q in 0..16 {
                    let (x, y) = (a.blocks[k][q], kept.blocks[m][q]);
                    assert!(
                        (x - y).abs() < 1e-9 * (1.0 + x.abs()),
                        "level {l}: {x} vs {y}"
                    );
                }
            }
        }
    }
    // A different graph is refused.
    let other = FieldGraph::new(&cube_mesh(5), None);
    let other_mesh = cube_mesh(5);
    let different = FieldSystem::new(&other, &alignments(&other_mesh, 2), 10.0);
    assert!(!mg.update_fine(&different.fine_matrix(shift)).unwrap());
}

/// `B u` for a fixed `u`.
fn cycle_of(mg: &Multigrid, n: usize) -> Vec<f64> {
    let u: Vec<f64> = (0..n)
        .map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0)
        .collect();
    let mut x = vec![0.0; n];
    mg.apply(&u, &mut x);
    x
}

#[test]
fn a_rebuild_equals_a_new_hierarchy_bit_for_bit() {
    // Large enough for two coarse levels (about 10K tets).
    let mesh = cube_mesh(12);
    let graph = FieldGraph::new(&mesh, None);
    let system = |every| FieldSystem::new(&graph, &alignments(&mesh, every), 10.0);
    let shift = 1e-6 * system(1).norm_bound();
    let mut mg = Multigrid::new(system(50).fine_matrix(shift)).unwrap();
    assert!(mg.depth() >= 3, "depth {}", mg.depth());
    // More constraints, the same ones again, then fewer.
    for every in [9, 4, 4, 1, 3] {
        let before = mg.coarse.clone();
        let fine = system(every).fine_matrix(shift);
        mg = mg.rebuild(fine.clone()).unwrap();
        assert!(mg.coarse.shares_pattern(&before));
        let fresh = Multigrid::new(fine).unwrap();
        assert!(!fresh.coarse.shares_pattern(&before));
        let n = 4 * graph.tets();
        assert_eq!(cycle_of(&mg, n), cycle_of(&fresh, n), "every {every}");
        assert_eq!(mg.sizes(), fresh.sizes());
    }
    // After an update in place (stale prolongations) a rebuild is still a
    // new hierarchy's equal.
    assert!(mg.update_fine(&system(6).fine_matrix(shift)).unwrap());
    let fine = system(2).fine_matrix(shift);
    mg = mg.rebuild(fine.clone()).unwrap();
    let fresh = Multigrid::new(fine).unwrap();
    let n = 4 * graph.tets();
    assert_eq!(cycle_of(&mg, n), cycle_of(&fresh, n));
    // Another graph gets its own hierarchy.
    let other_mesh = cube_mesh(5);
    let other = FieldGraph::new(&other_mesh, None);
    let different = FieldSystem::new(&other, &alignments(&other_mesh, 2), 10.0);
    let before = mg.coarse.clone();
    let elsewhere = mg.rebuild(different.fine_matrix(shift)).unwrap();
    assert!(!elsewhere.coarse.shares_pattern(&before));
    assert_eq!(elsewhere.fine_matrix().rows(), other.tets());
}
