//! The quantized map (Sec. 8) in grid units: the full stage II minimizer
//! with every integral variable at its integer, planes and translations
//! snapped to exact integers, and the figures that judge it (collapsed
//! patches, domain volume, inverted tets).

use polycube_hard_align::AlignmentSolution;
use polycube_hard_align::validation::inverted_tets;
use polycube_mesh::{TetMesh, Vec3};
use polycube_pipeline::{Cut, StageError, Transition};

use crate::aligned_problem::AlignedProblem;
use crate::fixed_solve::FixedSolve;

/// Largest distance from an integer a constrained coordinate may have
/// before snapping; more means the elimination and the rounding disagree.
const SNAP: f64 = 1e-6;

/// The quantized map and transitions with their figures.
#[derive(Debug, Clone)]
pub struct QuantizedMap {
    /// f per chart vertex, grid units.
    pub map: Vec<Vec3>,
    /// One transition per cut patch, integral translations.
    pub transitions: Vec<Transition>,
    /// Largest distance to an integer of a plane, edge-line or translation
    /// coordinate before snapping (floating point round-off only).
    pub snapped: f64,
    /// Area of every patch in the quantized domain (grid units squared).
    pub patch_areas: Vec<f64>,
    /// Sum of signed tet volumes: the hex count a perfect map gives.
    pub volume: f64,
    /// Tets with det grad f <= 0.
    pub inverted_tets: usize,
    /// Tets with det grad f <= 0 in the quadratic minimizer.
    pub quadratic_inverted_tets: usize,
    /// Whether `map` is the quadratic minimizer plus stage II's trial
    /// displacement (which inverts fewer tets) rather than the minimizer.
    pub from_trial: bool,
}

impl QuantizedMap {
    /// Patches of zero area.
    pub fn collapsed_patches(&self) -> usize {
        self.patch_areas.iter().filter(|&&a| a < 1e-9).count()
    }
}

/// Rounds the coordinates of `map` that a plane or an edge line fixes with
/// `snap`, returning the largest distance `snap` reports.
fn snap_constrained(
    map: &mut [Vec3],
    problem: &AlignedProblem,
    mesh: &TetMesh,
    cut: &Cut,
    snap: impl Fn(&mut f64) -> f64,
) -> f64 {
    let mut snapped: f64 = 0.0;
    for (b, facet) in mesh.conn().boundary.iter().enumerate() {
        let d = problem.labels[b].dimension();
        for v in facet.vertices {
            let c = cut.chart.corner(mesh.tets(), facet.tet, v);
            snapped = snapped.max(snap(&mut map[c][d]));
        }
    }
    for e in problem.system.edge_constraints() {
        snapped = snapped.max(snap(&mut map[e.a][e.dimension]));
        snapped = snapped.max(snap(&mut map[e.b][e.dimension]));
    }
    snapped
}

/// `quantized` (grid units) plus stage II's trial `displacement` (model
/// units): the trial's repair applied to the quantized map. The
/// displacement is zero across planes, edge lines and transitions, so the
/// sum keeps them (to rounding, which the caller's snap checks). `None`
/// when the lengths differ.
fn displaced(quantized: &[Vec3], displacement: &[Vec3], unit: f64) -> Option<Vec<Vec3>> {
    (displacement.len() == quantized.len()).then(|| {
        quantized
            .iter()
            .zip(displacement)
            .map(|(q, d)| q + d / unit)
            .collect()
    })
}

/// The full minimizer for the fixed variables of `solve` (one
/// back-substitution with stage II's factor), translated into `solve`'s
/// gauge and divided by the grid unit. With `displacement`, what stage II's
/// realizability trial changed in its map, the map is that minimizer plus
/// the change where this inverts fewer tets (areas, volume and the figures
/// of the domain stay the minimizer's).
pub fn quantized_map(
    problem: &AlignedProblem,
    solve: &FixedSolve,
    unit: f64,
    mesh: &TetMesh,
    cut: &Cut,
    displacement: Option<&[Vec3]>,
) -> Result<QuantizedMap, StageError> {
    let system = &problem.system;
    let locals = system.free_coordinates();
    let mut y = system.rhs().to_vec();
    for (j, force) in solve.forces() {
        y[locals + j] += force;
    }
    system.factor().solve_in_place(&mut y, 1);
    let c = solve.gauge();
    let cv = Vec3::from(c);
    // The fixed variables exactly, in the solve's frame (before the gauge).
    for (j, v) in solve.fixed() {
        let s = solve.block().gauge[j];
        y[locals + j] = unit * (v - (s[0] * c[0] + s[1] * c[1] + s[2] * c[2]));
    }
    if y.iter().any(|x| !x.is_finite()) {
        return Err(StageError::Failed(
            "the quantized solve gave a non-finite map".into(),
        ));
    }
    let solution = AlignmentSolution { values: y };
    let mut map: Vec<Vec3> = system
        .map(&solution)
        .into_iter()
        .map(|p| p / unit + cv)
        .collect();
    let mut transitions: Vec<Transition> = system
        .translations(&solution)
        .into_iter()
        .zip(&problem.rotations)
        .map(|(t, &rotation)| Transition {
            rotation,
            translation: t / unit + cv - rotation.matrix() * cv,
        })
        .collect();

    let snap = |x: &mut f64| {
        let r = x.round();
        let off = (*x - r).abs();
        *x = r;
        off
    };
    let mut snapped = snap_constrained(&mut map, problem, mesh, cut, snap);
    // A displacement that moves a plane or an edge line (it is zero there
    // to rounding) is not used.
    let moved = displacement
        .and_then(|d| displaced(&map, d, unit))
        .and_then(|mut m| {
            (snap_constrained(&mut m, problem, mesh, cut, snap) <= SNAP).then_some(m)
        });
    for t in &mut transitions {
        for k in 0..3 {
            snapped = snapped.max(snap(&mut t.translation[k]));
        }
    }
    if snapped > SNAP {
        return Err(StageError::Failed(format!(
            "a plane or translation is {snapped:.2e} grid units off an integer after rounding every variable: \
             the constraints tie it to the variables with a fractional coefficient"
        )));
    }

    let (conn, chart) = (mesh.conn(), &cut.chart);
    let mut patch_areas = vec![0.0; problem.patches.count()];
    for (b, facet) in conn.boundary.iter().enumerate() {
        let p = facet
            .vertices
            .map(|v| map[chart.corner(mesh.tets(), facet.tet, v)]);
        patch_areas[problem.patches.patch_of[b]] +=
            0.5 * (p[1] - p[0]).cross(&(p[2] - p[0])).norm();
    }
    let volume = chart.mapped_volume(&map);
    let quadratic_inverted = inverted_tets(mesh, cut, &map);
    let mut quantized = QuantizedMap {
        map,
        transitions,
        snapped,
        patch_areas,
        volume,
        inverted_tets: quadratic_inverted,
        quadratic_inverted_tets: quadratic_inverted,
        from_trial: false,
    };
    if let Some(moved) = moved {
        let inverted = inverted_tets(mesh, cut, &moved);
        if inverted < quadratic_inverted {
            quantized.map = moved;
            quantized.inverted_tets = inverted;
            quantized.from_trial = true;
        }
    }
    Ok(quantized)
}
