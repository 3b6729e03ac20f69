//! The input boundary the smoothing keeps boundary vertices on (Sec. 10):
//! its triangles, for the closest-point projection of sliding vertices, and
//! its creases (edges whose two triangles meet at more than the feature
//! angle), near which a vertex stays fixed so sharp edges and corners of the
//! input stay sharp in the hex mesh.
//!
//! Creases come from the input, not from the hex boundary: a raw hex mesh
//! turns sharply where a polycube edge lies on a smooth part of the input,
//! exactly the places smoothing must be free to straighten.

use std::collections::{HashMap, HashSet};

use polycube_hexex::hausdorff::{Triangle, TriangleBvh, closest_point_on_triangle};
use polycube_mesh::{TetMesh, Vec3};

/// Default feature angle in degrees: input edges sharper than this are creases.
pub const DEFAULT_FEATURE_ANGLE: f64 = 35.0;

/// The input boundary: triangles and creases.
#[derive(Debug, Clone, Default)]
pub struct Surface {
    /// Boundary triangles.
    pub triangles: Vec<Triangle>,
    /// Crease segments, each as a degenerate triangle `[a, b, b]` so the
    /// triangle hierarchy finds the nearest one.
    pub creases: Vec<Triangle>,
    /// Corners: crease points where other than two creases meet, or where
    /// a crease turns by more than the feature angle, each as `[p, p, p]`.
    /// A vertex there keeps its place; elsewhere on a crease it may slide along it.
    pub corners: Vec<Triangle>,
    /// The creases as polylines from corner to corner; a closed loop without
    /// a corner is split in two halves, so every chain has two distinct ends.
    pub chains: Vec<Vec<Vec3>>,
}

impl Surface {
    /// The boundary of `mesh`, with creases at `feature_angle_deg`.
    pub fn of_input(mesh: &TetMesh, feature_angle_deg: f64) -> Surface {
        let triangles: Vec<[usize; 3]> = mesh.conn().boundary.iter().map(|b| b.vertices).collect();
        Surface::from_indexed(mesh.positions(), &triangles, feature_angle_deg)
    }

    /// A surface from indexed triangles (consistently oriented).
    pub fn from_indexed(
        positions: &[Vec3],
        triangles: &[[usize; 3]],
        feature_angle_deg: f64,
    ) -> Surface {
        let normal = |t: &[usize; 3]| {
            let [a, b, c] = t.map(|v| positions[v]);
            let n = (b - a).cross(&(c - a));
            let len = n.norm();
            if len > 0.0 { n / len } else { n }
        };
        let mut by_edge: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
        for (i, t) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                by_edge.entry((a.min(b), a.max(b))).or_default().push(i);
            }
        }
        let cos_limit = feature_angle_deg.to_radians().cos();
        let mut creases = Vec::new();
        let mut crease_ends: HashMap<usize, Vec<usize>> = HashMap::new();
        for (&(a, b), ts) in &by_edge {
            // An edge not in exactly two triangles is a crease of its own kind.
            let sharp = ts.len() != 2
                || normal(&triangles[ts[0]]).dot(&normal(&triangles[ts[1]])) < cos_limit;
            if sharp {
                creases.push([positions[a], positions[b], positions[b]]);
                crease_ends.entry(a).or_default().push(b);
                crease_ends.entry(b).or_default().push(a);
            }
        }
        let is_corner: HashMap<usize, bool> = crease_ends
            .iter()
            .map(|(&v, ends)| {
                let turn = || {
                    let d = |u: usize| (positions[u] - positions[v]).normalize();
                    // Straight on: the two segments point opposite ways.
                    -d(ends[0]).dot(&d(ends[1])) < cos_limit
                };
                (v, ends.len() != 2 || turn())
            })
            .collect();
        let mut corners: Vec<Triangle> = is_corner
            .iter()
            .filter(|(_, corner)| **corner)
            .map(|(v, _)| [positions[*v]; 3])
            .collect();
        sort_triangles(&mut corners);
        sort_triangles(&mut creases);
        let chains = crease_chains(&crease_ends, &is_corner)
            .into_iter()
            .map(|chain| chain.into_iter().map(|v| positions[v]).collect())
            .collect();
        Surface {
            triangles: triangles.iter().map(|t| t.map(|v| positions[v])).collect(),
            creases,
            corners,
            chains,
        }
    }
}

