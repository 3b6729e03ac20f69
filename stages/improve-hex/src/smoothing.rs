//! Smoothing that keeps every hex positive (Sec. 10): untangling and
//! smoothing of the vertices by the frame barrier energy of
//! [`crate::frame_energy`], one vertex at a time (nonlinear Gauss-Seidel).
//!
//! Each free vertex takes a Newton step on the energy of its hexes (exact
//! Hessian, gradient descent where it is not positive definite), with a
//! backtracking line search. A step is accepted
//! only if it lowers the energy and no incident hex ends below the smaller of
//! its old scaled Jacobian and the floor (the larger of `floor` and the
//! starting minimum): hexes above the floor stay above it, hexes below it
//! only improve, so the minimum never drops and the count of bad hexes never
//! grows. The regularization eps of the barrier follows the
//! worst frame (Garanzha et al. 2021): positive while some frame is not, so
//! inverted hexes have a finite energy that decreases towards valid ones, and
//! zero once all are valid, a true barrier.
//!
//! Boundary vertices slide on the input boundary: the step is taken in the
//! tangent plane of the nearest input triangle and the result projected to
//! its closest point on the input boundary, so a sliding vertex stays on the
//! input surface to rounding error. A boundary vertex on an input crease
//! stays fixed, and no sliding vertex may come within [`CREASE_GAP`] local
//! edge lengths of one, or nearer than it started where that is nearer
//! (padding moves the border of a layer just off a crease: free to slide
//! away, those vertices open the polycube corner the crease held), so
//! creases and corners stay.
//! Only vertices near a change are revisited: a vertex whose step was
//! negligible rests until a neighbour moves.
//!
//! A hex that stays degenerate with its boundary vertices on the surface (a
//! polycube edge mapped onto a knife edge of the input, whose two faces meet
//! at a few degrees, leaves the hexes there flat whatever the interior
//! does) gets its boundary vertices released: they move like interior ones,
//! at most [`RELEASE_REACH`] local edge lengths from where they were, so the
//! mesh cuts the tip of the wedge instead of following it into a flat hex.
//! How far the boundary moved is reported, and the Hausdorff distance of the
//! quality report measures it.

use polycube_hexex::hex_boundary;
use polycube_mesh::quality::{HEX_CORNER_NEIGHBORS, hex_scaled_jacobian};
use polycube_mesh::{HexMesh, Vec3};
use polycube_pipeline::StageError;

type Matrix3 = nalgebra::Matrix3<f64>;

use crate::frame_energy::{corner_energy_and_shape, corner_energy_hessian, min_shape_ratio};
use crate::surface::{Surface, SurfaceQuery};

/// Distance to an input crease, in local edge lengths, within which a
/// boundary vertex stays fixed: extraction puts feature vertices on the
/// crease, and a vertex that comes closer while sliding would round it off.
pub const CREASE_GAP: f64 = 0.2;

/// Distance to a crease, in local edge lengths, within which a vertex is on
/// it: extraction puts feature vertices there to rounding error (1e-9 and
/// less on the shared models), and no other vertex was seen nearer than 1e-3.
pub(crate) const ON_CREASE: f64 = 1e-6;

/// Scaled Jacobian at or below which a hex's boundary vertices are released
/// after the smoothing: a hex this flat is unusable for a solver.
pub const RELEASE_BELOW: f64 = 0.02;

/// How far, in local edge lengths, a released vertex may move from where it
/// was: enough to open a flat corner to a usable angle, small against the
/// Hausdorff tolerance of a valid mesh.
pub const RELEASE_REACH: f64 = 0.2;

/// Options of [`smooth`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothOptions {
    /// Most sweeps over the active vertices.
    pub iterations: usize,
    /// Scaled Jacobian no hex above it may fall below (raised to the
    /// starting minimum when that is higher).
    pub floor: f64,
    /// Sweeps over every active vertex; later sweeps only visit the vertices
    /// of hexes below `target` and their neighbours, so the cost follows the
    /// bad places, not the mesh size. Up to as many again follow while each
    /// raises the mean scaled Jacobian by [`MEAN_PROGRESS`]: a mesh bent far
    /// from its polycube (the sphere) is still converging after the first.
    pub global_sweeps: usize,
    /// Scaled Jacobian below which a hex keeps its neighbourhood active after the global sweeps.
    pub target: f64,
}

