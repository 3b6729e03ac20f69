//! Turning points of patch borders (Gregson et al. 2011): the border between
//! patches labelled `a` and `b` becomes a polycube edge along the third axis
//! `c`, so the c coordinate must be monotone along it. Where it has a
//! prominent extremum, the cap of both patches beyond half the prominence is
//! relabelled `+c` (at a maximum) or `-c` (at a minimum), unless the cap
//! would take more than a quarter of either patch.

use std::collections::{BTreeMap, VecDeque};

use polycube_pipeline::{Axis, CubeRotation};

use super::Context;
use crate::patches::Patches;

/// One border edge: the facet on the lower-numbered patch's side, the facet
/// across, and the edge's mesh vertices.
#[derive(Debug, Clone, Copy)]
pub(super) struct BorderEdge {
    pub(super) near: usize,
    pub(super) far: usize,
    pub(super) ends: [usize; 2],
    pub(super) dimension: usize,
}

/// The border edges between each pair of patches (lower-numbered first)
/// whose labels lie along different axes, within one chart.
pub(super) fn borders(
    ctx: &Context,
    patches: &Patches,
    labels: &[Axis],
) -> BTreeMap<(usize, usize), Vec<BorderEdge>> {
    let conn = ctx.mesh.conn();
    let mut borders: BTreeMap<(usize, usize), Vec<BorderEdge>> = BTreeMap::new();
    for b in 0..labels.len() {
        for n in &ctx.graph.neighbors[b] {
            let (pb, pn) = (patches.patch_of[b], patches.patch_of[n.facet]);
            if pb >= pn || n.rotation != CubeRotation::IDENTITY {
                continue;
            }
            let (la, lb) = (labels[b].dimension(), labels[n.facet].dimension());
            if la == lb {
                continue;
            }
            borders.entry((pb, pn)).or_default().push(BorderEdge {
                near: b,
                far: n.facet,
                ends: conn.edges[n.edge],
                dimension: 3 - la - lb,
            });
        }
    }
    borders
}

/// Turning points less prominent than this, in mean edge lengths, are
/// left: jagged borders of rounding have them everywhere.
pub(super) const PROMINENCE: f64 = 2.0;

/// Resolves prominent turning points; returns (turning points, facets moved).
pub(super) fn turning_points(
    ctx: &Context,
    patches: &Patches,
    labels: &mut [Axis],
) -> (usize, usize) {
    let borders = borders(ctx, patches, labels);
    let threshold = PROMINENCE * ctx.mean_edge;
    let mut changed = vec![false; labels.len()];
    let (mut turns, mut moved) = (0, 0);
    for edges in borders.values() {
        for chain in chains(ctx, edges) {
            let c = edges[chain[0].1].dimension;
            let values: Vec<f64> = chain
                .iter()
                .map(|&(v, e)| ctx.map[ctx.corner_of(edges[e].near, v)][c])
                .collect();
            for (i, prominence, sign) in extrema(&values) {
                if prominence <= threshold {
                    continue;
                }
                let e = chain[i].1;
                let seeds = [edges[e].near, edges[e].far];
                let cap = cap_facets(ctx, patches, &seeds, c, values[i], sign, 0.5 * prominence);
                if cap.iter().any(|&b| changed[b]) {
                    continue;
                }
                // A cap that takes a large part of a patch is not a local
                // fix of a jagged border but a new face in the middle of
                // one: it would change the polycube, not clean it.
                let too_large = seeds.iter().any(|&s| {
                    let p = patches.patch_of[s];
                    let inside = cap.iter().filter(|&&b| patches.patch_of[b] == p).count();
                    4 * inside > patches.facets[p].len()
                });
                if too_large {
                    continue;
                }
                let target = Axis::along(c, sign > 0.0);
                turns += 1;
                for b in cap {
                    changed[b] = true;
                    if labels[b] != target {
                        labels[b] = target;
                        moved += 1;
                    }
                }
            }
        }
    }
    (turns, moved)
}

