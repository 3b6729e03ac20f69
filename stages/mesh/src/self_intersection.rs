//! Whether a closed triangle surface crosses itself.
//!
//! Candidate pairs come from a uniform grid of cells about one mean edge
//! long: each triangle is entered in the cells its bounding box touches, and
//! a pair is tested once, in the lowest cell of the overlap of their boxes.
//! Two triangles sharing nothing cross when an edge of one passes through
//! the other (where two triangles cut each other, the ends of the common
//! segment lie on edges); sharing one corner, when the opposite edge of one
//! passes through the other; sharing an edge, when they fold flat onto each
//! other. Tests are strict, with a tolerance scaled to the triangles, so
//! touching without crossing is not reported: on a welded closed manifold
//! surface, touching is already caught as a non-manifold point or edge.

use crate::Vec3;

/// Relative tolerance of the orientation tests, in units of the cube of the
/// longest edge involved: far above rounding error (1e-16), far below any
/// real crossing.
const TOLERANCE: f64 = 1e-10;

/// The first pair of crossing triangles (lower index first), if any.
pub fn find_self_intersection(
    positions: &[[f64; 3]],
    triangles: &[[usize; 3]],
) -> Option<[usize; 2]> {
    if triangles.len() < 2 {
        return None;
    }
    let p: Vec<Vec3> = positions.iter().map(|&x| Vec3::from(x)).collect();
    let boxes: Vec<(Vec3, Vec3)> = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| p[v]);
            (a.inf(&b).inf(&c), a.sup(&b).sup(&c))
        })
        .collect();
    let (mut lo, mut hi) = boxes[0];
    let mut edge_sum = 0.0;
    for (t, (l, h)) in triangles.iter().zip(&boxes) {
        lo = lo.inf(l);
        hi = hi.sup(h);
        edge_sum +=
            (p[t[1]] - p[t[0]]).norm() + (p[t[2]] - p[t[1]]).norm() + (p[t[0]] - p[t[2]]).norm();
    }
    let mean = edge_sum / (3 * triangles.len()) as f64;
    let extent = hi - lo;
    // About one mean edge per cell, but never more cells per axis than
    // keeps the grid linear in the triangle count.
    let max_per_axis = (4.0 * (triangles.len() as f64).cbrt()).max(1.0);
    let cell = (0..3)
        .map(|c| extent[c] / max_per_axis)
        .fold(mean.max(f64::MIN_POSITIVE), f64::max);
    let index = |x: f64, c: usize| (((x - lo[c]) / cell).floor() as i64).max(0);
    let mut entries: Vec<([i64; 3], u32)> = Vec::with_capacity(4 * triangles.len());
    for (t, (l, h)) in boxes.iter().enumerate() {
        let (a, b) = (
            [0, 1, 2].map(|c| index(l[c], c)),
            [0, 1, 2].map(|c| index(h[c], c)),
        );
        for i in a[0]..=b[0] {
            for j in a[1]..=b[1] {
                for k in a[2]..=b[2] {
                    entries.push(([i, j, k], t as u32));
                }
            }
        }
    }
    entries.sort_unstable();
    let mut best: Option<[usize; 2]> = None;
    let mut start = 0;
    while start < entries.len() {
        let mut end = start + 1;
        while end < entries.len() && entries[end].0 == entries[start].0 {
            end += 1;
        }
        let cell_key = entries[start].0;
        for x in start..end {
            for y in x + 1..end {
                let (s, t) = (entries[x].1 as usize, entries[y].1 as usize);
                let (bs, bt) = (&boxes[s], &boxes[t]);
                let overlap_lo = bs.0.sup(&bt.0);
                let overlap_hi = bs.1.inf(&bt.1);
                if (0..3).any(|c| overlap_lo[c] > overlap_hi[c]) {
                    continue;
                }
                // Test each pair in one cell only.
                if [0, 1, 2].map(|c| index(overlap_lo[c], c)) != cell_key {
                    continue;
                }
                if cross(&p, &triangles[s], &triangles[t]) {
                    let pair = [s.min(t), s.max(t)];
                    if best.is_none_or(|b| pair < b) {
                        best = Some(pair);
                    }
                }
            }
        }
        start = end;
    }
    best
}

/// 6 times the signed volume of (a, b, c, d).
fn orient(a: &Vec3, b: &Vec3, c: &Vec3, d: &Vec3) -> f64 {
    (b - a).cross(&(c - a)).dot(&(d - a))
}

/// The sign of `x` with |x| <= eps counted as 0.
fn sign(x: f64, eps: f64) -> i8 {
    if x > eps {
        1
    } else if x < -eps {
        -1
    } else {
        0
    }
}

