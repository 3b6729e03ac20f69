//! Which polycube patch, axis label and input facet reference each boundary
//! face of the extracted hex mesh lies on, so solver formats can name the
//! faces loads go on (`patch_3_+x`).
//!
//! A boundary face of the cube with min corner m lies on an integer plane
//! of the domain, and its centre lies on the image of some boundary facet of
//! the input. That facet is found by walking from the cube's centre, in the
//! tet the cube was built from, straight towards the face centre, through
//! mesh adjacency and across cut facets with their transitions (the same
//! walk as for the corners in [`crate::hex_cells`]): the walk ends in the
//! tet whose boundary facet holds the face centre, or leaves the solid
//! through it. The facet's patch comes from the labelling (patches are the
//! connected regions of one label, `polycube_pipeline::labeling`), its
//! label is the label of the patch's first facet, its reference the input's.

use polycube_mesh::hex_mesh::{BoundaryFace, HEX_FACES, NO_LABEL, NO_PATCH};
use polycube_mesh::{Connectivity, HexMesh, NONE, Vec3};
use polycube_pipeline::Axis;

use crate::hex_cells::{CUBE_CORNERS, HexCells, MAX_WALK_STEPS};
use crate::tet_charts::TetCharts;

/// A face centre farther than this (grid units) from the boundary facet the
/// walk ends at is not trusted: the map is broken there.
const ON_FACET: f64 = 1e-3;

/// For each boundary face of `cells.hex` (in [`HexMesh::boundary_faces`]
/// order), the input boundary facet under it, or [`NONE`] where no walk
/// reaches one.
pub fn input_facets_under_faces(
    charts: &TetCharts,
    cells: &HexCells,
    conn: &Connectivity,
    tolerance: f64,
) -> Vec<usize> {
    cells
        .hex
        .boundary_faces()
        .into_iter()
        .map(|(h, k)| {
            let Some(&(t, m)) = cells.sightings.get(h) else {
                return NONE;
            };
            let base = Vec3::new(m[0] as f64, m[1] as f64, m[2] as f64);
            let centre = base + Vec3::new(0.5, 0.5, 0.5);
            let face_centre = base
                + HEX_FACES[k as usize]
                    .iter()
                    .map(|&c| {
                        let o = CUBE_CORNERS[c];
                        Vec3::new(o[0] as f64, o[1] as f64, o[2] as f64)
                    })
                    .sum::<Vec3>()
                    / 4.0;
            match walk_to_boundary(charts, tolerance, t as usize, centre, face_centre) {
                Some((tet, face)) => {
                    let b = conn.facet_boundary[charts.facets[tet][face]];
                    if b < conn.boundary.len() { b } else { NONE }
                }
                None => NONE,
            }
        })
        .collect()
}

/// Walks from `x` in tet `t` towards `target` (both in t's chart) and
/// returns the (tet, local face) of the boundary facet holding the target.
fn walk_to_boundary(
    charts: &TetCharts,
    tolerance: f64,
    mut t: usize,
    mut x: Vec3,
    mut target: Vec3,
) -> Option<(usize, usize)> {
    let mut entry: Option<usize> = None;
    for _ in 0..MAX_WALK_STEPS {
        let heights: [f64; 4] = std::array::from_fn(|k| charts.height(t, k, &target));
        if heights.iter().all(|&h| h >= -tolerance) {
            // The target is in t: it must sit on one of t's boundary faces.
            return (0..4)
                .filter(|&k| charts.neighbors[t][k] == NONE && heights[k].abs() <= ON_FACET)
                .min_by(|&a, &b| heights[a].abs().total_cmp(&heights[b].abs()))
                .map(|k| (t, k));
        }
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
        let (k, _) = exit?;
        let n = charts.neighbors[t][k];
        if n == NONE {
            // Leaving the solid short of the target: the target lies on this
            // boundary facet's plane if the map is sound.
            return (heights[k].abs() <= ON_FACET).then_some((t, k));
        }
        let m = charts.cross[t][k];
        if !m.is_identity() {
            x = m.apply(&x);
            target = m.apply(&target);
        }
        entry = Some(charts.entry_face(t, k));
        t = n;
    }
    None
}

