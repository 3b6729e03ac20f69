//! The quality report of a hex mesh (issue 6, item 4): per-hex scaled
//! Jacobian, shape and stretch as Verdict defines them (Stimpson et al. 2007)
//! with their distributions, the face-sharing and closed-manifold checks, the
//! relative Hausdorff distance to the input boundary and the volume ratio.

use polycube_mesh::quality::{HEX_EDGES, hex_scaled_jacobian, hex_shape, hex_stretch};
use polycube_mesh::{HexMesh, TetMesh, Vec3};
use serde_json::{Value, json};

use crate::hausdorff::{Hausdorff, Triangle, hausdorff};
use crate::hex_boundary::{HexBoundary, hex_boundary};

/// Hausdorff samples are spaced this fraction of the input's bounding-box
/// diagonal apart, so the sampled distance is within 0.5% of the diagonal.
pub const HAUSDORFF_SPACING: f64 = 1.0 / 200.0;

/// The three Verdict measures of every hex.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HexQuality {
    /// Scaled Jacobian per hex, in [-1, 1].
    pub scaled_jacobian: Vec<f64>,
    /// Shape per hex, in [0, 1].
    pub shape: Vec<f64>,
    /// Stretch per hex, in [0, 1].
    pub stretch: Vec<f64>,
}

/// The eight corner positions of hex `h`.
pub fn hex_points(hex: &HexMesh, h: usize) -> [Vec3; 8] {
    hex.hexes[h].map(|v| hex.positions[v])
}

/// Computes the measures of every hex.
pub fn hex_quality(hex: &HexMesh) -> HexQuality {
    let mut q = HexQuality::default();
    for h in 0..hex.hexes.len() {
        let p = hex_points(hex, h);
        q.scaled_jacobian.push(hex_scaled_jacobian(&p));
        q.shape.push(hex_shape(&p));
        q.stretch.push(hex_stretch(&p));
    }
    q
}

/// The distribution of one measure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Mean.
    pub mean: f64,
    /// 1st, 5th and 50th percentile (nearest rank: the value at sorted
    /// position floor(p / 100 * (n - 1))).
    pub percentiles: [f64; 3],
    /// Fraction of values below zero.
    pub negative_fraction: f64,
    /// Fraction of values at or below zero (for the scaled Jacobian:
    /// inverted or degenerate hexes).
    pub nonpositive_fraction: f64,
}

impl Summary {
    /// Summarizes `values`; all NaN for an empty slice.
    pub fn of(values: &[f64]) -> Summary {
        if values.is_empty() {
            return Summary {
                min: f64::NAN,
                max: f64::NAN,
                mean: f64::NAN,
                percentiles: [f64::NAN; 3],
                negative_fraction: f64::NAN,
                nonpositive_fraction: f64::NAN,
            };
        }
        let mut sorted = values.to_vec();
        sorted.sort_unstable_by(f64::total_cmp);
        let n = sorted.len();
        let at = |p: f64| sorted[((p / 100.0) * (n - 1) as f64).floor() as usize];
        Summary {
            min: sorted[0],
            max: sorted[n - 1],
            mean: sorted.iter().sum::<f64>() / n as f64,
            percentiles: [at(1.0), at(5.0), at(50.0)],
            negative_fraction: sorted.iter().filter(|&&v| v < 0.0).count() as f64 / n as f64,
            nonpositive_fraction: sorted.iter().filter(|&&v| v <= 0.0).count() as f64 / n as f64,
        }
    }

    /// As a JSON object (NaN becomes null).
    pub fn to_json(&self) -> Value {
        json!({
            "min": finite(self.min),
            "max": finite(self.max),
            "mean": finite(self.mean),
            "p1": finite(self.percentiles[0]),
            "p5": finite(self.percentiles[1]),
            "p50": finite(self.percentiles[2]),
            "negative_fraction": finite(self.negative_fraction),
            "nonpositive_fraction": finite(self.nonpositive_fraction),
        })
    }
}

