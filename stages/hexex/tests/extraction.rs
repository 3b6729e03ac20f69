//! Extraction on synthetic maps with known answers: the shared cube under
//! f = 4x, hand-built boxes, an unrolled square torus (a translation across
//! the cut), a twisted ring (a rotation across the cut) and a coil whose
//! domain overlaps itself.

mod common;

use std::collections::HashSet;
use std::f64::consts::PI;
use std::sync::atomic::AtomicBool;

use common::{model, noise, prepare_with_lifted_map, prepare_with_map, state, structured};
use polycube_cut::compute_cut;
use polycube_hexex::{ExtractHex, ExtractOptions, extract_and_report};
use polycube_mesh::Vec3;
use polycube_pipeline::{
    Axis, CubeRotation, Cut, Params, PipelineState, RunContext, Stage, StageError, Transition,
    run_stage,
};
use polycube_testkit::synthetic::{axial_unrolling, map_of_positions, unrolled_map};
use serde_json::Value;

fn run(state: &PipelineState) -> (polycube_mesh::HexMesh, Value) {
    extract_and_report(state, &ExtractOptions::default(), &|| Ok(())).expect("extraction succeeds")
}

fn num(report: &Value, key: &str) -> f64 {
    report[key]
        .as_f64()
        .unwrap_or_else(|| panic!("report has no number {key}: {report}"))
}

fn assert_clean(report: &Value) {
    assert_eq!(report["closed_manifold"], Value::Bool(true), "{report:#}");
    assert_eq!(report["boundary"]["max_face_sharing"], 2, "{report:#}");
    for key in [
        "unresolved_points",
        "unresolved_cubes",
        "collapsed_cubes",
        "duplicate_cubes",
        "degenerate_tets",
        "inverted_tets",
    ] {
        assert_eq!(report[key], 0, "{key}: {report:#}");
    }
    assert!(num(report, "min_scaled_jacobian") > 0.0, "{report:#}");
    assert_eq!(num(report, "negative_scaled_jacobian"), 0.0);
}

#[test]
fn the_cube_at_four_hexes_per_edge_gives_64_perfect_hexes() {
    let Some(mesh) = model("cube.mesh") else {
        return;
    };
    let cut = compute_cut(mesh.mesh()).unwrap();
    assert!(cut.cut_facets.is_empty());
    let map = map_of_positions(mesh.mesh(), &cut, |p| 4.0 * p);
    let (hex, report) = run(&state(mesh, cut, vec![], map));
    assert_eq!(hex.hexes.len(), 64);
    assert_eq!(hex.positions.len(), 125);
    assert_clean(&report);
    assert!(
        num(&report, "min_scaled_jacobian") > 1.0 - 1e-9,
        "{report:#}"
    );
    assert!((num(&report, "volume_ratio") - 1.0).abs() < 1e-9);
    assert!(num(&report, "hausdorff_rel") < 1e-9);
    assert_eq!(report["boundary"]["euler_characteristic"], 2);
    assert_eq!(report["boundary"]["quads"], 96);
}

#[test]
fn every_boundary_face_of_the_cube_lies_on_the_patch_of_its_direction() {
    let Some(mesh) = model("cube.mesh") else {
        return;
    };
    let cut = compute_cut(mesh.mesh()).unwrap();
    let map = map_of_positions(mesh.mesh(), &cut, |p| 4.0 * p);
    let mut s = state(mesh.clone(), cut, vec![], map);
    let conn = mesh.mesh().conn();
    s.labels = Some(
        conn.boundary
            .iter()
            .map(|b| Some(Axis::closest(&b.normal)))
            .collect(),
    );
    let (hex, report) = run(&s);
    assert_eq!(hex.boundary.len(), 96);
    assert_eq!(hex.tagged_boundary(), hex.boundary);
    assert_eq!(
        report["boundary_patches"]["untagged_faces"], 0,
        "{report:#}"
    );
    assert_eq!(report["boundary_patches"]["patches"], 6, "{report:#}");
    let mut label_of_patch = std::collections::HashMap::new();
    for b in &hex.boundary {
        let v = hex.face_vertices(b.hex, b.face).map(|i| hex.positions[i]);
        let normal = (v[1] - v[0]).cross(&(v[2] - v[0]));
        assert_eq!(Axis::closest(&normal).index() as u8, b.label, "{b:?}");
        assert_eq!(*label_of_patch.entry(b.patch).or_insert(b.label), b.label);
        assert_eq!(
            b.patch_name(),
            format!("patch_{}_{}", b.patch, Axis::closest(&normal).name())
        );
    }
    assert_eq!(label_of_patch.len(), 6);
}

