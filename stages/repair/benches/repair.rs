//! Repair timings on the 50K-tet bench models (target: well under 20 s for
//! a few hundred inverted tets), with synthetic maps so no earlier stage has
//! to be finished (see `polycube_repair::synthetic`):
//!
//! - `identity`: f = 16 x with identity transitions (the unit cube's faces
//!   at integers; other models keep their boundary coordinates);
//! - `ball`: the radial map of the sphere onto a cube, 16 units across;
//! - `torus`: the torus unrolled into a bar 64 long that turns a quarter
//!   turn, its cut transition a quarter rotation plus a translation.
//!
//! Each model gets its natural map (cube: identity, sphere: ball, torus and
//! square_torus: torus, others: identity) unless `--map=` says otherwise.
//! Then a fraction (`--fraction=`, default 0.01) of the interior vertices is
//! thrown by up to `--amplitude=` (default 1.5) edge lengths per coordinate,
//! deterministically.
//!
//! Run with `cargo bench -p polycube-repair --bench repair [-- [--map=M]
//! [--fraction=F] [--amplitude=A] [--inner=N] [--kernel] [--trace] MODEL...]`
//! (default models: cube sphere torus). Each row prints tets, vertices
//! moved, inverted tets before and after (and after among the tets the
//! constraints force flat), eps values, iterations, energy evaluations, the
//! smallest relative determinant, why it stopped, and the wall and CPU
//! seconds of the repair alone with CPU ns per tet and evaluation (the
//! machine is shared, so wall time also counts other work).

use std::sync::Arc;
use std::time::Instant;

use polycube_mesh::{PreparedMesh, Vec3};
use polycube_pipeline::PipelineState;
use polycube_repair::foldover_free::{UntangleOptions, UntangleStatus};
use polycube_repair::synthetic::{
    ball_to_cube_state, perturb_interior, scaled_identity_state, unrolled_torus_state,
};
use polycube_repair::{FoldoverFreeEnergy, Reference};

/// CPU seconds this process has used (user + system), from /proc.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    // utime and stime are fields 14 and 15 of the line, 11 and 12 after the name.
    (ticks(11) + ticks(12)) / 100.0
}

fn natural_map(model: &str) -> &'static str {
    match model {
        "sphere" => "ball",
        "torus" | "square_torus" => "torus",
        _ => "identity",
    }
}

/// Average tet edge length of `state`'s map.
fn edge_length(state: &PipelineState) -> f64 {
    let map = state.map.as_deref().unwrap();
    let tets = &state.cut.as_deref().unwrap().chart.tet_vertices;
    let volume: f64 = tets
        .iter()
        .map(|t| {
            let [a, b, c, d]: [Vec3; 4] = t.map(|i| map[i]);
            (b - a).cross(&(c - a)).dot(&(d - a)) / 6.0
        })
        .sum();
    (volume / tets.len() as f64 * 6.0 * 2f64.sqrt()).cbrt()
}

