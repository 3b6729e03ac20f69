//! Stage II on the shared models, with labels made here (extrinsic: each
//! facet takes the axis closest to its normal, identity field) so the stage
//! can be tested before and independently of stage I.

use std::path::PathBuf;
use std::sync::Arc;

use polycube_mesh::{PreparedMesh, Vec3};
use polycube_pipeline::{Axis, CubeRotation, PipelineState};

use crate::stage::{HardAlignOptions, HardAlignResult, hard_align};
use crate::transitions::{cut_edge_compositions, round_transitions};

fn models() -> PathBuf {
    polycube_testkit::models_dir()
}

/// The state after a cut and an extrinsic labelling with the identity field
/// and map; `None` (with a note) when the model is missing.
pub(crate) fn extrinsic_state(name: &str) -> Option<PipelineState> {
    let path = models().join(name);
    if !path.exists() {
        eprintln!("skipping: {} is missing", path.display());
        return None;
    }
    let raw = polycube_mesh::io::read_path(&path).expect("model reads");
    let mesh = Arc::new(PreparedMesh::prepare(&raw).expect("model validates"));
    let cut = polycube_cut::compute_cut(mesh.mesh()).expect("cut");
    Some(PipelineState::closest_axis_labeled(mesh, cut))
}

fn run(name: &str, cleanup: bool) -> Option<HardAlignResult> {
    let state = extrinsic_state(name)?;
    let result = hard_align(
        &state,
        &HardAlignOptions {
            cleanup,
            resolve_field: false,
            ..Default::default()
        },
        &|| Ok(()),
    )
    .expect("stage II runs");
    eprintln!(
        "{name}: patches {} corners {} edges {} max_error {:.2e} inverted {} cleanup {:?} times {:?}",
        result.patches.count(),
        result.patches.corners.len(),
        result.patches.edge_count,
        result.violations.max_relative(),
        result.inverted_tets,
        result.cleanup,
        result.times
    );
    assert!(
        result.violations.max_relative() <= 1e-9,
        "{name}: alignment error {:e}",
        result.violations.max_relative()
    );
    Some(result)
}

#[test]
fn the_cube_becomes_a_box() {
    let Some(r) = run("cube.mesh", true) else {
        return;
    };
    assert_eq!(r.patches.count(), 6);
    assert_eq!(r.patches.corners.len(), 8);
    assert_eq!(r.patches.edge_count, 12);
    assert_eq!(r.inverted_tets, 0);
    // Every facet lies in the plane of its axis: opposite faces are parallel
    // planes one edge length of the cube apart, as the identity map had them.
    let state = extrinsic_state("cube.mesh").unwrap();
    let m = state.mesh.mesh();
    let (lo, hi) = m.positions().iter().fold(
        (Vec3::repeat(f64::MAX), Vec3::repeat(f64::MIN)),
        |(l, h), p| (l.inf(p), h.sup(p)),
    );
    let (flo, fhi) = r.map.iter().fold(
        (Vec3::repeat(f64::MAX), Vec3::repeat(f64::MIN)),
        |(l, h), p| (l.inf(p), h.sup(p)),
    );
    for k in 0..3 {
        assert!(((fhi[k] - flo[k]) - (hi[k] - lo[k])).abs() < 0.05 * (hi[k] - lo[k]));
    }
}

#[test]
fn c_shape_keeps_its_own_shape() {
    let Some(r) = run("c_shape.mesh", true) else {
        return;
    };
    assert_eq!(r.patches.count(), 10);
    assert_eq!(r.patches.corners.len(), 16);
    assert_eq!(r.inverted_tets, 0);
}

#[test]
fn l_bracket_and_chair_align_exactly() {
    for name in ["l_bracket.mesh", "chair.mesh"] {
        let Some(r) = run(name, true) else { return };
        assert!(r.patches.count() >= 6);
    }
}

#[test]
fn without_cleanup_the_cube_is_still_exact() {
    let Some(r) = run("cube.mesh", false) else {
        return;
    };
    assert_eq!(r.cleanup.passes, 0);
}

