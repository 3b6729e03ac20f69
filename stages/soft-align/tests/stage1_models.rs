//! Stage I on the shared models: the patch and corner counts MODELS.md
//! expects, independence of the input's rotation, and the comparison with
//! an extrinsic labeling.

mod common;

use common::*;
use polycube_pipeline::{Axis, CubeRotation, Params};

fn counts(name: &str) -> Option<(usize, usize, usize)> {
    counts_and_patches(name).map(|(p, c, e, _)| (p, c, e))
}

fn counts_and_patches(name: &str) -> Option<(usize, usize, usize, usize)> {
    let mesh = load(&format!("{name}.mesh"))?;
    let state = run_stage1(&cut_state(mesh.clone()), &Params::default());
    let s = structure(&state);
    let rounding = state.rounding.as_ref().expect("rounding progress");
    assert!(rounding.complete);
    assert!(state.labels.as_ref().unwrap().iter().all(|l| l.is_some()));
    let extrinsic = extrinsic_structure(&mesh);
    eprintln!(
        "{name}: {} patches, {} corners, {} edges after {} iterations; extrinsic {} patches {} corners",
        s.patch_count,
        s.corners.len(),
        s.edge_count(),
        rounding.iterations,
        extrinsic.patch_count,
        extrinsic.corners.len()
    );
    Some((
        s.patch_count,
        s.corners.len(),
        extrinsic.corners.len(),
        extrinsic.patch_count,
    ))
}

#[test]
fn cube_gives_six_patches_and_eight_corners() {
    let Some((p, c, _)) = counts("cube") else {
        return;
    };
    assert_eq!((p, c), (6, 8));
}

#[test]
fn sphere_becomes_a_cube() {
    let Some((p, c, _)) = counts("sphere") else {
        return;
    };
    assert_eq!((p, c), (6, 8));
}

#[test]
fn twisted_bar_untwists_with_fewer_patches_than_extrinsic() {
    // Measured: the extrinsic labels split each twisted side in two (10
    // patches) but the splits meet at vertices of two dimensions only, so
    // it has 8 corners too; the difference shows in the patches.
    let Some((p, c, e, ep)) = counts_and_patches("twisted_bar") else {
        return;
    };
    assert_eq!((p, c), (6, 8));
    assert!(
        c <= e && p < ep,
        "intrinsic {p} patches {c} corners vs extrinsic {ep} patches {e} corners"
    );
}

#[test]
fn bent_tube_unbends_with_fewer_corners_than_extrinsic() {
    let Some((p, c, e)) = counts("bent_tube") else {
        return;
    };
    assert_eq!((p, c), (6, 8));
    assert!(c < e, "intrinsic {c} corners vs extrinsic {e}");
}

#[test]
fn c_shape_keeps_its_own_polycube() {
    let Some((p, c, _)) = counts("c_shape") else {
        return;
    };
    assert_eq!((p, c), (10, 16));
}

#[test]
fn torus_unrolls_with_fewer_corners_than_extrinsic() {
    let Some((p, c, e)) = counts("torus") else {
        return;
    };
    assert_eq!((p, c), (4, 0));
    assert!(c < e, "intrinsic {c} corners vs extrinsic {e}");
}

#[test]
fn square_torus_unrolls() {
    let Some((p, c, _)) = counts("square_torus") else {
        return;
    };
    assert_eq!((p, c), (4, 0));
}

#[test]
fn hollow_box_labels_its_void_as_an_inner_cube() {
    let Some((p, c, _)) = counts("hollow_box") else {
        return;
    };
    assert_eq!((p, c), (12, 16));
}

