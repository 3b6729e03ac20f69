//! The `improve_hex` stage in the pipeline (issue 6 item 6): on the sphere,
//! whose raw hex mesh has hexes squeezed flat where polycube edges lie on the
//! smooth surface, every stage runs through `run_stage` with the built-in
//! registry; the final mesh is all positive, its boundary on the input
//! surface, the `extraction` section keeps the raw numbers while `hex`
//! describes the final mesh (as the quality report measures it afresh), a
//! second run starts from the extracted mesh again, and `enabled = false`
//! passes it through.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use polycube_improve_hex::{
    DEFAULT_FEATURE_ANGLE, GOOD_MEAN, HAUSDORFF_TARGET, Surface, SurfaceQuery,
};
use polycube_pipeline::{
    Params, PipelineState, Progress, RunContext, StageCache, StageError, StageKind, run_stage,
};
use serde_json::json;

fn model(name: &str) -> Option<PathBuf> {
    polycube_testkit::model_path(&format!("{name}.mesh"))
}

fn run(
    kind: StageKind,
    state: &PipelineState,
    params: &Params,
) -> Result<PipelineState, StageError> {
    let registry = polycube_engine::builtin_registry();
    let stage = registry.get(kind, "").expect("a built-in default");
    let cancelled = AtomicBool::new(false);
    let sink = |_: Progress| {};
    let mut cache: StageCache = None;
    run_stage(
        stage.as_ref(),
        state,
        params,
        &mut RunContext::new(&cancelled, &sink, &mut cache),
    )
}

/// The sphere, run through every stage before improve_hex (`None` without
/// the shared models).
fn extracted_sphere() -> Option<(Arc<polycube_mesh::PreparedMesh>, PipelineState)> {
    extracted("sphere")
}

/// A shared model run through every stage before improve_hex.
fn extracted(name: &str) -> Option<(Arc<polycube_mesh::PreparedMesh>, PipelineState)> {
    extracted_with(name, &Params::default())
}

