//! File to hex mesh on the 50K-tet bench models (issue 6: under 60 s each):
//! reading, the Sec. 3 preparation and every stage with its default
//! implementation, one line per model with per-stage seconds and the figures
//! that judge the result, raw and after `improve_hex`.
//!
//! `cargo bench -p polycube-engine --bench pipeline -- [MODEL...]` (names
//! like `rocker-50k` or paths; default: every model in shared/models/bench).
//! `PIPELINE_LIMIT_S` (default 300) cancels a model's run after that many
//! seconds through the stages' cancellation flag, so one slow model cannot
//! hold up the table.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use polycube_pipeline::{
    Params, PipelineState, Progress, RunContext, StageCache, StageKind, run_stage,
};

fn main() {
    let bench = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/models/bench"
    ));
    let limit: f64 = std::env::var("PIPELINE_LIMIT_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300.0);
    let mut models: Vec<PathBuf> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .map(|a| {
            let p = PathBuf::from(&a);
            if p.exists() {
                p
            } else {
                bench.join(format!("{a}.mesh"))
            }
        })
        .collect();
    if models.is_empty() {
        let Ok(dir) = std::fs::read_dir(&bench) else {
            eprintln!("skipping: {} is missing", bench.display());
            return;
        };
        models = dir
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "mesh"))
            .collect();
        models.sort();
    }
    let registry = polycube_engine::builtin_registry();
    let stage_names: Vec<&str> = StageKind::ALL.iter().map(|k| k.name()).collect();
    print!("{:<18} {:>6} {:>6} {:>6}", "model", "tets", "read", "prep");
    for n in &stage_names {
        print!(" {:>8.8}", n);
    }
    println!(
        " {:>7} | {:>4} {:>4} {:>4} {:>5} {:>6} {:>6} {:>6} | {:>6} {:>6} {:>6}",
        "total",
        "pat",
        "cor",
        "Apat",
        "invA",
        "hexes",
        "closed",
        "minSJ",
        "hexes",
        "closed",
        "minSJ"
    );
    println!("(left of the last bar: the raw hex mesh; right of it: after improve_hex)");
    for path in &models {
        run_model(path, &registry, &stage_names, limit);
    }
}

fn run_model(path: &Path, registry: &polycube_pipeline::Registry, stages: &[&str], limit: f64) {
    let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("?");
    let total = Instant::now();
    let raw = match polycube_mesh::io::read_path(path) {
        Ok(r) => r,
        Err(e) => return println!("{name:<18} does not read: {e}"),
    };
    let read_s = total.elapsed().as_secs_f64();
    let t = Instant::now();
    let mesh = match polycube_mesh::PreparedMesh::prepare(&raw) {
        Ok(m) => Arc::new(m),
        Err(e) => return println!("{name:<18} does not validate: {e}"),
    };
    let prep_s = t.elapsed().as_secs_f64();
    print!(
        "{name:<18} {:>6} {read_s:>6.2} {prep_s:>6.2}",
        mesh.mesh().tet_count()
    );

    // A watchdog cancels through the same flag a daemon client would.
    let cancelled = Arc::new(AtomicBool::new(false));
    let (done, finished) = mpsc::channel::<()>();
    let watchdog = {
        let cancelled = cancelled.clone();
        let remaining = Duration::from_secs_f64((limit - read_s - prep_s).max(0.0));
        std::thread::spawn(move || {
            if finished.recv_timeout(remaining).is_err() {
                cancelled.store(true, Ordering::Relaxed);
            }
        })
    };
    let sink = |_: Progress| {};
    let mut state = PipelineState::new(mesh);
    let mut failure = None;
    for (kind, stage_name) in StageKind::ALL.into_iter().zip(stages) {
        let Some(default) = registry.default_name(kind) else {
            print!(" {:>8}", "-");
            continue;
        };
        let stage = registry
            .get(kind, default)
            .expect("the default is registered");
        let mut cache: StageCache = None;
        let t = Instant::now();
        let result = run_stage(
            stage.as_ref(),
            &state,
            &Params::default(),
            &mut RunContext::new(&cancelled, &sink, &mut cache),
        );
        let seconds = t.elapsed().as_secs_f64();
        match result {
            Ok(next) => {
                state = next;
                print!(" {seconds:>8.2}");
            }
            Err(e) => {
                print!(" {:>8}", "failed");
                failure = Some(format!("{stage_name} after {seconds:.1} s: {e}"));
                break;
            }
        }
    }
    let _ = done.send(());
    let _ = watchdog.join();
    let r = &state.report;
    let num = |v: &serde_json::Value| v.as_f64().map_or("-".into(), |x| format!("{x}"));
    let three = |v: &serde_json::Value| v.as_f64().map_or("-".into(), |x| format!("{x:.3}"));
    println!(
        " {:>7.2} | {:>4} {:>4} {:>4} {:>5} {:>6} {:>6} {:>6} | {:>6} {:>6} {:>6}",
        total.elapsed().as_secs_f64(),
        num(&r["labeling"]["patches"]),
        num(&r["labeling"]["corners"]),
        num(&r["alignment"]["patches"]),
        num(&r["repair"]["inverted_after"]),
        num(&r["hex"]["hexes"]),
        r["hex"]["closed_manifold"],
        three(&r["hex"]["scaled_jacobian"]["min"]),
        num(&r["improve_hex"]["final"]["hexes"]),
        r["improve_hex"]["final"]["closed_manifold"],
        three(&r["improve_hex"]["final"]["min_scaled_jacobian"]),
    );
    if let Some(f) = failure {
        println!("    {name}: {f}");
    }
}
