//! Which planes must stay apart under quantization, so no part collapses
//! (beyond the paper: Sec. 10, "Robust Quantization").
//!
//! Criterion. Every patch N lies in a plane; its polycube edges lie on the
//! planes of its neighbours (or on eq. 8 edge lines), which are *walls* of
//! N along the two axes of N's plane. Two walls of N along the same axis k
//! *face each other across N* when a segment along k inside N joins them:
//! N then has a strip of width `|w_B - w_A|` between them, and quantizing
//! `w_A = w_B` would squash that strip to nothing (a rail or a leg losing
//! its thickness, a step its tread). For every facing pair we require
//! `w_B - w_A >= 1` in the stage II order. Every part of the solid is
//! bounded by such strips (a leg's thickness along x is the width of its
//! y-faces between its two x-faces), so every part keeps at least one layer
//! of hexes; and since each constraint holds strictly at stage II's
//! solution, the set is always satisfiable (scale that solution up).
//!
//! Facing is decided per wall edge of N in stage II's map: the walls on the
//! inner side of the edge, facing back, whose extent across k overlaps the
//! edge's, taken nearest first until the edge's extent is covered. It
//! does not check that N covers the whole segment (a notch or a hole in N
//! between them), which can only add pairs stage II already has in order
//! (harmless: they hold at its solution). N is taken per piece the cut
//! leaves connected, since coordinates jump across the cut; a strip the cut
//! crosses has its walls in two pieces and is missed (the other faces of
//! the same part usually constrain it).
//!
//! Faces on different boundary components (a void and the outer surface)
//! face each other through the solid with no patch between them; those
//! pairs are found by their extents instead (see `across_voids`).
//!
//! Walls are affine expressions over the reduced variables (a plane
//! variable, or one plus translations when the wall is seen across the
//! cut), read from the elimination's expression of a chart coordinate.

use std::collections::{BTreeMap, HashMap};

use polycube_mesh::{TetMesh, Vec3};
use polycube_pipeline::{Axis, Cut};

use crate::aligned_problem::AlignedProblem;

/// `sum coefficient * variable >= 1` (grid units): two facing walls one unit apart.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderConstraint {
    /// `(variable, coefficient)`, sorted by variable.
    pub terms: Vec<(usize, f64)>,
    /// The patch across which the walls face.
    pub patch: usize,
    /// The axis (chart frame) along which they face.
    pub dimension: usize,
}

/// The order constraints of a problem.
#[derive(Debug, Clone, Default)]
pub struct OrderConstraints {
    /// The constraints.
    pub constraints: Vec<OrderConstraint>,
    /// Distinct walls found (expression per patch piece and axis).
    pub walls: usize,
    /// Variables appearing in some wall.
    pub wall_variables: Vec<usize>,
}

/// One border edge of a patch piece that lies on a wall.
#[derive(Debug, Clone, Copy)]
struct WallEdge {
    expression: usize,
    /// Wall coordinate at stage II.
    value: f64,
    /// Extent across the wall's axis (along the other in-plane axis).
    lo: f64,
    hi: f64,
    /// +1 when the patch lies on the side of larger coordinates.
    inward: f64,
}

fn chart_vertex(mesh: &TetMesh, cut: &Cut, t: usize, v: usize) -> usize {
    cut.chart.corner(mesh.tets(), t, v)
}

/// The distinct plane expressions walls lie on (in reduced variables,
/// free coordinates excluded), each with an id.
#[derive(Default)]
struct Expressions {
    ids: HashMap<Vec<(usize, u64)>, usize>,
    terms: Vec<Vec<(usize, f64)>>,
}

impl Expressions {
    /// The id of `e` (over the solve's unknowns, the first `locals` of them
    /// free coordinates, which `e` must not use), added when new.
    fn intern(&mut self, e: &[(usize, f64)], locals: usize) -> usize {
        let key: Vec<(usize, u64)> = e.iter().map(|&(i, a)| (i - locals, a.to_bits())).collect();
        let next = self.terms.len();
        let id = *self.ids.entry(key).or_insert(next);
        if id == next {
            self.terms
                .push(e.iter().map(|&(i, a)| (i - locals, a)).collect());
        }
        id
    }
}

