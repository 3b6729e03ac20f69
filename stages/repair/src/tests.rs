//! Repair on the shared models with synthetic quantized maps: a scaled cube
//! (a polycube map already) and a torus unrolled with a quarter twist across
//! its cut, their interior vertices shaken until many tets invert.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use polycube_mesh::{PreparedMesh, Vec3};
use polycube_pipeline::{
    CubeRotation, Params, PipelineState, RunContext, StageCache, StageError, StageKind,
};

use crate::boundary_orientation::FacetElements;
use crate::chart_gluing::ChartGluing;
use crate::foldover_free::{FoldoverFreeEnergy, Reference};
use crate::reduced_map::ReducedMap;
use crate::stage::FoldoverFree;
use crate::synthetic::{
    inverted_tets, perturb_interior, scaled_identity_state, unrolled_torus_state,
};

fn model(name: &str) -> Option<(Arc<PreparedMesh>, polycube_pipeline::Cut)> {
    let path = polycube_testkit::model_path(name)?;
    let raw = polycube_mesh::io::read_path(&path).expect("model reads");
    let mesh = Arc::new(PreparedMesh::prepare(&raw).expect("model validates"));
    let cut = polycube_cut::compute_cut(mesh.mesh()).expect("cut");
    Some((mesh, cut))
}

/// Like [`model`], but split by Sec. 3 only, without the split of chords
/// (`polycube_mesh::chords`) that `PreparedMesh::prepare` adds: a mesh with
/// interior edges between boundary vertices, which the constraints can
/// force flat.
fn model_with_chords(name: &str) -> Option<(Arc<PreparedMesh>, polycube_pipeline::Cut)> {
    let (prepared, _) = model(name)?;
    let path = polycube_testkit::models_dir().join(name);
    let raw = polycube_mesh::io::read_path(&path).expect("model reads");
    let input = polycube_mesh::TetMesh::from_raw(&raw).expect("model validates");
    let split = polycube_mesh::split_boundary_tets(&input.mesh);
    let mesh = Arc::new(PreparedMesh {
        topology: polycube_mesh::Topology::of(&split.mesh),
        split,
        ..(*prepared).clone()
    });
    assert!(polycube_mesh::chords::chord_edge_count(mesh.mesh()) > 0);
    let cut = polycube_cut::compute_cut(mesh.mesh()).expect("cut");
    Some((mesh, cut))
}

/// Runs the stage through `run_stage` with `params`.
pub(crate) fn run_repair(
    state: &PipelineState,
    params: &[(&str, &str)],
) -> Result<PipelineState, StageError> {
    let cancelled = AtomicBool::new(false);
    let progress = |_: polycube_pipeline::Progress| {};
    let mut cache: StageCache = None;
    let mut ctx = RunContext::new(&cancelled, &progress, &mut cache);
    polycube_pipeline::run_stage(
        &FoldoverFree,
        state,
        &Params::from_pairs(params.iter().copied()),
        &mut ctx,
    )
}

/// Every labelled coordinate of every boundary chart vertex is bit for bit
/// what it was.
fn assert_planes_kept(before: &PipelineState, after: &PipelineState) {
    let mesh = before.mesh.mesh();
    let cut = before.cut.as_deref().unwrap();
    let (old, new) = (
        before.map.as_deref().unwrap(),
        after.map.as_deref().unwrap(),
    );
    let labels = after.labels.as_deref().unwrap();
    let mut checked = 0;
    for (b, facet) in mesh.conn().boundary.iter().enumerate() {
        let d = labels[b].unwrap().dimension();
        let tet = mesh.tets()[facet.tet];
        for v in facet.vertices {
            let c = cut.chart.tet_vertices[facet.tet][tet.iter().position(|&u| u == v).unwrap()];
            assert_eq!(
                new[c][d], old[c][d],
                "chart vertex {c} left its plane along {d}"
            );
            checked += 1;
        }
    }
    assert!(checked > 0);
}

