//! Every shared model and every CAD part goes from file to a valid hex mesh
//! through the whole pipeline as `polycube run` runs it
//! ([`polycube_engine::run_pipeline`]: default built-in implementations,
//! refinement while invalid), and the verdict says so. The verdict is then
//! checked independently of the report: the hex mesh is written as Medit,
//! read back, and its hexes' corner Jacobians and its boundary's
//! manifoldness are counted here from the file. One test per model, so they
//! run in parallel and a failure names its model; each prints a summary
//! (`-- --nocapture`).

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use polycube_mesh::io::{Cells, MeshOutput, write_medit};
use polycube_pipeline::{Params, PipelineState, StageKind};
use serde_json::Value;

/// The small models of MODELS.md and the CAD parts, one test each.
const MODELS: [&str; 14] = [
    "bent_tube",
    "c_shape",
    "chair",
    "cube",
    "double_torus",
    "hollow_box",
    "knot",
    "l_bracket",
    "nut",
    "rocker",
    "sphere",
    "square_torus",
    "torus",
    "twisted_bar",
];
const CAD: [&str; 6] = [
    "block",
    "flange",
    "gear",
    "mug",
    "pipe_tee",
    "ribbed_bracket",
];

fn models_dir() -> PathBuf {
    polycube_testkit::models_dir()
}

/// What the written file shows, counted without the report.
struct FileCheck {
    hexes: usize,
    /// Hexes with some corner whose Jacobian (the triple product of its
    /// three unit edges) is not positive.
    nonpositive: usize,
    /// Boundary quads (faces of one hex only).
    boundary_quads: usize,
    /// Faces shared by more than two hexes.
    overfull_faces: usize,
    /// Boundary edges not shared by exactly two boundary quads, or shared by
    /// two that run along them the same way (mis-oriented).
    bad_edges: usize,
}

/// The corners adjacent to each corner of a hex in Medit / VTK order, in the
/// order that makes their triple product positive for a right-handed hex.
const CORNER_NEIGHBOURS: [[usize; 3]; 8] = [
    [1, 3, 4],
    [2, 0, 5],
    [3, 1, 6],
    [0, 2, 7],
    [7, 5, 0],
    [4, 6, 1],
    [5, 7, 2],
    [6, 4, 3],
];

/// The six faces of a hex, each outward (counter-clockwise seen from outside).
const FACES: [[usize; 4]; 6] = [
    [0, 3, 2, 1],
    [4, 5, 6, 7],
    [0, 1, 5, 4],
    [1, 2, 6, 5],
    [2, 3, 7, 6],
    [3, 0, 4, 7],
];

fn check_file(bytes: &[u8]) -> FileCheck {
    let raw = polycube_mesh::io::read_bytes("hex.mesh", bytes).expect("the written hex mesh reads");
    let p = |v: usize| raw.positions[v];
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let unit = |a: [f64; 3]| {
        let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        [a[0] / n, a[1] / n, a[2] / n]
    };
    let mut nonpositive = 0;
    for h in &raw.hexes {
        let bad = (0..8).any(|c| {
            let [a, b, d] = CORNER_NEIGHBOURS[c].map(|n| unit(sub(p(h[n]), p(h[c]))));
            let det = a[0] * (b[1] * d[2] - b[2] * d[1]) - a[1] * (b[0] * d[2] - b[2] * d[0])
                + a[2] * (b[0] * d[1] - b[1] * d[0]);
            !(det > 0.0)
        });
        nonpositive += bad as usize;
    }
    let mut faces: HashMap<[usize; 4], (usize, [usize; 4])> = HashMap::new();
    for h in &raw.hexes {
        for f in FACES {
            let q = f.map(|k| h[k]);
            let mut key = q;
            key.sort_unstable();
            faces.entry(key).or_insert((0, q)).0 += 1;
        }
    }
    let overfull_faces = faces.values().filter(|(n, _)| *n > 2).count();
    let mut edges: HashMap<(usize, usize), i64> = HashMap::new();
    let mut boundary_quads = 0;
    for (n, q) in faces.values() {
        if *n != 1 {
            continue;
        }
        boundary_quads += 1;
        for i in 0..4 {
            let (a, b) = (q[i], q[(i + 1) % 4]);
            // +1 per use a -> b, -1 per use b -> a: a manifold, coherently
            // oriented surface uses each edge once each way.
            *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { 1 << 16 };
        }
    }
    let bad_edges = edges.values().filter(|&&n| n != 1 + (1 << 16)).count();
    FileCheck {
        hexes: raw.hexes.len(),
        nonpositive,
        boundary_quads,
        overfull_faces,
        bad_edges,
    }
}

