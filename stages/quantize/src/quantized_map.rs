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
}

impl QuantizedMap {
    /// Patches of zero area.
    pub fn collapsed_patches(&self) -> usize {
        self.patch_areas.iter().filter(|&&a| a < 1e-9).count()
    }
}

/// The full minimizer for the fixed variables of `solve` (one
/// back-substitution with stage II's factor), translated into `solve`'s
/// gauge and divided by the grid unit.
pub fn quantized_map(
    problem: &AlignedProblem,
    solve: &FixedSolve,
    unit: f64,
    mesh: &TetMesh,
    cut: &Cut,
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

    let conn = mesh.conn();
    let chart = &cut.chart;
    let mut snapped: f64 = 0.0;
    let mut snap = |x: &mut f64| {
        let r = x.round();
        snapped = snapped.max((*x - r).abs());
        *x = r;
    };
    for (b, facet) in conn.boundary.iter().enumerate() {
        let d = problem.labels[b].dimension();
        for v in facet.vertices {
            let c = chart.corner(mesh.tets(), facet.tet, v);
            snap(&mut map[c][d]);
        }
    }
    for e in system.edge_constraints() {
        snap(&mut map[e.a][e.dimension]);
        snap(&mut map[e.b][e.dimension]);
    }
    for t in &mut transitions {
        for k in 0..3 {
            snap(&mut t.translation[k]);
        }
    }
    if snapped > SNAP {
        return Err(StageError::Failed(format!(
            "a plane or translation is {snapped:.2e} grid units off an integer after rounding every variable: \
             the constraints tie it to the variables with a fractional coefficient"
        )));
    }

    let mut patch_areas = vec![0.0; problem.patches.count()];
    for (b, facet) in conn.boundary.iter().enumerate() {
        let p = facet
            .vertices
            .map(|v| map[chart.corner(mesh.tets(), facet.tet, v)]);
        patch_areas[problem.patches.patch_of[b]] +=
            0.5 * (p[1] - p[0]).cross(&(p[2] - p[0])).norm();
    }
    let volume = chart.mapped_volume(&map);
    let inverted = inverted_tets(mesh, cut, &map);
    Ok(QuantizedMap {
        map,
        transitions,
        snapped,
        patch_areas,
        volume,
        inverted_tets: inverted,
    })
}
