//! How the pipeline scales with the tet count (issue 13): a shared solid's
//! boundary is filled by TetGen at about 50K, 200K, 500K and 1M tets, and
//! the whole pipeline runs on each, one child process per size so that
//! each size's memory is its own. Per stage: seconds, threads busy (CPU
//! seconds over wall seconds, from /proc/self/stat) and peak resident
//! memory (VmHWM from /proc/self/status, reset before each stage through
//! /proc/self/clear_refs), all measured by the OS; then the log-log slope
//! of each stage's time against the tet count, between neighbouring sizes
//! and fitted over all.
//!
//! It lives in the TetGen plugin crate because it links TetGen (AGPL-3.0).
//!
//! `cargo bench -p polycube-plugin-tetgen --bench scaling -- [MODEL...]`
//! (names of `shared/models/bench`, default `rocker-50k`);
//! `SCALING_TETS=50000,200000` chooses the sizes (TetGen's count, within
//! 15%; the pipeline's count after the Sec. 3 split is the one printed and
//! fitted). Repair runs with `allow_inverted=true` so every stage is timed;
//! the `result` line says how many tets stayed inverted, and the `verdict`
//! line whether the one attempt timed is valid (the runner would refine an
//! invalid one, so a row is then not the whole of a `polycube run`).
//! `SCALING_AS_IS=1` runs each MODEL (a tet mesh, e.g. one saved as below)
//! as it is, once, without TetGen.
//! `SCALING_SAVE=DIR` also writes each size's TetGen mesh to
//! `DIR/MODEL-TETS.mesh` (Medit), so a stage can be profiled on it alone
//! (`polycube run DIR/MODEL-TETS.mesh ...`) without filling the solid again.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use polycube_mesh::SurfaceMesh;
use polycube_pipeline::{
    Params, PipelineState, RunContext, Stage, StageCache, StageKind, run_stage,
};

const DEFAULT_TETS: [usize; 4] = [50_000, 200_000, 500_000, 1_000_000];

/// TetGen runs at most this many times per size, correcting the edge.
const ATTEMPTS: usize = 4;

/// A TetGen count within this fraction of the target is kept.
const TOLERANCE: f64 = 0.15;

/// One stage's figures in one child.
#[derive(Debug, Clone)]
struct Measure {
    stage: String,
    seconds: f64,
    threads: f64,
    peak_mib: f64,
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    if args.first().map(String::as_str) == Some("--child") {
        return child(Path::new(&args[1]), args[2].parse().expect("a tet count"));
    }
    let shared = polycube_testkit::bench_dir();
    let mut models: Vec<PathBuf> = args
        .iter()
        .map(|a| {
            let p = PathBuf::from(a);
            if p.exists() {
                p
            } else {
                shared.join(format!("{a}.mesh"))
            }
        })
        .collect();
    if models.is_empty() {
        models.push(shared.join("rocker-50k.mesh"));
    }
    let as_is = std::env::var_os("SCALING_AS_IS").is_some();
    let sizes: Vec<usize> = if as_is {
        vec![0]
    } else {
        std::env::var("SCALING_TETS")
            .ok()
            .map(|v| v.split(',').filter_map(|s| s.trim().parse().ok()).collect())
            .unwrap_or_else(|| DEFAULT_TETS.to_vec())
    };
    let me = std::env::current_exe().expect("the bench's own path");
    for model in &models {
        if !model.exists() {
            eprintln!("skipping: {} is missing", model.display());
            continue;
        }
        let name = model.file_stem().and_then(|s| s.to_str()).unwrap_or("?");
        let mut rows: Vec<(usize, Vec<Measure>)> = Vec::new();
        for &target in &sizes {
            let out = Command::new(&me)
                .arg("--child")
                .arg(model)
                .arg(target.to_string())
                .output()
                .expect("the bench runs itself");
            let text = String::from_utf8_lossy(&out.stdout);
            let (tets, measures, notes) = parse(&text);
            if !out.status.success() || tets == 0 {
                println!(
                    "{name} at {target} tets: the child failed ({}): {}",
                    out.status,
                    String::from_utf8_lossy(&out.stderr)
                        .lines()
                        .last()
                        .unwrap_or("")
                );
                continue;
            }
            print_size(name, target, tets, &measures);
            for note in notes {
                println!("{note}");
            }
            rows.push((tets, measures));
        }
        print_slopes(name, &rows);
    }
}

