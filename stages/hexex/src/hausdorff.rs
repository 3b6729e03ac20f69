//! The two-sided Hausdorff distance between two triangulated surfaces (the
//! hex boundary and the input boundary, issue 6 item 4), by sampling each
//! surface and finding the nearest triangle of the other in a bounding-volume
//! hierarchy.
//!
//! Each triangle is sampled on a barycentric lattice fine enough that samples
//! are at most `spacing` apart along its edges, so the sampled maximum
//! underestimates the true one by less than `spacing`.

use polycube_mesh::Vec3;

/// A triangle as its three corners.
pub type Triangle = [Vec3; 3];

/// No triangle is sampled finer than this many segments per edge, so one
/// huge triangle cannot make the sample count explode.
pub const MAX_SAMPLES_PER_EDGE: usize = 64;

/// The closest point of triangle `t` to `p` (after Ericson, Real-Time
/// Collision Detection, Sec. 5.1.5: Voronoi regions of vertices, edges, face).
pub fn closest_point_on_triangle(p: &Vec3, t: &Triangle) -> Vec3 {
    let [a, b, c] = t;
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return *a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return *b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return *c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = va + vb + vc;
    if denom <= 0.0 {
        // A degenerate triangle: fall back to the nearest of its edges' ends.
        return *[a, b, c]
            .into_iter()
            .min_by(|u, v| (p - *u).norm().total_cmp(&(p - *v).norm()))
            .unwrap_or(a);
    }
    a + ab * (vb / denom) + ac * (vc / denom)
}

/// A bounding-volume hierarchy over triangles for nearest-triangle queries:
/// median splits along the longest axis of the centroids, boxes per node.
/// Unlike a uniform grid its queries stay cheap far from the surface (where a
/// boundary misses the input by a whole cell).
pub struct TriangleBvh<'a> {
    triangles: &'a [Triangle],
    /// Triangle indices, each node owning a contiguous range.
    order: Vec<u32>,
    nodes: Vec<Node>,
}

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: Vec3,
    hi: Vec3,
    /// A leaf's triangles are `order[start..start + count]`; inner nodes have
    /// count 0, their first child right after them and the second at `right`.
    start: u32,
    count: u32,
    right: u32,
}

/// Leaves hold at most this many triangles.
const LEAF_SIZE: usize = 4;

fn box_distance2(p: &Vec3, lo: &Vec3, hi: &Vec3) -> f64 {
    (0..3)
        .map(|i| (lo[i] - p[i]).max(p[i] - hi[i]).max(0.0).powi(2))
        .sum()
}

impl<'a> TriangleBvh<'a> {
    /// Builds the hierarchy over `triangles`.
    pub fn new(triangles: &'a [Triangle]) -> Self {
        let mut bvh = TriangleBvh {
            triangles,
            order: (0..triangles.len() as u32).collect(),
            nodes: Vec::new(),
        };
        let centroids: Vec<Vec3> = triangles
            .iter()
            .map(|t| (t[0] + t[1] + t[2]) / 3.0)
            .collect();
        if !triangles.is_empty() {
            bvh.build(0, triangles.len(), &centroids);
        }
        bvh
    }

