//! Borders that turn back just before they end at a corner (Sec. 6, the
//! monotone-border condition of Gregson et al. 2011, at the scale the
//! turning-point rule leaves alone).
//!
//! The border between patches `a` and `b` becomes one straight polycube edge
//! along the third axis `c`. Where a concave junction meets a convex edge (a
//! web's top edge running into a boss), the border can run along the edge
//! to the junction and then a little way back along the boss before it
//! reaches the corner where a third patch starts. In the polycube that last
//! run folds back onto the edge: the face between them has an angle of zero
//! there, and no map of the tets around it is injective. It is shorter than
//! the turning-point rule's prominence, so that rule does not see it.
//!
//! Here the third patch takes the facets of `a` or `b` beyond the turn (the
//! side whose normals fit its label better), within [`CAP_RINGS`] facets of
//! the run, so the corner moves to where the border turned.

use std::collections::{BTreeSet, VecDeque};

use polycube_pipeline::{Axis, CubeRotation};

use super::Context;
use super::turning::{BorderEdge, PROMINENCE, borders, chains};
use crate::patches::Patches;

/// Runs shorter than this, in mean edge lengths, are jaggedness of the
/// border (the teeth rule's business), not a turn.
pub(super) const MIN_RUN: f64 = 0.25;

/// How many facets away from the run the cap may reach.
pub(super) const CAP_RINGS: usize = 3;

/// Moves the corner at the end of every short run back (see the module
/// comment); returns (runs resolved, facets moved).
pub(super) fn end_reversals(
    ctx: &Context,
    patches: &Patches,
    labels: &mut [Axis],
) -> (usize, usize) {
    let conn = ctx.mesh.conn();
    let mut facets_at: Vec<Vec<usize>> = vec![Vec::new(); ctx.mesh.vertex_count()];
    for (b, f) in conn.boundary.iter().enumerate() {
        for v in f.vertices {
            facets_at[v].push(b);
        }
    }
    let mut changed = vec![false; labels.len()];
    let (mut runs, mut moved) = (0, 0);
    for edges in borders(ctx, patches, labels).values() {
        for chain in chains(ctx, edges) {
            for from_end in [false, true] {
                let Some(cap) =
                    cap_of_run(ctx, patches, labels, &facets_at, edges, &chain, from_end)
                else {
                    continue;
                };
                if cap.0.iter().any(|&b| changed[b]) {
                    continue;
                }
                runs += 1;
                for b in cap.0 {
                    changed[b] = true;
                    if labels[b] != cap.1 {
                        labels[b] = cap.1;
                        moved += 1;
                    }
                }
            }
        }
    }
    (runs, moved)
}