/// Whether segment (p, q) passes strictly through the interior of triangle (a, b, c).
fn segment_crosses(p: &Vec3, q: &Vec3, a: &Vec3, b: &Vec3, c: &Vec3, eps: f64) -> bool {
    let (sp, sq) = (sign(orient(a, b, c, p), eps), sign(orient(a, b, c, q), eps));
    if sp == 0 || sq == 0 || sp == sq {
        return false;
    }
    let s1 = sign(orient(p, q, a, b), eps);
    let s2 = sign(orient(p, q, b, c), eps);
    let s3 = sign(orient(p, q, c, a), eps);
    s1 != 0 && s1 == s2 && s2 == s3
}

/// Whether triangles `s` and `t` cross (see the module comment).
fn cross(p: &[Vec3], s: &[usize; 3], t: &[usize; 3]) -> bool {
    let shared: Vec<usize> = s.iter().copied().filter(|v| t.contains(v)).collect();
    let longest = s
        .iter()
        .chain(t)
        .flat_map(|&a| s.iter().chain(t).map(move |&b| (a, b)))
        .map(|(a, b)| (p[a] - p[b]).norm())
        .fold(0.0, f64::max);
    let eps = TOLERANCE * longest.powi(3);
    let [a, b, c] = s.map(|v| p[v]);
    let [d, e, f] = t.map(|v| p[v]);
    match shared.len() {
        0 => {
            [(a, b), (b, c), (c, a)]
                .iter()
                .any(|(x, y)| segment_crosses(x, y, &d, &e, &f, eps))
                || [(d, e), (e, f), (f, d)]
                    .iter()
                    .any(|(x, y)| segment_crosses(x, y, &a, &b, &c, eps))
        }
        1 => {
            let v = shared[0];
            let opposite = |tri: &[usize; 3]| {
                let k = tri.iter().position(|&w| w == v).unwrap_or(0);
                (p[tri[(k + 1) % 3]], p[tri[(k + 2) % 3]])
            };
            let (x, y) = opposite(s);
            let (u, w) = opposite(t);
            segment_crosses(&x, &y, &d, &e, &f, eps) || segment_crosses(&u, &w, &a, &b, &c, eps)
        }
        _ => {
            // Folded flat: the far corner of t lies in s's plane, on the same
            // side of the shared edge as s's far corner.
            let far = |tri: &[usize; 3]| {
                tri.iter()
                    .copied()
                    .find(|v| !shared.contains(v))
                    .unwrap_or(tri[0])
            };
            let (g, h) = (p[far(s)], p[far(t)]);
            let (m, n) = (p[shared[0]], p[shared[1]]);
            if sign(orient(&a, &b, &c, &h), eps) != 0 {
                return false;
            }
            let normal = (b - a).cross(&(c - a));
            let side = |x: &Vec3| (n - m).cross(&(x - m)).dot(&normal);
            side(&g) * side(&h) > 0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_touching_and_folded_pairs() {
        let pts = vec![
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 2.0, 0.0],
            // A triangle piercing the first.
            [0.5, 0.5, -1.0],
            [0.5, 0.5, 1.0],
            [3.0, 3.0, 0.5],
            // One folded flat onto the first across its edge 0-1.
            [1.0, 1.0, 0.0],
            // One hinged on edge 0-1, standing up.
            [1.0, 0.0, 1.0],
        ];
        assert_eq!(
            find_self_intersection(&pts, &[[0, 1, 2], [3, 4, 5]]),
            Some([0, 1])
        );
        assert_eq!(
            find_self_intersection(&pts, &[[0, 1, 2], [1, 0, 6]]),
            Some([0, 1])
        );
        assert_eq!(find_self_intersection(&pts, &[[0, 1, 2], [1, 0, 7]]), None);
        // Sharing the corner 0 and crossing beyond it.
        let pts2 = vec![
            [0.0, 0.0, 0.0],
            [3.0, 0.0, 0.0],
            [0.0, 3.0, 0.0],
            [1.0, 1.0, -1.0],
            [1.0, 1.0, 1.0],
        ];
        assert_eq!(
            find_self_intersection(&pts2, &[[0, 1, 2], [0, 3, 4]]),
            Some([0, 1])
        );
        let pts3 = vec![
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 2.0, 0.0],
            [-1.0, -1.0, -1.0],
            [-1.0, -1.0, 1.0],
        ];
        assert_eq!(find_self_intersection(&pts3, &[[0, 1, 2], [0, 3, 4]]), None);
    }
}