/// Ordered pairs `(low, high)` of expression ids that must stay one unit
/// apart, each with the patch and dimension it was found at.
type Pairs = BTreeMap<(usize, usize), (usize, usize)>;

fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// A patch as a face for [`across_voids`]: its boundary component, axis,
/// plane expression and value, and extent (stage II).
#[derive(Debug, Clone, Copy)]
struct Face {
    component: usize,
    axis: Axis,
    expression: usize,
    value: f64,
    lo: [f64; 3],
    hi: [f64; 3],
}

/// Pairs facing each other through the solid between two boundary
/// components (a void's faces and the outer faces around it): no patch
/// spans between them, so the walls above cannot see them. A face of one
/// component and an opposite face of another along the same axis face each
/// other when the solid lies between them and their extents across the axis
/// overlap; requiring them one unit apart keeps the shell around a void.
/// Only without a cut, where every patch is in the one chart frame.
fn across_voids(
    problem: &AlignedProblem,
    mesh: &TetMesh,
    cut: &Cut,
    tol: f64,
    expressions: &mut Expressions,
    pairs: &mut Pairs,
) {
    let conn = mesh.conn();
    let nb = conn.boundary.len();
    let mut parent: Vec<usize> = (0..nb).collect();
    for b in 0..nb {
        for n in &problem.graph.neighbors[b] {
            let (ra, rb) = (find(&mut parent, b), find(&mut parent, n.facet));
            parent[ra] = rb;
        }
    }
    let locals = problem.system.free_coordinates();
    let np = problem.patches.count();
    let mut faces: Vec<Option<Face>> = vec![None; np];
    for (b, facet) in conn.boundary.iter().enumerate() {
        let p = problem.patches.patch_of[b];
        let cs = facet
            .vertices
            .map(|v| chart_vertex(mesh, cut, facet.tet, v));
        if faces[p].is_none() {
            let axis = problem.labels[b];
            let (c, e) = problem.system.slot_expression(cs[0], axis.dimension());
            if c != 0.0 || e.is_empty() || e.iter().any(|t| t.0 < locals) {
                continue;
            }
            let id = expressions.intern(&e, locals);
            faces[p] = Some(Face {
                component: find(&mut parent, b),
                axis,
                expression: id,
                value: problem.map[cs[0]][axis.dimension()],
                lo: [f64::MAX; 3],
                hi: [f64::MIN; 3],
            });
        }
        if let Some(face) = faces[p].as_mut() {
            for c in cs {
                for k in 0..3 {
                    face.lo[k] = face.lo[k].min(problem.map[c][k]);
                    face.hi[k] = face.hi[k].max(problem.map[c][k]);
                }
            }
        }
    }
    let faces: Vec<(usize, Face)> = faces
        .into_iter()
        .enumerate()
        .filter_map(|(p, f)| f.map(|f| (p, f)))
        .collect();
    for (p, fp) in &faces {
        for (_, fq) in &faces {
            let k = fp.axis.dimension();
            if fp.component == fq.component
                || fq.axis != fp.axis.opposite()
                || fp.expression == fq.expression
            {
                continue;
            }
            // The solid lies behind P (against its outward normal), and Q
            // faces back at it from there.
            if (fp.value - fq.value) * fp.axis.sign() <= tol {
                continue;
            }
            let overlap = (0..3)
                .filter(|&m| m != k)
                .all(|m| fp.hi[m].min(fq.hi[m]) - fp.lo[m].max(fq.lo[m]) > tol);
            if overlap {
                let (low, high) = if fp.axis.sign() > 0.0 {
                    (fq.expression, fp.expression)
                } else {
                    (fp.expression, fq.expression)
                };
                pairs.entry((low, high)).or_insert((*p, k));
            }
        }
    }
}

