//! Synthetic repair inputs for tests and benchmarks, so repair can be
//! exercised without running the stages before it, each labelled by its
//! own boundary normals:
//!
//! - [`scaled_identity_state`]: f = s x, a polycube map of a box;
//! - [`ball_to_cube_state`]: the radial map of a ball onto a cube, with the
//!   distortion a polycube map of a sphere has at the cube's edges;
//! - [`unrolled_torus_state`]: a torus cut open and unrolled into a bar
//!   whose cross-section turns a quarter turn, so the transition across the
//!   cut has a rotation and a translation;
//!
//! and [`perturb_interior`], a deterministic shake of interior vertices
//! that inverts tets.

use std::sync::Arc;

use nalgebra::Matrix3;

use polycube_mesh::{PreparedMesh, Vec3};
use polycube_pipeline::{Axis, CubeRotation, Cut, PipelineState, StageKind, Transition};

use crate::chart_gluing::ChartGluing;

/// SplitMix64: a tiny deterministic generator, the same numbers on every
/// platform and run.
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [-1, 1).
    pub fn signed(&mut self) -> f64 {
        2.0 * self.unit() - 1.0
    }
}

/// Per boundary facet, the axis closest to its normal in the map: the
/// labels a map that is already a polycube map has. Panics without a cut
/// (test support: the states here always have one).
pub fn labels_from_map(state: &PipelineState, map: &[Vec3]) -> Vec<Option<Axis>> {
    let mesh = state.mesh.mesh();
    let cut = state.cut.as_deref().expect("a cut");
    mesh.conn()
        .boundary
        .iter()
        .map(|b| {
            let chart = |v: usize| map[cut.chart.corner(mesh.tets(), b.tet, v)];
            let [p, q, r] = b.vertices.map(chart);
            Some(Axis::closest(&(q - p).cross(&(r - p))))
        })
        .collect()
}

/// The state the repair stage expects after quantization, for a given cut,
/// transitions and map, labelled by [`labels_from_map`]; the history says
/// every stage before repair has run.
pub fn quantized_state(
    mesh: Arc<PreparedMesh>,
    cut: Cut,
    transitions: Vec<Transition>,
    map: Vec<Vec3>,
) -> PipelineState {
    let mut state = PipelineState::new(mesh);
    state.cut = Some(Arc::new(cut));
    state.labels = Some(labels_from_map(&state, &map));
    state.transitions = Some(transitions);
    state.map = Some(map);
    state.map_stage = Some(StageKind::Quantize);
    for kind in [
        StageKind::Cut,
        StageKind::QuaternionField,
        StageKind::Rounding,
        StageKind::HardAlign,
        StageKind::Quantize,
    ] {
        state.history.push((kind, "synthetic".into()));
    }
    state
}

/// f = scale * x on every chart vertex with identity transitions: for a box
/// aligned with the axes and a scale that puts its faces at integers, a
/// quantized polycube map.
pub fn scaled_identity_state(mesh: Arc<PreparedMesh>, cut: Cut, scale: f64) -> PipelineState {
    let positions = mesh.mesh().positions();
    let map = cut
        .chart
        .vertex_origin
        .iter()
        .map(|&v| positions[v] * scale)
        .collect();
    let transitions = vec![
        Transition {
            rotation: CubeRotation::IDENTITY,
            translation: Vec3::zeros()
        };
        cut.patch_count
    ];
    quantized_state(mesh, cut, transitions, map)
}

/// x -> scale (x - c) |x - c|_2 / |x - c|_max around the vertex centroid c:
/// a ball's boundary goes onto a cube's faces, with identity transitions.
pub fn ball_to_cube_state(mesh: Arc<PreparedMesh>, cut: Cut, scale: f64) -> PipelineState {
    let positions = mesh.mesh().positions();
    let centre = positions.iter().sum::<Vec3>() / positions.len().max(1) as f64;
    let map = cut
        .chart
        .vertex_origin
        .iter()
        .map(|&v| {
            let d = positions[v] - centre;
            if d.amax() > 0.0 {
                d * (scale * d.norm() / d.amax())
            } else {
                d
            }
        })
        .collect();
    let transitions = vec![
        Transition {
            rotation: CubeRotation::IDENTITY,
            translation: Vec3::zeros()
        };
        cut.patch_count
    ];
    quantized_state(mesh, cut, transitions, map)
}

