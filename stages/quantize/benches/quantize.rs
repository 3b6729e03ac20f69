//! Quantization timings on the 50K-tet bench models (target: a few seconds
//! each, within the 60 s file-to-hex budget).
//!
//! Run with `cargo bench -p polycube-quantize --bench quantize [-- MODEL...]`.
//! Labels come from an extrinsic labelling (closest axis to each normal,
//! identity field and map) as in stage II's bench: stage I takes minutes on
//! 50K tets, and the ragged patches of an extrinsic labelling give
//! quantization more variables and walls than stage I's labels would.
//! `QUANTIZE_PARAMS="hexes=20000 ..."` passes parameters to the stage.
//! Each model is quantized twice: the first run prepares (rebuilds and
//! factors stage II's system, computes the variable block and the walls),
//! the second reuses that from the stage cache, as a re-run at another
//! scale on a live daemon would.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use polycube_mesh::PreparedMesh;
use polycube_pipeline::{
    Params, PipelineState, Progress, RunContext, Stage, StageCache, StageKind,
};

fn main() {
    let dir = polycube_testkit::bench_dir();
    if !dir.exists() {
        eprintln!("skipping: {} is missing", dir.display());
        return;
    }
    let params = Params(
        std::env::var("QUANTIZE_PARAMS")
            .unwrap_or_default()
            .split_whitespace()
            .filter_map(|a| a.split_once('='))
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
    );
    let wanted: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("bench dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    files.sort();
    println!("labels: extrinsic; quantize params: {:?}", params.0);
    println!(
        "{:<13} {:>6} {:>5} {:>5} {:>6} {:>6} {:>7} {:>8} {:>9} {:>4} {:>4} {:>5} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}",
        "model",
        "tets",
        "patch",
        "vars",
        "walls",
        "rounds",
        "scale",
        "hexes",
        "plain_hex",
        "coll",
        "p_co",
        "inv",
        "stage2_s",
        "rebuild",
        "block",
        "walls_s",
        "round_s",
        "quant_s",
        "again_s"
    );
    let cancelled = AtomicBool::new(false);
    let sink = |_: Progress| {};
    for path in files {
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("")
            .trim_end_matches("-50k")
            .to_string();
        if !wanted.is_empty() && !wanted.iter().any(|w| w == &name) {
            continue;
        }
        let raw = polycube_mesh::io::read_path(&path).expect("model reads");
        let mesh = Arc::new(PreparedMesh::prepare(&raw).expect("model validates"));
        let m = mesh.mesh();
        let cut = match polycube_cut::compute_cut(m) {
            Ok(c) => c,
            Err(e) => {
                println!("{name:<13} cut failed: {e}");
                continue;
            }
        };
        let mut state = PipelineState::closest_axis_labeled(mesh.clone(), cut);
        state.map_stage = Some(StageKind::Rounding);
        let mut cache: StageCache = None;
        let t = Instant::now();
        let aligned = match polycube_hard_align::GregsonPoisson.run(
            &state,
            &Params::default(),
            &mut RunContext::new(&cancelled, &sink, &mut cache),
        ) {
            Ok(s) => s,
            Err(e) => {
                println!("{name:<13} stage II failed: {e}");
                continue;
            }
        };
        let stage2_s = t.elapsed().as_secs_f64();
        let mut cache: StageCache = None;
        let t = Instant::now();
        let quantized = match polycube_quantize::GreedyMip.run(
            &aligned,
            &params,
            &mut RunContext::new(&cancelled, &sink, &mut cache),
        ) {
            Ok(s) => s,
            Err(e) => {
                println!("{name:<13} quantization failed: {e}");
                continue;
            }
        };
        let quant_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let again = polycube_quantize::GreedyMip
            .run(
                &aligned,
                &params,
                &mut RunContext::new(&cancelled, &sink, &mut cache),
            )
            .expect("the cached re-run");
        let again_s = t.elapsed().as_secs_f64();
        assert_eq!(again.report["quantization"]["cached"], true);
        let plain = plain_rounding(&aligned, &params);
        let q = &quantized.report["quantization"];
        let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
        let i = |v: &serde_json::Value| v.as_i64().unwrap_or(-1);
        println!(
            "{name:<13} {:>6} {:>5} {:>5} {:>6} {:>6} {:>7.4} {:>8.0} {:>9.0} {:>4} {:>4} {:>5} {:>7.2} {:>7.2} {:>7.2} {:>7.3} {:>7.3} {:>7.2} {:>7.3}",
            m.tet_count(),
            i(&q["patches"]),
            i(&q["variables"]),
            i(&q["order_constraints"]),
            i(&q["rounds"]),
            f(&q["scale"]),
            f(&q["hexes_expected"]),
            plain.0,
            i(&q["collapsed_patches"]),
            plain.1,
            i(&q["inverted_tets"]),
            stage2_s,
            f(&q["time_s"]["rebuild"]),
            f(&q["time_s"]["variable_block"]),
            f(&q["time_s"]["walls"]),
            f(&q["time_s"]["rounding"]),
            quant_s,
            again_s
        );
    }
}

/// Hexes expected and collapsed patches of plain rounding (the plugin's method).
fn plain_rounding(state: &PipelineState, params: &Params) -> (f64, usize) {
    let prepared = match polycube_quantize::prepare(state, &|| Ok(())) {
        Ok(p) => p,
        Err(_) => return (f64::NAN, usize::MAX),
    };
    match polycube_plugin_plain_rounding::plain_quantize(&prepared, state, params, &|| Ok(())) {
        Ok(o) => (o.quantized.volume, o.quantized.collapsed_patches()),
        Err(_) => (f64::NAN, usize::MAX),
    }
}
