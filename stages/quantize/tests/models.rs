//! Quantization on the shared models after the real stage I and stage II:
//! integrality, no collapsed patch, the same hex count for a moved input,
//! the chair's legs at a coarse scale, re-runs, and refusals.

use std::sync::atomic::AtomicBool;

use polycube_pipeline::{
    Params, PipelineState, Progress, RunContext, Stage, StageCache, StageError,
};
use polycube_quantize::GreedyMip;

use common::{check_quantized, moved, raw, run, run_cached, shared_stage2, stage2_of};

mod common;

fn params(pairs: &[(&str, &str)]) -> Params {
    Params::from_pairs(pairs.iter().copied())
}

fn section(state: &PipelineState) -> &serde_json::Value {
    &state.report["quantization"]
}

/// Quantizes, checks the result independently and returns it with its
/// patch areas and domain volume.
fn quantize(
    state: &PipelineState,
    p: &Params,
    cache: &mut StageCache,
) -> (PipelineState, Vec<f64>, f64) {
    let q = run_cached(&GreedyMip, state, p, cache).expect("quantization runs");
    let (areas, volume) = check_quantized(&q);
    let s = section(&q);
    assert!((volume - s["hexes_expected"].as_f64().unwrap()).abs() < 1e-6);
    assert_eq!(s["collapsed_patches"], 0, "{s}");
    assert!(
        areas.iter().all(|&a| a >= 1.0 - 1e-9),
        "a patch smaller than one grid square: {areas:?}"
    );
    (q, areas, volume)
}

#[test]
fn c_shape_gets_integral_planes_and_reruns_the_same_from_cache_or_without() {
    let Some(state) = shared_stage2("c_shape.mesh") else {
        return;
    };
    let mut cache = None;
    let (q, areas, volume) = quantize(&state, &Params::default(), &mut cache);
    let s = section(&q);
    eprintln!("c_shape: {s}");
    assert_eq!(s["cached"], false);
    assert_eq!(s["map_source"], "hard_align");
    assert_eq!(areas.len(), 10);
    // A polycube with integer planes holds a whole number of unit cubes,
    // about as many as the default asks for.
    assert!((volume - volume.round()).abs() < 1e-6, "volume {volume}");
    assert!(
        (2000.0..4000.0).contains(&volume),
        "volume {volume} for a target of 3000"
    );
    assert_eq!(s["inverted_tets"], 0);

    // Another scale on the same cache reuses the prepared problem.
    let (coarse, _, coarse_volume) = quantize(&state, &params(&[("hexes", "300")]), &mut cache);
    assert_eq!(section(&coarse)["cached"], true);
    assert!(coarse_volume < volume / 4.0);

    // Quantizing the quantized state again: the runner drops the map, so
    // the problem is rebuilt from the field; the result is the same.
    let mut fresh = None;
    let (again, _, again_volume) = quantize(&q, &Params::default(), &mut fresh);
    assert_eq!(section(&again)["map_source"], "field_poisson");
    assert_eq!(again_volume.round(), volume.round());
    let (a, b) = (again.map.as_ref().unwrap(), q.map.as_ref().unwrap());
    let largest = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).amax())
        .fold(0.0, f64::max);
    assert!(largest < 1e-6, "the re-run moved a vertex by {largest}");
}

#[test]
fn the_quantized_c_shape_extracts_to_as_many_hexes_as_expected() {
    let Some(state) = shared_stage2("c_shape.mesh") else {
        return;
    };
    let (q, _, volume) = quantize(&state, &Params::default(), &mut None);
    let h = run(&polycube_hexex::ExtractHex, &q, &Params::default()).expect("extraction runs");
    let hex = &h.report["hex"];
    eprintln!("c_shape hexes: {}", hex["hexes"]);
    assert_eq!(hex["hexes"].as_f64().unwrap(), volume.round());
    assert_eq!(hex["closed_manifold"], true);
}

#[test]
fn torus_translation_is_integral_and_nothing_collapses() {
    let Some(state) = shared_stage2("torus.mesh") else {
        return;
    };
    let (q, areas, volume) = quantize(&state, &Params::default(), &mut None);
    eprintln!("torus: {}", section(&q));
    let t = q.transitions.as_ref().unwrap();
    assert_eq!(t.len(), 1);
    // Unrolled: the translation is the bar's length, many grid units.
    assert!(t[0].translation.amax() >= 10.0, "{:?}", t[0].translation);
    assert_eq!(areas.len(), 4);
    assert!(volume > 1000.0);
    // The extraction identifies grid points across the cut through the
    // integral translation; as in the pipeline, the map is repaired first
    // (stage II may leave a few tets inverted, which is repair's business).
    let repaired =
        run(&polycube_repair::FoldoverFree, &q, &Params::default()).expect("repair runs");
    assert_eq!(repaired.report["repair"]["inverted_after"], 0);
    let h =
        run(&polycube_hexex::ExtractHex, &repaired, &Params::default()).expect("extraction runs");
    let hex = &h.report["hex"];
    eprintln!("torus hex: {hex}");
    assert_eq!(hex["closed_manifold"], true);
    assert_eq!(hex["hexes"].as_f64().unwrap(), volume.round());
}