fn box_cells(nx: i32, ny: i32, nz: i32) -> Vec<[i32; 3]> {
    let mut cells = Vec::new();
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                cells.push([i, j, k]);
            }
        }
    }
    cells
}

#[test]
fn a_hand_built_box_gives_its_six_hexes_with_centres_on_tet_edges_or_jittered() {
    // Subdivision 1: every grid point is a mesh vertex and every cube centre
    // lies on the diagonal edge shared by six tets; 2 with jitter: generic.
    for (n, jitter) in [(1, 0.0), (2, 0.0), (2, 0.05), (3, 0.08)] {
        let s = structured(&box_cells(3, 2, 1), n, |_, _| true, |p| p);
        let (mesh, f) = prepare_with_map(&s.f, &s.tets, &s.f, jitter);
        let cut = compute_cut(mesh.mesh()).unwrap();
        let map = cut.chart.vertex_origin.iter().map(|&v| f[v]).collect();
        let (hex, report) = run(&state(mesh.clone(), cut, vec![], map));
        assert_eq!(hex.hexes.len(), 6, "n = {n}, jitter = {jitter}: {report:#}");
        assert_eq!(hex.positions.len(), 24);
        assert_clean(&report);
        assert!((num(&report, "volume_ratio") - 1.0).abs() < 1e-9);
        assert!(num(&report, "hausdorff_rel") < 1e-9);
        if jitter == 0.0 {
            assert!(num(&report, "min_scaled_jacobian") > 1.0 - 1e-9);
        }
        if n == 1 {
            // Each centre is seen from the six tets around its diagonal.
            assert!(num(&report, "cube_centre_sightings") >= 36.0, "{report:#}");
            assert_eq!(report["cubes"], 6);
        }
    }
}

#[test]
fn a_vertex_a_hair_off_its_grid_point_stays_one_hex_vertex() {
    // The map of a 3 x 2 x 2 box with its interior mesh vertex at grid
    // point (1, 1, 1) moved by 1.5e-6 grid units, a little more than the
    // point tolerance: the tets around it disagree whether they hold the
    // point, and the ones that do are not all facet-connected. Every
    // direction must still give one vertex there (36 in all) and no
    // unmatched facet point.
    let s = structured(&box_cells(3, 2, 2), 2, |_, _| true, |p| p);
    let centre =
        s.f.iter()
            .position(|p| (p - Vec3::new(1.0, 1.0, 1.0)).norm() < 1e-12)
            .expect("a mesh vertex at (1, 1, 1)");
    for seed in 0..12u64 {
        let d = Vec3::new(noise(3 * seed), noise(3 * seed + 1), noise(3 * seed + 2)).normalize();
        let mut f = s.f.clone();
        f[centre] += d * 1.5e-6;
        let (mesh, f) = prepare_with_map(&s.f, &s.tets, &f, 0.0);
        let cut = compute_cut(mesh.mesh()).unwrap();
        let map = cut.chart.vertex_origin.iter().map(|&v| f[v]).collect();
        let (hex, report) = run(&state(mesh.clone(), cut, vec![], map));
        assert_eq!(hex.hexes.len(), 12, "direction {d:?}: {report:#}");
        assert_eq!(hex.positions.len(), 36, "direction {d:?}: {report:#}");
        assert_clean(&report);
        assert!(num(&report, "hausdorff_rel") < 1e-5, "{report:#}");
    }
}

