//! Where a boundary layer is needed (Sec. 10; issue 11 item 2): the boundary
//! regions around poor hexes, closed off at convex creases.
//!
//! A layer along the whole boundary turns every convex crease into two
//! wedges of about 45 degrees, which costs the mean quality where the raw
//! mesh was good. The boundary quads split into regions at the sharp edges
//! of the hex boundary. A poor hex with two faces in one region has a
//! polycube edge on a smooth part of the surface, the flat dihedral a layer
//! opens: those regions are padded, and only those. The layer copies the
//! boundary quads, so it cannot open a flat angle inside a quad (a polycube
//! corner on a smooth crease, say where a hole's square meets a face: the
//! face's quad there has an angle of nearly 180 degrees); leaving the face
//! unpadded ends the layer at the crease instead, and the layer's side
//! faces become a ring of new quads on the face (an O-grid), which frees
//! the corner to slide off the crease. Only when no poor hex has two faces
//! in one region is every region holding a vertex of a poor hex padded.
//! Where a padded region meets an unpadded one at a convex crease the layer
//! ends there: its hexes along the crease have one face on each side, at
//! the crease's angle (90 degrees at a box edge), which is a good hex. At a
//! concave crease a layer cannot end (the hex would have to wrap the
//! reflex angle), so the region across is padded too, until every border
//! of the padded set is convex.

use std::collections::HashMap;

use polycube_mesh::hex_mesh::HEX_FACES;
use polycube_mesh::{HexMesh, Vec3};

/// The boundary quads to pad, or `None` when there is nothing to choose:
/// no quad is near a poor hex, every region ends up padded (that is the
/// whole layer of `pad`), or the boundary is not a closed manifold surface.
/// `poor` marks the hexes the layer is for; `feature_angle_deg` is the
/// angle between quad normals above which an edge is a crease.
pub fn quads_to_pad(
    hex: &HexMesh,
    quads: &[[usize; 4]],
    poor: &[bool],
    feature_angle_deg: f64,
) -> Option<Vec<bool>> {
    let edges = edge_quads(quads)?;
    let (normal, centre) = quad_frames(hex, quads);
    let cos_feature = feature_angle_deg.to_radians().cos();
    let sharp = |a: usize, b: usize| normal[a].dot(&normal[b]) < cos_feature;
    // Convex: each quad's centre lies behind the other's plane.
    let convex = |a: usize, b: usize| {
        normal[a].dot(&(centre[b] - centre[a])) < 0.0
            && normal[b].dot(&(centre[a] - centre[b])) < 0.0
    };
    let mut region = Regions::new(quads.len());
    for &[a, b] in edges.values() {
        if !sharp(a, b) {
            region.join(a, b);
        }
    }
    let mut padded_region = flat_dihedral_regions(hex, quads, poor, &mut region);
    if !padded_region.values().any(|&p| p) {
        padded_region = regions_touching(hex, quads, poor, &mut region);
    }
    if !padded_region.values().any(|&p| p) {
        return None;
    }
    // Grow across concave (and not sharp enough to tell) borders.
    loop {
        let mut grown = false;
        for &[a, b] in edges.values() {
            let (ra, rb) = (region.root(a), region.root(b));
            if padded_region[&ra] == padded_region[&rb] || convex(a, b) && sharp(a, b) {
                continue;
            }
            padded_region.insert(ra, true);
            padded_region.insert(rb, true);
            grown = true;
        }
        if !grown {
            break;
        }
    }
    if padded_region.values().all(|&p| p) {
        return None;
    }
    Some(
        (0..quads.len())
            .map(|i| padded_region[&region.root(i)])
            .collect(),
    )
}

/// Per region (by root), whether a poor hex has two of its faces in it.
fn flat_dihedral_regions(
    hex: &HexMesh,
    quads: &[[usize; 4]],
    poor: &[bool],
    region: &mut Regions,
) -> HashMap<usize, bool> {
    let sorted = |mut q: [usize; 4]| {
        q.sort_unstable();
        q
    };
    let quad_of: HashMap<[usize; 4], usize> = quads
        .iter()
        .enumerate()
        .map(|(i, q)| (sorted(*q), i))
        .collect();
    let mut padded: HashMap<usize, bool> =
        (0..quads.len()).map(|i| (region.root(i), false)).collect();
    for (cell, _) in hex.hexes.iter().zip(poor).filter(|(_, p)| **p) {
        let mut roots: Vec<usize> = HEX_FACES
            .iter()
            .filter_map(|face| quad_of.get(&sorted(face.map(|l| cell[l]))))
            .map(|&q| region.root(q))
            .collect();
        roots.sort_unstable();
        for pair in roots.windows(2).filter(|w| w[0] == w[1]) {
            padded.insert(pair[0], true);
        }
    }
    padded
}

