//! Raising the worst hex (Sec. 10; issue 11): a max-min ascent on the
//! vertices of the poorest hexes, after the barrier smoothing.
//!
//! The barrier of [`crate::smoothing`] lowers a sum over every frame of the
//! mesh, so it happily trades one poor hex for many good ones, and it keeps
//! the vertices near input creases where they are. Here each vertex of a hex
//! below [`RAISE_BELOW`] is moved to raise the smallest scaled Jacobian of
//! the hexes around it (local optimisation-based smoothing of the worst
//! element, after Freitag and Plassmann 2000): the direction is the gradient
//! of a soft minimum of those scaled Jacobians, and a step is kept only if
//! the true minimum around the vertex does not fall and the soft one rises,
//! so the global minimum never drops.
//!
//! Where a vertex may go keeps the input's shape: interior vertices are
//! free; boundary vertices slide on the input surface and never come within
//! [`CREASE_GAP`] edge lengths of a crease (those already that near come no
//! nearer, as in the smoothing, which would round the crease off); a vertex
//! on a crease slides along it, never nearer a corner
//! of the input than it is (or than the same gap), and a vertex at a corner stays. So sharp edges
//! and corners stay sharp. The one exception is a polycube corner on a
//! smooth crease (a hole's circle mapped to a square): the face quad there
//! has two crease edges at nearly 180 degrees, flat whatever slides along
//! the crease, so that vertex moves freely within [`CUT_REACH`] edge lengths,
//! cutting the crease a little where that raises the worst hex. No boundary
//! vertex slides further than
//! [`BOUNDARY_REACH`] edge lengths, so the boundary cannot drift over a
//! rounded edge gentler than the feature angle. And no move leaves an edge
//! at the vertex shorter than [`SHORTEST_EDGE`] local edge lengths: the
//! scaled Jacobian cannot see an edge collapse.
//!
//! [`raise_mean`] is the same ascent on every vertex with the sum of the
//! scaled Jacobians around it as the objective (issue 11's mean target),
//! no hex below the threshold getting worse.

use polycube_hexex::hex_boundary;
use polycube_hexex::quality_report::hex_volume;
use polycube_mesh::quality::{
    HEX_CORNER_NEIGHBORS, hex_scaled_jacobian, scaled_jacobian_away_from, scaled_jacobian_moving,
};
use polycube_mesh::{HexMesh, Vec3};
use polycube_pipeline::StageError;

use crate::smoothing::{Adjacency, CREASE_GAP, ON_CREASE, corners, local_length};
use crate::surface::{Surface, SurfaceQuery};

/// Default scaled Jacobian below which a hex's vertices take part, and
/// which no move may take a hex from above to below: above it a hex is good
/// for a solver. The ascent lifts the minimum to about this value where the
/// vertices are free to move (0.60 on the sphere and the double torus;
/// 0.7 costs the sphere 0.01 of its minimum).
pub const RAISE_BELOW: f64 = 0.6;

/// Default number of rounds over the vertices of the hexes below the threshold.
pub const DEFAULT_ROUNDS: usize = 30;

/// Shortest edge, in the vertex's local edge lengths before the ascent,
/// that a move may leave at the vertex (an edge already shorter may not get
/// shorter). The scaled Jacobian sees only the directions of a corner's
/// edges, so a crease vertex sliding along the crease onto its neighbour
/// raised the worst hex while the edge between them collapsed: flange's
/// shortest edge was 0.0007 of the mean, nut's at 332 hexes 0.0003.
pub const SHORTEST_EDGE: f64 = 0.25;

/// Options of [`raise_minimum`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AscentOptions {
    /// Most rounds over the vertices of the hexes below `below`.
    pub rounds: usize,
    /// Scaled Jacobian below which a hex's vertices take part, and which no
    /// hex above it may fall below.
    pub below: f64,
    /// Whether the boundary vertices a release took off the surface move
    /// (within the depth the release reached of their feet on the
    /// surface) or stay where the release left them.
    pub move_released: bool,
}

impl Default for AscentOptions {
    fn default() -> Self {
        AscentOptions {
            rounds: DEFAULT_ROUNDS,
            below: RAISE_BELOW,
            move_released: true,
        }
    }
}

/// Sharpness of the soft minimum: with scaled Jacobians in [-1, 1], 30
/// weights a hex 0.1 above the worst by e^-3, so the direction follows
/// the worst hex and its close rivals together instead of zig-zagging between them.
const SHARPNESS: f64 = 30.0;

/// Change of a scaled Jacobian that is rounding, not a move: a hex whose
/// worst frame does not contain the vertex keeps its value to about 1e-15.
const ROUNDING: f64 = 1e-12;

/// How far, in local edge lengths, a boundary vertex may slide from where
/// the ascent found it: the surface is followed to rounding, but a vertex
/// that wandered far could carry the hex boundary over a rounded edge
/// gentler than the feature angle and cut it.
const BOUNDARY_REACH: f64 = 1.0;

/// Rise of the minimum scaled Jacobian a round must bring (or one hex fewer
/// below the threshold) to count as progress.
const PROGRESS: f64 = 1e-3;

/// Rounds without progress after which the ascent stops: on the sphere's
/// unpadded candidate the minimum stays at 0.062 from round 4 to 30 while
/// hundreds of vertices keep making small moves.
const STALL_ROUNDS: usize = 3;

/// Line-search halvings from the first step of 0.3 local edge lengths.
const HALVINGS: usize = 10;

/// What the ascent did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ascent {
    /// Rounds run.
    pub rounds: usize,
    /// Vertex moves kept.
    pub moves: usize,
    /// Boundary vertices that slid along a crease.
    pub crease_vertices: usize,
    /// Smallest scaled Jacobian before and after.
    pub min_scaled_jacobian: [f64; 2],
    /// Hexes below the threshold before and after.
    pub below: [usize; 2],
    /// Mean scaled Jacobian before and after.
    pub mean_scaled_jacobian: [f64; 2],
}