#[test]
fn transitions_compose_to_the_identity_around_every_cut_edge() {
    for name in ["double_torus.mesh", "l_bracket.mesh", "rocker.mesh"] {
        let Some(state) = extrinsic_state(name) else {
            return;
        };
        let cut = state.cut.as_deref().unwrap();
        let m = state.mesh.mesh();
        assert!(cut.patch_count > 0, "{name} has a cut");
        // A field jumping by a different quarter turn in each half of the
        // mesh makes fitted rotations disagree at complex edges, so eq. 10
        // holds only through the greedy's implied rotations.
        let q: Vec<[f64; 4]> = (0..m.tet_count())
            .map(|t| {
                let a = 0.5 * std::f64::consts::FRAC_PI_2 * ((t * 7919) % 5) as f64;
                [a.cos(), a.sin() * 0.6, a.sin() * 0.8, 0.0]
            })
            .collect();
        let rounded = round_transitions(m, cut, &q).expect("transitions");
        let compositions = cut_edge_compositions(m, cut, &rounded.rotations);
        assert_eq!(compositions.len(), cut.cut_edges.len());
        assert!(
            compositions.iter().all(|&r| r == CubeRotation::IDENTITY),
            "{name}"
        );
        eprintln!(
            "{name}: {} cut patches, {} complex edges, implied {:?}",
            cut.patch_count,
            cut.complex_edges.len(),
            rounded.implied
        );
    }
}

/// A pseudo-random quaternion per index (not normalised; the rounding only
/// uses its rotation). Each component is hashed on its own (splitmix64): a
/// linear congruence in `t`, `seed` and the component put all four
/// components of a tet on one line, a one-parameter family of rotations
/// that depending on the mesh numbering rounded consistently for every seed.
fn scrambled(t: usize, seed: usize) -> [f64; 4] {
    let h = |k: usize| {
        let mut z = (t as u64)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add((seed as u64) << 40)
            .wrapping_add((k as u64) << 56)
            .wrapping_add(0x632B_E59B_D9B4_E019);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    };
    [h(0), h(1), h(2), h(3)]
}

#[test]
fn the_greedy_makes_a_complex_edge_compose_to_the_identity() {
    let Some(state) = extrinsic_state("cube.mesh") else {
        return;
    };
    let m = state.mesh.mesh();
    let conn = m.conn();
    // Three facets around one interior edge: three cut patches meeting at a
    // complex cut edge.
    let e = (0..conn.edges.len())
        .find(|&e| !conn.edge_on_boundary[e] && conn.edge_facets.row(e).len() >= 4)
        .unwrap();
    let mut facets: Vec<usize> = conn.edge_facets.row(e)[..3].to_vec();
    facets.sort_unstable();
    let s = polycube_cut::cut_structure(m, &facets).unwrap();
    assert_eq!(s.complex_edges, vec![e]);
    let cut = polycube_pipeline::Cut {
        cut_facets: facets,
        sides: s.sides,
        patch_of: s.patch_of,
        patch_count: s.patch_count,
        cut_edges: s.cut_edges,
        complex_edges: s.complex_edges,
        chart: Default::default(),
    };
    let cut_index = cut.cut_index_of_facets(conn.facets.len());
    let word = crate::transitions::edge_word(m, &cut, &cut_index, e);
    assert_eq!(word.len(), 3);
    let mut independent_failed = 0;
    for seed in 0..20 {
        let q: Vec<[f64; 4]> = (0..m.tet_count()).map(|t| scrambled(t, seed)).collect();
        let r = round_transitions(m, &cut, &q).unwrap();
        assert_eq!(
            crate::seams::compose_crossings(&word, &r.rotations),
            CubeRotation::IDENTITY,
            "seed {seed}"
        );
        assert!(r.implied.len() <= 1);
        // Rounding each patch on its own would break eq. 10 for most fields.
        let own: Vec<CubeRotation> = (0..cut.patch_count)
            .map(|p| {
                let i = cut.patch_of.iter().position(|&x| x == p).unwrap();
                let [a, b] = cut.sides[i];
                let mq = |t: usize| crate::seams::quaternion_matrix(&q[t]);
                CubeRotation::nearest(&(mq(b) * mq(a).transpose()))
            })
            .collect();
        if crate::seams::compose_crossings(&word, &own) != CubeRotation::IDENTITY {
            independent_failed += 1;
            assert_eq!(
                r.implied.len(),
                1,
                "seed {seed}: the last patch took the implied rotation"
            );
        }
    }
    assert!(
        independent_failed >= 10,
        "only {independent_failed} of 20 fields break independent rounding"
    );
}