    fn build(&mut self, start: usize, end: usize, centroids: &[Vec3]) -> usize {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        let (mut clo, mut chi) = (lo, hi);
        for &t in &self.order[start..end] {
            for p in &self.triangles[t as usize] {
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
            clo = clo.inf(&centroids[t as usize]);
            chi = chi.sup(&centroids[t as usize]);
        }
        let node = self.nodes.len();
        self.nodes.push(Node {
            lo,
            hi,
            start: start as u32,
            count: (end - start) as u32,
            right: 0,
        });
        if end - start <= LEAF_SIZE {
            return node;
        }
        let axis = (chi - clo).iamax();
        let mid = (start + end) / 2;
        self.order[start..end].select_nth_unstable_by(mid - start, |a, b| {
            centroids[*a as usize][axis].total_cmp(&centroids[*b as usize][axis])
        });
        self.nodes[node].count = 0;
        self.build(start, mid, centroids);
        let right = self.build(mid, end, centroids);
        self.nodes[node].right = right as u32;
        node
    }

    /// The distance from `p` to the nearest triangle (infinite when there
    /// are none); `hint`, a triangle likely near (the previous answer), is
    /// tried first and updated to the nearest triangle.
    pub fn distance(&self, p: &Vec3, hint: &mut usize) -> f64 {
        self.nearest_until(p, -1.0, hint)
    }

    /// The distance from `p` to the nearest triangle when it is more than
    /// `bound`; otherwise some distance no more than `bound` (the search
    /// stops at the first triangle that close). A running maximum over
    /// sample points only needs this, and the hint triangle usually settles
    /// it without visiting the tree.
    pub fn distance_if_beyond(&self, p: &Vec3, bound: f64, hint: &mut usize) -> f64 {
        self.nearest_until(p, bound.max(0.0).powi(2), hint)
    }

    /// Nearest-triangle search that returns as soon as a triangle within
    /// `stop2` (a squared distance; negative: never) is found.
    fn nearest_until(&self, p: &Vec3, stop2: f64, hint: &mut usize) -> f64 {
        if self.triangles.is_empty() {
            return f64::INFINITY;
        }
        let mut best_t = (*hint).min(self.triangles.len() - 1);
        let mut best2 = (closest_point_on_triangle(p, &self.triangles[best_t]) - p).norm_squared();
        if best2 <= stop2 {
            return best2.sqrt();
        }
        // A fixed stack, not a Vec: this runs once per sample point and per
        // sliding step, and the allocation showed in the profile. Median
        // splits keep the depth at most 32 for u32 indices, and the stack
        // holds at most one node per level plus one.
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let n = stack[top] as usize;
            let node = &self.nodes[n];
            if box_distance2(p, &node.lo, &node.hi) >= best2 {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.start as usize..(node.start + node.count) as usize] {
                    let d2 = (closest_point_on_triangle(p, &self.triangles[t as usize]) - p)
                        .norm_squared();
                    if d2 < best2 {
                        best2 = d2;
                        best_t = t as usize;
                        if best2 <= stop2 {
                            *hint = best_t;
                            return best2.sqrt();
                        }
                    }
                }
                continue;
            }
            // Visit the nearer child first: push it last.
            let (a, b) = (n + 1, node.right as usize);
            let da = box_distance2(p, &self.nodes[a].lo, &self.nodes[a].hi);
            let db = box_distance2(p, &self.nodes[b].lo, &self.nodes[b].hi);
            let (far, near) = if da <= db { (b, a) } else { (a, b) };
            stack[top] = far as u32;
            stack[top + 1] = near as u32;
            top += 2;
        }
        *hint = best_t;
        best2.sqrt()
    }
}

/// Sample points of a triangle: a barycentric lattice with segments no
/// longer than `spacing` along the longest edge (corners included).
pub fn sample_triangle(t: &Triangle, spacing: f64, out: &mut Vec<Vec3>) {
    let longest = (t[1] - t[0])
        .norm()
        .max((t[2] - t[1]).norm())
        .max((t[0] - t[2]).norm());
    let n = if spacing > 0.0 {
        ((longest / spacing).ceil() as usize).clamp(1, MAX_SAMPLES_PER_EDGE)
    } else {
        1
    };
    for i in 0..=n {
        for j in 0..=n - i {
            let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
            out.push(t[0] * (1.0 - u - v) + t[1] * u + t[2] * v);
        }
    }
}

/// The one-sided and two-sided Hausdorff distances between two surfaces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hausdorff {
    /// Largest distance from a sample of `a` to surface `b`.
    pub a_to_b: f64,
    /// Largest distance from a sample of `b` to surface `a`.
    pub b_to_a: f64,
    /// Samples taken on `a` and on `b`.
    pub samples: [usize; 2],
}

impl Hausdorff {
    /// The larger of the two one-sided distances.
    pub fn distance(&self) -> f64 {
        self.a_to_b.max(self.b_to_a)
    }
}

