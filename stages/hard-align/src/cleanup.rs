//! Label clean-up before hard alignment (Sec. 6, after Gregson et al. 2011),
//! with labels compared across seams through the transitions.
//!
//! Rules, applied in passes until none fires:
//! - teeth: a facet two of whose neighbours share another label takes it
//!   (jagged patch borders from rounding make spurious turning points);
//! - small disks: a disk-shaped patch with fewer than three neighbour patches
//!   cannot be a polycube face; it is merged into the neighbour whose label
//!   fits its mapped normals best (an annulus with two neighbours, as on an
//!   unrolled torus, is a proper face and is kept);
//! - turning points: where the border between patches `a` and `b` turns back
//!   along the third axis `c` (an extremum of the c coordinate along the
//!   border, prominent beyond two mean edge lengths), the cap of both patches
//!   beyond half the prominence is relabelled `+-c`, so the border meets a
//!   `c` face at corners instead of folding.
//!
//! One more rule runs on its own, only on labels the realizability trial
//! rejected ([`remove_end_reversals`]): a border that turns back just
//! before it ends at a corner, by less than the turning-point prominence.
//!
//! Opposite labels in contact and the other conditions of a polycube are left
//! to [`crate::label_repair`], which checks each change against them: rule
//! passes that fire everywhere at once undo each other there (a side face
//! inserted between opposite labels is thin, and merging thin patches took
//! it out again).
//!
//! All decisions use the stage I map in each facet's chart frame, so they are
//! intrinsic like the labelling itself.

use std::collections::{BTreeMap, VecDeque};

use polycube_mesh::{NONE, TetMesh, Vec3};
use polycube_pipeline::{Axis, CubeRotation, Cut};

use crate::patches::{Patches, find_patches};
use crate::seams::BoundaryGraph;

/// What the clean-up changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanupReport {
    /// Passes run.
    pub passes: usize,
    /// Facets whose label changed (counted once per change).
    pub relabeled_facets: usize,
    /// Tooth facets relabelled.
    pub teeth: usize,
    /// Disk patches with fewer than three neighbours merged.
    pub merged_disks: usize,
    /// Turning points resolved by a cap.
    pub turning_points: usize,
}

impl CleanupReport {
    /// As a JSON object for the `alignment` report section.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "passes": self.passes,
            "relabeled_facets": self.relabeled_facets,
            "teeth": self.teeth,
            "merged_disks": self.merged_disks,
            "turning_points": self.turning_points,
        })
    }
}

struct Context<'a> {
    mesh: &'a TetMesh,
    graph: &'a BoundaryGraph,
    /// Per boundary facet, the chart vertices of its (outward) vertices.
    corners: Vec<[usize; 3]>,
    normals: Vec<Vec3>,
    areas: Vec<f64>,
    map: &'a [Vec3],
    mean_edge: f64,
}

impl<'a> Context<'a> {
    fn new(mesh: &'a TetMesh, cut: &Cut, graph: &'a BoundaryGraph, map: &'a [Vec3]) -> Self {
        let conn = mesh.conn();
        let corners: Vec<[usize; 3]> = conn
            .boundary
            .iter()
            .map(|b| b.vertices.map(|v| cut.chart.corner(mesh.tets(), b.tet, v)))
            .collect();
        let mut normals = Vec::with_capacity(corners.len());
        let mut areas = Vec::with_capacity(corners.len());
        let mut edge_sum = 0.0;
        for c in &corners {
            let n = (map[c[1]] - map[c[0]]).cross(&(map[c[2]] - map[c[0]]));
            areas.push(0.5 * n.norm());
            normals.push(if n.norm() > 0.0 { n.normalize() } else { n });
            edge_sum += (map[c[1]] - map[c[0]]).norm();
        }
        let mean_edge = if corners.is_empty() {
            0.0
        } else {
            edge_sum / corners.len() as f64
        };
        Context {
            mesh,
            graph,
            corners,
            normals,
            areas,
            map,
            mean_edge,
        }
    }
}

/// Labels the realizability trial rejected, with the runs of their borders
/// that turn back just before a corner removed ([`end_reversals`]); returns
/// the new labels and (runs removed, facets moved). Like the clean-up it
/// reads the stage I `map`.
pub fn remove_end_reversals(
    mesh: &TetMesh,
    cut: &Cut,
    graph: &BoundaryGraph,
    rotations: &[CubeRotation],
    labels: &[Axis],
    map: &[Vec3],
) -> (Vec<Axis>, usize, usize) {
    let ctx = Context::new(mesh, cut, graph, map);
    let mut labels = labels.to_vec();
    let patches = find_patches(mesh, cut, graph, rotations, &labels);
    let (runs, moved) = end_reversals::end_reversals(&ctx, &patches, &mut labels);
    (labels, runs, moved)
}

