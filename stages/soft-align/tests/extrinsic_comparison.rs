//! Stage I side by side with the extrinsic labeling plugin
//! (`stages/plugins/extrinsic-labeling`) on the same cut state: the
//! intrinsic labels have fewer polycube corners where the shape is far from
//! axis-aligned (issue 4, item 7).

mod common;

use common::*;
use polycube_mesh::TetMesh;
use polycube_pipeline::Params;
use polycube_pipeline::labeling::LabelStructure;

/// Vertices where polycube edges end (three or more patches meet) although
/// the labels around them do not span three axes: no polycube has such a
/// vertex (e.g. +x, +y, -x, +y around one vertex of a twisted side), yet
/// the corner count does not see it.
fn junctions_without_corner(mesh: &TetMesh, s: &LabelStructure) -> usize {
    let conn = mesh.conn();
    let mut ends = std::collections::BTreeSet::new();
    for chain in &s.edges {
        let mut degree = std::collections::BTreeMap::<usize, usize>::new();
        for &e in chain {
            for v in conn.edges[e] {
                *degree.entry(v).or_default() += 1;
            }
        }
        ends.extend(degree.into_iter().filter(|&(_, d)| d == 1).map(|(v, _)| v));
    }
    ends.iter()
        .filter(|v| s.corners.binary_search(v).is_err())
        .count()
}

/// Intrinsic and extrinsic (patches, corners, junctions without a corner) of `name`.
fn side_by_side(name: &str) -> Option<([usize; 3], [usize; 3])> {
    let mesh = load(&format!("{name}.mesh"))?;
    let state = cut_state(mesh.clone());
    let intrinsic = structure(&run_stage1(&state, &Params::default()));
    let extrinsic = polycube_plugin_extrinsic::extrinsic_labels(state, &Params::default())
        .expect("the extrinsic labels");
    let extrinsic = structure(&extrinsic);
    let counts = |s: &LabelStructure| {
        [
            s.patch_count,
            s.corners.len(),
            junctions_without_corner(mesh.mesh(), s),
        ]
    };
    let (i, e) = (counts(&intrinsic), counts(&extrinsic));
    eprintln!(
        "{name}: patches, corners, junctions without a corner: intrinsic {i:?}, extrinsic {e:?}"
    );
    Some((i, e))
}

/// Measured: the extrinsic labels split each twisted side in two (10
/// patches), and the splits meet at four vertices of two axes only (+x, +y,
/// -x, +y around each), which the corner count does not see: 8 corners
/// too, already the least a polycube of genus 0 can have. The intrinsic
/// labels have no such vertex and 6 patches.
#[test]
fn twisted_bar_has_no_false_junctions_and_fewer_patches_than_extrinsic() {
    let Some(([p, c, j], [ep, ec, ej])) = side_by_side("twisted_bar") else {
        return;
    };
    assert_eq!([p, c, j], [6, 8, 0]);
    assert!(
        c <= ec && p < ep && ej > 0,
        "extrinsic {ep} patches {ec} corners {ej} junctions"
    );
}

#[test]
fn bent_tube_has_fewer_corners_than_extrinsic() {
    let Some(([p, c, j], [ep, ec, _])) = side_by_side("bent_tube") else {
        return;
    };
    assert_eq!([p, c, j], [6, 8, 0]);
    assert!(
        c < ec,
        "intrinsic {p} patches {c} corners, extrinsic {ep} / {ec}"
    );
}

#[test]
fn torus_has_fewer_corners_than_extrinsic() {
    let Some(([p, c, j], [ep, ec, _])) = side_by_side("torus") else {
        return;
    };
    assert_eq!([p, c, j], [4, 0, 0]);
    assert!(
        c < ec,
        "intrinsic {p} patches {c} corners, extrinsic {ep} / {ec}"
    );
}

#[test]
fn knot_has_fewer_corners_than_extrinsic() {
    let Some(([p, c, j], [ep, ec, _])) = side_by_side("knot") else {
        return;
    };
    assert_eq!(
        [c, j],
        [0, 0],
        "intrinsic {p} patches {c} corners {j} junctions"
    );
    assert!(
        c < ec,
        "intrinsic {p} patches {c} corners, extrinsic {ep} / {ec}"
    );
}
