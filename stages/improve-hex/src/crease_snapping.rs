//! Hex edges onto the input creases the hex boundary cuts across (Sec. 10;
//! issue 11, the Hausdorff target).
//!
//! A polycube has fewer corners than a machined part: a hexagon's six sides
//! map to a square's four, so two of its vertical edges lie inside polycube
//! faces, and so do the flanks of gear teeth. Extraction puts the hex
//! vertices on the input surface but no hex edge on such a crease, so the
//! boundary quads chamfer it by up to half an edge (nut 1.5% of the
//! diagonal). Here each crease chain (corner to corner) the hex boundary does
//! not follow gets the boundary edge path nearest to it, a shortest path in
//! a tube around the chain ([`WIDE_TUBE`] where [`TUBE`] holds none), snapped
//! onto it; the smoothing then keeps those vertices on the crease like any
//! other crease vertex.
//!
//! A path vertex is snapped only where that is safe: not where the path
//! turns inside a quad (a staircase across a diagonal crease would flatten
//! the quad there), not when it lies on another crease or a corner, not out
//! of order along the chain, and only if no hex around it drops below the
//! smaller of its scaled Jacobian before and [`SNAP_FLOOR`]. An end goes to
//! the chain's corner. The snap of a chain is kept only if it brings the
//! boundary nearer the input there: the largest distance between the quads
//! around the chain and the input (both ways) must not grow (must shrink by
//! [`WIDE_GAIN`] for a path of the wide tube, whose ends stay) and their sum
//! must shrink.
//! Otherwise the chain is left cut across, as before.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap, HashSet};

use polycube_hexex::hausdorff::{Triangle, closest_point_on_triangle};
use polycube_hexex::hex_boundary;
use polycube_mesh::quality::hex_scaled_jacobian;
use polycube_mesh::{HexMesh, Vec3};

use crate::smoothing::ON_CREASE;
use crate::surface::{Surface, SurfaceQuery};

/// How far from a chain, in local boundary edge lengths, the path may run:
/// a crease parallel to a grid line lies within half an edge of one.
pub const TUBE: f64 = 0.75;

/// The tube tried where [`TUBE`] holds no path along a chain.
pub const WIDE_TUBE: f64 = 1.0;

/// The factor by which a snap onto a path of [`WIDE_TUBE`] must bring the
/// largest distance around the chain down. On mug's handle such snaps that
/// gained less than 1% there cost the mesh 0.56 -> 0.46 in its worst hex
/// and 0.71% -> 0.87% in Hausdorff; rocker's boss rim gains 6% (Hausdorff
/// 1.17% -> 1.01%) and gear's tooth tips all of it (1.72% -> 0.74%).
pub const WIDE_GAIN: f64 = 0.95;

/// The scaled Jacobian a snap may take a hex down to (unless it was lower).
pub const SNAP_FLOOR: f64 = 0.3;

/// The scaled Jacobian the retry of [`snap_to_creases_reaching`] lets the
/// ends of its path take a hex down to: still a valid hex, which the
/// smoothing and the ascent raise again where the mesh allows (rocker's
/// web end: 0.013, then 0.358 in the written mesh).
pub const FAR_SNAP_FLOOR: f64 = 0.01;

/// Weight of the distance to the chain against the length of the path.
const CLOSENESS: f64 = 4.0;

/// What [`snap_to_creases`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CreaseSnapping {
    /// Crease chains of the input.
    pub chains: usize,
    /// Chains the hex boundary followed already.
    pub followed: usize,
    /// Chains a boundary path was snapped onto.
    pub snapped: usize,
    /// Chains left cut across: no path in the tube, no vertex safe to move,
    /// or the snap would not bring the boundary nearer the input.
    pub left: usize,
    /// Why they were left (the counts add up to `left`).
    pub left_because: LeftBecause,
    /// Of the chains left that have a path, the one the boundary around it
    /// is farthest off the input: that largest distance (two-sided, as the
    /// snap measures it) and the chain's two ends.
    pub worst_left: Option<(f64, Vec3, Vec3)>,
    /// Whether the retry of [`snap_to_creases_reaching`] snapped the worst
    /// left chain (it then still counts in `left` and `worst_left`, which
    /// describe the first pass).
    pub far_snapped: bool,
    /// Vertices moved.
    pub moved_vertices: usize,
}

