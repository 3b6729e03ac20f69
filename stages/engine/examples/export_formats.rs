//! File sizes and write times of every hex mesh format, and the render
//! times, on models run through the whole built-in pipeline:
//!
//!     cargo run --release -p polycube-engine --example export_formats -- [MODEL.mesh ...]
//!
//! Default model: `../shared/models/bench/cube-50k.mesh`. Per model it
//! prints the tets, hexes and boundary faces, then per format the bytes and
//! the best of three write times (into memory, so the disk does not count),
//! then the time of each PNG and of report.html.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use polycube_mesh::io::{
    Cells, DataArray, Facets, MeshOutput, SolverMesh, write_inp, write_medit, write_msh, write_vtk,
    write_vtu,
};
use polycube_mesh::{HexMesh, PreparedMesh};
use polycube_pipeline::{Params, PipelineState, Progress, RunContext, StageKind, run_stage};

/// Best of three runs of `f`, seconds, and its last result.
fn best_of_three<T>(mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..3 {
        let t = Instant::now();
        out = Some(f());
        best = best.min(t.elapsed().as_secs_f64());
    }
    (best, out.expect("ran"))
}

/// The hex mesh as the daemon exports it to Medit and VTK: boundary quads
/// with patch, label and reference, per-hex scaled Jacobian.
fn mesh_output<'a>(
    hex: &'a HexMesh,
    positions: &'a [[f64; 3]],
    quads: &'a [[usize; 4]],
) -> MeshOutput<'a> {
    let boundary = hex.tagged_boundary();
    let mut out = MeshOutput::new(positions, Cells::Hexes(&hex.hexes));
    out.cell_data = vec![DataArray::float(
        "scaled_jacobian",
        hex.hexes
            .iter()
            .map(|h| polycube_mesh::quality::hex_scaled_jacobian(&h.map(|v| hex.positions[v])))
            .collect(),
    )];
    out.facets = Facets::Quads(quads);
    out.facet_data = vec![
        DataArray::int("patch", boundary.iter().map(|b| b.patch as i64).collect()),
        DataArray::int("reference", boundary.iter().map(|b| b.reference).collect()),
    ];
    out
}

fn main() {
    let mut models: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if models.is_empty() {
        models.push(polycube_testkit::models_dir().join("bench/cube-50k.mesh"));
    }
    let registry = polycube_engine::builtin_registry();
    for path in models {
        let raw = match polycube_mesh::io::read_path(&path) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("{e}");
                continue;
            }
        };
        let mesh = Arc::new(PreparedMesh::prepare(&raw).expect("a bench model validates"));
        let mut state = PipelineState::new(mesh);
        let cancelled = AtomicBool::new(false);
        let sink = |_: Progress| {};
        let t = Instant::now();
        for kind in StageKind::ALL {
            let stage = registry.get(kind, "").expect("every stage is built in");
            let mut cache = None;
            let mut ctx = RunContext::new(&cancelled, &sink, &mut cache);
            state = run_stage(stage.as_ref(), &state, &Params::default(), &mut ctx)
                .unwrap_or_else(|e| panic!("{}: {}: {e}", path.display(), kind.name()));
        }
        let hex = state.hex.clone().expect("the pipeline made a hex mesh");
        println!(
            "{}: {} tets, {} hexes, {} boundary faces (pipeline {:.1} s)",
            path.display(),
            state.mesh.input_tets,
            hex.hexes.len(),
            hex.boundary.len(),
            t.elapsed().as_secs_f64()
        );
        let positions: Vec<[f64; 3]> = hex.positions.iter().map(|p| [p.x, p.y, p.z]).collect();
        let quads: Vec<[usize; 4]> = hex
            .tagged_boundary()
            .iter()
            .map(|b| hex.face_vertices(b.hex, b.face))
            .collect();
        println!("| format | bytes | write (ms) |\n|---|---:|---:|");
        type Writer<'w> = Box<dyn Fn(&mut Vec<u8>) + 'w>;
        let out = mesh_output(&hex, &positions, &quads);
        let solver = SolverMesh::of(&hex, &positions);
        let formats: Vec<(&str, Writer)> = vec![
            ("Medit .mesh", Box::new(|w| write_medit(&out, w).unwrap())),
            ("VTK legacy .vtk", Box::new(|w| write_vtk(&out, w).unwrap())),
            ("VTK XML .vtu", Box::new(|w| write_vtu(&out, w).unwrap())),
            (
                "Gmsh .msh 4.1 ASCII",
                Box::new(|w| write_msh(&solver, false, w).unwrap()),
            ),
            (
                "Gmsh .msh 4.1 binary",
                Box::new(|w| write_msh(&solver, true, w).unwrap()),
            ),
            ("Abaqus .inp", Box::new(|w| write_inp(&solver, w).unwrap())),
        ];
        for (name, write) in &formats {
            let (s, bytes) = best_of_three(|| {
                let mut b = Vec::new();
                write(&mut b);
                b
            });
            println!("| {name} | {} | {:.1} |", bytes.len(), 1e3 * s);
        }
        let renders: [(&str, polycube_render::Scene); 3] = [
            ("input.png", polycube_render::input_scene(&state)),
            (
                "domain.png",
                polycube_render::domain_scene(&state).expect("the map exists"),
            ),
            ("hex.png", polycube_render::hex_scene(&hex)),
        ];
        println!("| picture | facets | bytes | render (ms) |\n|---|---:|---:|---:|");
        let mut pictures = Vec::new();
        for (name, scene) in renders {
            let (s, png) = best_of_three(|| polycube_render::render_png(&scene, 960, 720).unwrap());
            println!(
                "| {name} | {} | {} | {:.1} |",
                scene.facets.len(),
                png.len(),
                1e3 * s
            );
            pictures.push((name, png));
        }
        let report = serde_json::Value::Object(state.report.clone().into_iter().collect());
        let (s, html) = best_of_three(|| {
            polycube_render::report_html(&state.mesh.name, &pictures, Some(&hex), &report)
        });
        println!("| report.html | - | {} | {:.1} |", html.len(), 1e3 * s);
    }
}
