//! Refinement beyond Sec. 3: no interior edge or facet spanned by boundary
//! vertices alone (a *chord*).
//!
//! Hard alignment and quantization pin every boundary vertex to the planes of
//! its facets' labels (Sec. 6-8). An interior edge whose two ends land on one
//! plane, or an interior facet whose three corners do, then lies in that
//! plane for every map, and the tets around it cannot all be positive (the
//! tessellation obstacle of Sec. 10, "Map Injectivity"); no optimization of
//! the map helps, only a finer mesh. So every chord edge is split at its
//! midpoint, then every chord facet left at its centroid. Afterwards every
//! interior edge and facet has an interior vertex, and so has every tet: one
//! with four boundary vertices would have only boundary edges and facets,
//! against Sec. 3's one boundary facet per tet.
//!
//! Why the splits keep what the pipeline relies on: new vertices are interior,
//! so no split makes a new chord; each child replaces one corner of its parent
//! by a point of the parent's closure, so it is positively oriented and the
//! children tile the parent (volume is kept); each child keeps exactly one
//! facet of its parent and gains interior ones, so no tet gets a second
//! boundary facet; every tet around a split simplex is split with it, so the
//! mesh stays conforming.

use std::collections::HashMap;

use crate::connectivity::NONE;
use crate::error::MeshErrorKind;
use crate::geometry::{TET_EDGES, TET_FACES, Vec3};
use crate::split::SplitMesh;
use crate::tet_mesh::TetMesh;

fn sorted2(a: usize, b: usize) -> (usize, usize) {
    if a < b { (a, b) } else { (b, a) }
}

fn sorted3(mut v: [usize; 3]) -> [usize; 3] {
    v.sort_unstable();
    v
}

/// Tets, their input tets and positions while splitting.
struct Work {
    positions: Vec<Vec3>,
    tets: Vec<[usize; 4]>,
    origin: Vec<usize>,
}

impl Work {
    /// Replaces corner `k` of tet `t` by vertex `m`, in place when `reuse`,
    /// else as a new tet; returns the child's index.
    fn child(&mut self, t: usize, k: usize, m: usize, reuse: bool, parent: [usize; 4]) -> usize {
        let mut sub = parent;
        sub[k] = m;
        if reuse {
            self.tets[t] = sub;
            t
        } else {
            self.tets.push(sub);
            self.origin.push(self.origin[t]);
            self.tets.len() - 1
        }
    }
}

/// Splits every chord edge of `work` (interior edges of `mesh` whose ends
/// both satisfy `on_boundary`); returns how many.
fn split_chord_edges(mesh: &TetMesh, on_boundary: &[bool], work: &mut Work) -> usize {
    let conn = mesh.conn();
    let mut chord_of: HashMap<(usize, usize), usize> = HashMap::new();
    let mut chords = Vec::new();
    for (e, &[a, b]) in conn.edges.iter().enumerate() {
        if !conn.edge_on_boundary[e] && on_boundary[a] && on_boundary[b] {
            chord_of.insert(sorted2(a, b), chords.len());
            chords.push(e);
        }
    }
    if chords.is_empty() {
        return 0;
    }
    let index: HashMap<usize, usize> = chords.iter().enumerate().map(|(i, &e)| (e, i)).collect();
    let mut ring: Vec<Vec<usize>> = vec![Vec::new(); chords.len()];
    for (t, edges) in conn.tet_edges.iter().enumerate() {
        for e in edges {
            if let Some(&i) = index.get(e) {
                ring[i].push(t);
            }
        }
    }
    for (i, &e) in chords.iter().enumerate() {
        let [a, b] = conn.edges[e];
        let m = work.positions.len();
        work.positions
            .push((work.positions[a] + work.positions[b]) / 2.0);
        for t in std::mem::take(&mut ring[i]) {
            let parent = work.tets[t];
            let ka = parent
                .iter()
                .position(|&v| v == a)
                .expect("ring tet holds the chord");
            let kb = parent
                .iter()
                .position(|&v| v == b)
                .expect("ring tet holds the chord");
            // The child keeping `a` stays in place; the one keeping `b` is new.
            work.child(t, kb, m, true, parent);
            let n = work.child(t, ka, m, false, parent);
            for [p, q] in TET_EDGES {
                let (u, v) = (parent[p], parent[q]);
                if sorted2(u, v) == sorted2(a, b) {
                    continue;
                }
                let Some(&j) = chord_of.get(&sorted2(u, v)) else {
                    continue;
                };
                if u == b || v == b {
                    // Only the new child holds an edge at `b`.
                    if let Some(s) = ring[j].iter_mut().find(|s| **s == t) {
                        *s = n;
                    }
                } else if u != a && v != a {
                    // The edge opposite the chord lies in both children.
                    ring[j].push(n);
                }
            }
        }
    }
    chords.len()
}