/// `hex` written as Medit.
fn medit_bytes(hex: &polycube_mesh::HexMesh) -> Vec<u8> {
    let positions: Vec<[f64; 3]> = hex.positions.iter().map(|p| [p.x, p.y, p.z]).collect();
    let mut bytes = Vec::new();
    write_medit(
        &MeshOutput::new(&positions, Cells::Hexes(&hex.hexes)),
        &mut bytes,
    )
    .expect("the hex mesh writes");
    bytes
}

fn check_model(path: PathBuf) {
    check_model_with(path, &|_| polycube_engine::Choice::default());
}

/// [`check_model`] with each stage's implementation and parameters from
/// `choice`; the report, for what a test checks besides.
fn check_model_with(
    path: PathBuf,
    choice: &dyn Fn(StageKind) -> polycube_engine::Choice,
) -> Option<Value> {
    let model = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("?")
        .to_string();
    if !path.exists() {
        eprintln!("skipping {model}: {} is missing", path.display());
        return None;
    }
    let start = Instant::now();
    let raw = polycube_mesh::io::read_path(&path).expect("a shared model reads");
    let mesh = polycube_mesh::PreparedMesh::prepare(&raw).expect("a shared model validates");
    let registry = polycube_engine::builtin_registry();
    let run = polycube_engine::run_pipeline(
        &registry,
        PipelineState::new(Arc::new(mesh)),
        &StageKind::ALL,
        choice,
        &AtomicBool::new(false),
        &|_, _| {},
    );
    let report = Value::Object(run.state.report.clone().into_iter().collect());
    let verdict = run
        .verdict
        .clone()
        .unwrap_or_else(|| panic!("{model}: no verdict; failure {:?}", run.failure));
    let hex = run
        .state
        .hex
        .as_ref()
        .unwrap_or_else(|| panic!("{model}: no hex mesh: {}", verdict.line()));
    let file = check_file(&medit_bytes(hex));
    let written = &report["hex"];
    println!(
        "{model:<15} labels {:<18} patches {:>3} (stage I) {:>3} (stage II) | hexes {:>6} min SJ {:.3} volume {:.4} hausdorff {:.4} | refinements {} | {:.1} s | {}",
        verdict.labels,
        report["labeling"]["patches"],
        report["alignment"]["patches"],
        file.hexes,
        written["min_scaled_jacobian"].as_f64().unwrap_or(f64::NAN),
        written["volume_ratio"].as_f64().unwrap_or(f64::NAN),
        written["hausdorff_rel"].as_f64().unwrap_or(f64::NAN),
        run.refinements,
        start.elapsed().as_secs_f64(),
        verdict.line(),
    );
    assert!(verdict.valid, "{model}: {}", verdict.line());
    assert_eq!(file.hexes, hex.hexes.len());
    assert_eq!(
        file.nonpositive, 0,
        "{model}: {} hexes with a non-positive corner in the file",
        file.nonpositive
    );
    assert_eq!(
        file.overfull_faces, 0,
        "{model}: faces shared by more than two hexes"
    );
    assert_eq!(
        file.bad_edges, 0,
        "{model}: {} boundary edges not manifold or mis-oriented",
        file.bad_edges
    );
    assert!(file.boundary_quads > 0);
    // No edge collapsed (the worst-hex ascent once slid crease vertices
    // onto their neighbours: flange's shortest edge was 0.0007 of the mean;
    // on the shared and cad models it is now 0.19 of it and more).
    let edges = &written["edge_length"];
    let shortest = edges["min"].as_f64().unwrap_or(0.0) / edges["mean"].as_f64().unwrap_or(1.0);
    assert!(
        shortest >= 0.1,
        "{model}: the shortest edge is {shortest:.4} of the mean"
    );
    // `hex` describes the mesh as written, `extraction` the one extracted.
    assert_eq!(
        report["hex"]["hexes"].as_u64(),
        Some(file.hexes as u64),
        "{model}: the report's hex section describes the written mesh"
    );
    assert_eq!(
        report["hex"]["boundary"]["quads"].as_u64(),
        Some(file.boundary_quads as u64),
        "{model}: the report describes the written boundary"
    );
    assert!(
        report["extraction"]["boundary"]["quads"].is_u64(),
        "{model}: the extraction section is there"
    );
    // Every boundary face of the final mesh names the patch it lies on, so
    // solver formats can put loads on it.
    let tags = hex.tagged_boundary();
    let untagged = tags
        .iter()
        .filter(|b| b.patch == polycube_mesh::hex_mesh::NO_PATCH)
        .count();
    assert!(
        hex.boundary.len() == tags.len() && untagged == 0,
        "{model}: {untagged} of {} boundary faces without a patch ({} boundary faces)",
        tags.len(),
        hex.boundary.len()
    );
    assert_eq!(
        tags.len(),
        file.boundary_quads,
        "{model}: the tagged boundary is the file's boundary"
    );
    Some(report)
}

