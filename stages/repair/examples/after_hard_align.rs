//! Repair of real polycube maps: the stage II map of each model (extrinsic
//! labels, identity field, before quantization), so the figures show how the
//! repair does on the distortion a polycube map really has.
//!
//! Run with `cargo run --release -p polycube-repair --example after_hard_align [-- [--bench] MODEL...]`
//! (`DIAGNOSE=1` adds counts of structurally flat tets, `DIAGNOSE=2` lists
//! the tets still inverted, `TRACE=1` prints every value of eps).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use polycube_hard_align::stage::{HardAlignOptions, hard_align};
use polycube_mesh::PreparedMesh;
use polycube_pipeline::{PipelineState, StageKind};
use polycube_repair::foldover_free::UntangleOptions;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let bench = args.iter().any(|a| a == "--bench");
    let wanted: Vec<&String> = args.iter().filter(|a| !a.starts_with('-')).collect();
    let dir = polycube_testkit::models_dir();
    let dir = if bench { dir.join("bench") } else { dir };
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("models")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    files.retain(|p| p.extension().is_some_and(|e| e == "mesh"));
    files.sort();
    println!(
        "{:<14} {:>7} {:>8} {:>8} {:>7} {:>7} {:>6} {:>6} {:>10} {:>10} {:>9} {:>8} {:>8}",
        "model",
        "tets",
        "inv_bef",
        "inv_aft",
        "forced",
        "inv_frc",
        "outer",
        "iters",
        "min_det_b",
        "min_det_a",
        "stop",
        "moved",
        "repair_s"
    );
    for path in files {
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("")
            .trim_end_matches("-50k")
            .to_string();
        if !wanted.is_empty() && !wanted.iter().any(|w| **w == name) {
            continue;
        }
        let raw = polycube_mesh::io::read_path(&path).expect("model reads");
        let mesh = Arc::new(PreparedMesh::prepare(&raw).expect("model validates"));
        let m = mesh.mesh();
        let Ok(cut) = polycube_cut::compute_cut(m) else {
            println!("{name:<14} cut failed");
            continue;
        };
        let mut state = PipelineState::closest_axis_labeled(mesh.clone(), cut);
        let aligned = match hard_align(&state, &HardAlignOptions::default(), &|| Ok(())) {
            Ok(r) => r,
            Err(e) => {
                println!("{name:<14} stage II failed: {e}");
                continue;
            }
        };
        state.labels = Some(aligned.labels.iter().map(|&l| Some(l)).collect());
        state.transitions = Some(aligned.transitions.clone());
        state.map = Some(aligned.map.clone());
        state.map_stage = Some(StageKind::HardAlign);
        let start = Instant::now();
        let progress = |s: &polycube_repair::foldover_free::UntangleStatus| {
            if std::env::var("TRACE").is_ok() {
                eprintln!("    {s:?}");
            }
        };
        let outcome =
            polycube_repair::repair(&state, &UntangleOptions::default(), &|| Ok(()), &progress);
        match &outcome {
            Ok(out) => {
                let r = &out.result;
                println!(
                    "{name:<14} {:>7} {:>8} {:>8} {:>7} {:>7} {:>6} {:>6} {:>10.2e} {:>10.2e} {:>9} {:>8.3} {:>8.2}",
                    m.tet_count(),
                    out.inverted_before,
                    out.inverted_after,
                    out.forced.tets.len(),
                    out.inverted_after_forced,
                    r.after.outer_iterations,
                    r.after.iterations,
                    out.min_det_before,
                    out.min_det_after,
                    r.stop.name(),
                    out.max_displacement,
                    start.elapsed().as_secs_f64()
                );
            }
            Err(e) => println!("{name:<14} repair failed: {e}"),
        }
        if let Ok(out) = &outcome {
            println!(
                "  evaluations {} energy {:.6}",
                out.result.after.evaluations, out.result.energy
            );
        }
        if std::env::var("DIAGNOSE").is_ok() {
            diagnose(&state);
        }
    }
}

