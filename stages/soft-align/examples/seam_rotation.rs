//! Follows the field's rotation across each cut patch during stage I:
//! `seam_rotation MODEL.mesh... [key=value...]`. After every rounding step
//! it prints, per cut patch, the rotation R_to R_from^T averaged over the
//! patch's facets and projected onto the rotations (its angle, the angle
//! between its axis and the patch's mean normal, and how far it is from the
//! nearest cube rotation). For studying which transition a model ends up
//! with; the benchmark is `benches/stage1.rs`. On a model named `knot*` it
//! also prints how far the mesh lies from the trefoil
//! (sin t + 2 sin 2t, cos t - 2 cos 2t, -sin 3t) and that curve's parallel
//! transport holonomy and writhe: the twist a transition leaves the field.
use nalgebra::{Matrix3, Vector3};
use polycube_pipeline::labeling::{label_structure, patch_rotations_from_field};
use polycube_pipeline::{CubeRotation, Cut, Params};
use polycube_soft_align::quaternion::{Quat, rotation_matrix};
use polycube_soft_align::stage_params::rounding_params;
use polycube_soft_align::successive_rounding::*;

/// The rotation nearest `m` (polar factor), its angle in degrees and axis.
fn polar(m: &Matrix3<f64>) -> (Matrix3<f64>, f64, Vector3<f64>) {
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
    let mut d = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = u * d * vt;
    let angle = ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
    let axis = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    );
    let axis = if axis.norm() > 1e-12 {
        axis.normalize()
    } else {
        Vector3::zeros()
    };
    (r, angle.to_degrees(), axis)
}

