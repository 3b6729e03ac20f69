//! Issue 6, item 6: every shared model goes from file to hex mesh through
//! every stage (in `StageKind::ALL` order, default built-in implementations,
//! through `run_stage`), and the result can be trusted: no tet of the map
//! left inverted, no patch collapsed, a closed manifold hex mesh with no
//! unresolved cube. One test per model, so they run in parallel and a failure
//! names its model; each prints a one-line summary (`-- --nocapture`).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use polycube_pipeline::{
    Params, PipelineState, Progress, RunContext, StageCache, StageKind, run_stage,
};
use serde_json::Value;

/// The small models of MODELS.md, one test each.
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

fn models_dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/models"
    ))
}

/// Runs every stage on `model`; returns its report, or the first failure.
fn run_pipeline(model: &str) -> Option<Result<(PipelineState, Vec<(StageKind, f64)>), String>> {
    let path = models_dir().join(format!("{model}.mesh"));
    if !path.exists() {
        eprintln!("skipping {model}: {} is missing", path.display());
        return None;
    }
    let raw = polycube_mesh::io::read_path(&path).expect("a shared model reads");
    let mesh = polycube_mesh::PreparedMesh::prepare(&raw).expect("a shared model validates");
    let registry = polycube_engine::builtin_registry();
    let cancelled = AtomicBool::new(false);
    let sink = |_: Progress| {};
    let mut state = PipelineState::new(Arc::new(mesh));
    let mut seconds = Vec::new();
    for kind in StageKind::ALL {
        let Some(name) = registry.default_name(kind) else {
            eprintln!("{model}: no built-in {} to run", kind.name());
            continue;
        };
        let stage = registry.get(kind, name).expect("the default is registered");
        let mut cache: StageCache = None;
        let start = Instant::now();
        let result = run_stage(
            stage.as_ref(),
            &state,
            &Params::default(),
            &mut RunContext::new(&cancelled, &sink, &mut cache),
        );
        seconds.push((kind, start.elapsed().as_secs_f64()));
        match result {
            Ok(next) => state = next,
            Err(e) => {
                return Some(Err(format!(
                    "{model}: stage {} ({name}) failed: {e}",
                    kind.name()
                )));
            }
        }
    }
    Some(Ok((state, seconds)))
}

/// A report figure as a number; missing or not a number is a failure.
fn number(report: &Value, section: &str, path: &[&str]) -> Result<f64, String> {
    let mut v = &report[section];
    for key in path {
        v = &v[*key];
    }
    v.as_f64()
        .ok_or_else(|| format!("report {section}.{} is missing: {v}", path.join(".")))
}

