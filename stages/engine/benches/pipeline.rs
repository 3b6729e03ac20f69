//! File to hex mesh on the 50K-tet models: reading, the Sec. 3 preparation
//! and the whole pipeline as `polycube run` runs it (default implementations,
//! refinement while the mesh is invalid), one line per model with per-stage
//! seconds, the figures that judge the result and the verdict.
//!
//! `cargo bench -p polycube-engine --bench pipeline -- [MODEL...]` (names
//! like `rocker-50k`, `cad/flange-50k`, or paths; default: every model in
//! shared/models/bench and the `-50k` parts of shared/models/cad).
//! `PIPELINE_LIMIT_S` (default 300) cancels a model's run after that many
//! seconds through the stages' cancellation flag, so one slow model cannot
//! hold up the table.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use polycube_pipeline::{PipelineState, StageKind};

fn main() {
    let shared = polycube_testkit::models_dir();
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
            } else if a.starts_with("cad/") {
                shared.join(format!("{a}.mesh"))
            } else {
                shared.join("bench").join(format!("{a}.mesh"))
            }
        })
        .collect();
    if models.is_empty() {
        for (dir, keep) in [("bench", None), ("cad", Some("-50k.mesh"))] {
            let Ok(entries) = std::fs::read_dir(shared.join(dir)) else {
                eprintln!("skipping: {} is missing", shared.join(dir).display());
                continue;
            };
            let mut found: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "mesh"))
                .filter(|p| keep.is_none_or(|k| p.to_string_lossy().ends_with(k)))
                .collect();
            found.sort();
            models.extend(found);
        }
    }
    let registry = polycube_engine::builtin_registry();
    print!("{:<20} {:>6} {:>6} {:>6}", "model", "tets", "read", "prep");
    for k in StageKind::ALL {
        print!(" {:>8.8}", k.name());
    }
    println!(
        " {:>7} | {:>4} {:>4} {:>4} {:>5} | {:>6} {:>6} {:>6} | {:>9} {:>3} {}",
        "total",
        "pat",
        "cor",
        "Apat",
        "invA",
        "hexes",
        "closed",
        "minSJ",
        "labels",
        "ref",
        "verdict"
    );
    println!(
        "(stage seconds include refinements, `ref` of them; the hex figures are of the mesh as written)"
    );
    for path in &models {
        run_model(path, &registry, limit);
    }
}

fn run_model(path: &Path, registry: &polycube_pipeline::Registry, limit: f64) {
    let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("?");
    let total = Instant::now();
    let raw = match polycube_mesh::io::read_path(path) {
        Ok(r) => r,
        Err(e) => return println!("{name:<20} does not read: {e}"),
    };
    let read_s = total.elapsed().as_secs_f64();
    let t = Instant::now();
    let mesh = match polycube_mesh::PreparedMesh::prepare(&raw) {
        Ok(m) => Arc::new(m),
        Err(e) => return println!("{name:<20} does not validate: {e}"),
    };
    let prep_s = t.elapsed().as_secs_f64();
    print!(
        "{name:<20} {:>6} {read_s:>6.2} {prep_s:>6.2}",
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
    let run = polycube_engine::run_pipeline(
        registry,
        PipelineState::new(mesh),
        &StageKind::ALL,
        &|_| polycube_engine::Choice::default(),
        &cancelled,
        &|_, _| {},
    );
    let _ = done.send(());
    let _ = watchdog.join();
    for k in StageKind::ALL {
        let s: Vec<f64> = run
            .seconds
            .iter()
            .filter(|(x, _)| *x == k)
            .map(|(_, s)| *s)
            .collect();
        if s.is_empty() {
            print!(" {:>8}", "-");
        } else {
            print!(" {:>8.2}", s.iter().sum::<f64>());
        }
    }
    let r = serde_json::to_value(&run.state.report).unwrap_or_default();
    let num = |v: &serde_json::Value| v.as_f64().map_or("-".into(), |x| format!("{x}"));
    let three = |v: &serde_json::Value| v.as_f64().map_or("-".into(), |x| format!("{x:.3}"));
    // `hex` describes the mesh as written (after improve_hex when it ran).
    let written = (
        &r["hex"]["hexes"],
        &r["hex"]["closed_manifold"],
        &r["hex"]["scaled_jacobian"]["min"],
    );
    let verdict = match &run.verdict {
        Some(v) if v.valid => "valid".to_string(),
        Some(v) => format!("invalid: {}", v.reasons.join("; ")),
        None => "-".into(),
    };
    println!(
        " {:>7.2} | {:>4} {:>4} {:>4} {:>5} | {:>6} {:>6} {:>6} | {:>9} {:>3} {}",
        total.elapsed().as_secs_f64(),
        num(&r["labeling"]["patches"]),
        num(&r["labeling"]["corners"]),
        num(&r["alignment"]["patches"]),
        num(&r["repair"]["inverted_after"]),
        num(written.0),
        written.1,
        three(written.2),
        run.verdict.as_ref().map_or("-", |v| v.labels.as_str()),
        run.refinements,
        verdict,
    );
    if let Some((kind, e)) = &run.failure {
        println!("    {name}: stage {} failed: {e}", kind.name());
    }
}