fn report_usize(state: &PipelineState, key: &str) -> usize {
    state.report["repair"][key]
        .as_u64()
        .unwrap_or_else(|| panic!("repair.{key} missing")) as usize
}

#[test]
fn a_shaken_cube_is_untangled_with_its_faces_in_place() {
    let Some((mesh, cut)) = model("cube.mesh") else {
        return;
    };
    let mut state = scaled_identity_state(mesh.clone(), cut, 4.0);
    perturb_interior(&mut state, 1.0, 0.35, 7);
    let before = inverted_tets(&state, state.map.as_deref().unwrap());
    assert!(
        before >= 300,
        "only {before} inverted tets of {}",
        mesh.mesh().tet_count()
    );
    let out = run_repair(&state, &[]).expect("repair runs");
    eprintln!("cube: {}", out.report["repair"]);
    assert_eq!(report_usize(&out, "inverted_before"), before);
    assert_eq!(report_usize(&out, "inverted_after"), 0);
    assert_eq!(inverted_tets(&out, out.map.as_deref().unwrap()), 0);
    assert!(out.report["repair"]["min_det_after"].as_f64().unwrap() > 0.0);
    assert_eq!(out.map_stage, Some(StageKind::Repair));
    assert!(out.has_run(StageKind::Repair));
    assert_planes_kept(&state, &out);
    // Cube corners are fixed in all three coordinates.
    let corners = [Vec3::zeros(), Vec3::new(4.0, 4.0, 4.0)];
    for c in corners {
        assert!(out.map.as_deref().unwrap().contains(&c));
    }
}

#[test]
fn repair_is_deterministic() {
    let Some((mesh, cut)) = model("cube.mesh") else {
        return;
    };
    let mut state = scaled_identity_state(mesh, cut, 4.0);
    perturb_interior(&mut state, 0.3, 0.5, 11);
    let a = run_repair(&state, &[("max_iterations", "400")]).unwrap();
    let b = run_repair(&state, &[("max_iterations", "400")]).unwrap();
    assert_eq!(a.map, b.map);
}

#[test]
fn an_injective_map_stays_injective_and_moves_little() {
    let Some((mesh, cut)) = model("cube.mesh") else {
        return;
    };
    let mut state = scaled_identity_state(mesh, cut, 4.0);
    // The exact minimizer (a scaled identity) must not move at all.
    let still = run_repair(&state, &[]).unwrap();
    assert_eq!(report_usize(&still, "inverted_before"), 0);
    let moved = still.report["repair"]["max_displacement"].as_f64().unwrap();
    assert!(moved < 1e-6, "the scaled identity moved by {moved:e}");
    // A slightly shaken map stays injective and moves back by about the shake.
    perturb_interior(&mut state, 1.0, 0.02, 3);
    assert_eq!(inverted_tets(&state, state.map.as_deref().unwrap()), 0);
    let out = run_repair(&state, &[]).unwrap();
    assert_eq!(report_usize(&out, "inverted_after"), 0);
    let moved = out.report["repair"]["max_displacement"].as_f64().unwrap();
    assert!(moved > 0.0 && moved < 0.05, "moved by {moved}");
    assert_planes_kept(&state, &out);
    let min_det = out.report["repair"]["min_det_after"].as_f64().unwrap();
    assert!(min_det > 0.5, "min det {min_det}");
}

/// The torus unrolled with a quarter twist: the two sides of its cut
/// differ by a quarter rotation about y and a translation of 10 along y.
fn twisted_torus_state() -> Option<PipelineState> {
    let (mesh, cut) = model("torus.mesh")?;
    let state = unrolled_torus_state(mesh, cut, 10.0).expect("the torus unrolls");
    let transitions = state.transitions.as_deref().unwrap();
    assert!(
        transitions
            .iter()
            .any(|t| t.rotation != CubeRotation::IDENTITY),
        "the twist shows in a transition"
    );
    assert!(transitions.iter().any(|t| t.translation.y.abs() == 10.0));
    assert_eq!(
        inverted_tets(&state, state.map.as_deref().unwrap()),
        0,
        "the twisted unrolling is injective"
    );
    Some(state)
}