/// The boundary faces of `hex` with the patch, label and reference of the
/// input facet under each (`facets` from [`input_facets_under_faces`]);
/// `patch_of` gives each input boundary facet's patch (`NONE` when
/// unlabelled), `labels` their labels, `refs` their references (may be
/// empty). A face whose walk found no facet (a centre exactly on a tet edge
/// where the point tests of the tets around it disagree) takes the tags of
/// the neighbour across one of its edges that faces most nearly the same
/// way: within a patch the faces are coplanar in the domain. Returns the
/// faces and how many have no patch even so.
pub fn tag_faces(
    hex: &HexMesh,
    facets: &[usize],
    patch_of: &[usize],
    labels: &[Option<Axis>],
    refs: &[i64],
) -> (Vec<BoundaryFace>, usize) {
    let patches = patch_of
        .iter()
        .filter(|&&p| p != NONE)
        .max()
        .map_or(0, |&p| p + 1);
    // A patch's label: that of its first facet (labels differ across a cut
    // seam within one patch; the name needs one).
    let mut patch_label = vec![NO_LABEL; patches];
    for (b, &p) in patch_of.iter().enumerate() {
        if p != NONE && patch_label[p] == NO_LABEL {
            patch_label[p] = labels
                .get(b)
                .copied()
                .flatten()
                .map_or(NO_LABEL, |a| a.index() as u8);
        }
    }
    let mut faces: Vec<BoundaryFace> = hex
        .boundary_faces()
        .into_iter()
        .zip(facets)
        .map(|((h, k), &b)| {
            let patch = patch_of.get(b).copied().unwrap_or(NONE);
            BoundaryFace {
                hex: h,
                face: k,
                patch: if patch == NONE {
                    NO_PATCH
                } else {
                    patch as u32
                },
                label: if patch == NONE {
                    NO_LABEL
                } else {
                    patch_label[patch]
                },
                reference: refs.get(b).copied().unwrap_or(0),
            }
        })
        .collect();
    if patches > 0 {
        fill_from_neighbours(hex, &mut faces);
    }
    let untagged = faces.iter().filter(|f| f.patch == NO_PATCH).count();
    (faces, untagged)
}

/// Gives untagged faces the tags of their best-aligned tagged edge
/// neighbour, repeatedly, until nothing changes.
fn fill_from_neighbours(hex: &HexMesh, faces: &mut [BoundaryFace]) {
    if faces.iter().all(|f| f.patch != NO_PATCH) {
        return;
    }
    let quads: Vec<[usize; 4]> = faces
        .iter()
        .map(|f| hex.face_vertices(f.hex, f.face))
        .collect();
    let normal = |q: &[usize; 4]| {
        let p = q.map(|v| hex.positions[v]);
        let n = (p[2] - p[0]).cross(&(p[3] - p[1]));
        n / n.norm().max(f64::MIN_POSITIVE)
    };
    let normals: Vec<Vec3> = quads.iter().map(normal).collect();
    let mut by_edge: std::collections::HashMap<[usize; 2], Vec<usize>> = Default::default();
    for (i, q) in quads.iter().enumerate() {
        for c in 0..4 {
            let (a, b) = (q[c], q[(c + 1) % 4]);
            by_edge.entry([a.min(b), a.max(b)]).or_default().push(i);
        }
    }
    loop {
        let mut changed = false;
        for i in 0..faces.len() {
            if faces[i].patch != NO_PATCH {
                continue;
            }
            let q = quads[i];
            let best = (0..4)
                .flat_map(|c| {
                    let (a, b) = (q[c], q[(c + 1) % 4]);
                    by_edge[&[a.min(b), a.max(b)]].clone()
                })
                .filter(|&j| j != i && faces[j].patch != NO_PATCH)
                .max_by(|&a, &b| {
                    normals[i]
                        .dot(&normals[a])
                        .total_cmp(&normals[i].dot(&normals[b]))
                });
            if let Some(j) = best {
                faces[i] = BoundaryFace {
                    hex: faces[i].hex,
                    face: faces[i].face,
                    ..faces[j]
                };
                changed = true;
            }
        }
        if !changed {
            return;
        }
    }
}
