//! Inputs for the extraction tests: the shared models and structured tet
//! meshes built by hand from unit cells, each with its map.

#![allow(dead_code)]

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

use polycube_mesh::{PreparedMesh, RawMesh, TetMesh, Vec3, io::read_path};
use polycube_pipeline::{Cut, PipelineState, StageKind, Transition};

/// The shared models folder, or `None` (with a note) when it is missing.
pub fn models_dir() -> Option<PathBuf> {
    let dir = polycube_testkit::models_dir();
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("skipping: {} not found", dir.display());
        None
    }
}

/// A shared model, validated and split.
pub fn model(name: &str) -> Option<Arc<PreparedMesh>> {
    let path = models_dir()?.join(name);
    let raw = read_path(&path).expect("model reads");
    Some(Arc::new(
        PreparedMesh::prepare(&raw).expect("model validates"),
    ))
}

/// A state ready for extraction: cut, transitions and map set, quantize recorded as run.
pub fn state(
    mesh: Arc<PreparedMesh>,
    cut: Cut,
    transitions: Vec<Transition>,
    map: Vec<Vec3>,
) -> PipelineState {
    let mut s = PipelineState::new(mesh);
    s.cut = Some(Arc::new(cut));
    s.transitions = Some(transitions);
    s.map = Some(map);
    s.map_stage = Some(StageKind::Quantize);
    for kind in [
        StageKind::Cut,
        StageKind::QuaternionField,
        StageKind::Rounding,
        StageKind::HardAlign,
        StageKind::Quantize,
    ] {
        s.history.push((kind, "test".into()));
    }
    s
}

/// A tet mesh made of unit cells of the integer grid, each cut into n^3
/// sub-cubes of six Kuhn tets (around the sub-cube's main diagonal).
pub struct Structured {
    /// Grid position (f) of each vertex.
    pub f: Vec<Vec3>,
    /// The cells using each vertex.
    pub cells_of: Vec<Vec<usize>>,
    /// Tets, positively oriented in f.
    pub tets: Vec<[usize; 4]>,
}

/// Builds the cells `cells` (min corners). The corner at sub-lattice point p
/// of cell i reuses an existing vertex at `canon(p)` only if some cell j
/// using it has `glue(i, j)` (or j = i); `canon` names where a sub-lattice
/// point really is (the seam of a closed ring).
pub fn structured(
    cells: &[[i32; 3]],
    n: i32,
    glue: impl Fn(usize, usize) -> bool,
    canon: impl Fn([i32; 3]) -> [i32; 3],
) -> Structured {
    let mut at: HashMap<[i32; 3], Vec<usize>> = HashMap::new();
    let mut s = Structured {
        f: Vec::new(),
        cells_of: Vec::new(),
        tets: Vec::new(),
    };
    for (i, cell) in cells.iter().enumerate() {
        for a in 0..n {
            for b in 0..n {
                for c in 0..n {
                    let min = [cell[0] * n + a, cell[1] * n + b, cell[2] * n + c];
                    let mut vertex = |d: [i32; 3], s: &mut Structured| {
                        let p = canon([min[0] + d[0], min[1] + d[1], min[2] + d[2]]);
                        let list = at.entry(p).or_default();
                        if let Some(&v) = list
                            .iter()
                            .find(|&&v| s.cells_of[v].iter().any(|&j| j == i || glue(i, j)))
                        {
                            if !s.cells_of[v].contains(&i) {
                                s.cells_of[v].push(i);
                            }
                            return v;
                        }
                        let v = s.f.len();
                        s.f.push(Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64) / n as f64);
                        s.cells_of.push(vec![i]);
                        list.push(v);
                        v
                    };
                    let corner: Vec<usize> = (0..8)
                        .map(|k| vertex([k & 1, (k >> 1) & 1, (k >> 2) & 1], &mut s))
                        .collect();
                    // Six paths from corner 0 to corner 7, one axis at a time.
                    for (x, y, z) in [
                        (1, 2, 4),
                        (1, 4, 2),
                        (2, 1, 4),
                        (2, 4, 1),
                        (4, 1, 2),
                        (4, 2, 1),
                    ] {
                        let mut tet = [corner[0], corner[x], corner[x + y], corner[7]];
                        // Orientation from the cell's own lattice, not the canonical one.
                        let even = matches!((x, y, z), (1, 2, 4) | (2, 4, 1) | (4, 1, 2));
                        if !even {
                            tet.swap(2, 3);
                        }
                        s.tets.push(tet);
                    }
                }
            }
        }
    }
    s
}

/// Deterministic pseudo-random numbers in [-1, 1].
pub fn noise(seed: u64) -> f64 {
    let mut x = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(0x2545_F491_4F6C_DD1D);
    x ^= x >> 31;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 29;
    (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// Prepares `positions` + `tets`; f per input vertex is carried to the split
/// mesh (a centroid gets the mean of its tet's corners) and jittered by up
/// to `jitter` per coordinate at interior vertices.
pub fn prepare_with_map(
    positions: &[Vec3],
    tets: &[[usize; 4]],
    f: &[Vec3],
    jitter: f64,
) -> (Arc<PreparedMesh>, Vec<Vec3>) {
    prepare_with_lifted_map(positions, tets, f, jitter, |p, _| *p)
}

/// [`prepare_with_map`] where f is periodic: `lift(p, near)` is the copy of
/// f-value p nearest `near`, so a centroid averages corners on one sheet.
pub fn prepare_with_lifted_map(
    positions: &[Vec3],
    tets: &[[usize; 4]],
    f: &[Vec3],
    jitter: f64,
    lift: impl Fn(&Vec3, &Vec3) -> Vec3,
) -> (Arc<PreparedMesh>, Vec<Vec3>) {
    let raw = RawMesh {
        source: "structured".into(),
        positions: positions.iter().map(|p| [p.x, p.y, p.z]).collect(),
        tets: tets.to_vec(),
        ..Default::default()
    };
    let prepared = PreparedMesh::prepare(&raw).expect("structured mesh validates");
    assert!(prepared.warnings.is_empty(), "{:?}", prepared.warnings);
    let mesh: &TetMesh = prepared.mesh();
    let mut f_in = f.to_vec();
    for (v, p) in f_in.iter_mut().enumerate() {
        if !mesh.conn().vertex_on_boundary[v] {
            *p += Vec3::new(
                noise(3 * v as u64),
                noise(3 * v as u64 + 1),
                noise(3 * v as u64 + 2),
            ) * jitter;
        }
    }
    let mut f_split = f_in.clone();
    f_split.resize(mesh.vertex_count(), Vec3::zeros());
    for (t, tet) in mesh.tets().iter().enumerate() {
        let origin = tets[prepared.split.tet_origin[t]];
        let anchor = f_in[origin[0]];
        let lifted = origin.map(|v| lift(&f_in[v], &anchor));
        // f is linear on each input tet, and a vertex the splits added
        // (centroid, chord midpoint, facet centroid) lies in its tet's
        // origin: interpolate there.
        let p = origin.map(|v| positions[v]);
        let edges = nalgebra::Matrix3::from_columns(&[p[1] - p[0], p[2] - p[0], p[3] - p[0]]);
        let inverse = edges.try_inverse().expect("input tets are not flat");
        for &v in tet {
            if v >= f_in.len() {
                let mu = inverse * (mesh.positions()[v] - p[0]);
                f_split[v] = lifted[0]
                    + (lifted[1] - lifted[0]) * mu.x
                    + (lifted[2] - lifted[0]) * mu.y
                    + (lifted[3] - lifted[0]) * mu.z;
            }
        }
    }
    (Arc::new(prepared), f_split)
}