#[test]
fn a_shaken_twisted_torus_is_untangled_and_its_copies_stay_glued() {
    let Some(mut state) = twisted_torus_state() else {
        return;
    };
    perturb_interior(&mut state, 1.0, 0.2, 5);
    let before = inverted_tets(&state, state.map.as_deref().unwrap());
    assert!(before >= 100, "only {before} inverted tets");
    let out = run_repair(&state, &[]).expect("repair runs");
    eprintln!("torus: {}", out.report["repair"]);
    assert_eq!(report_usize(&out, "inverted_after"), 0);
    assert_planes_kept(&state, &out);
    let cut = out.cut.as_deref().unwrap();
    let gluing =
        ChartGluing::build(out.mesh.mesh(), cut, out.transitions.as_deref().unwrap()).unwrap();
    assert_eq!(
        gluing.max_mismatch(out.map.as_deref().unwrap()),
        0.0,
        "copies follow the transitions exactly"
    );
    let copies = (0..gluing.vertex_count())
        .filter(|&c| !gluing.is_canonical(c))
        .count();
    assert!(copies > 0, "the cut has copies to check");
}

#[test]
fn the_reduced_energy_gradient_matches_finite_differences() {
    let Some(mut state) = twisted_torus_state() else {
        return;
    };
    perturb_interior(&mut state, 1.0, 0.12, 5);
    let mesh = state.mesh.mesh();
    let cut = state.cut.as_deref().unwrap();
    let map = state.map.as_deref().unwrap();
    let reduced = ReducedMap::new(
        mesh,
        cut,
        state.transitions.as_deref().unwrap(),
        state.labels.as_deref().unwrap(),
        map,
    )
    .unwrap();
    for reference in [Reference::Input, Reference::Regular] {
        let energy = FoldoverFreeEnergy::new(mesh, &cut.chart, map, 0.3, reference).unwrap();
        let eps = 0.05;
        let n = reduced.gluing.vertex_count();
        let value = |x: &[f64]| {
            let (mut c, mut p) = (Vec::new(), vec![Vec3::zeros(); n]);
            reduced.chart_positions(x, &mut c, &mut p);
            energy.value(&p, eps)
        };
        let x = reduced.initial();
        let (mut c, mut p, mut cg) = (Vec::new(), vec![Vec3::zeros(); n], vec![Vec3::zeros(); n]);
        reduced.chart_positions(&x, &mut c, &mut p);
        let e = energy.value_and_gradient(&p, eps, &mut cg);
        assert!((e - value(&x)).abs() <= 1e-12 * e.abs());
        let mut g = vec![0.0; x.len()];
        reduced.pull_back(&cg, &mut c, &mut g);
        // Variables of copied (cut) vertices and ordinary ones alike.
        let copied: Vec<usize> = (0..x.len())
            .filter(|&k| {
                let group = reduced.variables[k].0;
                (0..n).any(|cv| {
                    reduced.gluing.group_of[cv] == group && !reduced.gluing.is_canonical(cv)
                })
            })
            .take(20)
            .collect();
        assert!(!copied.is_empty());
        let sample: Vec<usize> = copied
            .into_iter()
            .chain((0..x.len()).step_by(x.len() / 40 + 1))
            .collect();
        for k in sample {
            let h = 1e-6;
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[k] += h;
            xm[k] -= h;
            let fd = (value(&xp) - value(&xm)) / (2.0 * h);
            assert!(
                (fd - g[k]).abs()
                    <= 1e-5 * (g[k].abs() + 1e-3 * g.iter().fold(0.0f64, |m, v| m.max(v.abs()))),
                "variable {k} ({reference:?}): gradient {} vs finite difference {fd}",
                g[k]
            );
        }
    }
}

