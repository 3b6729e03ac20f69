//! Prepares each mesh file given on the command line (validation, the
//! splits, topology) 5 times and prints the best time per file, with the
//! best time of the chord split alone (`polycube_mesh::chords`):
//! `cargo run --release -p polycube-mesh --example prepare_time -- FILES...`.

use std::path::Path;
use std::time::{Duration, Instant};

use polycube_mesh::{PreparedMesh, TetMesh, split_boundary_tets, split_chords};

/// The best of 5 runs of `f`, with its last result.
fn best_of_5<T>(mut f: impl FnMut() -> T) -> (Duration, T) {
    let mut best = Duration::MAX;
    let mut last = None;
    for _ in 0..5 {
        let start = Instant::now();
        let result = f();
        best = best.min(start.elapsed());
        last = Some(result);
    }
    (best, last.expect("ran 5 times"))
}

fn main() {
    let files: Vec<String> = std::env::args().skip(1).collect();
    if files.is_empty() {
        eprintln!("usage: prepare_time FILE...");
        std::process::exit(2);
    }
    for file in &files {
        let raw = match polycube_mesh::io::read_path(Path::new(file)) {
            Ok(raw) => raw,
            Err(e) => {
                println!("{file}: error: {e}");
                continue;
            }
        };
        let (prepare, result) = best_of_5(|| PreparedMesh::prepare(&raw));
        let m = match result {
            Ok(m) => m,
            Err(e) => {
                println!("{file}: error: {e}");
                continue;
            }
        };
        let input = TetMesh::from_raw(&raw).expect("prepared once").mesh;
        let sec3 = split_boundary_tets(&input);
        let (chords, _) = best_of_5(|| split_chords(sec3.clone()));
        println!(
            "{file}: prepare {:.1} ms (chord split {:.1} ms); {} tets in, {} out; {} tets split, {} chord edges, {} chord facets",
            prepare.as_secs_f64() * 1e3,
            chords.as_secs_f64() * 1e3,
            m.input_tets,
            m.mesh().tet_count(),
            m.split.split_tets,
            m.split.split_edges,
            m.split.split_facets,
        );
    }
}
