//! Stage II on stage I's labels (successive rounding from the identity
//! field, default parameters): the shapes issue 5 expects.

use polycube_pipeline::{CubeRotation, PipelineState};
use polycube_soft_align::successive_rounding::{
    RoundingParams, SolveStats, Workspace, initial_labeling, run_rounding,
};

use crate::stage::{HardAlignOptions, HardAlignResult, hard_align};
use crate::tests::extrinsic_state;
use crate::transitions::cut_edge_compositions;

/// The state after a cut and stage I run to completion.
pub(crate) fn stage1_state(name: &str) -> Option<PipelineState> {
    let mut state = extrinsic_state(name)?;
    let cut = state.cut.clone().expect("cut");
    let ws = Workspace::new(&state.mesh, Some(&cut)).expect("stage I workspace");
    let q = vec![[1.0, 0.0, 0.0, 0.0]; state.mesh.mesh().tet_count()];
    let map = ws.poisson.solve(&q);
    let mut labeling = initial_labeling(&ws, q, map);
    let mut stats = SolveStats::default();
    run_rounding(
        &ws,
        &mut labeling,
        &RoundingParams::default(),
        &mut stats,
        &|| Ok(()),
        &|_| {},
    )
    .expect("stage I");
    assert!(labeling.complete, "{name}: stage I completes");
    state.labels = Some(labeling.labels);
    state.quaternions = Some(labeling.quaternions);
    state.map = Some(labeling.map);
    Some(state)
}

fn run(name: &str) -> Option<HardAlignResult> {
    let state = stage1_state(name)?;
    if let Some(s) = polycube_pipeline::labeling::state_label_structure(&state) {
        eprintln!("{name} after stage I: {}", s.summary());
    }
    let r = hard_align(&state, &HardAlignOptions::default(), &|| Ok(())).expect("stage II runs");
    let cut = state.cut.as_deref().unwrap();
    let compositions = cut_edge_compositions(state.mesh.mesh(), cut, &r.rounded.rotations);
    eprintln!(
        "{name}: patches {} corners {} edges {} max_error {:.2e} inverted {} rotations {:?} translations {:?} cleanup {:?} resolved {} times {:?}",
        r.patches.count(),
        r.patches.corners.len(),
        r.patches.edge_count,
        r.violations.max_relative(),
        r.inverted_tets,
        r.rounded
            .rotations
            .iter()
            .map(|x| x.index())
            .collect::<Vec<_>>(),
        r.transitions
            .iter()
            .map(|t| t.translation)
            .collect::<Vec<_>>(),
        r.cleanup,
        r.quaternions.is_some(),
        r.times,
    );
    assert!(
        r.violations.max_relative() <= 1e-9,
        "{name}: error {:e}",
        r.violations.max_relative()
    );
    assert!(
        compositions.iter().all(|&c| c == CubeRotation::IDENTITY),
        "{name}: eq. 10"
    );
    Some(r)
}

fn assert_box(name: &str) {
    let Some(r) = run(name) else { return };
    assert_eq!(
        (r.patches.count(), r.patches.corners.len()),
        (6, 8),
        "{name} becomes a box"
    );
}

#[test]
fn cube_becomes_a_box() {
    assert_box("cube.mesh");
}

#[test]
fn sphere_becomes_a_box() {
    assert_box("sphere.mesh");
}

#[test]
fn twisted_bar_becomes_a_box() {
    assert_box("twisted_bar.mesh");
}

#[test]
fn bent_tube_becomes_a_box() {
    assert_box("bent_tube.mesh");
}

#[test]
fn c_shape_keeps_its_shape() {
    let Some(r) = run("c_shape.mesh") else { return };
    assert_eq!((r.patches.count(), r.patches.corners.len()), (10, 16));
}

#[test]
fn tori_unroll_through_a_transition() {
    for name in ["torus.mesh", "square_torus.mesh"] {
        let Some(r) = run(name) else { return };
        assert_eq!(
            (r.patches.count(), r.patches.corners.len()),
            (4, 0),
            "{name} unrolls"
        );
        // Unrolled: the seam is a translation along the bar, not a rotation.
        let t = r.transitions[0].translation.norm();
        assert!(t > 0.5 * r.violations.diagonal, "{name}: translation {t}");
    }
}

/// Stage I on the 18.6K-tet knot took about 4 minutes with the scalar
/// solver; with multigrid the test takes 9 s alone (unoptimised test build)
/// and doubles the crate's test time, so it stays opt-in. Measured: 1
/// patch, 0 corners (the four sides of the tube join through a rotating
/// transition).
#[test]
#[ignore = "stage I on the knot: 9 s; run with --ignored"]
fn knot_completes() {
    let Some(r) = run("knot.mesh") else { return };
    eprintln!("knot: {} corners (0 hoped for)", r.patches.corners.len());
}

#[test]
fn higher_genus_and_thin_models_complete() {
    for name in [
        "double_torus.mesh",
        "l_bracket.mesh",
        "rocker.mesh",
        "nut.mesh",
        "chair.mesh",
    ] {
        run(name);
    }
}
