//! Sec. 7.2: the chart of every tet, the exact maps between the charts of
//! adjacent tets, and facet planes evaluated once per facet.
//!
//! Across a facet that is not cut, two tets share the facet's chart vertices;
//! across a cut facet, the transition of its patch maps the `from` side's chart
//! to the `to` side's. Grid points must map to grid points exactly, so
//! transitions are held as signed permutations with integer shifts
//! ([`GridMap`]), exact on integers and half-integers.
//!
//! Every point-in-tet decision goes through [`TetCharts::height`], which
//! evaluates the plane of a facet in one canonical chart from the facet's own
//! vertices in a fixed order: the two tets of a facet therefore see bitwise the
//! same signed distance, with opposite signs, and can never disagree on
//! whether a point lies on their common facet.

use polycube_mesh::{NONE, TetMesh, Vec3};
use polycube_pipeline::{Cut, StageError, Transition};

/// A translation is accepted as integral when it is this close to an integer;
/// quantization makes translations integral up to solver round-off (~1e-9), so
/// anything further off means quantization has not run.
pub const INTEGRAL_TRANSLATION_TOLERANCE: f64 = 1e-3;

/// Coordinates beyond this magnitude do not fit the `i32` grid keys with room
/// for shifts; no sensible hex mesh comes near (it would need 2^29 hexes per axis).
pub const MAX_COORDINATE: f64 = (1u64 << 29) as f64;

/// x -> R x + s with R a signed permutation (a cube rotation) and s integral:
/// a transition restricted to what maps the grid onto itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GridMap {
    /// Row i of R has its one nonzero entry in column `column[i]`.
    column: [u8; 3],
    /// That entry, +1 or -1.
    sign: [i8; 3],
    /// The integral translation.
    shift: [i64; 3],
}

impl GridMap {
    /// The identity.
    pub const IDENTITY: GridMap = GridMap {
        column: [0, 1, 2],
        sign: [1, 1, 1],
        shift: [0, 0, 0],
    };

    /// The transition as a grid map, or an error naming how far its
    /// translation is from integral.
    pub fn from_transition(t: &Transition) -> Result<GridMap, f64> {
        let m = t.rotation.matrix();
        let mut map = GridMap::IDENTITY;
        for i in 0..3 {
            let j = (0..3).find(|&j| m[(i, j)] != 0.0).unwrap_or(i);
            map.column[i] = j as u8;
            map.sign[i] = if m[(i, j)] < 0.0 { -1 } else { 1 };
        }
        let mut worst: f64 = 0.0;
        for i in 0..3 {
            let s = t.translation[i];
            if !s.is_finite() || s.abs() > MAX_COORDINATE {
                return Err(f64::INFINITY);
            }
            worst = worst.max((s - s.round()).abs());
            map.shift[i] = s.round() as i64;
        }
        if worst > INTEGRAL_TRANSLATION_TOLERANCE {
            Err(worst)
        } else {
            Ok(map)
        }
    }

    /// Applies the map to a point; exact on integer and half-integer points.
    pub fn apply(&self, x: &Vec3) -> Vec3 {
        Vec3::from_fn(|i, _| {
            self.sign[i] as f64 * x[self.column[i] as usize] + self.shift[i] as f64
        })
    }

    /// Applies the map to a grid point; `None` if it leaves the key range.
    pub fn apply_grid(&self, q: [i32; 3]) -> Option<[i32; 3]> {
        let mut out = [0i32; 3];
        for i in 0..3 {
            let v = self.sign[i] as i64 * q[self.column[i] as usize] as i64 + self.shift[i];
            out[i] = i32::try_from(v).ok()?;
        }
        Some(out)
    }

    /// The inverse map: x = R^T (y - s).
    pub fn inverse(&self) -> GridMap {
        let mut inv = GridMap::IDENTITY;
        for i in 0..3 {
            let j = self.column[i] as usize;
            inv.column[j] = i as u8;
            inv.sign[j] = self.sign[i];
            inv.shift[j] = -(self.sign[i] as i64) * self.shift[i];
        }
        inv
    }

    /// Whether this is the identity.
    pub fn is_identity(&self) -> bool {
        *self == GridMap::IDENTITY
    }
}

/// The plane of one facet in its canonical chart.
#[derive(Debug, Clone, Copy)]
struct FacetPlane {
    /// The tet whose chart the plane is expressed in.
    tet: usize,
    /// The first vertex (lowest mesh vertex index) in that chart.
    origin: Vec3,
    /// (B - A) x (C - A) for the facet's vertices A, B, C in ascending mesh index.
    normal: Vec3,
    /// 1 / |normal|, or 0 for a facet of zero area in the map.
    inv_norm: f64,
}

/// What a tet looks like in the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TetState {
    /// Positively oriented: covers its part of the domain.
    Positive,
    /// Negatively oriented: a fold of the map.
    Inverted,
    /// Some corner lies within the tolerance of its opposite facet's plane:
    /// too flat for a point-in-tet test to mean anything; skipped.
    Degenerate,
}

