//! The barrier energy of one hex, from its nine Jacobian frames (the eight
//! corner frames and the centre frame Verdict's scaled Jacobian measures,
//! Stimpson et al. 2007), with its gradient per corner (Sec. 10; the barrier
//! follows the foldover-free regularization of Garanzha et al. 2021).
//!
//! Each frame J (3 x 3, columns the frame's edge vectors) is measured by the
//! scale-free shape ratio s = det J / (|J|_F^2 / 3)^(3/2), which lies in
//! [-1, 1], is 1 exactly for a scaled rotation and has the sign of det J.
//! Its energy is 1 / chi(s, eps) with chi(s, eps) = (s + sqrt(eps^2 + s^2)) / 2:
//! for eps = 0 that is 1 / s, a barrier that is infinite at a flat frame; for
//! eps > 0 it is finite for inverted frames too and still decreases towards
//! positive s, so an inverted hex can be untangled, and it approaches the pure
//! barrier as eps shrinks. Scale-free means a hex is not pulled towards any
//! size, only towards a cube shape, so padding layers of any thickness are fine.

type Matrix3 = nalgebra::Matrix3<f64>;
use polycube_mesh::Vec3;

/// Per frame and per hex corner, the coefficient of that corner's position in
/// each of the frame's three columns: column c of frame f is
/// sum over k of `FRAME_WEIGHTS[f][k][c]` times corner k.
pub const FRAME_WEIGHTS: [[[f64; 3]; 8]; 9] = frame_weights();

// The frames are Verdict's: the corner neighbours of the quality module.
use polycube_mesh::quality::HEX_CORNER_NEIGHBORS as CORNER_NEIGHBOURS;

const fn frame_weights() -> [[[f64; 3]; 8]; 9] {
    let mut w = [[[0.0; 3]; 8]; 9];
    let mut corner = 0;
    while corner < 8 {
        let mut c = 0;
        while c < 3 {
            w[corner][CORNER_NEIGHBOURS[corner][c]][c] += 1.0;
            w[corner][corner][c] -= 1.0;
            c += 1;
        }
        corner += 1;
    }
    // The centre frame: derivatives of the trilinear map at the centre
    // (times 4), the principal axes of Verdict.
    let signs: [[f64; 8]; 3] = [
        [-1.0, 1.0, 1.0, -1.0, -1.0, 1.0, 1.0, -1.0],
        [-1.0, -1.0, 1.0, 1.0, -1.0, -1.0, 1.0, 1.0],
        [-1.0, -1.0, -1.0, -1.0, 1.0, 1.0, 1.0, 1.0],
    ];
    let mut k = 0;
    while k < 8 {
        let mut c = 0;
        while c < 3 {
            w[8][k][c] = signs[c][k];
            c += 1;
        }
        k += 1;
    }
    w
}

/// The columns of frame `f` of a hex with corners `p`.
pub fn frame(p: &[Vec3; 8], f: usize) -> [Vec3; 3] {
    // The corner frames directly: they are the smoothing's inner loop, and
    // the general sum below visits all eight corners for four.
    if f < 8 {
        return CORNER_NEIGHBOURS[f].map(|n| p[n] - p[f]);
    }
    // The centre frame: the signed sums of FRAME_WEIGHTS[8], added in
    // corner order as the weighted sum would add them.
    [
        -p[0] + p[1] + p[2] - p[3] - p[4] + p[5] + p[6] - p[7],
        -p[0] - p[1] + p[2] + p[3] - p[4] - p[5] + p[6] + p[7],
        -p[0] - p[1] - p[2] - p[3] + p[4] + p[5] + p[6] + p[7],
    ]
}

/// The shape ratio s of a frame: det J / (|J|_F^2 / 3)^(3/2), in [-1, 1];
/// 0 for a zero frame.
pub fn shape_ratio(j: &[Vec3; 3]) -> f64 {
    let m = (j[0].norm_squared() + j[1].norm_squared() + j[2].norm_squared()) / 3.0;
    if m <= 0.0 {
        return 0.0;
    }
    j[0].cross(&j[1]).dot(&j[2]) / (m * m.sqrt())
}