#[test]
fn fixing_reduced_variables_re_solves_exactly() {
    let Some(state) = extrinsic_state("l_bracket.mesh") else {
        return;
    };
    let m = state.mesh.mesh();
    let cut = state.cut.as_deref().unwrap();
    let labels: Vec<Axis> = state
        .labels
        .as_ref()
        .unwrap()
        .iter()
        .map(|l| l.unwrap())
        .collect();
    let rot = vec![CubeRotation::IDENTITY; cut.patch_count];
    let graph = crate::seams::BoundaryGraph::build(m, Some(cut), &rot).unwrap();
    let patches = crate::patches::find_patches(m, cut, &graph, &rot, &labels);
    let input = crate::hard_alignment::AlignmentInput {
        mesh: m,
        cut,
        labels: &labels,
        patch_of: &patches.patch_of,
        patch_count: patches.count(),
        rotations: &rot,
        quaternions: state.quaternions.as_deref().unwrap(),
        map: state.map.as_deref().unwrap(),
        graph: &graph,
    };
    let mut system = crate::hard_alignment::AlignmentSystem::build(&input).unwrap();
    let free = system.solve(&[]).unwrap();
    let g = system.variable_values(&free);
    let planes: Vec<usize> = (0..g.len())
        .filter(|&j| {
            matches!(
                system.variables()[j].kind,
                crate::VariableKind::Plane { .. }
            )
        })
        .collect();
    let translations = system
        .variables()
        .iter()
        .filter(|v| matches!(v.kind, crate::VariableKind::Translation { .. }))
        .count();
    // Genus 2: two cut patches; a plane crossing a seam fixes the translation
    // component along its normal (to zero, the rotation being the identity),
    // so some of the six components are eliminated, not all.
    assert!(
        (1..6).contains(&translations),
        "{translations} free translation components"
    );
    let dependent: Vec<usize> = (0..6)
        .filter(|&k| !matches!(system.translation_expressions()[k][..], [(j, c)] if c == 1.0 && matches!(system.variables()[j].kind, crate::VariableKind::Translation { .. })))
        .collect();
    assert_eq!(dependent.len(), 6 - translations);
    assert!(planes.len() >= 6);
    // Fixing every variable at its free optimum changes nothing.
    let all: Vec<(usize, f64)> = g.iter().copied().enumerate().collect();
    let same = system.solve(&all).unwrap();
    let max_diff = free
        .values
        .iter()
        .zip(&same.values)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(max_diff < 1e-8, "re-solve moved the optimum by {max_diff}");
    // Rounding two planes keeps every constraint exact and holds their values.
    let fixed: Vec<(usize, f64)> = planes[..2]
        .iter()
        .map(|&j| (j, g[j].round() + 0.5))
        .collect();
    let sol = system.solve(&fixed).unwrap();
    let gv = system.variable_values(&sol);
    for &(j, v) in &fixed {
        assert_eq!(gv[j], v);
    }
    let map = system.map(&sol);
    let transitions: Vec<polycube_pipeline::Transition> = system
        .translations(&sol)
        .into_iter()
        .map(|translation| polycube_pipeline::Transition {
            rotation: CubeRotation::IDENTITY,
            translation,
        })
        .collect();
    let v = crate::validation::violations(
        m,
        cut,
        &labels,
        &transitions,
        system.edge_constraints(),
        &map,
    );
    assert!(v.max_relative() <= 1e-9, "{v:?}");
    assert!(v.diagonal > 0.0);
    // The plane of each patch follows its variable.
    for p in 0..patches.count() {
        let value = crate::hard_alignment::evaluate(&system.patch_planes()[p], &gv);
        let b = patches.facets[p][0];
        let facet = &m.conn().boundary[b];
        let k = m.tets()[facet.tet]
            .iter()
            .position(|&x| x == facet.vertices[0])
            .unwrap();
        let c = cut.chart.tet_vertices[facet.tet][k];
        assert!((map[c][labels[b].dimension()] - value).abs() < 1e-9);
    }
}

