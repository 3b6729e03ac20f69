//! Repair followed by hex extraction on synthetic quantized maps: the cube
//! at f = s x with its interior shaken until many tets invert, repaired,
//! then extracted by `polycube-hexex`, so the repaired map is shown to give
//! a valid hex mesh (every hex positive, closed manifold boundary).
//!
//! Run with `cargo run --release -p polycube-repair --example repair_then_extract [-- --bench]`.

use std::sync::Arc;

use polycube_hexex::{ExtractOptions, extract_and_report};
use polycube_mesh::PreparedMesh;
use polycube_repair::foldover_free::UntangleOptions;
use polycube_repair::synthetic::{perturb_interior, scaled_identity_state};

fn main() {
    let bench = std::env::args().any(|a| a == "--bench");
    let dir = polycube_testkit::models_dir();
    let path = if bench {
        dir.join("bench/cube-50k.mesh")
    } else {
        dir.join("cube.mesh")
    };
    let raw = polycube_mesh::io::read_path(&path).expect("model reads");
    let mesh = Arc::new(PreparedMesh::prepare(&raw).expect("model validates"));
    let cut = polycube_cut::compute_cut(mesh.mesh()).expect("cut");
    for (scale, fraction, amplitude) in [(4.0, 1.0, 0.35), (8.0, 1.0, 0.3), (8.0, 0.05, 1.5)] {
        let mut state = scaled_identity_state(mesh.clone(), cut.clone(), scale);
        let h = scale * (mesh.mesh().volume() / mesh.mesh().tet_count() as f64 * 8.5).cbrt();
        perturb_interior(&mut state, fraction, amplitude * h, 7);
        let raw_hex = extract_and_report(&state, &ExtractOptions::default(), &|| Ok(()));
        let outcome =
            polycube_repair::repair(&state, &UntangleOptions::default(), &|| Ok(()), &|_| {})
                .expect("repair runs");
        let mut repaired = state.clone();
        repaired.map = Some(outcome.map.clone());
        let (hex, section) = extract_and_report(&repaired, &ExtractOptions::default(), &|| Ok(()))
            .expect("hex extraction of the repaired map");
        let sj = &section["scaled_jacobian"];
        println!(
            "scale {scale}: inverted tets {} -> {} ({:.2} s); before repair: {}; after: {} hexes \
             (expected {}), scaled Jacobian min {} mean {}, negative fraction {}, closed manifold {}",
            outcome.inverted_before,
            outcome.inverted_after,
            outcome.seconds,
            match raw_hex {
                Ok((h, s)) => format!(
                    "{} hexes, scaled Jacobian min {}",
                    h.hexes.len(),
                    s["scaled_jacobian"]["min"]
                ),
                Err(e) => format!("extraction failed: {e}"),
            },
            hex.hexes.len(),
            (scale as usize).pow(3),
            sj["min"],
            sj["mean"],
            sj["negative_fraction"],
            section["closed_manifold"]
        );
    }
}
