//! Padding (Sec. 10): one new layer of hexes along the whole boundary
//! ([`pad`]), or under a chosen part of it ([`pad_quads`]).
//!
//! A raw hex is squeezed flat where a polycube edge lies on a smooth part of
//! the boundary: two of its faces lie on the surface at almost 180 degrees and
//! no motion of vertices kept on the surface can open that angle. After
//! padding, every hex of the old mesh has all its faces inside, and each new
//! hex has exactly one face on the surface, so smoothing can fold the old
//! boundary hexes open.
//!
//! Each boundary quad gets a new hex between the old boundary, pulled inward,
//! and a copy of it that stays where the old boundary was. Of the two
//! choices, pulling the old vertices inward keeps the new boundary exactly
//! where extraction put it (on the input surface, with the raw Hausdorff
//! distance), while placing new vertices outward would leave them off the
//! surface until a projection that might fold the thin new layer. A vertex
//! moves inward along its area-weighted boundary normal by `depth` times the
//! mean length of its boundary edges; where that takes an old hex from at
//! least the `floor` quality to below it (thin parts, concave corners), the
//! move is halved, down to 1/64 of it, so the new layer never has zero
//! thickness. Hexes already below the floor are not protected: they are the
//! flat ones the layer is for, and shortening their moves would leave the
//! layer too thin for smoothing to open them.

use std::collections::HashMap;

use polycube_hexex::hex_boundary;
use polycube_mesh::hex_mesh::BoundaryFace;
use polycube_mesh::quality::hex_scaled_jacobian;
use polycube_mesh::{HexMesh, Vec3};

/// Default inward offset, in mean boundary edge lengths. A third leaves
/// one-hex-thick parts a third thick after both sides moved.
pub const DEFAULT_DEPTH: f64 = 0.3;

/// How many times a move that hurts an old hex is halved.
const HALVINGS: usize = 6;

/// The padded mesh and what padding did.
#[derive(Debug, Clone)]
pub struct Padding {
    /// The old hexes (same indices) followed by one new hex per boundary quad.
    pub hex: HexMesh,
    /// Boundary quads of the input mesh: the number of new hexes.
    pub boundary_quads: usize,
    /// New vertices: one per old boundary vertex.
    pub new_vertices: usize,
    /// Boundary vertices whose inward move was shortened.
    pub shortened_moves: usize,
}

/// Pads `hex` with one layer along its boundary (see the module comment).
/// Old vertex `v` keeps its index; new vertices are appended.
pub fn pad(hex: &HexMesh, depth: f64, floor: f64) -> Padding {
    let quads = hex_boundary(hex).quads;
    let all = vec![true; quads.len()];
    pad_quads(hex, &quads, &all, depth, floor)
}