/// The facets and label that remove the run at one end of `chain`, if it
/// turns back before a corner.
fn cap_of_run(
    ctx: &Context,
    patches: &Patches,
    labels: &[Axis],
    facets_at: &[Vec<usize>],
    edges: &[BorderEdge],
    chain: &[(usize, usize)],
    from_end: bool,
) -> Option<(Vec<usize>, Axis)> {
    let n = chain.len();
    if n < 3 {
        return None;
    }
    let c = edges[chain[0].1].dimension;
    let at = |i: usize| if from_end { n - 1 - i } else { i };
    let value = |i: usize| {
        let (v, e) = chain[at(i)];
        ctx.map[ctx.corner_of(edges[e].near, v)][c]
    };
    // From the end inward: the run goes one way up to the turn at k, then
    // the border goes the other way for longer.
    let dir = (value(1) - value(0)).signum();
    if dir == 0.0 {
        return None;
    }
    let mut k = 1;
    while k + 1 < n && dir * (value(k + 1) - value(k)) >= 0.0 {
        k += 1;
    }
    if k + 1 >= n {
        return None;
    }
    let run = (value(k) - value(0)).abs();
    let mut m = k + 1;
    while m + 1 < n && dir * (value(m + 1) - value(m)) <= 0.0 {
        m += 1;
    }
    let back = (value(k) - value(m)).abs();
    if run < MIN_RUN * ctx.mean_edge || run > PROMINENCE * ctx.mean_edge || back <= run {
        return None;
    }
    // The end must be a corner: a third patch there.
    let e0 = chain[at(0)].1;
    let pair = [
        patches.patch_of[edges[e0].near],
        patches.patch_of[edges[e0].far],
    ];
    let w = chain[at(0)].0;
    let third: BTreeSet<usize> = facets_at[w]
        .iter()
        .map(|&b| patches.patch_of[b])
        .filter(|p| !pair.contains(p))
        .collect();
    if third.is_empty() {
        return None;
    }
    // The run's edges: between chain positions at(0) and at(k).
    let (lo, hi) = if from_end {
        (at(k), at(0))
    } else {
        (at(0), at(k))
    };
    let run_edges: Vec<usize> = (lo..hi).map(|j| chain[j].1).collect();
    let turn = value(k);
    // Beyond the turn, towards the end.
    let towards = -dir;
    let mut best: Option<(f64, Vec<usize>, Axis)> = None;
    for side in pair {
        let seeds: Vec<usize> = run_edges
            .iter()
            .map(|&e| edges[e])
            .map(|e| {
                if patches.patch_of[e.near] == side {
                    e.near
                } else {
                    e.far
                }
            })
            .collect();
        let cap = grow_cap(ctx, patches, &seeds, side, c, turn, towards);
        let Some(label) = third_label(ctx, labels, patches, &cap, &third) else {
            continue;
        };
        let fit_new: f64 = cap
            .iter()
            .map(|&b| ctx.areas[b] * ctx.normals[b].dot(&label.vector()))
            .sum();
        let fit_old: f64 = cap
            .iter()
            .map(|&b| ctx.areas[b] * ctx.normals[b].dot(&labels[b].vector()))
            .sum();
        if fit_new <= 0.0 {
            continue;
        }
        let loss = fit_old - fit_new;
        if best.as_ref().is_none_or(|(l, ..)| loss < *l) {
            best = Some((loss, cap, label));
        }
    }
    best.map(|(_, cap, label)| (cap, label))
}

/// Facets of patch `side`, in the seeds' chart, within [`CAP_RINGS`] of the
/// seeds, with every corner at or beyond `turn` along `towards * c`.
fn grow_cap(
    ctx: &Context,
    patches: &Patches,
    seeds: &[usize],
    side: usize,
    c: usize,
    turn: f64,
    towards: f64,
) -> Vec<usize> {
    let tolerance = 1e-9 * ctx.mean_edge;
    let beyond = |b: usize| {
        ctx.corners[b]
            .iter()
            .all(|&cv| towards * (ctx.map[cv][c] - turn) >= -tolerance)
    };
    // Neighbouring run edges share facets: each seed once.
    let mut seen: BTreeSet<usize> = seeds.iter().copied().collect();
    let mut queue: VecDeque<(usize, usize)> = seen.iter().map(|&b| (b, 0)).collect();
    let mut out = Vec::new();
    while let Some((b, ring)) = queue.pop_front() {
        out.push(b);
        if ring >= CAP_RINGS {
            continue;
        }
        for n in &ctx.graph.neighbors[b] {
            let f = n.facet;
            if n.rotation == CubeRotation::IDENTITY
                && patches.patch_of[f] == side
                && beyond(f)
                && seen.insert(f)
            {
                queue.push_back((f, ring + 1));
            }
        }
    }
    out.sort_unstable();
    out
}

/// The label of a patch of `third` next to `cap`, in the cap's frame.
fn third_label(
    ctx: &Context,
    labels: &[Axis],
    patches: &Patches,
    cap: &[usize],
    third: &BTreeSet<usize>,
) -> Option<Axis> {
    cap.iter().find_map(|&b| {
        ctx.graph.neighbors[b]
            .iter()
            .find(|n| third.contains(&patches.patch_of[n.facet]))
            .map(|n| n.rotation.inverse().apply(labels[n.facet]))
    })
}
