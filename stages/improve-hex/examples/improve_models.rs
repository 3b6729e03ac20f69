//! Runs the whole pipeline on model files and prints the raw and final hex
//! figures of `improve_hex` with its time, one line per model:
//!
//!     cargo run --release -p polycube-improve-hex --example improve_models -- MODEL.mesh...
//!
//! `IMPROVE_PARAMS="iterations=10 pad=false"` sets parameters of `improve_hex`;
//! `IMPROVE_REPEAT=5` runs `improve_hex` five times on the same extracted
//! mesh and reports the fastest (the machine is shared: the best of several
//! runs is the figure to compare between builds).

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use polycube_pipeline::{Params, PipelineState, RunContext, StageKind, run_stage};

fn main() {
    let registry = polycube_engine::builtin_registry();
    let text = std::env::var("IMPROVE_PARAMS").unwrap_or_default();
    let improve_params =
        Params::from_pairs(text.split_whitespace().filter_map(|kv| kv.split_once('=')));
    let repeat: usize = std::env::var("IMPROVE_REPEAT")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(1)
        .max(1);
    for path in std::env::args().skip(1) {
        let raw = match polycube_mesh::io::read_path(std::path::Path::new(&path)) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("{path}: {e}");
                continue;
            }
        };
        let mesh = polycube_mesh::PreparedMesh::prepare(&raw).expect("model prepares");
        let mut state = PipelineState::new(Arc::new(mesh));
        let cancel = AtomicBool::new(false);
        let progress = |_: polycube_pipeline::Progress| {};
        let start = Instant::now();
        let mut failed = None;
        let mut fastest_improve = f64::INFINITY;
        for kind in StageKind::ALL {
            let stage = registry.get(kind, "").expect("built in");
            let params = if kind == StageKind::ImproveHex {
                improve_params.clone()
            } else {
                Params::default()
            };
            let runs = if kind == StageKind::ImproveHex {
                repeat
            } else {
                1
            };
            let mut next = None;
            for _ in 0..runs {
                let mut cache = None;
                let mut ctx = RunContext::new(&cancel, &progress, &mut cache);
                let t = Instant::now();
                next = Some(run_stage(stage.as_ref(), &state, &params, &mut ctx));
                if kind == StageKind::ImproveHex {
                    fastest_improve = fastest_improve.min(t.elapsed().as_secs_f64());
                }
            }
            match next.expect("at least one run") {
                Ok(next) => state = next,
                Err(e) => {
                    failed = Some(format!("{}: {e}", kind.name()));
                    break;
                }
            }
        }
        let name = std::path::Path::new(&path)
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        if let Some(f) = failed {
            println!("{name}: failed at {f}");
            continue;
        }
        let s = &state.report["improve_hex"];
        let f = |side: &str, key: &str| s[side][key].as_f64().unwrap_or(f64::NAN);
        println!(
            "{name:14} hexes {:6} -> {:6}  minSJ {:8.4} -> {:7.4}  neg {:.5} -> {:.5}  meanSJ {:.3} -> {:.3}  haus {:.4} -> {:.4}  closed {} -> {}  improve {:.3}s  total {:.1}s",
            s["raw"]["hexes"],
            s["final"]["hexes"],
            f("raw", "min_scaled_jacobian"),
            f("final", "min_scaled_jacobian"),
            f("raw", "negative_scaled_jacobian"),
            f("final", "negative_scaled_jacobian"),
            f("raw", "mean_scaled_jacobian"),
            f("final", "mean_scaled_jacobian"),
            f("raw", "hausdorff_rel"),
            f("final", "hausdorff_rel"),
            s["raw"]["closed_manifold"],
            s["final"]["closed_manifold"],
            fastest_improve,
            start.elapsed().as_secs_f64(),
        );
        if !s["raw"]["closed_manifold"].as_bool().unwrap_or(false) {
            eprintln!(
                "{name}: raw boundary {}",
                state.report["extraction"]["boundary"]
            );
        }
        eprintln!(
            "{name}: padded {} candidates {} padding {} smoothing {} time {}",
            s["padded"], s["candidates"], s["padding"], s["smoothing"], s["time_s"]
        );
    }
}