impl Default for SmoothOptions {
    fn default() -> Self {
        SmoothOptions {
            iterations: 40,
            floor: 0.1,
            global_sweeps: 8,
            target: 0.3,
        }
    }
}

/// What smoothing did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Smoothing {
    /// Sweeps run.
    pub sweeps: usize,
    /// Of those, sweeps over every active vertex (the options' count, or up
    /// to twice it while the mean rises by [`MEAN_PROGRESS`]).
    pub global_sweeps: usize,
    /// Vertex steps accepted.
    pub accepted_steps: usize,
    /// Interior vertices (free).
    pub interior_vertices: usize,
    /// Boundary vertices sliding on the input boundary.
    pub sliding_vertices: usize,
    /// Boundary vertices kept where they were (near creases, or no surface given).
    pub fixed_vertices: usize,
    /// Largest distance of a sliding vertex from the input boundary after smoothing.
    pub max_sliding_distance: f64,
    /// Boundary vertices of flat hexes released from the surface.
    pub released_vertices: usize,
    /// Largest distance a released vertex moved.
    pub max_release_distance: f64,
    /// Smallest scaled Jacobian before and after.
    pub min_scaled_jacobian: [f64; 2],
}

/// Step, relative to the local edge length, below which a vertex counts as
/// converged: finer moves change no reported figure.
const REST: f64 = 1e-2;
/// Relative first-order energy change per edge length below which a vertex
/// is not moved: the Newton step costs three more gradients.
const STATIONARY: f64 = 1e-3;
/// Rise of the mean scaled Jacobian in one global sweep for which another
/// global sweep is worth its cost: the sphere rises 0.006 per sweep after 8
/// (0.927 to 0.944 by 16), the rocker and the torus by less than 0.0005.
pub const MEAN_PROGRESS: f64 = 0.002;

/// Line-search halvings per step.
const HALVINGS: usize = 8;

/// Margin by which the shape ratios of the frames a step moves must clear a
/// hex's floor for its scaled Jacobian to count as clearing it unmeasured:
/// far above the rounding of either figure (1e-15), so the shortcut accepts
/// only what the measurement would.
const SHAPE_MARGIN: f64 = 1e-9;

pub(crate) struct Adjacency {
    start: Vec<usize>,
    /// (hex, corner) pairs per vertex.
    entries: Vec<(usize, usize)>,
}