/// For each tet still inverted after repair: which coordinates of its
/// corners the planes fix, and at what values.
fn diagnose(state: &PipelineState) {
    let mesh = state.mesh.mesh();
    let cut = state.cut.as_deref().unwrap();
    let map = state.map.as_deref().unwrap();
    let reduced = polycube_repair::ReducedMap::new(
        mesh,
        cut,
        state.transitions.as_deref().unwrap(),
        state.labels.as_deref().unwrap(),
        map,
    )
    .unwrap();
    // A chart vertex's coordinate d is pinned when its canonical source is fixed.
    let pinned = |cv: usize, d: usize| {
        let s = reduced.gluing.coordinate_source(cv, d);
        reduced.fixed[reduced.gluing.group_of[cv]][s.source].then(|| map[cv][d])
    };
    let common_plane = |cvs: &[usize]| {
        (0..3).any(|d| {
            let v: Vec<Option<f64>> = cvs.iter().map(|&c| pinned(c, d)).collect();
            v.iter().all(|x| x.is_some()) && v.iter().all(|x| *x == v[0])
        })
    };
    let flat_tets = cut
        .chart
        .tet_vertices
        .iter()
        .filter(|t| common_plane(&t[..]))
        .count();
    let conn = mesh.conn();
    let mut flat_facets = 0;
    for (f, tets) in conn.facet_tets.iter().enumerate() {
        if tets[1] == polycube_mesh::NONE || cut.cut_facets.binary_search(&f).is_ok() {
            continue;
        }
        let t = tets[0];
        let cvs: Vec<usize> = conn.facets[f]
            .iter()
            .map(|&v| cut.chart.corner(mesh.tets(), t, v))
            .collect();
        if common_plane(&cvs) {
            flat_facets += 1;
        }
    }
    let c = mesh.conn();
    let bridging = (0..c.edges.len())
        .filter(|&e| !c.edge_on_boundary[e] && c.edges[e].iter().all(|&v| c.vertex_on_boundary[v]))
        .count();
    let four = mesh
        .tets()
        .iter()
        .filter(|t| t.iter().all(|&v| c.vertex_on_boundary[v]))
        .count();
    println!(
        "  structurally flat: {flat_tets} tets, {flat_facets} interior facets in a boundary plane; \
         interior edges joining boundary vertices: {bridging}; tets with 4 boundary corners: {four}"
    );
    let out =
        polycube_repair::repair(state, &UntangleOptions::default(), &|| Ok(()), &|_| {}).unwrap();
    let new = &out.map;
    let forced = polycube_repair::forced_degeneracy::forced_degeneracy(mesh, cut, &reduced);
    for (t, tet) in cut.chart.tet_vertices.iter().enumerate() {
        let [a, b, c, d] = tet.map(|i| new[i]);
        let det = (b - a).cross(&(c - a)).dot(&(d - a));
        if det > 0.0 || std::env::var("DIAGNOSE").as_deref() != Ok("2") {
            continue;
        }
        let corners: Vec<String> = tet
            .iter()
            .map(|&cv| {
                let g = reduced.gluing.group_of[cv];
                let f = reduced.fixed[g];
                let on_b = mesh.conn().vertex_on_boundary[cut.chart.vertex_origin[cv]];
                format!(
                    "{}{}{}{} ({:.3},{:.3},{:.3})",
                    if on_b { "B" } else { "i" },
                    if f[0] { "x" } else { "-" },
                    if f[1] { "y" } else { "-" },
                    if f[2] { "z" } else { "-" },
                    new[cv].x,
                    new[cv].y,
                    new[cv].z
                )
            })
            .collect();
        let boundary_facets = mesh.conn().tet_facets[t]
            .iter()
            .filter(|&&f| mesh.conn().is_boundary_facet(f))
            .count();
        let kind = if forced.tets.binary_search(&t).is_ok() {
            "forced"
        } else {
            "FREE"
        };
        println!(
            "  {kind} tet {t} det {det:.2e} boundary facets {boundary_facets}: {}",
            corners.join(" | ")
        );
    }
}