/// Polycube edges keep their length: along an edge between patches of axes
/// `d` and `e`, only the ends have their coordinate along the third axis
/// `k` fixed, by the planes of the patches that end the edge there. Two
/// ends at different stage II values must stay one unit apart, or the edge
/// shrinks to a point and the tets along it flatten. Faces facing across a
/// patch usually imply this, but not where the facing test misses a pair
/// (a patch too small or too notched to see both walls).
fn edge_lengths(
    problem: &AlignedProblem,
    mesh: &TetMesh,
    cut: &Cut,
    tol: f64,
    expressions: &mut Expressions,
    pairs: &mut Pairs,
) {
    let conn = mesh.conn();
    let system = &problem.system;
    let locals = system.free_coordinates();
    let patch_of = &problem.patches.patch_of;
    // Chart vertices joined along border edges of one (patch, patch, axis).
    let mut node: HashMap<(usize, usize, usize, usize), usize> = HashMap::new();
    let mut parent: Vec<usize> = Vec::new();
    let mut members: Vec<(usize, usize, usize)> = Vec::new();
    let mut id = |key: (usize, usize, usize, usize), parent: &mut Vec<usize>| {
        *node.entry(key).or_insert_with(|| {
            parent.push(parent.len());
            members.push((key.2, key.3, key.0));
            parent.len() - 1
        })
    };
    let mut joins = Vec::new();
    for (b, facet) in conn.boundary.iter().enumerate() {
        let d = problem.labels[b].dimension();
        for n in &problem.graph.neighbors[b] {
            let across = n.rotation.inverse().apply(problem.labels[n.facet]);
            let e = across.dimension();
            if e == d {
                continue;
            }
            let k = 3 - d - e;
            let (p, q) = (
                patch_of[b].min(patch_of[n.facet]),
                patch_of[b].max(patch_of[n.facet]),
            );
            let [u, v] = conn.edges[n.edge];
            let (cu, cv) = (
                chart_vertex(mesh, cut, facet.tet, u),
                chart_vertex(mesh, cut, facet.tet, v),
            );
            let a = id((p, q, k, cu), &mut parent);
            let c = id((p, q, k, cv), &mut parent);
            joins.push((a, c));
        }
    }
    for (a, c) in joins {
        let (ra, rc) = (find(&mut parent, a), find(&mut parent, c));
        parent[ra] = rc;
    }
    // Per chain: the distinct plane expressions of its ends, with values.
    let mut ends: BTreeMap<usize, Vec<(f64, usize, usize)>> = BTreeMap::new();
    for i in 0..members.len() {
        let (k, cv, patch) = members[i];
        let (c0, e) = system.slot_expression(cv, k);
        if c0 != 0.0 || e.is_empty() || e.iter().any(|t| t.0 < locals) {
            continue;
        }
        let expression = expressions.intern(&e, locals);
        let root = find(&mut parent, i);
        ends.entry(root)
            .or_default()
            .push((problem.map[cv][k], expression, patch * 3 + k));
    }
    for list in ends.values_mut() {
        list.sort_by(|x, y| x.0.total_cmp(&y.0));
        list.dedup_by_key(|x| x.1);
        for w in list.windows(2) {
            let (lo, hi) = (w[0], w[1]);
            if hi.0 - lo.0 > tol && lo.1 != hi.1 {
                pairs.entry((lo.1, hi.1)).or_insert((lo.2 / 3, lo.2 % 3));
            }
        }
    }
}

/// The tolerance of every comparison of positions: 1e-9 of the stage II map's
/// bounding-box diagonal.
fn tolerance(map: &[Vec3]) -> f64 {
    let (lo, hi) = map
        .iter()
        .fold(([f64::MAX; 3], [f64::MIN; 3]), |(mut l, mut h), p| {
            for k in 0..3 {
                l[k] = l[k].min(p[k]);
                h[k] = h[k].max(p[k]);
            }
            (l, h)
        });
    let diagonal = (0..3)
        .map(|k| (hi[k] - lo[k]).max(0.0).powi(2))
        .sum::<f64>()
        .sqrt();
    1e-9 * diagonal.max(f64::MIN_POSITIVE)
}