#[test]
fn malformed_input_fails_cleanly() {
    let Some((mesh, cut)) = model("cube.mesh") else {
        return;
    };
    let state = scaled_identity_state(mesh, cut, 4.0);
    let failed = |s: &PipelineState, what: &str| match run_repair(s, &[]) {
        Err(StageError::Failed(msg)) => eprintln!("{what}: {msg}"),
        other => panic!(
            "{what}: expected a failure, got {:?}",
            other.map(|s| s.report.get("repair").cloned())
        ),
    };
    let mut short = state.clone();
    short.map.as_mut().unwrap().pop();
    failed(&short, "short map");
    let mut nan = state.clone();
    nan.map.as_mut().unwrap()[5].y = f64::NAN;
    failed(&nan, "NaN in the map");
    let mut unlabelled = state.clone();
    unlabelled.labels.as_mut().unwrap()[3] = None;
    failed(&unlabelled, "unlabelled facet");
    let mut few_labels = state.clone();
    few_labels.labels.as_mut().unwrap().pop();
    failed(&few_labels, "too few labels");
    let mut flipped = state.clone();
    for p in flipped.map.as_mut().unwrap() {
        p.x = -p.x;
    }
    // Well formed, but turned inside out: unusable, with the count.
    match run_repair(&flipped, &[]) {
        Err(StageError::Unusable {
            stage,
            count,
            cause,
        }) => {
            assert_eq!(stage, "repair");
            assert_eq!(count, flipped.mesh.mesh().tet_count());
            assert!(cause.contains("inside out"), "{cause}");
        }
        other => panic!(
            "mirrored map: expected unusable, got {:?}",
            other.map(|_| ())
        ),
    }
    assert!(matches!(
        run_repair(&state, &[("lambda", "2")]),
        Err(StageError::InvalidParameter(_))
    ));
    assert!(matches!(
        run_repair(&state, &[("no_such", "1")]),
        Err(StageError::InvalidParameter(_))
    ));
    let mut missing = state.clone();
    missing.map = None;
    assert!(matches!(
        run_repair(&missing, &[]),
        Err(StageError::Precondition(_))
    ));
}

#[test]
fn a_map_off_its_transitions_is_refused() {
    let Some(state) = twisted_torus_state() else {
        return;
    };
    let mut off = state.clone();
    let cut = off.cut.clone().unwrap();
    let gluing =
        ChartGluing::build(off.mesh.mesh(), &cut, off.transitions.as_deref().unwrap()).unwrap();
    let copy = (0..gluing.vertex_count())
        .find(|&c| !gluing.is_canonical(c))
        .unwrap();
    off.map.as_mut().unwrap()[copy].x += 0.1;
    assert!(matches!(run_repair(&off, &[]), Err(StageError::Failed(_))));
    let mut bad = state.clone();
    bad.transitions.as_mut().unwrap()[0].translation.y += 1.0;
    assert!(matches!(run_repair(&bad, &[]), Err(StageError::Failed(_))));
}

#[test]
fn cancellation_leaves_no_result() {
    let Some((mesh, cut)) = model("cube.mesh") else {
        return;
    };
    let mut state = scaled_identity_state(mesh, cut, 4.0);
    perturb_interior(&mut state, 1.0, 0.35, 7);
    let cancelled = AtomicBool::new(true);
    let progress = |_: polycube_pipeline::Progress| {};
    let mut cache: StageCache = None;
    let mut ctx = RunContext::new(&cancelled, &progress, &mut cache);
    use polycube_pipeline::Stage;
    assert_eq!(
        FoldoverFree.run(&state, &Params::default(), &mut ctx).err(),
        Some(StageError::Cancelled)
    );
}