/// The trefoil tube unrolls like the torus: no corners, but through a
/// quarter or half turn rather than MODELS.md's identity (measured: 1 patch
/// and a quarter turn here, 2 patches and a half turn on `knot-50k` and
/// here at other front reaches; never the identity). Those are the
/// transitions that need the least twist: the model is the tube of radius
/// 0.35 about the trefoil (sin t + 2 sin 2t, cos t - 2 cos 2t, -sin 3t),
/// whose parallel transport turns by -127.5 degrees about the tangent
/// (writhe -3.354), so the field must twist by 37.5 degrees for a quarter
/// turn, 52.5 for a half turn and 127.5 for the identity
/// (`examples/seam_rotation.rs` prints these figures).
#[test]
fn knot_unrolls_without_corners_through_a_little_twisting_transition() {
    let Some(mesh) = load("knot.mesh") else {
        return;
    };
    let state = run_stage1(&cut_state(mesh), &Params::default());
    let s = structure(&state);
    assert_eq!(s.corners.len(), 0);
    let rotations = polycube_pipeline::labeling::state_patch_rotations(&state);
    assert_eq!(rotations.len(), 1, "one cut patch");
    // A quarter turn has trace 1, a half turn -1 (the identity 3, and a
    // turn about a diagonal 0).
    let trace = rotations[0].matrix().trace();
    assert!(
        trace == 1.0 || trace == -1.0,
        "transition {}",
        rotations[0].matrix()
    );
    assert!(s.patch_count <= 2, "{} patches", s.patch_count);
}

/// The labels of two runs agree facet by facet up to one cube rotation.
fn same_up_to_cube_symmetry(a: &[Option<Axis>], b: &[Option<Axis>]) -> bool {
    CubeRotation::all().any(|r| a.iter().zip(b).all(|(x, y)| x.map(|x| r.apply(x)) == *y))
}

/// Stage I on `name` and on it under three fixed pseudo-random rotations:
/// the same labels facet by facet up to a cube symmetry, and the same counts.
fn rotations_give_the_same_labels(name: &str) {
    let path = models_dir().join(format!("{name}.mesh"));
    if !path.exists() {
        eprintln!("skipping: {} is missing", path.display());
        return;
    }
    let raw = polycube_mesh::io::read_path(&path).unwrap();
    let run = |raw: &polycube_mesh::RawMesh| {
        let mesh = std::sync::Arc::new(polycube_mesh::PreparedMesh::prepare(raw).unwrap());
        let state = run_stage1(&cut_state(mesh), &Params::default());
        let s = structure(&state);
        (state.labels.unwrap(), s.patch_count, s.corners.len())
    };
    let (reference, p0, c0) = run(&raw);
    let angles = [(0.4, -1.2, 2.1), (2.9, 0.7, -0.3), (-1.7, 0.2, 0.9)];
    for (k, (a, b, c)) in angles.into_iter().enumerate() {
        let g = nalgebra::Rotation3::from_euler_angles(a, b, c).into_inner();
        let (labels, p, c) = run(&rotate_raw(&raw, &g));
        assert_eq!((p, c), (p0, c0), "{name}, rotation {k}");
        assert!(
            same_up_to_cube_symmetry(&reference, &labels),
            "{name}: rotation {k} changed the labels"
        );
    }
}

#[test]
fn random_rotations_give_the_same_labels() {
    rotations_give_the_same_labels("c_shape");
}

/// The same with a cut and a transition.
#[test]
fn random_rotations_give_the_same_labels_on_the_torus() {
    rotations_give_the_same_labels("torus");
}

/// The default front (one ring plus a geodesic reach per step) against
/// the paper's one ring per step: the same patch and corner counts with
/// far fewer steps.
#[test]
fn a_geometric_front_gives_the_counts_of_one_ring_per_step() {
    for name in ["torus", "bent_tube"] {
        let Some(mesh) = load(&format!("{name}.mesh")) else {
            return;
        };
        let state = cut_state(mesh);
        let ring = run_stage1(&state, &Params::from_pairs([("reach", "0")]));
        let reach = run_stage1(&state, &Params::default());
        let (a, b) = (structure(&ring), structure(&reach));
        assert_eq!(
            (a.patch_count, a.corners.len()),
            (b.patch_count, b.corners.len()),
            "{name}"
        );
        let steps = |s: &polycube_pipeline::PipelineState| s.rounding.as_ref().unwrap().iterations;
        assert!(
            2 * steps(&reach) < steps(&ring),
            "{name}: {} steps vs {} with one ring",
            steps(&reach),
            steps(&ring)
        );
    }
}

/// The paper's relaxed field (one global norm) is still available and
/// labels a cube.
#[test]
fn the_relaxed_field_labels_a_cube() {
    let Some(mesh) = load("cube.mesh") else {
        return;
    };
    let state = run_stage1(&cut_state(mesh), &Params::from_pairs([("unit", "false")]));
    let s = structure(&state);
    assert_eq!((s.patch_count, s.corners.len()), (6, 8));
}