/// The map restricted to each tet, with the exact maps between the charts of
/// adjacent tets and the facet planes every point test uses.
#[derive(Debug, Clone)]
pub struct TetCharts {
    /// f at the four corners of each tet, in its own chart.
    pub corners: Vec<[Vec3; 4]>,
    /// `cross[t][k]` maps tet t's chart to the chart of its neighbour across face k.
    pub cross: Vec<[GridMap; 4]>,
    /// Orientation class of each tet.
    pub state: Vec<TetState>,
    /// Height of each corner over its opposite facet (grid units; signed so
    /// that it is positive for every tet that is not degenerate).
    pub heights: Vec<[f64; 4]>,
    /// +1 or -1 per tet face: the sign turning the facet's canonical plane
    /// value into a distance that is positive inside the tet.
    side: Vec<[f64; 4]>,
    planes: Vec<FacetPlane>,
    /// `tet_facets` and `tet_neighbors` of the mesh, for walks.
    pub neighbors: Vec<[usize; 4]>,
    /// The facet of each tet face.
    pub facets: Vec<[usize; 4]>,
    /// Largest |f_to - transition(f_from)| over the vertices of cut facets: how
    /// well the map honours its own transitions.
    pub cut_mismatch: f64,
    /// Largest distance of a transition translation from an integer.
    pub translation_rounding: f64,
}

impl TetCharts {
    /// Builds the charts of `map` (one position per chart vertex of `cut`),
    /// with `tolerance` (grid units) as the flatness below which a tet is
    /// degenerate.
    pub fn build(
        mesh: &TetMesh,
        cut: &Cut,
        transitions: &[Transition],
        map: &[Vec3],
        tolerance: f64,
    ) -> Result<TetCharts, StageError> {
        let conn = mesh.conn();
        let nt = mesh.tet_count();
        let chart = &cut.chart;
        if chart.tet_vertices.len() != nt {
            return Err(StageError::precondition(format!(
                "the cut's chart has {} tets but the mesh has {nt}: the cut belongs to another mesh",
                chart.tet_vertices.len()
            )));
        }
        if map.len() != chart.vertex_count() {
            return Err(StageError::precondition(format!(
                "the map has {} positions for {} chart vertices",
                map.len(),
                chart.vertex_count()
            )));
        }
        if let Some(v) = map
            .iter()
            .position(|p| p.iter().any(|x| !x.is_finite() || x.abs() > MAX_COORDINATE))
        {
            return Err(StageError::precondition(format!(
                "the map at chart vertex {v} is {:?}: not finite, or beyond {MAX_COORDINATE} grid units",
                map[v].as_slice()
            )));
        }
        if cut.sides.len() != cut.cut_facets.len() || cut.patch_of.len() != cut.cut_facets.len() {
            return Err(StageError::precondition(
                "the cut's sides or patches do not match its cut facets",
            ));
        }
        if transitions.len() < cut.patch_count {
            return Err(StageError::precondition(format!(
                "{} transitions for {} cut patches: run hard_align and quantize",
                transitions.len(),
                cut.patch_count
            )));
        }
        let mut grid_maps = Vec::with_capacity(transitions.len());
        let mut translation_rounding: f64 = 0.0;
        for (p, t) in transitions.iter().enumerate() {
            match GridMap::from_transition(t) {
                Ok(m) => {
                    let s = t.translation;
                    translation_rounding = (0..3)
                        .map(|i| (s[i] - s[i].round()).abs())
                        .fold(translation_rounding, f64::max);
                    grid_maps.push(m);
                }
                Err(off) => {
                    return Err(StageError::precondition(format!(
                        "the transition of cut patch {p} has translation {:?}, {off:.3e} from integral: run quantize first",
                        t.translation.as_slice()
                    )));
                }
            }
        }

        let corners: Vec<[Vec3; 4]> = chart
            .tet_vertices
            .iter()
            .map(|cv| cv.map(|v| map[v]))
            .collect();
        let mut cross = vec![[GridMap::IDENTITY; 4]; nt];
        let mut canonical = vec![NONE; conn.facets.len()];
        for (f, &[t0, _]) in conn.facet_tets.iter().enumerate() {
            canonical[f] = t0;
        }
        let mut cut_mismatch: f64 = 0.0;
        for (i, &f) in cut.cut_facets.iter().enumerate() {
            let [from, to] = cut.sides[i];
            let ft = conn.facet_tets.get(f).copied().unwrap_or([NONE, NONE]);
            if !(ft == [from, to] || ft == [to, from]) || cut.patch_of[i] >= grid_maps.len() {
                return Err(StageError::precondition(format!(
                    "cut facet {f} names tets {from} and {to}, or a missing patch: the cut belongs to another mesh"
                )));
            }
            let phi = grid_maps[cut.patch_of[i]];
            canonical[f] = from;
            let k_from = local_face(conn.tet_facets[from], f);
            let k_to = local_face(conn.tet_facets[to], f);
            cross[from][k_from] = phi;
            cross[to][k_to] = phi.inverse();
            for (a, &v) in mesh.tets()[from].iter().enumerate() {
                if let Some(b) = mesh.tets()[to].iter().position(|&w| w == v) {
                    let d = corners[to][b] - phi.apply(&corners[from][a]);
                    cut_mismatch = cut_mismatch.max(d.amax());
                }
            }
        }

        let planes: Vec<FacetPlane> = conn
            .facets
            .iter()
            .enumerate()
            .map(|(f, sorted)| {
                let c = canonical[f];
                let p = sorted
                    .map(|v| corners[c][mesh.tets()[c].iter().position(|&w| w == v).unwrap_or(0)]);
                let normal = (p[1] - p[0]).cross(&(p[2] - p[0]));
                let norm = normal.norm();
                FacetPlane {
                    tet: c,
                    origin: p[0],
                    normal,
                    inv_norm: if norm > 0.0 { 1.0 / norm } else { 0.0 },
                }
            })
            .collect();

        let mut charts = TetCharts {
            corners,
            cross,
            state: vec![TetState::Positive; nt],
            heights: vec![[0.0; 4]; nt],
            side: vec![[1.0; 4]; nt],
            planes,
            neighbors: conn.tet_neighbors.clone(),
            facets: conn.tet_facets.clone(),
            cut_mismatch,
            translation_rounding,
        };
        for t in 0..nt {
            let u = charts.corners[t];
            let volume = (u[1] - u[0]).cross(&(u[2] - u[0])).dot(&(u[3] - u[0]));
            let mut heights = [0.0; 4];
            for k in 0..4 {
                let raw = charts.plane_value(t, k, &u[k]);
                charts.side[t][k] = if raw < 0.0 { -1.0 } else { 1.0 };
                heights[k] = raw.abs();
            }
            charts.heights[t] = heights;
            charts.state[t] = if heights.iter().any(|&h| h <= tolerance) {
                TetState::Degenerate
            } else if volume > 0.0 {
                TetState::Positive
            } else {
                TetState::Inverted
            };
        }
        Ok(charts)
    }

