//! Hex extraction and quality report timings on 50K-tet bench models with
//! synthetic maps (target: well under 10 s together at 10-20K hexes):
//! `cube-50k` under f = 25 x (15 625 hexes) and `square_torus-50k` unrolled
//! to 140 x 10 x 10 hexes across its cut (14 000 hexes).
//!
//! Run with `cargo bench -p polycube-hexex --bench extract`.

use std::sync::Arc;
use std::time::Instant;

use polycube_hexex::{ExtractOptions, extract_hex, quality_report};
use polycube_mesh::PreparedMesh;
use polycube_testkit::synthetic::{axial_unrolling, map_of_positions, unrolled_map};

fn main() {
    let dir = polycube_testkit::bench_dir();
    if !dir.exists() {
        eprintln!("skipping: {} is missing", dir.display());
        return;
    }
    println!(
        "{:<18} {:>6} {:>7} {:>7} {:>9} {:>8} {:>9} {:>8} {:>9} {:>8} {:>8} {:>8}",
        "model",
        "tets",
        "hexes",
        "expect",
        "closed",
        "min_sj",
        "haus_rel",
        "vol",
        "charts_s",
        "points_s",
        "cells_s",
        "report_s"
    );
    for (name, expected) in [
        ("cube-50k", 25 * 25 * 25),
        ("square_torus-50k", 140 * 10 * 10),
    ] {
        let raw =
            polycube_mesh::io::read_path(&dir.join(format!("{name}.mesh"))).expect("model reads");
        let mesh = Arc::new(PreparedMesh::prepare(&raw).expect("model validates"));
        let m = mesh.mesh();
        let cut = polycube_cut::compute_cut(m).expect("cut");
        let (map, transitions) = if name.starts_with("cube") {
            (map_of_positions(m, &cut, |p| 25.0 * p), Vec::new())
        } else {
            let (base, deck) = axial_unrolling(m, [140.0, 10.0, 10.0]);
            unrolled_map(m, &cut, &base, &deck).expect("unrolls")
        };
        let total = Instant::now();
        let extraction = extract_hex(
            m,
            &cut,
            &transitions,
            &map,
            &ExtractOptions::default(),
            &|| Ok(()),
        )
        .expect("extracts");
        let start = Instant::now();
        let report = quality_report(&extraction.cells.hex, m);
        let report_s = start.elapsed().as_secs_f64();
        let total_s = total.elapsed().as_secs_f64();
        let [charts_s, points_s, cells_s] = extraction.seconds;
        println!(
            "{name:<18} {:>6} {:>7} {:>7} {:>9} {:>8.4} {:>9.2e} {:>8.5} {:>9.3} {:>8.3} {:>8.3} {:>8.3}   total {total_s:.3} s",
            m.tet_count(),
            report.hexes,
            expected,
            report.boundary.closed_manifold(),
            report.scaled_jacobian.min,
            report.hausdorff_relative(),
            report.volume_ratio(),
            charts_s,
            points_s,
            cells_s,
            report_s,
        );
        println!(
            "{:<18} unresolved cubes {}, unmatched facet points {}, inverted tets {}, degenerate tets {}, hausdorff samples {:?}",
            "",
            extraction.cells.unresolved_total(),
            extraction.unmatched_facet_points,
            extraction.inverted_tets,
            extraction.degenerate_tets,
            report.hausdorff.samples
        );
    }
}