#[test]
fn the_unrolled_square_torus_gives_the_hexes_of_its_unrolled_box() {
    let Some(mesh) = model("square_torus.mesh") else {
        return;
    };
    let m = mesh.mesh();
    assert_eq!(mesh.topology.genus(), 1);
    let radius = |p: &Vec3| p.x.hypot(p.y);
    let r_in = m
        .positions()
        .iter()
        .map(radius)
        .fold(f64::INFINITY, f64::min);
    let r_out = m.positions().iter().map(radius).fold(0.0, f64::max);
    let (z_lo, z_hi) = m
        .positions()
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.z), b.max(p.z))
        });
    // A square section: radial width and height agree to 5%.
    assert!(
        ((r_out - r_in) / (z_hi - z_lo) - 1.0).abs() < 0.05,
        "{r_in} {r_out} {z_lo} {z_hi}"
    );
    let (base, deck) = axial_unrolling(m, [24.0, 2.0, 2.0]);
    let cut = compute_cut(m).unwrap();
    assert!(cut.patch_count >= 1);
    let (map, transitions) = unrolled_map(m, &cut, &base, &deck).unwrap();
    let shifts: HashSet<i64> = transitions.iter().map(|t| t.translation.x as i64).collect();
    assert!(shifts.iter().any(|&s| s.abs() == 24), "{transitions:?}");
    let (hex, report) = run(&state(mesh.clone(), cut, transitions, map));
    assert_eq!(hex.hexes.len(), 24 * 2 * 2, "{report:#}");
    assert_eq!(hex.positions.len(), 24 * 3 * 3);
    assert_clean(&report);
    assert_eq!(report["boundary"]["euler_characteristic"], 0);
    assert_eq!(report["boundary"]["components"], 1);
    // The hexes fill the torus up to the chords of its faceted circles.
    assert!(
        (num(&report, "volume_ratio") - 1.0).abs() < 0.02,
        "{report:#}"
    );
    assert!(num(&report, "hausdorff_rel") < 0.02, "{report:#}");
}

/// A closed ring of `cells` cells along x with an m x m section twisted by a
/// half turn, bent around the z axis: its seam glues x = cells to x = 0
/// rotated, so the transition across the cut is a rotation. (A quarter turn
/// would not glue: it maps the Kuhn diagonals of the end faces across.)
fn twisted_ring(
    cells: i32,
    m: i32,
    n: i32,
    jitter: f64,
) -> (std::sync::Arc<polycube_mesh::PreparedMesh>, Vec<Vec3>) {
    let mut list = Vec::new();
    for i in 0..cells {
        for j in 0..m {
            for k in 0..m {
                list.push([i, j, k]);
            }
        }
    }
    let seam = |p: [i32; 3]| {
        if p[0] == cells * n {
            [0, m * n - p[1], m * n - p[2]]
        } else {
            p
        }
    };
    let s = structured(&list, n, |_, _| true, seam);
    let c = m as f64 / 2.0;
    let positions: Vec<Vec3> =
        s.f.iter()
            .map(|f| {
                let (theta, alpha) = (2.0 * PI * f.x / cells as f64, PI * f.x / cells as f64);
                let (u, v) = (f.y - c, f.z - c);
                let (u, v) = (
                    u * alpha.cos() - v * alpha.sin(),
                    u * alpha.sin() + v * alpha.cos(),
                );
                let radial = cells as f64 / PI - u;
                Vec3::new(radial * theta.cos(), radial * theta.sin(), v)
            })
            .collect();
    // The seam's copy of a point: x -> (x +- cells, m - y, m - z).
    let lift = |p: &Vec3, near: &Vec3| {
        let other = Vec3::new(
            p.x + if p.x < near.x {
                cells as f64
            } else {
                -(cells as f64)
            },
            m as f64 - p.y,
            m as f64 - p.z,
        );
        if (other - near).norm() < (p - near).norm() {
            other
        } else {
            *p
        }
    };
    prepare_with_lifted_map(&positions, &s.tets, &s.f, jitter, lift)
}

