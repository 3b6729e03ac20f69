//! Stage II timings on the 50K-tet bench models: transitions, clean-up and
//! hard alignment, each timed separately (target: under 5 s together).
//!
//! Run with `cargo bench -p polycube-hard-align --bench stage2 [-- MODEL...]`.
//! By default labels come from an extrinsic labelling (closest axis to each
//! normal, identity field and map): no stage I run is needed, and its ragged
//! patch borders give the clean-up more to do than stage I's labels. With
//! `STAGE2_LABELS=stage1` they come from stage I instead (successive rounding;
//! `STAGE1_SOLVER` exact or scalar, default scalar; `STAGE1_REACH`, default
//! 0.05), run first and not timed; on 50K tets that currently takes over ten
//! minutes per model. `STAGE2_RESOLVE=false` skips the field re-solve after
//! the clean-up (the stage's `resolve_field=false`).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use polycube_hard_align::stage::{HardAlignOptions, hard_align};
use polycube_mesh::PreparedMesh;
use polycube_pipeline::{Axis, PipelineState};
use polycube_soft_align::successive_rounding::{
    FieldSolver, RoundingParams, SolveStats, Workspace, initial_labeling, run_rounding,
};

fn main() {
    let dir = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/models/bench"
    ));
    if !dir.exists() {
        eprintln!("skipping: {} is missing", dir.display());
        return;
    }
    let extrinsic = !std::env::var("STAGE2_LABELS").is_ok_and(|v| v == "stage1");
    let resolve = !std::env::var("STAGE2_RESOLVE").is_ok_and(|v| v == "false");
    println!("field re-solve after clean-up: {resolve}");
    let solver = std::env::var("STAGE1_SOLVER").unwrap_or_else(|_| "multigrid".into());
    let params = RoundingParams {
        solver: FieldSolver::from_name(&solver).expect("STAGE1_SOLVER is exact or scalar"),
        reach: std::env::var("STAGE1_REACH")
            .ok()
            .and_then(|r| r.parse().ok())
            .unwrap_or(0.05),
        ..Default::default()
    };
    if extrinsic {
        println!("labels: extrinsic");
    } else {
        println!("labels: stage I ({solver} solver, reach {})", params.reach);
    }
    let wanted: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("bench dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    files.sort();
    println!(
        "{:<16} {:>7} {:>8} {:>11} {:>9} {:>10} {:>9} {:>8} {:>8} {:>10} {:>9} {:>9}",
        "model",
        "tets",
        "patches",
        "corners",
        "inverted",
        "max_error",
        "transit_s",
        "clean_s",
        "align_s",
        "stage2_s",
        "resolve_s",
        "setup_s"
    );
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
        let setup = Instant::now();
        let raw = polycube_mesh::io::read_path(&path).expect("model reads");
        let mesh = Arc::new(PreparedMesh::prepare(&raw).expect("model validates"));
        let m = mesh.mesh();
        let cut = match polycube_cut::compute_cut(m) {
            Ok(c) => c,
            Err(e) => {
                println!("{name:<16} cut failed: {e}");
                continue;
            }
        };
        let mut state = PipelineState::new(mesh.clone());
        state.map = Some(
            cut.chart
                .vertex_origin
                .iter()
                .map(|&v| m.positions()[v])
                .collect(),
        );
        state.cut = Some(Arc::new(cut));
        state.quaternions = Some(vec![[1.0, 0.0, 0.0, 0.0]; m.tet_count()]);
        state.labels = Some(
            m.conn()
                .boundary
                .iter()
                .map(|b| Some(Axis::closest(&b.normal)))
                .collect(),
        );
        if !extrinsic {
            let cut = state.cut.clone().expect("cut");
            let ws = Workspace::new(&mesh, Some(&cut)).expect("stage I workspace");
            let q = vec![[1.0, 0.0, 0.0, 0.0]; m.tet_count()];
            let map = ws.poisson.solve(&q);
            let mut labeling = initial_labeling(&ws, q, map);
            let mut stats = SolveStats::default();
            if let Err(e) = run_rounding(
                &ws,
                &mut labeling,
                &RoundingParams::default(),
                &mut stats,
                &|| Ok(()),
                &|_| {},
            ) {
                println!("{name:<16} stage I failed: {e}");
                continue;
            }
            state.labels = Some(labeling.labels);
            state.quaternions = Some(labeling.quaternions);
            state.map = Some(labeling.map);
        }
        let setup_s = setup.elapsed().as_secs_f64();
        let start = Instant::now();
        let options = HardAlignOptions {
            resolve_field: resolve,
            ..Default::default()
        };
        match hard_align(&state, &options, &|| Ok(())) {
            Ok(r) => {
                let total = start.elapsed().as_secs_f64();
                println!(
                    "{name:<16} {:>7} {:>8} {:>11} {:>9} {:>10.2e} {:>9.3} {:>8.3} {:>8.3} {:>10.3} {:>9.3} {:>9.2}",
                    m.tet_count(),
                    r.patches.count(),
                    r.patches.corners.len(),
                    r.inverted_tets,
                    r.violations.max_relative(),
                    r.seconds[0],
                    r.seconds[1],
                    r.seconds[2],
                    total,
                    r.resolve_seconds,
                    setup_s
                );
            }
            Err(e) => println!("{name:<16} stage II failed: {e}"),
        }
    }
}