impl Adjacency {
    pub(crate) fn new(hex: &HexMesh) -> Self {
        let n = hex.positions.len();
        let mut start = vec![0; n + 1];
        for cell in &hex.hexes {
            for &v in cell {
                start[v + 1] += 1;
            }
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut entries = vec![(0, 0); start[n]];
        for (h, cell) in hex.hexes.iter().enumerate() {
            for (k, &v) in cell.iter().enumerate() {
                entries[fill[v]] = (h, k);
                fill[v] += 1;
            }
        }
        Adjacency { start, entries }
    }

    pub(crate) fn of(&self, v: usize) -> &[(usize, usize)] {
        &self.entries[self.start[v]..self.start[v + 1]]
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Role {
    Free,
    Sliding,
    Fixed,
    /// A boundary vertex moving freely within a reach of where it was.
    Released,
}

/// Corners of hex `h` with vertex `v` (at corner `k`) moved to `x`.
pub(crate) fn corners(hex: &HexMesh, h: usize, k: usize, x: &Vec3) -> [Vec3; 8] {
    let mut p = hex.hexes[h].map(|u| hex.positions[u]);
    p[k] = *x;
    p
}

/// The energy of the hexes around one vertex at `x`, with its gradient and
/// its exact 3 x 3 Hessian.
fn local(
    hex: &HexMesh,
    around: &[(usize, usize)],
    x: &Vec3,
    eps: f64,
) -> Option<(f64, Vec3, Matrix3)> {
    let mut e = 0.0;
    let mut g = Vec3::zeros();
    let mut hess = Matrix3::zeros();
    for &(h, k) in around {
        let (eh, gh, hh) = corner_energy_hessian(&corners(hex, h, k, x), eps, k)?;
        e += eh;
        g += gh;
        hess += hh;
    }
    Some((e, g, hess))
}

/// Mean length of the hex edges at `v`.
pub(crate) fn local_length(hex: &HexMesh, around: &[(usize, usize)], v: usize) -> f64 {
    let x = hex.positions[v];
    let mut sum = 0.0;
    for &(h, k) in around {
        for n in HEX_CORNER_NEIGHBORS[k] {
            sum += (hex.positions[hex.hexes[h][n]] - x).norm();
        }
    }
    sum / (3 * around.len()).max(1) as f64
}

/// The role of each vertex, and for a sliding vertex that starts within
/// [`CREASE_GAP`] of a crease its distance to it, which it may not go below
/// (infinite for every other vertex).
fn boundary_roles(
    hex: &HexMesh,
    adjacency: &Adjacency,
    query: Option<&SurfaceQuery>,
) -> (Vec<Role>, Vec<f64>) {
    let mut roles = vec![Role::Free; hex.positions.len()];
    let mut crease_floor = vec![f64::INFINITY; hex.positions.len()];
    for q in hex_boundary(hex).quads {
        for v in q {
            roles[v] = Role::Fixed;
        }
    }
    if let Some(query) = query {
        let mut hint = 0;
        for (v, role) in roles.iter_mut().enumerate() {
            if *role == Role::Fixed {
                let h = local_length(hex, adjacency.of(v), v);
                let d = query.crease_distance(&hex.positions[v], &mut hint);
                if d > ON_CREASE * h {
                    *role = Role::Sliding;
                    if d < CREASE_GAP * h {
                        crease_floor[v] = d;
                    }
                }
            }
        }
    }
    (roles, crease_floor)
}

/// The eps of the barrier for the worst frame shape ratio `s_min`.
fn regularization(s_min: f64) -> f64 {
    if s_min > 1e-3 {
        0.0
    } else {
        (-2.0 * s_min).clamp(1e-3, 0.5)
    }
}

/// Smooths `hex` in place. With `surface` (the input boundary), boundary
/// vertices away from its creases slide on it; without, all stay fixed.
/// `cancelled` is polled once per sweep.
pub fn smooth(
    hex: &mut HexMesh,
    surface: Option<&Surface>,
    options: &SmoothOptions,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Smoothing, StageError> {
    smooth_phases(hex, surface, options, true, false, cancelled)
}

/// Releases the boundary vertices of the hexes of `hex` at or below
/// [`RELEASE_BELOW`] and smooths them (see the module comment): the last
/// resort after [`smooth`] and padding, since the boundary then leaves the
/// input surface.
pub fn release_flat(
    hex: &mut HexMesh,
    surface: Option<&Surface>,
    options: &SmoothOptions,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Smoothing, StageError> {
    smooth_phases(hex, surface, options, false, true, cancelled)
}

fn smooth_phases(
    hex: &mut HexMesh,
    surface: Option<&Surface>,
    options: &SmoothOptions,
    sweep: bool,
    release: bool,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Smoothing, StageError> {
    let query = surface.map(SurfaceQuery::new);
    let adjacency = Adjacency::new(hex);
    let (mut roles, crease_floor) = boundary_roles(hex, &adjacency, query.as_ref());
    let mut sj: Vec<f64> = (0..hex.hexes.len())
        .map(|h| hex_scaled_jacobian(&hex.hexes[h].map(|v| hex.positions[v])))
        .collect();
    let min_of = |sj: &[f64]| sj.iter().copied().fold(f64::INFINITY, f64::min);
    let mut out = Smoothing {
        interior_vertices: roles.iter().filter(|r| **r == Role::Free).count(),
        sliding_vertices: roles.iter().filter(|r| **r == Role::Sliding).count(),
        fixed_vertices: roles.iter().filter(|r| **r == Role::Fixed).count(),
        min_scaled_jacobian: [min_of(&sj), f64::NAN],
        ..Smoothing::default()
    };
    // Raised to the starting minimum, so the worst hex never gets worse: a
    // user who asks for an improvement must not lose on the figure that
    // judges a mesh.
    let floor = options.floor.max(out.min_scaled_jacobian[0]);
    let n = hex.positions.len();
    let mut active: Vec<bool> = roles
        .iter()
        .enumerate()
        .map(|(v, r)| *r != Role::Fixed && !adjacency.of(v).is_empty())
        .collect();
    let mut hints = vec![0usize; n];
    let mut crease_hint = 0usize;
    let mut origin: Vec<Option<(Vec3, f64)>> = vec![None; n];
    let mut sweeps = Sweeps {
        adjacency: &adjacency,
        query: query.as_ref(),
        floor,
        crease_floor: &crease_floor,
        hints: &mut hints,
        crease_hint: &mut crease_hint,
    };
    if sweep {
        sweeps.run(
            hex,
            &roles,
            &origin,
            &mut sj,
            &mut active,
            options,
            &mut out,
            cancelled,
        )?;
    }
    // Release the boundary of hexes left flat, and smooth them again.
    let flat: Vec<usize> = (0..hex.hexes.len())
        .filter(|&h| release && sj[h] <= RELEASE_BELOW)
        .collect();
    if !flat.is_empty() {
        let mut active = vec![false; n];
        for &h in &flat {
            for &v in &hex.hexes[h] {
                if roles[v] != Role::Free && origin[v].is_none() {
                    let reach = RELEASE_REACH * local_length(hex, adjacency.of(v), v);
                    origin[v] = Some((hex.positions[v], reach));
                    roles[v] = Role::Released;
                    out.released_vertices += 1;
                }
                for &(hh, _) in adjacency.of(v) {
                    for &u in &hex.hexes[hh] {
                        if roles[u] == Role::Free || roles[u] == Role::Released {
                            active[u] = true;
                        }
                    }
                }
            }
        }
        let release_options = SmoothOptions {
            global_sweeps: options.iterations,
            ..*options
        };
        sweeps.run(
            hex,
            &roles,
            &origin,
            &mut sj,
            &mut active,
            &release_options,
            &mut out,
            cancelled,
        )?;
        for (v, o) in origin.iter().enumerate() {
            if let Some((x0, _)) = o {
                out.max_release_distance =
                    out.max_release_distance.max((hex.positions[v] - x0).norm());
            }
        }
    }
    out.min_scaled_jacobian[1] = min_of(&sj);
    if let Some(query) = &query {
        for v in (0..n).filter(|&v| roles[v] == Role::Sliding) {
            let d = query.distance(&hex.positions[v], &mut hints[v]);
            out.max_sliding_distance = out.max_sliding_distance.max(d);
        }
    }
    Ok(out)
}

/// The state the sweeps of [`smooth`] share.
struct Sweeps<'a, 'q> {
    adjacency: &'a Adjacency,
    query: Option<&'a SurfaceQuery<'q>>,
    floor: f64,
    /// Per vertex, the crease distance it may not go below besides the gap.
    crease_floor: &'a [f64],
    hints: &'a mut Vec<usize>,
    crease_hint: &'a mut usize,
}

impl Sweeps<'_, '_> {
    fn project(&mut self, x: &Vec3, v: usize) -> (Vec3, Vec3) {
        self.query
            .expect("sliding vertices only with a surface")
            .project(x, &mut self.hints[v])
    }

    /// Up to `options.iterations` sweeps of vertex steps over `active`.
    #[allow(clippy::too_many_arguments)]
    fn run(
        &mut self,
        hex: &mut HexMesh,
        roles: &[Role],
        origin: &[Option<(Vec3, f64)>],
        sj: &mut [f64],
        active: &mut Vec<bool>,
        options: &SmoothOptions,
        out: &mut Smoothing,
        cancelled: &dyn Fn() -> Result<(), StageError>,
    ) -> Result<(), StageError> {
        let n = hex.positions.len();
        let mut active = std::mem::take(active);
        let shape_of =
            |hex: &HexMesh, h: usize| min_shape_ratio(&hex.hexes[h].map(|v| hex.positions[v]));
        // Each hex's worst frame, measured again only after a vertex of it
        // moved: the sweeps after the global ones move few vertices, and
        // measuring every hex each sweep was a twentieth of the smoothing.
        let mut shape: Vec<f64> = (0..hex.hexes.len()).map(|h| shape_of(hex, h)).collect();
        let mut stale = vec![false; hex.hexes.len()];
        // Hexes whose scaled Jacobian a step left unmeasured (at or above
        // the floor): measured at the start of the next sweep, before
        // anything but the floor test reads them.
        let mut unmeasured = vec![false; hex.hexes.len()];
        let mut shapes = Vec::new();
        let mean_of = |sj: &[f64]| sj.iter().sum::<f64>() / sj.len().max(1) as f64;
        let mut global_sweeps = options.global_sweeps;
        let mut mean = mean_of(sj);
        for sweep in 0..options.iterations {
            cancelled()?;
            measure(hex, sj, &mut unmeasured);
            // The mean before the last global sweep, against the mean after it.
            if sweep + 1 == global_sweeps {
                mean = mean_of(sj);
            } else if sweep == global_sweeps && global_sweeps < 2 * options.global_sweeps {
                let now = mean_of(sj);
                if now >= mean + MEAN_PROGRESS {
                    global_sweeps += 1;
                    mean = now;
                }
            }
            if sweep >= global_sweeps {
                restrict_to_bad(hex, self.adjacency, &sj, options.target, &mut active);
            }
            if !active.iter().any(|a| *a) {
                break;
            }
            out.sweeps += 1;
            if sweep < global_sweeps {
                out.global_sweeps += 1;
            }
            for (h, stale) in stale.iter_mut().enumerate().filter(|(_, s)| **s) {
                shape[h] = shape_of(hex, h);
                *stale = false;
            }
            let s_min = shape.iter().copied().fold(f64::INFINITY, f64::min);
            let eps = regularization(s_min);
            let mut next_active = vec![false; n];
            for v in 0..n {
                if !active[v] {
                    continue;
                }
                let around = self.adjacency.of(v);
                let x = hex.positions[v];
                let Some(step) = self.step(hex, around, v, &x, eps, roles) else {
                    continue;
                };
                let Some((y, new_sj)) = self.line_search(
                    hex,
                    around,
                    v,
                    &x,
                    &step,
                    eps,
                    origin,
                    roles,
                    sj,
                    &mut shapes,
                ) else {
                    continue;
                };
                for (&(hh, _), q) in around.iter().zip(new_sj) {
                    match q {
                        Some(q) => {
                            sj[hh] = q;
                            unmeasured[hh] = false;
                        }
                        None => unmeasured[hh] = true,
                    }
                    stale[hh] = true;
                }
                hex.positions[v] = y;
                out.accepted_steps += 1;
                if (y - x).norm() > REST * step.h {
                    next_active[v] = true;
                    for &(hh, _) in around {
                        for &u in &hex.hexes[hh] {
                            if roles[u] != Role::Fixed {
                                next_active[u] = true;
                            }
                        }
                    }
                }
            }
            active = next_active;
        }
        measure(hex, sj, &mut unmeasured);
        Ok(())
    }

    /// The step vertex `v` at `x` tries: the Newton direction of its local
    /// energy (along the surface for a sliding vertex), else steepest
    /// descent, capped at 0.3 local lengths; `None` at rest.
    fn step(
        &mut self,
        hex: &HexMesh,
        around: &[(usize, usize)],
        v: usize,
        x: &Vec3,
        eps: f64,
        roles: &[Role],
    ) -> Option<Step> {
        let (e0, g, hess) = local(hex, around, x, eps)?;
        let h = local_length(hex, around, v);
        // A vertex with no length around it (NaN or zero) cannot step,
        // and one whose energy a whole edge length would change by less
        // than STATIONARY (to first order) is at rest already.
        if h.is_nan() || h <= 0.0 || g.norm() * h <= STATIONARY * e0 {
            return None;
        }
        let normal = if roles[v] == Role::Sliding {
            Some(self.project(x, v).1)
        } else {
            None
        };
        let tangent = |d: Vec3| match normal {
            Some(n) => d - n * n.dot(&d),
            None => d,
        };
        let mut d = newton_direction(&hess, &g).map(tangent);
        let gt = tangent(g);
        if d.is_none_or(|d| d.dot(&gt) >= 0.0) {
            let len = gt.norm();
            if len == 0.0 {
                return None;
            }
            d = Some(-gt / len * (0.1 * h));
        }
        let mut d = d.expect("set above");
        let cap = 0.3 * h;
        if d.norm() > cap {
            d *= cap / d.norm();
        }
        Some(Step { energy: e0, h, d })
    }

    /// Halves `step` until the position lowers the local energy and keeps
    /// every hex around at or above the floor (a sliding vertex projected
    /// back, neither jumping to another sheet nor reaching a crease; a
    /// released one within its reach): that position and the new scaled
    /// Jacobians of the hexes around, or `None` after [`HALVINGS`] tries.
    #[allow(clippy::too_many_arguments)]
    fn line_search(
        &mut self,
        hex: &HexMesh,
        around: &[(usize, usize)],
        v: usize,
        x: &Vec3,
        step: &Step,
        eps: f64,
        origin: &[Option<(Vec3, f64)>],
        roles: &[Role],
        sj: &[f64],
        shapes: &mut Vec<f64>,
    ) -> Option<(Vec3, Vec<Option<f64>>)> {
        let Step { energy: e0, h, d } = *step;
        let mut t = 1.0;
        for _ in 0..HALVINGS {
            let mut y = x + d * t;
            if let Some((x0, reach)) = origin[v] {
                if (y - x0).norm() > reach {
                    t *= 0.5;
                    continue;
                }
            }
            if roles[v] == Role::Sliding {
                let mut hint = self.hints[v];
                y = self
                    .query
                    .expect("sliding vertices only with a surface")
                    .project(&y, &mut hint)
                    .0;
                // A projection far from the step jumped to another sheet.
                let jumped = (y - x).norm() > 2.0 * (d * t).norm() + 1e-12 * h;
                let guard = (CREASE_GAP * h).min(self.crease_floor[v]);
                let at_crease = self
                    .query
                    .is_some_and(|q| q.crease_distance(&y, self.crease_hint) < guard);
                if jumped || at_crease {
                    t *= 0.5;
                    continue;
                }
                self.hints[v] = hint;
            }
            if let Some(new_sj) = self.clears_floor(hex, around, &y, e0, eps, sj, shapes) {
                return Some((y, new_sj));
            }
            t *= 0.5;
        }
        None
    }

    /// Whether the vertex of `around` at `y` lowers its local energy below
    /// `e0` and keeps every hex around at or above the smaller of its scaled
    /// Jacobian and the floor; then the new scaled Jacobians, `None` for a
    /// hex at or above the floor whose moving frames' shape ratios already
    /// clear it (left unmeasured: that is most hexes, and measuring them
    /// was a seventh of the smoothing).
    #[allow(clippy::too_many_arguments)]
    fn clears_floor(
        &self,
        hex: &HexMesh,
        around: &[(usize, usize)],
        y: &Vec3,
        e0: f64,
        eps: f64,
        sj: &[f64],
        shapes: &mut Vec<f64>,
    ) -> Option<Vec<Option<f64>>> {
        shapes.clear();
        let mut e = 0.0;
        for &(h, k) in around {
            let (eh, shape) = corner_energy_and_shape(&corners(hex, h, k, y), eps, k)?;
            e += eh;
            shapes.push(shape);
        }
        if e >= e0 {
            return None;
        }
        around
            .iter()
            .zip(shapes.iter())
            .map(|(&(hh, k), &shape)| {
                if sj[hh] >= self.floor && shape >= self.floor + SHAPE_MARGIN {
                    return Some(None);
                }
                let q = hex_scaled_jacobian(&corners(hex, hh, k, y));
                (q >= sj[hh].min(self.floor)).then_some(Some(q))
            })
            .collect()
    }
}

/// A vertex's tried step: its local energy before, its local length, the
/// displacement at full length.
#[derive(Debug, Clone, Copy)]
struct Step {
    energy: f64,
    h: f64,
    d: Vec3,
}

/// Measures the scaled Jacobian of the hexes marked `unmeasured`.
fn measure(hex: &HexMesh, sj: &mut [f64], unmeasured: &mut [bool]) {
    for (h, u) in unmeasured.iter_mut().enumerate().filter(|(_, u)| **u) {
        sj[h] = hex_scaled_jacobian(&hex.hexes[h].map(|v| hex.positions[v]));
        *u = false;
    }
}

/// Keeps only the active vertices within one ring of a hex below `target`.
fn restrict_to_bad(
    hex: &HexMesh,
    adjacency: &Adjacency,
    sj: &[f64],
    target: f64,
    active: &mut [bool],
) {
    let mut near = vec![false; hex.positions.len()];
    for (h, cell) in hex.hexes.iter().enumerate() {
        if sj[h] < target {
            for &v in cell {
                for &(hh, _) in adjacency.of(v) {
                    for &u in &hex.hexes[hh] {
                        near[u] = true;
                    }
                }
            }
        }
    }
    for (a, n) in active.iter_mut().zip(near) {
        *a &= n;
    }
}

/// The Newton step -H^-1 g; `None` where H is not positive definite.
fn newton_direction(hess: &Matrix3, g: &Vec3) -> Option<Vec3> {
    hess.cholesky().map(|c| -c.solve(g))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_meshes::{grid, mean_sj, min_sj, no_cancel, surface_of};

    #[test]
    fn an_inverted_interior_vertex_is_untangled_and_the_boundary_stays_put() {
        let mut hex = grid([4, 4, 4], 1.0);
        let boundary_before = hex.positions.clone();
        // Vertex (2, 2, 2) pushed past its neighbour (3, 2, 2): four hexes inverted.
        let v = 2 + 5 * (2 + 5 * 2);
        hex.positions[v] = Vec3::new(3.4, 2.1, 1.9);
        assert!(min_sj(&hex) < -0.1, "{}", min_sj(&hex));
        let s = smooth(&mut hex, None, &SmoothOptions::default(), &no_cancel).unwrap();
        assert!(min_sj(&hex) > 0.9, "min scaled Jacobian {}", min_sj(&hex));
        assert!(s.min_scaled_jacobian[1] > 0.9);
        assert_eq!(s.fixed_vertices, 125 - 27);
        for q in hex_boundary(&hex).quads {
            for u in q {
                assert_eq!(hex.positions[u], boundary_before[u]);
            }
        }
    }

    #[test]
    fn a_boundary_vertex_pushed_over_its_neighbour_slides_back_on_the_surface() {
        let mut hex = grid([4, 4, 2], 1.0);
        let surface = surface_of(&hex);
        // Vertex (2, 2, 2) of the top face, moved within the face past (3, 2, 2):
        // the two hexes below it turn inside out and two others go flat.
        let v = 2 + 5 * (2 + 5 * 2);
        hex.positions[v] = Vec3::new(3.3, 2.2, 2.0);
        assert!(min_sj(&hex) < -0.2, "{}", min_sj(&hex));
        let s = smooth(
            &mut hex,
            Some(&surface),
            &SmoothOptions::default(),
            &no_cancel,
        )
        .unwrap();
        assert!(min_sj(&hex) > 0.9, "min scaled Jacobian {}", min_sj(&hex));
        // Sliding vertices: the top and bottom face inside their creases (3 x 3 each)
        // and the sides (3 x 1 per side, between the top and bottom creases).
        assert_eq!(s.sliding_vertices, 2 * 9 + 4 * 3);
        // Stated tolerance: on the input surface to 1e-12 of the unit spacing.
        assert!((hex.positions[v].z - 2.0).abs() < 1e-12);
        assert!(s.max_sliding_distance < 1e-12, "{}", s.max_sliding_distance);
        assert!((hex.positions[v] - Vec3::new(2.0, 2.0, 2.0)).norm() < 0.1);
    }

    #[test]
    fn global_sweeps_go_on_while_the_mean_still_rises() {
        // Every interior vertex of a 6^3 grid shifted by a smooth field:
        // two global sweeps do not undo it, so more follow, at most two more.
        let mut hex = grid([6, 6, 6], 1.0);
        for p in hex.positions.iter_mut() {
            let interior = [p.x, p.y, p.z].iter().all(|c| *c > 0.5 && *c < 5.5);
            if interior {
                let s = (p.x * 0.5).sin() * (p.y * 0.5).sin() * (p.z * 0.5).sin();
                *p += Vec3::new(0.45, -0.3, 0.35) * s;
            }
        }
        let options = SmoothOptions {
            global_sweeps: 2,
            ..SmoothOptions::default()
        };
        let before = mean_sj(&hex);
        let s = smooth(&mut hex, None, &options, &no_cancel).unwrap();
        assert!(s.global_sweeps > 2 && s.global_sweeps <= 4, "{s:?}");
        assert!(
            mean_sj(&hex) > before + 0.02,
            "{before} -> {}",
            mean_sj(&hex)
        );
    }

    #[test]
    fn the_reported_minimum_is_the_smoothed_meshs_though_steps_skip_measuring() {
        // Steps leave hexes whose moving frames clear the floor unmeasured;
        // the reported minimum must still be the mesh's exact one.
        let mut hex = grid([5, 5, 3], 1.0);
        let surface = surface_of(&hex);
        for (i, p) in hex.positions.iter_mut().enumerate() {
            let interior =
                p.x > 0.5 && p.x < 4.5 && p.y > 0.5 && p.y < 4.5 && p.z > 0.5 && p.z < 2.5;
            if interior {
                let t = i as f64;
                *p += Vec3::new((t * 0.7).sin(), (t * 1.3).cos(), (t * 0.4).sin()) * 0.3;
            }
        }
        // Few sweeps, so the last one still moves vertices.
        let options = SmoothOptions {
            iterations: 2,
            global_sweeps: 2,
            ..SmoothOptions::default()
        };
        let s = smooth(&mut hex, Some(&surface), &options, &no_cancel).unwrap();
        assert_eq!(s.sweeps, 2);
        assert!(s.min_scaled_jacobian[1] > s.min_scaled_jacobian[0]);
        assert_eq!(s.min_scaled_jacobian[1], min_sj(&hex));
    }

    #[test]
    fn a_boundary_vertex_just_off_a_crease_slides_away_from_it_never_nearer() {
        let mut hex = grid([4, 4, 2], 1.0);
        let surface = surface_of(&hex);
        // Vertex (1, 2, 2) of the top face, pushed to 0.1 from the crease
        // x = 0 of the top face (within the gap: it used to stay there).
        let v = 1 + 5 * (2 + 5 * 2);
        hex.positions[v] = Vec3::new(0.1, 2.0, 2.0);
        let before = min_sj(&hex);
        let s = smooth(
            &mut hex,
            Some(&surface),
            &SmoothOptions::default(),
            &no_cancel,
        )
        .unwrap();
        let p = hex.positions[v];
        assert!(p.x > 0.5, "slid away from the crease: {p:?}");
        assert!((p.z - 2.0).abs() < 1e-12, "on the surface: {p:?}");
        assert!(min_sj(&hex) > before + 0.3, "{before} -> {}", min_sj(&hex));
        // The on-crease vertices stay: the 16 around the top face, the 16
        // around the bottom and the middle vertices of the 4 vertical edges.
        assert_eq!(s.fixed_vertices, 2 * 16 + 4);
    }

    #[test]
    fn a_hex_flat_against_the_surface_gets_its_boundary_released_and_opens() {
        // Three cubes in a row; the last one's far side folded into the front
        // plane: its corners at x = 3 have all three edges in the plane y = 0,
        // so it is flat with every vertex on the surface (or on a crease).
        let mut hex = grid([3, 1, 1], 1.0);
        for v in 0..hex.positions.len() {
            let p = hex.positions[v];
            if p.x == 3.0 && p.y == 1.0 {
                hex.positions[v] = Vec3::new(4.0, 0.0, p.z);
            }
        }
        let surface = surface_of(&hex);
        let before = hex.positions.clone();
        assert!(min_sj(&hex) <= 0.0, "{}", min_sj(&hex));
        smooth(
            &mut hex,
            Some(&surface),
            &SmoothOptions::default(),
            &no_cancel,
        )
        .unwrap();
        assert!(
            min_sj(&hex) <= 0.0,
            "on the surface it stays flat: {}",
            min_sj(&hex)
        );
        let s = release_flat(
            &mut hex,
            Some(&surface),
            &SmoothOptions::default(),
            &no_cancel,
        )
        .unwrap();
        assert!(min_sj(&hex) > 0.0, "min scaled Jacobian {}", min_sj(&hex));
        assert!(s.released_vertices >= 2, "{s:?}");
        assert!(s.max_release_distance > 0.0);
        for (v, p) in hex.positions.iter().enumerate() {
            // Nothing moves further than the reach of a released vertex.
            assert!(
                (p - before[v]).norm() <= RELEASE_REACH * 1.5 + 1e-9,
                "vertex {v} moved {}",
                (p - before[v]).norm()
            );
        }
        // The first two cubes, never flat, keep their boundary on the surface.
        assert_eq!(hex.positions[0], before[0]);
    }
}