/// Why chains were left cut across ([`CreaseSnapping::left`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LeftBecause {
    /// No boundary path runs along the chain, in either tube.
    pub no_path: usize,
    /// No vertex of the path off the crease may move: each turns inside a
    /// quad, lies on another crease or a corner, was moved onto another
    /// chain, would come out of order along the chain, or is an end of a
    /// path of the wide tube.
    pub no_movable_vertex: usize,
    /// Every move would take a hex below the snap's floor.
    pub unsafe_moves: usize,
    /// The moves would not bring the boundary nearer the input there.
    pub not_nearer: usize,
}

/// The closest point of the polyline `chain` to `x`: distance, arc length
/// along the chain and the point.
fn closest_on_chain(chain: &[Vec3], x: &Vec3) -> (f64, f64, Vec3) {
    let mut best = (f64::INFINITY, 0.0, chain[0]);
    let mut along = 0.0;
    for w in chain.windows(2) {
        let d = w[1] - w[0];
        let len2 = d.norm_squared();
        let t = if len2 > 0.0 {
            ((x - w[0]).dot(&d) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let p = w[0] + d * t;
        let dist = (x - p).norm();
        if dist < best.0 {
            best = (dist, along + t * len2.sqrt(), p);
        }
        along += len2.sqrt();
    }
    best
}

/// The boundary of a hex mesh as a graph: edges, the quads at each edge and
/// each boundary vertex's mean edge length.
struct BoundaryGraph {
    neighbours: HashMap<usize, Vec<usize>>,
    quads_at_edge: HashMap<(usize, usize), Vec<usize>>,
    quads_at_vertex: HashMap<usize, Vec<usize>>,
    quads: Vec<[usize; 4]>,
    length: HashMap<usize, f64>,
}

fn edge_key(a: usize, b: usize) -> (usize, usize) {
    (a.min(b), a.max(b))
}

impl BoundaryGraph {
    fn new(hex: &HexMesh) -> Self {
        let quads = hex_boundary(hex).quads;
        let mut quads_at_edge: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
        let mut quads_at_vertex: HashMap<usize, Vec<usize>> = HashMap::new();
        for (i, q) in quads.iter().enumerate() {
            for k in 0..4 {
                quads_at_vertex.entry(q[k]).or_default().push(i);
                quads_at_edge
                    .entry(edge_key(q[k], q[(k + 1) % 4]))
                    .or_default()
                    .push(i);
            }
        }
        let mut neighbours: HashMap<usize, Vec<usize>> = HashMap::new();
        let mut sum: HashMap<usize, (f64, usize)> = HashMap::new();
        let mut edges: Vec<_> = quads_at_edge.keys().copied().collect();
        edges.sort_unstable();
        for (a, b) in edges {
            let len = (hex.positions[a] - hex.positions[b]).norm();
            for (u, v) in [(a, b), (b, a)] {
                neighbours.entry(u).or_default().push(v);
                let s = sum.entry(u).or_default();
                s.0 += len;
                s.1 += 1;
            }
        }
        let length = sum
            .into_iter()
            .map(|(v, (s, n))| (v, s / n as f64))
            .collect();
        BoundaryGraph {
            neighbours,
            quads_at_edge,
            quads_at_vertex,
            quads,
            length,
        }
    }

    /// Whether some quad holds both edges `a-b` and `b-c` (the path turns in it).
    fn turns(&self, a: usize, b: usize, c: usize) -> bool {
        let (Some(first), Some(second)) = (
            self.quads_at_edge.get(&edge_key(a, b)),
            self.quads_at_edge.get(&edge_key(b, c)),
        ) else {
            return true;
        };
        first.iter().any(|q| second.contains(q))
    }
}

/// The shortest path from `from` to `to` through the vertices of `tube`
/// (vertex to its distance from the chain), each edge costing its length
/// stretched by how far its ends are from the chain.
fn path_in_tube(
    hex: &HexMesh,
    graph: &BoundaryGraph,
    tube: &HashMap<usize, f64>,
    from: usize,
    to: usize,
) -> Option<Vec<usize>> {
    let cost = |u: usize, v: usize| {
        let len = (hex.positions[u] - hex.positions[v]).norm();
        let off = tube[&u] / graph.length[&u] + tube[&v] / graph.length[&v];
        len * (1.0 + CLOSENESS * off)
    };
    let mut best: HashMap<usize, (f64, usize)> = HashMap::from([(from, (0.0, from))]);
    // Costs are not negative, so their bits sort as they do.
    let mut queue = BinaryHeap::from([Reverse((0.0f64.to_bits(), from))]);
    let mut done = HashSet::new();
    while let Some(Reverse((bits, u))) = queue.pop() {
        if !done.insert(u) {
            continue;
        }
        if u == to {
            let mut path = vec![to];
            while *path.last()? != from {
                path.push(best[path.last()?].1);
            }
            path.reverse();
            return Some(path);
        }
        for &v in &graph.neighbours[&u] {
            if !tube.contains_key(&v) || done.contains(&v) {
                continue;
            }
            let dv = f64::from_bits(bits) + cost(u, v);
            if best.get(&v).is_none_or(|b| dv < b.0) {
                best.insert(v, (dv, u));
                queue.push(Reverse((dv.to_bits(), v)));
            }
        }
    }
    None
}

/// The boundary vertices within `width` local edge lengths of `chain`
/// (each with its distance to it) and the path through them between the
/// chain's ends; `None` when they hold no such path.
fn path_along(
    hex: &HexMesh,
    graph: &BoundaryGraph,
    boundary: &[usize],
    longest: f64,
    chain: &[Vec3],
    width: f64,
) -> Option<(HashMap<usize, f64>, Vec<usize>)> {
    let (lo, hi) = chain.iter().fold(
        (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    let reach = width * longest;
    let mut tube: Vec<(usize, f64)> = boundary
        .iter()
        .filter(|&&v| {
            let x = hex.positions[v];
            (0..3).all(|i| x[i] >= lo[i] - reach && x[i] <= hi[i] + reach)
        })
        .filter_map(|&v| {
            let d = closest_on_chain(chain, &hex.positions[v]).0;
            (d <= width * graph.length[&v]).then_some((v, d))
        })
        .collect();
    tube.sort_unstable_by_key(|t| t.0);
    let from = path_end(hex, graph, &tube, &chain[0])?;
    let to = path_end(hex, graph, &tube, &chain[chain.len() - 1])?;
    let tube: HashMap<usize, f64> = tube.into_iter().collect();
    let path = (from != to)
        .then(|| path_in_tube(hex, graph, &tube, from, to))
        .flatten()?;
    Some((tube, path))
}

/// Snaps a boundary path of `hex` onto every crease chain of `surface` it
/// cuts across, where that is safe and brings the boundary nearer the input
/// there (see the module comment).
pub fn snap_to_creases(hex: &mut HexMesh, surface: &Surface) -> CreaseSnapping {
    snap(hex, surface, None)
}

/// [`snap_to_creases`], then, when the chain left cut across that the
/// boundary is farthest off ([`CreaseSnapping::worst_left`]) is off by more
/// than `beyond` (model units), that chain once more with the ends of its
/// path free to take a hex down to [`FAR_SNAP_FLOOR`]: the end of rocker's
/// web top edge is half an edge from its corner on the boss, and the move
/// there takes a hex to 0.013, which the smoothing and the ascent raise
/// again. Whether the mesh that gives is the better one is for the caller
/// to measure; [`CreaseSnapping::far_snapped`] says whether the retry moved
/// anything.
pub fn snap_to_creases_reaching(
    hex: &mut HexMesh,
    surface: &Surface,
    beyond: f64,
) -> CreaseSnapping {
    snap(hex, surface, Some(beyond))
}

fn snap(hex: &mut HexMesh, surface: &Surface, far_beyond: Option<f64>) -> CreaseSnapping {
    let mut report = CreaseSnapping {
        chains: surface.chains.len(),
        ..Default::default()
    };
    if surface.chains.is_empty() {
        return report;
    }
    let mut snapper = Snapper::new(hex, surface);
    let mut worst: Option<usize> = None;
    for (c, chain) in surface.chains.iter().enumerate() {
        match snapper.snap_chain(hex, chain, SNAP_FLOOR) {
            Outcome::Followed => report.followed += 1,
            Outcome::Snapped => report.snapped += 1,
            Outcome::Left(why, before) => {
                report.left += 1;
                let counts = &mut report.left_because;
                *match why {
                    Why::NoPath => &mut counts.no_path,
                    Why::NoMovableVertex => &mut counts.no_movable_vertex,
                    Why::UnsafeMoves => &mut counts.unsafe_moves,
                    Why::NotNearer => &mut counts.not_nearer,
                } += 1;
                if why != Why::NoPath && report.worst_left.is_none_or(|w| before > w.0) {
                    report.worst_left = Some((before, chain[0], chain[chain.len() - 1]));
                    worst = Some(c);
                }
            }
        }
    }
    if let (Some(beyond), Some(c), Some((before, ..))) = (far_beyond, worst, report.worst_left)
        && before > beyond
    {
        let chain = &surface.chains[c];
        report.far_snapped = snapper.snap_chain(hex, chain, FAR_SNAP_FLOOR) == Outcome::Snapped;
    }
    report.moved_vertices = snapper.moved.len();
    report
}

/// What became of one chain in [`Snapper::snap_chain`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Outcome {
    Followed,
    Snapped,
    /// Left cut across, why, and the largest distance around it.
    Left(Why, f64),
}

/// Why a chain was left ([`LeftBecause`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Why {
    NoPath,
    NoMovableVertex,
    UnsafeMoves,
    NotNearer,
}

/// What the snap of each chain looks up, built once per mesh, and the
/// vertices already moved onto a chain.
struct Snapper<'a> {
    graph: BoundaryGraph,
    query: SurfaceQuery<'a>,
    boundary: Vec<usize>,
    hexes_at: Vec<Vec<usize>>,
    longest: f64,
    on_crease: HashMap<usize, bool>,
    moved: HashSet<usize>,
}

impl<'a> Snapper<'a> {
    fn new(hex: &HexMesh, surface: &'a Surface) -> Self {
        let graph = BoundaryGraph::new(hex);
        let query = SurfaceQuery::new(surface);
        let mut boundary: Vec<usize> = graph.length.keys().copied().collect();
        boundary.sort_unstable();
        let mut hexes_at: Vec<Vec<usize>> = vec![Vec::new(); hex.positions.len()];
        for (h, cell) in hex.hexes.iter().enumerate() {
            for &v in cell {
                hexes_at[v].push(h);
            }
        }
        let longest = graph.length.values().fold(0.0f64, |a, &b| a.max(b));
        let mut hint = 0;
        let on_crease: HashMap<usize, bool> = boundary
            .iter()
            .map(|&v| {
                let d = query.crease_distance(&hex.positions[v], &mut hint);
                (v, d <= ON_CREASE * graph.length[&v])
            })
            .collect();
        Snapper {
            graph,
            query,
            boundary,
            hexes_at,
            longest,
            on_crease,
            moved: HashSet::new(),
        }
    }

    /// Snaps the path nearest `chain` onto it, where that is safe (no hex
    /// below the smaller of its scaled Jacobian before and [`SNAP_FLOOR`],
    /// `end_floor` for the path's ends) and brings the boundary nearer;
    /// otherwise leaves `hex` as it was.
    fn snap_chain(&mut self, hex: &mut HexMesh, chain: &[Vec3], end_floor: f64) -> Outcome {
        let graph = &self.graph;
        // A crease across the middle of a quad column, at a convex edge the
        // quads chamfer, lies about one edge length from both columns (the
        // chamfer's chord is shorter than the surface path): the wider tube
        // finds it (gear's tooth tips), only where the narrow one did not.
        let Some((width, tube, path)) = [TUBE, WIDE_TUBE].into_iter().find_map(|width| {
            path_along(hex, graph, &self.boundary, self.longest, chain, width)
                .map(|(t, p)| (width, t, p))
        }) else {
            return Outcome::Left(Why::NoPath, 0.0);
        };
        if path.iter().all(|v| tube[v] <= ON_CREASE * graph.length[v]) {
            return Outcome::Followed;
        }
        let query = &self.query;
        let mut targets = snapped_positions(
            hex,
            graph,
            query,
            &self.on_crease,
            &self.moved,
            chain,
            &path,
        );
        let ends = [path[0], path[path.len() - 1]];
        // The ends of a wide path are an edge length from the chain's
        // corners, and sliding them there along the other creases chamfers
        // those (nut at 57K tets: 1.03% -> 1.19%): they stay.
        if width > TUBE {
            targets.retain(|(v, _)| !ends.contains(v));
        }
        let mut nearby: Vec<usize> = tube
            .keys()
            .flat_map(|v| graph.quads_at_vertex[v].iter().copied())
            .collect();
        nearby.sort_unstable();
        nearby.dedup();
        let before = local_distance(hex, &graph.quads, &nearby, chain, query);
        let mut snapped = Vec::new();
        let movable = !targets.is_empty();
        for (v, x) in targets {
            let floor = if ends.contains(&v) {
                end_floor
            } else {
                SNAP_FLOOR
            };
            if safe_move(hex, &self.hexes_at, v, x, floor) {
                snapped.push((v, hex.positions[v]));
                hex.positions[v] = x;
            }
        }
        let after = local_distance(hex, &graph.quads, &nearby, chain, query);
        // A path of the wide tube moves vertices up to an edge length and
        // fixes them on the crease, which holds padding and smoothing back
        // there; it pays only where the boundary comes markedly nearer.
        let largest = if width > TUBE {
            WIDE_GAIN * before.0
        } else {
            before.0
        };
        if !snapped.is_empty() && after.0 <= largest && after.1 < before.1 {
            self.moved.extend(snapped.iter().map(|s| s.0));
            return Outcome::Snapped;
        }
        let why = match (movable, snapped.is_empty()) {
            (false, _) => Why::NoMovableVertex,
            (true, true) => Why::UnsafeMoves,
            (true, false) => Why::NotNearer,
        };
        for (v, x) in snapped {
            hex.positions[v] = x;
        }
        Outcome::Left(why, before.0)
    }
}

/// The vertex of `tube` a path to the chain's end `p` starts from: the
/// nearest that is on the chain already, if one is within its edge length
/// of `p` (so a path does not leave a crease it follows for the last step),
/// else the nearest.
fn path_end(
    hex: &HexMesh,
    graph: &BoundaryGraph,
    tube: &[(usize, f64)],
    p: &Vec3,
) -> Option<usize> {
    let distance = |v: usize| (hex.positions[v] - p).norm();
    let nearest = |on_chain: bool| {
        tube.iter()
            .filter(|(v, d)| !on_chain || *d <= ON_CREASE * graph.length[v])
            .map(|t| t.0)
            .min_by(|&a, &b| distance(a).total_cmp(&distance(b)))
    };
    nearest(true)
        .filter(|&v| distance(v) <= graph.length[&v])
        .or_else(|| nearest(false))
}

/// Points along `chain`: its vertices and the midpoints of its segments.
fn chain_samples(chain: &[Vec3]) -> impl Iterator<Item = Vec3> + '_ {
    chain
        .iter()
        .copied()
        .chain(chain.windows(2).map(|w| (w[0] + w[1]) / 2.0))
}

