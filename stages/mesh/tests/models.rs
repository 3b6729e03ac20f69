//! Every shared model (small and bench) reads, validates and has the genus
//! and boundary surfaces that MODELS.md gives.

use std::path::Path;

use polycube_mesh::chords::{chord_edge_count, chord_facet_count};
use polycube_mesh::{PreparedMesh, TetMesh, io::read_path};

/// (model, genus, boundary surfaces) from ../shared/models/MODELS.md.
const MODELS: [(&str, i64, usize); 14] = [
    ("cube", 0, 1),
    ("sphere", 0, 1),
    ("c_shape", 0, 1),
    ("twisted_bar", 0, 1),
    ("bent_tube", 0, 1),
    ("torus", 1, 1),
    ("square_torus", 1, 1),
    ("knot", 1, 1),
    ("nut", 1, 1),
    ("l_bracket", 2, 1),
    ("double_torus", 2, 1),
    ("rocker", 2, 1),
    ("hollow_box", 0, 2),
    ("chair", 0, 1),
];

fn check(file: &Path, genus: i64, surfaces: usize) {
    let raw = read_path(file).unwrap();
    let prepared = PreparedMesh::prepare(&raw).unwrap();
    let name = file.display();
    assert_eq!(prepared.topology.genus(), genus, "{name}");
    assert_eq!(prepared.topology.components(), 1, "{name}");
    assert_eq!(
        prepared.topology.boundary_components.len(),
        surfaces,
        "{name}"
    );
    assert_eq!(prepared.topology.voids(), surfaces - 1, "{name}");
    let conn = prepared.mesh().conn();
    for t in 0..prepared.mesh().tet_count() {
        let on_boundary = conn.tet_facets[t]
            .iter()
            .filter(|&&f| conn.is_boundary_facet(f))
            .count();
        assert!(
            on_boundary <= 1,
            "{name}: tet {t} has {on_boundary} boundary facets after splitting"
        );
    }
    assert_eq!(prepared.split.tet_origin.len(), prepared.mesh().tet_count());
    // Sec. 3 adds 3 tets per split tet; a chord edge at least 3 (its ring),
    // a chord facet 4.
    let split = &prepared.split;
    assert!(
        prepared.mesh().tet_count()
            >= prepared.input_tets
                + 3 * split.split_tets
                + 3 * split.split_edges
                + 4 * split.split_facets,
        "{name}"
    );
    assert_eq!(chord_edge_count(prepared.mesh()), 0, "{name}");
    assert_eq!(chord_facet_count(prepared.mesh()), 0, "{name}");
    // The tets of each input tet tile it, positively oriented.
    let input = TetMesh::from_raw(&raw).unwrap().mesh;
    let mut volume = vec![0.0; input.tet_count()];
    for (t, &o) in split.tet_origin.iter().enumerate() {
        let v = prepared.mesh().tet_volume(t);
        assert!(v > 0.0, "{name}: tet {t}");
        volume[o] += v;
    }
    for (o, v) in volume.iter().enumerate() {
        let expected = input.tet_volume(o);
        assert!(
            (v - expected).abs() <= 1e-9 * expected,
            "{name}: input tet {o}"
        );
    }
}

#[test]
fn shared_models_have_their_documented_genus() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/models");
    if !dir.is_dir() {
        eprintln!("skipping: {} not found", dir.display());
        return;
    }
    for (model, genus, surfaces) in MODELS {
        check(&dir.join(format!("{model}.mesh")), genus, surfaces);
        check(
            &dir.join(format!("bench/{model}-50k.mesh")),
            genus,
            surfaces,
        );
    }
}

#[test]
fn the_demo_models_in_the_repo_read() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    check(&dir.join("bent_tube.mesh"), 0, 1);
    check(&dir.join("torus.mesh"), 1, 1);
}

#[test]
fn c_shape_has_convex_and_concave_right_angles() {
    use polycube_mesh::dihedral::boundary_dihedral_angles;
    use std::f64::consts::PI;
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/models/c_shape.mesh");
    if !file.exists() {
        return;
    }
    let prepared = PreparedMesh::prepare(&read_path(&file).unwrap()).unwrap();
    let angles = boundary_dihedral_angles(prepared.mesh());
    let near = |target: f64| angles.iter().filter(|a| (*a - target).abs() < 1e-6).count();
    // A U of three boxes: sharp convex edges and the two inner concave edges.
    assert!(near(PI / 2.0) > 0, "convex right angles");
    assert!(near(1.5 * PI) > 0, "concave right angles");
    assert!(
        angles
            .iter()
            .filter(|a| !a.is_nan())
            .all(|a| *a > 0.0 && *a < 2.0 * PI)
    );
}
