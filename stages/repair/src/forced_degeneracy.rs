//! Tets the constraints force flat, whatever the free coordinates: the
//! static tessellation obstacle of Sec. 10 ("Map Injectivity").
//!
//! When every corner of a tet is pinned to the same boundary plane (a tet
//! with one boundary facet whose fourth corner lies on the same patch),
//! its determinant is zero for every map that keeps the planes. When every
//! corner of an interior facet is pinned to one plane, the facet lies in the
//! boundary and its two tets sit on the same side of it, so at least one of
//! them cannot be positive. When both ends of an interior edge are pinned to
//! one plane, the edge lies in the boundary, where the domain fills half the
//! space around it (a quarter on a polycube edge line), yet its ring of tets
//! must wind once around it: again some of them cannot be positive. No
//! optimization of the map fixes these; only a finer mesh does, and
//! `PreparedMesh::prepare` makes it (`polycube_mesh::chords` splits every
//! interior edge and facet spanned by boundary vertices), so on its meshes
//! none is found; the check stays for meshes that arrive otherwise (a
//! decoded state, a test's mesh split by Sec. 3 only). Repair leaves the
//! tets out of the energy, so they neither dominate it (their regularized
//! determinant tends to zero with eps) nor drag the boundary in their
//! planes, and reports them.

use polycube_mesh::geometry::TET_EDGES;
use polycube_mesh::{NONE, TetMesh};
use polycube_pipeline::Cut;

use crate::reduced_map::ReducedMap;

/// The tets the plane constraints force flat or inverted.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ForcedDegeneracy {
    /// Tets with all four corners pinned to one plane (det identically 0).
    pub flat_tets: usize,
    /// Interior facets with all three corners pinned to one plane.
    pub flat_facets: usize,
    /// Interior edges with both ends pinned to one plane.
    pub flat_edges: usize,
    /// Every tet of any kind (the flat tets, both tets at each flat facet,
    /// the ring of tets around each flat edge), ascending.
    pub tets: Vec<usize>,
}

/// Whether chart vertices `corners` all have coordinate `d` pinned to the
/// same value.
pub(crate) fn shares_pinned_value(reduced: &ReducedMap, corners: &[usize], d: usize) -> bool {
    let first = reduced.pinned_value(corners[0], d);
    first.is_some_and(|v| {
        corners[1..].iter().all(|&c| {
            reduced
                .pinned_value(c, d)
                .is_some_and(|w| (w - v).abs() <= 1e-9 * (1.0 + v.abs()))
        })
    })
}

/// Whether chart vertices `corners` all have coordinate `d` pinned to the
/// same value, for some `d`.
fn share_a_plane(reduced: &ReducedMap, corners: &[usize]) -> bool {
    (0..3).any(|d| shares_pinned_value(reduced, corners, d))
}

/// Finds the tets of `cut`'s chart that `reduced`'s constraints force flat.
pub fn forced_degeneracy(mesh: &TetMesh, cut: &Cut, reduced: &ReducedMap) -> ForcedDegeneracy {
    let conn = mesh.conn();
    let chart = &cut.chart;
    let mut forced = vec![false; mesh.tet_count()];
    let mut out = ForcedDegeneracy::default();
    for (t, corners) in chart.tet_vertices.iter().enumerate() {
        if share_a_plane(reduced, corners) {
            out.flat_tets += 1;
            forced[t] = true;
        }
    }
    for (f, &[a, b]) in conn.facet_tets.iter().enumerate() {
        // A cut facet has different chart corners on its two sides; the
        // gluing carries planes across, so its `a` side speaks for both.
        if b == NONE {
            continue;
        }
        let corners = conn.facets[f].map(|v| {
            chart
                .try_corner(mesh.tets(), a, v)
                .unwrap_or(chart.tet_vertices[a][0])
        });
        if share_a_plane(reduced, &corners) {
            out.flat_facets += 1;
            forced[a] = true;
            forced[b] = true;
        }
    }
    // Per interior edge, the tets around it, to mark whole rings.
    let mut ring = vec![Vec::new(); conn.edges.len()];
    for (t, edges) in conn.tet_edges.iter().enumerate() {
        for &e in edges {
            ring[e].push(t);
        }
    }
    let mut flat_edge = vec![false; conn.edges.len()];
    for (t, edges) in conn.tet_edges.iter().enumerate() {
        for (k, &e) in edges.iter().enumerate() {
            if conn.edge_on_boundary[e] || flat_edge[e] {
                continue;
            }
            let [i, j] = TET_EDGES[k];
            if share_a_plane(
                reduced,
                &[chart.tet_vertices[t][i], chart.tet_vertices[t][j]],
            ) {
                flat_edge[e] = true;
                out.flat_edges += 1;
                for &u in &ring[e] {
                    forced[u] = true;
                }
            }
        }
    }
    out.tets = (0..forced.len()).filter(|&t| forced[t]).collect();
    out
}
