//! Hex quality against robustPolycube (issue 11's targets): every model of
//! shared/models and shared/models/cad, at the default size and at the
//! peer's hex count (`quantize.hexes`), one line each with the written
//! mesh's hexes, min and mean scaled Jacobian, Hausdorff distance, volume
//! ratio, improve_hex's share of the time, the verdict, and the peer's
//! figures beside ours.
//!
//! `cargo bench -p polycube-engine --bench quality -- [MODEL...]` (names like
//! `sphere` or `cad/flange`; default: all). `QUALITY_PARAMS="stage.key=value ..."`
//! sets stage parameters, e.g. `improve_hex.raise_rounds=0` for the mesh
//! without the worst-hex ascent. `QUALITY_SEEDS=N` adds, after each row, N
//! rows of the same model with every input vertex moved by up to 1e-9 of
//! the bounding-box diagonal (seeds 1..N, size `default~1` and so on): the
//! worst hex and the Hausdorff distance turn on decisions made near
//! thresholds (a crease snap, a padding candidate), and these rows show how
//! far a figure moves when nothing that matters does.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use polycube_engine::Choice;
use polycube_pipeline::{Params, PipelineState, StageKind};
use serde_json::Value;

/// robustPolycube at its defaults on the shared models, measured with an
/// independent Verdict evaluator on its written mesh (issue 11's table):
/// hexes, min and mean scaled Jacobian.
const PEER: [(&str, usize, f64, f64); 11] = [
    ("cube", 1332, 0.539, 0.947),
    ("sphere", 1215, 0.417, 0.935),
    ("bent_tube", 1119, 0.044, 0.824),
    ("c_shape", 1735, 0.402, 0.920),
    ("torus", 616, 0.572, 0.831),
    ("square_torus", 927, 0.079, 0.806),
    ("nut", 332, 0.201, 0.668),
    ("l_bracket", 1722, 0.380, 0.887),
    ("double_torus", 1496, 0.518, 0.884),
    ("rocker", 1329, 0.178, 0.777),
    ("chair", 2019, 0.290, 0.890),
];

fn main() {
    let shared = polycube_testkit::models_dir();
    let mut models: Vec<PathBuf> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .map(|a| {
            let p = PathBuf::from(&a);
            if p.exists() {
                p
            } else {
                shared.join(format!("{a}.mesh"))
            }
        })
        .collect();
    if models.is_empty() {
        for dir in [shared.clone(), shared.join("cad")] {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                eprintln!("skipping: {} is missing", dir.display());
                continue;
            };
            let mut found: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "mesh"))
                .filter(|p| !p.to_string_lossy().ends_with("-50k.mesh"))
                .collect();
            found.sort();
            models.extend(found);
        }
    }
    let registry = polycube_engine::builtin_registry();
    println!(
        "{:<16} {:>8} | {:>6} {:>6} {:>6} {:>7} {:>6} {:>8} {:>6} | {:>6} {:>6} {:>6} | verdict",
        "model",
        "size",
        "hexes",
        "minSJ",
        "meanSJ",
        "hausd",
        "vol",
        "total_s",
        "impr%",
        "p.hex",
        "p.min",
        "p.mean"
    );
    let seeds: u64 = std::env::var("QUALITY_SEEDS")
        .ok()
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    for path in &models {
        let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("?");
        let peer = PEER.iter().find(|p| p.0 == name);
        let sizes = std::iter::once(None).chain(peer.map(|p| Some(p.1)));
        for hexes in sizes {
            for seed in 0..=seeds {
                run_model(path, &registry, hexes, peer, seed);
            }
        }
    }
}

fn run_model(
    path: &Path,
    registry: &polycube_pipeline::Registry,
    hexes: Option<usize>,
    peer: Option<&(&str, usize, f64, f64)>,
    seed: u64,
) {
    let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("?");
    let mut size = hexes.map_or("default".to_string(), |n| format!("{n}"));
    if seed > 0 {
        size = format!("{size}~{seed}");
    }
    let mesh = match polycube_mesh::io::read_path(path)
        .map_err(|e| e.to_string())
        .map(|raw| jiggled(raw, seed))
        .and_then(|raw| polycube_mesh::PreparedMesh::prepare(&raw).map_err(|e| e.to_string()))
    {
        Ok(m) => Arc::new(m),
        Err(e) => return println!("{name:<16} {size:>8} | does not load: {e}"),
    };
    let quantize = hexes.map(|n| n.to_string());
    // QUALITY_PARAMS="improve_hex.raise_rounds=0 ..." sets parameters of any stage.
    let extra = std::env::var("QUALITY_PARAMS").unwrap_or_default();
    let choose = |k: StageKind| {
        let mut params = match (&quantize, k) {
            (Some(n), StageKind::Quantize) => Params::from_pairs([("hexes", n.as_str())]),
            _ => Params::default(),
        };
        for (key, value) in extra.split_whitespace().filter_map(|kv| kv.split_once('=')) {
            if let Some((stage, name)) = key.split_once('.') {
                if stage == k.name() {
                    params.0.insert(name.to_string(), value.to_string());
                }
            }
        }
        Choice {
            implementation: String::new(),
            params,
        }
    };
    let start = Instant::now();
    let run = polycube_engine::run_pipeline(
        registry,
        PipelineState::new(mesh),
        &StageKind::ALL,
        &choose,
        &AtomicBool::new(false),
        &|_, _| {},
    );
    let total = start.elapsed().as_secs_f64();
    let improve: f64 = run
        .seconds
        .iter()
        .filter(|(k, _)| *k == StageKind::ImproveHex)
        .map(|(_, s)| s)
        .sum();
    let r = serde_json::to_value(&run.state.report).unwrap_or_default();
    let written = &r["hex"];
    let f = |v: &Value, digits: usize| {
        v.as_f64()
            .map_or("-".to_string(), |x| format!("{x:.digits$}"))
    };
    let verdict = match &run.verdict {
        Some(v) if v.valid => format!("valid ({}, {} ref)", v.labels, run.refinements),
        Some(v) => format!("invalid: {}", v.reasons.join("; ")),
        None => "-".into(),
    };
    let (p_hex, p_min, p_mean) = peer.map_or(("-".into(), "-".into(), "-".into()), |p| {
        (
            p.1.to_string(),
            format!("{:.3}", p.2),
            format!("{:.3}", p.3),
        )
    });
    println!(
        "{name:<16} {size:>8} | {:>6} {:>6} {:>6} {:>7} {:>6} {total:>8.2} {:>6.1} | {p_hex:>6} {p_min:>6} {p_mean:>6} | {verdict}",
        f(&written["hexes"], 0),
        f(&written["min_scaled_jacobian"], 3),
        f(&written["mean_scaled_jacobian"], 3),
        f(&written["hausdorff_rel"], 4),
        f(&written["volume_ratio"], 4),
        100.0 * improve / total.max(1e-9),
    );
}

/// `raw` with every vertex moved by up to 1e-9 of its bounding-box diagonal
/// in each coordinate, pseudo-randomly by `seed` (0: unchanged).
fn jiggled(mut raw: polycube_mesh::RawMesh, seed: u64) -> polycube_mesh::RawMesh {
    if seed == 0 {
        return raw;
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in &raw.positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let diagonal = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    // xorshift64*: a fixed sequence per seed, no dependency.
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut uniform = || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for p in &mut raw.positions {
        for x in p.iter_mut() {
            *x += 1e-9 * diagonal * uniform();
        }
    }
    raw
}