#[test]
fn a_moved_input_gets_the_same_scale_and_hex_count() {
    let Some(state) = shared_stage2("c_shape.mesh") else {
        return;
    };
    let Some(r) = raw("c_shape.mesh") else { return };
    let g = nalgebra::Rotation3::from_euler_angles(0.4, -1.2, 2.1).into_inner();
    let turned = stage2_of(&moved(&r, &g, polycube_mesh::Vec3::new(3.0, -7.5, 11.0)));
    let (a, _, va) = quantize(&state, &Params::default(), &mut None);
    let (b, _, vb) = quantize(&turned, &Params::default(), &mut None);
    let (sa, sb) = (section(&a), section(&b));
    eprintln!("c_shape: {sa}\nturned: {sb}");
    let (ua, ub) = (sa["scale"].as_f64().unwrap(), sb["scale"].as_f64().unwrap());
    assert!((ua - ub).abs() < 1e-6 * ua, "scales {ua} and {ub}");
    assert_eq!(va.round(), vb.round(), "hex counts {va} and {vb}");
}

#[test]
fn the_chair_keeps_its_legs_at_a_coarse_scale() {
    let Some(state) = shared_stage2("chair.mesh") else {
        return;
    };
    // Legs 0.2 thick at a grid unit of 0.5: plain rounding squashes them.
    let coarse = params(&[("scale", "0.5")]);
    let (q, areas, volume) = quantize(&state, &coarse, &mut None);
    let s = section(&q);
    eprintln!("chair at scale 0.5: {s}");
    assert!(s["order_constraints"].as_u64().unwrap() > 0);
    assert!(
        s["pushed_by_order"].as_u64().unwrap() > 0,
        "the constraints had to act"
    );
    // The four leg bottoms (input facets at z = 0) are four patches, each
    // at least one grid square.
    let structure = polycube_pipeline::labeling::state_label_structure(&q).unwrap();
    let mesh = q.mesh.mesh();
    let mut feet: Vec<usize> = mesh
        .conn()
        .boundary
        .iter()
        .enumerate()
        .filter(|(_, b)| {
            b.vertices
                .iter()
                .all(|&v| mesh.positions()[v].z.abs() < 1e-9)
        })
        .map(|(i, _)| structure.patch_of[i])
        .collect();
    feet.sort_unstable();
    feet.dedup();
    assert_eq!(feet.len(), 4, "four feet");
    assert!(
        feet.iter().all(|&p| areas[p] >= 1.0 - 1e-9),
        "feet {:?}",
        feet.iter().map(|&p| areas[p]).collect::<Vec<_>>()
    );
    assert!(volume >= 20.0);

    // Without the order constraints the same rounding loses parts.
    let loose = params(&[("scale", "0.5"), ("keep_order", "false")]);
    let l = run(&GreedyMip, &state, &loose).expect("runs");
    let collapsed = section(&l)["collapsed_patches"].as_u64().unwrap();
    eprintln!(
        "chair at scale 0.5 without order constraints: {}",
        section(&l)
    );
    assert!(
        collapsed > 0,
        "without the constraints the chair's legs collapse"
    );
}

#[test]
fn quantization_refuses_bad_orders_and_parameters_and_stops_when_cancelled() {
    let Some(state) = shared_stage2("c_shape.mesh") else {
        return;
    };
    let mut early = state.clone();
    early.invalidate_from(polycube_pipeline::StageKind::HardAlign);
    assert!(matches!(
        run(&GreedyMip, &early, &Params::default()),
        Err(StageError::Precondition(_))
    ));
    for bad in [
        &[("hexes", "-3")][..],
        &[("scale", "1"), ("hexes", "10")],
        &[("scale", "1e-5")],
        &[("tolerance", "1")],
    ] {
        let e = run(&GreedyMip, &state, &params(bad));
        assert!(
            matches!(e, Err(StageError::InvalidParameter(_))),
            "{bad:?}: {e:?}"
        );
    }
    let cancelled = AtomicBool::new(true);
    let sink = |_: Progress| {};
    let mut cache = None;
    let e = GreedyMip.run(
        &state,
        &Params::default(),
        &mut RunContext::new(&cancelled, &sink, &mut cache),
    );
    assert_eq!(e.err(), Some(StageError::Cancelled));
}

/// Every shared model stage II handles, at the default scale and a coarse one.
#[test]
#[ignore = "stage I on every model: several minutes"]
fn every_model_quantizes_without_a_collapsed_patch() {
    for name in [
        "cube.mesh",
        "sphere.mesh",
        "c_shape.mesh",
        "twisted_bar.mesh",
        "bent_tube.mesh",
        "torus.mesh",
        "square_torus.mesh",
        "nut.mesh",
        "l_bracket.mesh",
        "double_torus.mesh",
        "rocker.mesh",
        "hollow_box.mesh",
        "chair.mesh",
        "knot.mesh",
    ] {
        let Some(state) = common::stage2(name) else {
            continue;
        };
        let mut cache = None;
        for p in [Params::default(), params(&[("hexes", "200")])] {
            let (q, _, volume) = quantize(&state, &p, &mut cache);
            let s = section(&q);
            eprintln!(
                "{name} {:?}: scale {} hexes {volume} collapsed {} inverted {} (stage II {}) variables {} rounds {} constraints {} pushed {} conflicts {}",
                p.0,
                s["scale"],
                s["collapsed_patches"],
                s["inverted_tets"],
                s["inverted_tets_before"],
                s["variables"],
                s["rounds"],
                s["order_constraints"],
                s["pushed_by_order"],
                s["order_conflicts"]
            );
        }
    }
}
