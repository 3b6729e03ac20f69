//! The hexahedra (Lyon et al. 2016, specialized to polycube maps; Sec. 8):
//! one per unit cube of the domain.
//!
//! A cube whose centre (a half-integer point) lies in a positively oriented
//! tet becomes a hex. Its eight corners are reached by walking from that tet
//! along the straight segment from the centre to each corner, through mesh
//! adjacency, applying the transition at every cut facet crossed; the corner
//! is then looked up among the identified grid points of the tet the walk
//! ends in. Walking, not global coordinates, keeps the corners on the sheet
//! of the domain the centre lies in where the domain overlaps itself. A cube
//! seen from several tets (centre on a facet or edge) is kept once.

use std::collections::{HashMap, HashSet};

use polycube_mesh::{HexMesh, NONE, Vec3, union_find::UnionFind};
use polycube_pipeline::StageError;

use crate::grid_points::{GridEntry, GridPoints, lattice_range, locate};
use crate::tet_charts::{TetCharts, TetState};

/// Corner offsets of a unit cube in the `HexMesh` (Medit / VTK) order: the
/// bottom quad counter-clockwise seen from +z, then the top quad; (x, y, z)
/// edges at corner 0 form a right-handed frame, so hexes are positive in
/// parameter space.
pub const CUBE_CORNERS: [[i32; 3]; 8] = [
    [0, 0, 0],
    [1, 0, 0],
    [1, 1, 0],
    [0, 1, 0],
    [0, 0, 1],
    [1, 0, 1],
    [1, 1, 1],
    [0, 1, 1],
];

/// A walk longer than this many tets is abandoned: the segment is shorter
/// than one grid diagonal, so only a cycling walk in a broken map gets here.
pub const MAX_WALK_STEPS: usize = 10_000;

/// Why a corner could not be reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WalkFailure {
    /// The segment left the solid through a boundary facet.
    LeftDomain,
    /// No facet leads on, yet the tet does not hold the corner.
    Stuck,
    /// The walk exceeded [`MAX_WALK_STEPS`].
    TooLong,
}

/// The hexes and how extraction went.
#[derive(Debug, Clone, Default)]
pub struct HexCells {
    /// The hex mesh: only the vertices its hexes use.
    pub hex: HexMesh,
    /// (tet, centre) sightings of cube centres in positive tets.
    pub centre_sightings: usize,
    /// Distinct cubes after joining sightings across facets (a centre on a
    /// facet, edge or vertex is seen from every tet around it).
    pub cubes: usize,
    /// Cubes whose corners repeat another cube's: a centre seen twice
    /// without a facet path between the sightings (should be 0).
    pub duplicate_cubes: usize,
    /// Cubes dropped because no sighting reached all corners, by reason of
    /// the last failure: left the domain, stuck, too long.
    pub unresolved_cubes: [usize; 3],
    /// Cubes dropped because two corners are the same grid point.
    pub collapsed_cubes: usize,
    /// Cube centres found in inverted tets (folds of the map), which make no hex.
    pub centres_in_inverted_tets: usize,
    /// The longest walk, in tets crossed.
    pub longest_walk: usize,
    /// Per hex, the tet it was built from and its cube's min corner in
    /// that tet's chart, so later walks (to the boundary) can start there.
    pub sightings: Vec<(u32, [i32; 3])>,
}

impl HexCells {
    /// All cubes dropped for an unreachable corner.
    pub fn unresolved_total(&self) -> usize {
        self.unresolved_cubes.iter().sum()
    }
}

/// Walks from `x` in tet `t` towards grid point `q` (both in t's chart) and
/// returns the identified vertex at q with the number of tets crossed.
fn walk_to_corner(
    charts: &TetCharts,
    points: &GridPoints,
    tolerance: f64,
    mut t: usize,
    mut x: Vec3,
    mut q: [i32; 3],
) -> Result<(u32, usize), WalkFailure> {
    let mut entry: Option<usize> = None;
    for step in 0..MAX_WALK_STEPS {
        if let Some(v) = points.vertex_at(t, q) {
            return Ok((v, step));
        }
        let target = Vec3::new(q[0] as f64, q[1] as f64, q[2] as f64);
        let heights: [f64; 4] = std::array::from_fn(|k| charts.height(t, k, &target));
        // The corner on a face of a tet that does not list it (a degenerate
        // tet, skipped by the point search): its neighbour there does.
        for k in (0..4).filter(|&k| heights[k].abs() <= tolerance) {
            let n = charts.neighbors[t][k];
            if n == NONE {
                continue;
            }
            if let Some(v) = charts.cross[t][k]
                .apply_grid(q)
                .and_then(|qn| points.vertex_at(n, qn))
            {
                return Ok((v, step + 1));
            }
        }
        // Leave through the face the segment x -> target crosses first.
        let mut exit: Option<(usize, f64)> = None;
        for (k, &hq) in heights.iter().enumerate() {
            if entry == Some(k) {
                continue;
            }
            let hx = charts.height(t, k, &x);
            if hq < 0.0 && hq < hx {
                let s = hx / (hx - hq);
                if exit.is_none_or(|(_, best)| s < best) {
                    exit = Some((k, s));
                }
            }
        }
        let Some((k, _)) = exit else {
            return Err(WalkFailure::Stuck);
        };
        let n = charts.neighbors[t][k];
        if n == NONE {
            return Err(WalkFailure::LeftDomain);
        }
        let m = charts.cross[t][k];
        if !m.is_identity() {
            x = m.apply(&x);
            q = m.apply_grid(q).ok_or(WalkFailure::LeftDomain)?;
        }
        entry = Some(charts.entry_face(t, k));
        t = n;
    }
    Err(WalkFailure::TooLong)
}

