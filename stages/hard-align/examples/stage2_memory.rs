//! Stage II on the extrinsic labels of a tet mesh (no stage I needed): the
//! time and the peak resident memory (VmHWM from /proc) of each part, for
//! profiling the aligned system's assembly and factorization at large sizes.
//!
//! `cargo run --release -p polycube-hard-align --example stage2_memory -- MESH`

use std::sync::Arc;
use std::time::Instant;

use polycube_hard_align::stage::{HardAlignOptions, hard_align};
use polycube_mesh::PreparedMesh;
use polycube_pipeline::PipelineState;

fn status(field: &str) -> f64 {
    let text = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    text.lines()
        .find(|l| l.starts_with(field))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|kb| kb.parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn mark(what: &str, t: Instant) {
    println!(
        "{what:<24} {:>8.2} s  rss {:>7.0} MiB  peak {:>7.0} MiB",
        t.elapsed().as_secs_f64(),
        status("VmRSS:"),
        status("VmHWM:")
    );
}

fn main() {
    let path = std::env::args().nth(1).expect("a tet mesh");
    let t = Instant::now();
    let raw = polycube_mesh::io::read_path(std::path::Path::new(&path)).expect("the mesh reads");
    let mesh = Arc::new(PreparedMesh::prepare(&raw).expect("the mesh validates"));
    drop(raw);
    mark("read and prepare", t);
    let t = Instant::now();
    let cut = polycube_cut::compute_cut(mesh.mesh()).expect("a cut");
    let state = PipelineState::closest_axis_labeled(mesh, cut);
    mark("cut", t);
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    let t = Instant::now();
    let options = HardAlignOptions {
        resolve_field: false,
        trial_repair: false,
        ..Default::default()
    };
    let result = hard_align(&state, &options, &|| Ok(())).expect("stage II runs");
    mark("stage II", t);
    println!(
        "{}",
        serde_json::to_string_pretty(&result.report()).unwrap_or_default()
    );
}