fn check_model(model: &str) {
    let start = Instant::now();
    let Some(outcome) = run_pipeline(model) else {
        return;
    };
    let (state, seconds) = outcome.unwrap_or_else(|e| panic!("{e}"));
    let report = Value::Object(state.report.clone().into_iter().collect());
    let figure = |section: &str, path: &[&str]| {
        number(&report, section, path).unwrap_or_else(|e| panic!("{model}: {e}"))
    };
    let inverted_after = figure("repair", &["inverted_after"]);
    let collapsed = figure("quantization", &["collapsed_patches"]);
    let sharing = figure("hex", &["boundary", "max_face_sharing"]);
    let unresolved = figure("hex", &["unresolved_cubes"]);
    let closed = report["hex"]["closed_manifold"].as_bool();
    let slowest = seconds
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(String::new(), |(k, s)| format!("{} {s:.1} s", k.name()));
    println!(
        "{model:<13} tets {:>6} (chord edges split {:>4}) | inverted {:>3} -> {} (forced {}), folded facets {:>2} -> {} | collapsed {} | hexes {:>5} closed manifold {} (max face sharing {}, non-manifold edges {}, vertices {}) unresolved {} | raw min SJ {:.3} | {:.1} s (slowest: {slowest})",
        figure("model", &["tets_after_split"]),
        figure("model", &["split_edges"]),
        figure("repair", &["inverted_before"]),
        inverted_after,
        figure("repair", &["forced_tets"]),
        report["repair"]["folded_facets_before"],
        report["repair"]["folded_facets_after"],
        collapsed,
        figure("hex", &["hexes"]),
        closed.map_or("missing".to_string(), |c| c.to_string()),
        sharing,
        report["hex"]["boundary"]["nonmanifold_edges"],
        report["hex"]["boundary"]["nonmanifold_vertices"],
        unresolved,
        figure("hex", &["scaled_jacobian", "min"]),
        start.elapsed().as_secs_f64(),
    );
    let mut failures = Vec::new();
    // Every boundary face of the final mesh names the patch it lies on, so
    // solver formats can put loads on it.
    if let Some(hex) = &state.hex {
        let tags = hex.tagged_boundary();
        let untagged = tags
            .iter()
            .filter(|b| b.patch == polycube_mesh::hex_mesh::NO_PATCH)
            .count();
        if hex.boundary.len() != tags.len() || untagged > 0 {
            failures.push(format!(
                "{untagged} of {} boundary faces without a patch ({} tagged)",
                tags.len(),
                hex.boundary.len()
            ));
        }
    }
    if inverted_after != 0.0 {
        failures.push(format!("{inverted_after} tets still inverted after repair"));
    }
    if collapsed != 0.0 {
        failures.push(format!("{collapsed} collapsed patches"));
    }
    if closed != Some(true) {
        failures.push(format!(
            "the hex boundary is not a closed manifold: {}",
            report["hex"]["boundary"]
        ));
    }
    if sharing > 2.0 {
        failures.push(format!("a quad face is shared by {sharing} hexes"));
    }
    if unresolved != 0.0 {
        failures.push(format!("{unresolved} unresolved cubes"));
    }
    // improve_hex (issue 6 item 6): raw and final side by side; final all positive.
    if report.get("improve_hex").is_none() {
        failures.push("no improve_hex section".into());
    } else {
        let side = |s: &str, k: &str| figure("improve_hex", &[s, k]);
        println!(
            "{model:<13} improve_hex: hexes {} -> {}, min SJ {:.3} -> {:.3}, negative {:.5} -> {:.5}",
            side("raw", "hexes"),
            side("final", "hexes"),
            side("raw", "min_scaled_jacobian"),
            side("final", "min_scaled_jacobian"),
            side("raw", "negative_scaled_jacobian"),
            side("final", "negative_scaled_jacobian"),
        );
        if side("final", "min_scaled_jacobian") <= 0.0 {
            failures.push("improve_hex left a hex with scaled Jacobian <= 0".into());
        }
        if side("final", "min_scaled_jacobian") < side("raw", "min_scaled_jacobian") {
            failures.push("improve_hex lowered the minimum scaled Jacobian".into());
        }
        if report["improve_hex"]["final"]["closed_manifold"] != true {
            failures.push("the improved hex mesh is not a closed manifold".into());
        }
    }
    assert!(failures.is_empty(), "{model}: {}", failures.join("; "));
}

macro_rules! model_tests {
    ($($name:ident),*) => {
        $(
            #[test]
            fn $name() {
                check_model(stringify!($name));
            }
        )*
    };
}

model_tests!(
    bent_tube,
    c_shape,
    chair,
    cube,
    double_torus,
    hollow_box,
    knot,
    l_bracket,
    nut,
    rocker,
    sphere,
    square_torus,
    torus,
    twisted_bar
);

#[test]
fn every_shared_model_has_a_test() {
    let Ok(dir) = std::fs::read_dir(models_dir()) else {
        eprintln!("skipping: {} is missing", models_dir().display());
        return;
    };
    let mut found: Vec<String> = dir
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mesh"))
        .filter_map(|p| p.file_stem().and_then(|s| s.to_str()).map(String::from))
        .collect();
    found.sort();
    assert_eq!(
        found, MODELS,
        "a model of ../shared/models has no test here"
    );
}
