//! The boundary surface as the front of successive rounding sees it (Sec. 5,
//! 7): boundary facets are neighbours only where they share an edge of the
//! cut-open mesh (the same two chart vertices), so the front never steps
//! across a cut seam. Also the seed edge (dihedral angle closest to pi/2) and
//! facet normals under the map f.

use std::collections::{BinaryHeap, HashMap};

use polycube_mesh::dihedral::boundary_dihedral_angles;
use polycube_mesh::{NONE, TetMesh, Topology, Vec3};
use polycube_pipeline::Chart;

/// Angles this close to the best count as ties, broken by edge index, so
/// rounding noise from rotating the input cannot move the seed.
pub const SEED_ANGLE_TIE: f64 = 1e-9;

/// Neighbours whose input normals differ from a facet's by more than this
/// angle (degrees) are across a crease and stay out of its ring normal
/// ([`BoundaryChart::mapped_ring_normal`]): the ring averages a face's
/// element noise, not two faces. TetGen's refill of l_bracket-50k has thin
/// facets along a bore's rims, and at the bore's 45-degree diagonal, where
/// the two bore axes tie, the larger plate facets across the 90-degree rim
/// gave the ring the plate's label: a corner inside the bore, a one-facet
/// face no map can open. Smooth parts stay far below it (neighbouring
/// facets of the shared torus are at most 27 degrees apart, of the knot
/// 23, of the sphere 10); at 45 degrees the nut's 40-50 degree chamfer
/// edges were cut too and its worst hex fell from 0.48 to 0.30.
pub const RING_CREASE_ANGLE_DEG: f64 = 60.0;

/// Boundary facets in chart terms.
#[derive(Debug, Clone)]
pub struct BoundaryChart {
    /// Chart vertices of each boundary facet, in its outward vertex order.
    pub chart_vertices: Vec<[usize; 3]>,
    /// Up to three chart neighbours of each facet ([`NONE`] across a seam).
    pub neighbors: Vec<[usize; 3]>,
    /// Per facet and neighbour: whether the two meet at a crease
    /// ([`RING_CREASE_ANGLE_DEG`]).
    pub across_crease: Vec<[bool; 3]>,
    /// Boundary component of each facet (outer surfaces before voids).
    pub component: Vec<usize>,
    /// Whether each boundary component is a void.
    pub component_is_void: Vec<bool>,
    /// Per component: its seed pair (first has the lower index), if it has
    /// two chart-adjacent facets at all.
    pub seeds: Vec<Option<[usize; 2]>>,
    /// Facet centroids (input geometry), for geodesic front distances.
    pub centroids: Vec<Vec3>,
}

impl BoundaryChart {
    /// Builds the boundary view of `mesh` opened into `chart`.
    pub fn new(mesh: &TetMesh, topology: &Topology, chart: &Chart) -> Self {
        let conn = mesh.conn();
        let nb = conn.boundary.len();
        let tets = mesh.tets();
        let chart_vertices: Vec<[usize; 3]> = conn
            .boundary
            .iter()
            .map(|b| b.vertices.map(|v| chart.corner(tets, b.tet, v)))
            .collect();
        let mut by_edge: HashMap<(usize, usize), Vec<(usize, usize)>> =
            HashMap::with_capacity(2 * nb);
        for (b, cv) in chart_vertices.iter().enumerate() {
            for k in 0..3 {
                let (u, v) = (cv[k], cv[(k + 1) % 3]);
                by_edge
                    .entry((u.min(v), u.max(v)))
                    .or_default()
                    .push((b, k));
            }
        }
        let mut neighbors = vec![[NONE; 3]; nb];
        for list in by_edge.values() {
            if let [(a, ka), (b, kb)] = list[..] {
                neighbors[a][ka] = b;
                neighbors[b][kb] = a;
            }
        }
        let crease_cos = RING_CREASE_ANGLE_DEG.to_radians().cos();
        let across_crease = neighbors
            .iter()
            .enumerate()
            .map(|(b, ns)| {
                ns.map(|s| {
                    s != NONE && conn.boundary[b].normal.dot(&conn.boundary[s].normal) < crease_cos
                })
            })
            .collect();
        let component = topology.facet_component.clone();
        let component_is_void: Vec<bool> = topology
            .boundary_components
            .iter()
            .map(|c| c.is_void)
            .collect();

        // Seeds: per component, the chart edge closest to a right angle.
        let angles = boundary_dihedral_angles(mesh);
        let mut best: Vec<Option<(f64, usize)>> = vec![None; component_is_void.len()];
        for (e, &angle) in angles.iter().enumerate() {
            if angle.is_nan() {
                continue;
            }
            let mut facets = conn.edge_boundary_facets(e);
            let (Some(a), Some(b)) = (facets.next(), facets.next()) else {
                continue;
            };
            if !neighbors[a].contains(&b) {
                continue;
            }
            let c = component[a];
            let d = (angle - std::f64::consts::FRAC_PI_2).abs();
            if best[c].is_none_or(|(bd, _)| d < bd - SEED_ANGLE_TIE) {
                best[c] = Some((d, e));
            }
        }
        // A second pass settles near-ties by the lowest edge index.
        let mut seeds = vec![None; component_is_void.len()];
        for (e, &angle) in angles.iter().enumerate() {
            if angle.is_nan() {
                continue;
            }
            let mut facets = conn.edge_boundary_facets(e);
            let (Some(a), Some(b)) = (facets.next(), facets.next()) else {
                continue;
            };
            if !neighbors[a].contains(&b) {
                continue;
            }
            let c = component[a];
            let d = (angle - std::f64::consts::FRAC_PI_2).abs();
            if seeds[c].is_none() && best[c].is_some_and(|(bd, _)| d <= bd + SEED_ANGLE_TIE) {
                seeds[c] = Some([a.min(b), a.max(b)]);
            }
        }
        let p = mesh.positions();
        let centroids = conn
            .boundary
            .iter()
            .map(|b| b.vertices.iter().map(|&v| p[v]).sum::<Vec3>() / 3.0)
            .collect();
        BoundaryChart {
            chart_vertices,
            neighbors,
            across_crease,
            component,
            component_is_void,
            seeds,
            centroids,
        }
    }

