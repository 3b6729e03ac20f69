//! Runs the pipeline up to quantization on shared models and prints the
//! figures of plain rounding and of greedy-mip with and without the order
//! constraints: `cargo run -p polycube-quantize --example quantize_model --
//! MODEL.mesh [key=value ...]` (paths relative to the shared models folder;
//! parameters go to the quantize stage; `scales=a,b,c` runs each scale).

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use polycube_mesh::PreparedMesh;
use polycube_pipeline::{Params, PipelineState, Progress, RunContext, Stage, run_stage};

fn run(stage: &dyn Stage, state: &PipelineState, params: &Params) -> PipelineState {
    let cancelled = AtomicBool::new(false);
    let sink = |_: Progress| {};
    let mut cache = None;
    let t = Instant::now();
    let next = run_stage(
        stage,
        state,
        params,
        &mut RunContext::new(&cancelled, &sink, &mut cache),
    )
    .unwrap_or_else(|e| panic!("{}: {e}", stage.info().name));
    eprintln!("  {} {:.2} s", stage.info().name, t.elapsed().as_secs_f64());
    next
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let models = polycube_testkit::models_dir();
    let params = Params(
        args.iter()
            .filter_map(|a| a.split_once('='))
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
    );
    for name in args.iter().filter(|a| !a.contains('=')) {
        let raw = polycube_mesh::io::read_path(&models.join(name)).expect("model reads");
        let mesh = Arc::new(PreparedMesh::prepare(&raw).expect("model validates"));
        eprintln!("{name}: {} tets", mesh.mesh().tet_count());
        let mut state = PipelineState::new(mesh);
        state = run(&polycube_cut::SpanningTreeCut, &state, &Params::default());
        state = run(
            &polycube_soft_align::IntrinsicField,
            &state,
            &Params::default(),
        );
        state = run(
            &polycube_soft_align::SuccessiveRounding,
            &state,
            &Params::default(),
        );
        state = run(
            &polycube_hard_align::GregsonPoisson,
            &state,
            &Params::default(),
        );
        let a = &state.report["alignment"];
        eprintln!(
            "  stage II: patches {} inverted {}",
            a["patches"], a["inverted_tets"]
        );
        let mut sets: Vec<Params> = Vec::new();
        match params.0.get("scales") {
            Some(list) => {
                for s in list.split(',') {
                    let mut p = params.clone();
                    p.0.remove("scales");
                    p.0.insert("scale".into(), s.into());
                    sets.push(p);
                }
            }
            None => sets.push(params.clone()),
        }
        let prepared = polycube_quantize::prepare(&state, &|| Ok(())).expect("prepares");
        for p in &sets {
            let plain =
                polycube_plugin_plain_rounding::plain_quantize(&prepared, &state, p, &|| Ok(()))
                    .expect("plain rounding");
            println!(
                "{name} plain-rounding {:?}: hexes_expected {:.0} collapsed {} inverted {}",
                p.0,
                plain.quantized.volume,
                plain.quantized.collapsed_patches(),
                plain.quantized.inverted_tets
            );
        }
        for (p, keep_order) in sets.iter().flat_map(|p| [(p, "true"), (p, "false")]) {
            let mut p = p.clone();
            p.0.insert("keep_order".into(), keep_order.into());
            let q = run(&polycube_quantize::GreedyMip, &state, &p);
            let q = &q.report["quantization"];
            println!(
                "{name} keep_order={keep_order}: scale {:.5} hexes_expected {:.0} collapsed {} of {} inverted {} (before {}) \
                 variables {} integral {} rounds {} constraints {} pushed {} conflicts {} time_s {}",
                q["scale"].as_f64().unwrap_or(0.0),
                q["hexes_expected"].as_f64().unwrap_or(0.0),
                q["collapsed_patches"],
                q["patches"],
                q["inverted_tets"],
                q["inverted_tets_before"],
                q["variables"],
                q["integral_variables"],
                q["rounds"],
                q["order_constraints"],
                q["pushed_by_order"],
                q["order_conflicts"],
                q["time_s"]
            );
        }
    }
}