/// Cleans `labels` (one per boundary facet) up; `graph` is built for the
/// transition `rotations`, `map` is the stage I map per chart vertex. Returns the new labels and what changed.
pub fn clean_up(
    mesh: &TetMesh,
    cut: &Cut,
    graph: &BoundaryGraph,
    rotations: &[CubeRotation],
    labels: &[Axis],
    map: &[Vec3],
) -> (Vec<Axis>, CleanupReport) {
    let ctx = Context::new(mesh, cut, graph, map);
    let mut labels = labels.to_vec();
    let mut report = CleanupReport::default();
    const MAX_PASSES: usize = 8;
    while report.passes < MAX_PASSES {
        report.passes += 1;
        let before = report;
        let t = teeth(&ctx, &mut labels);
        report.teeth += t;
        report.relabeled_facets += t;
        let patches = find_patches(mesh, cut, graph, rotations, &labels);
        let (disks, moved) = merge_patches(&ctx, &patches, &mut labels, |p| patches.euler[p] == 1);
        report.merged_disks += disks;
        report.relabeled_facets += moved;
        let patches = find_patches(mesh, cut, graph, rotations, &labels);
        let (turns, moved) = turning_points(&ctx, &patches, &mut labels);
        report.turning_points += turns;
        report.relabeled_facets += moved;
        if report.relabeled_facets == before.relabeled_facets {
            break;
        }
    }
    (labels, report)
}

/// The label of neighbour `k` of facet `b`, in `b`'s frame.
fn neighbor_label(ctx: &Context, labels: &[Axis], b: usize, k: usize) -> (usize, Axis) {
    let n = ctx.graph.neighbors[b][k];
    (n.facet, n.rotation.inverse().apply(labels[n.facet]))
}

fn teeth(ctx: &Context, labels: &mut [Axis]) -> usize {
    let mut changed = 0;
    for b in 0..labels.len() {
        let l: Vec<Axis> = (0..3)
            .map(|k| neighbor_label(ctx, labels, b, k).1)
            .collect();
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            if l[i] == l[j] && l[i] != labels[b] {
                labels[b] = l[i];
                changed += 1;
                break;
            }
        }
    }
    changed
}

/// Merges every patch that `eligible` accepts and that has one or two
/// neighbours into the neighbour whose label (transported into each facet's
/// frame) best fits the mapped normals. Returns (patches merged, facets moved).
fn merge_patches(
    ctx: &Context,
    patches: &Patches,
    labels: &mut [Axis],
    eligible: impl Fn(usize) -> bool,
) -> (usize, usize) {
    let (mut merged, mut moved) = (0, 0);
    let mut touched = vec![false; patches.count()];
    for p in 0..patches.count() {
        let nn = patches.neighbors[p].len();
        if nn == 0
            || nn >= 3
            || !eligible(p)
            || touched[p]
            || patches.neighbors[p].iter().any(|&q| touched[q])
        {
            continue;
        }
        let mut best: Option<(f64, Vec<(usize, Axis)>)> = None;
        for &q in &patches.neighbors[p] {
            let relabel = transported_labels(ctx, patches, labels, p, q);
            let s: f64 = relabel
                .iter()
                .map(|&(b, a)| ctx.areas[b] * ctx.normals[b].dot(&a.vector()))
                .sum();
            if best.as_ref().is_none_or(|(bs, _)| s > *bs) {
                best = Some((s, relabel));
            }
        }
        if let Some((_, relabel)) = best {
            touched[p] = true;
            merged += 1;
            for (b, a) in relabel {
                if labels[b] != a {
                    labels[b] = a;
                    moved += 1;
                }
            }
        }
    }
    (merged, moved)
}

/// The label of patch `q` carried over every facet of patch `p`, each in its
/// own frame, by a breadth-first walk from the facets touching `q`.
fn transported_labels(
    ctx: &Context,
    patches: &Patches,
    labels: &[Axis],
    p: usize,
    q: usize,
) -> Vec<(usize, Axis)> {
    let mut assigned: BTreeMap<usize, Axis> = BTreeMap::new();
    let mut queue = VecDeque::new();
    for &b in &patches.facets[p] {
        for k in 0..3 {
            let (n, l) = neighbor_label(ctx, labels, b, k);
            if patches.patch_of[n] == q && !assigned.contains_key(&b) {
                assigned.insert(b, l);
                queue.push_back(b);
            }
        }
    }
    while let Some(b) = queue.pop_front() {
        let l = assigned[&b];
        for n in &ctx.graph.neighbors[b] {
            if patches.patch_of[n.facet] == p && !assigned.contains_key(&n.facet) {
                assigned.insert(n.facet, n.rotation.apply(l));
                queue.push_back(n.facet);
            }
        }
    }
    assigned.into_iter().collect()
}

#[path = "end_reversals.rs"]
mod end_reversals;
#[path = "turning_points.rs"]
mod turning;
use turning::turning_points;

impl Context<'_> {
    /// The chart vertex of mesh vertex `v` in boundary facet `b`, if `v` is one of its vertices.
    fn corner_of(&self, b: usize, v: usize) -> usize {
        let k = self.mesh.conn().boundary[b]
            .vertices
            .iter()
            .position(|&x| x == v)
            .unwrap_or(NONE);
        if k == NONE { NONE } else { self.corners[b][k] }
    }
}
