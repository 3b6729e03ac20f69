//! Hamilton quaternions and the alignment constraint of Sec. 5.2.
//!
//! Quaternions are `[w, x, y, z]`. The rotation of a unit quaternion is
//! `R(q) v = q v q*`, so `R(p * q) = R(p) R(q)`: the right factor acts first.
//! The paper writes the aligning subspace as `q_{n->e} * q_e(alpha)`, which in
//! this convention turns about `e` *before* taking `n` to `e` and breaks the
//! alignment; the subspace that keeps `R(q) n = e` is
//! `q_e(alpha) * q_{n->e}` (equivalently `q_{n->e} * q_n(alpha)`), i.e. the
//! image of `q_e(alpha)` under *right* multiplication by `q_{n->e}`.

use nalgebra::Matrix4;
use polycube_mesh::Vec3;
use polycube_pipeline::Axis;

/// A quaternion `[w, x, y, z]`.
pub type Quat = [f64; 4];

/// The identity rotation.
pub const IDENTITY: Quat = [1.0, 0.0, 0.0, 0.0];

/// The Hamilton product `p * q`.
pub fn mul(p: &Quat, q: &Quat) -> Quat {
    let [pw, px, py, pz] = *p;
    let [qw, qx, qy, qz] = *q;
    [
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ]
}

/// The conjugate (the inverse of a unit quaternion).
pub fn conj(q: &Quat) -> Quat {
    [q[0], -q[1], -q[2], -q[3]]
}

/// Euclidean norm in R^4.
pub fn norm(q: &Quat) -> f64 {
    q.iter().map(|c| c * c).sum::<f64>().sqrt()
}

/// `q / |q|`, or the identity for a (numerically) zero quaternion, which
/// only an unconstrained, disconnected tet could produce.
pub fn normalized(q: &Quat) -> Quat {
    let n = norm(q);
    if n > 1e-300 {
        q.map(|c| c / n)
    } else {
        IDENTITY
    }
}

/// The pure quaternion `(0, v)`.
pub fn pure(v: &Vec3) -> Quat {
    [0.0, v.x, v.y, v.z]
}

/// The rotation matrix of `q`, normalized first (the pipeline's, which
/// the stages after stage I use too).
pub use polycube_pipeline::quaternion::rotation_matrix;

/// `R(q) v` for a unit quaternion.
pub fn rotate(q: &Quat, v: &Vec3) -> Vec3 {
    rotation_matrix(q) * v
}

/// The matrix of `q -> p * q` (multiplication from the left by `p`).
pub fn left_matrix(p: &Quat) -> Matrix4<f64> {
    let [w, x, y, z] = *p;
    Matrix4::new(w, -x, -y, -z, x, w, -z, y, y, z, w, -x, z, -y, x, w)
}

/// The matrix of `p -> p * q` (multiplication from the right by `q`).
pub fn right_matrix(q: &Quat) -> Matrix4<f64> {
    let [w, x, y, z] = *q;
    Matrix4::new(w, -x, -y, -z, x, w, z, -y, y, -z, w, x, z, y, -x, w)
}

/// The rotation about `axis` (unit) by `angle`: `(cos a/2, sin a/2 axis)`.
pub fn about(axis: &Vec3, angle: f64) -> Quat {
    let (s, c) = (0.5 * angle).sin_cos();
    [c, s * axis.x, s * axis.y, s * axis.z]
}

/// A unit quaternion rotating unit `n` onto unit `e` by the shortest arc.
///
/// For `n = -e` every half turn about an axis perpendicular to `n` works;
/// the aligning subspace (and so [`constraint_block`]'s `A^T A`) is the same
/// for all of them, so which one is taken cannot change any result. It is
/// taken from `n` alone (crossed with the coordinate direction least aligned
/// with it) so it is deterministic.
pub fn rotation_between(n: &Vec3, e: &Vec3) -> Quat {
    let h = n + e;
    let hn = h.norm();
    if hn > 1e-8 {
        // The half-way vector: q = (n . h, n x h) with |h| = 1 rotates by twice
        // the angle between n and h, i.e. onto e, without cancellation.
        let h = h / hn;
        let c = n.cross(&h);
        return normalized(&[n.dot(&h), c.x, c.y, c.z]);
    }
    let k = (0..3)
        .min_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()))
        .unwrap_or(0);
    let mut other = Vec3::zeros();
    other[k] = 1.0;
    let u = n.cross(&other).normalize();
    [0.0, u.x, u.y, u.z]
}

/// The components that must vanish for alignment to `axis`: all but `w` and
/// the one along the axis (a rotation about `e` is `(cos, sin e)`).
fn constrained_components(axis: Axis) -> [usize; 2] {
    match axis.dimension() {
        0 => [2, 3],
        1 => [1, 3],
        _ => [1, 2],
    }
}