fn angle_between(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    (((a.transpose() * b).trace() - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

fn describe(mesh: &polycube_mesh::TetMesh, cut: &Cut, q: &[Quat]) -> String {
    let conn = mesh.conn();
    let pos = mesh.positions();
    let mut out = String::new();
    for p in 0..cut.patch_count {
        let mut m = Matrix3::zeros();
        let mut normal = Vector3::zeros();
        for (i, &[from, to]) in cut.sides.iter().enumerate() {
            if cut.patch_of[i] != p {
                continue;
            }
            m += rotation_matrix(&q[to]) * rotation_matrix(&q[from]).transpose();
            let [a, b, c] = conn.facets[cut.cut_facets[i]];
            let (a, b, c) = (pos[a], pos[b], pos[c]);
            let n = (b - a).cross(&(c - a));
            // Orient from the `from` tet towards the `to` tet.
            let centroid = |t: usize| {
                mesh.tets()[t]
                    .iter()
                    .fold(Vector3::zeros(), |s, &v| s + pos[v])
                    / 4.0
            };
            let dir = centroid(to) - centroid(from);
            normal += if n.dot(&dir) >= 0.0 { n } else { -n };
        }
        let (r, angle, axis) = polar(&m);
        let nearest = CubeRotation::nearest(&m);
        let n = normal.normalize();
        out += &format!(
            " patch {p}: {angle:6.1} deg about axis.normal {:+.2}, nearest cube rotation {} at {:5.1} deg (identity at {:5.1})",
            axis.dot(&n),
            nearest.index(),
            angle_between(&r, &nearest.matrix()),
            angle_between(&r, &Matrix3::identity()),
        );
    }
    out
}

/// How well the field aligns each labelled facet's normal with its label:
/// over all facets and over those whose tet touches the cut.
fn alignment_report(mesh: &polycube_mesh::TetMesh, cut: &Cut, st: &Labeling) {
    let conn = mesh.conn();
    let mut seam = vec![false; mesh.tet_count()];
    for &[a, b] in &cut.sides {
        seam[a] = true;
        seam[b] = true;
    }
    let mut all = Vec::new();
    let mut near = Vec::new();
    for (b, f) in conn.boundary.iter().enumerate() {
        let Some(l) = st.labels[b] else { continue };
        let n = polycube_soft_align::quaternion::rotate(&st.quaternions[f.tet], &f.normal);
        let err = n.dot(&l.vector()).clamp(-1.0, 1.0).acos().to_degrees();
        all.push(err);
        if seam[f.tet] {
            near.push(err);
        }
    }
    for (name, mut v) in [("all", all), ("seam", near)] {
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            continue;
        }
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        println!(
            "  alignment error ({name}, {} facets): mean {mean:.1} median {:.1} p90 {:.1} max {:.1} deg",
            v.len(),
            v[v.len() / 2],
            v[v.len() * 9 / 10],
            v[v.len() - 1]
        );
    }
}

fn trefoil(t: f64) -> Vector3<f64> {
    Vector3::new(
        t.sin() + 2.0 * (2.0 * t).sin(),
        t.cos() - 2.0 * (2.0 * t).cos(),
        -(3.0 * t).sin(),
    )
}

/// The distances of the mesh's vertices to the trefoil, the angle by which
/// parallel transport around it turns a normal about the tangent, and its
/// writhe (Gauss integral).
fn trefoil_report(mesh: &polycube_mesh::TetMesh) {
    let tau = std::f64::consts::TAU;
    let samples: Vec<Vector3<f64>> = (0..2000)
        .map(|k| trefoil(tau * k as f64 / 2000.0))
        .collect();
    let mut d: Vec<f64> = mesh
        .positions()
        .iter()
        .map(|p| {
            samples
                .iter()
                .map(|c| (Vector3::new(p[0], p[1], p[2]) - c).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    d.sort_by(f64::total_cmp);
    println!(
        "  vertex distance to the trefoil: min {:.3} median {:.3} max {:.3}",
        d[0],
        d[d.len() / 2],
        d[d.len() - 1]
    );
    // Parallel transport by the double reflection method.
    let m = 20000;
    let p: Vec<Vector3<f64>> = (0..m).map(|k| trefoil(tau * k as f64 / m as f64)).collect();
    let tangent = |k: usize| (p[(k + 1) % m] - p[(k + m - 1) % m]).normalize();
    let r0 = tangent(0).cross(&Vector3::new(0.3, 0.5, 0.8)).normalize();
    let mut r = r0;
    for k in 0..m {
        let v1 = p[(k + 1) % m] - p[k];
        let c1 = v1.dot(&v1);
        let rl = r - v1 * (2.0 / c1 * v1.dot(&r));
        let tl = tangent(k) - v1 * (2.0 / c1 * v1.dot(&tangent(k)));
        let v2 = tangent((k + 1) % m) - tl;
        let c2 = v2.dot(&v2);
        r = if c2 > 1e-30 {
            rl - v2 * (2.0 / c2 * v2.dot(&rl))
        } else {
            rl
        };
    }
    let angle = r0.cross(&r).dot(&tangent(0)).atan2(r0.dot(&r)).to_degrees();
    let k = 800;
    let q: Vec<Vector3<f64>> = (0..k).map(|i| trefoil(tau * i as f64 / k as f64)).collect();
    let dq: Vec<Vector3<f64>> = (0..k)
        .map(|i| (q[(i + 1) % k] - q[(i + k - 1) % k]) / 2.0)
        .collect();
    let mut writhe = 0.0;
    for i in 0..k {
        for j in 0..k {
            if i != j {
                let rr = q[i] - q[j];
                writhe += dq[i].cross(&dq[j]).dot(&rr) / rr.norm().powi(3);
            }
        }
    }
    writhe /= 2.0 * tau;
    println!(
        "  trefoil: parallel transport turns by {angle:.1} deg about the tangent, writhe {writhe:.3}"
    );
    for (name, turn) in [
        ("the identity", 0.0),
        ("a quarter turn", -90.0),
        ("a half turn", -180.0),
    ] {
        let mut twist = (angle - turn).rem_euclid(360.0);
        if twist > 180.0 {
            twist = 360.0 - twist;
        }
        println!("    {name} transition leaves the field {twist:.1} deg to twist");
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let pairs: Vec<(&str, &str)> = args.iter().filter_map(|a| a.split_once('=')).collect();
    let params = rounding_params(&Params::from_pairs(pairs)).expect("valid parameters");
    for path in args.iter().filter(|a| !a.contains('=')) {
        let raw = polycube_mesh::io::read_path(std::path::Path::new(&path)).unwrap();
        let mesh = polycube_mesh::PreparedMesh::prepare(&raw).unwrap();
        let tm = mesh.mesh();
        let cut = polycube_cut::compute_cut(tm).unwrap();
        let mut ws = Workspace::new(&mesh, Some(&cut)).unwrap();
        // UNCUT_FIELD=1: the field is smooth across the cut too, which
        // forces identity transitions (the map is still cut open).
        if std::env::var("UNCUT_FIELD").is_ok() {
            ws.graph = polycube_soft_align::quaternion_field::FieldGraph::new(tm, None);
        }
        let q = vec![[1.0, 0.0, 0.0, 0.0]; tm.tet_count()];
        let map = ws.poisson.solve(&q);
        let mut st = initial_labeling(&ws, q, map);
        let mut stats = SolveStats::default();
        println!("{path}: {} cut facets", cut.cut_facets.len());
        if path
            .rsplit('/')
            .next()
            .is_some_and(|n| n.starts_with("knot"))
        {
            trefoil_report(tm);
        }
        while !st.complete {
            rounding_step(&ws, &mut st, &params, &mut stats, &|| Ok(())).unwrap();
            let done = st.labels.iter().filter(|l| l.is_some()).count();
            println!(
                "  it {:>3} labelled {:>5.1}%{}",
                st.iterations,
                100.0 * done as f64 / st.labels.len() as f64,
                describe(tm, &cut, &st.quaternions)
            );
        }
        alignment_report(tm, &cut, &st);
        let rots = patch_rotations_from_field(&cut, &st.quaternions);
        let s = label_structure(tm, Some(&cut), &rots, &st.labels);
        // The final labels' field on the cut-open mesh, re-solved from the
        // final field, and its energy: comparable between runs.
        let cut_ws = Workspace::new(&mesh, Some(&cut)).unwrap();
        let (sol, _) = solve_for_labels(
            &cut_ws,
            &st.labels,
            Some(&st.quaternions),
            &params,
            &mut stats,
            &|| Ok(()),
        )
        .unwrap();
        let system = polycube_soft_align::quaternion_field::FieldSystem::new(
            &cut_ws.graph,
            &cut_ws.alignments(&st.labels),
            params.omega,
        );
        let flat: Vec<f64> = sol.quaternions.iter().flat_map(|q| *q).collect();
        let energy = polycube_soft_align::unit_field::rayleigh_quotient(&system, &flat);
        println!("  field energy on the cut-open mesh for the final labels: {energy:.6e}");
        println!(
            "  after re-solving:{}",
            describe(tm, &cut, &sol.quaternions)
        );
        for r in &rots {
            println!("  rotation {} = {}", r.index(), r.matrix());
        }
        println!(
            "  done: {} patches, {} corners, rotations {:?}",
            s.patch_count,
            s.corners.len(),
            rots.iter().map(|r| r.index()).collect::<Vec<_>>()
        );
    }
}