/// The two-sided distance between the boundary quads `nearby` and the input
/// around `chain`, its largest and its sum over the samples: the chain
/// samples' distances to those quads, and the distances of a 3 x 3 lattice
/// on each quad to the input surface.
fn local_distance(
    hex: &HexMesh,
    quads: &[[usize; 4]],
    nearby: &[usize],
    chain: &[Vec3],
    query: &SurfaceQuery,
) -> (f64, f64) {
    let triangles: Vec<Triangle> = nearby
        .iter()
        .flat_map(|&q| {
            let [a, b, c, d] = quads[q].map(|v| hex.positions[v]);
            [[a, b, c], [a, c, d]]
        })
        .collect();
    let (mut max, mut sum) = (0.0f64, 0.0);
    let mut add = |d: f64| {
        max = max.max(d);
        sum += d;
    };
    for x in chain_samples(chain) {
        add(triangles
            .iter()
            .map(|t| (closest_point_on_triangle(&x, t) - x).norm())
            .fold(f64::INFINITY, f64::min));
    }
    let mut hint = 0;
    for &q in nearby {
        let [a, b, c, d] = quads[q].map(|v| hex.positions[v]);
        for (u, w) in [0.0, 0.5, 1.0]
            .into_iter()
            .flat_map(|u| [0.0, 0.5, 1.0].map(|w| (u, w)))
        {
            let x = a * ((1.0 - u) * (1.0 - w))
                + b * (u * (1.0 - w))
                + c * (u * w)
                + d * ((1.0 - u) * w);
            add(query.distance(&x, &mut hint));
        }
    }
    (max, sum)
}