#[test]
fn tets_around_an_interior_edge_in_a_boundary_plane_are_reported_as_forced() {
    let Some((mesh, cut)) = model_with_chords("cube.mesh") else {
        return;
    };
    let mut state = scaled_identity_state(mesh.clone(), cut, 4.0);
    let m = mesh.mesh();
    let conn = m.conn();
    let p = m.positions();
    // An interior edge from the face x = 0 to a vertex on the face y = 0
    // (off x = 0): pull that vertex onto x = 0 and label its facets -x, so
    // the edge lies in the plane x = 0 and its ring cannot all be positive.
    let on_x0 = |v: usize| p[v].x == 0.0;
    let (edge, v) = (0..conn.edges.len())
        .filter(|&e| !conn.edge_on_boundary[e])
        .find_map(|e| {
            let [a, b] = conn.edges[e];
            let candidate = |u: usize, w: usize| {
                on_x0(u)
                    && conn.vertex_on_boundary[w]
                    && p[w].y == 0.0
                    && p[w].x > 0.0
                    && p[w].z > 0.0
                    && p[w].z < 1.0
            };
            if candidate(a, b) {
                Some((e, b))
            } else if candidate(b, a) {
                Some((e, a))
            } else {
                None
            }
        })
        .expect("the cube mesh has an interior edge from x = 0 to y = 0");
    let cut = state.cut.clone().unwrap();
    for (c, &origin) in cut.chart.vertex_origin.iter().enumerate() {
        if origin == v {
            state.map.as_mut().unwrap()[c].x = 0.0;
        }
    }
    for (b, facet) in conn.boundary.iter().enumerate() {
        if facet.vertices.contains(&v) {
            state.labels.as_mut().unwrap()[b] = Some(polycube_pipeline::Axis::NegX);
        }
    }
    let reduced = ReducedMap::new(
        m,
        &cut,
        state.transitions.as_deref().unwrap(),
        state.labels.as_deref().unwrap(),
        state.map.as_deref().unwrap(),
    )
    .unwrap();
    let forced = crate::forced_degeneracy::forced_degeneracy(m, &cut, &reduced);
    assert!(forced.flat_edges >= 1, "{forced:?}");
    let ring: Vec<usize> = (0..m.tet_count())
        .filter(|&t| conn.tet_edges[t].contains(&edge))
        .collect();
    assert!(
        ring.iter().all(|t| forced.tets.binary_search(t).is_ok()),
        "ring {ring:?} not all in {:?}",
        forced.tets
    );
    // Forced flat, they stay inverted: the stage refuses to hand the map on
    // and names the count, unless asked to.
    match run_repair(&state, &[]) {
        Err(StageError::Unusable { count, .. }) => assert!(count >= 1),
        other => panic!("expected unusable, got {:?}", other.map(|_| ())),
    }
    let out = run_repair(&state, &[("allow_inverted", "true")]).expect("repair runs");
    eprintln!("forced: {}", out.report["repair"]);
    assert!(report_usize(&out, "forced_tets") >= ring.len());
    assert_eq!(
        report_usize(&out, "inverted_after"),
        report_usize(&out, "inverted_after_forced")
    );
    assert_planes_kept(&state, &out);
}

