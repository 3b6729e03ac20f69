//! Element quality as the Verdict library defines it (Stimpson et al. 2007):
//! scaled Jacobian, shape and stretch of hexahedra, scaled Jacobian of tets.

use crate::geometry::Vec3;

/// For each corner of a hex (Medit / VTK order), its three neighbours in an
/// order that makes the corner frame right-handed on a valid hex.
pub const HEX_CORNER_NEIGHBORS: [[usize; 3]; 8] = [
    [1, 3, 4],
    [2, 0, 5],
    [3, 1, 6],
    [0, 2, 7],
    [7, 5, 0],
    [4, 6, 1],
    [5, 7, 2],
    [6, 4, 3],
];

/// The 12 edges of a hex (Medit / VTK corner order).
pub const HEX_EDGES: [[usize; 2]; 12] = [
    [0, 1],
    [1, 2],
    [2, 3],
    [3, 0],
    [4, 5],
    [5, 6],
    [6, 7],
    [7, 4],
    [0, 4],
    [1, 5],
    [2, 6],
    [3, 7],
];

/// The 4 main diagonals of a hex.
const HEX_DIAGONALS: [[usize; 2]; 4] = [[0, 6], [1, 7], [2, 4], [3, 5]];

fn corner_frame(p: &[Vec3; 8], corner: usize) -> [Vec3; 3] {
    HEX_CORNER_NEIGHBORS[corner].map(|n| p[n] - p[corner])
}

fn det3(a: &Vec3, b: &Vec3, c: &Vec3) -> f64 {
    a.cross(b).dot(c)
}

/// The three principal axes at the hex centre (derivatives of the trilinear map).
fn principal_axes(p: &[Vec3; 8]) -> [Vec3; 3] {
    let x1 = (p[1] - p[0]) + (p[2] - p[3]) + (p[5] - p[4]) + (p[6] - p[7]);
    let x2 = (p[3] - p[0]) + (p[2] - p[1]) + (p[7] - p[4]) + (p[6] - p[5]);
    let x3 = (p[4] - p[0]) + (p[5] - p[1]) + (p[6] - p[2]) + (p[7] - p[3]);
    [x1, x2, x3]
}

/// Scaled Jacobian of a hex: the smallest determinant of unit edge frames at
/// the eight corners and of the unit principal axes at the centre, in [-1, 1];
/// 1 for a cube, <= 0 for an inverted or degenerate hex.
pub fn hex_scaled_jacobian(p: &[Vec3; 8]) -> f64 {
    let mut min = frame_unit_det(principal_axes(p));
    // Each edge is in two corner frames: its length once, not twice (the
    // smoothing's line searches call this for every trial position).
    let lengths = HEX_EDGES.map(|[a, b]| (p[b] - p[a]).norm());
    for corner in 0..8 {
        let frame_lengths = CORNER_EDGES[corner].map(|e| lengths[e]);
        min = min.min(unit_det(corner_frame(p, corner), frame_lengths));
    }
    min.clamp(-1.0, 1.0)
}

/// The smallest unit determinant of the four corner frames of a hex that do
/// not move with corner `k` (not clamped): the part of
/// [`hex_scaled_jacobian`] a search over positions of corner `k` measures
/// once, for [`scaled_jacobian_moving`].
pub fn scaled_jacobian_away_from(p: &[Vec3; 8], k: usize) -> f64 {
    (0..8)
        .filter(|&c| c != k && !HEX_CORNER_NEIGHBORS[k].contains(&c))
        .map(|c| frame_unit_det(corner_frame(p, c)))
        .fold(f64::INFINITY, f64::min)
}

/// [`hex_scaled_jacobian`] of `p`, bit for bit, given `away`, the
/// [`scaled_jacobian_away_from`] corner `k` of the same hex with any
/// position of corner `k`: only the five frames that move with it (its own,
/// its three neighbours' and the centre) are measured.
pub fn scaled_jacobian_moving(p: &[Vec3; 8], k: usize, away: f64) -> f64 {
    let moving = std::iter::once(k)
        .chain(HEX_CORNER_NEIGHBORS[k])
        .map(|c| frame_unit_det(corner_frame(p, c)))
        .fold(away, f64::min);
    moving
        .min(frame_unit_det(principal_axes(p)))
        .clamp(-1.0, 1.0)
}

