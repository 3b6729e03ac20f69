//! Traces stage I on model files: `try_stage1 MODEL.mesh... [key=value...]`
//! with the stage's parameters (see `stage_params.rs`), one line per model
//! and, with TRACE=1, one per iteration. For profiling and experiments; the
//! benchmark is `benches/stage1.rs`.
use polycube_pipeline::Params;
use polycube_pipeline::labeling::{label_structure, patch_rotations_from_field};
use polycube_soft_align::stage_params::rounding_params;
use polycube_soft_align::successive_rounding::*;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let pairs: Vec<(&str, &str)> = args.iter().filter_map(|a| a.split_once('=')).collect();
    let params = rounding_params(&Params::from_pairs(pairs)).expect("valid parameters");
    for path in args.iter().filter(|a| !a.contains('=')) {
        let raw = polycube_mesh::io::read_path(std::path::Path::new(&path)).unwrap();
        let mesh = polycube_mesh::PreparedMesh::prepare(&raw).unwrap();
        let t0 = Instant::now();
        let cut = polycube_cut::compute_cut(mesh.mesh()).unwrap();
        let tcut = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let ws = Workspace::new(&mesh, Some(&cut)).unwrap();
        let q = vec![[1.0, 0.0, 0.0, 0.0]; mesh.mesh().tet_count()];
        let map = ws.poisson.solve(&q);
        let mut st = initial_labeling(&ws, q, map);
        let mut stats = SolveStats::default();
        stats.poisson_s += ws.setup_poisson_s;
        let mut labelled_at = vec![usize::MAX; ws.boundary.len()];
        let mut fnorm_at = std::collections::HashMap::new();
        if std::env::var("TRACE").is_ok() || std::env::var("VERBOSE").is_ok() {
            while !st.complete {
                let before: Vec<bool> = st.labels.iter().map(|l| l.is_some()).collect();
                let prev_map = st.map.clone();
                let prev_q = st.quaternions.clone();
                let o = rounding_step(&ws, &mut st, &params, &mut stats, &|| Ok(())).unwrap();
                for b in 0..before.len() {
                    if !before[b] && st.labels[b].is_some() {
                        labelled_at[b] = st.iterations;
                        let n = ws.boundary.mapped_normal(b, &prev_map);
                        let rn = polycube_soft_align::quaternion::rotate(
                            &prev_q[mesh.mesh().conn().boundary[b].tet],
                            &mesh.mesh().conn().boundary[b].normal,
                        );
                        fnorm_at.insert(b, (n, rn));
                    }
                }
                if std::env::var("TRACE").is_err() {
                    continue;
                }
                let rots = patch_rotations_from_field(&cut, &st.quaternions);
                let s = label_structure(mesh.mesh(), Some(&cut), &rots, &st.labels);
                println!(
                    "  it {:>3} fixed {:>4} changed {:>4} labelled {:>5} patches {:>3} corners {:>3} rq {:.3e} inner {}",
                    st.iterations,
                    o.fixed,
                    o.changed,
                    st.labels.iter().filter(|l| l.is_some()).count(),
                    s.patch_count,
                    s.corners.len(),
                    stats.last_eigenvalue,
                    stats.inner_iterations
                );
            }
        } else {
            run_rounding(&ws, &mut st, &params, &mut stats, &|| Ok(()), &|_| {}).unwrap();
        }
        let total = t1.elapsed().as_secs_f64();
        let rots = patch_rotations_from_field(&cut, &st.quaternions);
        let s = label_structure(mesh.mesh(), Some(&cut), &rots, &st.labels);
        println!(
            "{:<24} tets {:>6} it {:>3} total {:>7.2}s quat {:>7.2}s (setup {:>5.2}s) pois {:>5.2}s builds {:>3} outer {:>5} inner {:>6} unconv {:>3} | patches {:>3} corners {:>3} edges {:>3} | cut {:.2}s rots {:?}",
            path.rsplit('/').next().unwrap(),
            mesh.mesh().tet_count(),
            st.iterations,
            total,
            stats.quaternion_s,
            stats.setup_s,
            stats.poisson_s,
            stats.factorizations,
            stats.field_iterations,
            stats.inner_iterations,
            stats.unconverged_solves,
            s.patch_count,
            s.corners.len(),
            s.edge_count(),
            tcut,
            rots.iter().map(|r| r.index()).collect::<Vec<_>>()
        );
        if std::env::var("VERBOSE").is_ok() {
            let mut sizes = vec![0usize; s.patch_count];
            for &p in &s.patch_of {
                if p != polycube_mesh::NONE {
                    sizes[p] += 1;
                }
            }
            println!(
                "  patch sizes {sizes:?}; label changes {}",
                st.label_changes.iter().sum::<u32>()
            );
            for b in 0..s.patch_of.len() {
                let p = s.patch_of[b];
                if p != polycube_mesh::NONE && sizes[p] <= 2 {
                    let nl: Vec<_> = ws.boundary.neighbors[b]
                        .iter()
                        .map(|&x| {
                            if x == polycube_mesh::NONE {
                                "seam".to_string()
                            } else {
                                format!("{:?}@{}", st.labels[x], labelled_at[x])
                            }
                        })
                        .collect();
                    let (n, rn) = fnorm_at[&b];
                    let mut d: Vec<f64> = polycube_pipeline::Axis::ALL
                        .iter()
                        .map(|a| a.vector().dot(&n).clamp(-1.0, 1.0).acos().to_degrees())
                        .collect();
                    d.sort_by(f64::total_cmp);
                    println!(
                        "   island facet {b}: {:?}@{} neighbours {nl:?} f-normal angles {:.1} {:.1}  f {:.2?} Rn {:.2?}",
                        st.labels[b], labelled_at[b], d[0], d[1], n, rn
                    );
                }
            }
        }
    }
}