/// Per region (by root), whether it holds a vertex of a poor hex.
fn regions_touching(
    hex: &HexMesh,
    quads: &[[usize; 4]],
    poor: &[bool],
    region: &mut Regions,
) -> HashMap<usize, bool> {
    let mut near_poor = vec![false; hex.positions.len()];
    for (cell, _) in hex.hexes.iter().zip(poor).filter(|(_, p)| **p) {
        for &v in cell {
            near_poor[v] = true;
        }
    }
    let mut padded = HashMap::new();
    for (i, q) in quads.iter().enumerate() {
        let e = padded.entry(region.root(i)).or_insert(false);
        *e |= q.iter().any(|&v| near_poor[v]);
    }
    padded
}

/// The two quads of each boundary edge; `None` when an edge has another number.
fn edge_quads(quads: &[[usize; 4]]) -> Option<HashMap<(usize, usize), [usize; 2]>> {
    let mut seen: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (i, q) in quads.iter().enumerate() {
        for k in 0..4 {
            let (a, b) = (q[k], q[(k + 1) % 4]);
            seen.entry((a.min(b), a.max(b))).or_default().push(i);
        }
    }
    seen.into_iter()
        .map(|(e, qs)| match qs[..] {
            [a, b] => Some((e, [a, b])),
            _ => None,
        })
        .collect()
}

/// Unit outward normal and centre of each quad.
fn quad_frames(hex: &HexMesh, quads: &[[usize; 4]]) -> (Vec<Vec3>, Vec<Vec3>) {
    quads
        .iter()
        .map(|q| {
            let p = q.map(|v| hex.positions[v]);
            let area = (p[2] - p[0]).cross(&(p[3] - p[1]));
            let n = area.try_normalize(0.0).unwrap_or_else(Vec3::zeros);
            (n, (p[0] + p[1] + p[2] + p[3]) / 4.0)
        })
        .unzip()
}

/// Union-find over quads.
struct Regions {
    parent: Vec<usize>,
}

impl Regions {
    fn new(n: usize) -> Self {
        Regions {
            parent: (0..n).collect(),
        }
    }

    fn root(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }

    fn join(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.root(a), self.root(b));
        self.parent[ra.max(rb)] = ra.min(rb);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::padding::pad_quads;
    use crate::test_meshes::{grid, min_sj, no_cancel};
    use polycube_hexex::hex_boundary;
    use polycube_mesh::quality::hex_scaled_jacobian;

    #[test]
    fn only_the_face_of_a_poor_hex_is_padded_and_the_layer_ends_square() {
        // A 3 x 3 x 3 block whose middle top hex, touching the top face only, is poor.
        let raw = grid([3, 3, 3], 1.0);
        let quads = hex_boundary(&raw).quads;
        let top = |q: &[usize; 4]| q.iter().all(|&v| raw.positions[v].z > 2.5);
        let centre_top = (0..raw.hexes.len())
            .find(|&h| {
                let c: Vec3 = raw.hexes[h].iter().map(|&v| raw.positions[v]).sum::<Vec3>() / 8.0;
                (c - Vec3::new(1.5, 1.5, 2.5)).norm() < 1e-9
            })
            .expect("the middle hex of the top layer");
        let mut poor = vec![false; raw.hexes.len()];
        poor[centre_top] = true;
        let selected = quads_to_pad(&raw, &quads, &poor, 35.0).expect("a part of the boundary");
        for (q, s) in quads.iter().zip(&selected) {
            assert_eq!(*s, top(q), "{q:?}");
        }
        let padded = pad_quads(&raw, &quads, &selected, 0.3, 0.1);
        assert_eq!(padded.boundary_quads, 9);
        assert_eq!(padded.new_vertices, 16);
        let b = hex_boundary(&padded.hex);
        assert!(b.closed_manifold());
        // The top's 9 quads, the 45 others, and the 12 side faces where the layer ends.
        assert_eq!(b.quads.len(), 9 + 45 + 12);
        assert_eq!(b.euler_characteristic, 2);
        for h in 0..padded.hex.hexes.len() {
            let sj = hex_scaled_jacobian(&padded.hex.hexes[h].map(|v| padded.hex.positions[v]));
            // The new hexes along the top's edges are boxes, not wedges.
            assert!(sj > 0.99, "hex {h}: {sj}");
        }
    }