/// Splits every interior facet of `mesh` (whose tets are `work`'s) with
/// three corners satisfying `on_boundary`; returns how many.
fn split_chord_facets(mesh: &TetMesh, on_boundary: &[bool], work: &mut Work) -> usize {
    let conn = mesh.conn();
    let mut pending: HashMap<[usize; 3], usize> = HashMap::new();
    let mut facets = Vec::new();
    for (f, corners) in conn.facets.iter().enumerate() {
        if conn.facet_tets[f][1] != NONE && corners.iter().all(|&v| on_boundary[v]) {
            pending.insert(sorted3(*corners), facets.len());
            facets.push(f);
        }
    }
    let mut sides: Vec<[usize; 2]> = facets.iter().map(|&f| conn.facet_tets[f]).collect();
    for (i, &f) in facets.iter().enumerate() {
        let corners = conn.facets[f];
        let m = work.positions.len();
        let p = corners.map(|v| work.positions[v]);
        work.positions.push((p[0] + p[1] + p[2]) / 3.0);
        for t in sides[i] {
            let parent = work.tets[t];
            let opposite = (0..4)
                .find(|&k| !corners.contains(&parent[k]))
                .expect("a facet's tet has one corner off it");
            let mut first = true;
            for k in (0..4).filter(|&k| k != opposite) {
                let c = work.child(t, k, m, first, parent);
                first = false;
                // The child replacing corner k keeps the parent's face opposite k.
                let face = sorted3(TET_FACES[k].map(|l| parent[l]));
                if let Some(&j) = pending.get(&face)
                    && let Some(s) = sides[j].iter_mut().find(|s| **s == t)
                {
                    *s = c;
                }
            }
        }
    }
    facets.len()
}

/// Splits every chord edge, then every chord facet, of `split`'s mesh (see
/// the module comment), counting them in `split_edges` and `split_facets`;
/// tets keep their input tet in `tet_origin`. Returns the mesh as it was,
/// without rebuilding it, when it has no chord.
pub fn split_chords(split: SplitMesh) -> Result<SplitMesh, MeshErrorKind> {
    let SplitMesh {
        mesh,
        tet_origin,
        split_tets,
        split_edges,
        split_facets,
    } = split;
    let mut on_boundary = mesh.conn().vertex_on_boundary.clone();
    let mut work = Work {
        positions: mesh.positions().to_vec(),
        tets: mesh.tets().to_vec(),
        origin: tet_origin,
    };
    let edges = split_chord_edges(&mesh, &on_boundary, &mut work);
    let mut mesh = if edges == 0 {
        mesh
    } else {
        TetMesh::new(work.positions.clone(), work.tets.clone())?
    };
    on_boundary.resize(mesh.vertex_count(), false);
    let facets = split_chord_facets(&mesh, &on_boundary, &mut work);
    if facets > 0 {
        mesh = TetMesh::new(work.positions, work.tets)?;
    }
    Ok(SplitMesh {
        mesh,
        tet_origin: work.origin,
        split_tets,
        split_edges: split_edges + edges,
        split_facets: split_facets + facets,
    })
}

/// Interior edges of `mesh` joining two boundary vertices.
pub fn chord_edge_count(mesh: &TetMesh) -> usize {
    let conn = mesh.conn();
    (0..conn.edges.len())
        .filter(|&e| {
            let [a, b] = conn.edges[e];
            !conn.edge_on_boundary[e] && conn.vertex_on_boundary[a] && conn.vertex_on_boundary[b]
        })
        .count()
}

