//! A closed triangle surface, validated the way [`crate::TetMesh::from_raw`]
//! validates tet meshes, before a tetrahedralizer fills it.
//!
//! [`SurfaceMesh::from_raw`] welds points with identical coordinates (STL
//! and many OBJ exports repeat every corner per facet), drops points no
//! triangle uses, then refuses, naming the triangle and its line: non-finite
//! coordinates, out-of-range indices, degenerate and duplicate triangles,
//! holes (an edge with one triangle), non-manifold edges and points,
//! one-sided surfaces, self-intersections and several separate solids.
//! Orientation is repaired with a warning, as CAD users expect: triangles
//! are turned to agree with their neighbours, the outer surface to face
//! outward and voids inward.

use std::collections::HashMap;

use crate::error::{MeshError, MeshErrorKind};
use crate::raw::RawMesh;
use crate::self_intersection::find_self_intersection;
use crate::union_find::UnionFind;

/// Triangles whose area is below this fraction of an equilateral triangle
/// with the same mean edge length are refused: no tetrahedralizer can fill
/// them, and they are far below any real sliver (1e-6).
pub const DEGENERATE_RELATIVE_AREA: f64 = 1e-12;

/// A validated closed surface: consistently oriented, outward on the outer
/// shell and inward on voids.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SurfaceMesh {
    /// The file (or upload) name.
    pub name: String,
    /// Point positions (welded, each used by a triangle).
    pub positions: Vec<[f64; 3]>,
    /// Triangles in file order, oriented (right-hand rule) outward of the solid.
    pub triangles: Vec<[usize; 3]>,
    /// The file's reference of each triangle (0 when it gives none).
    pub refs: Vec<i64>,
    /// The line each triangle was read from (empty for binary files).
    pub lines: Vec<u64>,
    /// Closed shells: 1 plus the number of voids.
    pub shells: usize,
    /// Repairs made (triangles turned to face outward).
    pub warnings: Vec<String>,
}

