//! Stage I benchmark: `cargo bench -p polycube-soft-align --bench stage1 [-- MODEL... key=value...]`.
//!
//! Runs the quaternion field stage and successive rounding to completion
//! through the pipeline on each named model (default: every `*.mesh` of
//! `../shared/models/bench`, sorted; a name without a slash is looked up
//! there, with or without `-50k` and `.mesh`), with the default parameters
//! or the given `key=value` stage parameters, and prints per model: tets,
//! rounding steps, field solves and the unit-field iterations they took
//! (work that does not depend on the machine's load), total stage I time
//! (including the workspace set-up and the Poisson factorization), the
//! time in quaternion field solves, the part of it spent building
//! preconditioners (setup), the time in Poisson solves, the rest
//! (workspaces, cut-open boundary, the initial field stage, label
//! bookkeeping), the patch and corner counts, and the
//! transition of each cut patch (cube rotation index, 0 = identity), then
//! the total over all models.

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::PathBuf;
use std::time::Instant;

use polycube_pipeline::Params;

fn resolve(bench: &std::path::Path, name: &str) -> PathBuf {
    if name.contains('/') {
        return PathBuf::from(name);
    }
    let stem = name.trim_end_matches(".mesh");
    let plain = bench.join(format!("{stem}.mesh"));
    if plain.exists() {
        plain
    } else {
        bench.join(format!("{stem}-50k.mesh"))
    }
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let pairs: Vec<(&str, &str)> = args.iter().filter_map(|a| a.split_once('=')).collect();
    let params = Params::from_pairs(pairs);
    let names: Vec<&String> = args.iter().filter(|a| !a.contains('=')).collect();
    let bench = common::models_dir().join("bench");
    let mut models: Vec<PathBuf> = if names.is_empty() {
        let mut v: Vec<PathBuf> = std::fs::read_dir(&bench)
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .map(|e| e.path())
                    .filter(|p| p.extension().is_some_and(|x| x == "mesh"))
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        v
    } else {
        names.iter().map(|a| resolve(&bench, a)).collect()
    };
    models.retain(|p| {
        let ok = p.exists();
        if !ok {
            eprintln!("skipping: {} is missing", p.display());
        }
        ok
    });
    if !params.0.is_empty() {
        println!("parameters: {:?}", params.0);
    }
    println!(
        "{:<20} {:>7} {:>6} {:>6} {:>6} {:>8} {:>8} {:>8} {:>9} {:>8} {:>8} {:>8}  transitions",
        "model",
        "tets",
        "steps",
        "solves",
        "outer",
        "total_s",
        "quat_s",
        "setup_s",
        "poisson_s",
        "other_s",
        "patches",
        "corners"
    );
    let mut sum = 0.0;
    for path in models {
        let raw = polycube_mesh::io::read_path(&path).expect("a readable model");
        let mesh =
            std::sync::Arc::new(polycube_mesh::PreparedMesh::prepare(&raw).expect("a valid model"));
        let state = common::cut_state(mesh.clone());
        let start = Instant::now();
        let done = common::run_stage1(&state, &params);
        let total = start.elapsed().as_secs_f64();
        sum += total;
        let r = &done.report["labeling"];
        let q = r["time_quaternion_s"].as_f64().unwrap_or(0.0);
        let p = r["time_poisson_s"].as_f64().unwrap_or(0.0);
        let setup = r["time_setup_s"].as_f64().unwrap_or(0.0);
        let rotations: Vec<usize> = done
            .cut
            .as_deref()
            .zip(done.quaternions.as_deref())
            .map(|(cut, q)| {
                polycube_pipeline::labeling::patch_rotations_from_field(cut, q)
                    .iter()
                    .map(|r| r.index())
                    .collect()
            })
            .unwrap_or_default();
        println!(
            "{:<20} {:>7} {:>6} {:>6} {:>6} {:>8.2} {:>8.2} {:>8.2} {:>9.2} {:>8.2} {:>8} {:>8}  {:?}",
            path.file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default(),
            mesh.mesh().tet_count(),
            r["iterations"].as_u64().unwrap_or(0),
            r["field_solves"].as_u64().unwrap_or(0),
            r["field_iterations"].as_u64().unwrap_or(0),
            total,
            q,
            setup,
            p,
            total - q - p,
            r["patches"].as_u64().unwrap_or(0),
            r["corners"].as_u64().unwrap_or(0),
            rotations
        );
    }
    println!(
        "{:<20} {:>7} {:>6} {:>6} {:>6} {:>8.2}",
        "all", "", "", "", "", sum
    );
}