    #[test]
    fn only_the_region_holding_two_faces_of_a_poor_hex_is_padded_and_opens_it() {
        // A 2 x 2 x 3 block whose outer vertical edge (2, 2) is pulled to
        // (1.5, 1.5): the corner column's two outer faces lie in one plane,
        // a flat angle of 180 degrees, and form a region of their own (45
        // degrees from the sides x = 2 and y = 2, 90 from the top and bottom).
        let mut raw = grid([2, 2, 3], 1.0);
        for p in raw.positions.iter_mut() {
            if p.x == 2.0 && p.y == 2.0 {
                *p = Vec3::new(1.5, 1.5, p.z);
            }
        }
        // The middle hex of the corner column.
        let corner_hex = 1 + 2 + 4;
        assert!(min_sj(&raw) < 1e-9, "{}", min_sj(&raw));
        let quads = hex_boundary(&raw).quads;
        let poor: Vec<bool> = (0..raw.hexes.len()).map(|h| h % 4 == 3).collect();
        let selected = quads_to_pad(&raw, &quads, &poor, 35.0).expect("a part of the boundary");
        let slanted = |q: &[usize; 4]| {
            q.iter()
                .all(|&v| raw.positions[v].x + raw.positions[v].y > 3.0 - 1e-9)
        };
        for (q, s) in quads.iter().zip(&selected) {
            // The old rule padded every region the hex touches: all of them.
            assert_eq!(*s, slanted(q), "{q:?}");
        }
        assert_eq!(selected.iter().filter(|s| **s).count(), 6);
        let surface = crate::test_meshes::surface_of(&raw);
        let smoothed = |mut hex: HexMesh| {
            let options = crate::smoothing::SmoothOptions::default();
            crate::smoothing::smooth(&mut hex, Some(&surface), &options, &no_cancel).unwrap();
            hex
        };
        let padded = pad_quads(&raw, &quads, &selected, 0.3, 0.1).hex;
        assert!(hex_boundary(&padded).closed_manifold());
        let padded = smoothed(padded);
        let opened = hex_scaled_jacobian(&padded.hexes[corner_hex].map(|v| padded.positions[v]));
        assert!(opened > 0.2, "the corner hex opens: {opened}");
        let whole = smoothed(crate::padding::pad(&raw, 0.3, 0.1).hex);
        // No worse than the whole layer, whose wedges at the block's edges cost it.
        assert!(
            min_sj(&padded) >= min_sj(&whole) - 1e-9,
            "{} against {}",
            min_sj(&padded),
            min_sj(&whole)
        );
    }

    #[test]
    fn nothing_poor_or_everything_needed_leaves_the_choice_to_pad() {
        let raw = grid([2, 2, 2], 1.0);
        let quads = hex_boundary(&raw).quads;
        assert_eq!(quads_to_pad(&raw, &quads, &vec![false; 8], 35.0), None);
        // Every hex of a 2 x 2 x 2 block touches every face.
        assert_eq!(quads_to_pad(&raw, &quads, &vec![true; 8], 35.0), None);
    }

    #[test]
    fn a_layer_does_not_end_at_a_concave_crease() {
        // An L: a 4 x 4 block without its 2 x 2 corner at x, y > 2. Its inner
        // faces y = 2 (x > 2) and x = 2 (y > 2) meet at a concave crease.
        let mut raw = grid([4, 4, 1], 1.0);
        let centre = |m: &HexMesh, h: usize| -> Vec3 {
            m.hexes[h].iter().map(|&v| m.positions[v]).sum::<Vec3>() / 8.0
        };
        let keep: Vec<bool> = (0..raw.hexes.len())
            .map(|h| {
                let c = centre(&raw, h);
                c.x < 2.0 || c.y < 2.0
            })
            .collect();
        let hexes = raw
            .hexes
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(h, _)| *h);
        raw.hexes = hexes.collect();
        let quads = hex_boundary(&raw).quads;
        let on = |q: &[usize; 4], axis: usize, value: f64| {
            q.iter()
                .all(|&v| (raw.positions[v][axis] - value).abs() < 1e-9)
        };
        // The poor hex touches the inner face y = 2, not the inner face x = 2.
        let poor: Vec<bool> = (0..raw.hexes.len())
            .map(|h| (centre(&raw, h) - Vec3::new(3.5, 1.5, 0.5)).norm() < 1e-9)
            .collect();
        assert_eq!(poor.iter().filter(|p| **p).count(), 1);
        let selected = quads_to_pad(&raw, &quads, &poor, 35.0).expect("a part of the boundary");
        for (q, s) in quads.iter().zip(&selected) {
            if on(q, 1, 2.0) || on(q, 0, 2.0) || on(q, 0, 4.0) || on(q, 2, 0.0) {
                assert!(*s, "{q:?} is padded");
            }
            if on(q, 1, 0.0) || on(q, 0, 0.0) || on(q, 1, 4.0) {
                assert!(!*s, "{q:?} is not padded");
            }
        }
        let padded = pad_quads(&raw, &quads, &selected, 0.3, 0.1);
        assert!(hex_boundary(&padded.hex).closed_manifold());
        // Before smoothing, no worse than the whole layer (whose hexes at the
        // concave crease are the worst of both).
        let whole = crate::padding::pad(&raw, 0.3, 0.1);
        assert!(min_sj(&padded.hex) >= min_sj(&whole.hex) - 1e-12);
        assert!(min_sj(&padded.hex) > 0.0);
    }
}
