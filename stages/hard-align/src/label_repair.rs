//! Repair of labels that break the polycube conditions of
//! [`crate::label_validity`], by local moves that each make the labelling
//! strictly better: fewer (or smaller) violations first, then a closer fit
//! of the labels to the stage I map's normals.
//!
//! Rule passes that fire everywhere at once (the clean-up) can undo each
//! other: a strip inserted between opposite labels is thin, and merging thin
//! patches takes it out again. Here every move is checked against the whole
//! labelling before it is kept, so the process cannot cycle and stops when
//! the labelling is valid or no move helps. The moves, per violation:
//!
//! - opposite neighbours `a | -a`: one takes the other's label; or a strip
//!   one or two facets wide along the contact, on either side, takes a
//!   perpendicular axis (the missing side face); or one takes a
//!   perpendicular axis as a whole;
//! - a disk patch with fewer than four corners: it merges into a neighbour
//!   (takes its label), or takes a perpendicular axis; or a neighbour gets a
//!   cap of the patch's third axis where their shared border bends most
//!   (a triangular face becomes a quadrilateral);
//! - a flat corner: the facets of one patch around the vertex take a label
//!   of another patch there, or the missing axis;
//! - a facet lying on a border line: it, or it and its neighbours, take the
//!   label of a patch around it.
//!
//! Fit is measured like the clean-up's, in each facet's chart frame with the
//! stage I map, so the repair is intrinsic.

use std::collections::{BTreeMap, BTreeSet, VecDeque};

use polycube_mesh::{TetMesh, Vec3};
use polycube_pipeline::{Axis, CubeRotation, Cut};

use crate::label_validity::{LabelValidity, Violation, check};
use crate::patches::{Patches, find_patches};
use crate::seams::BoundaryGraph;

/// Most moves one repair makes.
pub const MAX_MOVES: usize = 400;

/// What the repair did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LabelRepairReport {
    /// Violations before, by kind.
    pub before: serde_json::Value,
    /// Violations after, by kind.
    pub after: serde_json::Value,
    /// Moves kept.
    pub moves: usize,
    /// Candidate labellings evaluated.
    pub evaluated: usize,
    /// Facets whose label changed.
    pub relabeled_facets: usize,
    /// Violations no move could improve.
    pub stuck: usize,
}

impl LabelRepairReport {
    /// As JSON for the report.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "violations_before": self.before,
            "violations_after": self.after,
            "moves": self.moves,
            "evaluated": self.evaluated,
            "relabeled_facets": self.relabeled_facets,
            "stuck": self.stuck,
        })
    }
}

/// The boundary as the repair sees it.
pub struct Surface<'a> {
    mesh: &'a TetMesh,
    cut: &'a Cut,
    graph: &'a BoundaryGraph,
    rotations: &'a [CubeRotation],
    /// Per boundary facet: unit normal in the stage I map (chart frame).
    normals: Vec<Vec3>,
    /// Per boundary facet: area in the stage I map.
    areas: Vec<f64>,
    /// Per mesh vertex: the boundary facets around it.
    facets_at: Vec<Vec<usize>>,
}

impl<'a> Surface<'a> {
    /// The surface of `mesh` opened along `cut`, with `graph` built for the
    /// transition `rotations` and `map` the stage I map per chart vertex.
    pub fn new(
        mesh: &'a TetMesh,
        cut: &'a Cut,
        graph: &'a BoundaryGraph,
        rotations: &'a [CubeRotation],
        map: &[Vec3],
    ) -> Self {
        let conn = mesh.conn();
        let mut normals = Vec::with_capacity(conn.boundary.len());
        let mut areas = Vec::with_capacity(conn.boundary.len());
        let mut facets_at = vec![Vec::new(); mesh.vertex_count()];
        for (b, f) in conn.boundary.iter().enumerate() {
            let c = f.vertices.map(|v| cut.chart.corner(mesh.tets(), f.tet, v));
            let n = (map[c[1]] - map[c[0]]).cross(&(map[c[2]] - map[c[0]]));
            areas.push(0.5 * n.norm());
            normals.push(if n.norm() > 0.0 { n.normalize() } else { n });
            for v in f.vertices {
                facets_at[v].push(b);
            }
        }
        Surface {
            mesh,
            cut,
            graph,
            rotations,
            normals,
            areas,
            facets_at,
        }
    }

    fn evaluate(&self, labels: &[Axis]) -> (Patches, LabelValidity) {
        let patches = find_patches(self.mesh, self.cut, self.graph, self.rotations, labels);
        let validity = check(self.mesh, self.graph, labels, &patches);
        (patches, validity)
    }