/// Interior facets of `mesh` with three boundary corners.
pub fn chord_facet_count(mesh: &TetMesh) -> usize {
    let conn = mesh.conn();
    (0..conn.facets.len())
        .filter(|&f| {
            conn.facet_tets[f][1] != NONE
                && conn.facets[f].iter().all(|&v| conn.vertex_on_boundary[v])
        })
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raw::RawMesh;
    use crate::split::split_boundary_tets;

    /// An `n`x`n`x`n` grid of unit cubes, each cut into the six tets of its
    /// Kuhn subdivision: many interior edges join two boundary vertices.
    fn grid(n: usize) -> TetMesh {
        let id = |i: usize, j: usize, k: usize| i + (n + 1) * (j + (n + 1) * k);
        let mut positions = Vec::new();
        for k in 0..=n {
            for j in 0..=n {
                for i in 0..=n {
                    positions.push(Vec3::new(i as f64, j as f64, k as f64));
                }
            }
        }
        let mut tets = Vec::new();
        let perms = [
            [0, 1, 2],
            [0, 2, 1],
            [1, 0, 2],
            [1, 2, 0],
            [2, 0, 1],
            [2, 1, 0],
        ];
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    for p in perms {
                        let mut c = [i, j, k];
                        let mut tet = [id(i, j, k); 4];
                        for (s, &axis) in p.iter().enumerate() {
                            c[axis] += 1;
                            tet[s + 1] = id(c[0], c[1], c[2]);
                        }
                        let q = tet.map(|v| positions[v]);
                        if crate::geometry::signed_volume(&q[0], &q[1], &q[2], &q[3]) < 0.0 {
                            tet.swap(2, 3);
                        }
                        tets.push(tet);
                    }
                }
            }
        }
        TetMesh::new(positions, tets).unwrap()
    }

    /// Two tets glued on a facet whose three edges are boundary edges.
    fn bipyramid() -> TetMesh {
        let positions = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.2, 0.3, 1.0),
            Vec3::new(0.3, 0.2, -1.0),
        ];
        TetMesh::new(positions, vec![[0, 1, 2, 3], [0, 2, 1, 4]]).unwrap()
    }

    /// Checks everything the module comment promises of `out`, refined from
    /// `input`.
    fn check(input: &TetMesh, out: &SplitMesh) {
        let mesh = &out.mesh;
        let conn = mesh.conn();
        assert_eq!(chord_edge_count(mesh), 0, "a chord edge is left");
        assert_eq!(chord_facet_count(mesh), 0, "a chord facet is left");
        for t in 0..mesh.tet_count() {
            assert!(mesh.tet_volume(t) > 0.0, "tet {t} is not positive");
            let on_boundary = conn.tet_facets[t]
                .iter()
                .filter(|&&f| conn.is_boundary_facet(f))
                .count();
            assert!(
                on_boundary <= 1,
                "tet {t} has {on_boundary} boundary facets"
            );
            let corners_on_boundary = mesh.tets()[t]
                .iter()
                .filter(|&&v| conn.vertex_on_boundary[v])
                .count();
            assert!(corners_on_boundary < 4, "tet {t} has only boundary corners");
        }
        // Every input tet is tiled by the tets that name it as their origin.
        assert_eq!(out.tet_origin.len(), mesh.tet_count());
        let mut volume = vec![0.0; input.tet_count()];
        for (t, &o) in out.tet_origin.iter().enumerate() {
            volume[o] += mesh.tet_volume(t);
        }
        for (o, v) in volume.iter().enumerate() {
            let expected = input.tet_volume(o);
            assert!(
                (v - expected).abs() <= 1e-12 * expected.max(1.0),
                "input tet {o}: {v} vs {expected}"
            );
        }
        // The boundary surface is the input's, only finer: same area.
        let area = |m: &TetMesh| m.conn().boundary.iter().map(|b| b.area).sum::<f64>();
        assert!((area(mesh) - area(input)).abs() < 1e-9 * area(input));
        // The input vertices keep their indices and positions.
        assert_eq!(&mesh.positions()[..input.vertex_count()], input.positions());
    }

    #[test]
    fn the_cube_diagonal_is_split_once() {
        let input = TetMesh::from_raw(&RawMesh::unit_cube()).unwrap().mesh;
        assert_eq!(chord_edge_count(&input), 1, "the main diagonal");
        let out = split_chords(split_boundary_tets(&input)).unwrap();
        assert_eq!(
            (out.split_tets, out.split_edges, out.split_facets),
            (6, 1, 0)
        );
        // 24 tets after Sec. 3; 12 of them hold the diagonal and become 24.
        assert_eq!(out.mesh.tet_count(), 36);
        assert_eq!(out.mesh.vertex_count(), 8 + 6 + 1);
        check(&input, &out);
    }

    #[test]
    fn a_grid_loses_every_chord() {
        let input = grid(3);
        let chords = chord_edge_count(&input);
        assert!(chords > 20, "the grid has {chords} chords");
        let out = split_chords(split_boundary_tets(&input)).unwrap();
        assert_eq!(out.split_edges, chords);
        check(&input, &out);
    }

    #[test]
    fn a_facet_with_boundary_edges_only_is_split_at_its_centroid() {
        let input = bipyramid();
        assert_eq!(
            (chord_edge_count(&input), chord_facet_count(&input)),
            (0, 1)
        );
        let out = split_chords(split_boundary_tets(&input)).unwrap();
        assert_eq!(
            (out.split_tets, out.split_edges, out.split_facets),
            (2, 0, 1)
        );
        // 8 tets after Sec. 3; the 2 at the shared facet become 6.
        assert_eq!(out.mesh.tet_count(), 12);
        check(&input, &out);
    }

    #[test]
    fn a_mesh_without_chords_comes_back_as_it_was() {
        let once = split_chords(split_boundary_tets(&grid(2))).unwrap();
        let twice = split_chords(once.clone()).unwrap();
        assert_eq!(once, twice);
    }
}