/// A torus around the z axis unrolled along y: with rho the distance to the
/// axis, theta the angle around it (lifted over the simply connected chart)
/// and R the middle radius, f = k (u cos a - w sin a, R theta, u sin a +
/// w cos a) with u = rho - R, w = z - z_mid and a = theta / 4, so the
/// cross-section turns a quarter turn once around. Across the cut the
/// copies differ by a quarter rotation about y and a translation along y of
/// `length` (rounded to an integer, at least 1), which sets k. Fails when
/// the mesh is not such a torus (a patch whose copies do not follow).
pub fn unrolled_torus_state(
    mesh: Arc<PreparedMesh>,
    cut: Cut,
    length: f64,
) -> Result<PipelineState, String> {
    let m = mesh.mesh();
    let chart = &cut.chart;
    let n = chart.vertex_count();
    let p = m.positions();
    let rho = |v: usize| p[v].x.hypot(p[v].y);
    let (rho_min, rho_max) = p
        .iter()
        .enumerate()
        .fold((f64::INFINITY, 0.0f64), |(a, b), (v, _)| {
            (a.min(rho(v)), b.max(rho(v)))
        });
    let (z_min, z_max) = p
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
            (a.min(q.z), b.max(q.z))
        });
    let (radius, z_mid) = (0.5 * (rho_min + rho_max), 0.5 * (z_min + z_max));
    if !(rho_min > 0.0) {
        return Err("the mesh meets the z axis: not a torus around it".into());
    }
    let mut neighbours = vec![Vec::new(); n];
    for t in &chart.tet_vertices {
        for &a in t {
            neighbours[a].extend(t.iter().copied().filter(|&b| b != a));
        }
    }
    let angle = |c: usize| {
        let q = p[chart.vertex_origin[c]];
        q.y.atan2(q.x)
    };
    let tau = std::f64::consts::TAU;
    let mut lifted = vec![f64::NAN; n];
    for start in 0..n {
        if !lifted[start].is_nan() {
            continue;
        }
        lifted[start] = angle(start);
        let mut queue = std::collections::VecDeque::from([start]);
        while let Some(a) = queue.pop_front() {
            for &b in &neighbours[a] {
                if lifted[b].is_nan() {
                    let mut d = angle(b) - angle(a);
                    d -= (d / tau).round() * tau;
                    lifted[b] = lifted[a] + d;
                    queue.push_back(b);
                }
            }
        }
    }
    let length = length.round().max(1.0);
    let k = length / (tau * radius);
    let map: Vec<Vec3> = (0..n)
        .map(|c| {
            let q = p[chart.vertex_origin[c]];
            let (u, w, th) = (q.x.hypot(q.y) - radius, q.z - z_mid, lifted[c]);
            let a = th / 4.0;
            k * Vec3::new(
                u * a.cos() - w * a.sin(),
                radius * th,
                u * a.sin() + w * a.cos(),
            )
        })
        .collect();
    let mut transitions = vec![None; cut.patch_count];
    for (i, &f) in cut.cut_facets.iter().enumerate() {
        if transitions[cut.patch_of[i]].is_some() {
            continue;
        }
        let v = m.conn().facets[f][0];
        let [from, to] = cut.sides[i];
        let copy = |t: usize| chart.try_corner(m.tets(), t, v);
        let (Some(a), Some(b)) = (copy(from), copy(to)) else {
            return Err(format!("cut facet {f} is not a facet of its side tets"));
        };
        let turns = ((lifted[b] - lifted[a]) / tau).round();
        let angle = turns * std::f64::consts::FRAC_PI_2;
        let (c, s) = (angle.cos(), angle.sin());
        let rotation = CubeRotation::nearest(&Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c));
        transitions[cut.patch_of[i]] = Some(Transition {
            rotation,
            translation: Vec3::new(0.0, length * turns, 0.0),
        });
    }
    let transitions: Vec<Transition> = transitions
        .into_iter()
        .map(|t| {
            t.unwrap_or(Transition {
                rotation: CubeRotation::IDENTITY,
                translation: Vec3::zeros(),
            })
        })
        .collect();
    let gluing = ChartGluing::build(m, &cut, &transitions).map_err(|e| e.to_string())?;
    let mismatch = gluing.max_mismatch(&map);
    if mismatch > 1e-9 * (1.0 + length) {
        return Err(format!(
            "the unrolled copies miss their transitions by {mismatch:e}: not a torus around z"
        ));
    }
    // Copies exactly where the transitions put them.
    let map = gluing.expand(&gluing.canonical_positions(&map));
    Ok(quantized_state(mesh, cut, transitions, map))
}

/// Moves a `fraction` of the interior vertices of `state`'s map by up to
/// `amplitude` (per coordinate) in a deterministic pseudo-random direction
/// from `seed`. Copies across the cut move with their canonical copy, so
/// the map still follows the transitions exactly; boundary vertices stay.
/// Panics on a state without cut, transitions or map, or whose transitions
/// do not glue (test support: the states made here always do).
pub fn perturb_interior(state: &mut PipelineState, fraction: f64, amplitude: f64, seed: u64) {
    let mesh = state.mesh.mesh();
    let cut = state.cut.as_deref().expect("a cut");
    let transitions = state.transitions.as_deref().expect("transitions");
    let gluing = ChartGluing::build(mesh, cut, transitions).expect("gluing");
    let map = state.map.as_mut().expect("a map");
    let mut canonical = gluing.canonical_positions(map);
    let mut rng = SplitMix64(seed);
    let on_boundary = &mesh.conn().vertex_on_boundary;
    for (g, p) in canonical.iter_mut().enumerate() {
        let v = cut.chart.vertex_origin[gluing.canonical[g]];
        let (pick, dx, dy, dz) = (rng.unit(), rng.signed(), rng.signed(), rng.signed());
        if !on_boundary[v] && pick < fraction {
            *p += Vec3::new(dx, dy, dz) * amplitude;
        }
    }
    *map = gluing.expand(&canonical);
}

/// The number of tets of `state`'s chart with non-positive volume in `map`.
/// Panics without a cut.
pub fn inverted_tets(state: &PipelineState, map: &[Vec3]) -> usize {
    let cut = state.cut.as_deref().expect("a cut");
    cut.chart
        .tet_vertices
        .iter()
        .filter(|t| {
            let [a, b, c, d] = t.map(|i| map[i]);
            !((b - a).cross(&(c - a)).dot(&(d - a)) > 0.0)
        })
        .count()
}