/// What an ascent raises.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Objective {
    /// The smallest scaled Jacobian around each vertex of a hex below the
    /// threshold ([`raise_minimum`]).
    WorstHex,
    /// The sum of the scaled Jacobians around every vertex, no hex below
    /// the threshold getting worse ([`raise_mean`]), the mesh's volume held
    /// as the guard says.
    Mean(Option<VolumeGuard>),
}

/// How far the mean ascent may take the mesh's volume off the input's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VolumeGuard {
    /// The input's volume.
    pub input: f64,
    /// The error (a fraction of `input`) a move may take the volume to;
    /// where the volume is off by more already, no move takes it further.
    pub slack: f64,
}

impl VolumeGuard {
    /// The volume of `hex`, the input's, and the error allowed.
    fn state(&self, hex: &HexMesh) -> (f64, f64, f64) {
        let now: f64 = (0..hex.hexes.len())
            .map(|h| hex_volume(&hex.hexes[h].map(|v| hex.positions[v])))
            .sum();
        let allowed = (now - self.input).abs().max(self.slack * self.input);
        (now, self.input, allowed)
    }
}

/// Rise of the mean scaled Jacobian below which a round of [`raise_mean`]
/// is the last: in a numpy prototype on rocker at 1974 hexes (interior
/// vertices only) the rounds' gains fell from 0.006 to 0.0001 by the
/// twelfth.
const MEAN_PROGRESS: f64 = 2e-4;

/// Where a vertex may move.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Freedom {
    Free,
    /// On the surface, at least this far from any crease.
    Surface {
        crease_guard: f64,
    },
    /// Along the creases, at least this far from any corner.
    Crease {
        corner_guard: f64,
    },
    /// Anywhere within this distance of where it was: a polycube corner
    /// on a smooth crease (see the module comment).
    Cut {
        reach: f64,
    },
    /// Released from a flat hex (off the surface): anywhere within `depth`
    /// of `foot`, its closest point on the input surface as the ascent
    /// starts, `depth` being the furthest any released vertex then is from
    /// the surface, so the hex boundary strays from the input no further
    /// than the release took it.
    Released {
        foot: Vec3,
        depth: f64,
    },
    Fixed,
}

/// How far, in local edge lengths, a polycube corner on a smooth crease may
/// cut it: moved that far across the crease it opens the flat angle of its
/// face quad to about 145 degrees, for a Hausdorff cost of a fraction of an
/// edge length.
const CUT_REACH: f64 = 0.3;

/// The angle, in degrees, between two crease edges of one boundary quad
/// above which their common vertex is a polycube corner on a smooth crease.
const FLAT_CORNER_DEG: f64 = 150.0;

