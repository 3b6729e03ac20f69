//! The cut on the shared models: genus-0 models get no cut, every chart is
//! simply connected, and patches and complex edges are consistent.

use std::path::PathBuf;

use polycube_cut::{chart_boundary_surfaces, compute_cut};
use polycube_mesh::{NONE, PreparedMesh, io::read_path};

fn models() -> Option<PathBuf> {
    let dir = polycube_testkit::models_dir();
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("skipping: {} not found", dir.display());
        None
    }
}

fn prepare(name: &str) -> Option<PreparedMesh> {
    let path = models()?.join(format!("{name}.mesh"));
    Some(PreparedMesh::prepare(&read_path(&path).expect("model reads")).expect("model validates"))
}

fn check(name: &str, genus: i64) {
    let Some(prepared) = prepare(name) else {
        return;
    };
    assert_eq!(prepared.topology.genus(), genus, "{name}: genus");
    let mesh = prepared.mesh();
    let cut = compute_cut(mesh).expect("cut succeeds");
    let conn = mesh.conn();
    if genus == 0 {
        assert!(cut.cut_facets.is_empty(), "{name}: genus 0 needs no cut");
        assert_eq!(cut.chart.vertex_count(), mesh.vertex_count());
    } else {
        assert!(cut.patch_count >= 1, "{name}: a handle needs a cut");
    }
    let mut is_cut = vec![false; conn.facets.len()];
    for &f in &cut.cut_facets {
        assert!(!conn.is_boundary_facet(f));
        is_cut[f] = true;
    }
    // No cut facet dangles: every interior edge has zero or at least two.
    for e in 0..conn.edges.len() {
        if !conn.edge_on_boundary[e] {
            let n = conn
                .edge_facets
                .row(e)
                .iter()
                .filter(|&&f| is_cut[f])
                .count();
            assert_ne!(n, 1, "{name}: dangling cut facet at edge {e}");
            assert_eq!(n > 2, cut.complex_edges.binary_search(&e).is_ok());
        }
    }
    // The chart: one boundary surface per input boundary surface, each a sphere.
    let surfaces = chart_boundary_surfaces(mesh, &is_cut, &cut.chart);
    assert_eq!(
        surfaces.len(),
        prepared.topology.boundary_components.len(),
        "{name}: chart surfaces"
    );
    assert!(
        surfaces.iter().all(|s| s.euler_characteristic == 2),
        "{name}: {surfaces:?}"
    );
    // Sides are the facet's two tets.
    for (i, &f) in cut.cut_facets.iter().enumerate() {
        let [a, b] = cut.sides[i];
        let [t0, t1] = conn.facet_tets[f];
        assert!(b != NONE && ((a, b) == (t0, t1) || (a, b) == (t1, t0)));
    }
    // Chart vertices split exactly the mesh vertices on cut facets.
    let mut on_cut = vec![false; mesh.vertex_count()];
    for &f in &cut.cut_facets {
        for v in conn.facets[f] {
            on_cut[v] = true;
        }
    }
    let mut copies = vec![0usize; mesh.vertex_count()];
    for &v in &cut.chart.vertex_origin {
        copies[v] += 1;
    }
    for v in 0..mesh.vertex_count() {
        assert!(copies[v] >= 1);
        if !on_cut[v] {
            assert_eq!(
                copies[v], 1,
                "{name}: vertex {v} off the cut is not duplicated"
            );
        }
    }
}

#[test]
fn cube() {
    check("cube", 0);
}

#[test]
fn hollow_box_keeps_its_void_without_a_cut() {
    check("hollow_box", 0);
}

#[test]
fn torus() {
    check("torus", 1);
}

#[test]
fn knot() {
    check("knot", 1);
}

#[test]
fn double_torus() {
    check("double_torus", 2);
}

#[test]
fn l_bracket() {
    check("l_bracket", 2);
}

#[test]
fn rocker() {
    check("rocker", 2);
}
