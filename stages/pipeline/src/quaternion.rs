//! Rotation quaternions `[w, x, y, z]` as the state stores them (the
//! field of stage I): their rotation matrix, the one conversion stages
//! outside stage I need. Stage I's quaternion algebra is in
//! `polycube_soft_align::quaternion`.

use nalgebra::Matrix3;

/// The rotation matrix of quaternion `(w, x, y, z)`, normalized first; the
/// identity for a (numerically) zero quaternion, which only an
/// unconstrained, disconnected tet could produce.
pub fn rotation_matrix(q: &[f64; 4]) -> Matrix3<f64> {
    let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    let [w, x, y, z] = if n > 1e-300 {
        q.map(|c| c / n)
    } else {
        [1.0, 0.0, 0.0, 0.0]
    };
    Matrix3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    )
}