impl SurfaceMesh {
    /// Validates and orients the surface of `raw` (its triangles; tets are ignored).
    pub fn from_raw(raw: &RawMesh) -> Result<SurfaceMesh, MeshError> {
        let file = raw.source.as_str();
        let at = |t: usize, kind: MeshErrorKind| match raw.triangle_line(t) {
            Some(line) => MeshError::at(file, line, kind),
            None => MeshError::in_file(file, kind),
        };
        if raw.triangles.is_empty() {
            let why = "the file holds neither tetrahedra nor surface triangles".to_string();
            return Err(MeshError::in_file(file, MeshErrorKind::NotAMesh(why)));
        }
        if let Some(v) = raw
            .positions
            .iter()
            .position(|p| p.iter().any(|x| !x.is_finite()))
        {
            let kind = MeshErrorKind::NonFiniteCoordinate { vertex: v };
            return Err(MeshError::in_file(file, kind));
        }
        let n = raw.positions.len();
        for (t, tri) in raw.triangles.iter().enumerate() {
            if let Some(&v) = tri.iter().find(|&&v| v >= n) {
                let kind = MeshErrorKind::IndexOutOfRange {
                    element: format!("triangle {}", t + 1),
                    index: v as i64 + 1,
                    vertices: n,
                };
                return Err(at(t, kind));
            }
        }

        // Weld identical points and keep only the used ones, in order of first use.
        let mut key_index: HashMap<[u64; 3], usize> = HashMap::with_capacity(n);
        let mut positions: Vec<[f64; 3]> = Vec::with_capacity(n);
        let mut new_of = vec![usize::MAX; n];
        for tri in &raw.triangles {
            for &v in tri {
                if new_of[v] != usize::MAX {
                    continue;
                }
                let p = raw.positions[v];
                let key = p.map(|x| if x == 0.0 { 0 } else { x.to_bits() });
                let next = positions.len();
                let slot = *key_index.entry(key).or_insert(next);
                if slot == next {
                    positions.push(p);
                }
                new_of[v] = slot;
            }
        }
        let mut triangles: Vec<[usize; 3]> =
            raw.triangles.iter().map(|t| t.map(|v| new_of[v])).collect();
        let mut warnings = Vec::new();

        // Degenerate and duplicate triangles.
        let mut seen: HashMap<[usize; 3], usize> = HashMap::with_capacity(triangles.len());
        for (t, tri) in triangles.iter().enumerate() {
            let relative_area = relative_area(&positions, tri);
            if !(relative_area >= DEGENERATE_RELATIVE_AREA) {
                return Err(at(
                    t,
                    MeshErrorKind::DegenerateTriangle {
                        triangle: t,
                        relative_area,
                    },
                ));
            }
            let mut key = *tri;
            key.sort_unstable();
            if let Some(&first) = seen.get(&key) {
                return Err(at(
                    t,
                    MeshErrorKind::DuplicateTriangle { triangle: t, first },
                ));
            }
            seen.insert(key, t);
        }

        // Edges: (low, high, triangle, runs low -> high).
        let mut edges: Vec<(usize, usize, usize, bool)> = Vec::with_capacity(3 * triangles.len());
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                edges.push((a.min(b), a.max(b), t, a < b));
            }
        }
        edges.sort_unstable();
        let edge_points = |a: usize, b: usize| [positions[a], positions[b]];
        let mut pairs: Vec<[(usize, bool); 2]> = Vec::with_capacity(edges.len() / 2);
        let mut open: Option<(usize, usize, usize)> = None;
        let mut open_edges = 0;
        let mut i = 0;
        while i < edges.len() {
            let mut j = i + 1;
            while j < edges.len() && edges[j].0 == edges[i].0 && edges[j].1 == edges[i].1 {
                j += 1;
            }
            let (a, b, t, _) = edges[i];
            match j - i {
                1 => {
                    open_edges += 1;
                    open.get_or_insert((a, b, t));
                }
                2 => pairs.push([(edges[i].2, edges[i].3), (edges[i + 1].2, edges[i + 1].3)]),
                count => {
                    let kind = MeshErrorKind::NonManifoldSurfaceEdge {
                        edge: edge_points(a, b),
                        triangles: count,
                    };
                    return Err(at(t, kind));
                }
            }
            i = j;
        }
        if let Some((a, b, t)) = open {
            let kind = MeshErrorKind::OpenSurface {
                edge: edge_points(a, b),
                triangle: t,
                open_edges,
            };
            return Err(at(t, kind));
        }

        // Fans around each point: corners joined across shared edges.
        let corner = |t: usize, v: usize, triangles: &[[usize; 3]]| {
            3 * t + triangles[t].iter().position(|&w| w == v).unwrap_or(0)
        };
        let mut fans = UnionFind::new(3 * triangles.len());
        for &[(t0, _), (t1, _)] in &pairs {
            for &v in &triangles[t0] {
                if triangles[t1].contains(&v) {
                    fans.union(corner(t0, v, &triangles), corner(t1, v, &triangles));
                }
            }
        }
        let mut first_root = vec![usize::MAX; positions.len()];
        let mut fan_count = vec![0usize; positions.len()];
        let mut roots_seen: HashMap<usize, ()> = HashMap::new();
        for (t, tri) in triangles.iter().enumerate() {
            for (k, &v) in tri.iter().enumerate() {
                let r = fans.find(3 * t + k);
                if roots_seen.insert(r, ()).is_none() {
                    fan_count[v] += 1;
                    if first_root[v] == usize::MAX {
                        first_root[v] = t;
                    }
                }
            }
        }
        if let Some(v) = fan_count.iter().position(|&c| c > 1) {
            let kind = MeshErrorKind::NonManifoldSurfaceVertex {
                position: positions[v],
                fans: fan_count[v],
            };
            return Err(at(first_root[v], kind));
        }

        // Orientation: across each edge the two triangles must run it in
        // opposite directions. Propagate a flip parity over each shell.
        let mut adjacency: Vec<Vec<(usize, bool)>> = vec![Vec::new(); triangles.len()];
        for &[(t0, d0), (t1, d1)] in &pairs {
            // Same direction: one of the two must turn over.
            let differ = d0 == d1;
            adjacency[t0].push((t1, differ));
            adjacency[t1].push((t0, differ));
        }
        let mut flip: Vec<Option<bool>> = vec![None; triangles.len()];
        let mut shells: Vec<Vec<usize>> = Vec::new();
        for start in 0..triangles.len() {
            if flip[start].is_some() {
                continue;
            }
            let mut members = vec![start];
            flip[start] = Some(false);
            let mut k = 0;
            while k < members.len() {
                let t = members[k];
                k += 1;
                let ft = flip[t].unwrap_or(false);
                for &(u, differ) in &adjacency[t] {
                    let want = ft ^ differ;
                    match flip[u] {
                        None => {
                            flip[u] = Some(want);
                            members.push(u);
                        }
                        Some(f) if f != want => {
                            return Err(at(u, MeshErrorKind::NonOrientable { triangle: u }));
                        }
                        Some(_) => {}
                    }
                }
            }
            shells.push(members);
        }
        for (t, tri) in triangles.iter_mut().enumerate() {
            if flip[t] == Some(true) {
                tri.swap(1, 2);
            }
        }

        if let Some([a, b]) = find_self_intersection(&positions, &triangles) {
            let kind = MeshErrorKind::SelfIntersection {
                triangles: [a, b],
                second_line: raw.triangle_line(b),
            };
            return Err(at(a, kind));
        }

        // Outer shells face outward, voids inward; a shell inside a void is
        // a second solid.
        let volume = |members: &[usize], triangles: &[[usize; 3]]| -> f64 {
            members
                .iter()
                .map(|&t| signed_volume_of(&positions, &triangles[t]))
                .sum()
        };
        let boxes: Vec<([f64; 3], [f64; 3])> = shells
            .iter()
            .map(|m| bounding_box(&positions, &triangles, m))
            .collect();
        let volumes: Vec<f64> = shells.iter().map(|m| volume(m, &triangles).abs()).collect();
        let depth: Vec<usize> = (0..shells.len())
            .map(|s| {
                (0..shells.len())
                    .filter(|&o| {
                        o != s && volumes[o] > volumes[s] && contains(&boxes[o], &boxes[s])
                    })
                    .count()
            })
            .collect();
        let outer = depth.iter().filter(|&&d| d.is_multiple_of(2)).count();
        if outer > 1 {
            let kind = MeshErrorKind::SeveralShells {
                shells: outer,
                triangles: shells
                    .iter()
                    .zip(&depth)
                    .filter(|(_, d)| d.is_multiple_of(2))
                    .map(|(m, _)| m.len())
                    .collect(),
            };
            return Err(MeshError::in_file(file, kind));
        }
        for (s, members) in shells.iter().enumerate() {
            let want_positive = depth[s].is_multiple_of(2);
            if (volume(members, &triangles) > 0.0) != want_positive {
                for &t in members {
                    triangles[t].swap(1, 2);
                    flip[t] = Some(!flip[t].unwrap_or(false));
                }
            }
        }
        let turned: Vec<usize> = (0..triangles.len())
            .filter(|&t| flip[t] == Some(true))
            .collect();
        if let Some(&first) = turned.first() {
            let whole = turned.len() == triangles.len();
            let mut w = if whole {
                "the surface was inside out: every triangle was turned to face outward".to_string()
            } else {
                format!(
                    "{} of {} triangles faced the wrong way and were turned to agree with their neighbours (first: triangle {}",
                    turned.len(),
                    triangles.len(),
                    first + 1
                )
            };
            if !whole {
                if let Some(line) = raw.triangle_line(first) {
                    w += &format!(", line {line}");
                }
                w.push(')');
            }
            warnings.push(w);
        }

        let refs = (0..triangles.len()).map(|t| raw.triangle_ref(t)).collect();
        Ok(SurfaceMesh {
            name: raw.source.clone(),
            positions,
            triangles,
            refs,
            lines: raw.triangle_lines.clone(),
            shells: shells.len(),
            warnings,
        })
    }

    /// The enclosed volume (positive: the triangles face outward).
    pub fn volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| signed_volume_of(&self.positions, t))
            .sum()
    }

    /// The total area.
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| crate::Vec3::from(self.positions[v]));
                0.5 * (b - a).cross(&(c - a)).norm()
            })
            .sum()
    }

    /// The mean edge length.
    pub fn mean_edge_length(&self) -> f64 {
        let mut sum = 0.0;
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (self.positions[t[k]], self.positions[t[(k + 1) % 3]]);
                sum +=
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            }
        }
        sum / (3 * self.triangles.len()).max(1) as f64
    }
}

