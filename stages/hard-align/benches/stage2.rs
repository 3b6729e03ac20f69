//! Stage II timings on the 50K-tet bench models, split into clean-up,
//! transitions, field re-solve and hard alignment (target: under 5 s
//! together), with the patches and corners before and after the clean-up.
//!
//! Run with `cargo bench -p polycube-hard-align --bench stage2 [-- MODEL...]`.
//! By default labels come from an extrinsic labelling (closest axis to each
//! normal, identity field and map): no stage I run is needed, and its ragged
//! patch borders give the clean-up more to do than stage I's labels. With
//! `STAGE2_LABELS=stage1` they come from stage I instead (successive rounding;
//! `STAGE1_SOLVER` exact, scalar or multigrid, default multigrid;
//! `STAGE1_REACH`, default 0.05), run first and timed separately (`stage1_s`,
//! not part of `stage2_s`). `STAGE2_RESOLVE=false` skips the field re-solve
//! after the clean-up (the stage's `resolve_field=false`).
//! `STAGE2_COMPARE_TOLERANCES=1e-5,3e-3,1e-2` re-runs stage II with each
//! re-solve tolerance (radians) and compares field, map and transitions with
//! the first one's.
//! `STAGE2_MODELS=small` runs the ~4K-tet models instead, for comparing
//! counts with the bench versions.
//!
//! Columns: `in_pat/cor` patches/corners of the labels stage II gets,
//! `relabel` facets the clean-up changed, `pat/cor` patches/corners after
//! it, `stage2_s` the four parts together, `wall_s` the whole call (with
//! the input checks); then the re-solve's parts and, on a second line, what
//! the clean-up did.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use polycube_hard_align::stage::{HardAlignOptions, HardAlignResult, hard_align};
use polycube_mesh::PreparedMesh;
use polycube_pipeline::PipelineState;
use polycube_soft_align::successive_rounding::{
    FieldSolver, RoundingParams, SolveStats, Workspace, initial_labeling, run_rounding,
};

