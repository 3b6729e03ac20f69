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
//! [`CREASE_GAP`](crate::CREASE_GAP) edge lengths of a crease (those already
//! that near come no nearer, as in the smoothing, which would round the
//! crease off); a vertex
//! on a crease slides along it, never nearer a corner
//! of the input than it is (or than the same gap), and a vertex at a corner stays. So sharp edges
//! and corners stay sharp. The one exception is a polycube corner on a
//! smooth crease (a hole's circle mapped to a square): the face quad there
//! has two crease edges at nearly 180 degrees, flat whatever slides along
//! the crease, so that vertex moves freely within `CUT_REACH` edge lengths,
//! cutting the crease a little where that raises the worst hex. No boundary
//! vertex slides further than
//! `BOUNDARY_REACH` edge lengths, so the boundary cannot drift over a
//! rounded edge gentler than the feature angle. And no move leaves an edge
//! at the vertex shorter than [`SHORTEST_EDGE`] local edge lengths: the
//! scaled Jacobian cannot see an edge collapse.
//!
//! [`raise_mean`] is the same ascent on every vertex with the sum of the
//! scaled Jacobians around it as the objective (issue 11's mean target),
//! no hex below the threshold getting worse.

use polycube_hexex::quality_report::hex_volume;
use polycube_mesh::HexMesh;
use polycube_mesh::quality::hex_scaled_jacobian;
use polycube_pipeline::StageError;

use crate::ascent_step::{Mover, frames_away};
use crate::smoothing::Adjacency;
use crate::surface::{Surface, SurfaceQuery};
use crate::vertex_freedom::{Freedom, Places};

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

/// Rise of the minimum scaled Jacobian a round must bring (or one hex fewer
/// below the threshold) to count as progress.
const PROGRESS: f64 = 1e-3;

/// Rounds without progress after which the ascent stops: on the sphere's
/// unpadded candidate the minimum stays at 0.062 from round 4 to 30 while
/// hundreds of vertices keep making small moves.
const STALL_ROUNDS: usize = 3;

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
pub(crate) enum Objective {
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
    let mut last_halvings = vec![None; hex.positions.len()];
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
                floor: min0,
                last_halvings: last_halvings[v],
            };
            if let Some((y, new_sj, dv, halvings)) = mover.best_move(v, &sj, &mut places.hints) {
                last_halvings[v] = Some(halvings);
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

#[cfg(test)]
mod tests {
    use polycube_mesh::Vec3;

    use super::*;
    use crate::ascent_step::ROUNDING;
    use crate::smoothing::local_length;
    use crate::test_meshes::{grid, mean_sj, min_sj, no_cancel, surface_of};
    use crate::vertex_freedom::{CUT_REACH, Hints};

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
