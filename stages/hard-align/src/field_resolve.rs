//! The field and map re-solved for the cleaned-up labels (Sec. 5.2-5.3 with
//! the labels of Sec. 6): the clean-up changes a few labels, so the stage I
//! field R, which the hard-aligned energy (eq. 5) pulls grad f towards and
//! the transitions are rounded from (Sec. 7.3), is solved again for them.
//!
//! It is stage I's own solve (unit quaternion per tet, omega 10, multigrid
//! preconditioned inverse iteration) warm-started from stage I's field,
//! which the few relabelled facets barely move: on the 50K-tet bench models
//! it takes 5-8 iterations and 0.25-0.8 s, a third of stage II, mostly fixed
//! costs (the workspace's Poisson factor, the multigrid hierarchy).
//!
//! Why the tolerance ([`RESOLVE_TOLERANCE`], stage I's 3e-3 rad per
//! iteration) is not looser: the field is only used where a small error
//! does no harm. Transitions are rounded to rotations 90 degrees apart, and
//! the hard-aligned map meets its constraints exactly whatever R is, so R
//! only shapes its distortion. Measured against a 1e-5 solve on the bench
//! models (`STAGE2_COMPARE_TOLERANCES` in `benches/stage2.rs`): 3e-3 leaves
//! the field within 0.05-0.21 degrees and the hard-aligned map within 3.3e-4
//! of the bounding-box diagonal, with the same transitions and inverted tets
//! (+-1); 1e-2 saves 0-2 iterations (under 0.2 s) but lets the field drift
//! by up to 0.7 degrees, 3e-2 by 1.5 degrees. The gain is too small for that.

use std::time::Instant;

use polycube_mesh::{PreparedMesh, Vec3};
use polycube_pipeline::{Axis, Cut, StageError};
use polycube_soft_align::successive_rounding::{
    FieldSolver, RoundingParams, SolveStats, Workspace, solve_for_labels,
};

use crate::stage::ResolveStats;

/// The default of [`crate::stage::HardAlignOptions::resolve_tolerance`].
pub const RESOLVE_TOLERANCE: f64 = 3e-3;

/// The re-solved field and map.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// Unit quaternion per tet.
    pub quaternions: Vec<[f64; 4]>,
    /// f per chart vertex, fitted to that field.
    pub map: Vec<Vec3>,
    /// The work it took.
    pub stats: ResolveStats,
}

/// Stage I's field solve (the unit quaternion field, omega 10) for `labels`,
/// warm-started from `start` (stage I's field), and the map for it.
pub fn resolve_field(
    mesh: &PreparedMesh,
    cut: &Cut,
    labels: &[Axis],
    start: &[[f64; 4]],
    tolerance: f64,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Resolved, StageError> {
    let t = Instant::now();
    let ws = Workspace::new(mesh, Some(cut))?;
    let setup_s = t.elapsed().as_secs_f64();
    cancelled()?;
    let params = RoundingParams {
        solver: FieldSolver::Multigrid,
        angle_tolerance: tolerance,
        ..Default::default()
    };
    let optional: Vec<Option<Axis>> = labels.iter().map(|&l| Some(l)).collect();
    let mut work = SolveStats::default();
    let (solution, map) =
        solve_for_labels(&ws, &optional, Some(start), &params, &mut work, cancelled)?;
    let stats = ResolveStats {
        setup_s,
        field_s: work.quaternion_s,
        preconditioner_s: work.setup_s,
        map_s: work.poisson_s,
        iterations: work.field_iterations,
        inner_iterations: work.inner_iterations,
        converged: work.unconverged_solves == 0,
        rotations_changed: 0,
    };
    Ok(Resolved {
        quaternions: solution.quaternions,
        map,
        stats,
    })
}

#[cfg(test)]
mod tests {
    use polycube_pipeline::CubeRotation;

    use crate::stage::{HardAlignOptions, hard_align};
    use crate::tests::extrinsic_state;

    /// The largest rotation angle (degrees) between two fields.
    fn max_angle(a: &[[f64; 4]], b: &[[f64; 4]]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(p, q)| {
                let d: f64 = (0..4).map(|k| p[k] * q[k]).sum();
                2.0 * d.abs().min(1.0).acos()
            })
            .fold(0.0, f64::max)
            .to_degrees()
    }

    #[test]
    fn the_default_tolerance_is_close_to_a_tight_solve() {
        // The extrinsic torus has ragged borders: the clean-up relabels
        // facets, so the field is re-solved.
        let Some(state) = extrinsic_state("torus.mesh") else {
            return;
        };
        let run = |tolerance: f64| {
            let options = HardAlignOptions {
                resolve_tolerance: tolerance,
                ..Default::default()
            };
            hard_align(&state, &options, &|| Ok(())).expect("stage II runs")
        };
        let (loose, tight) = (run(super::RESOLVE_TOLERANCE), run(1e-5));
        assert!(loose.cleanup.relabeled_facets > 0);
        let stats = loose.resolve_stats.expect("re-solved");
        assert!(stats.converged && stats.iterations >= 1);
        assert_eq!(stats.rotations_changed, 0);
        assert!(loose.times.resolve >= stats.setup_s + stats.field_s);
        let angle = max_angle(
            loose.quaternions.as_deref().unwrap(),
            tight.quaternions.as_deref().unwrap(),
        );
        // Measured 0.04 degrees; a tolerance of 1e-2 gives 0.45.
        assert!(angle < 0.25, "field {angle} degrees from the tight solve");
        assert_eq!(loose.rounded.rotations, tight.rounded.rotations);
        assert!(loose.violations.max_relative() <= 1e-9);
        let moved = (loose.map.iter().zip(&tight.map))
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(
            moved < 1e-3 * loose.violations.diagonal,
            "map moved {moved}"
        );
    }

    #[test]
    fn without_the_re_solve_the_field_is_kept() {
        let Some(state) = extrinsic_state("torus.mesh") else {
            return;
        };
        let options = HardAlignOptions {
            resolve_field: false,
            ..Default::default()
        };
        let r = hard_align(&state, &options, &|| Ok(())).expect("stage II runs");
        assert!(r.cleanup.relabeled_facets > 0);
        assert!(r.quaternions.is_none() && r.resolve_stats.is_none());
        assert_eq!(r.times.resolve, 0.0);
        // The identity field rounds every transition to the identity.
        assert!(
            r.rounded
                .rotations
                .iter()
                .all(|&x| x == CubeRotation::IDENTITY)
        );
        assert!(r.times.total() > 0.0);
    }
}