/// The smallest shape ratio over the nine frames: positive exactly when
/// every frame Verdict's scaled Jacobian looks at is positive.
pub fn min_shape_ratio(p: &[Vec3; 8]) -> f64 {
    (0..9)
        .map(|f| shape_ratio(&frame(p, f)))
        .fold(f64::INFINITY, f64::min)
}

/// Shape ratios above this have a square that does not underflow.
const NO_UNDERFLOW: f64 = 1e-150;

/// chi(s, eps) with its first and second derivatives in s. With eps = 0
/// and s > 0, r = |s| = s exactly (in binary floating point the square
/// root of a rounded square is the number, short of underflow), so chi = s,
/// chi' = 1, chi'' = 0: the same bits without the root (eps is 0 once every
/// frame is positive, which is most of the smoothing). Inlined, the callers
/// that need no second derivative do not compute it.
#[inline]
fn chi(s: f64, eps: f64) -> (f64, f64, f64) {
    if eps == 0.0 && s > NO_UNDERFLOW {
        return (s, 1.0, 0.0);
    }
    let r = (eps * eps + s * s).sqrt();
    let value = 0.5 * (s + r);
    if r > 0.0 {
        (value, 0.5 * (1.0 + s / r), 0.5 * eps * eps / (r * r * r))
    } else {
        (value, 1.0, 0.0)
    }
}

/// The energy of one frame alone, as [`frame_energy`] computes it (the same
/// operations, so the same bits): the line searches only compare energies.
pub fn frame_energy_value(j: &[Vec3; 3], eps: f64) -> Option<f64> {
    frame_energy_and_shape(j, eps).map(|(e, _)| e)
}

/// [`frame_energy_value`] with the frame's shape ratio.
fn frame_energy_and_shape(j: &[Vec3; 3], eps: f64) -> Option<(f64, f64)> {
    let m = (j[0].norm_squared() + j[1].norm_squared() + j[2].norm_squared()) / 3.0;
    if m <= 0.0 || !m.is_finite() {
        return None;
    }
    let s = j[0].cross(&j[1]).dot(&j[2]) / (m * m.sqrt());
    let (c, _, _) = chi(s, eps);
    if c <= 0.0 {
        return None;
    }
    Some((1.0 / c, s))
}

/// [`corner_energy`] without the gradient (the same bits), with the smallest
/// shape ratio of the five frames corner `k` moves. A frame's shape ratio is
/// at most its unit determinant (the geometric mean of the column lengths is
/// at most their quadratic mean), so that ratio bounds from below the part of
/// the scaled Jacobian that moves with the corner.
pub fn corner_energy_and_shape(p: &[Vec3; 8], eps: f64, k: usize) -> Option<(f64, f64)> {
    let mut total = 0.0;
    let mut shape = f64::INFINITY;
    for &f in &FRAMES_OF_CORNER[k] {
        let (e, s) = frame_energy_and_shape(&frame(p, f), eps)?;
        total += e;
        shape = shape.min(s);
    }
    Some((total, shape))
}

/// The energy of one frame and its derivative with respect to the columns;
/// `None` for a zero frame (every position of a corner collapsed onto its
/// neighbours), which no step may reach.
pub fn frame_energy(j: &[Vec3; 3], eps: f64) -> Option<(f64, [Vec3; 3])> {
    let m = (j[0].norm_squared() + j[1].norm_squared() + j[2].norm_squared()) / 3.0;
    if m <= 0.0 || !m.is_finite() {
        return None;
    }
    let det = j[0].cross(&j[1]).dot(&j[2]);
    let m32 = m * m.sqrt();
    let s = det / m32;
    let (c, dc, _) = chi(s, eps);
    if c <= 0.0 {
        return None;
    }
    let energy = 1.0 / c;
    let de_ds = -dc / (c * c);
    // ds/dJ = cof(J) / m^(3/2) - det J / m^(5/2).
    let cof = [j[1].cross(&j[2]), j[2].cross(&j[0]), j[0].cross(&j[1])];
    let k = det / (m32 * m);
    let grad = [0, 1, 2].map(|c| (cof[c] / m32 - j[c] * k) * de_ds);
    Some((energy, grad))
}