/// Pieces: facets of one patch joined across edges where both sides use
/// the same chart vertices (no cut between them), as a union-find forest
/// over boundary facets.
fn patch_pieces(problem: &AlignedProblem, mesh: &TetMesh, cut: &Cut) -> Vec<usize> {
    let conn = mesh.conn();
    let patch_of = &problem.patches.patch_of;
    let nb = conn.boundary.len();
    let mut parent: Vec<usize> = (0..nb).collect();
    for (b, facet) in conn.boundary.iter().enumerate() {
        for n in &problem.graph.neighbors[b] {
            if patch_of[n.facet] != patch_of[b] {
                continue;
            }
            let [u, v] = conn.edges[n.edge];
            let other = conn.boundary[n.facet].tet;
            if chart_vertex(mesh, cut, facet.tet, u) == chart_vertex(mesh, cut, other, u)
                && chart_vertex(mesh, cut, facet.tet, v) == chart_vertex(mesh, cut, other, v)
            {
                let (ra, rb) = (find(&mut parent, b), find(&mut parent, n.facet));
                parent[ra] = rb;
            }
        }
    }
    parent
}

/// The walls: per (patch, piece, dimension), the polycube edges bounding
/// the piece where a wall along that dimension meets it, each with its
/// plane expression, value, extent and which way the piece lies.
fn wall_edges(
    problem: &AlignedProblem,
    mesh: &TetMesh,
    cut: &Cut,
    tol: f64,
    pieces: &mut [usize],
    expressions: &mut Expressions,
) -> BTreeMap<(usize, usize, usize), Vec<WallEdge>> {
    let conn = mesh.conn();
    let system = &problem.system;
    let locals = system.free_coordinates();
    let map = &problem.map;
    let patch_of = &problem.patches.patch_of;
    let mut groups: BTreeMap<(usize, usize, usize), Vec<WallEdge>> = BTreeMap::new();
    for (b, facet) in conn.boundary.iter().enumerate() {
        let d = problem.labels[b].dimension();
        let piece = find(pieces, b);
        for n in &problem.graph.neighbors[b] {
            // A polycube edge: the neighbour's label, seen from this facet's
            // frame, differs. (Comparing patches would miss the edges of a
            // patch that a rotating transition wraps onto itself, as the
            // knot's four sides are one patch.)
            if n.rotation.inverse().apply(problem.labels[n.facet]) == problem.labels[b] {
                continue;
            }
            let [u, v] = conn.edges[n.edge];
            let Some(&w) = facet.vertices.iter().find(|&&x| x != u && x != v) else {
                continue;
            };
            let (cu, cv, cw) = (
                chart_vertex(mesh, cut, facet.tet, u),
                chart_vertex(mesh, cut, facet.tet, v),
                chart_vertex(mesh, cut, facet.tet, w),
            );
            for k in (0..3).filter(|&k| k != d) {
                let (c0, eu) = system.slot_expression(cu, k);
                let (c1, ev) = system.slot_expression(cv, k);
                if c0 != 0.0
                    || c1 != 0.0
                    || eu.is_empty()
                    || eu != ev
                    || eu.iter().any(|e| e.0 < locals)
                {
                    continue;
                }
                let id = expressions.intern(&eu, locals);
                let value = map[cu][k];
                let inward = map[cw][k] - value;
                if inward.abs() <= tol {
                    continue;
                }
                let o = 3 - d - k;
                let (a, c) = (map[cu][o], map[cv][o]);
                groups
                    .entry((patch_of[b], piece, k))
                    .or_default()
                    .push(WallEdge {
                        expression: id,
                        value,
                        lo: a.min(c),
                        hi: a.max(c),
                        inward: inward.signum(),
                    });
            }
        }
    }
    groups
}

