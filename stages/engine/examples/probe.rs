//! Diagnostic run of the whole pipeline on one model, writing the labels and
//! domain after stage I and stage II and the tets that stay inverted, so a
//! failure can be looked at stage by stage.
//!
//! `cargo run --release -p polycube-engine --example probe -- MODEL OUTDIR [STAGE.KEY=VALUE]... [--extrinsic]`

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use polycube_mesh::io::{Cells, DataArray, Facets, MeshOutput, write_path};
use polycube_pipeline::{
    Params, PipelineState, Progress, RunContext, StageCache, StageKind, run_stage,
};

fn write_labels(state: &PipelineState, path: PathBuf, on_domain: bool) {
    let m = state.mesh.mesh();
    let labels = state.labels.clone().unwrap_or_default();
    let refs: Vec<i64> = (0..m.conn().boundary.len())
        .map(|b| {
            labels
                .get(b)
                .copied()
                .flatten()
                .map_or(0, |a| a.index() as i64 + 1)
        })
        .collect();
    if on_domain {
        let Ok(d) = polycube_hard_align::domain_mesh(state) else {
            return;
        };
        let nb = refs.len();
        let mut out = MeshOutput::new(&d.positions, Cells::Tets(&d.tets));
        let tris: Vec<[usize; 3]> = d.facets[..nb].to_vec();
        out.facets = Facets::Triangles(&tris);
        out.facet_data = vec![DataArray::int("ref", refs)];
        let _ = write_path(&out, &path);
    } else {
        let positions = m.position_arrays();
        let tris = m.boundary_triangles();
        let mut out = MeshOutput::new(&positions, Cells::Tets(m.tets()));
        out.facets = Facets::Triangles(&tris);
        out.facet_data = vec![DataArray::int("ref", refs)];
        let _ = write_path(&out, &path);
    }
}

