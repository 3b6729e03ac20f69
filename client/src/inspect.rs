//! `polycube info FILE`: what the pipeline sees in a mesh file, asked of a
//! daemon's Inspect (the one `--server` names, else a private one started
//! for this command), which reads, splits and cuts it without keeping it.

use std::path::Path;

use serde_json::{Value, json};

use crate::connect::{self, Target};
use crate::meshes;
use crate::private_daemon::PrivateDaemon;

/// Inspects the file at `path` on `target` (a private daemon when `None`)
/// and prints the report as JSON or as lines of text.
pub async fn run(target: Option<Target>, path: &Path, as_json: bool) -> anyhow::Result<()> {
    let (_private, target) = match target {
        Some(t) => (None, t),
        None => {
            let d = PrivateDaemon::start(&[])?;
            let t = d.target.clone();
            (Some(d), t)
        }
    };
    let mut client = connect::connect(&target).await?;
    let report = meshes::inspect(&mut client, path).await?;
    if as_json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_text(&report);
    }
    Ok(())
}

/// The report as lines of text; its warnings to stderr.
fn print_text(report: &Value) {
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
    } else {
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
                c["cut_facets"],
                c["cut_patches"],
                c["complex_cut_edges"],
                c["chart_simply_connected"]
            );
        }
    }
    for w in m["warnings"].as_array().into_iter().flatten() {
        eprintln!("warning: {}", w.as_str().unwrap_or(""));
    }
}