macro_rules! model_tests {
    ($dir:expr; $($name:ident),*) => {
        $(
            #[test]
            fn $name() {
                check_model(models_dir().join($dir).join(concat!(stringify!($name), ".mesh")));
            }
        )*
    };
}

model_tests!("";
    bent_tube, c_shape, chair, cube, double_torus, hollow_box, knot,
    l_bracket, nut, rocker, sphere, square_torus, torus, twisted_bar
);

mod cad {
    use super::*;
    model_tests!("cad"; block, flange, gear, mug, pipe_tee, ribbed_bracket);
}

/// At robustPolycube's 616 hexes the torus's boundary quads are chords of
/// its tube that cut 2.8% of its volume away: the chord balance of
/// `improve_hex` brings it back, without any refinement.
#[test]
fn a_coarse_torus_keeps_its_volume() {
    let choice = |kind: StageKind| polycube_engine::Choice {
        params: match kind {
            StageKind::Quantize => Params::from_pairs([("hexes", "616")]),
            _ => Params::default(),
        },
        ..Default::default()
    };
    let Some(report) = check_model_with(models_dir().join("torus.mesh"), &choice) else {
        return;
    };
    let balance = &report["improve_hex"]["chord_balance"];
    let [before, after] = [0, 1].map(|i| balance["volume_ratio"][i].as_f64().unwrap());
    assert!(before < 0.98, "the chords cut the volume: {balance}");
    assert!((after - 1.0).abs() < 0.005, "balanced: {balance}");
    assert_eq!(
        report["verdict"]["refinements"].as_u64(),
        Some(0),
        "{}",
        report["verdict"]
    );
}

#[test]
fn every_shared_model_and_cad_part_has_a_test() {
    for (dir, expected) in [("", &MODELS[..]), ("cad", &CAD[..])] {
        let Ok(entries) = std::fs::read_dir(models_dir().join(dir)) else {
            eprintln!("skipping: {} is missing", models_dir().join(dir).display());
            return;
        };
        let mut found: Vec<String> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "mesh"))
            .filter_map(|p| p.file_stem().and_then(|s| s.to_str()).map(String::from))
            .filter(|n| !n.ends_with("-50k"))
            .collect();
        found.sort();
        assert_eq!(
            found, expected,
            "a model of ../shared/models/{dir} has no test here"
        );
    }
}

#[test]
fn the_file_check_sees_a_flipped_hex_and_an_open_boundary() {
    let cube: Vec<[f64; 3]> = (0..8)
        .map(|i| {
            let (x, y, z) = ([0, 1, 1, 0][i % 4], [0, 0, 1, 1][i % 4], (i / 4) as i64);
            [x as f64, y as f64, z as f64]
        })
        .collect();
    let write = |hexes: &[[usize; 8]]| {
        let mut b = Vec::new();
        write_medit(&MeshOutput::new(&cube, Cells::Hexes(hexes)), &mut b).unwrap();
        check_file(&b)
    };
    let good = write(&[[0, 1, 2, 3, 4, 5, 6, 7]]);
    assert_eq!(
        (good.nonpositive, good.boundary_quads, good.bad_edges),
        (0, 6, 0)
    );
    let flipped = write(&[[4, 5, 6, 7, 0, 1, 2, 3]]);
    assert_eq!(flipped.nonpositive, 1);
    // Two copies of one hex: every face is shared, nothing is boundary.
    let twice = write(&[[0, 1, 2, 3, 4, 5, 6, 7], [0, 1, 2, 3, 4, 5, 6, 7]]);
    assert_eq!((twice.boundary_quads, twice.overfull_faces), (0, 0));
}
