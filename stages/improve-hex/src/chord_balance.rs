//! Boundary vertices off a curved surface by the depth of their chords
//! (Sec. 10; issue 11: the volume and the Hausdorff distance of coarse
//! meshes).
//!
//! With every boundary vertex on the input surface, each boundary quad is a
//! chord: it lies inside a convex part of the surface and outside a concave
//! one. A quad of side L on a surface of curvature k lies k L^2 / 4 inside at
//! its centre and k L^2 / 6 on average, so a coarse mesh of a curved part
//! loses volume (torus at 1536 hexes: 2.8%, beyond the verdict's 2%) and its
//! Hausdorff distance is the chords' depth. Each vertex off the input's
//! creases moves along its outward normal by the mean depth of its quads
//! (Simpson's rule on each quad, exact for a quadric surface): the volume is
//! then kept to second order, and the boundary lies k L^2 / 6 out at the
//! vertices and k L^2 / 12 in at the centres, two thirds of the chord depth
//! at most. Vertices on creases stay: a crease is where the input is sharp,
//! and moving its vertices would round it.
//!
//! A vertex moves only where no hex around it drops below the smaller of its
//! scaled Jacobian and the floor, as in crease snapping, so the worst hex
//! never gets worse. Solvers that need every boundary node on the geometry
//! keep them there with the stage's `volume_slack` (the volume error below
//! which nothing moves; 1 turns the balance off).

use polycube_hexex::hex_boundary;
use polycube_mesh::quality::hex_scaled_jacobian;
use polycube_mesh::{HexMesh, Vec3};

use crate::smoothing::{Adjacency, ON_CREASE};
use crate::surface::SurfaceQuery;

/// What [`balance_chords`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChordBalance {
    /// Boundary vertices moved off the surface.
    pub moved_vertices: usize,
    /// Boundary vertices that would have moved but for the floor.
    pub held_vertices: usize,
    /// The largest distance a vertex moved.
    pub max_offset: f64,
}

/// Simpson's weights on a 3 x 3 lattice of a quad, summing to 1.
const SIMPSON: [f64; 3] = [1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0];

/// A point of the bilinear quad `q` at parameters (u, w) in [0, 1]^2.
fn bilinear(q: &[Vec3; 4], u: f64, w: f64) -> Vec3 {
    q[0] * ((1.0 - u) * (1.0 - w))
        + q[1] * (u * (1.0 - w))
        + q[2] * (u * w)
        + q[3] * ((1.0 - u) * w)
}

