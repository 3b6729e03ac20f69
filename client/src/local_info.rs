//! `polycube info FILE`: what the pipeline will see in a mesh file, computed
//! locally through the library, without a daemon.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use polycube_cut::{compute_cut, cut_report};
use polycube_mesh::{PreparedMesh, SurfaceMesh, io::read_path};
use polycube_pipeline::{model_report, surface_report};
use serde_json::{Value, json};

/// The `info` report of the mesh file at `path`: the `model` section, the
/// boundary surfaces, the `cut` section (when the file holds one solid) and
/// the time spent reading.
pub fn info(path: &Path) -> anyhow::Result<Value> {
    let start = Instant::now();
    let raw = read_path(path)?;
    let read_s = start.elapsed().as_secs_f64();
    if raw.is_surface() {
        // A surface: what validation finds; tets come from tetrahedralize.
        let surface = SurfaceMesh::from_raw(&raw)?;
        return Ok(json!({ "model": surface_report(&surface), "read_s": read_s }));
    }
    let prepared = PreparedMesh::prepare(&raw)?;
    let mesh = prepared.mesh();
    let mut report = json!({
        "model": model_report(&prepared),
        "boundary_surfaces": prepared.topology.boundary_components,
        "read_s": read_s,
    });
    match prepared.require_single_solid() {
        Ok(()) => {
            let cut = compute_cut(mesh).with_context(|| format!("cutting {}", path.display()))?;
            report["cut"] = cut_report(mesh, &cut);
        }
        Err(e) => report["cut"] = json!({ "skipped": e.to_string() }),
    }
    Ok(report)
}

/// Prints [`info`] as JSON or as lines of text.
pub fn run(path: &Path, as_json: bool) -> anyhow::Result<()> {
    let report = info(path)?;
    if as_json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let m = &report["model"];
    println!("model                {}", m["name"].as_str().unwrap_or(""));
    if m["input"] == "surface" {
        println!(
            "surface              {} points, {} triangles, {} closed shells",
            m["surface_vertices"], m["surface_triangles"], m["surface_shells"]
        );
        println!("volume               {}", m["volume"]);
        println!("area                 {}", m["area"]);
        println!("tets                 none yet: `run` tetrahedralizes it (a plugin, e.g. tetgen)");
        for w in m["warnings"].as_array().into_iter().flatten() {
            eprintln!("warning: {}", w.as_str().unwrap_or(""));
        }
        return Ok(());
    }
    println!("vertices             {}", m["vertices"]);
    println!(
        "tets                 {} ({} after splitting {} tets)",
        m["tets"], m["tets_after_split"], m["split_tets"]
    );
    println!("boundary facets      {}", m["boundary_facets"]);
    println!("components           {}", m["components"]);
    println!(
        "boundary components  {} ({} voids)",
        m["boundary_components"], m["voids"]
    );
    println!("genus                {}", m["genus"]);
    for (i, s) in report["boundary_surfaces"]
        .as_array()
        .into_iter()
        .flatten()
        .enumerate()
    {
        println!(
            "  surface {i}: {} facets, Euler characteristic {}, genus {}{}",
            s["facets"],
            s["euler_characteristic"],
            s["genus"],
            if s["is_void"] == json!(true) {
                ", void"
            } else {
                ""
            }
        );
    }
    let c = &report["cut"];
    if let Some(skipped) = c["skipped"].as_str() {
        println!("cut                  skipped: {skipped}");
    } else {
        println!(
            "cut                  {} facets in {} patches, {} complex cut edges, chart simply connected: {}",
            c["cut_facets"], c["cut_patches"], c["complex_cut_edges"], c["chart_simply_connected"]
        );
    }
    for w in m["warnings"].as_array().into_iter().flatten() {
        eprintln!("warning: {}", w.as_str().unwrap_or(""));
    }
    Ok(())
}