#[test]
fn a_twisted_ring_is_glued_by_a_rotation_and_still_closes() {
    let (cells, m) = (8, 2);
    // x -> (x + cells, m - y, m - z): a half turn about x and a shift.
    let rotation = CubeRotation::nearest(&nalgebra::Matrix3::new(
        1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
    ));
    let deck = Transition {
        rotation,
        translation: Vec3::new(cells as f64, m as f64, m as f64),
    };
    for (n, jitter) in [(1, 0.0), (2, 0.05)] {
        let (mesh, f) = twisted_ring(cells, m, n, jitter);
        let cut = compute_cut(mesh.mesh()).unwrap();
        let base: Vec<Vec3> = f.clone();
        let (map, transitions) = unrolled_map(mesh.mesh(), &cut, &base, &deck).unwrap();
        assert!(
            transitions
                .iter()
                .any(|t| t.rotation != CubeRotation::IDENTITY),
            "{transitions:?}"
        );
        let (hex, report) = run(&state(mesh.clone(), cut, transitions, map));
        assert_eq!(
            hex.hexes.len(),
            (cells * m * m) as usize,
            "n = {n}: {report:#}"
        );
        assert_eq!(hex.positions.len(), (cells * (m + 1) * (m + 1)) as usize);
        assert_clean(&report);
        assert_eq!(report["boundary"]["euler_characteristic"], 0);
    }
}

#[test]
fn a_coil_overlapping_itself_in_parameter_space_keeps_every_turn() {
    // 1.5 turns around a 3 x 3 square ring: cells 8..12 lie on cells 0..4 in f.
    let ring = [
        [0, 0, 0],
        [1, 0, 0],
        [2, 0, 0],
        [2, 1, 0],
        [2, 2, 0],
        [1, 2, 0],
        [0, 2, 0],
        [0, 1, 0],
    ];
    let path: Vec<[i32; 3]> = (0..12).map(|i| ring[i % 8]).collect();
    let distinct: HashSet<[i32; 3]> = path.iter().copied().collect();
    assert_eq!(distinct.len(), 8);
    let previous = |i: usize, j: usize| j + 1 == i;
    let expected_vertices = structured(&path, 1, previous, |p| p).f.len();
    for (n, jitter) in [(1, 0.0), (2, 0.05)] {
        let s = structured(&path, n, previous, |p| p);
        // Lift each vertex by 0.3 per cell along the path: turns sit 2.4 apart.
        let positions: Vec<Vec3> =
            s.f.iter()
                .zip(&s.cells_of)
                .map(|(f, cells)| {
                    f + Vec3::z() * (0.3 * cells.iter().sum::<usize>() as f64 / cells.len() as f64)
                })
                .collect();
        let (mesh, f) = prepare_with_map(&positions, &s.tets, &s.f, jitter);
        let cut = compute_cut(mesh.mesh()).unwrap();
        assert!(cut.cut_facets.is_empty());
        let map = cut.chart.vertex_origin.iter().map(|&v| f[v]).collect();
        let (hex, report) = run(&state(mesh.clone(), cut, vec![], map));
        assert_eq!(hex.hexes.len(), 12, "n = {n}: {report:#}");
        assert_eq!(hex.positions.len(), expected_vertices);
        assert_clean(&report);
        assert!(
            (num(&report, "volume_ratio") - 1.0).abs() < 1e-9,
            "{report:#}"
        );
    }
}

#[test]
fn a_damaged_map_is_extracted_where_it_can_be_and_counted() {
    let s = structured(&box_cells(3, 2, 2), 2, |_, _| true, |p| p);
    let (mesh, mut f) = prepare_with_map(&s.f, &s.tets, &s.f, 0.0);
    // Fold one interior vertex over its neighbours and flatten another onto one.
    let interior: Vec<usize> = (0..s.f.len())
        .filter(|&v| !mesh.mesh().conn().vertex_on_boundary[v])
        .collect();
    f[interior[0]] += Vec3::new(0.9, 0.0, 0.0);
    f[interior[2]] = f[interior[3]];
    let cut = compute_cut(mesh.mesh()).unwrap();
    let map = cut.chart.vertex_origin.iter().map(|&v| f[v]).collect();
    let (hex, report) = run(&state(mesh.clone(), cut, vec![], map));
    assert!(num(&report, "inverted_tets") > 0.0, "{report:#}");
    assert!(num(&report, "degenerate_tets") > 0.0, "{report:#}");
    assert!(hex.hexes.len() <= 12 && !hex.hexes.is_empty(), "{report:#}");
}