/// Samples both surfaces at `spacing` and measures each against the other.
pub fn hausdorff(a: &[Triangle], b: &[Triangle], spacing: f64) -> Hausdorff {
    if a.is_empty() || b.is_empty() {
        return Hausdorff {
            a_to_b: f64::INFINITY,
            b_to_a: f64::INFINITY,
            samples: [0, 0],
        };
    }
    let one_side = |from: &[Triangle], to: &[Triangle]| {
        let bvh = TriangleBvh::new(to);
        let mut samples = Vec::new();
        let mut worst: f64 = 0.0;
        let mut count = 0;
        let mut hint = 0;
        for t in from {
            samples.clear();
            sample_triangle(t, spacing, &mut samples);
            count += samples.len();
            for p in &samples {
                worst = worst.max(bvh.distance_if_beyond(p, worst, &mut hint));
            }
        }
        (worst, count)
    };
    // Each side is a running maximum in sample order, so on two threads
    // the distances are the ones one thread finds.
    let ((a_to_b, na), (b_to_a, nb)) = rayon::join(|| one_side(a, b), || one_side(b, a));
    Hausdorff {
        a_to_b,
        b_to_a,
        samples: [na, nb],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(z: f64, size: f64) -> Vec<Triangle> {
        let p = |x: f64, y: f64| Vec3::new(x * size, y * size, z);
        vec![
            [p(0., 0.), p(1., 0.), p(1., 1.)],
            [p(0., 0.), p(1., 1.), p(0., 1.)],
        ]
    }

    #[test]
    fn closest_points_in_every_region() {
        let t = [Vec3::zeros(), Vec3::x(), Vec3::y()];
        let cases = [
            (Vec3::new(0.2, 0.2, 1.0), Vec3::new(0.2, 0.2, 0.0)),
            (Vec3::new(-1.0, -1.0, 0.0), Vec3::zeros()),
            (Vec3::new(2.0, -0.5, 0.0), Vec3::x()),
            (Vec3::new(0.5, -1.0, 3.0), Vec3::new(0.5, 0.0, 0.0)),
            (Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.5, 0.5, 0.0)),
            (Vec3::new(-0.5, 0.5, 0.0), Vec3::new(0.0, 0.5, 0.0)),
        ];
        for (p, expected) in cases {
            assert!(
                (closest_point_on_triangle(&p, &t) - expected).norm() < 1e-15,
                "{p:?}"
            );
        }
    }

    #[test]
    fn bvh_distances_match_brute_force() {
        let mut tris = Vec::new();
        for i in 0..10 {
            for j in 0..10 {
                let o = Vec3::new(i as f64, j as f64, ((i * j) % 3) as f64 * 0.1);
                tris.push([o, o + Vec3::x(), o + Vec3::y()]);
            }
        }
        let bvh = TriangleBvh::new(&tris);
        let mut hint = 0;
        for k in 0..50 {
            let p = Vec3::new(
                (k * 7 % 23) as f64 * 0.5 - 0.7,
                (k * 11 % 19) as f64 * 0.6 - 0.3,
                (k % 5) as f64 - 1.0,
            );
            let brute = tris
                .iter()
                .map(|t| (closest_point_on_triangle(&p, t) - p).norm())
                .fold(f64::INFINITY, f64::min);
            assert!((bvh.distance(&p, &mut hint) - brute).abs() < 1e-12, "{p:?}");
            for bound in [0.0, 0.5 * brute, brute - 1e-9, brute, 2.0 * brute] {
                let d = bvh.distance_if_beyond(&p, bound, &mut hint);
                if brute > bound {
                    assert!((d - brute).abs() < 1e-12, "{p:?} {bound}");
                } else {
                    assert!(d <= bound + 1e-12 && d >= brute - 1e-12, "{p:?} {bound}");
                }
            }
        }
        let far = Vec3::new(40.0, -30.0, 5.0);
        let brute = tris
            .iter()
            .map(|t| (closest_point_on_triangle(&far, t) - far).norm())
            .fold(f64::INFINITY, f64::min);
        assert!((bvh.distance(&far, &mut hint) - brute).abs() < 1e-12);
    }

    #[test]
    fn two_parallel_squares_are_their_gap_apart_and_a_smaller_one_is_one_sided() {
        let h = hausdorff(&square(0.0, 1.0), &square(0.25, 1.0), 0.05);
        assert!((h.distance() - 0.25).abs() < 1e-12);
        // A half-size square: every point of it is 0.25 above the big one, but
        // the big one's far corner is sqrt(0.5^2 + 0.5^2 + 0.25^2) away.
        let h = hausdorff(&square(0.25, 0.5), &square(0.0, 1.0), 0.05);
        assert!((h.a_to_b - 0.25).abs() < 1e-12);
        assert!((h.b_to_a - (0.5f64 + 0.0625).sqrt()).abs() < 1e-12);
    }

    /// The early-exit search must give the maximum over every sample exactly.
    #[test]
    fn one_sided_distances_equal_the_maximum_over_all_samples() {
        let bumpy = |phase: f64| {
            let z = |i: usize, j: usize| 0.1 * ((i as f64 + phase) * 1.3).sin() * (j as f64).cos();
            let p = |i: usize, j: usize| Vec3::new(i as f64, j as f64, z(i, j));
            let mut tris = Vec::new();
            for i in 0..8 {
                for j in 0..8 {
                    tris.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
                    tris.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
                }
            }
            tris
        };
        let (a, b) = (bumpy(0.0), bumpy(0.7));
        let spacing = 0.3;
        let brute = |from: &[Triangle], to: &[Triangle]| {
            let mut samples = Vec::new();
            for t in from {
                sample_triangle(t, spacing, &mut samples);
            }
            samples
                .iter()
                .map(|p| {
                    to.iter()
                        .map(|t| (closest_point_on_triangle(p, t) - p).norm())
                        .fold(f64::INFINITY, f64::min)
                })
                .fold(0.0, f64::max)
        };
        let h = hausdorff(&a, &b, spacing);
        assert!(h.a_to_b > 0.01);
        assert_eq!(h.a_to_b, brute(&a, &b));
        assert_eq!(h.b_to_a, brute(&b, &a));
    }
}
