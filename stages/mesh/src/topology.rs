//! Connected components, boundary components (the outer surface and voids),
//! Euler characteristic and genus.

use serde::Serialize;

use crate::connectivity::NONE;
use crate::tet_mesh::TetMesh;
use crate::union_find::UnionFind;

/// One connected surface of the boundary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoundaryComponent {
    /// The solid component it bounds.
    pub solid: usize,
    /// Number of boundary facets.
    pub facets: usize,
    /// Number of boundary edges.
    pub edges: usize,
    /// Number of boundary vertices.
    pub vertices: usize,
    /// V - E + F.
    pub euler_characteristic: i64,
    /// (2 - chi) / 2: the number of handles of this surface.
    pub genus: i64,
    /// Volume enclosed by the surface with the solid's outward orientation:
    /// positive for the outer surface of a solid, negative for a void.
    pub enclosed_volume: f64,
    /// True for a void (a surface inside the solid).
    pub is_void: bool,
}

/// The topology of a mesh.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Topology {
    /// Solid component of each tet, numbered by first tet.
    #[serde(skip)]
    pub tet_component: Vec<usize>,
    /// Number of tets in each solid component.
    pub component_sizes: Vec<usize>,
    /// Boundary component of each boundary facet.
    #[serde(skip)]
    pub facet_component: Vec<usize>,
    /// The boundary surfaces: for each solid its outer surface first, then its
    /// voids, each group in order of first facet.
    pub boundary_components: Vec<BoundaryComponent>,
}

impl Topology {
    /// Computes the topology of `mesh`.
    pub fn of(mesh: &TetMesh) -> Self {
        let conn = mesh.conn();
        let mut solids = UnionFind::new(mesh.tet_count());
        for ft in &conn.facet_tets {
            if ft[1] != NONE {
                solids.union(ft[0], ft[1]);
            }
        }
        let (tet_component, solid_count) = solids.labels();
        let mut component_sizes = vec![0; solid_count];
        for &c in &tet_component {
            component_sizes[c] += 1;
        }

        let nb = conn.boundary.len();
        let mut surfaces = UnionFind::new(nb);
        for e in 0..conn.edges.len() {
            if conn.edge_on_boundary[e] {
                let mut facets = conn.edge_boundary_facets(e);
                if let (Some(a), Some(b)) = (facets.next(), facets.next()) {
                    surfaces.union(a, b);
                }
            }
        }
        let (raw_component, count) = surfaces.labels();
        let mut comps: Vec<BoundaryComponent> = (0..count)
            .map(|_| BoundaryComponent {
                solid: 0,
                facets: 0,
                edges: 0,
                vertices: 0,
                euler_characteristic: 0,
                genus: 0,
                enclosed_volume: 0.0,
                is_void: false,
            })
            .collect();
        let p = mesh.positions();
        for (b, facet) in conn.boundary.iter().enumerate() {
            let c = &mut comps[raw_component[b]];
            c.solid = tet_component[facet.tet];
            c.facets += 1;
            let [a, bb, cc] = facet.vertices.map(|v| p[v]);
            // Divergence theorem: the signed volume of the cone from the origin.
            c.enclosed_volume += a.dot(&bb.cross(&cc)) / 6.0;
        }
        for e in 0..conn.edges.len() {
            if conn.edge_on_boundary[e] {
                let b = conn
                    .edge_boundary_facets(e)
                    .next()
                    .expect("boundary edge has a facet");
                comps[raw_component[b]].edges += 1;
            }
        }
        let mut vertex_component = vec![NONE; mesh.vertex_count()];
        for (b, facet) in conn.boundary.iter().enumerate() {
            for v in facet.vertices {
                if vertex_component[v] == NONE {
                    vertex_component[v] = raw_component[b];
                    comps[raw_component[b]].vertices += 1;
                }
            }
        }
        for c in &mut comps {
            c.euler_characteristic = c.vertices as i64 - c.edges as i64 + c.facets as i64;
            c.genus = (2 - c.euler_characteristic) / 2;
            c.is_void = c.enclosed_volume < 0.0;
        }

        // Order: by solid, outer surface before voids, then by first facet.
        let mut order: Vec<usize> = (0..count).collect();
        order.sort_by_key(|&c| (comps[c].solid, comps[c].is_void, c));
        let mut new_index = vec![0; count];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new;
        }
        let facet_component = raw_component.iter().map(|&c| new_index[c]).collect();
        let boundary_components = order.iter().map(|&c| comps[c].clone()).collect();
        Topology {
            tet_component,
            component_sizes,
            facet_component,
            boundary_components,
        }
    }

    /// Number of solid components.
    pub fn components(&self) -> usize {
        self.component_sizes.len()
    }

    /// The genus of the solid: the sum of the genera of its boundary surfaces,
    /// which for a solid in space equals its number of handles (first Betti number).
    pub fn genus(&self) -> i64 {
        self.boundary_components.iter().map(|c| c.genus).sum()
    }

    /// Number of voids.
    pub fn voids(&self) -> usize {
        self.boundary_components
            .iter()
            .filter(|c| c.is_void)
            .count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raw::RawMesh;

    #[test]
    fn a_cube_is_one_sphere() {
        let mesh = TetMesh::from_raw(&RawMesh::unit_cube()).unwrap().mesh;
        let t = Topology::of(&mesh);
        assert_eq!(t.components(), 1);
        assert_eq!(t.boundary_components.len(), 1);
        let c = &t.boundary_components[0];
        assert_eq!((c.vertices, c.edges, c.facets), (8, 18, 12));
        assert_eq!(c.euler_characteristic, 2);
        assert_eq!(t.genus(), 0);
        assert!((c.enclosed_volume - 1.0).abs() < 1e-12);
        assert!(!c.is_void);
    }
}