/// The energy of one frame whose columns move with a point x as
/// j_c + w_c x, with its gradient and exact Hessian in x. With the weight
/// sums u = sum w_c ds/dj_c, C = sum w_c cof_c and J = sum w_c j_c the
/// Hessian is E'' u u^T + E' (-(C J^T + J C^T) / m^(5/2)
/// + 5/3 det J J^T / m^(7/2) - det |w|^2 I / m^(5/2)); the second
/// derivatives of the cofactors cancel, since they are skew and the weights
/// symmetric. So a Newton step costs one pass over the frames, not four.
pub fn frame_energy_in(j: &[Vec3; 3], w: &[f64; 3], eps: f64) -> Option<(f64, Vec3, Matrix3)> {
    let m = (j[0].norm_squared() + j[1].norm_squared() + j[2].norm_squared()) / 3.0;
    if m <= 0.0 || !m.is_finite() {
        return None;
    }
    let det = j[0].cross(&j[1]).dot(&j[2]);
    let m32 = m * m.sqrt();
    let m52 = m32 * m;
    let s = det / m32;
    let (c, dc, ddc) = chi(s, eps);
    if c <= 0.0 {
        return None;
    }
    let energy = 1.0 / c;
    let de = -dc / (c * c);
    let dde = 2.0 * dc * dc / (c * c * c) - ddc / (c * c);
    let cof = [j[1].cross(&j[2]), j[2].cross(&j[0]), j[0].cross(&j[1])];
    let cw = cof[0] * w[0] + cof[1] * w[1] + cof[2] * w[2];
    let jw = j[0] * w[0] + j[1] * w[1] + j[2] * w[2];
    let ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    // ds/dx = sum w_c (cof_c / m^(3/2) - det j_c / m^(5/2)).
    let u = cw / m32 - jw * (det / m52);
    let d2s = -(cw * jw.transpose() + jw * cw.transpose()) / m52
        + jw * jw.transpose() * (5.0 / 3.0 * det / (m52 * m))
        - Matrix3::identity() * (det * ww / m52);
    Some((energy, u * de, u * u.transpose() * dde + d2s * de))
}

/// [`corner_energy`] with the gradient and the 3 x 3 Hessian with respect
/// to corner `k`'s position.
pub fn corner_energy_hessian(p: &[Vec3; 8], eps: f64, k: usize) -> Option<(f64, Vec3, Matrix3)> {
    let mut total = 0.0;
    let mut g = Vec3::zeros();
    let mut h = Matrix3::zeros();
    for &f in &FRAMES_OF_CORNER[k] {
        let (e, ge, he) = frame_energy_in(&frame(p, f), &FRAME_WEIGHTS[f][k], eps)?;
        total += e;
        g += ge;
        h += he;
    }
    Some((total, g, h))
}

/// The frames each corner appears in: its own, its three neighbours' and the centre.
pub const FRAMES_OF_CORNER: [[usize; 5]; 8] = frames_of_corner();

const fn frames_of_corner() -> [[usize; 5]; 8] {
    let mut out = [[8; 5]; 8];
    let mut k = 0;
    while k < 8 {
        let mut n = 0;
        let mut f = 0;
        while f < 8 {
            let w = FRAME_WEIGHTS[f][k];
            if w[0] != 0.0 || w[1] != 0.0 || w[2] != 0.0 {
                out[k][n] = f;
                n += 1;
            }
            f += 1;
        }
        k += 1;
    }
    out
}

/// The energy of a hex (the sum over its nine frames) and, when `grad` is
/// given, adds the derivative with respect to corner `corner` to it.
/// `None` when a frame is zero.
pub fn hex_energy(p: &[Vec3; 8], eps: f64, corner: Option<(usize, &mut Vec3)>) -> Option<f64> {
    frames_energy(p, eps, &[0, 1, 2, 3, 4, 5, 6, 7, 8], corner)
}