/// Splits border edges into vertex chains `(vertex, edge giving its frame)`,
/// cut where the border branches or the chart changes.
pub(super) fn chains(ctx: &Context, edges: &[BorderEdge]) -> Vec<Vec<(usize, usize)>> {
    let mut at: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (i, e) in edges.iter().enumerate() {
        for v in e.ends {
            at.entry(v).or_default().push(i);
        }
    }
    // Two edges continue each other at v when v has exactly those two and
    // both see v as the same chart vertex.
    let next = |v: usize, from: usize| -> Option<usize> {
        let list = &at[&v];
        if list.len() != 2 {
            return None;
        }
        let other = if list[0] == from { list[1] } else { list[0] };
        (ctx.corner_of(edges[other].near, v) == ctx.corner_of(edges[from].near, v)).then_some(other)
    };
    let mut used = vec![false; edges.len()];
    let mut out = Vec::new();
    let starts: Vec<usize> = (0..edges.len())
        .filter(|&i| edges[i].ends.iter().any(|&v| next(v, i).is_none()))
        .chain(0..edges.len())
        .collect();
    for s in starts {
        if used[s] {
            continue;
        }
        let e0 = edges[s];
        let mut v = if next(e0.ends[0], s).is_none() {
            e0.ends[0]
        } else {
            e0.ends[1]
        };
        let mut e = s;
        let mut chain = Vec::new();
        loop {
            used[e] = true;
            chain.push((v, e));
            let w = if edges[e].ends[0] == v {
                edges[e].ends[1]
            } else {
                edges[e].ends[0]
            };
            match next(w, e) {
                Some(n) if !used[n] => {
                    v = w;
                    e = n;
                }
                _ => {
                    chain.push((w, e));
                    break;
                }
            }
        }
        out.push(chain);
    }
    out
}

/// Interior extrema of `x`: `(index, prominence, +1 for a maximum / -1 for a minimum)`.
fn extrema(x: &[f64]) -> Vec<(usize, f64, f64)> {
    let mut out = Vec::new();
    for i in 1..x.len().saturating_sub(1) {
        for sign in [1.0, -1.0] {
            let y = |j: usize| sign * x[j];
            if !(y(i) > y(i - 1) && y(i) >= y(i + 1)) {
                continue;
            }
            let drop = |range: &mut dyn Iterator<Item = usize>| {
                let mut lowest = y(i);
                for j in range {
                    if y(j) > y(i) {
                        break;
                    }
                    lowest = lowest.min(y(j));
                }
                y(i) - lowest
            };
            let prominence = drop(&mut (0..i).rev()).min(drop(&mut (i + 1..x.len())));
            out.push((i, prominence, sign));
        }
    }
    out
}

/// Facets of the two patches around `seeds`, in the same chart, all of whose
/// vertices lie beyond `depth` below the extremum `top` along `sign * c`.
fn cap_facets(
    ctx: &Context,
    patches: &Patches,
    seeds: &[usize; 2],
    c: usize,
    top: f64,
    sign: f64,
    depth: f64,
) -> Vec<usize> {
    let allowed = [patches.patch_of[seeds[0]], patches.patch_of[seeds[1]]];
    let inside = |b: usize| {
        ctx.corners[b]
            .iter()
            .all(|&cv| sign * (ctx.map[cv][c] - top) > -depth)
    };
    let mut seen = vec![false; ctx.corners.len()];
    let mut out = Vec::new();
    let mut queue: VecDeque<usize> = seeds.iter().copied().filter(|&b| inside(b)).collect();
    for &b in &queue {
        seen[b] = true;
    }
    while let Some(b) = queue.pop_front() {
        out.push(b);
        for n in &ctx.graph.neighbors[b] {
            let f = n.facet;
            if !seen[f]
                && n.rotation == CubeRotation::IDENTITY
                && allowed.contains(&patches.patch_of[f])
                && inside(f)
            {
                seen[f] = true;
                queue.push_back(f);
            }
        }
    }
    out
}