/// The corners of the cube with min corner `m` seen from tet `t` (centre in
/// t's chart), as identified grid points, with the longest walk taken.
fn cube_corners(
    charts: &TetCharts,
    points: &GridPoints,
    tolerance: f64,
    t: usize,
    m: [i32; 3],
) -> Result<([u32; 8], usize), WalkFailure> {
    let centre = Vec3::new(m[0] as f64 + 0.5, m[1] as f64 + 0.5, m[2] as f64 + 0.5);
    let mut corners = [0u32; 8];
    let mut longest = 0;
    for (c, offset) in CUBE_CORNERS.iter().enumerate() {
        let q = [m[0] + offset[0], m[1] + offset[1], m[2] + offset[2]];
        let (v, steps) = walk_to_corner(charts, points, tolerance, t, centre, q)?;
        corners[c] = v;
        longest = longest.max(steps);
    }
    Ok((corners, longest))
}

/// Builds one hex per unit cube of the domain whose centre lies in a
/// positive tet and whose corners are all reachable; `cancelled` is polled.
///
/// Centre sightings are joined across facets like grid points, so a cube is
/// built once, from the first sighting whose walks all succeed.
pub fn extract_cells(
    charts: &TetCharts,
    points: &GridPoints,
    tolerance: f64,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<HexCells, StageError> {
    let mut cells = HexCells::default();
    let mut sightings: Vec<GridEntry> = Vec::new();
    for t in 0..charts.tet_count() {
        if t % 4096 == 0 {
            cancelled()?;
        }
        let state = charts.state[t];
        if state == TetState::Degenerate {
            continue;
        }
        let [rx, ry, rz] = lattice_range(&charts.corners[t], 0.5, tolerance);
        for i in rx {
            for j in ry.clone() {
                for k in rz.clone() {
                    let centre = Vec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5);
                    let Some(on_faces) = locate(charts, t, &centre, tolerance) else {
                        continue;
                    };
                    if state == TetState::Inverted {
                        cells.centres_in_inverted_tets += 1;
                    } else {
                        sightings.push(GridEntry {
                            tet: t as u32,
                            point: [i, j, k],
                            on_faces,
                        });
                    }
                }
            }
        }
    }
    cells.centre_sightings = sightings.len();
    // Sightings are keyed by the cube's min corner; a grid map sends the
    // centre (exact on half-integers) to the neighbour's centre, whose floor
    // is its min corner there.
    let index: HashMap<(u32, [i32; 3]), u32> = sightings
        .iter()
        .enumerate()
        .map(|(i, e)| ((e.tet, e.point), i as u32))
        .collect();
    let mut uf = UnionFind::new(sightings.len());
    for (i, e) in sightings.iter().enumerate() {
        let t = e.tet as usize;
        for k in (0..4).filter(|k| e.on_faces & (1 << k) != 0) {
            let n = charts.neighbors[t][k];
            if n == NONE {
                continue;
            }
            let centre = Vec3::new(
                e.point[0] as f64 + 0.5,
                e.point[1] as f64 + 0.5,
                e.point[2] as f64 + 0.5,
            );
            let c = charts.cross[t][k].apply(&centre);
            let m = [c.x.floor() as i32, c.y.floor() as i32, c.z.floor() as i32];
            if let Some(&j) = index.get(&(n as u32, m)) {
                uf.union(i, j as usize);
            }
        }
    }
    let (class_of, classes) = uf.labels();
    cells.cubes = classes;
    cancelled()?;

    // Resolve each cube from its sightings in order, until one succeeds.
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); classes];
    for (i, &c) in class_of.iter().enumerate() {
        members[c].push(i);
    }
    let mut seen: HashSet<[u32; 8]> = HashSet::new();
    let mut hexes: Vec<[u32; 8]> = Vec::new();
    for (c, list) in members.iter().enumerate() {
        if c % 4096 == 0 {
            cancelled()?;
        }
        let mut result = Err(WalkFailure::Stuck);
        let mut from = 0;
        for &i in list {
            result = cube_corners(
                charts,
                points,
                tolerance,
                sightings[i].tet as usize,
                sightings[i].point,
            );
            if result.is_ok() {
                from = i;
                break;
            }
        }
        let corners = match result {
            Ok((corners, longest)) => {
                cells.longest_walk = cells.longest_walk.max(longest);
                corners
            }
            Err(why) => {
                cells.unresolved_cubes[why as usize] += 1;
                continue;
            }
        };
        let mut key = corners;
        key.sort_unstable();
        if key.windows(2).any(|w| w[0] == w[1]) {
            cells.collapsed_cubes += 1;
        } else if seen.insert(key) {
            hexes.push(corners);
            cells
                .sightings
                .push((sightings[from].tet, sightings[from].point));
        } else {
            cells.duplicate_cubes += 1;
        }
    }
    cancelled()?;

    // Keep only the vertices hexes use, numbered in order of first use.
    let mut new_index = vec![u32::MAX; points.vertex_count()];
    let mut positions = Vec::new();
    let hexes = hexes
        .iter()
        .map(|h| {
            h.map(|v| {
                let slot = &mut new_index[v as usize];
                if *slot == u32::MAX {
                    *slot = positions.len() as u32;
                    positions.push(points.positions[v as usize]);
                }
                *slot as usize
            })
        })
        .collect();
    cells.hex = HexMesh::new(positions, hexes);
    Ok(cells)
}
