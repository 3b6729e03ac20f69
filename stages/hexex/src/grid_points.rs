//! The vertices of the hex mesh (Lyon et al. 2016, specialized to polycube
//! maps; Sec. 8): integer grid points found per tet in its own chart,
//! identified across tets through mesh adjacency.
//!
//! A grid point lying on a facet of tet t is the same point as its image in
//! the neighbour across that facet: the same integer coordinates through a
//! facet that is not cut, the patch transition's image through a cut facet.
//! Points are joined by union-find over (tet, integer point) keys, so a
//! point on an edge or a vertex is joined around the whole star through the
//! facets. Points are never identified by their parameter coordinates alone:
//! where the domain overlaps itself (a coil winding over itself) two sheets
//! hold the same coordinates and different vertices.

use std::collections::HashMap;

use polycube_mesh::{NONE, TetMesh, Vec3, union_find::UnionFind};
use polycube_pipeline::StageError;

use crate::tet_charts::{TetCharts, TetState};

/// Default point-in-tet tolerance in grid units (the grid spacing is 1).
///
/// A point within this distance of a facet's plane counts as on the facet.
/// Quantized maps put boundary vertices on their integer planes up to solver
/// round-off (about 1e-9 for coordinates up to 1e3), which this tolerance
/// must swallow, while distinct grid points are at least 1 apart and real
/// tets are far thicker: 1e-6 sits three orders above the first and six
/// below the second.
pub const DEFAULT_TOLERANCE: f64 = 1e-6;

/// Factor on the tolerance with which the neighbour across a facet is asked
/// again for a facet point it did not find. Where a mesh vertex sits a
/// tolerance's width off a grid point (repair moves vertices by ~1e-6 grid
/// units), the tets around it disagree: some hold the point, some miss it
/// by a hair, and the ones that hold it need not be facet-connected, which
/// would split one hex vertex in two (a slit in the hex mesh). The point
/// asked for is the image of one the facet already holds, so accepting it
/// 1e-3 grid units outside cannot join two different points (they are 1 apart).
pub const SECOND_CHANCE: f64 = 1e3;

/// One grid point as seen from one tet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GridEntry {
    /// The tet.
    pub tet: u32,
    /// Integer coordinates in the tet's chart.
    pub point: [i32; 3],
    /// Bit k set when the point lies on face k (within the tolerance).
    pub on_faces: u8,
}

/// The identified grid points of a map.
#[derive(Debug, Clone)]
pub struct GridPoints {
    /// Every (tet, point) found, in tet order, then the points neighbours
    /// found on a second chance ([`SECOND_CHANCE`]).
    pub entries: Vec<GridEntry>,
    /// The identified point (hex vertex candidate) of each entry.
    pub vertex_of: Vec<u32>,
    /// The preimage in the input of each identified point.
    pub positions: Vec<Vec3>,
    /// Facet points whose neighbour did not find the mapped point, even on a
    /// second chance: where the point tests of two tets disagree (should be 0).
    pub unmatched_facet_points: usize,
    /// Tets skipped as degenerate in the map.
    pub degenerate_tets: usize,
    /// Tets with negative orientation in the map (searched all the same).
    pub inverted_tets: usize,
    index: HashMap<(u32, [i32; 3]), u32>,
}

impl GridPoints {
    /// The identified point at integer coordinates `q` of tet `t`'s chart, if found.
    pub fn vertex_at(&self, t: usize, q: [i32; 3]) -> Option<u32> {
        self.index
            .get(&(t as u32, q))
            .map(|&e| self.vertex_of[e as usize])
    }

    /// Number of identified points.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }
}

/// Integer points q with lo - tol <= q <= hi + tol per axis, shifted by
/// `offset` (0 for grid points, 0.5 for cube centres).
pub(crate) fn lattice_range(
    corners: &[Vec3; 4],
    offset: f64,
    tolerance: f64,
) -> [std::ops::RangeInclusive<i32>; 3] {
    std::array::from_fn(|i| {
        let lo = corners.iter().map(|c| c[i]).fold(f64::INFINITY, f64::min);
        let hi = corners
            .iter()
            .map(|c| c[i])
            .fold(f64::NEG_INFINITY, f64::max);
        ((lo - offset - tolerance).ceil() as i32)..=((hi - offset + tolerance).floor() as i32)
    })
}

/// Whether `x` lies in tet `t` (every facet height >= -tolerance), with the
/// faces it lies on.
pub(crate) fn locate(charts: &TetCharts, t: usize, x: &Vec3, tolerance: f64) -> Option<u8> {
    let mut on = 0u8;
    for k in 0..4 {
        let h = charts.height(t, k, x);
        if h < -tolerance {
            return None;
        }
        if h <= tolerance {
            on |= 1 << k;
        }
    }
    Some(on)
}

