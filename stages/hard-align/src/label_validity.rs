//! Necessary conditions for a labelling to be the face structure of a
//! polycube (Gregson et al. 2011; Eppstein and Mumford 2010; Sokolov and Ray
//! 2015 for why none of them is sufficient on an embedded graph), checked on
//! the boundary glued across the cut through the transitions:
//!
//! - two patches with opposite labels (`a`, `-a`) never share an edge: the
//!   faces would be parallel planes meeting along a line, a fold of zero
//!   thickness;
//! - a disk patch has at least four corners on its border: a face of a
//!   polycube is a rectilinear polygon, which has at least four convex
//!   vertices; with fewer, hard alignment must flatten it or the faces
//!   around it;
//! - where three or more patches meet, their labels span all three axes: a
//!   vertex of a polycube where only two axes meet is a point of a straight
//!   edge, and such a point has exactly two faces;
//! - no boundary facet has all three vertices on the border with one other
//!   patch: each vertex then lies on both planes, so the facet lies on their
//!   line, and its tet is flattened whatever the map does (a condition of the
//!   triangulation rather than of the polycube, but as fatal).
//!
//! A labelling that passes can still be unrealizable (the conditions are not
//! sufficient), which is why stage II also looks at the map it gets.

use std::collections::BTreeSet;

use polycube_mesh::TetMesh;
use polycube_pipeline::Axis;

use crate::patches::Patches;
use crate::seams::BoundaryGraph;

/// One way a labelling fails to be a polycube's.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum Violation {
    /// Patches `patches` (labels opposite) share `edges` mesh edges.
    OppositeNeighbours {
        /// The two patches, ascending.
        patches: [usize; 2],
        /// Mesh edges shared.
        edges: usize,
    },
    /// Disk patch `patch` has only `corners` corners on its border.
    FewCorners {
        /// The patch.
        patch: usize,
        /// Corners (vertices where three axes meet) on its facets.
        corners: usize,
    },
    /// At mesh vertex `vertex`, `patches` patches meet but only two axes.
    FlatCorner {
        /// The boundary vertex.
        vertex: usize,
        /// Distinct patches around it.
        patches: usize,
    },
    /// Boundary facet `facet` has every vertex on the border with patch `other`.
    CollinearFacet {
        /// The boundary facet.
        facet: usize,
        /// The patch all its vertices touch.
        other: usize,
    },
}

impl Violation {
    /// The patches the violation is about (for a flat corner: none; see
    /// [`LabelValidity::patches_at`]).
    pub fn patches(&self) -> Vec<usize> {
        match self {
            Violation::OppositeNeighbours { patches, .. } => patches.to_vec(),
            Violation::FewCorners { patch, .. } => vec![*patch],
            Violation::FlatCorner { .. } => Vec::new(),
            Violation::CollinearFacet { other, .. } => vec![*other],
        }
    }

    /// A short name of the kind, for reports.
    pub fn kind(&self) -> &'static str {
        match self {
            Violation::OppositeNeighbours { .. } => "opposite_neighbours",
            Violation::FewCorners { .. } => "few_corners",
            Violation::FlatCorner { .. } => "flat_corner",
            Violation::CollinearFacet { .. } => "collinear_facet",
        }
    }
}

/// The result of [`check`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LabelValidity {
    /// Every violation found, sorted.
    pub violations: Vec<Violation>,
    /// Per patch: the corners on its facets.
    pub corners_per_patch: Vec<usize>,
}

impl LabelValidity {
    /// True when no condition is violated.
    pub fn is_valid(&self) -> bool {
        self.violations.is_empty()
    }

    /// Counts per kind, as a JSON object for the report.
    pub fn to_json(&self) -> serde_json::Value {
        let mut counts = serde_json::Map::new();
        for kind in [
            "opposite_neighbours",
            "few_corners",
            "flat_corner",
            "collinear_facet",
        ] {
            let n = self.violations.iter().filter(|v| v.kind() == kind).count();
            counts.insert(kind.into(), n.into());
        }
        serde_json::Value::Object(counts)
    }
}

/// Checks `labels` (one per boundary facet) with their `patches` on the
/// boundary `graph` of `mesh`.
pub fn check(
    mesh: &TetMesh,
    graph: &BoundaryGraph,
    labels: &[Axis],
    patches: &Patches,
) -> LabelValidity {
    let conn = mesh.conn();
    let mut violations = Vec::new();

    let mut opposite: std::collections::BTreeMap<[usize; 2], usize> = Default::default();
    for (b, neighbours) in graph.neighbors.iter().enumerate() {
        for n in neighbours {
            let across = n.rotation.inverse().apply(labels[n.facet]);
            let (p, q) = (patches.patch_of[b], patches.patch_of[n.facet]);
            if across == labels[b].opposite() && p < q {
                *opposite.entry([p, q]).or_default() += 1;
            }
        }
    }
    for (patches, edges) in opposite {
        violations.push(Violation::OppositeNeighbours { patches, edges });
    }

    let mut facets_at: Vec<Vec<usize>> = vec![Vec::new(); mesh.vertex_count()];
    for (b, f) in conn.boundary.iter().enumerate() {
        for v in f.vertices {
            facets_at[v].push(b);
        }
    }
    let is_corner: BTreeSet<usize> = patches.corners.iter().copied().collect();
    let mut corners_per_patch = vec![0; patches.count()];
    for (v, facets) in facets_at.iter().enumerate() {
        let around: BTreeSet<usize> = facets.iter().map(|&b| patches.patch_of[b]).collect();
        if is_corner.contains(&v) {
            for &p in &around {
                corners_per_patch[p] += 1;
            }
        } else if around.len() >= 3 {
            violations.push(Violation::FlatCorner {
                vertex: v,
                patches: around.len(),
            });
        }
    }
    for (b, f) in conn.boundary.iter().enumerate() {
        let own = patches.patch_of[b];
        let touching = |v: usize| -> BTreeSet<usize> {
            facets_at[v]
                .iter()
                .map(|&c| patches.patch_of[c])
                .filter(|&p| p != own)
                .collect()
        };
        let [u, v, w] = f.vertices;
        let common: BTreeSet<usize> = touching(u).intersection(&touching(v)).copied().collect();
        if let Some(&other) = common.intersection(&touching(w)).next() {
            violations.push(Violation::CollinearFacet { facet: b, other });
        }
    }
    for p in 0..patches.count() {
        if patches.euler[p] == 1 && corners_per_patch[p] < 4 {
            violations.push(Violation::FewCorners {
                patch: p,
                corners: corners_per_patch[p],
            });
        }
    }
    violations.sort();
    LabelValidity {
        violations,
        corners_per_patch,
    }
}