#[test]
fn a_boundary_folded_over_in_its_plane_is_unfolded() {
    let Some((mesh, cut)) = model("cube.mesh") else {
        return;
    };
    let mut state = scaled_identity_state(mesh.clone(), cut, 4.0);
    let m = mesh.mesh();
    let conn = m.conn();
    let p = m.positions();
    // A vertex inside the face z = 0 pushed in the plane past a neighbour
    // on that face: the facets around it fold over, tets invert.
    let inside =
        |v: usize| p[v].z == 0.0 && p[v].x > 0.1 && p[v].x < 0.9 && p[v].y > 0.1 && p[v].y < 0.9;
    let (v, w) = conn
        .edges
        .iter()
        .filter(|_| true)
        .find_map(|&[a, b]| (inside(a) && inside(b)).then_some((a, b)))
        .expect("the face z = 0 has an edge inside it");
    let target = {
        let map = state.map.as_deref().unwrap();
        let c = |u: usize| cut_copy(&state, u);
        map[c(w)] + (map[c(w)] - map[c(v)]) * 0.5
    };
    let cut = state.cut.clone().unwrap();
    for (c, &origin) in cut.chart.vertex_origin.iter().enumerate() {
        if origin == v {
            state.map.as_mut().unwrap()[c] = target;
        }
    }
    let out = run_repair(&state, &[]).expect("repair runs");
    eprintln!("folded: {}", out.report["repair"]);
    assert!(report_usize(&out, "folded_facets_before") >= 1);
    assert_eq!(report_usize(&out, "folded_facets_after"), 0);
    assert_eq!(report_usize(&out, "inverted_after"), 0);
    assert_eq!(report_usize(&out, "forced_folded_facets"), 0);
    assert_eq!(report_usize(&out, "nonplanar_facets"), 0);
    assert_planes_kept(&state, &out);
}

/// A chart copy of mesh vertex `v`.
fn cut_copy(state: &PipelineState, v: usize) -> usize {
    let cut = state.cut.as_deref().unwrap();
    cut.chart
        .vertex_origin
        .iter()
        .position(|&o| o == v)
        .unwrap()
}

#[test]
fn the_boundary_facet_energy_gradient_matches_finite_differences() {
    let Some((mesh, cut)) = model("cube.mesh") else {
        return;
    };
    let mut state = scaled_identity_state(mesh.clone(), cut, 4.0);
    perturb_interior(&mut state, 1.0, 0.2, 3);
    let (m, cut) = (mesh.mesh(), state.cut.as_deref().unwrap());
    let (map, labels) = (
        state.map.as_deref().unwrap(),
        state.labels.as_deref().unwrap(),
    );
    let transitions = state.transitions.as_deref().unwrap();
    let reduced = ReducedMap::new(m, cut, transitions, labels, map).unwrap();
    let mut energy = FoldoverFreeEnergy::new(m, &cut.chart, map, 0.3, Reference::Input).unwrap();
    let scale = energy.reference_scale();
    let facets = FacetElements::new(m, &cut.chart, labels, &reduced, map, scale).unwrap();
    // Every facet of the cube lies in its plane; corners and edge lines
    // leave some facets fixed, but none has all three corners on one line.
    assert_eq!(facets.len(), m.conn().boundary.len());
    assert!(facets.folded(map).is_empty());
    // Only the facets' terms: the tets out, so their gradient is all there is.
    energy.exclude(&(0..m.tet_count()).collect::<Vec<_>>());
    energy.add_boundary_facets(facets);
    let n = reduced.gluing.vertex_count();
    let eps = 0.05;
    let value = |x: &[f64]| energy.value(&reduced.map(x), eps);
    // Free coordinates shaken, boundary ones (in their planes) included, so
    // facets are distorted and the gradient is far from zero.
    let x: Vec<f64> = reduced
        .initial()
        .iter()
        .enumerate()
        .map(|(k, v)| v + 0.05 * (k as f64 * 1.7).sin())
        .collect();
    let mut cg = vec![Vec3::zeros(); n];
    let e = energy.value_and_gradient(&reduced.map(&x), eps, &mut cg);
    assert!((e - value(&x)).abs() <= 1e-12 * e.abs());
    // The facets' terms, computed on all threads, against one loop.
    let (fm, positions) = (energy.boundary_facets(), reduced.map(&x));
    let (mut serial, mut serial_e) = (vec![Vec3::zeros(); n], 0.0);
    for k in 0..fm.len() {
        let (ek, gk) = crate::foldover_free::tet_energy(&fm.jacobian(k, &positions), eps, 0.3);
        serial_e += fm.weight(k) * ek;
        fm.add_gradient(k, &(gk * fm.weight(k)), &mut serial);
    }
    assert!((serial_e - e).abs() <= 1e-12 * e.abs());
    assert!(
        serial
            .iter()
            .zip(&cg)
            .all(|(a, b)| (a - b).norm() <= 1e-12 * (1.0 + a.norm()))
    );
    let mut g = vec![0.0; x.len()];
    reduced.pull_back(&cg, &mut Vec::new(), &mut g);
    let on_boundary = &m.conn().vertex_on_boundary;
    let boundary: Vec<usize> = (0..x.len())
        .filter(|&k| {
            on_boundary[cut.chart.vertex_origin[reduced.gluing.canonical[reduced.variables[k].0]]]
        })
        .step_by(7)
        .take(40)
        .collect();
    assert!(boundary.len() >= 20);
    let largest = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(largest > 0.0);
    for k in boundary {
        let h = 1e-4;
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[k] += h;
        xm[k] -= h;
        let fd = (value(&xp) - value(&xm)) / (2.0 * h);
        assert!(
            (fd - g[k]).abs() <= 1e-5 * (g[k].abs() + 1e-3 * largest),
            "variable {k}: gradient {} vs finite difference {fd}",
            g[k]
        );
    }
}