/// det / (product of the column lengths); 0 with a zero column.
fn frame_unit_det(frame: [Vec3; 3]) -> f64 {
    unit_det(frame, frame.map(|c| c.norm()))
}

/// [`frame_unit_det`] with the column lengths given.
fn unit_det([a, b, c]: [Vec3; 3], [la, lb, lc]: [f64; 3]) -> f64 {
    if la == 0.0 || lb == 0.0 || lc == 0.0 {
        0.0
    } else {
        det3(&a, &b, &c) / (la * lb * lc)
    }
}

/// For each corner, the index in [`HEX_EDGES`] of the edge to each of its
/// [`HEX_CORNER_NEIGHBORS`].
const CORNER_EDGES: [[usize; 3]; 8] = corner_edges();

const fn corner_edges() -> [[usize; 3]; 8] {
    let mut out = [[0; 3]; 8];
    let mut corner = 0;
    while corner < 8 {
        let mut c = 0;
        while c < 3 {
            let n = HEX_CORNER_NEIGHBORS[corner][c];
            let mut e = 0;
            while e < 12 {
                let [a, b] = HEX_EDGES[e];
                if (a == corner && b == n) || (a == n && b == corner) {
                    out[corner][c] = e;
                }
                e += 1;
            }
            c += 1;
        }
        corner += 1;
    }
    out
}

/// Shape of a hex: the smallest 3 det(A)^(2/3) / |A|_F^2 over the corner
/// frames A, in [0, 1]; 1 for a cube, 0 when any corner is inverted.
pub fn hex_shape(p: &[Vec3; 8]) -> f64 {
    let mut min = f64::INFINITY;
    for corner in 0..8 {
        let [a, b, c] = corner_frame(p, corner);
        let det = det3(&a, &b, &c);
        if det <= 0.0 {
            return 0.0;
        }
        let frobenius2 = a.norm_squared() + b.norm_squared() + c.norm_squared();
        min = min.min(3.0 * det.powf(2.0 / 3.0) / frobenius2);
    }
    min
}

/// Stretch of a hex: sqrt(3) times the shortest edge over the longest
/// diagonal; 1 for a cube.
pub fn hex_stretch(p: &[Vec3; 8]) -> f64 {
    let shortest = HEX_EDGES
        .iter()
        .map(|[a, b]| (p[*a] - p[*b]).norm())
        .fold(f64::INFINITY, f64::min);
    let longest = HEX_DIAGONALS
        .iter()
        .map(|[a, b]| (p[*a] - p[*b]).norm())
        .fold(0.0, f64::max);
    if longest == 0.0 {
        0.0
    } else {
        3f64.sqrt() * shortest / longest
    }
}