/// Pairs the walls of each group that face each other across the piece:
/// each wall edge with the nearest opposite ones until its extent is
/// covered. Returns the number of distinct walls.
fn facing_walls(
    groups: &BTreeMap<(usize, usize, usize), Vec<WallEdge>>,
    tol: f64,
    pairs: &mut Pairs,
) -> usize {
    let mut walls = 0;
    for (&(patch, _, k), edges) in groups {
        let mut distinct: Vec<usize> = edges.iter().map(|e| e.expression).collect();
        distinct.sort_unstable();
        distinct.dedup();
        walls += distinct.len();
        for e in edges {
            let mut candidates: Vec<(f64, &WallEdge)> = edges
                .iter()
                .filter(|f| {
                    f.expression != e.expression
                        && f.inward == -e.inward
                        && (f.value - e.value) * e.inward > tol
                        && f.hi.min(e.hi) - f.lo.max(e.lo) > tol
                })
                .map(|f| ((f.value - e.value).abs(), f))
                .collect();
            candidates.sort_by(|x, y| x.0.total_cmp(&y.0));
            let mut uncovered = vec![(e.lo, e.hi)];
            for (_, f) in candidates {
                let mut seen = false;
                let mut rest = Vec::with_capacity(uncovered.len() + 1);
                for &(a, c) in &uncovered {
                    let (x, y) = (a.max(f.lo), c.min(f.hi));
                    if y - x > tol {
                        seen = true;
                        if x - a > tol {
                            rest.push((a, x));
                        }
                        if c - y > tol {
                            rest.push((y, c));
                        }
                    } else {
                        rest.push((a, c));
                    }
                }
                uncovered = rest;
                if seen {
                    let (low, high) = if e.inward > 0.0 {
                        (e.expression, f.expression)
                    } else {
                        (f.expression, e.expression)
                    };
                    pairs.entry((low, high)).or_insert((patch, k));
                }
                if uncovered.is_empty() {
                    break;
                }
            }
        }
    }
    walls
}

/// The constraint `high - low >= 1` of each pair, in reduced variables
/// (pairs whose difference cancels dropped).
fn constraints_of(pairs: &Pairs, expressions: &Expressions) -> Vec<OrderConstraint> {
    let mut constraints = Vec::with_capacity(pairs.len());
    for (&(low, high), &(patch, dimension)) in pairs {
        let mut terms: BTreeMap<usize, f64> = BTreeMap::new();
        for &(j, a) in &expressions.terms[high] {
            *terms.entry(j).or_default() += a;
        }
        for &(j, a) in &expressions.terms[low] {
            *terms.entry(j).or_default() -= a;
        }
        let terms: Vec<(usize, f64)> = terms.into_iter().filter(|t| t.1 != 0.0).collect();
        if !terms.is_empty() {
            constraints.push(OrderConstraint {
                terms,
                patch,
                dimension,
            });
        }
    }
    constraints
}

/// The facing-wall constraints of `problem` (see the module comment).
pub fn order_constraints(problem: &AlignedProblem, mesh: &TetMesh, cut: &Cut) -> OrderConstraints {
    let tol = tolerance(&problem.map);
    let mut pieces = patch_pieces(problem, mesh, cut);
    let mut expressions = Expressions::default();
    let groups = wall_edges(problem, mesh, cut, tol, &mut pieces, &mut expressions);
    let mut pairs = Pairs::new();
    let walls = facing_walls(&groups, tol, &mut pairs);
    edge_lengths(problem, mesh, cut, tol, &mut expressions, &mut pairs);
    if cut.cut_facets.is_empty() {
        across_voids(problem, mesh, cut, tol, &mut expressions, &mut pairs);
    }
    let constraints = constraints_of(&pairs, &expressions);
    let mut wall_variables: Vec<usize> = expressions.terms.iter().flatten().map(|t| t.0).collect();
    wall_variables.sort_unstable();
    wall_variables.dedup();
    OrderConstraints {
        constraints,
        walls,
        wall_variables,
    }
}