#[test]
fn the_stage_writes_map_transitions_and_report_and_refuses_bad_parameters() {
    use polycube_pipeline::{
        Params, RoundingProgress, RunContext, Stage, StageError, StageKind, run_stage,
    };
    let Some(mut state) = extrinsic_state("double_torus.mesh") else {
        return;
    };
    state.history = vec![
        (StageKind::Cut, "spanning-tree".into()),
        (StageKind::QuaternionField, "test".into()),
        (StageKind::Rounding, "test".into()),
    ];
    state.rounding = Some(RoundingProgress {
        iterations: 1,
        label_changes: Vec::new(),
        complete: true,
    });
    let stage = crate::GregsonPoisson;
    assert_eq!(stage.info().kind, StageKind::HardAlign);
    let cancelled = std::sync::atomic::AtomicBool::new(false);
    let mut cache = None;
    let progress = |_: polycube_pipeline::Progress| {};
    let mut ctx = RunContext::new(&cancelled, &progress, &mut cache);
    let bad = Params::from_pairs([("cleanup", "maybe")]);
    assert!(matches!(
        run_stage(&stage, &state, &bad, &mut ctx),
        Err(StageError::InvalidParameter(_))
    ));
    let unknown = Params::from_pairs([("omega", "3")]);
    assert!(
        matches!(run_stage(&stage, &state, &unknown, &mut ctx), Err(StageError::InvalidParameter(m)) if m.to_string().contains("omega"))
    );
    let next = run_stage(&stage, &state, &Params::default(), &mut ctx).expect("stage II");
    assert_eq!(next.map_stage, Some(StageKind::HardAlign));
    let cut = next.cut.as_deref().unwrap();
    assert_eq!(next.transitions.as_ref().unwrap().len(), cut.patch_count);
    assert_eq!(next.map.as_ref().unwrap().len(), cut.chart.vertex_count());
    let report = &next.report["alignment"];
    assert!(report["max_error"].as_f64().unwrap() <= 1e-9);
    assert_eq!(report["patches"].as_u64().unwrap(), 14);
    assert!(
        report["inverted_tets"].is_u64() && report["corners"].is_u64() && report["edges"].is_u64()
    );
    assert!(report["cleanup"]["relabeled_facets"].is_u64());
    assert!(next.report["timings_s"]["stage2"].as_f64().unwrap() > 0.0);
    // The caller's state is untouched; cancelling refuses to run.
    assert!(state.transitions.is_none() && state.map_stage.is_none());
    cancelled.store(true, std::sync::atomic::Ordering::Relaxed);
    let mut ctx = RunContext::new(&cancelled, &progress, &mut cache);
    assert!(matches!(
        run_stage(&stage, &state, &Params::default(), &mut ctx),
        Err(StageError::Cancelled)
    ));

    // The domain: chart vertices under f, boundary facets labelled, cut sides marked.
    let domain = crate::domain_mesh(&next).unwrap();
    let m = next.mesh.mesh();
    assert_eq!(domain.positions.len(), cut.chart.vertex_count());
    assert_eq!(domain.tets.len(), m.tet_count());
    assert_eq!(
        domain.facets.len(),
        m.conn().boundary.len() + 2 * cut.cut_facets.len()
    );
    assert!(
        domain.facet_labels[..m.conn().boundary.len()]
            .iter()
            .all(|&l| (0..6).contains(&l))
    );
    assert!(
        domain.facet_labels[m.conn().boundary.len()..]
            .iter()
            .all(|&l| l == crate::domain::CUT_SIDE_LABEL)
    );
    let path = std::env::temp_dir().join(format!("hard-align-domain-{}.vtk", std::process::id()));
    polycube_mesh::io::write_path(&domain.output(), &path).expect("domain writes");
    assert!(std::fs::metadata(&path).unwrap().len() > 1000);
    let _ = std::fs::remove_file(&path);
    assert!(crate::domain_mesh(&PipelineState::new(next.mesh.clone())).is_err());
}