fn main() {
    let dir = polycube_testkit::bench_dir();
    if !dir.exists() {
        eprintln!("skipping: {} is missing", dir.display());
        return;
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |name: &str| {
        args.iter()
            .find_map(|a| a.strip_prefix(name))
            .map(str::to_string)
    };
    let number = |name: &str, default: f64| {
        value(name)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(default)
    };
    let (fraction, amplitude) = (number("--fraction=", 0.01), number("--amplitude=", 1.5));
    let forced_map = value("--map=");
    let (kernel, trace) = (
        args.iter().any(|a| a == "--kernel"),
        args.iter().any(|a| a == "--trace"),
    );
    let mut options = UntangleOptions::default();
    if let Some(n) = value("--inner=").and_then(|v| v.parse().ok()) {
        options.inner_iterations = n;
    }
    let mut models: Vec<String> = args
        .iter()
        .filter(|a| !a.starts_with('-'))
        .cloned()
        .collect();
    if models.is_empty() {
        models = vec!["cube".into(), "sphere".into(), "torus".into()];
    }
    println!(
        "{:<13} {:<8} {:>6} {:>6} {:>7} {:>7} {:>6} {:>4} {:>6} {:>6} {:>9} {:>9} {:>7} {:>6} {:>6}",
        "model",
        "map",
        "tets",
        "moved",
        "inv_bef",
        "inv_aft",
        "forced",
        "eps",
        "iters",
        "evals",
        "min_det",
        "stop",
        "wall_s",
        "cpu_s",
        "ns/tet"
    );
    for name in models {
        let path = dir.join(format!("{name}-50k.mesh"));
        let raw = match polycube_mesh::io::read_path(&path) {
            Ok(r) => r,
            Err(e) => {
                println!("{name:<13} cannot read: {e}");
                continue;
            }
        };
        let mesh = Arc::new(PreparedMesh::prepare(&raw).expect("model validates"));
        let cut = polycube_cut::compute_cut(mesh.mesh()).expect("cut");
        let kind = forced_map
            .clone()
            .unwrap_or_else(|| natural_map(&name).to_string());
        let mut state = match kind.as_str() {
            "ball" => ball_to_cube_state(mesh.clone(), cut, 8.0),
            "torus" => match unrolled_torus_state(mesh.clone(), cut, 64.0) {
                Ok(s) => s,
                Err(e) => {
                    println!("{name:<13} cannot unroll: {e}");
                    continue;
                }
            },
            _ => scaled_identity_state(mesh.clone(), cut, 16.0),
        };
        let original = state.map.clone().unwrap();
        let h = edge_length(&state);
        perturb_interior(&mut state, fraction, amplitude * h, 2024);
        let moved = original
            .iter()
            .zip(state.map.as_deref().unwrap())
            .filter(|(a, b)| a != b)
            .count();
        if kernel {
            let chart = &state.cut.as_deref().unwrap().chart;
            let map = state.map.as_deref().unwrap();
            let energy =
                FoldoverFreeEnergy::new(mesh.mesh(), chart, map, options.lambda, Reference::Input)
                    .unwrap();
            let mut g = vec![Vec3::zeros(); map.len()];
            let mut scratch = Default::default();
            let (c0, t0, mut e) = (cpu_seconds(), Instant::now(), 0.0);
            for _ in 0..200 {
                e += energy.value_and_gradient_with(map, 0.1, &mut g, &mut scratch);
            }
            // Seconds per 1e9 tet evaluations are nanoseconds per tet.
            let giga_tets = 200.0 * mesh.mesh().tet_count() as f64 / 1e9;
            let wall = t0.elapsed().as_secs_f64() / giga_tets;
            let cpu = (cpu_seconds() - c0) / giga_tets;
            println!(
                "{name:<13} energy and gradient: {wall:.1} wall and {cpu:.1} CPU ns per tet (sum {e:.3})"
            );
        }
        let start = Instant::now();
        let cpu = cpu_seconds();
        let progress = |s: &UntangleStatus| {
            if trace {
                eprintln!("    {s:?} at {:.2} s", start.elapsed().as_secs_f64());
            }
        };
        let outcome =
            polycube_repair::repair(&state, &options, &|| Ok(()), &progress).expect("repair runs");
        let (wall, cpu) = (start.elapsed().as_secs_f64(), cpu_seconds() - cpu);
        let r = &outcome.result;
        let per_tet =
            cpu / (r.after.evaluations.max(1) as f64 * mesh.mesh().tet_count() as f64) * 1e9;
        println!(
            "{name:<13} {kind:<8} {:>6} {:>6} {:>7} {:>7} {:>6} {:>4} {:>6} {:>6} {:>9.2e} {:>9} {:>7.2} {:>6.2} {:>6.0}",
            mesh.mesh().tet_count(),
            moved,
            outcome.inverted_before,
            outcome.inverted_after,
            outcome.inverted_after_forced,
            r.after.outer_iterations,
            r.after.iterations,
            r.after.evaluations,
            r.after.min_det,
            r.stop.name(),
            wall,
            cpu,
            per_tet
        );
    }
}
