//! The polycube conditions, their repair and the realizability fallback on
//! the shared cube, with labels broken here on purpose.

use polycube_mesh::Vec3;
use polycube_pipeline::{Axis, PipelineState};

use crate::label_repair::{Surface, repair_labels};
use crate::label_validity::{Violation, check};
use crate::patches::find_patches;
use crate::realizability::LabelSource;
use crate::seams::BoundaryGraph;
use crate::stage::{HardAlignOptions, hard_align};
use crate::tests::extrinsic_state;

fn labels_of(state: &PipelineState) -> Vec<Axis> {
    state
        .labels
        .as_ref()
        .unwrap()
        .iter()
        .map(|l| l.unwrap())
        .collect()
}

/// The violations of `labels` on the cube of `state` (no cut, identity map).
fn violations(state: &PipelineState, labels: &[Axis]) -> Vec<Violation> {
    let mesh = state.mesh.mesh();
    let cut = state.cut.as_deref().unwrap();
    let graph = BoundaryGraph::build(mesh, Some(cut), &[]).unwrap();
    let patches = find_patches(mesh, cut, &graph, &[], labels);
    check(mesh, &graph, labels, &patches).violations
}

/// The boundary facets of `state`'s mesh whose centroid `keep` accepts.
fn facets_where(state: &PipelineState, keep: impl Fn(usize, Vec3) -> bool) -> Vec<usize> {
    let mesh = state.mesh.mesh();
    (mesh.conn().boundary.iter().enumerate())
        .filter(|(b, f)| {
            let sum = f
                .vertices
                .iter()
                .fold(Vec3::zeros(), |s, &v| s + mesh.positions()[v]);
            keep(*b, sum / 3.0)
        })
        .map(|(b, _)| b)
        .collect()
}

/// The facets of the top face (+z) whose centroid has x above `x`.
fn top_facets_beyond(state: &PipelineState, x: f64) -> Vec<usize> {
    let labels = labels_of(state);
    facets_where(state, |b, c| labels[b] == Axis::PosZ && c.x > x)
}

#[test]
fn the_cube_labelled_by_its_normals_meets_every_condition() {
    let Some(state) = extrinsic_state("cube.mesh") else {
        return;
    };
    assert!(violations(&state, &labels_of(&state)).is_empty());
}

#[test]
fn half_a_face_turned_over_is_found_and_repaired_back() {
    let Some(state) = extrinsic_state("cube.mesh") else {
        return;
    };
    let original = labels_of(&state);
    let (lo, hi) = state
        .mesh
        .mesh()
        .positions()
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p.x), h.max(p.x)));
    let mut labels = original.clone();
    let flipped = top_facets_beyond(&state, 0.5 * (lo + hi));
    assert!(!flipped.is_empty());
    for &b in &flipped {
        labels[b] = Axis::NegZ;
    }
    let found = violations(&state, &labels);
    assert!(
        found
            .iter()
            .any(|v| matches!(v, Violation::OppositeNeighbours { .. })),
        "{found:?}"
    );
    assert!(
        found
            .iter()
            .any(|v| matches!(v, Violation::FlatCorner { .. })),
        "{found:?}"
    );
    let mesh = state.mesh.mesh();
    let cut = state.cut.as_deref().unwrap();
    let graph = BoundaryGraph::build(mesh, Some(cut), &[]).unwrap();
    let map = state.map.as_deref().unwrap();
    let surface = Surface::new(mesh, cut, &graph, &[], map);
    let report = repair_labels(&surface, &mut labels);
    assert!(violations(&state, &labels).is_empty(), "{report:?}");
    assert!(report.moves >= 1 && report.stuck == 0, "{report:?}");
    // The closest valid labelling is the cube's own: every facet back to its normal's axis.
    let wrong = labels.iter().zip(&original).filter(|(a, b)| a != b).count();
    assert_eq!(
        wrong, 0,
        "{wrong} facets differ from the cube's labels: {report:?}"
    );
}

/// The cube with its top face labelled +x: the top merges with the +x side
/// into one patch that must be one plane, and it meets the -x side along
/// the top's far edge, so the cube has to flatten.
fn cube_with_an_impossible_top() -> Option<PipelineState> {
    let mut state = extrinsic_state("cube.mesh")?;
    let mut labels = labels_of(&state);
    for b in top_facets_beyond(&state, f64::MIN) {
        labels[b] = Axis::PosX;
    }
    state.labels = Some(labels.into_iter().map(Some).collect());
    Some(state)
}