fn main() {
    let small = std::env::var("STAGE2_MODELS").is_ok_and(|v| v == "small");
    let models = polycube_testkit::models_dir();
    let dir = if small { models } else { models.join("bench") };
    if !dir.exists() {
        eprintln!("skipping: {} is missing", dir.display());
        return;
    }
    let extrinsic = !std::env::var("STAGE2_LABELS").is_ok_and(|v| v == "stage1");
    let resolve = !std::env::var("STAGE2_RESOLVE").is_ok_and(|v| v == "false");
    println!("field re-solve after clean-up: {resolve}");
    let solver = std::env::var("STAGE1_SOLVER").unwrap_or_else(|_| "multigrid".into());
    let params = RoundingParams {
        solver: FieldSolver::from_name(&solver)
            .expect("STAGE1_SOLVER is exact, scalar or multigrid"),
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
        .filter(|p| p.extension().is_some_and(|x| x == "mesh"))
        .collect();
    files.sort();
    println!(
        "{:<13} {:>6} {:>8} {:>10} {:>7} {:>9} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9} {:>9} {:>8}  resolve: setup/field/map s, iterations/inner",
        "model",
        "tets",
        "stage1_s",
        "in_pat/cor",
        "relabel",
        "pat/cor",
        "inverted",
        "max_err",
        "clean_s",
        "transit_s",
        "resolve_s",
        "align_s",
        "stage2_s",
        "wall_s",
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
        let mut stage1_s = None;
        if !extrinsic {
            let t = Instant::now();
            let cut = state.cut.clone().expect("cut");
            let ws = Workspace::new(&mesh, Some(&cut)).expect("stage I workspace");
            let q = vec![[1.0, 0.0, 0.0, 0.0]; m.tet_count()];
            let map = ws.poisson.solve(&q);
            let mut labeling = initial_labeling(&ws, q, map);
            let mut stats = SolveStats::default();
            if let Err(e) =
                run_rounding(&ws, &mut labeling, &params, &mut stats, &|| Ok(()), &|_| {})
            {
                println!("{name:<13} stage I failed: {e}");
                continue;
            }
            state.labels = Some(labeling.labels);
            state.quaternions = Some(labeling.quaternions);
            state.map = Some(labeling.map);
            stage1_s = Some(t.elapsed().as_secs_f64());
        }
        let before = polycube_pipeline::labeling::state_label_structure(&state)
            .map(|s| format!("{}/{}", s.patch_count, s.corners.len()))
            .unwrap_or_default();
        let start = Instant::now();
        let options = HardAlignOptions {
            resolve_field: resolve,
            ..Default::default()
        };
        match hard_align(&state, &options, &|| Ok(())) {
            Ok(r) => {
                let wall = start.elapsed().as_secs_f64();
                let t = &r.times;
                let resolve = r.resolve_stats.map_or("-".into(), |s| {
                    format!(
                        "{:.3}/{:.3} ({:.3} hierarchy)/{:.3}, {}/{}, rotations changed {}{}",
                        s.setup_s,
                        s.field_s,
                        s.preconditioner_s,
                        s.map_s,
                        s.iterations,
                        s.inner_iterations,
                        s.rotations_changed,
                        if s.converged { "" } else { " (not converged)" }
                    )
                });
                println!(
                    "{name:<13} {:>6} {:>8} {:>10} {:>7} {:>9} {:>8} {:>8.1e} {:>8.3} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>8.3}  {resolve}",
                    m.tet_count(),
                    stage1_s.map_or("-".into(), |s| format!("{s:.2}")),
                    before,
                    r.cleanup.relabeled_facets,
                    format!("{}/{}", r.patches.count(), r.patches.corners.len()),
                    r.inverted_tets,
                    r.violations.max_relative(),
                    t.cleanup,
                    t.transitions,
                    t.resolve,
                    t.alignment,
                    t.total(),
                    wall,
                );
                let c = &r.cleanup;
                if c.relabeled_facets > 0 || r.label_repair.moves > 0 {
                    println!(
                        "{:<13} clean-up: {} passes, teeth {}, merged disks {}, turning points {}; validity repair: {} moves, {} facets, {} left",
                        "",
                        c.passes,
                        c.teeth,
                        c.merged_disks,
                        c.turning_points,
                        r.label_repair.moves,
                        r.label_repair.relabeled_facets,
                        r.label_repair.stuck,
                    );
                }
            }
            Err(e) => println!("{name:<13} stage II failed: {e}"),
        }
        if let Ok(list) = std::env::var("STAGE2_COMPARE_TOLERANCES") {
            let tolerances: Vec<f64> = list.split(',').filter_map(|t| t.parse().ok()).collect();
            compare_tolerances(&name, &state, &tolerances);
        }
    }
}

/// Stage II with each re-solve tolerance, compared with the first one's
/// result: the largest rotation angle between the fields (degrees), the
/// largest distance between the hard-aligned maps relative to the bounding
/// box diagonal, and transitions that differ.
fn compare_tolerances(name: &str, state: &PipelineState, tolerances: &[f64]) {
    let mut reference: Option<HardAlignResult> = None;
    for &tolerance in tolerances {
        let options = HardAlignOptions {
            resolve_tolerance: tolerance,
            ..Default::default()
        };
        let r = match hard_align(state, &options, &|| Ok(())) {
            Ok(r) => r,
            Err(e) => {
                println!("{name:<13} tolerance {tolerance:.0e}: stage II failed: {e}");
                continue;
            }
        };
        let Some(stats) = r.resolve_stats else {
            println!("{name:<13} no re-solve (the clean-up changed no label)");
            return;
        };
        let (angle, distance, rotations) = match &reference {
            None => (0.0, 0.0, 0),
            Some(f) => {
                let (qa, qb) = (f.quaternions.as_deref(), r.quaternions.as_deref());
                let angle = qa.zip(qb).map_or(f64::NAN, |(qa, qb)| {
                    qa.iter()
                        .zip(qb)
                        .map(|(a, b)| {
                            let d: f64 = (0..4).map(|k| a[k] * b[k]).sum();
                            2.0 * d.abs().min(1.0).acos()
                        })
                        .fold(0.0, f64::max)
                });
                let distance = f
                    .map
                    .iter()
                    .zip(&r.map)
                    .map(|(a, b)| (a - b).norm())
                    .fold(0.0, f64::max)
                    / f.violations.diagonal;
                let rotations = (f.rounded.rotations.iter())
                    .zip(&r.rounded.rotations)
                    .filter(|(a, b)| a != b)
                    .count();
                (angle.to_degrees(), distance, rotations)
            }
        };
        println!(
            "{name:<13} tolerance {tolerance:.0e}: resolve {:.3} s, {} iterations / {} inner{}, field within {angle:.2e} deg, map within {distance:.1e} diag, {rotations} transitions differ, inverted {}, max_err {:.1e}",
            r.times.resolve,
            stats.iterations,
            stats.inner_iterations,
            if stats.converged {
                ""
            } else {
                " (not converged)"
            },
            r.inverted_tets,
            r.violations.max_relative(),
        );
        if reference.is_none() {
            reference = Some(r);
        }
    }
}