/// Where the vertices of `path` go on `chain`: the closest point, the ends
/// to the chain's ends. A vertex is left out where the path turns in a quad
/// (snapping it would flatten the quad), when it lies on another crease
/// inside the path, or on a corner, or was moved onto another chain, and
/// when its place would not come after the previous one's along the chain.
fn snapped_positions(
    hex: &HexMesh,
    graph: &BoundaryGraph,
    query: &SurfaceQuery,
    on_crease: &HashMap<usize, bool>,
    moved: &HashSet<usize>,
    chain: &[Vec3],
    path: &[usize],
) -> Vec<(usize, Vec3)> {
    let mut hint = 0;
    let mut targets = Vec::with_capacity(path.len());
    let mut last_along = f64::NEG_INFINITY;
    for (i, &v) in path.iter().enumerate() {
        let x = hex.positions[v];
        let h = graph.length[&v];
        let (d, along, p) = closest_on_chain(chain, &x);
        let end = i == 0 || i + 1 == path.len();
        if d <= ON_CREASE * h {
            last_along = last_along.max(along);
            continue;
        }
        let turn = !end && graph.turns(path[i - 1], v, path[i + 1]);
        // At the ends a vertex on another crease may slide along it to the
        // chain's corner; inside the path it belongs to that crease.
        let elsewhere =
            on_crease[&v] && (!end || query.corner_distance(&x, &mut hint) <= ON_CREASE * h);
        if turn || elsewhere || moved.contains(&v) {
            continue;
        }
        // An end goes to the chain's end when that is a corner; the end
        // of half a closed loop is no place in particular.
        let mut corner = |p: &Vec3| query.corner_distance(p, &mut hint) <= ON_CREASE * h;
        let (along, p) = match (i, end) {
            (0, _) if corner(&chain[0]) => (0.0, chain[0]),
            (_, true) if i > 0 && corner(&chain[chain.len() - 1]) => {
                (f64::INFINITY, chain[chain.len() - 1])
            }
            _ => (along, p),
        };
        if along <= last_along {
            continue;
        }
        last_along = along;
        targets.push((v, p));
    }
    targets
}

