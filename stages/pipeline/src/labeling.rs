//! The structure of an axis labelling of the boundary (Sec. 5-7): patches
//! (connected regions of one label), polycube corners (boundary vertices
//! around which the labels span all three dimensions) and polycube edges
//! (maximal chains of boundary edges between patches).
//!
//! Labels live in the chart: across a cut seam the same direction has
//! different labels on the two sides, related by the seam's transition. So
//! neighbouring facets are compared through the rotation met when walking
//! around their common edge, and the labels around a vertex are brought
//! into one chart before counting dimensions. Pure functions of the mesh,
//! the cut and the labels, shared by every stage that reports on labels.

use std::collections::BTreeMap;

use nalgebra::Matrix3;
use serde_json::{Value, json};

use polycube_mesh::{NONE, TetMesh};

use crate::axis::Axis;
use crate::cube_rotation::CubeRotation;
use crate::quaternion::rotation_matrix;
use crate::state::{Cut, PipelineState};

/// Patches, corners and edges of a labelling.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelStructure {
    /// Patch of each boundary facet ([`NONE`] for unlabelled facets).
    pub patch_of: Vec<usize>,
    /// Number of patches.
    pub patch_count: usize,
    /// Polycube corners, as mesh vertices, ascending.
    pub corners: Vec<usize>,
    /// Polycube edges: each a chain of mesh edges between patches.
    pub edges: Vec<Vec<usize>>,
}

impl LabelStructure {
    /// Number of polycube edges.
    pub fn edge_count(&self) -> usize {
        self.edges.len()
    }

    /// `{patches, corners, edges}` for a report.
    pub fn summary(&self) -> Value {
        json!({ "patches": self.patch_count, "corners": self.corners.len(), "edges": self.edges.len() })
    }
}

/// Counts per label, keyed "+x", "-x", ... plus "unset".
pub fn label_counts(labels: &[Option<Axis>]) -> Value {
    let mut counts: BTreeMap<&str, usize> = Axis::ALL.iter().map(|a| (a.name(), 0)).collect();
    let mut unset = 0;
    for l in labels {
        match l {
            Some(a) => *counts.entry(a.name()).or_default() += 1,
            None => unset += 1,
        }
    }
    let mut v = json!(counts);
    v["unset"] = json!(unset);
    v
}

/// Estimates each cut patch's transition rotation from a rotation field:
/// across a cut facet `R_to ~ Phi R_from`, so `Phi` is `R_to R_from^T`
/// averaged over the patch and rounded to the nearest cube rotation. This
/// stands in for the transitions of stage II before they exist.
pub fn patch_rotations_from_field(cut: &Cut, quaternions: &[[f64; 4]]) -> Vec<CubeRotation> {
    let mut sums = vec![Matrix3::<f64>::zeros(); cut.patch_count];
    for (i, &[from, to]) in cut.sides.iter().enumerate() {
        if let (Some(qf), Some(qt)) = (quaternions.get(from), quaternions.get(to)) {
            sums[cut.patch_of[i]] += rotation_matrix(qt) * rotation_matrix(qf).transpose();
        }
    }
    sums.iter().map(CubeRotation::nearest).collect()
}

/// The rotation of every cut patch for `state`: its transitions when stage
/// II has set them, else estimated from its field, else identities.
pub fn state_patch_rotations(state: &PipelineState) -> Vec<CubeRotation> {
    let Some(cut) = state.cut.as_deref() else {
        return Vec::new();
    };
    if let Some(t) = &state.transitions {
        if t.len() == cut.patch_count {
            return t.iter().map(|t| t.rotation).collect();
        }
    }
    match &state.quaternions {
        Some(q) => patch_rotations_from_field(cut, q),
        None => vec![CubeRotation::IDENTITY; cut.patch_count],
    }
}