    /// Fit of `label` to facet `b`: area times the cosine to its normal.
    fn fit(&self, b: usize, label: Axis) -> f64 {
        self.areas[b] * self.normals[b].dot(&label.vector())
    }
}

/// How bad a set of violations is: each counts, and partial progress (a
/// shorter opposite contact, one more corner) counts too.
fn badness(validity: &LabelValidity) -> usize {
    validity
        .violations
        .iter()
        .map(|v| match v {
            Violation::OppositeNeighbours { edges, .. } => 8 + edges,
            Violation::FewCorners { corners, .. } => 8 + 4 - corners.min(&4),
            Violation::FlatCorner { .. } => 8,
            Violation::CollinearFacet { .. } => 8,
        })
        .sum()
}

/// A candidate move: new labels for some facets.
type Move = Vec<(usize, Axis)>;

/// Repairs `labels` in place; returns what it did.
pub fn repair_labels(surface: &Surface, labels: &mut [Axis]) -> LabelRepairReport {
    let (mut patches, mut validity) = surface.evaluate(labels);
    let mut report = LabelRepairReport {
        before: validity.to_json(),
        ..Default::default()
    };
    let mut changed = vec![false; labels.len()];
    let mut stuck: BTreeSet<Violation> = BTreeSet::new();
    while report.moves < MAX_MOVES {
        let Some(target) = validity
            .violations
            .iter()
            .find(|v| !stuck.contains(*v))
            .cloned()
        else {
            break;
        };
        let current = badness(&validity);
        let mut best: Option<(usize, f64, Move, Patches, LabelValidity)> = None;
        for candidate in candidates(surface, labels, &patches, &target) {
            if candidate.is_empty() {
                continue;
            }
            let lost: f64 = candidate
                .iter()
                .map(|&(b, a)| surface.fit(b, labels[b]) - surface.fit(b, a))
                .sum();
            let saved: Vec<(usize, Axis)> =
                candidate.iter().map(|&(b, _)| (b, labels[b])).collect();
            for &(b, a) in &candidate {
                labels[b] = a;
            }
            let (p, v) = surface.evaluate(labels);
            report.evaluated += 1;
            for &(b, a) in &saved {
                labels[b] = a;
            }
            let bad = badness(&v);
            let better = best
                .as_ref()
                .is_none_or(|(bb, bl, ..)| (bad, lost) < (*bb, *bl));
            if bad < current && better {
                best = Some((bad, lost, candidate, p, v));
            }
        }
        match best {
            Some((_, _, mv, p, v)) => {
                for (b, a) in mv {
                    if labels[b] != a {
                        labels[b] = a;
                        changed[b] = true;
                    }
                }
                patches = p;
                validity = v;
                report.moves += 1;
                // A kept move changes the patches around it: retry the stuck ones.
                stuck.clear();
            }
            None => {
                stuck.insert(target);
            }
        }
    }
    report.after = validity.to_json();
    report.stuck = validity.violations.len();
    report.relabeled_facets = changed.iter().filter(|&&c| c).count();
    report
}

/// Per facet of patch `p`: the rotation taking the frame of the patch's
/// first facet to the facet's own (labels transported along the patch).
fn patch_frames(surface: &Surface, patches: &Patches, p: usize) -> BTreeMap<usize, CubeRotation> {
    let mut frames = BTreeMap::new();
    let Some(&first) = patches.facets[p].first() else {
        return frames;
    };
    frames.insert(first, CubeRotation::IDENTITY);
    let mut queue = VecDeque::from([first]);
    while let Some(b) = queue.pop_front() {
        let r = frames[&b];
        for n in &surface.graph.neighbors[b] {
            if patches.patch_of[n.facet] == p && !frames.contains_key(&n.facet) {
                frames.insert(n.facet, n.rotation.compose(r));
                queue.push_back(n.facet);
            }
        }
    }
    frames
}

/// `facets` (all in patch `p`) relabelled with `axis` given in the frame of
/// the patch's first facet.
fn uniform(frames: &BTreeMap<usize, CubeRotation>, facets: &[usize], axis: Axis) -> Move {
    facets
        .iter()
        .filter_map(|b| frames.get(b).map(|r| (*b, r.apply(axis))))
        .collect()
}

/// The axes perpendicular to `a` and `b` (both in one frame), best fit
/// to `facets` first.
fn perpendicular_axes(
    surface: &Surface,
    frames: &BTreeMap<usize, CubeRotation>,
    facets: &[usize],
    exclude: &[usize],
) -> Vec<Axis> {
    let mut axes: Vec<(f64, Axis)> = Axis::ALL
        .into_iter()
        .filter(|a| !exclude.contains(&a.dimension()))
        .map(|a| {
            let fit: f64 = facets
                .iter()
                .filter_map(|b| frames.get(b).map(|r| surface.fit(*b, r.apply(a))))
                .sum();
            (fit, a)
        })
        .collect();
    axes.sort_by(|x, y| y.0.total_cmp(&x.0));
    axes.into_iter().map(|(_, a)| a).collect()
}