#[test]
fn unrealizable_labels_are_caught_by_the_trial_and_replaced_by_the_fallback() {
    let Some(state) = cube_with_an_impossible_top() else {
        return;
    };
    let strict = HardAlignOptions {
        repair_labels: false,
        fallback_extrinsic: false,
        resolve_field: false,
        ..Default::default()
    };
    let kept = hard_align(&state, &strict, &|| Ok(())).unwrap();
    let r = kept.realizability.as_ref().unwrap();
    assert!(!r.realizable && r.chosen == LabelSource::Input, "{r:?}");
    assert!(r.attempts[0].trial.inverted_after > 0);

    let with_fallback = HardAlignOptions {
        repair_labels: false,
        resolve_field: false,
        ..Default::default()
    };
    let fell_back = hard_align(&state, &with_fallback, &|| Ok(())).unwrap();
    let r = fell_back.realizability.as_ref().unwrap();
    assert!(r.realizable && r.chosen == LabelSource::Extrinsic, "{r:?}");
    assert_eq!(r.attempts.len(), 2);
    assert_eq!(fell_back.inverted_tets, 0);
    assert_eq!(fell_back.patches.count(), 6);
    // The fallback's frame is the world's: the field goes back to the identity.
    let field = fell_back.quaternions.as_ref().unwrap();
    assert!(field.iter().all(|q| *q == [1.0, 0.0, 0.0, 0.0]));
    let report = fell_back.report();
    assert_eq!(report["realizability"]["labels"], "extrinsic");
    assert_eq!(report["realizability"]["fallback"], true);
}

#[test]
fn realizable_labels_pass_the_trial_without_a_fallback() {
    let Some(state) = extrinsic_state("cube.mesh") else {
        return;
    };
    let r = hard_align(&state, &HardAlignOptions::default(), &|| Ok(())).unwrap();
    let z = r.realizability.as_ref().unwrap();
    assert!(
        z.realizable && z.chosen == LabelSource::Input && z.attempts.len() == 1,
        "{z:?}"
    );
    assert!(r.validity.is_valid());
}

/// The rocker's boss where the web's +y side runs into it (the boss at 53
/// degrees around its axis), above and below the web.
fn boss_beside_the_web(state: &PipelineState) -> Vec<usize> {
    facets_where(state, |_, c| {
        let r = (c.x * c.x + c.y * c.y).sqrt();
        let angle = c.y.atan2(c.x).to_degrees();
        (r - 1.0).abs() < 0.05 && (c.z > 0.8 || c.z < 0.2) && (40.0..53.0).contains(&angle)
    })
}

#[test]
fn a_border_that_turns_back_before_its_corner_gets_the_corner_moved_to_the_turn() {
    // The rocker labelled by its normals: where the web's +y side runs into
    // the boss, the boss faces +y too up to 45 degrees, so the +y|+z border
    // of the web's top runs along the web to the boss and then back along
    // the boss, a little, to the corner where +x starts; below the web the
    // same with -z.
    let Some(state) = extrinsic_state("rocker.mesh") else {
        return;
    };
    let labels = labels_of(&state);
    let mesh = state.mesh.mesh();
    let cut = state.cut.as_deref().unwrap();
    let field = state.quaternions.as_deref().unwrap();
    let rotations = crate::round_transitions(mesh, cut, field)
        .unwrap()
        .rotations;
    let graph = BoundaryGraph::build(mesh, Some(cut), &rotations).unwrap();
    let map = state.map.as_deref().unwrap();
    let (fixed, runs, moved) =
        crate::cleanup::remove_end_reversals(mesh, cut, &graph, &rotations, &labels, map);
    // Both runs go: the boss's facets there take the +x of the boss beyond,
    // so the corners sit where the web meets the boss; nothing else moves.
    let boss = boss_beside_the_web(&state);
    let changed: Vec<usize> = (0..labels.len())
        .filter(|&b| fixed[b] != labels[b])
        .collect();
    assert_eq!((runs, moved), (2, changed.len()), "{changed:?}");
    assert!(changed.len() >= 2, "{changed:?}");
    assert!(
        changed
            .iter()
            .all(|b| boss.contains(b) && fixed[*b] == Axis::PosX),
        "changed {changed:?}, the boss beside the web {boss:?}"
    );
    let heights: Vec<bool> = changed
        .iter()
        .map(|&b| mesh.positions()[mesh.conn().boundary[b].vertices[0]].z > 0.5)
        .collect();
    assert!(
        heights.contains(&true) && heights.contains(&false),
        "{heights:?}"
    );
    // Done: the labels it gives have no such run left.
    let (_, again, _) =
        crate::cleanup::remove_end_reversals(mesh, cut, &graph, &rotations, &fixed, map);
    assert_eq!(again, 0);
}