#[test]
fn the_stage_sets_the_hex_mesh_and_refuses_bad_input_without_touching_the_state() {
    let s = structured(&box_cells(2, 1, 1), 1, |_, _| true, |p| p);
    let (mesh, f) = prepare_with_map(&s.f, &s.tets, &s.f, 0.0);
    let cut = compute_cut(mesh.mesh()).unwrap();
    let map: Vec<Vec3> = cut.chart.vertex_origin.iter().map(|&v| f[v]).collect();
    let good = state(mesh.clone(), cut.clone(), vec![], map.clone());
    let cancelled = AtomicBool::new(false);
    let progress = |_| {};
    let mut cache = None;
    let mut ctx = RunContext::new(&cancelled, &progress, &mut cache);
    let next = run_stage(&ExtractHex, &good, &Params::default(), &mut ctx).unwrap();
    assert_eq!(next.hex.as_ref().unwrap().hexes.len(), 2);
    let section = &next.report["hex"];
    assert_eq!(
        section, &next.report["extraction"],
        "the same mesh until improve_hex"
    );
    for key in [
        "hexes",
        "min_scaled_jacobian",
        "mean_scaled_jacobian",
        "negative_scaled_jacobian",
        "closed_manifold",
        "hausdorff_rel",
        "volume_ratio",
        "unresolved_points",
        "unresolved_cubes",
        "histogram",
    ] {
        assert!(section.get(key).is_some(), "missing {key}");
    }
    assert!((section["shape"]["p50"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    assert!(good.hex.is_none());

    let mut short = good.clone();
    short.map = Some(map[1..].to_vec());
    let err = ExtractHex
        .run(&short, &Params::default(), &mut ctx)
        .unwrap_err();
    assert!(
        matches!(err, StageError::Precondition(ref m) if m.to_string().contains("positions for")),
        "{err}"
    );

    let mut bad_param = Params::default();
    bad_param.0.insert("tolerance".into(), "0.5".into());
    assert!(matches!(
        ExtractHex.run(&good, &bad_param, &mut ctx),
        Err(StageError::InvalidParameter(_))
    ));
    bad_param.0.insert("resolution".into(), "2".into());
    assert!(matches!(
        ExtractHex.run(&good, &bad_param, &mut ctx),
        Err(StageError::InvalidParameter(_))
    ));

    let mut huge = good.clone();
    huge.map = Some(map.iter().map(|p| p * 1000.0).collect());
    let err = ExtractHex
        .run(&huge, &Params::default(), &mut ctx)
        .unwrap_err();
    assert!(
        matches!(err, StageError::Failed(ref m) if m.to_string().contains("max_hexes")),
        "{err}"
    );

    let mut fractional = good.clone();
    let fake = Cut {
        patch_count: 1,
        ..(*good.cut.clone().unwrap()).clone()
    };
    fractional.cut = Some(std::sync::Arc::new(fake));
    fractional.transitions = Some(vec![Transition {
        rotation: CubeRotation::IDENTITY,
        translation: Vec3::new(0.5, 0.0, 0.0),
    }]);
    let err = ExtractHex
        .run(&fractional, &Params::default(), &mut ctx)
        .unwrap_err();
    assert!(
        matches!(err, StageError::Precondition(ref m) if m.to_string().contains("integral")),
        "{err}"
    );

    let cancelled = AtomicBool::new(true);
    let mut ctx = RunContext::new(&cancelled, &progress, &mut cache);
    assert_eq!(
        ExtractHex
            .run(&good, &Params::default(), &mut ctx)
            .unwrap_err(),
        StageError::Cancelled
    );
}
