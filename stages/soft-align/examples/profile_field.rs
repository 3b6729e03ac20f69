//! Profiling helper: `profile_field MODEL.mesh...` prints the size of the
//! field problem, how far apart the input numbers neighbouring tets, and
//! the multigrid's build time, cycle time (best of 20) against one product
//! with `M`, and conjugate gradient iterations per tolerance, for a system
//! with the first FRAC (default 0.5) of the boundary facets labelled by
//! their closest axis; SHIFT sets the relative shift (default 1e-9).
use polycube_soft_align::quaternion_field::*;
use polycube_soft_align::successive_rounding::*;
use std::time::Instant;

fn main() {
    for path in std::env::args().skip(1) {
        let raw = polycube_mesh::io::read_path(std::path::Path::new(&path)).unwrap();
        let mesh = polycube_mesh::PreparedMesh::prepare(&raw).unwrap();
        let cut = polycube_cut::compute_cut(mesh.mesh()).unwrap();
        let ws = Workspace::new(&mesh, Some(&cut)).unwrap();
        let nb = ws.boundary.len();
        let n = ws.graph.tets();
        let mut far = 0usize;
        let mut tot = 0usize;
        for t in 0..n {
            for &s2 in ws.graph.neighbors(t) {
                tot += 1;
                if (s2 as i64 - t as i64).abs() > 2000 {
                    far += 1;
                }
            }
        }
        println!(
            "neighbour pairs farther than 2000 in index: {:.1}%",
            100.0 * far as f64 / tot as f64
        );
        // Label half the facets (lowest indices) extrinsically to build a system.
        let frac: f64 = std::env::var("FRAC")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.5);
        let labels: Vec<_> = mesh
            .mesh()
            .conn()
            .boundary
            .iter()
            .enumerate()
            .map(|(b, f)| {
                if (b as f64) < frac * nb as f64 {
                    Some(polycube_pipeline::Axis::closest(&f.normal))
                } else {
                    None
                }
            })
            .collect();
        let al = ws.alignments(&labels);
        let sys = FieldSystem::new(&ws.graph, &al, 10.0);
        let shift_rel: f64 = std::env::var("SHIFT")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(1e-9);
        let shift = shift_rel * sys.norm_bound();
        let t = Instant::now();
        let bm = sys.fine_matrix(shift);
        let t_bm = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let mg = polycube_soft_align::multigrid::Multigrid::new(bm).unwrap();
        let t_mg = t.elapsed().as_secs_f64();
        let x: Vec<f64> = (0..n).flat_map(|_| sys.constant_start()).collect();
        let mut y = vec![0.0; 4 * n];
        let mut t_v = f64::INFINITY;
        for _ in 0..20 {
            let t = Instant::now();
            mg.apply(&x, &mut y);
            t_v = t_v.min(t.elapsed().as_secs_f64());
        }
        let mut t_ap = f64::INFINITY;
        for _ in 0..20 {
            let t = Instant::now();
            sys.apply(&x, &mut y);
            t_ap = t_ap.min(t.elapsed().as_secs_f64());
        }
        println!(
            "{path}: tets {n} nb {nb} w {:.1} levels {} coarsest {} block matrix {t_bm:.3}s mg build {t_mg:.3}s vcycle {:.1}ms apply {:.2}ms",
            sys.weight,
            mg.depth(),
            mg.coarsest_size(),
            t_v * 1e3,
            t_ap * 1e3
        );
        println!("   levels {:?}", mg.sizes());
        for tol in [1e-2, 1e-4, 1e-6, 1e-8] {
            let apply = |a: &[f64], b: &mut [f64]| {
                sys.apply(a, b);
                for (bi, ai) in b.iter_mut().zip(a) {
                    *bi += shift * ai;
                }
            };
            let mut out = vec![0.0; 4 * n];
            let t = Instant::now();
            let (it, res) = polycube_soft_align::pcg::pcg(
                &mut polycube_soft_align::pcg::PcgScratch::default(),
                &apply,
                &mut |r: &[f64], z: &mut [f64]| mg.apply(r, z),
                &x,
                &mut out,
                tol,
                1000,
            );
            println!(
                "   pcg tol {tol:e}: {it} iterations, residual {res:.2e}, {:.3}s",
                t.elapsed().as_secs_f64()
            );
        }
    }
}