/// The part of [`hex_energy`] that depends on corner `k`: the energy of the
/// five frames it appears in, with the gradient added to `grad`.
pub fn corner_energy(p: &[Vec3; 8], eps: f64, k: usize, grad: Option<&mut Vec3>) -> Option<f64> {
    frames_energy(p, eps, &FRAMES_OF_CORNER[k], grad.map(|g| (k, g)))
}

fn frames_energy(
    p: &[Vec3; 8],
    eps: f64,
    frames: &[usize],
    corner: Option<(usize, &mut Vec3)>,
) -> Option<f64> {
    let mut total = 0.0;
    let mut out = corner;
    for &f in frames {
        let j = frame(p, f);
        let Some((k, acc)) = out.as_mut() else {
            total += frame_energy_value(&j, eps)?;
            continue;
        };
        let (e, g) = frame_energy(&j, eps)?;
        total += e;
        let w = FRAME_WEIGHTS[f][*k];
        for c in 0..3 {
            if w[c] != 0.0 {
                **acc += g[c] * w[c];
            }
        }
    }
    Some(total)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> [Vec3; 8] {
        [
            [0., 0., 0.],
            [1., 0., 0.],
            [1., 1., 0.],
            [0., 1., 0.],
            [0., 0., 1.],
            [1., 0., 1.],
            [1., 1., 1.],
            [0., 1., 1.],
        ]
        .map(|c| Vec3::new(c[0], c[1], c[2]))
    }

    #[test]
    fn the_frames_are_the_weighted_sums() {
        let mut p = cube();
        p[2] += Vec3::new(0.1, -0.3, 0.2);
        p[7] += Vec3::new(-0.05, 0.15, 0.3);
        for f in 0..9 {
            let mut cols = [Vec3::zeros(); 3];
            for (k, w) in FRAME_WEIGHTS[f].iter().enumerate() {
                for c in 0..3 {
                    cols[c] += p[k] * w[c];
                }
            }
            assert_eq!(frame(&p, f), cols, "frame {f}");
        }
    }

    #[test]
    fn a_cube_has_shape_ratio_one_in_every_frame() {
        let p = cube();
        for f in 0..9 {
            assert!(
                (shape_ratio(&frame(&p, f)) - 1.0).abs() < 1e-12,
                "frame {f}"
            );
        }
        let e = hex_energy(&p, 0.0, None).unwrap();
        assert!((e - 9.0).abs() < 1e-12);
    }

    #[test]
    fn the_gradient_matches_finite_differences() {
        let mut p = cube();
        p[6] += Vec3::new(0.3, -0.2, 0.4);
        p[1] += Vec3::new(-0.1, 0.25, 0.05);
        for eps in [0.0, 0.3] {
            for k in [0, 6] {
                let mut g = Vec3::zeros();
                hex_energy(&p, eps, Some((k, &mut g))).unwrap();
                let h = 1e-6;
                for d in 0..3 {
                    let mut a = p;
                    let mut b = p;
                    a[k][d] += h;
                    b[k][d] -= h;
                    let fd = (hex_energy(&a, eps, None).unwrap()
                        - hex_energy(&b, eps, None).unwrap())
                        / (2.0 * h);
                    assert!(
                        (fd - g[d]).abs() < 1e-5 * (1.0 + fd.abs()),
                        "{fd} vs {}",
                        g[d]
                    );
                }
            }
        }
    }

    #[test]
    fn the_hessian_matches_finite_differences_of_the_gradient() {
        let mut p = cube();
        p[6] += Vec3::new(0.3, -0.2, 0.4);
        p[1] += Vec3::new(-0.1, 0.25, 0.05);
        p[3] += Vec3::new(0.05, -0.1, 0.2);
        for eps in [0.0, 0.3] {
            for k in [0, 1, 6] {
                let (e, g, h) = corner_energy_hessian(&p, eps, k).unwrap();
                let mut g0 = Vec3::zeros();
                let e0 = corner_energy(&p, eps, k, Some(&mut g0)).unwrap();
                assert!((e - e0).abs() < 1e-12 * e0.abs());
                assert!((g - g0).norm() < 1e-12 * (1.0 + g0.norm()));
                let delta = 1e-6;
                for d in 0..3 {
                    let (mut a, mut b) = (p, p);
                    a[k][d] += delta;
                    b[k][d] -= delta;
                    let (mut ga, mut gb) = (Vec3::zeros(), Vec3::zeros());
                    corner_energy(&a, eps, k, Some(&mut ga)).unwrap();
                    corner_energy(&b, eps, k, Some(&mut gb)).unwrap();
                    let fd = (ga - gb) / (2.0 * delta);
                    let col = h.column(d).into_owned();
                    assert!(
                        (fd - col).norm() < 1e-5 * (1.0 + fd.norm()),
                        "eps {eps} corner {k} column {d}: {fd:?} vs {col:?}"
                    );
                }
                assert!((h - h.transpose()).norm() < 1e-9 * (1.0 + h.norm()));
            }
        }
    }

    #[test]
    fn a_corner_moves_only_the_frames_it_is_in() {
        let mut p = cube();
        p[3] += Vec3::new(0.2, 0.1, -0.3);
        let mut q = p;
        q[3] += Vec3::new(-0.1, 0.05, 0.1);
        let full = hex_energy(&q, 0.0, None).unwrap() - hex_energy(&p, 0.0, None).unwrap();
        let part =
            corner_energy(&q, 0.0, 3, None).unwrap() - corner_energy(&p, 0.0, 3, None).unwrap();
        assert!((full - part).abs() < 1e-12, "{full} vs {part}");
        assert_eq!(FRAMES_OF_CORNER[0], [0, 1, 3, 4, 8]);
    }

    #[test]
    fn the_moving_frames_shape_ratio_bounds_the_scaled_jacobian_from_below() {
        use polycube_mesh::quality::{hex_scaled_jacobian, scaled_jacobian_away_from};
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut tight = 0;
        for _ in 0..2000 {
            let mut p = cube();
            for c in p.iter_mut() {
                *c += Vec3::new(next(), next(), next()) * 0.6;
            }
            // Anisotropic hexes too: a padding layer is a third as thick.
            for c in p.iter_mut() {
                c.z *= 0.3 + (next() + 0.5);
            }
            for k in 0..8 {
                let (e, shape) = corner_energy_and_shape(&p, 0.1, k).unwrap();
                assert_eq!(e, corner_energy(&p, 0.1, k, None).unwrap());
                if shape > 0.0 {
                    // The hex's scaled Jacobian is the smaller of the frames
                    // away from k and those moving with it.
                    let sj = hex_scaled_jacobian(&p);
                    let bound = shape.min(scaled_jacobian_away_from(&p, k));
                    assert!(sj >= bound - 1e-12, "{sj} < {bound}");
                    tight += usize::from(sj < bound + 0.05);
                }
            }
        }
        // The bound is not empty: it is close for some hexes.
        assert!(tight > 0);
    }

    #[test]
    fn without_eps_the_energy_skips_the_root_and_keeps_its_bits() {
        // chi with eps = 0 taken the long way, for positive shape ratios.
        let long = |s: f64| {
            let r = (0.0f64 * 0.0 + s * s).sqrt();
            (0.5 * (s + r), 0.5 * (1.0 + s / r))
        };
        let mut s = 1.0;
        while s > 1e-140 {
            for t in [s, s * 0.7391, s * 0.31] {
                let (c, dc, ddc) = chi(t, 0.0);
                assert_eq!((c, dc), long(t), "s = {t}");
                assert_eq!(ddc, 0.0);
            }
            s *= 0.83;
        }
    }

    #[test]
    fn an_inverted_corner_has_finite_energy_only_with_eps() {
        let mut p = cube();
        // Push corner 0 through the opposite face: its frame turns inside out.
        p[0] = Vec3::new(0.8, 0.8, 1.2);
        assert!(min_shape_ratio(&p) < 0.0);
        assert!(hex_energy(&p, 0.1, None).unwrap().is_finite());
        // Moving it back lowers the energy: the barrier untangles.
        let mut q = p;
        q[0] = Vec3::new(0.4, 0.4, 0.6);
        assert!(hex_energy(&q, 0.1, None).unwrap() < hex_energy(&p, 0.1, None).unwrap());
    }
}