/// Fills the model's boundary with about `target` tets, runs every stage,
/// and prints `tets N` then one `stage NAME SECONDS THREADS PEAK_MIB` line
/// per stage (and `failed STAGE: ERROR` if one fails).
fn child(model: &Path, target: usize) {
    let raw = polycube_mesh::io::read_path(model).expect("the model reads");
    if target == 0 {
        let mesh =
            polycube_mesh::PreparedMesh::prepare(&raw).expect("the model is a valid tet mesh");
        drop(raw);
        return run_stages(PipelineState::new(Arc::new(mesh)), Vec::new());
    }
    let surface = Arc::new(SurfaceMesh::from_raw(&raw).expect("the model's boundary is a surface"));
    let tetgen = polycube_plugin_tetgen::Tetgen;
    // The edge of a regular tet of volume V / target; TetGen's quality bound
    // adds tets beyond that count, so one correction of the edge by the cube
    // root of the miss lands near the target.
    let mut edge = (surface.volume() / target as f64 * 6.0 * 2f64.sqrt()).cbrt();
    let mut measures = Vec::new();
    let surface_state = PipelineState::new_surface(surface);
    let mut state = None;
    for attempt in 0..ATTEMPTS {
        reset_peak();
        let (cpu0, t0) = (cpu_seconds(), Instant::now());
        let params = Params::from_pairs([("edge_length", format!("{edge}").as_str())]);
        let filled = run(&tetgen, &surface_state, &params).expect("TetGen fills the surface");
        let tetgen_tets = filled.report["tetrahedralize"]["tets"]
            .as_f64()
            .unwrap_or(f64::NAN);
        let miss = tetgen_tets / target as f64;
        if attempt + 1 == ATTEMPTS || (miss - 1.0).abs() < TOLERANCE {
            measures.push(measure("tetrahedralize", cpu0, t0));
            println!("tetgen_tets {tetgen_tets}");
            state = Some(filled);
            break;
        }
        edge *= miss.cbrt();
    }
    let state = state.expect("the last attempt is kept");
    if let Ok(dir) = std::env::var("SCALING_SAVE") {
        save(&state, model, Path::new(&dir));
    }
    run_stages(state, measures);
}

/// Runs every stage after tetrahedralize on `state` and prints what
/// [`child`] says it prints.
fn run_stages(mut state: PipelineState, mut measures: Vec<Measure>) {
    println!("tets {}", state.mesh.mesh().tet_count());
    let registry = polycube_engine::builtin_registry();
    for kind in StageKind::ALL
        .into_iter()
        .filter(|k| *k != StageKind::Tetrahedralize)
    {
        let stage = registry.get(kind, "").expect("a built-in implementation");
        reset_peak();
        let (cpu0, t0) = (cpu_seconds(), Instant::now());
        // Every stage is timed even where repair leaves tets inverted; the
        // row says so.
        let params = if kind == StageKind::Repair {
            Params::from_pairs([("allow_inverted", "true")])
        } else {
            Params::default()
        };
        match run(stage.as_ref(), &state, &params) {
            Ok(next) => state = next,
            Err(e) => {
                println!("failed {}: {e}", kind.name());
                break;
            }
        }
        measures.push(measure(kind.name(), cpu0, t0));
    }
    for m in &measures {
        println!(
            "stage {} {} {} {}",
            m.stage, m.seconds, m.threads, m.peak_mib
        );
    }
    let r = serde_json::to_value(&state.report).unwrap_or_default();
    println!(
        "result inverted_after_repair={} hexes={} min_sj={} labels_patches={}",
        r["repair"]["inverted_after"],
        r["hex"]["hexes"],
        r["hex"]["min_scaled_jacobian"],
        r["alignment"]["patches"]
    );
    // One attempt at the default size, as timed: the runner's verdict on
    // it (an invalid one `polycube run` would refine or fail, and the
    // rows above would not be its whole time).
    match polycube_pipeline::verdict::verdict(&state.report) {
        Some(v) if v.valid => println!("verdict valid ({} labels)", v.labels),
        Some(v) => println!(
            "verdict invalid ({} labels): {}",
            v.labels,
            v.reasons.join("; ")
        ),
        None => println!("verdict none (no hex mesh)"),
    }
    // What the time per tet is made of, for the slopes: work counts of the
    // two stages that grow fastest.
    let l = &r["labeling"];
    let q = &r["repair"];
    println!(
        "work rounding_steps={} field_solves={} field_iterations={} inner_iterations={} time_quaternion_s={} time_poisson_s={} time_setup_s={} repair_iterations={} repair_outer={} repair_evaluations={}",
        l["iterations"],
        l["field_solves"],
        l["field_iterations"],
        l["inner_iterations"],
        l["time_quaternion_s"],
        l["time_poisson_s"],
        l["time_setup_s"],
        q["iterations"],
        q["outer_iterations"],
        q["evaluations"]
    );
}

/// Writes the filled mesh as `DIR/MODEL-TETS.mesh`.
fn save(state: &PipelineState, model: &Path, dir: &Path) {
    let mesh = state.mesh.mesh();
    let positions: Vec<[f64; 3]> = mesh.positions().iter().map(|p| [p.x, p.y, p.z]).collect();
    let out =
        polycube_mesh::io::MeshOutput::new(&positions, polycube_mesh::io::Cells::Tets(mesh.tets()));
    let name = model
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("model");
    let path = dir.join(format!("{name}-{}.mesh", mesh.tet_count()));
    match std::fs::create_dir_all(dir)
        .map_err(|e| e.to_string())
        .and_then(|()| polycube_mesh::io::write_path(&out, &path).map_err(|e| e.to_string()))
    {
        Ok(()) => println!("saved {}", path.display()),
        Err(e) => println!("saving {} failed: {e}", path.display()),
    }
}