/// Facets of patch `p` within `rings` edge-steps of patch `q`.
fn strip(surface: &Surface, patches: &Patches, p: usize, q: usize, rings: usize) -> Vec<usize> {
    let mut inside: BTreeSet<usize> = BTreeSet::new();
    for &b in &patches.facets[p] {
        if surface.graph.neighbors[b]
            .iter()
            .any(|n| patches.patch_of[n.facet] == q)
        {
            inside.insert(b);
        }
    }
    let mut front: Vec<usize> = inside.iter().copied().collect();
    for _ in 1..rings {
        let mut next = Vec::new();
        for b in front {
            for n in &surface.graph.neighbors[b] {
                if patches.patch_of[n.facet] == p && inside.insert(n.facet) {
                    next.push(n.facet);
                }
            }
        }
        front = next;
    }
    inside.into_iter().collect()
}

/// Facets of patch `p` within `rings` vertex-rings of mesh vertex `v`.
fn around_vertex(
    surface: &Surface,
    patches: &Patches,
    p: usize,
    v: usize,
    rings: usize,
) -> Vec<usize> {
    let conn = surface.mesh.conn();
    let mut vertices: BTreeSet<usize> = BTreeSet::from([v]);
    let mut facets: BTreeSet<usize> = BTreeSet::new();
    for _ in 0..rings {
        let mut grown = vertices.clone();
        for &u in &vertices {
            for &b in &surface.facets_at[u] {
                if patches.patch_of[b] == p {
                    facets.insert(b);
                    grown.extend(conn.boundary[b].vertices);
                }
            }
        }
        vertices = grown;
    }
    facets.into_iter().collect()
}

/// The label of patch `q` carried over the facets of patch `p` in each one's
/// frame, breadth first from the facets touching `q`.
fn merged_into(surface: &Surface, labels: &[Axis], patches: &Patches, p: usize, q: usize) -> Move {
    let mut assigned: BTreeMap<usize, Axis> = BTreeMap::new();
    let mut queue = VecDeque::new();
    for &b in &patches.facets[p] {
        for n in &surface.graph.neighbors[b] {
            if patches.patch_of[n.facet] == q && !assigned.contains_key(&b) {
                assigned.insert(b, n.rotation.inverse().apply(labels[n.facet]));
                queue.push_back(b);
            }
        }
    }
    while let Some(b) = queue.pop_front() {
        let l = assigned[&b];
        for n in &surface.graph.neighbors[b] {
            if patches.patch_of[n.facet] == p && !assigned.contains_key(&n.facet) {
                assigned.insert(n.facet, n.rotation.apply(l));
                queue.push_back(n.facet);
            }
        }
    }
    assigned.into_iter().collect()
}

/// The label of patch `q` in the frame of patch `p`'s first facet, read
/// across an edge where they meet.
fn label_across(
    surface: &Surface,
    labels: &[Axis],
    patches: &Patches,
    frames: &BTreeMap<usize, CubeRotation>,
    p: usize,
    q: usize,
) -> Option<Axis> {
    for &b in &patches.facets[p] {
        for n in &surface.graph.neighbors[b] {
            if patches.patch_of[n.facet] == q {
                let in_b = n.rotation.inverse().apply(labels[n.facet]);
                return frames.get(&b).map(|r| r.inverse().apply(in_b));
            }
        }
    }
    None
}

