//! Extracts the hex mesh of a synthetic map and writes what a user looks at:
//! the hex mesh (Medit with its `.sol`, and VTK, with per-hex quality), the
//! histogram picture and the `hex` report section.
//!
//! `cargo run -p polycube-hexex --release --example synthetic -- OUT_DIR [MODEL]`
//! where MODEL is a path to a `.mesh` file: a square torus (any solid of
//! revolution about z with a rectangular section) is unrolled to 48 x 4 x 4
//! hexes; anything else gets f = 4 x / (bounding-box diagonal) * sqrt(3).

use std::path::PathBuf;
use std::sync::Arc;

use polycube_hexex::{ExtractOptions, extract_and_report, hex_quality, histogram_svg, write_hex};
use polycube_mesh::PreparedMesh;
use polycube_pipeline::{PipelineState, StageKind};
use polycube_testkit::synthetic::{axial_unrolling, map_of_positions, unrolled_map};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(args.next().ok_or("usage: synthetic OUT_DIR [MODEL.mesh]")?);
    let model = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| polycube_testkit::models_dir().join("square_torus.mesh"));
    std::fs::create_dir_all(&out)?;
    let mesh = Arc::new(PreparedMesh::prepare(&polycube_mesh::io::read_path(
        &model,
    )?)?);
    let m = mesh.mesh();
    let cut = polycube_cut::compute_cut(m)?;
    let (map, transitions) = if mesh.topology.genus() == 1 {
        let (base, deck) = axial_unrolling(m, [48.0, 4.0, 4.0]);
        unrolled_map(m, &cut, &base, &deck)?
    } else {
        let lo = m
            .positions()
            .iter()
            .fold(polycube_mesh::Vec3::repeat(f64::INFINITY), |a, p| a.inf(p));
        let hi = m
            .positions()
            .iter()
            .fold(polycube_mesh::Vec3::repeat(f64::NEG_INFINITY), |a, p| {
                a.sup(p)
            });
        let scale = 4.0 * 3f64.sqrt() / (hi - lo).norm();
        (map_of_positions(m, &cut, |p| (p - lo) * scale), Vec::new())
    };
    let mut state = PipelineState::new(mesh.clone());
    state.cut = Some(Arc::new(cut));
    state.transitions = Some(transitions);
    state.map = Some(map);
    state.map_stage = Some(StageKind::Quantize);
    let (hex, section) = extract_and_report(&state, &ExtractOptions::default(), &|| Ok(()))?;
    let stem = model
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("model");
    for ext in ["mesh", "vtk"] {
        for path in write_hex(&hex, &out.join(format!("{stem}-hex.{ext}")))? {
            println!("wrote {}", path.display());
        }
    }
    std::fs::write(
        out.join(format!("{stem}-histogram.svg")),
        histogram_svg(&hex_quality(&hex)),
    )?;
    std::fs::write(
        out.join(format!("{stem}-hex.json")),
        serde_json::to_string_pretty(&section)?,
    )?;
    println!("{}", serde_json::to_string_pretty(&section)?);
    Ok(())
}