fn inverted_centroids(state: &PipelineState) -> Vec<[f64; 3]> {
    let (Some(cut), Some(map)) = (&state.cut, &state.map) else {
        return vec![];
    };
    let m = state.mesh.mesh();
    let mut out = Vec::new();
    for (t, c) in cut.chart.tet_vertices.iter().enumerate() {
        let v =
            polycube_mesh::geometry::signed_volume(&map[c[0]], &map[c[1]], &map[c[2]], &map[c[3]]);
        if v <= 0.0 {
            let p = m.tets()[t]
                .iter()
                .fold(polycube_mesh::Vec3::zeros(), |a, &i| a + m.positions()[i])
                / 4.0;
            out.push([p.x, p.y, p.z]);
        }
    }
    out
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let model = PathBuf::from(&args[0]);
    let out = PathBuf::from(&args[1]);
    std::fs::create_dir_all(&out).unwrap();
    let extrinsic = args.iter().any(|a| a == "--extrinsic");
    let mut params: Vec<(StageKind, String, String)> =
        vec![(StageKind::Repair, "allow_inverted".into(), "true".into())];
    for a in &args[2..] {
        if let Some((k, v)) = a.split_once('=') {
            let (s, key) = k.split_once('.').unwrap();
            params.push((StageKind::from_name(s).unwrap(), key.into(), v.into()));
        }
    }
    let raw = polycube_mesh::io::read_path(&model).unwrap();
    let mesh = Arc::new(polycube_mesh::PreparedMesh::prepare(&raw).unwrap());
    let registry = polycube_engine::builtin_registry();
    let cancelled = AtomicBool::new(false);
    let sink = |_: Progress| {};
    let mut state = PipelineState::new(mesh.clone());
    for kind in StageKind::ALL {
        if extrinsic && kind == StageKind::QuaternionField {
            let cut = state.cut.as_deref().unwrap().clone();
            let mut s = PipelineState::closest_axis_labeled(mesh.clone(), cut);
            s.history = state.history.clone();
            s.history
                .push((StageKind::QuaternionField, "extrinsic".into()));
            s.history.push((StageKind::Rounding, "extrinsic".into()));
            s.rounding = Some(polycube_pipeline::RoundingProgress {
                iterations: 0,
                label_changes: vec![0; s.boundary_facet_count()],
                complete: true,
            });
            s.map_stage = Some(StageKind::Rounding);
            s.report = state.report.clone();
            state = s;
            continue;
        }
        if extrinsic && kind == StageKind::Rounding {
            write_labels(&state, out.join("s1_labels.mesh"), false);
            continue;
        }
        let Some(default) = registry.default_name(kind) else {
            continue;
        };
        let stage = registry.get(kind, default).unwrap();
        let p = Params(
            params
                .iter()
                .filter(|(k, _, _)| *k == kind)
                .map(|(_, a, b)| (a.clone(), b.clone()))
                .collect(),
        );
        let mut cache: StageCache = None;
        let t = Instant::now();
        let result = run_stage(
            stage.as_ref(),
            &state,
            &p,
            &mut RunContext::new(&cancelled, &sink, &mut cache),
        );
        let secs = t.elapsed().as_secs_f64();
        match result {
            Ok(next) => state = next,
            Err(e) => {
                println!("{} failed after {secs:.2}s: {e}", kind.name());
                break;
            }
        }
        let r = &state.report;
        match kind {
            StageKind::Rounding => {
                println!(
                    "stage I {secs:.2}s: patches {} corners {}",
                    r["labeling"]["patches"], r["labeling"]["corners"]
                );
                write_labels(&state, out.join("s1_labels.mesh"), false);
                write_labels(&state, out.join("s1_domain.mesh"), true);
            }
            StageKind::HardAlign => {
                let a = &r["alignment"];
                println!(
                    "stage II {secs:.2}s: patches {} corners {} inverted {} cleanup {}\n  repair {}\n  realizability {}\n  validity {} {}",
                    a["patches"],
                    a["corners"],
                    a["inverted_tets"],
                    a["cleanup"],
                    a["label_repair"],
                    a["realizability"],
                    a["label_validity"],
                    a["label_violations"]
                );
                write_labels(&state, out.join("s2_labels.mesh"), false);
                write_labels(&state, out.join("s2_domain.mesh"), true);
                let inv = inverted_centroids(&state);
                std::fs::write(
                    out.join("s2_inverted.json"),
                    serde_json::to_string(&inv).unwrap(),
                )
                .unwrap();
                if std::env::var("REPAIR_S2").is_ok() {
                    let t = Instant::now();
                    let o = polycube_repair::repair(
                        &state,
                        &polycube_repair::foldover_free::UntangleOptions::default(),
                        &|| Ok(()),
                        &|_| {},
                    )
                    .unwrap();
                    println!(
                        "  repair of the stage II map {:.2}s: before {} after {} stop {}",
                        t.elapsed().as_secs_f64(),
                        o.inverted_before,
                        o.inverted_after,
                        o.result.stop.name()
                    );
                    let mut s2 = state.clone();
                    s2.map = Some(o.map.clone());
                    let inv = inverted_centroids(&s2);
                    std::fs::write(
                        out.join("s2r_inverted.json"),
                        serde_json::to_string(&inv).unwrap(),
                    )
                    .unwrap();
                    write_labels(&s2, out.join("s2r_domain.mesh"), true);
                    // the inverted tets in domain coordinates
                    let cut = s2.cut.as_deref().unwrap();
                    let map = &o.map;
                    let dom: Vec<[f64; 3]> = cut
                        .chart
                        .tet_vertices
                        .iter()
                        .filter_map(|c| {
                            let v = polycube_mesh::geometry::signed_volume(
                                &map[c[0]], &map[c[1]], &map[c[2]], &map[c[3]],
                            );
                            (v <= 0.0).then(|| {
                                let p = (map[c[0]] + map[c[1]] + map[c[2]] + map[c[3]]) / 4.0;
                                [p.x, p.y, p.z]
                            })
                        })
                        .collect();
                    std::fs::write(
                        out.join("s2r_inverted_domain.json"),
                        serde_json::to_string(&dom).unwrap(),
                    )
                    .unwrap();
                }
            }
            StageKind::Quantize => {
                let q = &r["quantization"];
                println!(
                    "quantize {secs:.2}s: scale {} collapsed {} inverted {}",
                    q["scale"], q["collapsed_patches"], q["inverted_tets"]
                );
                write_labels(&state, out.join("q_domain.mesh"), true);
            }
            StageKind::Repair => {
                let q = &r["repair"];
                println!(
                    "repair {secs:.2}s: before {} after {} stop {}",
                    q["inverted_before"], q["inverted_after"], q["stop"]
                );
                let inv = inverted_centroids(&state);
                std::fs::write(
                    out.join("r_inverted.json"),
                    serde_json::to_string(&inv).unwrap(),
                )
                .unwrap();
                if std::env::var("DIAG").is_ok() {
                    diagnose(&state);
                }
            }
            StageKind::ExtractHex => {
                let h = &r["hex"];
                println!(
                    "extract {secs:.2}s: hexes {} closed {} minSJ {} volume {} hausdorff {}",
                    h["hexes"],
                    h["closed_manifold"],
                    h["scaled_jacobian"]["min"],
                    h["volume_ratio"],
                    h["hausdorff_rel"]
                );
            }
            StageKind::ImproveHex => {
                let h = &r["hex"];
                println!(
                    "improve {secs:.2}s: hexes {} closed {} minSJ {}",
                    h["hexes"], h["closed_manifold"], h["min_scaled_jacobian"]
                );
            }
            _ => {}
        }
    }
    let r: serde_json::Value = serde_json::to_value(&state.report).unwrap();
    let r = &r;
    let f = &r["hex"];
    let valid = r["repair"]["inverted_after"] == 0
        && f["closed_manifold"] == true
        && f["min_scaled_jacobian"].as_f64().is_some_and(|x| x > 0.0)
        && f["volume_ratio"]
            .as_f64()
            .is_some_and(|x| (x - 1.0).abs() <= 0.02)
        && f["hausdorff_rel"].as_f64().is_some_and(|x| x <= 0.02);
    println!(
        "SUMMARY {:<22} pat {:>3} cor {:>3} | s2 {:>9} pat {:>3} inv {:>5} | rep inv {:>4} | closed {} minSJ {:.3} vol {:.3} haus {:.4} | {}",
        model.file_stem().unwrap().to_string_lossy(),
        r["labeling"]["patches"],
        r["labeling"]["corners"],
        r["alignment"]["realizability"]["labels"]
            .as_str()
            .unwrap_or("-"),
        r["alignment"]["patches"],
        r["alignment"]["inverted_tets"],
        r["repair"]["inverted_after"],
        f["closed_manifold"],
        f["min_scaled_jacobian"].as_f64().unwrap_or(f64::NAN),
        f["volume_ratio"].as_f64().unwrap_or(f64::NAN),
        f["hausdorff_rel"].as_f64().unwrap_or(f64::NAN),
        if valid { "VALID" } else { "INVALID" }
    );
    std::fs::write(
        out.join("report.json"),
        serde_json::to_string_pretty(&state.report).unwrap(),
    )
    .unwrap();
}