fn candidates(
    surface: &Surface,
    labels: &[Axis],
    patches: &Patches,
    target: &Violation,
) -> Vec<Move> {
    let mut out = Vec::new();
    match *target {
        Violation::OppositeNeighbours {
            patches: [p, q], ..
        } => {
            out.push(merged_into(surface, labels, patches, p, q));
            out.push(merged_into(surface, labels, patches, q, p));
            for (near, far) in [(p, q), (q, p)] {
                let frames = patch_frames(surface, patches, near);
                let own = labels[patches.facets[near][0]].dimension();
                for rings in [1, 2] {
                    let facets = strip(surface, patches, near, far, rings);
                    for axis in perpendicular_axes(surface, &frames, &facets, &[own])
                        .into_iter()
                        .take(2)
                    {
                        out.push(uniform(&frames, &facets, axis));
                    }
                }
                let all = &patches.facets[near];
                for axis in perpendicular_axes(surface, &frames, all, &[own])
                    .into_iter()
                    .take(2)
                {
                    out.push(uniform(&frames, all, axis));
                }
            }
        }
        Violation::FewCorners { patch: p, .. } => {
            for &q in &patches.neighbors[p] {
                out.push(merged_into(surface, labels, patches, p, q));
            }
            let frames = patch_frames(surface, patches, p);
            let own = labels[patches.facets[p][0]].dimension();
            let all = &patches.facets[p];
            for axis in perpendicular_axes(surface, &frames, all, &[own])
                .into_iter()
                .take(2)
            {
                out.push(uniform(&frames, all, axis));
            }
            for &q in &patches.neighbors[p] {
                out.extend(bend_caps(surface, labels, patches, p, q));
            }
        }
        Violation::CollinearFacet { facet, .. } => {
            let conn = surface.mesh.conn();
            let around: BTreeSet<usize> = conn.boundary[facet]
                .vertices
                .iter()
                .flat_map(|&v| surface.facets_at[v].iter().map(|&b| patches.patch_of[b]))
                .filter(|&q| q != patches.patch_of[facet])
                .collect();
            let p = patches.patch_of[facet];
            let frames = patch_frames(surface, patches, p);
            let with_neighbours: Vec<usize> = std::iter::once(facet)
                .chain(
                    surface.graph.neighbors[facet]
                        .iter()
                        .map(|n| n.facet)
                        .filter(|&n| patches.patch_of[n] == p),
                )
                .collect();
            for q in around {
                if let Some(axis) = label_across(surface, labels, patches, &frames, p, q) {
                    out.push(uniform(&frames, &[facet], axis));
                    out.push(uniform(&frames, &with_neighbours, axis));
                }
            }
        }
        Violation::FlatCorner { vertex, .. } => {
            let around: BTreeSet<usize> = surface.facets_at[vertex]
                .iter()
                .map(|&b| patches.patch_of[b])
                .collect();
            for &p in &around {
                let frames = patch_frames(surface, patches, p);
                let own = labels[patches.facets[p][0]].dimension();
                let mut options: Vec<Axis> = around
                    .iter()
                    .filter(|&&q| q != p)
                    .filter_map(|&q| label_across(surface, labels, patches, &frames, p, q))
                    .collect();
                let dims: Vec<usize> = options.iter().map(|a| a.dimension()).chain([own]).collect();
                for rings in [1, 2] {
                    let facets = around_vertex(surface, patches, p, vertex, rings);
                    let mut axes = options.clone();
                    axes.extend(
                        perpendicular_axes(surface, &frames, &facets, &dims)
                            .into_iter()
                            .take(2),
                    );
                    for axis in axes {
                        out.push(uniform(&frames, &facets, axis));
                    }
                }
                options.clear();
            }
        }
    }
    out
}

/// Caps on patch `q` where its border with patch `p` bends most: the
/// border of two patches labelled `a` and `b` is a straight polycube edge
/// along the third axis `c`, so where it bends the part of `q` near the
/// bend can take `+-c` and add two corners to `p`.
fn bend_caps(
    surface: &Surface,
    labels: &[Axis],
    patches: &Patches,
    p: usize,
    q: usize,
) -> Vec<Move> {
    let conn = surface.mesh.conn();
    // Border vertices of p against q, with the border edges at each.
    let mut at: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for &b in &patches.facets[p] {
        for n in &surface.graph.neighbors[b] {
            if patches.patch_of[n.facet] == q {
                for v in conn.edges[n.edge] {
                    at.entry(v).or_default().push(n.edge);
                }
            }
        }
    }
    let positions = surface.mesh.positions();
    let mut bends: Vec<(f64, usize)> = Vec::new();
    for (&v, edges) in &at {
        if edges.len() != 2 {
            continue;
        }
        let dir = |e: usize| {
            let [a, b] = conn.edges[e];
            let o = if a == v { b } else { a };
            (positions[o] - positions[v]).normalize()
        };
        // Cosine of the angle between the two border edges: -1 straight, up to 1 folded back.
        bends.push((dir(edges[0]).dot(&dir(edges[1])), v));
    }
    bends.sort_by(|x, y| y.0.total_cmp(&x.0));
    let frames = patch_frames(surface, patches, q);
    let own_q = labels[patches.facets[q][0]].dimension();
    let Some(p_in_q) = label_across(surface, labels, patches, &frames, q, p) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for &(cos, v) in bends.iter().take(2) {
        if cos < -0.5 {
            break;
        }
        for rings in [1, 2, 3] {
            let facets = around_vertex(surface, patches, q, v, rings);
            for axis in perpendicular_axes(surface, &frames, &facets, &[own_q, p_in_q.dimension()])
                .into_iter()
                .take(1)
            {
                out.push(uniform(&frames, &facets, axis));
            }
        }
    }
    out
}
