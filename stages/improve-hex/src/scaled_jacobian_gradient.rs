//! The gradient of a hex's scaled Jacobian with respect to one corner, for
//! the ascent directions of [`crate::worst_hex`] (Sec. 10): exact, where a
//! central difference costs six measurements of the hexes around a vertex
//! and carries its own truncation error.
//!
//! The scaled Jacobian is the smallest unit determinant
//! u = det J / (|j_0| |j_1| |j_2|) over the nine frames of
//! [`crate::frame_energy`]; away from ties its gradient is that of the frame
//! giving the minimum, zero when that frame does not move with the corner.
//! With the cofactor columns c_i (c_0 = j_1 x j_2, ...), du/dj_i =
//! c_i / (|j_0| |j_1| |j_2|) - u j_i / |j_i|^2, and the corner moves column i
//! by its weight in [`FRAME_WEIGHTS`].

use polycube_mesh::Vec3;

use crate::frame_energy::{FRAME_WEIGHTS, FRAMES_OF_CORNER, frame};

/// The scaled Jacobian of the hex with corners `p`, the frames that do not
/// move with corner `k` giving `away` (as for
/// [`scaled_jacobian_moving`](polycube_mesh::quality::scaled_jacobian_moving)),
/// and its gradient with respect to corner `k`.
pub(crate) fn scaled_jacobian_gradient(p: &[Vec3; 8], k: usize, away: f64) -> (f64, Vec3) {
    let mut min = away;
    let mut gradient = Vec3::zeros();
    for &f in &FRAMES_OF_CORNER[k] {
        let j = frame(p, f);
        let lengths = j.map(|c| c.norm());
        let product = lengths[0] * lengths[1] * lengths[2];
        if product == 0.0 {
            // A zero column: the unit determinant is 0 whatever the corner does.
            if 0.0 < min {
                min = 0.0;
                gradient = Vec3::zeros();
            }
            continue;
        }
        let cofactor = [j[1].cross(&j[2]), j[2].cross(&j[0]), j[0].cross(&j[1])];
        let u = j[0].dot(&cofactor[0]) / product;
        if u < min {
            min = u;
            let w = FRAME_WEIGHTS[f][k];
            gradient = (0..3)
                .map(|i| (cofactor[i] / product - j[i] * (u / (lengths[i] * lengths[i]))) * w[i])
                .sum();
        }
    }
    (min.clamp(-1.0, 1.0), gradient)
}

#[cfg(test)]
mod tests {
    use polycube_mesh::quality::{hex_scaled_jacobian, scaled_jacobian_away_from};

    use super::*;

    /// A unit cube with every corner moved, so that one frame gives the minimum.
    fn hex() -> [Vec3; 8] {
        let cube = crate::test_meshes::grid([1, 1, 1], 1.0);
        let shift = [
            [0.05, -0.02, 0.01],
            [0.1, 0.03, -0.04],
            [-0.12, 0.2, 0.05],
            [0.02, -0.06, 0.11],
            [-0.03, 0.04, -0.07],
            [0.08, -0.1, 0.02],
            [0.15, 0.05, -0.2],
            [-0.04, 0.09, 0.06],
        ];
        std::array::from_fn(|i| {
            let [x, y, z] = shift[i];
            cube.positions[cube.hexes[0][i]] + Vec3::new(x, y, z)
        })
    }

    #[test]
    fn the_gradient_is_the_derivative_of_the_scaled_jacobian_at_every_corner() {
        let p = hex();
        let mut moved = 0;
        for k in 0..8 {
            let away = scaled_jacobian_away_from(&p, k);
            let (value, gradient) = scaled_jacobian_gradient(&p, k, away);
            assert!(
                (value - hex_scaled_jacobian(&p)).abs() < 1e-14,
                "corner {k}"
            );
            moved += usize::from(gradient != Vec3::zeros());
            let h = 1e-6;
            for axis in 0..3 {
                let (mut a, mut b) = (p, p);
                a[k][axis] += h;
                b[k][axis] -= h;
                let central = (hex_scaled_jacobian(&a) - hex_scaled_jacobian(&b)) / (2.0 * h);
                // The central difference errs by O(h^2) times the third derivative.
                assert!(
                    (central - gradient[axis]).abs() < 1e-8,
                    "corner {k}, axis {axis}: {central} against {}",
                    gradient[axis]
                );
            }
        }
        // The worst frame moves with its corner and neighbours (or, the
        // centre frame, with every corner): the gradients are not all zero.
        assert!(moved >= 4, "{moved} corners with a gradient");
    }

    #[test]
    fn a_corner_the_worst_frame_does_not_contain_has_no_gradient() {
        let mut p = hex();
        // Corner 6 pulled towards the centre: frame 6 is the worst by far,
        // and corner 0 is in neither it nor its three neighbours' frames.
        p[6] = Vec3::new(0.6, 0.6, 0.6);
        let away = scaled_jacobian_away_from(&p, 0);
        let (value, gradient) = scaled_jacobian_gradient(&p, 0, away);
        assert!((value - hex_scaled_jacobian(&p)).abs() < 1e-14);
        assert_eq!(value, away, "the worst frame is one corner 0 does not move");
        assert_eq!(gradient, Vec3::zeros());
    }
}