/// Pads the boundary quads of `hex` marked in `selected` (`quads` is
/// `hex_boundary(hex).quads`): one new hex under each. A vertex whose
/// boundary quads are all selected moves inward as in [`pad`]; one on the
/// border of the selection (a convex crease, see `local_padding`) moves
/// along the unselected side, away from the crease, so the new layer ends
/// there with a side face on that side instead of a wedge.
pub fn pad_quads(
    hex: &HexMesh,
    quads: &[[usize; 4]],
    selected: &[bool],
    depth: f64,
    floor: f64,
) -> Padding {
    let n = hex.positions.len();
    let mut copy_of: HashMap<usize, usize> = HashMap::new();
    let mut order = Vec::new();
    let mut normal = vec![Vec3::zeros(); n];
    let mut outside_normal = vec![Vec3::zeros(); n];
    let mut edge_sum = vec![0.0; n];
    let mut edge_count = vec![0usize; n];
    for (q, &chosen) in quads.iter().zip(selected) {
        let p = q.map(|v| hex.positions[v]);
        let area = 0.5 * (p[2] - p[0]).cross(&(p[3] - p[1]));
        if !chosen {
            for &v in q {
                outside_normal[v] += area;
            }
            continue;
        }
        for i in 0..4 {
            let v = q[i];
            normal[v] += area;
            let len = (p[(i + 1) % 4] - p[i]).norm();
            edge_sum[v] += len;
            edge_count[v] += 1;
            edge_sum[q[(i + 1) % 4]] += len;
            edge_count[q[(i + 1) % 4]] += 1;
            if let std::collections::hash_map::Entry::Vacant(e) = copy_of.entry(v) {
                e.insert(n + order.len());
                order.push(v);
            }
        }
    }
    let mut positions = hex.positions.clone();
    positions.extend(order.iter().map(|&v| hex.positions[v]));
    // The full move of each padded vertex.
    let moves: Vec<Vec3> = order
        .iter()
        .map(|&v| {
            let len = normal[v].norm();
            if len == 0.0 || edge_count[v] == 0 {
                return Vec3::zeros();
            }
            let inward = -normal[v] / len;
            let outside = outside_normal[v].norm();
            // On the border: inward within the unselected side's tangent plane.
            let dir = if outside > 0.0 {
                let m = outside_normal[v] / outside;
                let along = inward - m * m.dot(&inward);
                if along.norm() > 1e-3 {
                    along / along.norm()
                } else {
                    inward
                }
            } else {
                inward
            };
            dir * (depth * edge_sum[v] / edge_count[v] as f64)
        })
        .collect();
    let mut scale = vec![1.0; order.len()];
    let slot: HashMap<usize, usize> = order.iter().enumerate().map(|(i, &v)| (v, i)).collect();
    let mut hexes_of: HashMap<usize, Vec<usize>> = HashMap::new();
    for (h, cell) in hex.hexes.iter().enumerate() {
        for &v in cell {
            if slot.contains_key(&v) {
                hexes_of.entry(v).or_default().push(h);
            }
        }
    }
    let before: Vec<f64> = (0..hex.hexes.len())
        .map(|h| hex_scaled_jacobian(&hex.hexes[h].map(|v| hex.positions[v])))
        .collect();
    let mut shortened = vec![false; order.len()];
    for round in 0..=HALVINGS {
        for (i, &v) in order.iter().enumerate() {
            positions[v] = hex.positions[v] + moves[i] * scale[i];
        }
        if round == HALVINGS {
            break;
        }
        let mut any = false;
        let mut hurt = vec![false; order.len()];
        for (i, &v) in order.iter().enumerate() {
            for &h in &hexes_of[&v] {
                let sj = hex_scaled_jacobian(&hex.hexes[h].map(|u| positions[u]));
                if before[h] >= floor && sj < floor {
                    hurt[i] = true;
                    break;
                }
            }
        }
        for i in 0..order.len() {
            if hurt[i] {
                scale[i] *= 0.5;
                shortened[i] = true;
                any = true;
            }
        }
        if !any {
            break;
        }
    }
    let mut hexes = hex.hexes.clone();
    let padded: Vec<usize> = (0..quads.len()).filter(|&i| selected[i]).collect();
    for &i in &padded {
        // Bottom: the old (now inner) quad; top: its copy, both in the outward
        // order, so the top face points out and the hex is positive.
        let q = quads[i];
        let top = q.map(|v| copy_of[&v]);
        hexes.push([q[0], q[1], q[2], q[3], top[0], top[1], top[2], top[3]]);
    }
    let mut out = HexMesh {
        positions,
        hexes,
        boundary: Vec::new(),
    };
    if !hex.boundary.is_empty() {
        out.boundary = carry_tags(hex, quads, selected, &padded, &out);
    }
    Padding {
        hex: out,
        boundary_quads: padded.len(),
        new_vertices: order.len(),
        shortened_moves: shortened.iter().filter(|&&s| s).count(),
    }
}