fn finite(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// The volume of a trilinear hex: det J integrated by 2x2x2 Gauss points,
/// exact because det J has degree at most 2 in each parameter.
pub fn hex_volume(p: &[Vec3; 8]) -> f64 {
    let g = 0.5 / 3f64.sqrt();
    let mut volume = 0.0;
    for &u in &[0.5 - g, 0.5 + g] {
        for &v in &[0.5 - g, 0.5 + g] {
            for &w in &[0.5 - g, 0.5 + g] {
                let du = (p[1] - p[0]) * ((1.0 - v) * (1.0 - w))
                    + (p[2] - p[3]) * (v * (1.0 - w))
                    + (p[5] - p[4]) * ((1.0 - v) * w)
                    + (p[6] - p[7]) * (v * w);
                let dv = (p[3] - p[0]) * ((1.0 - u) * (1.0 - w))
                    + (p[2] - p[1]) * (u * (1.0 - w))
                    + (p[7] - p[4]) * ((1.0 - u) * w)
                    + (p[6] - p[5]) * (u * w);
                let dw = (p[4] - p[0]) * ((1.0 - u) * (1.0 - v))
                    + (p[5] - p[1]) * (u * (1.0 - v))
                    + (p[6] - p[2]) * (u * v)
                    + (p[7] - p[3]) * ((1.0 - u) * v);
                volume += du.cross(&dv).dot(&dw) / 8.0;
            }
        }
    }
    volume
}

/// Everything the quality report says about one hex mesh.
#[derive(Debug, Clone)]
pub struct QualityReport {
    /// Number of hexes.
    pub hexes: usize,
    /// The measures per hex.
    pub quality: HexQuality,
    /// Distribution of the scaled Jacobian.
    pub scaled_jacobian: Summary,
    /// Distribution of shape.
    pub shape: Summary,
    /// Distribution of stretch.
    pub stretch: Summary,
    /// Distribution of the length of every edge (each edge once), model units.
    pub edge_length: Summary,
    /// The boundary and its checks.
    pub boundary: HexBoundary,
    /// Euler characteristic of the input boundary, to compare with the hex boundary's.
    pub input_euler_characteristic: i64,
    /// Distances between the hex boundary (a) and the input tet mesh's boundary (b).
    pub hausdorff: Hausdorff,
    /// The diagonal of the input tet mesh's bounding box.
    pub diagonal: f64,
    /// Total hex volume.
    pub hex_volume: f64,
    /// The input tet mesh's volume.
    pub input_volume: f64,
}

impl QualityReport {
    /// Two-sided Hausdorff distance to the input tet mesh's boundary over the diagonal of its bounding box.
    pub fn hausdorff_relative(&self) -> f64 {
        self.hausdorff.distance() / self.diagonal
    }

    /// Hex volume over the input tet mesh's volume.
    pub fn volume_ratio(&self) -> f64 {
        self.hex_volume / self.input_volume
    }

    /// The report's fields as JSON, the `hex` section minus extraction counts.
    pub fn to_json(&self) -> Value {
        let b = &self.boundary;
        json!({
            "hexes": self.hexes,
            "min_scaled_jacobian": finite(self.scaled_jacobian.min),
            "mean_scaled_jacobian": finite(self.scaled_jacobian.mean),
            "negative_scaled_jacobian": finite(self.scaled_jacobian.negative_fraction),
            "nonpositive_scaled_jacobian": finite(self.scaled_jacobian.nonpositive_fraction),
            "closed_manifold": b.closed_manifold(),
            "hausdorff_rel": finite(self.hausdorff_relative()),
            "hausdorff_rel_hex_to_input": finite(self.hausdorff.a_to_b / self.diagonal),
            "hausdorff_rel_input_to_hex": finite(self.hausdorff.b_to_a / self.diagonal),
            "hausdorff_samples": self.hausdorff.samples,
            "volume_ratio": finite(self.volume_ratio()),
            "hex_volume": finite(self.hex_volume),
            "input_volume": finite(self.input_volume),
            "scaled_jacobian": self.scaled_jacobian.to_json(),
            "shape": self.shape.to_json(),
            "stretch": self.stretch.to_json(),
            "edge_length": self.edge_length.to_json(),
            "boundary": {
                "quads": b.quads.len(),
                "max_face_sharing": b.max_face_sharing,
                "overfull_faces": b.overfull_faces,
                "nonmanifold_edges": b.nonmanifold_edges,
                "misoriented_edges": b.misoriented_edges,
                "nonmanifold_vertices": b.nonmanifold_vertices,
                "components": b.components,
                "euler_characteristic": b.euler_characteristic,
                "input_euler_characteristic": self.input_euler_characteristic,
            },
        })
    }
}

/// The boundary of a hex mesh as triangles (each quad split along the
/// diagonal from its first corner), for distance queries and sampling.
pub fn quad_triangles(hex: &HexMesh, quads: &[[usize; 4]]) -> Vec<Triangle> {
    let p = |v: usize| hex.positions[v];
    quads
        .iter()
        .flat_map(|q| [[p(q[0]), p(q[1]), p(q[2])], [p(q[0]), p(q[2]), p(q[3])]])
        .collect()
}

/// The length of every edge of `hex`, each edge once (in the order first met).
pub fn edge_lengths(hex: &HexMesh) -> Vec<f64> {
    let mut seen = std::collections::HashSet::new();
    let mut lengths = Vec::new();
    for h in &hex.hexes {
        for [a, b] in HEX_EDGES {
            let (u, v) = (h[a].min(h[b]), h[a].max(h[b]));
            if seen.insert((u, v)) {
                lengths.push((hex.positions[u] - hex.positions[v]).norm());
            }
        }
    }
    lengths
}

/// The diagonal of the bounding box of `input`'s vertices.
pub fn bounding_box_diagonal(input: &TetMesh) -> f64 {
    let positions = input.positions();
    let lo = positions
        .iter()
        .fold(Vec3::repeat(f64::INFINITY), |a, p| a.inf(p));
    let hi = positions
        .iter()
        .fold(Vec3::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
    (hi - lo).norm()
}

/// Measures `hex` against `input`, the pipeline's tet mesh as loaded and
/// prepared (`PipelineState::mesh`: its split leaves the boundary surface
/// and the volume as they were), whichever stage made `hex`.
pub fn quality_report(hex: &HexMesh, input: &TetMesh) -> QualityReport {
    let boundary = hex_boundary(hex);
    let diagonal = bounding_box_diagonal(input);
    // The distance (most of the report's time) beside the per-hex measures.
    let (hausdorff, (quality, edge_length, hex_volume)) = rayon::join(
        || hausdorff_to_input(hex, &boundary.quads, input, diagonal),
        || {
            let volume = (0..hex.hexes.len())
                .map(|h| hex_volume(&hex_points(hex, h)))
                .sum::<f64>();
            (hex_quality(hex), Summary::of(&edge_lengths(hex)), volume)
        },
    );
    let conn = input.conn();
    let input_euler_characteristic = conn.vertex_on_boundary.iter().filter(|&&b| b).count() as i64
        - conn.edge_on_boundary.iter().filter(|&&b| b).count() as i64
        + conn.boundary.len() as i64;
    QualityReport {
        hexes: hex.hexes.len(),
        scaled_jacobian: Summary::of(&quality.scaled_jacobian),
        shape: Summary::of(&quality.shape),
        stretch: Summary::of(&quality.stretch),
        edge_length,
        quality,
        boundary,
        input_euler_characteristic,
        hausdorff,
        diagonal,
        hex_volume,
        input_volume: input.volume(),
    }
}

/// The Hausdorff distance between the boundary `quads` of `hex` and the
/// boundary of `input`, sampled at [`HAUSDORFF_SPACING`] of `diagonal`.
fn hausdorff_to_input(
    hex: &HexMesh,
    quads: &[[usize; 4]],
    input: &TetMesh,
    diagonal: f64,
) -> Hausdorff {
    let positions = input.positions();
    let input_triangles: Vec<Triangle> = input
        .conn()
        .boundary
        .iter()
        .map(|b| b.vertices.map(|v| positions[v]))
        .collect();
    hausdorff(
        &quad_triangles(hex, quads),
        &input_triangles,
        diagonal * HAUSDORFF_SPACING,
    )
}

/// The Hausdorff distance between `hex`'s boundary and `input`'s over the
/// diagonal of `input`'s bounding box, as [`quality_report`] measures it
/// (the report's `hausdorff_rel`), without the rest of the report.
pub fn relative_hausdorff(hex: &HexMesh, input: &TetMesh) -> f64 {
    let diagonal = bounding_box_diagonal(input);
    hausdorff_to_input(hex, &hex_boundary(hex).quads, input, diagonal).distance() / diagonal
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_cube() -> [Vec3; 8] {
        crate::hex_cells::CUBE_CORNERS.map(|c| Vec3::new(c[0] as f64, c[1] as f64, c[2] as f64))
    }

    #[test]
    fn trilinear_volume_is_exact() {
        let mut p = unit_cube();
        assert!((hex_volume(&p) - 1.0).abs() < 1e-14);
        // A box 2 x 3 x 0.5 sheared in x by z: volume 3.
        for v in &mut p {
            *v = Vec3::new(2.0 * v.x + 0.7 * v.z, 3.0 * v.y, 0.5 * v.z);
        }
        assert!((hex_volume(&p) - 3.0).abs() < 1e-14);
        // Lifting a top corner of the unit cube by h adds h / 4 (the integral of h u v).
        let mut p = unit_cube();
        p[6].z += 0.4;
        assert!((hex_volume(&p) - 1.1).abs() < 1e-14);
    }

    #[test]
    fn the_hausdorff_alone_is_the_reports() {
        let input = polycube_testkit::kuhn_cube(2);
        let mut hex = HexMesh::new(unit_cube().to_vec(), vec![[0, 1, 2, 3, 4, 5, 6, 7]]);
        assert!(relative_hausdorff(&hex, &input) < 1e-12);
        // A corner pulled out along the diagonal by 0.3: the hex boundary
        // is then 0.3 from the input at that corner, the farthest point.
        hex.positions[6] += Vec3::repeat(0.3 / 3f64.sqrt());
        let alone = relative_hausdorff(&hex, &input);
        assert_eq!(alone, quality_report(&hex, &input).hausdorff_relative());
        assert!((alone - 0.3 / 3f64.sqrt()).abs() < 1e-12, "{alone}");
    }

    #[test]
    fn an_inverted_hex_is_reported_negative() {
        // The same eight vertices listed top quad first: inside out.
        let upside_down = [4, 5, 6, 7, 0, 1, 2, 3];
        let hex = HexMesh {
            positions: unit_cube().to_vec(),
            hexes: vec![[0, 1, 2, 3, 4, 5, 6, 7], upside_down],
            boundary: Vec::new(),
        };
        assert!((hex_volume(&hex_points(&hex, 1)) + 1.0).abs() < 1e-14);
        let q = hex_quality(&hex);
        assert_eq!(q.scaled_jacobian[0], 1.0);
        assert!((q.scaled_jacobian[1] + 1.0).abs() < 1e-15);
        assert_eq!(q.shape[1], 0.0);
        let s = Summary::of(&q.scaled_jacobian);
        assert_eq!((s.min, s.max, s.negative_fraction), (-1.0, 1.0, 0.5));
        assert!(s.mean.abs() < 1e-15);
    }

    #[test]
    fn edge_lengths_count_each_shared_edge_once() {
        // Two unit cubes side by side in x, the second stretched to length 2:
        // 20 edges, the shared face's 4 once; 4 of the second's are 2 long.
        let mut positions = unit_cube().to_vec();
        positions.extend(
            unit_cube()
                .iter()
                .filter(|p| p.x == 1.0)
                .map(|p| p + Vec3::new(2.0, 0.0, 0.0)),
        );
        // CUBE_CORNERS order: the x = 1 corners are 1, 2, 5, 6; copies are 8..12.
        let far = |v: usize| 8 + [1, 2, 5, 6].iter().position(|&c| c == v).unwrap();
        let first = [0, 1, 2, 3, 4, 5, 6, 7];
        let second = [1, far(1), far(2), 2, 5, far(5), far(6), 6];
        let hex = HexMesh::new(positions, vec![first, second]);
        let mut lengths = edge_lengths(&hex);
        lengths.sort_by(f64::total_cmp);
        assert_eq!(lengths.len(), 20);
        assert!(
            lengths[..16].iter().all(|&l| (l - 1.0).abs() < 1e-15),
            "{lengths:?}"
        );
        assert!(
            lengths[16..].iter().all(|&l| (l - 2.0).abs() < 1e-15),
            "{lengths:?}"
        );
    }

    #[test]
    fn percentiles_take_the_nearest_rank() {
        let values: Vec<f64> = (0..=200).rev().map(|i| i as f64 / 200.0).collect();
        let s = Summary::of(&values);
        assert_eq!(s.percentiles, [0.01, 0.05, 0.5]);
        assert_eq!(s.negative_fraction, 0.0);
        assert_eq!(s.nonpositive_fraction, 1.0 / 201.0);
        assert!(Summary::of(&[]).min.is_nan());
    }
}