/// Scaled Jacobian of a tet: sqrt(2) times six its signed volume over the
/// largest product of the three edge lengths at a corner; 1 for a regular
/// tet, negative when inverted.
pub fn tet_scaled_jacobian(p: &[Vec3; 4]) -> f64 {
    let six_volume = det3(&(p[1] - p[0]), &(p[2] - p[0]), &(p[3] - p[0]));
    let l = |a: usize, b: usize| (p[a] - p[b]).norm();
    let products = [
        l(0, 1) * l(0, 2) * l(0, 3),
        l(1, 0) * l(1, 2) * l(1, 3),
        l(2, 0) * l(2, 1) * l(2, 3),
        l(3, 0) * l(3, 1) * l(3, 2),
    ];
    let largest = products.iter().copied().fold(0.0, f64::max);
    if largest == 0.0 {
        0.0
    } else {
        (2f64.sqrt() * six_volume / largest).clamp(-1.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pseudo-random number in [-0.5, 0.5) (a linear congruential step;
    /// `polycube_testkit::uniform` minus 0.5, which this crate cannot use:
    /// the test kit depends on it).
    fn uniform(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    /// The scaled Jacobian as defined, every frame's lengths measured anew.
    fn scaled_jacobian_by_definition(p: &[Vec3; 8]) -> f64 {
        let unit_det = |[a, b, c]: [Vec3; 3]| {
            let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
            if la == 0.0 || lb == 0.0 || lc == 0.0 {
                0.0
            } else {
                det3(&a, &b, &c) / (la * lb * lc)
            }
        };
        (0..8)
            .map(|k| unit_det(corner_frame(p, k)))
            .fold(unit_det(principal_axes(p)), f64::min)
            .clamp(-1.0, 1.0)
    }

    #[test]
    fn a_moving_corner_gives_the_whole_scaled_jacobian_bit_for_bit() {
        let mut seed = 777u64;
        let mut next = || uniform(&mut seed);
        for trial in 0..400 {
            let before = unit_cube().map(|c| c + Vec3::new(next(), next(), next()) * 0.5);
            let k = trial % 8;
            let away = scaled_jacobian_away_from(&before, k);
            let mut after = before;
            after[k] += Vec3::new(next(), next(), next()) * 0.8;
            assert_eq!(
                scaled_jacobian_moving(&after, k, away).to_bits(),
                hex_scaled_jacobian(&after).to_bits(),
                "trial {trial}"
            );
        }
    }

    #[test]
    fn shared_edge_lengths_give_the_definition_bit_for_bit() {
        for (k, (a, b)) in CORNER_EDGES.iter().zip(HEX_CORNER_NEIGHBORS).enumerate() {
            for (e, n) in a.iter().zip(b) {
                let [u, v] = HEX_EDGES[*e];
                assert!((u, v) == (k, n) || (u, v) == (n, k));
            }
        }
        let mut seed = 12345u64;
        let mut next = || uniform(&mut seed);
        for _ in 0..500 {
            let p = unit_cube().map(|c| c + Vec3::new(next(), next(), next()) * 0.6);
            assert_eq!(
                hex_scaled_jacobian(&p).to_bits(),
                scaled_jacobian_by_definition(&p).to_bits()
            );
        }
    }

    fn unit_cube() -> [Vec3; 8] {
        [
            Vec3::new(0., 0., 0.),
            Vec3::new(1., 0., 0.),
            Vec3::new(1., 1., 0.),
            Vec3::new(0., 1., 0.),
            Vec3::new(0., 0., 1.),
            Vec3::new(1., 0., 1.),
            Vec3::new(1., 1., 1.),
            Vec3::new(0., 1., 1.),
        ]
    }

    #[test]
    fn a_cube_scores_one_everywhere() {
        let c = unit_cube();
        assert!((hex_scaled_jacobian(&c) - 1.0).abs() < 1e-15);
        assert!((hex_shape(&c) - 1.0).abs() < 1e-15);
        assert!((hex_stretch(&c) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn a_sheared_hex_has_the_sine_of_its_angle_as_scaled_jacobian() {
        // Shear the top by (s, 0, 0): the corner frames lose orthogonality.
        let s = 0.5;
        let mut p = unit_cube();
        for v in &mut p[4..] {
            v.x += s;
        }
        let expected = 1.0 / (1.0 + s * s).sqrt();
        assert!((hex_scaled_jacobian(&p) - expected).abs() < 1e-12);
        // det = 1 and |A|_F^2 = 2 + (1 + s^2) at the worst corner.
        let shape = 3.0 / (3.0 + s * s);
        assert!((hex_shape(&p) - shape).abs() < 1e-12);
    }

    #[test]
    fn a_box_has_stretch_from_its_edges_and_diagonal() {
        let mut p = unit_cube();
        for v in &mut p {
            v.z *= 2.0;
        }
        let expected = 3f64.sqrt() * 1.0 / 6f64.sqrt();
        assert!((hex_stretch(&p) - expected).abs() < 1e-12);
        assert!((hex_scaled_jacobian(&p) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn an_inverted_hex_is_negative() {
        let mut p = unit_cube();
        p.swap(0, 4);
        p.swap(1, 5);
        p.swap(2, 6);
        p.swap(3, 7);
        assert!(hex_scaled_jacobian(&p) < 0.0);
        assert_eq!(hex_shape(&p), 0.0);
    }

    #[test]
    fn a_regular_tet_scores_one_and_a_flipped_one_minus_one() {
        let s = 1.0 / 2f64.sqrt();
        let mut p = [
            Vec3::new(1., 0., -s),
            Vec3::new(-1., 0., -s),
            Vec3::new(0., 1., s),
            Vec3::new(0., -1., s),
        ];
        if det3(&(p[1] - p[0]), &(p[2] - p[0]), &(p[3] - p[0])) < 0.0 {
            p.swap(2, 3);
        }
        assert!((tet_scaled_jacobian(&p) - 1.0).abs() < 1e-12);
        p.swap(2, 3);
        assert!((tet_scaled_jacobian(&p) + 1.0).abs() < 1e-12);
    }
}
