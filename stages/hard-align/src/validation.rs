//! Checking a stage II result against its constraints directly (eq. 7-9),
//! independently of how the solver eliminated them, and counting inverted tets.

use polycube_mesh::{TetMesh, Vec3, geometry::six_signed_volume};
use polycube_pipeline::{Axis, Cut, Transition};

use crate::hard_alignment::EdgeConstraint;

/// The largest violations found, in map units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Violations {
    /// Facets off their plane: max |f(u)_d - f(v)_d| over each labelled facet.
    pub plane: f64,
    /// Eq. 8 edges off their line.
    pub edge: f64,
    /// Cut facets: max |f_to - (R f_from + T)| over their vertices.
    pub seam: f64,
    /// The bounding-box diagonal of the map's image.
    pub diagonal: f64,
}

impl Violations {
    /// The largest violation relative to the diagonal.
    pub fn max_relative(&self) -> f64 {
        let worst = self.plane.max(self.edge).max(self.seam);
        if self.diagonal > 0.0 {
            worst / self.diagonal
        } else {
            worst
        }
    }
}

/// Measures how far `map` and `transitions` are from satisfying eq. 7-9.
pub fn violations(
    mesh: &TetMesh,
    cut: &Cut,
    labels: &[Axis],
    transitions: &[Transition],
    edges: &[EdgeConstraint],
    map: &[Vec3],
) -> Violations {
    let conn = mesh.conn();
    let chart = &cut.chart;
    let mut out = Violations::default();
    let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
    for p in map {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    out.diagonal = if map.is_empty() {
        0.0
    } else {
        (hi - lo).norm()
    };
    for (b, facet) in conn.boundary.iter().enumerate() {
        let d = labels[b].dimension();
        let c = facet
            .vertices
            .map(|v| chart.corner(mesh.tets(), facet.tet, v));
        for k in 1..3 {
            out.plane = out.plane.max((map[c[k]][d] - map[c[0]][d]).abs());
        }
    }
    for e in edges {
        out.edge = out
            .edge
            .max((map[e.a][e.dimension] - map[e.b][e.dimension]).abs());
    }
    for (i, &f) in cut.cut_facets.iter().enumerate() {
        let [a, b] = cut.sides[i];
        let t = &transitions[cut.patch_of[i]];
        let r = t.rotation.matrix();
        for v in conn.facets[f] {
            let ca = chart.corner(mesh.tets(), a, v);
            let cb = chart.corner(mesh.tets(), b, v);
            out.seam = out
                .seam
                .max((map[cb] - (r * map[ca] + t.translation)).amax());
        }
    }
    out
}

/// Tets whose image has determinant of grad f <= 0.
pub fn inverted_tets(mesh: &TetMesh, cut: &Cut, map: &[Vec3]) -> usize {
    cut.chart
        .tet_vertices
        .iter()
        .take(mesh.tet_count())
        .filter(|c| six_signed_volume(&map[c[0]], &map[c[1]], &map[c[2]], &map[c[3]]) <= 0.0)
        .count()
}