/// Finds the grid points of every tet that is not degenerate, joins them
/// across facets and places each identified point in the input.
/// `limit` bounds the number of lattice points examined (a map at an absurd
/// scale fails instead of running for hours); `cancelled` is polled.
pub fn find_grid_points(
    mesh: &TetMesh,
    charts: &TetCharts,
    tolerance: f64,
    limit: u64,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<GridPoints, StageError> {
    let mut entries = Vec::new();
    let mut examined: u64 = 0;
    let (mut degenerate_tets, mut inverted_tets) = (0, 0);
    for t in 0..charts.tet_count() {
        match charts.state[t] {
            TetState::Degenerate => {
                degenerate_tets += 1;
                continue;
            }
            TetState::Inverted => inverted_tets += 1,
            TetState::Positive => {}
        }
        if t % 4096 == 0 {
            cancelled()?;
        }
        let [rx, ry, rz] = lattice_range(&charts.corners[t], 0.0, tolerance);
        examined +=
            rx.clone().count() as u64 * ry.clone().count() as u64 * rz.clone().count() as u64;
        if examined > limit {
            return Err(StageError::Failed(format!(
                "more than {limit} lattice points to examine: the map's scale is far too large for a hex mesh"
            )));
        }
        for x in rx {
            for y in ry.clone() {
                for z in rz.clone() {
                    let q = Vec3::new(x as f64, y as f64, z as f64);
                    if let Some(on_faces) = locate(charts, t, &q, tolerance) {
                        entries.push(GridEntry {
                            tet: t as u32,
                            point: [x, y, z],
                            on_faces,
                        });
                    }
                }
            }
        }
    }
    cancelled()?;

    let mut index: HashMap<(u32, [i32; 3]), u32> = entries
        .iter()
        .enumerate()
        .map(|(i, e)| ((e.tet, e.point), i as u32))
        .collect();
    // Entries the loop appends (a neighbour's second chance) are joined in
    // turn, so the loop runs to the end of the growing list.
    let mut joins: Vec<(usize, usize)> = Vec::new();
    let mut unmatched_facet_points = 0;
    let mut i = 0;
    while i < entries.len() {
        let e = entries[i];
        let t = e.tet as usize;
        for k in 0..4 {
            if e.on_faces & (1 << k) == 0 {
                continue;
            }
            let n = charts.neighbors[t][k];
            if n == NONE || charts.state[n] == TetState::Degenerate {
                continue;
            }
            let Some(q) = charts.cross[t][k].apply_grid(e.point) else {
                unmatched_facet_points += 1;
                continue;
            };
            let j = match index.get(&(n as u32, q)) {
                Some(&j) => j as usize,
                None => {
                    let x = Vec3::new(q[0] as f64, q[1] as f64, q[2] as f64);
                    let Some(on_faces) = locate(charts, n, &x, SECOND_CHANCE * tolerance) else {
                        unmatched_facet_points += 1;
                        continue;
                    };
                    entries.push(GridEntry {
                        tet: n as u32,
                        point: q,
                        on_faces,
                    });
                    index.insert((n as u32, q), (entries.len() - 1) as u32);
                    entries.len() - 1
                }
            };
            joins.push((i, j));
        }
        i += 1;
    }
    let mut uf = UnionFind::new(entries.len());
    for (a, b) in joins {
        uf.union(a, b);
    }
    let (labels, count) = uf.labels();
    let vertex_of: Vec<u32> = labels.iter().map(|&l| l as u32).collect();

    // Place each point from the tet it lies deepest in: tolerance-accepted
    // points slightly outside a tet would otherwise extrapolate.
    let mut best = vec![(f64::NEG_INFINITY, Vec3::zeros()); count];
    for (i, e) in entries.iter().enumerate() {
        let t = e.tet as usize;
        let q = Vec3::new(e.point[0] as f64, e.point[1] as f64, e.point[2] as f64);
        let mut lambda = charts.barycentric(t, &q);
        let depth = lambda.iter().copied().fold(f64::INFINITY, f64::min);
        let slot = &mut best[vertex_of[i] as usize];
        if depth > slot.0 {
            for l in &mut lambda {
                *l = l.max(0.0);
            }
            let sum: f64 = lambda.iter().sum();
            let p = mesh.tet_points(t);
            let position = if sum > 0.0 {
                (0..4).map(|k| p[k] * (lambda[k] / sum)).sum()
            } else {
                p.iter().sum::<Vec3>() / 4.0
            };
            *slot = (depth, position);
        }
    }
    Ok(GridPoints {
        entries,
        vertex_of,
        positions: best.into_iter().map(|(_, p)| p).collect(),
        unmatched_facet_points,
        degenerate_tets,
        inverted_tets,
        index,
    })
}