/// The boundary tags of the padded mesh `out`: an unpadded face keeps its
/// own, the top of a new hex (local face 1) the one of the face below it,
/// and a side face where the layer ends the one of the unpadded face it
/// lies beside.
fn carry_tags(
    hex: &HexMesh,
    quads: &[[usize; 4]],
    selected: &[bool],
    padded: &[usize],
    out: &HexMesh,
) -> Vec<BoundaryFace> {
    let sorted = |mut q: [usize; 4]| {
        q.sort_unstable();
        q
    };
    let tag_of: HashMap<[usize; 4], BoundaryFace> = hex
        .tagged_boundary()
        .into_iter()
        .map(|b| (sorted(hex.face_vertices(b.hex, b.face)), b))
        .collect();
    let tag_of_quad = |q: &[usize; 4]| tag_of.get(&sorted(*q)).copied();
    // Unpadded quads by their edges, for the side faces.
    let mut beside: HashMap<(usize, usize), usize> = HashMap::new();
    for (i, q) in quads.iter().enumerate().filter(|(i, _)| !selected[*i]) {
        for k in 0..4 {
            let (a, b) = (q[k], q[(k + 1) % 4]);
            beside.insert((a.min(b), a.max(b)), i);
        }
    }
    let old = hex.hexes.len();
    let n = hex.positions.len();
    out.boundary_faces()
        .into_iter()
        .map(|(h, face)| {
            let vertices = out.face_vertices(h, face);
            let tag = if h < old {
                tag_of_quad(&vertices)
            } else {
                let below = &quads[padded[h - old]];
                let side = if face == 1 {
                    None
                } else {
                    let old_edge: Vec<usize> =
                        vertices.iter().copied().filter(|&v| v < n).collect();
                    match old_edge[..] {
                        [a, b] => beside.get(&(a.min(b), a.max(b))).map(|&i| &quads[i]),
                        _ => None,
                    }
                };
                tag_of_quad(side.unwrap_or(below))
            };
            let t = tag.unwrap_or(BoundaryFace {
                hex: h,
                face,
                patch: polycube_mesh::hex_mesh::NO_PATCH,
                label: polycube_mesh::hex_mesh::NO_LABEL,
                reference: 0,
            });
            BoundaryFace { hex: h, face, ..t }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_meshes::grid;

    #[test]
    fn a_block_gains_one_hex_per_boundary_quad_and_stays_closed() {
        let raw = grid([3, 2, 2], 1.0);
        let raw_boundary = hex_boundary(&raw);
        assert_eq!(raw_boundary.quads.len(), 2 * (6 + 6 + 4));
        let padded = pad(&raw, DEFAULT_DEPTH, 0.1);
        assert_eq!(padded.boundary_quads, 32);
        assert_eq!(padded.hex.hexes.len(), 12 + 32);
        // The 4 x 3 x 3 vertices of the block but its 2 inner ones.
        assert_eq!(padded.new_vertices, 34);
        assert_eq!(padded.hex.positions.len(), 36 + 34);
        let b = hex_boundary(&padded.hex);
        assert!(b.closed_manifold());
        assert_eq!(b.quads.len(), 32);
        assert_eq!(b.euler_characteristic, 2);
        // The new boundary is the old one, vertex for vertex.
        for q in &b.quads {
            for &v in q {
                assert!(v >= 36);
            }
        }
        assert!(padded.hex.boundary.is_empty());
        for h in 0..padded.hex.hexes.len() {
            let sj = hex_scaled_jacobian(&padded.hex.hexes[h].map(|v| padded.hex.positions[v]));
            assert!(sj > 0.0, "hex {h}: {sj}");
        }
        assert_eq!(padded.shortened_moves, 0);
    }

    #[test]
    fn padding_carries_each_boundary_face_tag_to_the_face_above_it() {
        let mut raw = grid([2, 1, 1], 1.0);
        raw.boundary = raw
            .boundary_faces()
            .into_iter()
            .enumerate()
            .map(|(i, (hex, face))| polycube_mesh::hex_mesh::BoundaryFace {
                hex,
                face,
                patch: i as u32,
                label: face,
                reference: 100 + i as i64,
            })
            .collect();
        let padded = pad(&raw, DEFAULT_DEPTH, 0.1);
        let tags = padded.hex.tagged_boundary();
        assert_eq!(padded.hex.boundary, tags, "the tags cover the new boundary");
        assert_eq!(tags.len(), 10);
        for t in &tags {
            let old = raw.boundary[t.patch as usize];
            assert_eq!(t.reference, old.reference);
            // The face above keeps the old face's outward direction.
            let centre = |m: &HexMesh, h: usize, f: u8| -> Vec3 {
                m.face_vertices(h, f)
                    .iter()
                    .map(|&v| m.positions[v])
                    .sum::<Vec3>()
                    / 4.0
            };
            let d = centre(&padded.hex, t.hex, t.face) - centre(&raw, old.hex, old.face);
            assert!(d.norm() < 1e-12, "{d:?}");
        }
    }
}