#[test]
fn a_run_goes_past_its_first_cap_only_when_near_injective() {
    use crate::foldover_free::{Extension, StopReason, UntangleOptions};
    let Some((mesh, cut)) = model("cube.mesh") else {
        return;
    };
    let mut state = scaled_identity_state(mesh, cut, 4.0);
    perturb_interior(&mut state, 1.0, 0.35, 7);
    let run = |options: &UntangleOptions| {
        let trace = std::cell::RefCell::new(Vec::new());
        let record = |s: &crate::foldover_free::UntangleStatus| {
            trace.borrow_mut().push((s.iterations, s.inverted));
        };
        let out = crate::stage::repair(&state, options, &|| Ok(()), &record).expect("repair runs");
        (out, trace.into_inner())
    };
    // Two iterations per value of eps, so that tets stay inverted over
    // several values: caps to choose from.
    let until_injective = UntangleOptions {
        stop_when_injective: true,
        inner_iterations: 2,
        ..UntangleOptions::default()
    };
    let (whole, trace) = run(&until_injective);
    let needed = whole.result.after.iterations;
    assert_eq!(whole.result.stop, StopReason::Injective);
    // The first cap where one value of eps ends with tets still inverted,
    // the last such before the end.
    let &(after, _) = trace
        .iter()
        .rev()
        .find(|&&(_, inverted)| inverted > 0)
        .expect("tets inverted after the first value of eps");
    assert!(after >= 4 && after < needed, "{after} of {needed}");
    // A cap at the end of a value of eps: there the run stops exactly as a
    // plain cap would stop it when too many tets are left, and goes on to
    // the whole run's end when few enough are.
    let (plain, _) = run(&UntangleOptions {
        max_iterations: after,
        ..until_injective.clone()
    });
    let left = plain.result.after.inverted;
    let before = plain.result.before.inverted;
    assert!(left > 0 && left < before, "{left} of {before} left");
    let extended = |fraction: f64, few: usize| {
        run(&UntangleOptions {
            extension: Some(Extension {
                after,
                fraction,
                few,
            }),
            ..until_injective.clone()
        })
        .0
    };
    let too_many = extended(0.99 * left as f64 / before as f64, left - 1);
    assert_eq!(too_many.result.stop, StopReason::IterationCap);
    assert_eq!(too_many.result.after.iterations, after);
    assert_eq!(too_many.map, plain.map);
    // Few enough either as a fraction of those at the start or as a count.
    for near in [
        extended(left as f64 / before as f64, 0),
        extended(0.0, left),
    ] {
        assert_eq!(near.result.stop, StopReason::Injective);
        assert_eq!(near.result.after.iterations, needed);
        assert_eq!(near.map, whole.map);
    }
}