/// For every boundary edge: its two boundary facets `[a, b]` and the
/// rotation taking labels in `a`'s chart to `b`'s (the transitions of the
/// cut facets met walking around the edge from `a`'s tet to `b`'s).
fn edge_crossings(
    mesh: &TetMesh,
    cut: Option<&Cut>,
    rotations: &[CubeRotation],
) -> Vec<Option<([usize; 2], CubeRotation)>> {
    let conn = mesh.conn();
    let tets = mesh.tets();
    let cut_index = cut.map(|c| c.cut_index_of_facets(conn.facets.len()));
    let mut out = vec![None; conn.edges.len()];
    for (e, &[u, v]) in conn.edges.iter().enumerate() {
        if !conn.edge_on_boundary[e] {
            continue;
        }
        let mut facets = conn.edge_boundary_facets(e);
        let (Some(a), Some(b)) = (facets.next(), facets.next()) else {
            continue;
        };
        let mut rot = CubeRotation::IDENTITY;
        let mut t = conn.boundary[a].tet;
        let mut entered = conn.boundary[a].facet;
        // A tet fan around a boundary edge is a path; it has at most as many
        // tets as the edge has facets.
        for _ in 0..conn.edge_facets.row(e).len() {
            let k = (0..4)
                .find(|&k| tets[t][k] != u && tets[t][k] != v && conn.tet_facets[t][k] != entered)
                .expect("a tet has two faces at each of its edges");
            let f = conn.tet_facets[t][k];
            let [t0, t1] = conn.facet_tets[f];
            if t1 == NONE {
                break;
            }
            let next = if t0 == t { t1 } else { t0 };
            if let (Some(ci), Some(cut)) = (cut_index.as_ref().and_then(|ci| ci[f]), cut) {
                let r = rotations
                    .get(cut.patch_of[ci])
                    .copied()
                    .unwrap_or(CubeRotation::IDENTITY);
                let step = if cut.sides[ci] == [t, next] {
                    r
                } else {
                    r.inverse()
                };
                rot = step.compose(rot);
            }
            t = next;
            entered = f;
        }
        out[e] = Some(([a, b], rot));
    }
    out
}

/// Per boundary edge: its crossing (see [`edge_crossings`]).
type Crossings = [Option<([usize; 2], CubeRotation)>];

/// Whether the labels on the two sides of boundary edge `e` agree (through
/// its crossing's rotation); `None` off the boundary.
fn same_label(crossings: &Crossings, labels: &[Option<Axis>], e: usize) -> Option<bool> {
    let ([a, b], rot) = crossings[e]?;
    Some(matches!((labels[a], labels[b]), (Some(la), Some(lb)) if rot.apply(la) == lb))
}

fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// Patches: facets united across edges where their labels agree, numbered
/// in facet order. Returns the patch of each facet and the count.
fn patches(mesh: &TetMesh, crossings: &Crossings, labels: &[Option<Axis>]) -> (Vec<usize>, usize) {
    let conn = mesh.conn();
    let nb = conn.boundary.len();
    let mut parent: Vec<usize> = (0..nb).collect();
    for e in 0..conn.edges.len() {
        if same_label(crossings, labels, e) == Some(true) {
            let ([a, b], _) = crossings[e].expect("a crossing");
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra != rb {
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    let mut patch_of = vec![NONE; nb];
    let mut root_patch = vec![NONE; nb];
    let mut patch_count = 0;
    for b in 0..nb {
        if labels[b].is_none() {
            continue;
        }
        let r = find(&mut parent, b);
        if root_patch[r] == NONE {
            root_patch[r] = patch_count;
            patch_count += 1;
        }
        patch_of[b] = root_patch[r];
    }
    (patch_of, patch_count)
}

/// The boundary edges at each vertex (those with a crossing).
fn boundary_edges_at(mesh: &TetMesh, crossings: &Crossings) -> Vec<Vec<usize>> {
    let conn = mesh.conn();
    let mut vertex_edges: Vec<Vec<usize>> = vec![Vec::new(); mesh.vertex_count()];
    for e in 0..conn.edges.len() {
        if crossings[e].is_some() {
            for v in conn.edges[e] {
                vertex_edges[v].push(e);
            }
        }
    }
    vertex_edges
}

/// Corners: walk the fan of each boundary vertex, carrying labels into the
/// chart of its first facet; a corner sees all three dimensions.
fn corners(
    mesh: &TetMesh,
    crossings: &Crossings,
    vertex_edges: &[Vec<usize>],
    labels: &[Option<Axis>],
) -> Vec<usize> {
    let mut corners = Vec::new();
    let mut to_facet: BTreeMap<usize, CubeRotation> = BTreeMap::new();
    for v in 0..mesh.vertex_count() {
        if vertex_edges[v].is_empty() {
            continue;
        }
        to_facet.clear();
        let ([first, _], _) = crossings[vertex_edges[v][0]].expect("a crossing");
        to_facet.insert(first, CubeRotation::IDENTITY);
        let mut dims = [false; 3];
        let mut grew = true;
        while grew {
            grew = false;
            for &e in &vertex_edges[v] {
                let ([a, b], rot) = crossings[e].expect("a crossing");
                let (to, r) = match (to_facet.get(&a), to_facet.get(&b)) {
                    (Some(&ra), None) => (b, rot.compose(ra)),
                    (None, Some(&rb)) => (a, rot.inverse().compose(rb)),
                    _ => continue,
                };
                to_facet.insert(to, r);
                grew = true;
            }
        }
        for (&b, &r) in &to_facet {
            if let Some(l) = labels[b] {
                dims[r.inverse().apply(l).dimension()] = true;
            }
        }
        if dims.iter().all(|&d| d) {
            corners.push(v);
        }
    }
    corners
}

/// Polycube edges: chains of boundary edges between patches, split at
/// `corners` and at vertices where the chains branch or end.
fn edge_chains(
    mesh: &TetMesh,
    crossings: &Crossings,
    vertex_edges: &[Vec<usize>],
    labels: &[Option<Axis>],
    corners: &[usize],
) -> Vec<Vec<usize>> {
    let conn = mesh.conn();
    let is_feature: Vec<bool> = (0..conn.edges.len())
        .map(|e| same_label(crossings, labels, e) == Some(false))
        .collect();
    let mut degree = vec![0usize; mesh.vertex_count()];
    for e in 0..conn.edges.len() {
        if is_feature[e] {
            for v in conn.edges[e] {
                degree[v] += 1;
            }
        }
    }
    let mut is_node: Vec<bool> = degree.iter().map(|&d| d != 2 && d != 0).collect();
    for &c in corners {
        is_node[c] = true;
    }
    let mut visited = vec![false; conn.edges.len()];
    let mut edges = Vec::new();
    let walk = |start_v: usize, start_e: usize, visited: &mut Vec<bool>| -> Vec<usize> {
        let mut chain = Vec::new();
        let (mut v, mut e) = (start_v, start_e);
        loop {
            visited[e] = true;
            chain.push(e);
            let [a, b] = conn.edges[e];
            v = if a == v { b } else { a };
            if is_node[v] {
                break;
            }
            match vertex_edges[v]
                .iter()
                .copied()
                .find(|&f| is_feature[f] && !visited[f])
            {
                Some(f) => e = f,
                None => break,
            }
        }
        chain
    };
    for v in 0..mesh.vertex_count() {
        if !is_node[v] {
            continue;
        }
        for i in 0..vertex_edges[v].len() {
            let e = vertex_edges[v][i];
            if is_feature[e] && !visited[e] {
                edges.push(walk(v, e, &mut visited));
            }
        }
    }
    for e in 0..conn.edges.len() {
        if is_feature[e] && !visited[e] {
            let v = conn.edges[e][0];
            edges.push(walk(v, e, &mut visited));
        }
    }
    edges
}

/// Patches, corners and edges of `labels` on `mesh` opened along `cut`,
/// with `rotations` the transition rotation of each cut patch.
pub fn label_structure(
    mesh: &TetMesh,
    cut: Option<&Cut>,
    rotations: &[CubeRotation],
    labels: &[Option<Axis>],
) -> LabelStructure {
    let crossings = edge_crossings(mesh, cut, rotations);
    let (patch_of, patch_count) = patches(mesh, &crossings, labels);
    let vertex_edges = boundary_edges_at(mesh, &crossings);
    let corners = corners(mesh, &crossings, &vertex_edges, labels);
    let edges = edge_chains(mesh, &crossings, &vertex_edges, labels, &corners);
    LabelStructure {
        patch_of,
        patch_count,
        corners,
        edges,
    }
}

/// [`label_structure`] of a state's labels, with [`state_patch_rotations`].
pub fn state_label_structure(state: &PipelineState) -> Option<LabelStructure> {
    let labels = state.labels.as_ref()?;
    let rotations = state_patch_rotations(state);
    Some(label_structure(
        state.mesh.mesh(),
        state.cut.as_deref(),
        &rotations,
        labels,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit cube as six tets around its diagonal, split so each tet has
    /// at most one boundary facet.
    fn cube() -> TetMesh {
        let mesh = TetMesh::from_raw(&polycube_mesh::RawMesh::unit_cube())
            .unwrap()
            .mesh;
        polycube_mesh::split_boundary_tets(&mesh).mesh
    }

    #[test]
    fn a_cube_labelled_by_its_normals_has_six_patches_eight_corners_twelve_edges() {
        let mesh = cube();
        let labels: Vec<Option<Axis>> = mesh
            .conn()
            .boundary
            .iter()
            .map(|b| Some(Axis::closest(&b.normal)))
            .collect();
        let s = label_structure(&mesh, None, &[], &labels);
        assert_eq!(s.patch_count, 6);
        assert_eq!(s.corners, (0..8).collect::<Vec<_>>());
        assert_eq!(s.edge_count(), 12);
        let counts = label_counts(&labels);
        assert_eq!(counts["+x"], 2);
        assert_eq!(counts["unset"], 0);
    }

    #[test]
    fn one_label_everywhere_is_one_patch_without_corners_or_edges() {
        let mesh = cube();
        let labels = vec![Some(Axis::PosZ); mesh.conn().boundary.len()];
        let s = label_structure(&mesh, None, &[], &labels);
        assert_eq!((s.patch_count, s.corners.len(), s.edge_count()), (1, 0, 0));
        let mut partial = labels.clone();
        partial[0] = None;
        let s = label_structure(&mesh, None, &[], &partial);
        assert_eq!(s.patch_of[0], NONE);
        assert_eq!(s.patch_count, 1);
    }
}