/// Moves the boundary vertices of `hex` off the input creases along their
/// outward normals by the mean depth of their quads below the surface of
/// `query` (negative where the quads bulge out), where no hex around drops
/// below the smaller of its scaled Jacobian and `floor`.
pub fn balance_chords(hex: &mut HexMesh, query: &SurfaceQuery, floor: f64) -> ChordBalance {
    let adjacency = Adjacency::new(hex);
    // Per vertex: the sum of area times mean depth, of area, and of the
    // area-weighted outward normals of its quads.
    let n = hex.positions.len();
    let mut depth_area = vec![0.0; n];
    let mut area = vec![0.0; n];
    let mut normal = vec![Vec3::zeros(); n];
    let mut hint = 0;
    // The boundary quads are oriented outward, so is their normal.
    for q in hex_boundary(hex).quads {
        let p = q.map(|v| hex.positions[v]);
        let nq = (p[2] - p[0]).cross(&(p[3] - p[1])) * 0.5;
        let a = nq.norm();
        if a <= 0.0 {
            continue;
        }
        let unit = nq / a;
        let mut mean_depth = 0.0;
        for (i, wu) in SIMPSON.iter().enumerate() {
            for (j, ww) in SIMPSON.iter().enumerate() {
                let x = bilinear(&p, 0.5 * i as f64, 0.5 * j as f64);
                let (y, _) = query.project(&x, &mut hint);
                mean_depth += wu * ww * (y - x).dot(&unit);
            }
        }
        for v in q {
            depth_area[v] += a * mean_depth;
            area[v] += a;
            normal[v] += nq;
        }
    }
    let mut out = ChordBalance::default();
    let mut crease_hint = 0;
    let mut boundary: Vec<usize> = (0..n).filter(|&v| area[v] > 0.0).collect();
    boundary.sort_unstable();
    for v in boundary {
        let length = (area[v] / 4.0).sqrt().max(f64::MIN_POSITIVE);
        let x = hex.positions[v];
        if query.crease_distance(&x, &mut crease_hint) <= ON_CREASE * length {
            continue;
        }
        let Some(direction) = normal[v].try_normalize(0.0) else {
            continue;
        };
        let offset = depth_area[v] / area[v];
        if offset == 0.0 || !offset.is_finite() {
            continue;
        }
        let y = x + direction * offset;
        let keeps_floor = adjacency.of(v).iter().all(|&(h, _)| {
            let cell = hex.hexes[h];
            let before = hex_scaled_jacobian(&cell.map(|u| hex.positions[u]));
            let after =
                hex_scaled_jacobian(&cell.map(|u| if u == v { y } else { hex.positions[u] }));
            after >= before.min(floor)
        });
        if keeps_floor {
            hex.positions[v] = y;
            out.moved_vertices += 1;
            out.max_offset = out.max_offset.max(offset.abs());
        } else {
            out.held_vertices += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::{DEFAULT_FEATURE_ANGLE, Surface};
    use crate::test_meshes::{grid, min_sj};

    /// Curvature of the top of [`vaulted_block`]: z = 1 + C (1 - x^2).
    const C: f64 = 0.5;

    fn vault(x: f64) -> f64 {
        1.0 + C * (1.0 - x * x)
    }

    /// The solid under the vault over [-1, 1] x [0, 1], its top a polyline
    /// of 256 segments, and a 4 x 4 x 1 block of hexes with every vertex
    /// on it: the top quads are chords 0.5 wide.
    fn vaulted_block() -> (HexMesh, Surface) {
        let mut hex = grid([4, 4, 1], 1.0);
        for p in &mut hex.positions {
            let x = -1.0 + 0.5 * p.x;
            *p = Vec3::new(x, 0.25 * p.y, p.z * vault(x));
        }
        let segments = 256;
        let xs: Vec<f64> = (0..=segments)
            .map(|i| -1.0 + 2.0 * i as f64 / segments as f64)
            .collect();
        let mut positions = Vec::new();
        // Per x: bottom front, bottom back, top back, top front.
        for &x in &xs {
            for (y, z) in [(0.0, 0.0), (1.0, 0.0), (1.0, vault(x)), (0.0, vault(x))] {
                positions.push(Vec3::new(x, y, z));
            }
        }
        let at = |i: usize, corner: usize| 4 * i + corner;
        let mut triangles = Vec::new();
        for i in 0..segments {
            let j = i + 1;
            // Faces of the strip between x_i and x_j, each outward.
            let faces = [[0, 1], [1, 2], [2, 3], [3, 0]];
            for [c, d] in faces {
                triangles.push([at(i, c), at(j, c), at(j, d)]);
                triangles.push([at(i, c), at(j, d), at(i, d)]);
            }
        }
        for (i, reversed) in [(0, false), (segments, true)] {
            let (a, b, c, d) = (at(i, 0), at(i, 1), at(i, 2), at(i, 3));
            if reversed {
                triangles.extend([[a, b, c], [a, c, d]]);
            } else {
                triangles.extend([[a, c, b], [a, d, c]]);
            }
        }
        (
            hex,
            Surface::from_indexed(&positions, &triangles, DEFAULT_FEATURE_ANGLE),
        )
    }

    fn volume(hex: &HexMesh) -> f64 {
        (0..hex.hexes.len())
            .map(|h| {
                polycube_hexex::quality_report::hex_volume(&hex.hexes[h].map(|v| hex.positions[v]))
            })
            .sum()
    }

    #[test]
    fn vertices_rise_by_the_mean_depth_of_their_chords_and_creases_stay() {
        let (mut hex, surface) = vaulted_block();
        let exact = 2.0 + 4.0 * C / 3.0;
        let lost = 1.0 - volume(&hex) / exact;
        // Four chords 0.5 wide, each C L^3 / 6 short per unit depth.
        assert!(
            (lost - 4.0 * C * 0.125 / 6.0 / exact).abs() < 1e-3,
            "{lost}"
        );
        let before = hex.positions.clone();
        let min_before = min_sj(&hex);
        let query = SurfaceQuery::new(&surface);
        let b = balance_chords(&mut hex, &query, min_before);
        assert!(
            min_sj(&hex) >= min_before,
            "{} from {min_before}",
            min_sj(&hex)
        );
        for (v, (p, q)) in before.iter().zip(&hex.positions).enumerate() {
            let on_crease = p.x.abs() == 1.0 || p.y == 0.0 || p.y == 1.0;
            if on_crease {
                assert_eq!(p, q, "vertex {v} on a crease");
            } else if p.z == 0.0 {
                assert!((p - q).norm() < 1e-12, "vertex {v} on the flat bottom");
            }
        }
        // The top vertex over x = 0 rises straight up by the mean depth of
        // its two chords: C L^2 / 6 vertically, times the cosine of their
        // slope (1/4) along their normals.
        let top = before
            .iter()
            .position(|p| p.x == 0.0 && p.y == 0.5 && p.z > 1.0)
            .expect("the top vertex over x = 0");
        let rise = hex.positions[top] - before[top];
        let expected = C * 0.25 / 6.0 / (1.0f64 + 0.0625).sqrt();
        assert!(rise.x.abs() < 1e-12 && rise.y.abs() < 1e-12, "{rise:?}");
        assert!(
            (rise.z - expected).abs() < 0.01 * expected,
            "{} against {expected}",
            rise.z
        );
        // The worst hexes are the two steep ends: the six top vertices next
        // to them would lower them, and stay; the three over x = 0 rise.
        assert_eq!((b.moved_vertices, b.held_vertices), (3, 6), "{b:?}");
        assert!(1.0 - volume(&hex) / exact < lost);

        // With no floor to keep, all nine interior top vertices rise; those
        // next to the creases stay, so only their share of the volume comes
        // back: more than half here.
        let (mut hex, _) = vaulted_block();
        let b = balance_chords(&mut hex, &query, 0.0);
        assert_eq!((b.moved_vertices, b.held_vertices), (9, 0), "{b:?}");
        let left = 1.0 - volume(&hex) / exact;
        assert!(left > 0.0 && left < 0.5 * lost, "{left} of {lost}");
    }
}