/// The 2x4 block `A` of Sec. 5.2 for a facet with unit normal `n` aligned to
/// `axis`: `A q = 0` exactly when `R(q) n = e` (for unit `q`).
///
/// With `r = q_{n->e}` and `Q` the right multiplication by `r`, the aligning
/// quaternions are `Q q_e(alpha)`; `Q` is orthogonal, so `Q^-1 = Q^T`, and
/// `A` is the two rows of `Q^T` that must vanish: those of the components
/// that `q_e(alpha)` does not use (for `e = +-x` the lower two, `y` and `z`).
/// Its rows are orthonormal, so `A^T A` is a rank-2 projector.
pub fn constraint_block(n: &Vec3, axis: Axis) -> [[f64; 4]; 2] {
    let r = rotation_between(n, &axis.vector());
    let qt = right_matrix(&r).transpose();
    constrained_components(axis).map(|row| [qt[(row, 0)], qt[(row, 1)], qt[(row, 2)], qt[(row, 3)]])
}

/// `A^T A` of [`constraint_block`], the 4x4 penalty of one facet.
pub fn constraint_projector(n: &Vec3, axis: Axis) -> Matrix4<f64> {
    let a = constraint_block(n, axis);
    let mut m = Matrix4::zeros();
    for row in &a {
        for i in 0..4 {
            for j in 0..4 {
                m[(i, j)] += row[i] * row[j];
            }
        }
    }
    m
}

/// A point of the aligning subspace: `q_e(alpha) * q_{n->e}`.
pub fn aligning(n: &Vec3, axis: Axis, alpha: f64) -> Quat {
    let e = axis.vector();
    mul(&about(&e, alpha), &rotation_between(n, &e))
}

#[cfg(test)]
mod tests {
    use super::*;

    use polycube_testkit::uniform as lcg;

    fn random_unit(seed: &mut u64) -> Vec3 {
        loop {
            let v = Vec3::new(
                2.0 * lcg(seed) - 1.0,
                2.0 * lcg(seed) - 1.0,
                2.0 * lcg(seed) - 1.0,
            );
            if v.norm() > 0.1 && v.norm() < 1.0 {
                return v.normalize();
            }
        }
    }

    #[test]
    fn product_matrices_and_rotation_compose() {
        let mut s = 7;
        for _ in 0..50 {
            let p = normalized(&[
                lcg(&mut s) - 0.5,
                lcg(&mut s) - 0.5,
                lcg(&mut s) - 0.5,
                lcg(&mut s) - 0.5,
            ]);
            let q = normalized(&[
                lcg(&mut s) - 0.5,
                lcg(&mut s) - 0.5,
                lcg(&mut s) - 0.5,
                lcg(&mut s) - 0.5,
            ]);
            let pq = mul(&p, &q);
            let l = left_matrix(&p) * nalgebra::Vector4::from(q);
            let r = right_matrix(&q) * nalgebra::Vector4::from(p);
            for k in 0..4 {
                assert!((l[k] - pq[k]).abs() < 1e-14 && (r[k] - pq[k]).abs() < 1e-14);
            }
            let diff = rotation_matrix(&pq) - rotation_matrix(&p) * rotation_matrix(&q);
            assert!(diff.norm() < 1e-13);
            let v = random_unit(&mut s);
            let sandwich = mul(&mul(&p, &pure(&v)), &conj(&p));
            let rv = rotate(&p, &v);
            assert!(
                (sandwich[1] - rv.x).abs()
                    + (sandwich[2] - rv.y).abs()
                    + (sandwich[3] - rv.z).abs()
                    < 1e-13
            );
        }
    }

    #[test]
    fn the_constrained_subspace_aligns_the_normal() {
        let mut s = 11;
        let mut normals: Vec<Vec3> = (0..40).map(|_| random_unit(&mut s)).collect();
        // The antipodal and identical cases.
        for a in Axis::ALL {
            normals.push(a.vector());
            normals.push(-a.vector());
        }
        for n in &normals {
            for axis in Axis::ALL {
                let a = constraint_block(n, axis);
                for row in 0..2 {
                    for other in 0..2 {
                        let d: f64 = (0..4).map(|k| a[row][k] * a[other][k]).sum();
                        assert!((d - f64::from(row == other)).abs() < 1e-12);
                    }
                }
                for _ in 0..5 {
                    let alpha = 2.0 * std::f64::consts::PI * lcg(&mut s);
                    let q = aligning(n, axis, alpha);
                    assert!(
                        (rotate(&q, n) - axis.vector()).norm() < 1e-12,
                        "R(q) n != e for {n:?} -> {axis:?}"
                    );
                    for row in &a {
                        let d: f64 = (0..4).map(|k| row[k] * q[k]).sum();
                        assert!(d.abs() < 1e-12);
                    }
                    // The wrong order of the paper's text breaks alignment.
                    let wrong = mul(
                        &rotation_between(n, &axis.vector()),
                        &about(&axis.vector(), alpha),
                    );
                    if (alpha - std::f64::consts::PI).abs() > 0.3
                        && alpha > 0.3
                        && n.dot(&axis.vector()).abs() < 0.9
                    {
                        assert!((rotate(&wrong, n) - axis.vector()).norm() > 1e-6);
                    }
                }
                // A quaternion off the subspace is penalised.
                let off = mul(&about(&random_unit(&mut s), 1.0), &aligning(n, axis, 0.3));
                let p = constraint_projector(n, axis);
                let v = nalgebra::Vector4::from(off);
                let aligned_now = (rotate(&off, n) - axis.vector()).norm() < 1e-9;
                assert_eq!((v.transpose() * p * v)[0] < 1e-18, aligned_now);
            }
        }
    }
}