/// The crease graph `ends` (vertex to the crease vertices it is joined to)
/// as vertex chains from corner to corner, in a deterministic order; a
/// closed loop without a corner becomes two halves.
fn crease_chains(
    ends: &HashMap<usize, Vec<usize>>,
    is_corner: &HashMap<usize, bool>,
) -> Vec<Vec<usize>> {
    let mut vertices: Vec<usize> = ends.keys().copied().collect();
    vertices.sort_unstable();
    let mut walked: HashSet<(usize, usize)> = HashSet::new();
    let key = |a: usize, b: usize| (a.min(b), a.max(b));
    let mut chains = Vec::new();
    let walk = |start: usize, next: usize, walked: &mut HashSet<_>| {
        let mut chain = vec![start];
        let (mut previous, mut current) = (start, next);
        walked.insert(key(start, next));
        loop {
            chain.push(current);
            if is_corner[&current] || current == start {
                return chain;
            }
            // Not a corner: exactly two ends, one of them where it came from.
            let e = &ends[&current];
            let following = if e[0] == previous { e[1] } else { e[0] };
            if !walked.insert(key(current, following)) {
                return chain;
            }
            (previous, current) = (current, following);
        }
    };
    // Open chains first, from each corner; what is left are closed loops.
    for pass in [true, false] {
        for &v in &vertices {
            if is_corner[&v] != pass {
                continue;
            }
            let mut next: Vec<usize> = ends[&v].clone();
            next.sort_unstable();
            for n in next {
                if walked.contains(&key(v, n)) {
                    continue;
                }
                let chain = walk(v, n, &mut walked);
                if chain.first() == chain.last() && chain.len() > 3 {
                    let half = chain.len() / 2;
                    chains.push(chain[..=half].to_vec());
                    chains.push(chain[half..].to_vec());
                } else if chain.first() != chain.last() {
                    chains.push(chain);
                }
            }
        }
    }
    chains
}

/// Deterministic order, whatever the hash map's.
fn sort_triangles(triangles: &mut [Triangle]) {
    triangles.sort_by(|x, y| {
        let key = |t: &Triangle| [t[0].x, t[0].y, t[0].z, t[1].x, t[1].y, t[1].z];
        key(x)
            .iter()
            .zip(key(y).iter())
            .map(|(a, b)| a.total_cmp(b))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
}

/// Nearest-point queries on a [`Surface`].
pub struct SurfaceQuery<'a> {
    surface: &'a Surface,
    triangles: TriangleBvh<'a>,
    creases: TriangleBvh<'a>,
    corners: TriangleBvh<'a>,
}

impl<'a> SurfaceQuery<'a> {
    /// Builds the hierarchies.
    pub fn new(surface: &'a Surface) -> Self {
        SurfaceQuery {
            surface,
            triangles: TriangleBvh::new(&surface.triangles),
            creases: TriangleBvh::new(&surface.creases),
            corners: TriangleBvh::new(&surface.corners),
        }
    }

    /// The closest point of the surface to `x` and the unit normal of its
    /// triangle; `hint` as for [`TriangleBvh::distance`].
    pub fn project(&self, x: &Vec3, hint: &mut usize) -> (Vec3, Vec3) {
        if self.surface.triangles.is_empty() {
            return (*x, Vec3::zeros());
        }
        self.triangles.distance(x, hint);
        let t = &self.surface.triangles[*hint];
        let n = (t[1] - t[0]).cross(&(t[2] - t[0]));
        let len = n.norm();
        let n = if len > 0.0 { n / len } else { Vec3::zeros() };
        (closest_point_on_triangle(x, t), n)
    }

    /// The distance from `x` to the surface.
    pub fn distance(&self, x: &Vec3, hint: &mut usize) -> f64 {
        self.triangles.distance(x, hint)
    }

    /// The distance from `x` to the nearest crease (infinite without creases).
    pub fn crease_distance(&self, x: &Vec3, hint: &mut usize) -> f64 {
        self.creases.distance(x, hint)
    }

    /// The closest point of the creases to `x` and the unit direction of its
    /// segment; `None` without creases.
    pub fn project_to_crease(&self, x: &Vec3, hint: &mut usize) -> Option<(Vec3, Vec3)> {
        if self.surface.creases.is_empty() {
            return None;
        }
        self.creases.distance(x, hint);
        let t = &self.surface.creases[*hint];
        let d = t[1] - t[0];
        let len = d.norm();
        let d = if len > 0.0 { d / len } else { d };
        Some((closest_point_on_triangle(x, t), d))
    }

    /// The distance from `x` to the nearest corner (infinite without corners).
    pub fn corner_distance(&self, x: &Vec3, hint: &mut usize) -> f64 {
        self.corners.distance(x, hint)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cube_surface_has_its_twelve_edges_as_creases_and_no_diagonals() {
        let hex = crate::test_meshes::grid([1, 1, 1], 2.0);
        let quads = polycube_hexex::hex_boundary(&hex).quads;
        let triangles: Vec<[usize; 3]> = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        let s = Surface::from_indexed(&hex.positions, &triangles, DEFAULT_FEATURE_ANGLE);
        assert_eq!(s.triangles.len(), 12);
        assert_eq!(s.creases.len(), 12);
        assert_eq!(s.corners.len(), 8, "three creases meet at each corner");
        assert_eq!(s.chains.len(), 12, "one chain per edge of the cube");
        assert!(
            s.chains
                .iter()
                .all(|c| c.len() == 2 && (c[0] - c[1]).norm() == 2.0)
        );
        let q = SurfaceQuery::new(&s);
        let mut hint = 0;
        // The centre of a face is one unit from the nearest edge; a point on an edge is on a crease.
        assert!((q.crease_distance(&Vec3::new(1.0, 1.0, 2.0), &mut hint) - 1.0).abs() < 1e-12);
        assert!(q.crease_distance(&Vec3::new(0.7, 0.0, 0.0), &mut hint) < 1e-12);
        let (p, n) = q.project(&Vec3::new(1.2, 0.9, 2.5), &mut hint);
        assert!((p - Vec3::new(1.2, 0.9, 2.0)).norm() < 1e-12);
        assert!((n.z.abs() - 1.0).abs() < 1e-12);
    }
}
