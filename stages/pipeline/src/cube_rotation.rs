//! The 24 rotations of the chiral cube group: the rotational part of every
//! transition across a cut (Sec. 3.1, 7.3).

use std::sync::OnceLock;

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use crate::axis::Axis;

/// A rotation mapping coordinate axes to coordinate axes: a signed
/// permutation matrix with determinant +1, numbered 0..24 (0 is the identity).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct CubeRotation(u8);

/// Column `j` of rotation `i` is the image of `e_j`, as an axis index.
const fn all_rotations() -> [[u8; 3]; 24] {
    let mut out = [[0u8; 3]; 24];
    let mut n = 0;
    let perms = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let perm_parity = [1i32, -1, -1, 1, 1, -1];
    let mut p = 0;
    while p < 6 {
        let mut signs = 0;
        while signs < 8 {
            let mut det = perm_parity[p];
            let mut k = 0;
            while k < 3 {
                if signs & (1 << k) != 0 {
                    det = -det;
                }
                k += 1;
            }
            if det == 1 {
                let mut j = 0;
                while j < 3 {
                    let negative = (signs & (1 << j) != 0) as u8;
                    out[n][j] = 2 * perms[p][j] as u8 + negative;
                    j += 1;
                }
                n += 1;
            }
            signs += 1;
        }
        p += 1;
    }
    out
}

const ROTATIONS: [[u8; 3]; 24] = all_rotations();

/// The group's multiplication and inverse tables, by index.
struct GroupTables {
    compose: [[u8; 24]; 24],
    inverse: [u8; 24],
}

fn group_tables() -> &'static GroupTables {
    static TABLES: OnceLock<GroupTables> = OnceLock::new();
    TABLES.get_or_init(|| {
        let mut t = GroupTables {
            compose: [[0; 24]; 24],
            inverse: [0; 24],
        };
        for a in CubeRotation::all() {
            for b in CubeRotation::all() {
                t.compose[a.index()][b.index()] = a.compose_by_matrices(b).0;
            }
            t.inverse[a.index()] = CubeRotation::nearest(&a.matrix().transpose()).0;
        }
        t
    })
}

impl CubeRotation {
    /// The identity.
    pub const IDENTITY: CubeRotation = CubeRotation(0);

    /// All 24 rotations.
    pub fn all() -> impl Iterator<Item = CubeRotation> {
        (0..24).map(CubeRotation)
    }

    /// The rotation with index `i` in 0..24.
    pub fn from_index(i: usize) -> Option<CubeRotation> {
        (i < 24).then(|| CubeRotation(i as u8))
    }

    /// Index 0..24.
    pub fn index(self) -> usize {
        self.0 as usize
    }

    /// The image of a coordinate axis.
    pub fn apply(self, a: Axis) -> Axis {
        let image =
            Axis::from_index(ROTATIONS[self.index()][a.dimension()] as usize).expect("axis index");
        if a.sign() > 0.0 {
            image
        } else {
            image.opposite()
        }
    }

    /// The rotation matrix (entries 0 and +-1).
    pub fn matrix(self) -> Matrix3<f64> {
        let mut m = Matrix3::zeros();
        for j in 0..3 {
            let image = Axis::from_index(ROTATIONS[self.index()][j] as usize).expect("axis index");
            m[(image.dimension(), j)] = image.sign();
        }
        m
    }

    /// `self` after `other`: (self * other) x = self(other(x)).
    pub fn compose(self, other: CubeRotation) -> CubeRotation {
        // A table: the cut and transition walks compose per dual edge, and
        // the search over 24 matrices showed in the profile (2.5% of a run).
        CubeRotation(group_tables().compose[self.index()][other.index()])
    }

    /// The inverse rotation.
    pub fn inverse(self) -> CubeRotation {
        CubeRotation(group_tables().inverse[self.index()])
    }

    /// [`Self::compose`] by matrices, which the table is built from.
    fn compose_by_matrices(self, other: CubeRotation) -> CubeRotation {
        Self::nearest(&(self.matrix() * other.matrix()))
    }

    /// The cube rotation nearest to `m` in the Frobenius norm, i.e. with the
    /// largest trace(R^T m); ties go to the lower index.
    pub fn nearest(m: &Matrix3<f64>) -> CubeRotation {
        let mut best = CubeRotation::IDENTITY;
        let mut best_score = f64::NEG_INFINITY;
        for r in CubeRotation::all() {
            let score = r.matrix().component_mul(m).sum();
            if score > best_score {
                best = r;
                best_score = score;
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn there_are_24_distinct_proper_rotations_starting_with_the_identity() {
        let mats: Vec<_> = CubeRotation::all().map(|r| r.matrix()).collect();
        assert_eq!(mats[0], Matrix3::identity());
        for (i, m) in mats.iter().enumerate() {
            assert!((m.determinant() - 1.0).abs() < 1e-12);
            assert_eq!(m * m.transpose(), Matrix3::identity());
            for n in &mats[..i] {
                assert_ne!(m, n);
            }
        }
    }

    #[test]
    fn composition_inverse_and_axis_images_agree_with_matrices() {
        for a in CubeRotation::all() {
            assert_eq!(a.compose(a.inverse()), CubeRotation::IDENTITY);
            for b in CubeRotation::all() {
                assert_eq!(a.compose(b).matrix(), a.matrix() * b.matrix());
            }
            for axis in Axis::ALL {
                assert_eq!(a.apply(axis).vector(), a.matrix() * axis.vector());
            }
        }
    }

    #[test]
    fn the_tables_agree_with_the_matrices() {
        for a in CubeRotation::all() {
            for b in CubeRotation::all() {
                assert_eq!(a.compose(b).matrix(), a.matrix() * b.matrix());
            }
            assert_eq!(a.inverse().matrix(), a.matrix().transpose());
        }
    }

    #[test]
    fn nearest_recovers_a_perturbed_rotation() {
        for r in CubeRotation::all() {
            let noisy = r.matrix() + Matrix3::new(0.2, -0.1, 0.05, 0.0, 0.1, -0.2, 0.15, 0.0, -0.1);
            assert_eq!(CubeRotation::nearest(&noisy), r);
        }
    }
}