/// Whether moving vertex `v` to `x` leaves every hex around it at or above
/// the smaller of its scaled Jacobian before and `floor`.
fn safe_move(hex: &HexMesh, hexes_at: &[Vec<usize>], v: usize, x: Vec3, floor: f64) -> bool {
    hexes_at[v].iter().all(|&h| {
        let cell = hex.hexes[h];
        let before = hex_scaled_jacobian(&cell.map(|u| hex.positions[u]));
        let after = hex_scaled_jacobian(&cell.map(|u| if u == v { x } else { hex.positions[u] }));
        after >= before.min(floor)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::DEFAULT_FEATURE_ANGLE;
    use crate::test_meshes::{grid, min_sj, surface_of};

    /// A 4 x 4 x 2 block of unit cubes, `depth` deep in y, under the roof
    /// `height(x)` whose ridge runs along y at x = `ridge`, and the input
    /// surface of that solid.
    fn block_under(height: fn(f64) -> f64, ridge: f64, depth: f64) -> (HexMesh, Surface) {
        let mut hex = grid([4, 4, 2], 1.0);
        for p in &mut hex.positions {
            p.y *= depth / 4.0;
            p.z *= height(p.x) / 2.0;
        }
        let (z0, top, z4) = (height(0.0), height(ridge), height(4.0));
        let positions = [
            [0.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [4.0, depth, 0.0],
            [0.0, depth, 0.0],
            [0.0, 0.0, z0],
            [ridge, 0.0, top],
            [4.0, 0.0, z4],
            [0.0, depth, z0],
            [ridge, depth, top],
            [4.0, depth, z4],
        ]
        .map(|[x, y, z]| Vec3::new(x, y, z));
        let triangles = [
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 8],
            [4, 8, 7],
            [5, 6, 9],
            [5, 9, 8],
            [0, 1, 6],
            [0, 6, 5],
            [0, 5, 4],
            [3, 9, 2],
            [3, 8, 9],
            [3, 7, 8],
            [0, 4, 7],
            [0, 7, 3],
            [1, 2, 9],
            [1, 9, 6],
        ];
        let surface = Surface::from_indexed(&positions, &triangles, DEFAULT_FEATURE_ANGLE);
        (hex, surface)
    }

    /// The roof over a 4 x 4 block: two planes meeting at a ridge along y at
    /// x = 1.6, 44 degrees apart, so a crease between two grid columns.
    fn roof(x: f64) -> f64 {
        2.0 - 0.4 * (x - 1.6).abs()
    }

    fn roofed_block() -> (HexMesh, Surface) {
        block_under(roof, 1.6, 4.0)
    }

    #[test]
    fn a_ridge_between_two_grid_columns_gets_the_nearer_column() {
        let (mut hex, surface) = roofed_block();
        let on_ridge = |hex: &HexMesh, y: f64| {
            hex.positions
                .iter()
                .any(|p| (p - Vec3::new(1.6, y, 2.0)).norm() < 1e-12)
        };
        assert!(!on_ridge(&hex, 2.0), "the ridge is cut across at first");
        let s = snap_to_creases(&mut hex, &surface);
        assert_eq!(s.snapped, 1, "{s:?}");
        // The column at x = 2 (0.4 from the ridge, against 0.6 for x = 1),
        // its ends sliding along the gable creases to the ridge's corners.
        assert_eq!(s.moved_vertices, 5, "{s:?}");
        for y in [0.0, 1.0, 2.0, 3.0, 4.0] {
            assert!(on_ridge(&hex, y), "a hex vertex on the ridge at y = {y}");
        }
        assert!(min_sj(&hex) > SNAP_FLOOR, "{}", min_sj(&hex));
        // The ridge is not cut across any more: its midpoints lie on hex edges.
        let query = SurfaceQuery::new(&surface);
        let graph = BoundaryGraph::new(&hex);
        let all: Vec<usize> = (0..graph.quads.len()).collect();
        let ridge = [Vec3::new(1.6, 0.0, 2.0), Vec3::new(1.6, 4.0, 2.0)];
        let (largest, _) = local_distance(&hex, &graph.quads, &all, &ridge, &query);
        assert!(largest < 1e-9, "{largest}");
    }

    /// The ridge of [`ridged_block`]: planes of slope 1 either side of
    /// x = 1.5, so a right angle midway between two grid columns.
    fn ridge(x: f64) -> f64 {
        3.0 - (x - 1.5).abs()
    }

    /// A 4 x 4 x 2 block, its y edges 0.6 long, under [`ridge`]: the top
    /// quads chamfer the ridge the way a polycube face chamfers a gear
    /// tooth's tip, the ridge about one local edge length from both columns.
    fn ridged_block() -> (HexMesh, Surface) {
        block_under(ridge, 1.5, 2.4)
    }

    #[test]
    fn a_crease_across_the_middle_of_a_column_is_found_by_the_wide_tube() {
        let (mut hex, surface) = ridged_block();
        let ridge_chain = [Vec3::new(1.5, 0.0, 3.0), Vec3::new(1.5, 2.4, 3.0)];
        let graph = BoundaryGraph::new(&hex);
        let mut boundary: Vec<usize> = graph.length.keys().copied().collect();
        boundary.sort_unstable();
        let longest = graph.length.values().fold(0.0f64, |a, &b| a.max(b));
        let along = |width| path_along(&hex, &graph, &boundary, longest, &ridge_chain, width);
        assert!(along(TUBE).is_none(), "the narrow tube holds no path");
        assert!(along(WIDE_TUBE).is_some(), "the wide one does");

        let on_ridge = |hex: &HexMesh| {
            hex.positions
                .iter()
                .filter(|p| (p.x - 1.5).abs() < 1e-12 && (p.z - 3.0).abs() < 1e-12)
                .count()
        };
        assert_eq!(on_ridge(&hex), 0, "the ridge is cut across at first");
        let query = SurfaceQuery::new(&surface);
        let all: Vec<usize> = (0..graph.quads.len()).collect();
        let largest =
            |hex: &HexMesh| local_distance(hex, &graph.quads, &all, &ridge_chain, &query).0;
        let (before, cut) = (min_sj(&hex), largest(&hex));
        let ends = hex.positions.clone();
        let s = snap_to_creases(&mut hex, &surface);
        assert_eq!(s.snapped, 1, "{s:?}");
        // The inner three of the column's five; its ends, on the gables'
        // creases an edge length from the ridge's corners, stay.
        assert_eq!(on_ridge(&hex), 3, "{s:?}");
        for (p, q) in ends.iter().zip(&hex.positions) {
            if p.x == 1.0 && p.z == 2.5 && (p.y == 0.0 || p.y == 2.4) {
                assert_eq!(p, q, "an end of the path moved");
            }
        }
        assert!(
            min_sj(&hex) >= before.min(SNAP_FLOOR),
            "{} from {before}",
            min_sj(&hex)
        );
        assert!(
            largest(&hex) <= WIDE_GAIN * cut,
            "{} from {cut}",
            largest(&hex)
        );
    }

    /// The roof of [`roof`] with its ridge at x = 1.75, a quarter edge from
    /// the grid column at x = 2.
    fn near_roof(x: f64) -> f64 {
        2.0 - 0.4 * (x - 1.75).abs()
    }

    /// A roofed block only 0.24 deep, its ridge a quarter edge from the grid
    /// column at x = 2. Its y edges are 0.06 long, so moving a vertex 0.25
    /// onto the ridge or to the ridge's corner while its neighbour along y
    /// stays shears a hex below [`SNAP_FLOOR`]: the ridge and the gable's
    /// top edges either side of its corner at y = 0 are left cut across, the
    /// first of those the worst (rocker's web: a crease whose path ends
    /// half an edge from its corner). The retry takes that path's end to the
    /// corner, down to [`FAR_SNAP_FLOOR`].
    #[test]
    fn the_retry_takes_the_end_of_the_worst_left_crease_to_its_corner() {
        let (raw, surface) = block_under(near_roof, 1.75, 0.24);
        let corner = Vec3::new(1.75, 0.0, 2.0);

        let mut hex = raw.clone();
        let s = snap_to_creases(&mut hex, &surface);
        assert_eq!((s.left, s.left_because.unsafe_moves), (3, 3), "{s:?}");
        assert!(!s.far_snapped);
        assert_eq!(hex.positions, raw.positions, "a crease left moves nothing");
        let (distance, from, to) = s.worst_left.expect("a worst left crease");
        assert_eq!((from, to), (Vec3::new(0.0, 0.0, near_roof(0.0)), corner));

        // Not beyond the distance given: the same as without the retry.
        let mut hex = raw.clone();
        let near = snap_to_creases_reaching(&mut hex, &surface, distance);
        assert_eq!(near, s);
        assert_eq!(hex.positions, raw.positions);

        let mut hex = raw.clone();
        let far = snap_to_creases_reaching(&mut hex, &surface, 0.5 * distance);
        assert!(far.far_snapped, "{far:?}");
        assert_eq!(far.moved_vertices, 1, "{far:?}");
        let moved: Vec<(Vec3, Vec3)> = raw
            .positions
            .iter()
            .zip(&hex.positions)
            .filter(|(a, b)| a != b)
            .map(|(a, b)| (*a, *b))
            .collect();
        assert_eq!(moved, [(Vec3::new(2.0, 0.0, near_roof(2.0)), corner)]);
        let worst = min_sj(&hex);
        assert!((FAR_SNAP_FLOOR..SNAP_FLOOR).contains(&worst), "{worst}");
        // The first pass's figures stay as they were.
        assert_eq!((far.left, far.worst_left), (s.left, s.worst_left));
    }

    #[test]
    fn creases_the_boundary_follows_are_left_as_they_are() {
        let mut hex = grid([3, 2, 2], 1.0);
        let surface = surface_of(&hex);
        let before = hex.positions.clone();
        let s = snap_to_creases(&mut hex, &surface);
        assert_eq!((s.chains, s.followed, s.snapped), (12, 12, 0), "{s:?}");
        assert_eq!(hex.positions, before);
    }

    #[test]
    fn the_closest_point_of_a_polyline_knows_how_far_along_it_is() {
        let chain = [
            Vec3::zeros(),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(2.0, 3.0, 0.0),
        ];
        let (d, along, p) = closest_on_chain(&chain, &Vec3::new(3.0, 1.0, 0.0));
        assert_eq!((d, along, p), (1.0, 3.0, Vec3::new(2.0, 1.0, 0.0)));
    }
}