/// Raises the worst hexes of `hex` in place (see the module comment);
/// `surface` is the input boundary (without it boundary vertices stay).
/// `cancelled` is polled once per round.
pub fn raise_minimum(
    hex: &mut HexMesh,
    surface: Option<&Surface>,
    options: &AscentOptions,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Ascent, StageError> {
    ascend(hex, surface, options, Objective::WorstHex, cancelled)
}

/// Raises the mean scaled Jacobian of `hex` in place: every vertex, with
/// the freedoms of [`raise_minimum`], moves up the sum of the scaled
/// Jacobians of its hexes, where no hex below `options.below` gets worse
/// and none above it falls below it, so the worst hex and the count below
/// the threshold never grow. The barrier of the smoothing squares frames,
/// not hexes, and leaves a mesh whose mean a solver's measure can still
/// raise (rocker at 1974 hexes: 0.910 -> 0.938 in six rounds; on the mesh
/// of its far snap, interior vertices alone reach only 0.924 where all
/// reach 0.941). Rounds stop once one raises the mean by less
/// than 0.0002. Boundary vertices move the boundary and with it
/// the volume: with a `volume` guard no move takes the volume off the
/// input's by more than the guard's slack, or by more than it already is.
pub fn raise_mean(
    hex: &mut HexMesh,
    surface: Option<&Surface>,
    options: &AscentOptions,
    volume: Option<VolumeGuard>,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Ascent, StageError> {
    ascend(hex, surface, options, Objective::Mean(volume), cancelled)
}

fn ascend(
    hex: &mut HexMesh,
    surface: Option<&Surface>,
    options: &AscentOptions,
    objective: Objective,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Ascent, StageError> {
    let query = surface.map(SurfaceQuery::new);
    let adjacency = Adjacency::new(hex);
    let mut sj: Vec<f64> = (0..hex.hexes.len())
        .map(|h| hex_scaled_jacobian(&hex.hexes[h].map(|v| hex.positions[v])))
        .collect();
    let below = options.below;
    let stats = |sj: &[f64]| {
        (
            sj.iter().copied().fold(f64::INFINITY, f64::min),
            sj.iter().filter(|&&s| s < below).count(),
        )
    };
    let mean_of = |sj: &[f64]| sj.iter().sum::<f64>() / sj.len().max(1) as f64;
    let (min0, below0) = stats(&sj);
    let mut mean = mean_of(&sj);
    let mut out = Ascent {
        min_scaled_jacobian: [min0, min0],
        below: [below0, below0],
        mean_scaled_jacobian: [mean, mean],
        ..Ascent::default()
    };
    let mut places = Places::new(hex, &adjacency, query.as_ref(), options);
    let mut volume = match objective {
        Objective::Mean(Some(guard)) => Some(guard.state(hex)),
        _ => None,
    };
    let mut best = (min0, below0);
    let mut stalled = 0;
    let mut crease_moved = vec![false; hex.positions.len()];
    for _ in 0..options.rounds {
        cancelled()?;
        let order = visit_order(objective, hex, &adjacency, &sj, below);
        if order.is_empty() {
            break;
        }
        out.rounds += 1;
        let mut moved = 0;
        for &v in &order {
            let around = adjacency.of(v);
            let f = places.freedom(hex, around, v, query.as_ref());
            if f == Freedom::Fixed {
                continue;
            }
            let mover = Mover {
                hex,
                around,
                query: query.as_ref(),
                shortest: SHORTEST_EDGE * places.start_length[v],
                freedom: f,
                below,
                start: places.start[v],
                away: frames_away(hex, around, &hex.positions[v]),
                objective,
                volume,
            };
            if let Some((y, new_sj, dv)) = mover.best_move(v, &sj, &mut places.hints) {
                if let Some((now, ..)) = &mut volume {
                    *now += dv;
                }
                for (&(hh, _), s) in around.iter().zip(new_sj) {
                    sj[hh] = s;
                }
                hex.positions[v] = y;
                moved += 1;
                if matches!(f, Freedom::Crease { .. }) {
                    crease_moved[v] = true;
                }
            }
        }
        out.moves += moved;
        if matches!(objective, Objective::Mean(_)) {
            let now = mean_of(&sj);
            let gain = now - mean;
            mean = now;
            if moved == 0 || gain < MEAN_PROGRESS {
                break;
            }
            continue;
        }
        // Many small moves that lift neither the worst hex nor the count
        // below the threshold are a stall (a hex no allowed move can open),
        // not progress.
        let (min, count) = stats(&sj);
        if min >= best.0 + PROGRESS || count < best.1 {
            best = (best.0.max(min), best.1.min(count));
            stalled = 0;
        } else {
            stalled += 1;
        }
        if moved == 0 || stalled >= STALL_ROUNDS {
            break;
        }
    }
    let (min1, below1) = stats(&sj);
    out.min_scaled_jacobian[1] = min1;
    out.below[1] = below1;
    out.mean_scaled_jacobian[1] = mean_of(&sj);
    out.crease_vertices = crease_moved.iter().filter(|&&m| m).count();
    Ok(out)
}

/// Where each vertex may go, found as the ascent first visits it, and where
/// it was and its local edge length when the ascent started.
struct Places {
    boundary: Vec<bool>,
    freedom: Vec<Option<Freedom>>,
    flat_corner: Vec<Option<f64>>,
    start: Vec<Vec3>,
    start_length: Vec<f64>,
    hints: Hints,
}

impl Places {
    fn new(
        hex: &HexMesh,
        adjacency: &Adjacency,
        query: Option<&SurfaceQuery>,
        options: &AscentOptions,
    ) -> Self {
        let quads = hex_boundary(hex).quads;
        let mut boundary = vec![false; hex.positions.len()];
        for &v in quads.iter().flatten() {
            boundary[v] = true;
        }
        let mut hints = Hints::default();
        let (freedom, flat_corner) = boundary_freedom(
            hex, adjacency, &quads, &boundary, query, options, &mut hints,
        );
        let start_length = (0..hex.positions.len())
            .map(|v| local_length(hex, adjacency.of(v), v))
            .collect();
        Places {
            boundary,
            freedom,
            flat_corner,
            start: hex.positions.clone(),
            start_length,
            hints,
        }
    }

    /// Where vertex `v` (its hexes `around`) may go ([`classify`], once).
    fn freedom(
        &mut self,
        hex: &HexMesh,
        around: &[(usize, usize)],
        v: usize,
        query: Option<&SurfaceQuery>,
    ) -> Freedom {
        let place = Place {
            on_boundary: self.boundary[v],
            flat_corner: self.flat_corner[v],
        };
        let hints = &mut self.hints;
        *self.freedom[v].get_or_insert_with(|| classify(hex, around, v, place, query, hints))
    }
}

/// Per hex of `around`, the scaled Jacobian of the frames its vertex at `x`
/// does not move ([`scaled_jacobian_away_from`]).
fn frames_away(hex: &HexMesh, around: &[(usize, usize)], x: &Vec3) -> Vec<f64> {
    (around.iter())
        .map(|&(h, k)| scaled_jacobian_away_from(&corners(hex, h, k, x), k))
        .collect()
}

/// The vertices a round visits: for the worst hex, [`worst_first`]; for
/// the mean, all in order.
fn visit_order(
    objective: Objective,
    hex: &HexMesh,
    adjacency: &Adjacency,
    sj: &[f64],
    below: f64,
) -> Vec<usize> {
    match objective {
        Objective::WorstHex => worst_first(hex, adjacency, sj, below),
        Objective::Mean(_) => (0..hex.positions.len())
            .filter(|&v| !adjacency.of(v).is_empty())
            .collect(),
    }
}

/// The vertices of the hexes below `below`, the one with the worst hex
/// around it first.
fn worst_first(hex: &HexMesh, adjacency: &Adjacency, sj: &[f64], below: f64) -> Vec<usize> {
    let mut order: Vec<(f64, usize)> = Vec::new();
    let mut seen = vec![false; hex.positions.len()];
    for (h, cell) in hex.hexes.iter().enumerate() {
        if sj[h] < below {
            for &v in cell {
                if !seen[v] {
                    seen[v] = true;
                    let worst = adjacency
                        .of(v)
                        .iter()
                        .map(|&(hh, _)| sj[hh])
                        .fold(f64::INFINITY, f64::min);
                    order.push((worst, v));
                }
            }
        }
    }
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    order.into_iter().map(|(_, v)| v).collect()
}

/// The freedoms known before the ascent (the released vertices and the
/// boundary vertices of their hexes, see [`hold_released`]; the others are
/// classified when first visited) and the polycube corners on smooth
/// creases with their reach ([`flat_crease_corners`]).
fn boundary_freedom(
    hex: &HexMesh,
    adjacency: &Adjacency,
    quads: &[[usize; 4]],
    boundary: &[bool],
    query: Option<&SurfaceQuery>,
    options: &AscentOptions,
    hints: &mut Hints,
) -> (Vec<Option<Freedom>>, Vec<Option<f64>>) {
    let mut freedom: Vec<Option<Freedom>> = vec![None; hex.positions.len()];
    let mut flat_corner = vec![None; hex.positions.len()];
    if let Some(q) = query {
        hold_released(
            hex,
            adjacency,
            boundary,
            q,
            options.move_released,
            &mut freedom,
            hints,
        );
        flat_corner = flat_crease_corners(hex, adjacency, quads, q, hints);
    }
    (freedom, flat_corner)
}

/// The boundary vertices off the surface were released from a flat hex at
/// a knife edge (`smoothing::release_flat`): the on-surface boundary
/// vertices of their hexes stay fixed, since sliding them would uncover
/// the cut tip, and the released ones move within the depth the release
/// reached of their feet on the surface (`Freedom::Released`), so
/// the hexes it left at its floor can still be raised (ribbed_bracket's
/// rib ends, one hex thick).
fn hold_released(
    hex: &HexMesh,
    adjacency: &Adjacency,
    boundary: &[bool],
    query: &SurfaceQuery,
    move_released: bool,
    freedom: &mut [Option<Freedom>],
    hints: &mut Hints,
) {
    let mut released = Vec::new();
    for v in (0..hex.positions.len()).filter(|&v| boundary[v]) {
        let h = local_length(hex, adjacency.of(v), v);
        let (foot, _) = query.project(&hex.positions[v], &mut hints.surface);
        let depth = (foot - hex.positions[v]).norm();
        if depth > ON_CREASE * h {
            released.push((v, foot, depth));
            for &(hh, _) in adjacency.of(v) {
                for &u in &hex.hexes[hh] {
                    if boundary[u] {
                        freedom[u] = Some(Freedom::Fixed);
                    }
                }
            }
        }
    }
    if !move_released {
        return;
    }
    let depth = released.iter().map(|r| r.2).fold(0.0, f64::max);
    for (v, foot, _) in released {
        freedom[v] = Some(Freedom::Released { foot, depth });
    }
}

/// The vertices of a boundary quad whose two edges there run along a crease
/// at more than [`FLAT_CORNER_DEG`] (polycube corners on a smooth crease),
/// each with its reach: [`CUT_REACH`] local edge lengths of the mesh as the
/// ascent starts.
fn flat_crease_corners(
    hex: &HexMesh,
    adjacency: &Adjacency,
    quads: &[[usize; 4]],
    query: &SurfaceQuery,
    hints: &mut Hints,
) -> Vec<Option<f64>> {
    let mut on_crease: Vec<Option<bool>> = vec![None; hex.positions.len()];
    let mut is_on = |v: usize, hints: &mut Hints| {
        *on_crease[v].get_or_insert_with(|| {
            let h = local_length(hex, adjacency.of(v), v);
            query.crease_distance(&hex.positions[v], &mut hints.crease) <= ON_CREASE * h
        })
    };
    let cos_flat = FLAT_CORNER_DEG.to_radians().cos();
    let mut flat = vec![None; hex.positions.len()];
    for q in quads {
        for i in 0..4 {
            let (a, v, b) = (q[(i + 3) % 4], q[i], q[(i + 1) % 4]);
            let (ea, eb) = (
                hex.positions[a] - hex.positions[v],
                hex.positions[b] - hex.positions[v],
            );
            let cos = ea.dot(&eb) / (ea.norm() * eb.norm());
            if cos < cos_flat && is_on(v, hints) && is_on(a, hints) && is_on(b, hints) {
                flat[v] = Some(CUT_REACH * local_length(hex, adjacency.of(v), v));
            }
        }
    }
    flat
}

/// Where a vertex is, as [`classify`] needs it.
#[derive(Clone, Copy)]
struct Place {
    on_boundary: bool,
    /// A polycube corner on a smooth crease, with its reach
    /// ([`flat_crease_corners`]).
    flat_corner: Option<f64>,
}

/// The last triangle, crease and corner found: the next query starts there.
#[derive(Default)]
struct Hints {
    surface: usize,
    crease: usize,
    corner: usize,
}

fn classify(
    hex: &HexMesh,
    around: &[(usize, usize)],
    v: usize,
    place: Place,
    query: Option<&SurfaceQuery>,
    hints: &mut Hints,
) -> Freedom {
    if !place.on_boundary {
        return Freedom::Free;
    }
    let Some(query) = query else {
        return Freedom::Fixed;
    };
    let h = local_length(hex, around, v);
    if h.is_nan() || h <= 0.0 {
        return Freedom::Fixed;
    }
    let x = hex.positions[v];
    let gap = CREASE_GAP * h;
    let to_crease = query.crease_distance(&x, &mut hints.crease);
    if to_crease >= gap {
        return Freedom::Surface { crease_guard: gap };
    }
    if to_crease > ON_CREASE * h {
        // Near a crease but not on it (the border of a padded layer, say):
        // it may slide, but never nearer the crease, as in the smoothing.
        return Freedom::Surface {
            crease_guard: to_crease,
        };
    }
    let to_corner = query.corner_distance(&x, &mut hints.corner);
    if to_corner <= ON_CREASE * h {
        Freedom::Fixed
    } else if let Some(reach) = place.flat_corner {
        Freedom::Cut { reach }
    } else {
        Freedom::Crease {
            corner_guard: to_corner.min(gap),
        }
    }
}

/// One vertex's ascent step.
struct Mover<'a, 'q> {
    hex: &'a HexMesh,
    around: &'a [(usize, usize)],
    query: Option<&'a SurfaceQuery<'q>>,
    /// No edge at the vertex may end shorter than this unless it already
    /// is, and then it may not get shorter ([`SHORTEST_EDGE`]).
    shortest: f64,
    freedom: Freedom,
    below: f64,
    /// Where the vertex was before the ascent.
    start: Vec3,
    /// Per hex around, the frames the vertex does not move
    /// ([`scaled_jacobian_away_from`]): each trial position measures only
    /// the five that move with it.
    away: Vec<f64>,
    objective: Objective,
    /// The mesh's volume, the input's and the error allowed (the mean
    /// ascent with a [`VolumeGuard`]).
    volume: Option<(f64, f64, f64)>,
}

impl Mover<'_, '_> {
    /// The scaled Jacobians of the hexes around with the vertex at `x`.
    fn jacobians(&self, x: &Vec3) -> Vec<f64> {
        self.around
            .iter()
            .zip(&self.away)
            .map(|(&(h, k), &away)| scaled_jacobian_moving(&corners(self.hex, h, k, x), k, away))
            .collect()
    }

    /// What the step raises, with the vertex at `x`.
    fn value(&self, x: &Vec3) -> f64 {
        let s = self.jacobians(x);
        match self.objective {
            Objective::WorstHex => soft_min(&s),
            Objective::Mean(_) => s.iter().sum(),
        }
    }

    /// How much the hexes around change their volume with the vertex moved
    /// from `x` to `y`.
    fn volume_change(&self, x: &Vec3, y: &Vec3) -> f64 {
        (self.around.iter())
            .map(|&(h, k)| {
                hex_volume(&corners(self.hex, h, k, y)) - hex_volume(&corners(self.hex, h, k, x))
            })
            .sum()
    }

    /// Whether every edge at the vertex, moved from `x` to `y`, is at
    /// least [`Mover::shortest`] long or no shorter than it was.
    fn edges_kept(&self, x: &Vec3, y: &Vec3) -> bool {
        self.around.iter().all(|&(h, k)| {
            HEX_CORNER_NEIGHBORS[k].iter().all(|&n| {
                let p = self.hex.positions[self.hex.hexes[h][n]];
                let (before, after) = ((p - x).norm(), (p - y).norm());
                after >= self.shortest || after >= before
            })
        })
    }

    /// The projection of `y` to where the vertex may be, or `None` where
    /// it may not go (another sheet of the surface, too near a crease or a
    /// corner, off the crease it follows).
    fn admit(&self, x: &Vec3, y: Vec3, line: &Line, hints: &mut Hints) -> Option<Vec3> {
        let Line { dir, normal, reach } = line;
        let step = (y - x).norm();
        let within = |p: Vec3| ((p - self.start).norm() <= *reach).then_some(p);
        match self.freedom {
            Freedom::Free => Some(y),
            Freedom::Cut { reach } => ((y - self.start).norm() <= reach).then_some(y),
            Freedom::Released { foot, depth } => ((y - foot).norm() <= depth).then_some(y),
            Freedom::Fixed => None,
            Freedom::Surface { crease_guard } => {
                let q = self.query?;
                let mut hint = hints.surface;
                let (p, n) = q.project(&y, &mut hint);
                // Across a thin wall the other side is near too, facing away.
                let jumped = (p - x).norm() > 2.0 * step || n.dot(normal) < SAME_DIRECTION;
                if jumped || q.crease_distance(&p, &mut hints.crease) < crease_guard {
                    return None;
                }
                hints.surface = hint;
                within(p)
            }
            Freedom::Crease { corner_guard } => {
                let q = self.query?;
                let (p, along) = q.project_to_crease(&y, &mut hints.crease)?;
                let jumped = (p - x).norm() > 2.0 * step;
                // Still the same crease: its direction as the one stepped along.
                let same = along.dot(dir).abs() > SAME_DIRECTION;
                if jumped || !same || q.corner_distance(&p, &mut hints.corner) < corner_guard {
                    return None;
                }
                within(p)
            }
        }
    }

    /// The allowed direction of steepest ascent of [`Mover::value`] at `x`,
    /// with the surface normal there (zero off the surface).
    fn direction(&self, x: &Vec3, h: f64, hints: &mut Hints) -> Option<(Vec3, Vec3)> {
        let delta = 1e-5 * h;
        let mut g = Vec3::zeros();
        for j in 0..3 {
            let (mut a, mut b) = (*x, *x);
            a[j] += delta;
            b[j] -= delta;
            g[j] = (self.value(&a) - self.value(&b)) / (2.0 * delta);
        }
        let mut normal = Vec3::zeros();
        let g = match self.freedom {
            Freedom::Free | Freedom::Cut { .. } | Freedom::Released { .. } => g,
            Freedom::Fixed => return None,
            Freedom::Surface { .. } => {
                normal = self.query?.project(x, &mut hints.surface).1;
                g - normal * normal.dot(&g)
            }
            Freedom::Crease { .. } => {
                let (_, t) = self.query?.project_to_crease(x, &mut hints.crease)?;
                t * t.dot(&g)
            }
        };
        let len = g.norm();
        (len.is_finite() && len > 0.0).then(|| (g / len, normal))
    }

    /// The first position along the ascent direction, halving from 0.3
    /// local edge lengths, that keeps every hex above the threshold there
    /// and, for the worst hex, keeps the minimum around `v` and raises the
    /// soft minimum; for the mean, leaves no hex below the threshold worse,
    /// raises the sum and keeps the volume within the guard. With the new
    /// scaled Jacobians of the hexes around and the volume change.
    fn best_move(&self, v: usize, sj: &[f64], hints: &mut Hints) -> Option<(Vec3, Vec<f64>, f64)> {
        let x = self.hex.positions[v];
        let h = local_length(self.hex, self.around, v);
        if h.is_nan() || h <= 0.0 {
            return None;
        }
        let old: Vec<f64> = self.around.iter().map(|&(hh, _)| sj[hh]).collect();
        let old_min = old.iter().copied().fold(f64::INFINITY, f64::min);
        let old_soft = soft_min(&old);
        let old_sum: f64 = old.iter().sum();
        let (dir, normal) = self.direction(&x, h, hints)?;
        let line = Line {
            dir,
            normal,
            reach: BOUNDARY_REACH * h,
        };
        let mut t = 0.3 * h;
        for _ in 0..HALVINGS {
            if let Some(y) = self.admit(&x, x + dir * t, &line, hints) {
                let new = self.jacobians(&y);
                let new_min = new.iter().copied().fold(f64::INFINITY, f64::min);
                let kept = new
                    .iter()
                    .zip(&old)
                    .all(|(n, o)| *o < self.below || *n >= self.below);
                // A hex the vertex cannot change (its worst frame away from
                // the vertex) keeps its value only to rounding.
                let rises = match self.objective {
                    Objective::WorstHex => {
                        new_min >= old_min - ROUNDING && soft_min(&new) > old_soft
                    }
                    Objective::Mean(_) => {
                        let poor_held = new
                            .iter()
                            .zip(&old)
                            .all(|(n, o)| *o >= self.below || *n >= o - ROUNDING);
                        poor_held && new.iter().sum::<f64>() > old_sum
                    }
                };
                if kept && rises && self.edges_kept(&x, &y) {
                    let dv = self.volume.map_or(0.0, |_| self.volume_change(&x, &y));
                    let within = self
                        .volume
                        .is_none_or(|(now, input, allowed)| (now + dv - input).abs() <= allowed);
                    if within {
                        return Some((y, new, dv));
                    }
                }
            }
            t *= 0.5;
        }
        None
    }
}

/// The line search of one vertex: its unit direction, the surface normal
/// where it starts (zero off the surface), and how far from where the
/// ascent found it the vertex may end.
struct Line {
    dir: Vec3,
    normal: Vec3,
    reach: f64,
}

/// Cosine (of the default feature angle, 35 degrees) above which two
/// directions count as the same: a projected crease segment as the crease
/// stepped along, and two surface normals as one sheet (a vertex at least
/// [`CREASE_GAP`] from any crease sees no sharper turn within one step;
/// across a thin wall the normal faces the other way).
const SAME_DIRECTION: f64 = 0.819;

/// A smooth lower bound of the minimum: min - ln(sum exp(-k (s - min))) / k.
fn soft_min(values: &[f64]) -> f64 {
    let m = values.iter().copied().fold(f64::INFINITY, f64::min);
    if !m.is_finite() {
        return m;
    }
    let sum: f64 = values.iter().map(|s| (-SHARPNESS * (s - m)).exp()).sum();
    m - sum.ln() / SHARPNESS
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_meshes::{grid, mean_sj, min_sj, no_cancel, surface_of};

    #[test]
    fn the_soft_minimum_is_below_the_minimum_and_close_to_it() {
        let s = [0.3, 0.9, 0.95];
        let m = soft_min(&s);
        assert!(m <= 0.3 && m > 0.3 - 1e-6, "{m}");
        // Two equal worst values: ln 2 / 30 below.
        let m = soft_min(&[0.3, 0.3]);
        assert!((m - (0.3 - 2f64.ln() / SHARPNESS)).abs() < 1e-15);
    }

    #[test]
    fn a_skewed_interior_vertex_goes_back_to_the_centre() {
        let mut hex = grid([2, 2, 2], 1.0);
        let centre = 1 + 3 * (1 + 3);
        hex.positions[centre] = Vec3::new(1.45, 1.4, 0.7);
        let before = min_sj(&hex);
        assert!(before < 0.5, "{before}");
        let options = AscentOptions {
            below: 0.99,
            ..AscentOptions::default()
        };
        let a = raise_minimum(&mut hex, None, &options, &no_cancel).unwrap();
        assert!(min_sj(&hex) >= 0.99, "{} after {a:?}", min_sj(&hex));
        assert_eq!(a.min_scaled_jacobian[0], before);
        assert_eq!(a.below, [8, 0]);
        assert!((hex.positions[centre] - Vec3::new(1.0, 1.0, 1.0)).norm() < 0.1);
    }

    #[test]
    fn a_vertex_squares_its_hexes_only_as_far_as_its_edges_stay_long() {
        // A 2 x 2 x 2 block whose middle layer is at z = 1.9 but for its
        // centre vertex, left at z = 1: every hex is a box again, of scaled
        // Jacobian 1, with the centre at z = 1.9, 0.1 under the top face's
        // centre. The ascent lifts the worst hex only as far as that edge
        // stays SHORTEST_EDGE local lengths long.
        let mut hex = grid([2, 2, 2], 1.0);
        let centre = 1 + 3 * (1 + 3);
        for (u, p) in hex.positions.iter_mut().enumerate() {
            if p.z == 1.0 && u != centre {
                p.z = 1.9;
            }
        }
        let h = local_length(&hex, Adjacency::new(&hex).of(centre), centre);
        let before = min_sj(&hex);
        let options = AscentOptions {
            below: 0.99,
            ..AscentOptions::default()
        };
        let a = raise_minimum(&mut hex, None, &options, &no_cancel).unwrap();
        let y = hex.positions[centre];
        let top = 2.0 - y.z;
        assert!(min_sj(&hex) > before + 0.2, "{before} -> {a:?}");
        assert!(y.z > 1.5, "{y:?}");
        // Unguarded, the edge ends 0.0003 long with every hex at 0.99.
        assert!(
            top >= SHORTEST_EDGE * h - 1e-12 && top > 0.2 * h,
            "{top} of {h}"
        );
    }

    #[test]
    fn a_released_vertex_moves_within_its_depth_of_the_surface_and_only_when_allowed() {
        // A 3 x 3 x 1 slab whose top vertex (1, 1, 1) a release left 0.15
        // under the surface and 0.3 to the side: its four hexes are skewed,
        // and no other vertex may move (all are on the boundary, the ones
        // of its hexes held where they are).
        let base = grid([3, 3, 1], 1.0);
        let surface = surface_of(&base);
        let v = 1 + 4 * (1 + 4);
        assert_eq!(base.positions[v], Vec3::new(1.0, 1.0, 1.0));
        let mut released = base.clone();
        released.positions[v] = Vec3::new(1.3, 1.0, 0.85);
        let foot = Vec3::new(1.3, 1.0, 1.0);
        let before = min_sj(&released);
        let run = |move_released: bool| {
            let mut hex = released.clone();
            let options = AscentOptions {
                below: 0.99,
                move_released,
                ..AscentOptions::default()
            };
            let a = raise_minimum(&mut hex, Some(&surface), &options, &no_cancel).unwrap();
            (hex, a)
        };
        let (held, _) = run(false);
        assert_eq!(held.positions, released.positions);
        let (moved, a) = run(true);
        let after = min_sj(&moved);
        assert!(after > before + 0.05, "{before} -> {after} ({a:?})");
        let y = moved.positions[v];
        assert!((y - foot).norm() <= 0.15 + 1e-12, "{y:?}");
        for u in (0..base.positions.len()).filter(|&u| u != v) {
            assert_eq!(moved.positions[u], released.positions[u], "vertex {u}");
        }
    }

    /// The scaled Jacobian of each hex of `hex`.
    fn jacobians_of(hex: &HexMesh) -> Vec<f64> {
        (0..hex.hexes.len())
            .map(|h| hex_scaled_jacobian(&hex.hexes[h].map(|v| hex.positions[v])))
            .collect()
    }

    #[test]
    fn the_mean_ascent_raises_the_mean_and_leaves_no_poor_hex_worse() {
        // A 3 x 3 x 3 block whose eight interior vertices are pushed off
        // their places, one of them far enough to leave hexes below 0.6.
        let mut hex = grid([3, 3, 3], 1.0);
        let interior: Vec<usize> = (0..hex.positions.len())
            .filter(|&v| (0..3).all(|i| hex.positions[v][i] > 0.0 && hex.positions[v][i] < 3.0))
            .collect();
        assert_eq!(interior.len(), 8);
        for (k, &v) in interior.iter().enumerate() {
            let s = if k == 0 { 1.0 } else { 0.35 };
            let d = Vec3::new((k % 2) as f64 - 0.5, (k / 2 % 2) as f64 - 0.5, 0.3) * s;
            hex.positions[v] += d;
        }
        let before = jacobians_of(&hex);
        let below = RAISE_BELOW;
        assert!(before.iter().any(|&s| s < below), "{before:?}");
        let surface = surface_of(&hex);
        let options = AscentOptions {
            rounds: 6,
            ..AscentOptions::default()
        };
        let a = raise_mean(&mut hex, Some(&surface), &options, None, &no_cancel).unwrap();
        let after = jacobians_of(&hex);
        assert!(a.rounds >= 1 && a.moves > 0, "{a:?}");
        assert!(
            a.mean_scaled_jacobian[1] > a.mean_scaled_jacobian[0] + 0.02,
            "{a:?}"
        );
        assert!((mean_sj(&hex) - a.mean_scaled_jacobian[1]).abs() < 1e-12);
        for (h, (b, s)) in before.iter().zip(&after).enumerate() {
            if *b < below {
                assert!(*s >= b - ROUNDING, "hex {h}: {b} -> {s}");
            } else {
                assert!(*s >= below, "hex {h}: {b} -> {s}");
            }
        }
        assert!(min_sj(&hex) >= a.min_scaled_jacobian[0] - ROUNDING);
    }

    #[test]
    fn the_mean_ascent_keeps_the_volume_within_its_guard() {
        // A 3 x 3 x 1 slab under a bumped roof, one roof vertex slid off
        // centre along it: sliding it back raises the mean, and since the
        // roof is curved that moves the volume.
        let mut base = grid([3, 3, 1], 1.0);
        for p in base.positions.iter_mut() {
            if p.z == 1.0 {
                p.z += 0.15 * (p.x * 1.3).sin() * (p.y * 0.9).cos();
            }
        }
        let v = (0..base.positions.len())
            .find(|&u| {
                base.positions[u] == Vec3::new(1.0, 1.0, base.positions[u].z)
                    && base.positions[u].z > 0.5
            })
            .expect("a roof vertex at (1, 1)");
        let surface = surface_of(&base);
        let mut hints = Hints::default();
        let query = SurfaceQuery::new(&surface);
        let moved = base.positions[v] + Vec3::new(0.35, 0.2, 0.0);
        base.positions[v] = query.project(&moved, &mut hints.surface).0;
        let volume = |hex: &HexMesh| -> f64 {
            (0..hex.hexes.len())
                .map(|h| hex_volume(&hex.hexes[h].map(|u| hex.positions[u])))
                .sum()
        };
        let options = AscentOptions::default();
        let run = |guard: Option<VolumeGuard>| {
            let mut hex = base.clone();
            let a = raise_mean(&mut hex, Some(&surface), &options, guard, &no_cancel).unwrap();
            (volume(&hex), a)
        };
        let start = volume(&base);
        let (free, a) = run(None);
        assert!(
            a.mean_scaled_jacobian[1] > a.mean_scaled_jacobian[0],
            "{a:?}"
        );
        assert!((free - start).abs() > 1e-4, "{start} -> {free}");
        let guard = VolumeGuard {
            input: start,
            slack: 0.0,
        };
        let (held, a) = run(Some(guard));
        assert!(
            (held - start).abs() <= 1e-12 * start,
            "{start} -> {held} ({a:?})"
        );
        // With room for half the free run's change, it uses no more.
        let guard = VolumeGuard {
            input: start,
            slack: 0.5 * (free - start).abs() / start,
        };
        let (roomy, _) = run(Some(guard));
        assert!((roomy - start).abs() <= guard.slack * start * (1.0 + 1e-12));
    }

    #[test]
    fn a_crease_vertex_slides_along_its_edge_and_the_corners_stay() {
        // A 2 x 1 x 1 block whose middle top-front edge vertex sits off centre
        // along the crease y = 0, z = 1: the only way to square the two hexes
        // is to slide it back along that crease.
        let mut hex = grid([2, 1, 1], 1.0);
        let surface = surface_of(&hex);
        let v = 1 + 3 * 2; // (1, 0, 1)
        assert_eq!(hex.positions[v], Vec3::new(1.0, 0.0, 1.0));
        hex.positions[v] = Vec3::new(1.6, 0.0, 1.0);
        let corners_before: Vec<Vec3> = [0, 2, 3, 5, 6, 8, 9, 11]
            .iter()
            .map(|&u| hex.positions[u])
            .collect();
        let before = min_sj(&hex);
        let options = AscentOptions {
            below: 0.99,
            ..AscentOptions::default()
        };
        let a = raise_minimum(&mut hex, Some(&surface), &options, &no_cancel).unwrap();
        assert!(before < 0.9, "{before}");
        assert!(min_sj(&hex) >= 0.99, "{before} -> {} ({a:?})", min_sj(&hex));
        assert!(
            (hex.positions[v].x - 1.0).abs() < 0.1,
            "{:?}",
            hex.positions[v]
        );
        assert!(a.crease_vertices >= 1, "{a:?}");
        let p = hex.positions[v];
        assert!(
            p.y.abs() < 1e-12 && (p.z - 1.0).abs() < 1e-12,
            "stays on the crease: {p:?}"
        );
        for (u, b) in [0, 2, 3, 5, 6, 8, 9, 11].iter().zip(corners_before) {
            assert_eq!(hex.positions[*u], b, "corner {u} stays");
        }
    }

    #[test]
    fn a_polycube_corner_on_a_smooth_crease_cuts_it_a_little_and_opens() {
        // A 2 x 2 x 1 slab whose outer vertical edge (2, 2) is pulled to
        // (1.6, 1.6): the two outer faces of the corner hex meet at 23
        // degrees (a smooth surface), and its top and bottom quads have two
        // edges along the crease with them at 157 degrees. Padded and
        // smoothed, the layer copies those quads; sliding along the crease
        // cannot open that angle, a cut can.
        let mut raw = grid([2, 2, 1], 1.0);
        for p in raw.positions.iter_mut() {
            if p.x == 2.0 && p.y == 2.0 {
                *p = Vec3::new(1.6, 1.6, p.z);
            }
        }
        let surface = surface_of(&raw);
        let mut hex = crate::padding::pad(&raw, 0.3, 0.1).hex;
        let options = crate::smoothing::SmoothOptions::default();
        crate::smoothing::smooth(&mut hex, Some(&surface), &options, &no_cancel).unwrap();
        let pulled: Vec<usize> = (0..hex.positions.len())
            .filter(|&u| {
                (hex.positions[u] - Vec3::new(1.6, 1.6, hex.positions[u].z)).norm() < 1e-12
            })
            .filter(|&u| hex.positions[u].z == 0.0 || hex.positions[u].z == 1.0)
            .collect();
        assert_eq!(pulled.len(), 2, "the corners of the layer, on the crease");
        let before = hex.clone();
        let min_before = min_sj(&hex);
        let a = raise_minimum(
            &mut hex,
            Some(&surface),
            &AscentOptions::default(),
            &no_cancel,
        )
        .unwrap();
        assert!(min_sj(&hex) > min_before + 0.05, "{min_before} -> {a:?}");
        let adjacency = Adjacency::new(&before);
        for &u in &pulled {
            let moved = (hex.positions[u] - before.positions[u]).norm();
            let h = local_length(&before, adjacency.of(u), u);
            assert!(
                moved > 0.01 * h && moved <= CUT_REACH * h + 1e-9,
                "{u}: {moved} of {h}"
            );
        }
    }

    #[test]
    fn the_minimum_never_drops_and_good_hexes_stay_good() {
        // Pseudo-random interior jitter on a 4^3 grid.
        let mut hex = grid([4, 4, 4], 1.0);
        let mut state = 12345u64;
        let mut next = || polycube_testkit::uniform(&mut state) - 0.5;
        for z in 1..4 {
            for y in 1..4 {
                for x in 1..4 {
                    let v = x + 5 * (y + 5 * z);
                    hex.positions[v] += Vec3::new(next(), next(), next()) * 0.6;
                }
            }
        }
        let sj_of = |m: &HexMesh| -> Vec<f64> {
            (0..m.hexes.len())
                .map(|h| hex_scaled_jacobian(&m.hexes[h].map(|v| m.positions[v])))
                .collect()
        };
        let before = sj_of(&hex);
        let a = raise_minimum(&mut hex, None, &AscentOptions::default(), &no_cancel).unwrap();
        let after = sj_of(&hex);
        let min = |s: &[f64]| s.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(min(&after) > min(&before), "{a:?}");
        for (b, a) in before.iter().zip(&after) {
            if *b >= RAISE_BELOW {
                assert!(*a >= RAISE_BELOW, "{b} -> {a}");
            }
        }
    }
}