/// [`extracted`] with `quantize_params` for quantization.
fn extracted_with(
    name: &str,
    quantize_params: &Params,
) -> Option<(Arc<polycube_mesh::PreparedMesh>, PipelineState)> {
    let path = model(name)?;
    let raw = polycube_mesh::io::read_path(&path).unwrap();
    let mesh = Arc::new(polycube_mesh::PreparedMesh::prepare(&raw).unwrap());
    let mut state = PipelineState::new(mesh.clone());
    for kind in StageKind::ALL
        .into_iter()
        .filter(|k| *k < StageKind::ImproveHex)
    {
        let params = if kind == StageKind::Quantize {
            quantize_params.clone()
        } else {
            Params::default()
        };
        state = run(kind, &state, &params).unwrap();
    }
    Some((mesh, state))
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// `hex` is the written mesh's, as the quality report measures it afresh,
/// with the keys extraction writes; `improve_hex.final` agrees with it.
fn assert_hex_describes_the_final_mesh(improved: &PipelineState, input: &polycube_mesh::TetMesh) {
    let written = improved.hex.clone().unwrap();
    let hex_section = &improved.report["hex"];
    let extraction = &improved.report["extraction"];
    let fresh = polycube_hexex::quality_report(&written, input);
    for (key, value) in fresh.to_json().as_object().unwrap() {
        assert_eq!(&hex_section[key], value, "hex.{key}");
    }
    assert_eq!(
        hex_section["histogram"],
        polycube_hexex::histogram_json(&fresh.quality)
    );
    assert_eq!(
        hex_section["boundary_patches"],
        polycube_hexex::boundary_patches_json(&written.boundary)
    );
    assert_eq!(hex_section["vertices"], written.positions.len());
    let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    assert_eq!(keys(hex_section), keys(extraction));
    assert_ne!(
        hex_section["scaled_jacobian"],
        extraction["scaled_jacobian"]
    );
    assert_eq!(
        improved.report["improve_hex"]["final"],
        polycube_improve_hex::figures(&fresh)
    );
}

#[test]
fn the_sphere_ends_all_positive_with_its_boundary_on_the_input() {
    let Some((mesh, state)) = extracted_sphere() else {
        return;
    };
    let extracted = state.hex.clone().unwrap();
    let extraction = state.report["extraction"].clone();
    assert_eq!(
        state.report["hex"], extraction,
        "before improve_hex they agree"
    );

    let improved = run(StageKind::ImproveHex, &state, &Params::default()).unwrap();
    let s = &improved.report["improve_hex"];
    println!("sphere improve_hex: raw {} final {}", s["raw"], s["final"]);
    assert_eq!(
        improved.report["extraction"], extraction,
        "the extraction section keeps the raw numbers"
    );
    assert_eq!(
        f(&s["raw"]["min_scaled_jacobian"]),
        f(&extraction["min_scaled_jacobian"])
    );
    // The raw figures are the extraction's, taken over rather than measured again.
    let raw_report = polycube_hexex::quality_report(&extracted, mesh.mesh());
    assert_eq!(s["raw"], polycube_improve_hex::figures(&raw_report));
    assert_hex_describes_the_final_mesh(&improved, mesh.mesh());
    let final_min = f(&s["final"]["min_scaled_jacobian"]);
    assert!(final_min > 0.0, "final min scaled Jacobian {final_min}");
    assert_eq!(f(&s["final"]["negative_scaled_jacobian"]), 0.0);
    assert_eq!(s["final"]["closed_manifold"], true);
    let hex = improved.hex.clone().unwrap();
    assert!(Arc::ptr_eq(improved.raw_hex.as_ref().unwrap(), &extracted));
    let quads = s["raw"]["boundary_quads"].as_u64().unwrap() as usize;
    if s["padded"] == true {
        assert_eq!(hex.hexes.len(), extracted.hexes.len() + quads);
    } else {
        assert_eq!(hex.hexes.len(), extracted.hexes.len());
    }
    // Boundary vertices on the input surface: sliding ones to 1e-9 of the
    // diagonal, so no farther than the extracted boundary was.
    let surface = Surface::of_input(mesh.mesh(), DEFAULT_FEATURE_ANGLE);
    let query = SurfaceQuery::new(&surface);
    let worst = |h: &polycube_mesh::HexMesh| {
        let mut hint = 0;
        polycube_hexex::hex_boundary(h)
            .quads
            .iter()
            .flatten()
            .map(|&v| query.distance(&h.positions[v], &mut hint))
            .fold(0.0, f64::max)
    };
    assert!(
        worst(&hex) <= worst(&extracted) + 1e-9,
        "{} vs {}",
        worst(&hex),
        worst(&extracted)
    );
    let slid = f(&s["smoothing"]["max_sliding_distance_rel"]);
    assert!(slid < 1e-9, "{slid}");

    // Running it again starts from the extracted mesh, not the padded one.
    let again = run(StageKind::ImproveHex, &improved, &Params::default()).unwrap();
    assert_eq!(again.hex.as_ref().unwrap().hexes.len(), hex.hexes.len());
    assert!(Arc::ptr_eq(again.raw_hex.as_ref().unwrap(), &extracted));
    assert_eq!(
        again.report["hex"]["scaled_jacobian"],
        improved.report["hex"]["scaled_jacobian"]
    );

    // Switched off: the extracted mesh passes through, reported on both sides.
    let off = Params::from_pairs([("enabled", "false")]);
    let passed = run(StageKind::ImproveHex, &improved, &off).unwrap();
    assert!(Arc::ptr_eq(passed.hex.as_ref().unwrap(), &extracted));
    let p = &passed.report["improve_hex"];
    assert_eq!(p["enabled"], false);
    assert_eq!(p["raw"], p["final"]);
    assert_eq!(passed.report["hex"], extraction);

    // Bad parameters are refused and leave the state as it was.
    for bad in [
        ("pad", "sometimes"),
        ("depth", "1.5"),
        ("smoothing", "true"),
    ] {
        let err = run(StageKind::ImproveHex, &improved, &Params::from_pairs([bad])).unwrap_err();
        assert!(
            matches!(err, StageError::InvalidParameter(_)),
            "{bad:?}: {err}"
        );
    }
    // Re-running extraction drops the improved mesh with the raw one.
    let re = run(StageKind::ExtractHex, &improved, &Params::default()).unwrap();
    assert!(re.raw_hex.is_none() && !re.report.contains_key("improve_hex"));
    assert_eq!(re.report["hex"]["hexes"], extraction["hexes"]);
}

#[test]
fn the_worst_hex_ascent_lifts_the_spheres_minimum_and_keeps_the_boundary_on_the_input() {
    let Some((mesh, state)) = extracted_sphere() else {
        return;
    };
    let without = run(
        StageKind::ImproveHex,
        &state,
        &Params::from_pairs([("raise_rounds", "0")]),
    )
    .unwrap();
    let with = run(StageKind::ImproveHex, &state, &Params::default()).unwrap();
    let min = |s: &PipelineState| f(&s.report["improve_hex"]["final"]["min_scaled_jacobian"]);
    let ascent = &with.report["improve_hex"]["worst_hex_ascent"];
    println!(
        "sphere: min scaled Jacobian {:.3} without the ascent, {:.3} with it ({ascent})",
        min(&without),
        min(&with)
    );
    assert!(without.report["improve_hex"]["worst_hex_ascent"].is_null());
    // Measured 0.30 without and 0.60 with (the raise_below default).
    assert!(min(&with) >= 0.5, "{}", min(&with));
    assert!(min(&with) > min(&without) + 0.1);
    assert_eq!(f(&ascent["min_scaled_jacobian"][1]), min(&with));
    assert!(ascent["moves"].as_u64().unwrap() > 0);
    let surface = Surface::of_input(mesh.mesh(), DEFAULT_FEATURE_ANGLE);
    let query = SurfaceQuery::new(&surface);
    let mut hint = 0;
    let hex = with.hex.as_ref().unwrap();
    for v in polycube_hexex::hex_boundary(hex).quads.iter().flatten() {
        let d = query.distance(&hex.positions[*v], &mut hint);
        assert!(d < 1e-9, "boundary vertex {v} is {d} off the input surface");
    }
    let bad = Params::from_pairs([("raise_below", "0")]);
    assert!(run(StageKind::ImproveHex, &state, &bad).is_err());
}

/// The hollow box's raw mesh is poor only around its void: the layer there
/// alone (ending at the outer box's convex edges) beats both no layer and the
/// whole layer on the worst hex, and adds fewer hexes.
#[test]
fn the_hollow_box_is_padded_around_its_void_only() {
    let Some((mesh, state)) = extracted("hollow_box") else {
        return;
    };
    let improved = run(StageKind::ImproveHex, &state, &Params::default()).unwrap();
    let section = &improved.report["improve_hex"];
    let tried = &section["candidates"];
    let local = f(&tried["locally_padded_min_scaled_jacobian"]);
    assert!(local > f(&tried["unpadded_min_scaled_jacobian"]), "{tried}");
    // It reaches both targets, so the whole layer is not even tried.
    assert!(local >= 0.3, "{tried}");
    assert!(f(&tried["locally_padded_mean_scaled_jacobian"]) >= GOOD_MEAN);
    assert!(tried.get("padded_min_scaled_jacobian").is_none(), "{tried}");
    assert_eq!(section["padding"]["local"], true);
    let raw = state.hex.as_ref().unwrap();
    let written = improved.hex.clone().unwrap();
    let boundary = polycube_hexex::hex_boundary(&written);
    assert!(boundary.closed_manifold());
    let new_hexes = written.hexes.len() - raw.hexes.len();
    assert_eq!(
        new_hexes as u64,
        section["padding"]["new_hexes"].as_u64().unwrap()
    );
    assert!(new_hexes < polycube_hexex::hex_boundary(raw).quads.len() / 2);
    assert_eq!(f(&section["final"]["min_scaled_jacobian"]), local);
    // Every boundary face keeps a tag from the extracted mesh.
    assert_eq!(written.boundary, written.tagged_boundary());
    assert!(
        written
            .boundary
            .iter()
            .all(|b| b.patch != polycube_mesh::hex_mesh::NO_PATCH)
    );
    assert_hex_describes_the_final_mesh(&improved, mesh.mesh());
}

/// The coarse rocker (robustPolycube's 1329 hexes): neither the unpadded nor
/// the local candidate reaches both targets, so the whole layer is tried
/// too. Its worst hex is better, but the local one's reaches the target
/// too, so the mean, the target both miss, decides: the local layer's wins.
/// Its boundary misses the Hausdorff target, and the far snap (see below)
/// meets it with every hex still above 0.3, so that mesh is written, with
/// the mean ascent.
#[test]
fn the_whole_layer_is_tried_when_no_other_candidate_reaches_both_targets() {
    let Some((_, state)) = extracted_with("rocker", &Params::from_pairs([("hexes", "1329")]))
    else {
        return;
    };
    let improved = run(StageKind::ImproveHex, &state, &Params::default()).unwrap();
    let section = &improved.report["improve_hex"];
    let tried = &section["candidates"];
    for name in ["unpadded", "locally_padded"] {
        let reached = f(&tried[format!("{name}_min_scaled_jacobian")]) >= 0.3
            && f(&tried[format!("{name}_mean_scaled_jacobian")]) >= GOOD_MEAN;
        assert!(!reached, "{name}: {tried}");
    }
    let [whole, local] = ["padded", "locally_padded"].map(|name| {
        let min = f(&tried[format!("{name}_min_scaled_jacobian")]);
        (min, f(&tried[format!("{name}_mean_scaled_jacobian")]))
    });
    assert!(whole.0 > local.0 && local.0 >= 0.3, "{tried}");
    assert!(local.1 > whole.1 && local.1 < GOOD_MEAN, "{tried}");
    assert_eq!(section["padding"]["local"], true);
    // The boundary is 1.21% off the input, past the Hausdorff target, and
    // the snap reaching the web's corner brings it within (0.92%); its
    // worst hex is lower (0.309 against 0.317) but still above the target,
    // and after the mean ascent, which both get since both means are below
    // GOOD_MEAN, both means reach it: the far snap's mesh is written.
    let reach = &section["crease_snapping"]["reach_corners"];
    assert_eq!(
        (&reach["snapped"], &reach["kept"]),
        (&json!(true), &json!(true)),
        "{reach}"
    );
    let reached = f(&tried["reaching_corners_min_scaled_jacobian"]);
    assert!(reached < local.0 - 0.001 && reached >= 0.3, "{tried}");
    let reached_mean = f(&tried["reaching_corners_mean_scaled_jacobian"]);
    assert!(reached_mean < local.1 - 0.001, "{tried}");
    assert!(f(&reach["hausdorff_rel"][0]) > HAUSDORFF_TARGET, "{reach}");
    assert!(f(&reach["hausdorff_rel"][1]) <= HAUSDORFF_TARGET, "{reach}");
    // The written mesh's mean ascent starts from the far snap's mean (the
    // report sums it again in its own order) and ends with the written one's.
    let ascent = &section["mean_ascent"];
    let [start, end] = [0, 1].map(|i| f(&ascent["mean_scaled_jacobian"][i]));
    assert!(
        (start - reached_mean).abs() < 1e-12,
        "{start} against {reached_mean}"
    );
    let kept = f(&section["final"]["mean_scaled_jacobian"]);
    assert!((kept - end).abs() < 1e-12, "{kept} against {end}");
    assert!(kept >= GOOD_MEAN, "{kept}");
    // Every target of the written mesh met.
    let hex = &improved.report["hex"];
    assert!(f(&hex["min_scaled_jacobian"]) >= 0.3, "{hex}");
    assert!(f(&hex["hausdorff_rel"]) <= HAUSDORFF_TARGET, "{hex}");
    // The far snap was made ahead, beside the usual candidates; made after
    // them instead, it is the same mesh, reported the same but for times.
    let raw = state.hex.as_ref().unwrap();
    let options = polycube_improve_hex::ImproveOptions {
        far_ahead: false,
        ..Default::default()
    };
    let after = polycube_improve_hex::improve(&state, raw, &options, &|| Ok(())).unwrap();
    assert_eq!(Some(&Arc::new(after.hex)), improved.hex.as_ref());
    let untimed = |section: &serde_json::Value| {
        let mut s = section.clone();
        s.as_object_mut().unwrap().remove("time_s");
        s
    };
    assert_eq!(untimed(&after.section), untimed(section));
    assert_eq!(untimed(&after.hex_section), untimed(hex));
}

/// The nut: its hexagon maps to the polycube's square, so two of its
/// vertical edges (and the chamfer's corners) lie inside polycube faces and
/// the extracted boundary cuts across them. Snapping hex edges onto those
/// creases brings the boundary nearer the input (Hausdorff distance 1.49% of
/// the diagonal without, 0.98% with), every hex stays above the target and
/// nothing else changes: same hexes, closed boundary on the input.
#[test]
fn the_nuts_edges_inside_polycube_faces_get_hex_edges_snapped_onto_them() {
    let Some((mesh, state)) = extracted("nut") else {
        return;
    };
    // Without the chord balance, which the unsnapped mesh's chamfered
    // volume would call for: this measures the snap alone.
    let on = Params::from_pairs([("volume_slack", "1")]);
    let off = Params::from_pairs([("snap_creases", "false"), ("volume_slack", "1")]);
    let unsnapped = run(StageKind::ImproveHex, &state, &off).unwrap();
    let snapped = run(StageKind::ImproveHex, &state, &on).unwrap();
    let snapping = &snapped.report["improve_hex"]["crease_snapping"];
    assert!(snapping["snapped"].as_u64().unwrap() > 0, "{snapping}");
    assert!(
        snapping["moved_vertices"].as_u64().unwrap() > 0,
        "{snapping}"
    );
    assert_eq!(
        unsnapped.report["improve_hex"]["crease_snapping"]["enabled"],
        false
    );
    let hausdorff = |s: &PipelineState| f(&s.report["hex"]["hausdorff_rel"]);
    assert!(
        hausdorff(&snapped) < 0.8 * hausdorff(&unsnapped),
        "{} against {}",
        hausdorff(&snapped),
        hausdorff(&unsnapped)
    );
    assert!(hausdorff(&snapped) < 0.01, "{}", hausdorff(&snapped));
    assert!(f(&snapped.report["hex"]["min_scaled_jacobian"]) >= 0.3);
    assert_eq!(
        snapped.hex.as_ref().unwrap().hexes.len(),
        unsnapped.hex.as_ref().unwrap().hexes.len()
    );
    assert_hex_describes_the_final_mesh(&snapped, mesh.mesh());
}

/// The report says why each crease was left cut across, and which one the
/// boundary is farthest off. Rocker: the crease along the top of its web
/// (y = z = 0.8) ends half an edge from its corner on the boss, and moving
/// the path's end there would take a hex from 0.45 to 0.013, so it is left
/// and the boundary there is off the input by more than 1% of the diagonal.
/// Nut at 312 hexes: its hexagon's rims run along paths whose vertices all
/// lie on other creases or turn inside quads.
#[test]
fn the_report_says_why_creases_were_left_and_which_is_worst() {
    let left = |s: &PipelineState| {
        let snapping = s.report["improve_hex"]["crease_snapping"].clone();
        let why = &snapping["left_because"];
        let count = |k: &str| why[k].as_u64().unwrap_or_else(|| panic!("{k}: {why}"));
        let sum = ["no_path", "no_movable_vertex", "unsafe_moves", "not_nearer"]
            .map(count)
            .iter()
            .sum::<u64>();
        assert_eq!(snapping["left"].as_u64(), Some(sum), "{snapping}");
        snapping
    };
    let Some((_, rocker)) = extracted("rocker") else {
        return;
    };
    let improved = run(StageKind::ImproveHex, &rocker, &Params::default()).unwrap();
    let snapping = left(&improved);
    assert!(
        snapping["left_because"]["unsafe_moves"].as_u64() >= Some(1),
        "{snapping}"
    );
    let worst = &snapping["worst_left"];
    assert!(f(&worst["distance_rel"]) > 0.01, "{worst}");
    for end in ["from", "to"] {
        let p = &worst[end];
        assert!(
            (f(&p[1]) - 0.8).abs() < 1e-9 && (f(&p[2]) - 0.8).abs() < 1e-9,
            "{worst}"
        );
    }
    let Some((_, nut)) = extracted_with("nut", &Params::from_pairs([("hexes", "332")])) else {
        return;
    };
    let improved = run(StageKind::ImproveHex, &nut, &Params::default()).unwrap();
    let snapping = left(&improved);
    assert!(snapping["left"].as_u64() > Some(0), "{snapping}");
    assert_eq!(
        snapping["left_because"]["no_movable_vertex"], snapping["left"],
        "{snapping}"
    );
}

/// Rocker: with its web's top edge left cut across (see above), the
/// written boundary is 1.01% of the diagonal off the input, past the
/// Hausdorff target. So the mesh whose snap takes that edge's path end to
/// its corner on the boss competes, and wins: within the target, every hex
/// still above 0.3 and the mean above [`GOOD_MEAN`]. The nut's boundary is
/// within the target with the usual snap, so nothing more is tried there.
#[test]
fn a_crease_left_beyond_the_hausdorff_target_gets_its_corner_when_that_meets_it() {
    let Some((mesh, rocker)) = extracted("rocker") else {
        return;
    };
    let improved = run(StageKind::ImproveHex, &rocker, &Params::default()).unwrap();
    let section = &improved.report["improve_hex"];
    let reach = &section["crease_snapping"]["reach_corners"];
    assert_eq!(
        (&reach["tried"], &reach["snapped"], &reach["kept"]),
        (
            &serde_json::json!(true),
            &serde_json::json!(true),
            &serde_json::json!(true)
        ),
        "{reach}"
    );
    let [without, with] = [0, 1].map(|i| f(&reach["hausdorff_rel"][i]));
    assert!(
        without > HAUSDORFF_TARGET && with <= HAUSDORFF_TARGET,
        "{reach}"
    );
    let hex = &improved.report["hex"];
    assert_eq!(f(&hex["hausdorff_rel"]), with);
    assert!(f(&hex["min_scaled_jacobian"]) >= 0.3, "{hex}");
    assert!(f(&hex["mean_scaled_jacobian"]) >= GOOD_MEAN, "{hex}");
    assert_hex_describes_the_final_mesh(&improved, mesh.mesh());

    let Some((_, nut)) = extracted("nut") else {
        return;
    };
    let improved = run(StageKind::ImproveHex, &nut, &Params::default()).unwrap();
    let snapping = &improved.report["improve_hex"]["crease_snapping"];
    assert!(
        f(&snapping["worst_left"]["distance_rel"]) > HAUSDORFF_TARGET,
        "{snapping}"
    );
    assert!(f(&improved.report["hex"]["hausdorff_rel"]) <= HAUSDORFF_TARGET);
    assert_eq!(snapping["reach_corners"]["tried"], false, "{snapping}");
}

/// Nut at robustPolycube's 332 hexes (312 made): the chosen mesh's mean
/// scaled Jacobian is below the target, so the mean ascent runs on it and
/// lifts it past; no hex gets worse than the worst, and the volume, off by
/// more than the slack before it, gets no further off. At the nut's default
/// size the mean is above the target and the ascent does not run.
#[test]
fn a_mean_below_the_target_is_raised_past_it() {
    let Some((mesh, nut)) = extracted_with("nut", &Params::from_pairs([("hexes", "332")])) else {
        return;
    };
    let improved = run(StageKind::ImproveHex, &nut, &Params::default()).unwrap();
    let section = &improved.report["improve_hex"];
    let ascent = &section["mean_ascent"];
    let [before, after] = [0, 1].map(|i| f(&ascent["mean_scaled_jacobian"][i]));
    assert!(before < GOOD_MEAN && after >= GOOD_MEAN, "{ascent}");
    let [min_before, min_after] = [0, 1].map(|i| f(&ascent["min_scaled_jacobian"][i]));
    assert!(min_after >= min_before, "{ascent}");
    let [v0, v1] = [0, 1].map(|i| f(&ascent["volume_ratio"][i]) - 1.0);
    let slack = 0.01;
    assert!(v1.abs() <= v0.abs().max(slack) + 1e-12, "{ascent}");
    let hex = &improved.report["hex"];
    assert!(f(&hex["mean_scaled_jacobian"]) >= GOOD_MEAN, "{hex}");
    assert!(f(&hex["min_scaled_jacobian"]) >= min_before, "{hex}");
    assert_hex_describes_the_final_mesh(&improved, mesh.mesh());

    let Some((_, nut)) = extracted("nut") else {
        return;
    };
    let improved = run(StageKind::ImproveHex, &nut, &Params::default()).unwrap();
    assert_eq!(
        improved.report["improve_hex"]["mean_ascent"],
        serde_json::Value::Null
    );
}

/// When the snapped mesh's worst hex misses the target, the extracted mesh
/// competes too, with the layer that won on the snapped one, and the
/// better worst hex wins. With a target no candidate reaches (0.99), on the
/// nut the unsnapped mesh's worst hex (about 0.52) beats the snapped one's
/// (about 0.48), so the snap is not kept and the result is the mesh
/// `snap_creases = false` gives.
#[test]
fn a_snap_that_costs_the_worst_hex_below_the_target_is_not_kept() {
    let Some((_, state)) = extracted("nut") else {
        return;
    };
    let raw = state.hex.as_ref().unwrap();
    let no_cancel = || Ok(());
    let mut options = polycube_improve_hex::ImproveOptions::default();
    options.smoothing.target = 0.99;
    let improved = polycube_improve_hex::improve(&state, raw, &options, &no_cancel).unwrap();
    let section = &improved.section;
    let snapped = f(&section["candidates"]["unpadded_min_scaled_jacobian"]);
    let without = f(&section["candidates"]["without_snapping_min_scaled_jacobian"]);
    assert!(without > snapped, "{}", section["candidates"]);
    // The snapped mesh's best is unpadded (no layer was tried, or none
    // won), so only the unpadded mesh is built without the snap.
    assert_eq!(section["padded"], false, "{section}");
    assert_eq!(
        section["candidates"]["without_snapping_layer"], "unpadded",
        "{}",
        section["candidates"]
    );
    assert_eq!(section["crease_snapping"]["kept"], false, "{section}");
    options.snap_creases = false;
    let unsnapped = polycube_improve_hex::improve(&state, raw, &options, &no_cancel).unwrap();
    assert_eq!(improved.hex.positions, unsnapped.hex.positions);
    assert_eq!(f(&section["final"]["min_scaled_jacobian"]), without);
}

/// The cube's extracted grid is perfect: nothing moves, so the written mesh
/// is the extracted one bit for bit and its `hex` section is extraction's,
/// not measured a second time (its `time_s` says no quality report ran);
/// the figures are the ones a fresh quality report gives.
#[test]
fn a_mesh_nothing_moved_keeps_extractions_figures_without_measuring_again() {
    let Some((mesh, state)) = extracted("cube") else {
        return;
    };
    let improved = run(StageKind::ImproveHex, &state, &Params::default()).unwrap();
    assert_eq!(improved.hex, state.hex, "the extracted mesh, unmoved");
    let (hex, extraction) = (&improved.report["hex"], &improved.report["extraction"]);
    let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    assert_eq!(keys(hex), keys(extraction));
    for key in keys(hex).iter().filter(|k| k.as_str() != "time_s") {
        assert_eq!(hex[key], extraction[key], "hex.{key}");
    }
    assert_eq!(hex["time_s"], json!({"quality_report": 0.0}));
    let section = &improved.report["improve_hex"];
    assert_eq!(section["final"], section["raw"]);
    let fresh = polycube_hexex::quality_report(improved.hex.as_ref().unwrap(), mesh.mesh());
    assert_eq!(section["final"], polycube_improve_hex::figures(&fresh));
    assert_eq!(
        section["histogram"],
        polycube_hexex::histogram_json(&fresh.quality)
    );
}