    /// Number of boundary facets.
    pub fn len(&self) -> usize {
        self.chart_vertices.len()
    }

    /// Whether there are no boundary facets.
    pub fn is_empty(&self) -> bool {
        self.chart_vertices.is_empty()
    }

    /// The unit normal of facet `b` under the map `f` (chart positions), or
    /// zero for a facet mapped to a degenerate triangle.
    pub fn mapped_normal(&self, b: usize, f: &[Vec3]) -> Vec3 {
        let [u, v, w] = self.chart_vertices[b].map(|c| f[c]);
        let n = (v - u).cross(&(w - u));
        let len = n.norm();
        if len > 0.0 { n / len } else { Vec3::zeros() }
    }

    /// The unit normal of facet `b` and its chart neighbours together under
    /// `f`: the sum of their mapped area vectors, normalised. The map is
    /// piecewise linear, so single facet normals carry element-level noise
    /// (measured on `sphere-50k`: 6 degrees between a facet's mapped normal
    /// and its tet's rotated normal, enough to flip a label into an island).
    /// Neighbours across a crease are left out.
    pub fn mapped_ring_normal(&self, b: usize, f: &[Vec3]) -> Vec3 {
        let area = |b: usize| {
            let [u, v, w] = self.chart_vertices[b].map(|c| f[c]);
            (v - u).cross(&(w - u))
        };
        let mut n = area(b);
        for (&s, &crease) in self.neighbors[b].iter().zip(&self.across_crease[b]) {
            if s != NONE && !crease {
                n += area(s);
            }
        }
        let len = n.norm();
        if len > 0.0 { n / len } else { Vec3::zeros() }
    }

    /// Unlabelled facets reached by the front from the labelled ones of
    /// component `c`: every chart neighbour of a labelled facet (the
    /// paper's ring), plus every facet within geodesic distance `reach`
    /// (along chart neighbours, between centroids) of that ring. In order of
    /// distance, ties by index, so facets nearer the labelled region are
    /// decided first.
    pub fn front(&self, labelled: &[bool], c: usize, reach: f64) -> Vec<usize> {
        let n = self.len();
        let mut dist = vec![f64::INFINITY; n];
        let mut heap = BinaryHeap::new();
        let mut out = Vec::new();
        for b in 0..n {
            if labelled[b] && self.component[b] == c {
                dist[b] = 0.0;
                heap.push(Entry(0.0, b));
            }
        }
        while let Some(Entry(d, b)) = heap.pop() {
            if d > dist[b] {
                continue;
            }
            if !labelled[b] {
                out.push(b);
            }
            for &s in &self.neighbors[b] {
                if s == NONE || labelled[s] {
                    continue;
                }
                // The ring itself is at distance zero.
                let nd = if labelled[b] {
                    0.0
                } else {
                    d + (self.centroids[s] - self.centroids[b]).norm()
                };
                if nd < dist[s] && nd <= reach {
                    dist[s] = nd;
                    heap.push(Entry(nd, s));
                }
            }
        }
        out
    }
}

/// A min-heap entry: distance then facet index, so ties pop by index.
#[derive(Debug, PartialEq)]
struct Entry(f64, usize);

impl Eq for Entry {}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        other
            .0
            .total_cmp(&self.0)
            .then_with(|| other.1.cmp(&self.1))
    }
}

#[cfg(test)]
mod tests {
    use polycube_mesh::{NONE, Topology};

    use super::BoundaryChart;
    use crate::test_meshes::cube_mesh;

    #[test]
    fn ring_normals_stop_at_creases() {
        let mesh = cube_mesh(3);
        let chart = crate::poisson_map::uncut_chart(&mesh);
        let boundary = BoundaryChart::new(&mesh, &Topology::of(&mesh), &chart);
        let conn = mesh.conn();
        let identity: Vec<_> = chart
            .vertex_origin
            .iter()
            .map(|&v| mesh.positions()[v])
            .collect();
        let (mut at_edges, mut inside) = (0, 0);
        for (b, ns) in boundary.neighbors.iter().enumerate() {
            let own = conn.boundary[b].normal;
            for (&s, &crease) in ns.iter().zip(&boundary.across_crease[b]) {
                if s == NONE {
                    continue;
                }
                // Neighbours on one face of the cube are parallel, across
                // one of its edges perpendicular.
                let parallel = own.dot(&conn.boundary[s].normal) > 0.5;
                assert_eq!(crease, !parallel, "facets {b} and {s}");
            }
            // Under the identity a ring on one face sums to the face's
            // normal, and at the cube's edges it still does.
            let ring = boundary.mapped_ring_normal(b, &identity);
            assert!(
                (ring - own).norm() < 1e-12,
                "facet {b}: {ring} against {own}"
            );
            if boundary.across_crease[b].contains(&true) {
                at_edges += 1;
            } else {
                inside += 1;
            }
        }
        assert!(
            at_edges > 0 && inside > 0,
            "{at_edges} at edges, {inside} inside"
        );
    }
}