fn measure(stage: &str, cpu0: f64, t0: Instant) -> Measure {
    let seconds = t0.elapsed().as_secs_f64();
    Measure {
        stage: stage.into(),
        seconds,
        threads: (cpu_seconds() - cpu0) / seconds.max(1e-9),
        peak_mib: peak_mib(),
    }
}

fn run(
    stage: &dyn Stage,
    state: &PipelineState,
    params: &Params,
) -> Result<PipelineState, polycube_pipeline::StageError> {
    let cancelled = AtomicBool::new(false);
    let mut cache: StageCache = None;
    run_stage(
        stage,
        state,
        params,
        &mut RunContext::new(&cancelled, &|_| {}, &mut cache),
    )
}

/// This process's user and system CPU seconds (fields 14 and 15 of
/// /proc/self/stat, in clock ticks of 1/100 s on Linux).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // The command name (field 2) may hold spaces: count from its ')'.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|f| f.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    // After ')', field 3 is at index 0: utime (14) at 11, stime (15) at 12.
    (ticks(11) + ticks(12)) / 100.0
}

/// Resets the peak resident set to the current one (Linux >= 4.0).
fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// The peak resident set since the last reset, MiB.
fn peak_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kib| kib / 1024.0)
}

/// The child's tet count, measures, and the lines to print after them.
fn parse(text: &str) -> (usize, Vec<Measure>, Vec<String>) {
    let mut tets = 0;
    let mut measures = Vec::new();
    let mut notes = Vec::new();
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["tets", n] => tets = n.parse().unwrap_or(0),
            ["tetgen_tets", n] => notes.push(format!("    TetGen made {n} tets")),
            ["stage", name, s, t, m] => measures.push(Measure {
                stage: name.to_string(),
                seconds: s.parse().unwrap_or(f64::NAN),
                threads: t.parse().unwrap_or(f64::NAN),
                peak_mib: m.parse().unwrap_or(f64::NAN),
            }),
            _ if line.starts_with("failed ")
                || line.starts_with("result ")
                || line.starts_with("verdict ")
                || line.starts_with("work ")
                || line.starts_with("sav") =>
            {
                notes.push(format!("    {line}"))
            }
            _ => {}
        }
    }
    (tets, measures, notes)
}

fn print_size(name: &str, target: usize, tets: usize, measures: &[Measure]) {
    let total: f64 = measures.iter().map(|m| m.seconds).sum();
    let peak = measures.iter().map(|m| m.peak_mib).fold(0.0, f64::max);
    println!("{name}: {tets} tets (target {target}): {total:.1} s, peak {peak:.0} MiB");
    println!(
        "    {:<16} {:>9} {:>8} {:>9}",
        "stage", "seconds", "threads", "peak MiB"
    );
    for m in measures {
        println!(
            "    {:<16} {:>9.2} {:>8.2} {:>9.0}",
            m.stage, m.seconds, m.threads, m.peak_mib
        );
    }
}

/// Per stage: d log t / d log n between neighbouring sizes, and the
/// least-squares slope over all sizes.
fn print_slopes(name: &str, rows: &[(usize, Vec<Measure>)]) {
    if rows.len() < 2 {
        return;
    }
    let mut stages: Vec<String> = rows[0].1.iter().map(|m| m.stage.clone()).collect();
    stages.push("total".into());
    let seconds = |row: &(usize, Vec<Measure>), stage: &str| -> Option<f64> {
        if stage == "total" {
            return Some(row.1.iter().map(|m| m.seconds).sum());
        }
        row.1.iter().find(|m| m.stage == stage).map(|m| m.seconds)
    };
    println!("{name}: log-log slope of seconds against tets (1 is linear)");
    for stage in &stages {
        let points: Vec<(f64, f64)> = rows
            .iter()
            .filter_map(|r| {
                let s = seconds(r, stage)?;
                (s > 0.0).then(|| ((r.0 as f64).ln(), s.ln()))
            })
            .collect();
        let neighbours: Vec<String> = points
            .windows(2)
            .map(|w| format!("{:.2}", (w[1].1 - w[0].1) / (w[1].0 - w[0].0)))
            .collect();
        println!(
            "    {stage:<16} fit {:>5}   between sizes {}",
            fit(&points).map_or("-".into(), |s| format!("{s:.2}")),
            neighbours.join(" ")
        );
    }
}

/// The least-squares slope of `points`.
fn fit(points: &[(f64, f64)]) -> Option<f64> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}