fn diagnose(state: &PipelineState) {
    let mesh = state.mesh.mesh();
    let cut = state.cut.as_deref().unwrap();
    let map = state.map.as_deref().unwrap();
    let labels = state.labels.clone().unwrap();
    let reduced = polycube_repair::ReducedMap::new(
        mesh,
        cut,
        state.transitions.as_deref().unwrap(),
        &labels,
        map,
    )
    .unwrap();
    let conn = mesh.conn();
    for (t, tet) in cut.chart.tet_vertices.iter().enumerate() {
        let [a, b, c, d] = tet.map(|i| map[i]);
        let det = (b - a).cross(&(c - a)).dot(&(d - a));
        if det > 0.0 {
            continue;
        }
        let corners: Vec<String> = tet
            .iter()
            .map(|&cv| {
                let g = reduced.gluing.group_of[cv];
                let f = reduced.fixed[g];
                let on_b = conn.vertex_on_boundary[cut.chart.vertex_origin[cv]];
                let p = mesh.positions()[cut.chart.vertex_origin[cv]];
                format!(
                    "{}{}{}{} v{} ({:.3},{:.3},{:.3}) in ({:.4},{:.4},{:.4})",
                    if on_b { "B" } else { "i" },
                    if f[0] { "x" } else { "-" },
                    if f[1] { "y" } else { "-" },
                    if f[2] { "z" } else { "-" },
                    cut.chart.vertex_origin[cv],
                    map[cv].x,
                    map[cv].y,
                    map[cv].z,
                    p.x,
                    p.y,
                    p.z
                )
            })
            .collect();
        let bf = conn.tet_facets[t]
            .iter()
            .filter(|&&f| conn.is_boundary_facet(f))
            .count();
        println!(
            "  tet {t} det {det:.2e} bfacets {bf}: {}",
            corners.join(" | ")
        );
    }
}