    /// Number of tets.
    pub fn tet_count(&self) -> usize {
        self.corners.len()
    }

    /// The signed distance of `x` (in tet t's chart) from the plane of face k,
    /// in the facet's canonical orientation.
    fn plane_value(&self, t: usize, k: usize, x: &Vec3) -> f64 {
        let plane = &self.planes[self.facets[t][k]];
        let x = if plane.tet == t {
            *x
        } else {
            self.cross[t][k].apply(x)
        };
        plane.normal.dot(&(x - plane.origin)) * plane.inv_norm
    }

    /// Distance of `x` (in tet t's chart) from face k's plane, positive on
    /// the side of the tet: the same number, negated, that the neighbour
    /// across face k computes for the same point.
    pub fn height(&self, t: usize, k: usize, x: &Vec3) -> f64 {
        self.side[t][k] * self.plane_value(t, k, x)
    }

    /// The local face of `t`'s neighbour `n` that `t`'s face `k` is.
    pub fn entry_face(&self, t: usize, k: usize) -> usize {
        local_face(self.facets[self.neighbors[t][k]], self.facets[t][k])
    }

    /// Barycentric coordinates of `x` in tet t's chart, from the facet heights.
    pub fn barycentric(&self, t: usize, x: &Vec3) -> [f64; 4] {
        let h = self.heights[t];
        std::array::from_fn(|k| {
            if h[k] > 0.0 {
                self.height(t, k, x) / h[k]
            } else {
                0.0
            }
        })
    }
}

/// The local index of facet `f` among a tet's four facets.
fn local_face(tet_facets: [usize; 4], f: usize) -> usize {
    tet_facets.iter().position(|&g| g == f).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use polycube_pipeline::CubeRotation;

    #[test]
    fn grid_maps_match_their_transition_and_invert_exactly() {
        for r in CubeRotation::all() {
            let t = Transition {
                rotation: r,
                translation: Vec3::new(3.0, -2.0, 7.0),
            };
            let m = GridMap::from_transition(&t).unwrap();
            let x = Vec3::new(0.5, -1.5, 2.25);
            let expected = r.matrix() * x + t.translation;
            assert_eq!(m.apply(&x), expected);
            assert_eq!(m.inverse().apply(&m.apply(&x)), x);
            let q = [4, -9, 1];
            assert_eq!(m.inverse().apply_grid(m.apply_grid(q).unwrap()), Some(q));
        }
    }

    #[test]
    fn a_fractional_translation_is_refused() {
        let t = Transition {
            rotation: CubeRotation::IDENTITY,
            translation: Vec3::new(0.5, 0.0, 0.0),
        };
        assert_eq!(GridMap::from_transition(&t), Err(0.5));
        let t = Transition {
            rotation: CubeRotation::IDENTITY,
            translation: Vec3::new(2.0 + 1e-9, 0.0, 0.0),
        };
        assert_eq!(GridMap::from_transition(&t).unwrap().shift, [2, 0, 0]);
    }
}