/// det(a, b, c) / 6: the signed volume of the tet (origin, a, b, c).
fn signed_volume_of(positions: &[[f64; 3]], t: &[usize; 3]) -> f64 {
    let [a, b, c] = t.map(|v| crate::Vec3::from(positions[v]));
    a.dot(&b.cross(&c)) / 6.0
}

/// Area relative to an equilateral triangle with the same mean edge length.
fn relative_area(positions: &[[f64; 3]], t: &[usize; 3]) -> f64 {
    if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
        return 0.0;
    }
    let [a, b, c] = t.map(|v| crate::Vec3::from(positions[v]));
    let area = 0.5 * (b - a).cross(&(c - a)).norm();
    let mean = ((b - a).norm() + (c - b).norm() + (a - c).norm()) / 3.0;
    area / (3f64.sqrt() / 4.0 * mean * mean)
}

fn bounding_box(
    positions: &[[f64; 3]],
    triangles: &[[usize; 3]],
    members: &[usize],
) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &t in members {
        for &v in &triangles[t] {
            for c in 0..3 {
                lo[c] = lo[c].min(positions[v][c]);
                hi[c] = hi[c].max(positions[v][c]);
            }
        }
    }
    (lo, hi)
}

fn contains(outer: &([f64; 3], [f64; 3]), inner: &([f64; 3], [f64; 3])) -> bool {
    (0..3).all(|c| outer.0[c] <= inner.0[c] && inner.1[c] <= outer.1[c])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit cube's surface as 12 outward triangles, 8 points.
    pub(crate) fn cube(offset: f64, size: f64) -> RawMesh {
        let positions = (0..8)
            .map(|i| {
                [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64]
                    .map(|x| offset + size * x)
            })
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let mut triangles = Vec::new();
        for q in quads {
            triangles.push([q[0], q[1], q[2]]);
            triangles.push([q[0], q[2], q[3]]);
        }
        let lines = (1..=12).collect();
        RawMesh {
            source: "cube.obj".into(),
            positions,
            triangles,
            triangle_lines: lines,
            ..RawMesh::default()
        }
    }

    #[test]
    fn a_closed_cube_validates_outward() {
        let s = SurfaceMesh::from_raw(&cube(0.0, 1.0)).unwrap();
        assert!((s.volume() - 1.0).abs() < 1e-12);
        assert!((s.area() - 6.0).abs() < 1e-12);
        assert_eq!(s.shells, 1);
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
        assert_eq!(s.refs, vec![0; 12]);
    }

    #[test]
    fn flipped_triangles_and_inside_out_surfaces_are_repaired_with_a_warning() {
        let mut raw = cube(0.0, 1.0);
        raw.triangles[3].swap(0, 1);
        raw.triangles[7].swap(0, 1);
        let s = SurfaceMesh::from_raw(&raw).unwrap();
        assert!((s.volume() - 1.0).abs() < 1e-12);
        assert!(
            s.warnings[0].contains("2 of 12") && s.warnings[0].contains("line 4"),
            "{:?}",
            s.warnings
        );
        let mut raw = cube(0.0, 1.0);
        for t in &mut raw.triangles {
            t.swap(1, 2);
        }
        let s = SurfaceMesh::from_raw(&raw).unwrap();
        assert!((s.volume() - 1.0).abs() < 1e-12);
        assert!(s.warnings[0].contains("inside out"), "{:?}", s.warnings);
    }

    #[test]
    fn a_void_faces_inward_and_two_solids_are_refused() {
        let mut raw = cube(0.0, 3.0);
        let inner = cube(1.0, 1.0);
        let base = raw.positions.len();
        raw.positions.extend(inner.positions);
        raw.triangles
            .extend(inner.triangles.iter().map(|t| t.map(|v| v + base)));
        let s = SurfaceMesh::from_raw(&raw).unwrap();
        assert_eq!(s.shells, 2);
        assert!((s.volume() - 26.0).abs() < 1e-9);
        let mut raw = cube(0.0, 1.0);
        let other = cube(5.0, 1.0);
        raw.positions.extend(other.positions);
        raw.triangles
            .extend(other.triangles.iter().map(|t| t.map(|v| v + 8)));
        let e = SurfaceMesh::from_raw(&raw).unwrap_err();
        assert!(
            matches!(e.kind, MeshErrorKind::SeveralShells { shells: 2, .. }),
            "{e}"
        );
    }

    #[test]
    fn holes_degenerate_duplicate_and_nonmanifold_are_refused_with_their_line() {
        let mut raw = cube(0.0, 1.0);
        raw.triangles.pop();
        raw.triangle_lines.pop();
        let e = SurfaceMesh::from_raw(&raw).unwrap_err();
        assert!(
            matches!(e.kind, MeshErrorKind::OpenSurface { open_edges: 3, .. }),
            "{e}"
        );
        assert!(e.line.is_some());
        let mut raw = cube(0.0, 1.0);
        raw.triangles[5] = [0, 0, 1];
        let e = SurfaceMesh::from_raw(&raw).unwrap_err();
        assert_eq!(e.line, Some(6));
        assert!(matches!(
            e.kind,
            MeshErrorKind::DegenerateTriangle { triangle: 5, .. }
        ));
        let mut raw = cube(0.0, 1.0);
        raw.triangles.push(raw.triangles[2]);
        raw.triangle_lines.push(13);
        let e = SurfaceMesh::from_raw(&raw).unwrap_err();
        assert_eq!(
            (e.kind, e.line),
            (
                MeshErrorKind::DuplicateTriangle {
                    triangle: 12,
                    first: 2
                },
                Some(13)
            )
        );
        // Two cubes sharing one corner point: a bowtie vertex.
        let mut raw = cube(0.0, 1.0);
        let other = cube(1.0, 1.0);
        let base = raw.positions.len();
        raw.positions.extend(other.positions);
        raw.triangles
            .extend(other.triangles.iter().map(|t| t.map(|v| v + base)));
        raw.triangle_lines.clear();
        let e = SurfaceMesh::from_raw(&raw).unwrap_err();
        assert!(
            matches!(
                e.kind,
                MeshErrorKind::NonManifoldSurfaceVertex {
                    position: [1.0, 1.0, 1.0],
                    fans: 2
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn crossing_solids_are_a_self_intersection() {
        // A long thin box pushed through the cube: every edge is manifold,
        // the surfaces cross.
        let mut raw = cube(0.0, 1.0);
        let mut bar = cube(0.0, 1.0);
        for p in &mut bar.positions {
            *p = [p[0] * 3.0 - 1.0, p[1] * 0.2 + 0.4, p[2] * 0.2 + 0.4];
        }
        raw.positions.extend(bar.positions);
        raw.triangles
            .extend(bar.triangles.iter().map(|t| t.map(|v| v + 8)));
        raw.triangle_lines.extend(13..=24);
        let e = SurfaceMesh::from_raw(&raw).unwrap_err();
        assert!(
            matches!(e.kind, MeshErrorKind::SelfIntersection { .. }),
            "{e}"
        );
        assert!(e.to_string().contains("line"), "{e}");
    }
}

#[cfg(test)]
mod model_tests {
    use super::*;

    /// The boundary of every shared model, read as a surface, validates
    /// unchanged: no false holes, flips or self-intersections on real parts.
    #[test]
    fn the_boundaries_of_the_shared_models_are_valid_surfaces() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/models");
        let Ok(entries) = std::fs::read_dir(&dir) else {
            eprintln!("skipping: no {}", dir.display());
            return;
        };
        let mut checked = 0;
        for entry in entries.flatten() {
            let path = entry.path();
            if path.extension().is_none_or(|e| e != "mesh") {
                continue;
            }
            let raw = crate::io::read_path(&path).unwrap();
            let tets = crate::TetMesh::from_raw(&raw).unwrap().mesh;
            let surface = RawMesh {
                source: path.display().to_string(),
                positions: raw.positions.clone(),
                triangles: tets.boundary_triangles(),
                ..RawMesh::default()
            };
            let s = SurfaceMesh::from_raw(&surface).unwrap_or_else(|e| panic!("{e}"));
            assert!(
                s.warnings.is_empty(),
                "{}: {:?}",
                path.display(),
                s.warnings
            );
            assert!(
                (s.volume() - tets.volume()).abs() < 1e-9 * tets.volume(),
                "{}",
                path.display()
            );
            assert_eq!(
                s.shells,
                crate::Topology::of(&tets).boundary_components.len()
            );
            checked += 1;
        }
        assert!(checked >= 10, "only {checked} models");
    }
}
