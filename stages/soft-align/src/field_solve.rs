//! One solve of stage I for a set of labels: the quaternion field
//! (Sec. 5.1-5.2) by the chosen model and linear solver, then the map f
//! (Sec. 5.3), with the time and work each part took.

use std::sync::Mutex;
use std::time::Instant;

use polycube_mesh::Vec3;
use polycube_pipeline::{Axis, StageError};

use crate::field_eigenvector::{FieldPreconditioner, solve_field};
use crate::multigrid::Multigrid;
use crate::quaternion::Quat;
use crate::quaternion_field::{FieldSolution, FieldSystem};
use crate::sparse_cholesky::CholeskyFactor;
use crate::successive_rounding::{RoundingParams, Workspace};
use crate::unit_field::{
    ExactInverse, MultigridInverse, ScalarInverse, UnitFieldOptions, initial_image,
    rayleigh_quotient, solve_unit_field,
};

/// How the linear algebra of each field solve is done.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldSolver {
    /// A Cholesky factor of the 4n x 4n matrix, redone every solve (the
    /// paper's inverse iteration; seconds to tens of seconds at 50K tets).
    Exact,
    /// The scalar n x n Laplacian factor per component: as the eigensolver's
    /// preconditioner, or preconditioning conjugate gradients.
    Scalar,
    /// A smoothed-aggregation multigrid cycle ([`crate::multigrid`]),
    /// preconditioning conjugate gradients (or the eigensolver), its
    /// hierarchy reused over several solves.
    Multigrid,
}

impl FieldSolver {
    /// Parses "exact" / "scalar" / "multigrid".
    pub fn from_name(name: &str) -> Option<FieldSolver> {
        match name {
            "exact" => Some(FieldSolver::Exact),
            "scalar" => Some(FieldSolver::Scalar),
            "multigrid" => Some(FieldSolver::Multigrid),
            _ => None,
        }
    }

    /// The parameter value naming it.
    pub fn name(self) -> &'static str {
        match self {
            FieldSolver::Exact => "exact",
            FieldSolver::Scalar => "scalar",
            FieldSolver::Multigrid => "multigrid",
        }
    }
}

/// Time and work spent, accumulated over calls.
#[derive(Debug, Clone, Default)]
pub struct SolveStats {
    /// Seconds in quaternion field solves (assembly, preconditioner, iterations).
    pub quaternion_s: f64,
    /// Seconds in Poisson solves (and the one factorization).
    pub poisson_s: f64,
    /// Field solves.
    pub field_solves: usize,
    /// Outer iterations (eigensolver or unit field), summed.
    pub field_iterations: usize,
    /// Field solves that stopped at the iteration limit.
    pub unconverged_solves: usize,
    /// The last Rayleigh quotient.
    pub last_eigenvalue: f64,
    /// Factorizations of the 4n x 4n matrix or multigrid hierarchies built.
    pub factorizations: usize,
    /// Seconds of `quaternion_s` spent building preconditioners.
    pub setup_s: f64,
    /// Inner (conjugate gradient) iterations, summed.
    pub inner_iterations: usize,
}

/// Preconditioners kept between the solves of one workspace.
#[derive(Debug, Default)]
pub struct SolverCache {
    /// A multigrid hierarchy, with the solves it has served.
    multigrid: Mutex<Option<(Multigrid, usize)>>,
}

impl SolverCache {
    /// A hierarchy for `system + shift I`: the kept one with its finest
    /// matrix replaced, while it has served fewer than `reuse` solves, else
    /// a new one. Returns it with the solves it will have served.
    fn multigrid(
        &self,
        system: &FieldSystem,
        shift: f64,
        reuse: usize,
        stats: &mut SolveStats,
    ) -> Result<(Multigrid, usize), StageError> {
        let fine = system.fine_matrix(shift);
        let kept = self
            .multigrid
            .lock()
            .map_err(|_| StageError::Failed("a field solve panicked earlier".into()))?
            .take();
        stats.factorizations += 1;
        match kept {
            Some((mut mg, served)) if served < reuse => {
                if mg.update_fine(&fine)? {
                    stats.factorizations -= 1;
                    return Ok((mg, served + 1));
                }
                Ok((Multigrid::new(fine)?, 1))
            }
            Some((mg, _)) => Ok((mg.rebuild(fine)?, 1)),
            None => Ok((Multigrid::new(fine)?, 1)),
        }
    }

    fn keep(&self, multigrid: Multigrid, served: usize) {
        if let Ok(mut kept) = self.multigrid.lock() {
            *kept = Some((multigrid, served));
        }
    }

    /// Forgets everything kept.
    pub fn clear(&self) {
        if let Ok(mut kept) = self.multigrid.lock() {
            *kept = None;
        }
    }
}

/// Solves the field and the map for `labels` from `start` (none: the
/// constant field that best meets the constraints).
pub fn solve_for_labels(
    ws: &Workspace,
    labels: &[Option<Axis>],
    start: Option<&[Quat]>,
    params: &RoundingParams,
    stats: &mut SolveStats,
    check: &dyn Fn() -> Result<(), StageError>,
) -> Result<(FieldSolution, Vec<Vec3>), StageError> {
    let t0 = Instant::now();
    let alignments = ws.alignments(labels);
    let system = FieldSystem::new(&ws.graph, &alignments, params.omega);
    let constant;
    let start = match start {
        Some(s) => s,
        None => {
            constant = vec![system.constant_start(); ws.graph.tets()];
            &constant
        }
    };
    let solution = if alignments.is_empty() {
        // The relaxed problem: every constant field is optimal; keep the start.
        FieldSolution {
            quaternions: start.to_vec(),
            eigenvalue: 0.0,
            iterations: 0,
            relative_residual: 0.0,
            converged: true,
        }
    } else if params.unit_per_tet {
        solve_unit(ws, &system, start, params, stats, check)?
    } else {
        solve_relaxed(ws, &system, start, params, stats, check)?
    };
    stats.quaternion_s += t0.elapsed().as_secs_f64();
    stats.field_solves += 1;
    stats.field_iterations += solution.iterations;
    stats.unconverged_solves += usize::from(!solution.converged);
    stats.last_eigenvalue = solution.eigenvalue;
    check()?;
    let t1 = Instant::now();
    let map = ws.poisson.solve(&solution.quaternions);
    stats.poisson_s += t1.elapsed().as_secs_f64();
    Ok((solution, map))
}

/// The unit field by projected inverse iteration ([`crate::unit_field`]).
fn solve_unit(
    ws: &Workspace,
    system: &FieldSystem,
    start: &[Quat],
    params: &RoundingParams,
    stats: &mut SolveStats,
    check: &dyn Fn() -> Result<(), StageError>,
) -> Result<FieldSolution, StageError> {
    let shift = params.shift * system.norm_bound();
    let options = UnitFieldOptions {
        tolerance: params.angle_tolerance,
        max_iterations: params.max_unit_iterations,
        memory: params.anderson_memory,
    };
    let max_inner = params.inner_iterations;
    let setup = Instant::now();
    let image = initial_image(system, start);
    let mut out = match params.solver {
        FieldSolver::Exact => {
            stats.factorizations += 1;
            let factor = CholeskyFactor::from_lower(
                system.dimension(),
                &system.lower_entries(shift),
                "quaternion field matrix",
            )?;
            stats.setup_s += setup.elapsed().as_secs_f64();
            check()?;
            solve_unit_field(start, image, &mut ExactInverse(factor), &options, check)?
        }
        FieldSolver::Scalar => {
            let preconditioner = FieldPreconditioner::scalar(system)?;
            stats.setup_s += setup.elapsed().as_secs_f64();
            check()?;
            let mut inverse = ScalarInverse {
                system,
                shift,
                preconditioner,
                tolerance: params.inner_tolerance,
                max_iterations: max_inner,
            };
            solve_unit_field(start, image, &mut inverse, &options, check)?
        }
        FieldSolver::Multigrid => {
            let (multigrid, served) =
                ws.solvers
                    .multigrid(system, shift, params.refactor_every, stats)?;
            stats.setup_s += setup.elapsed().as_secs_f64();
            check()?;
            // The iteration runs in the hierarchy's tet order.
            let flat: Vec<f64> = start.iter().flat_map(|q| *q).collect();
            let inner_start = quaternions_of(&multigrid.to_internal(&flat));
            let image = multigrid.to_internal(&image);
            let mut inverse = MultigridInverse::new(multigrid, params.inner_tolerance, max_inner);
            let mut out = solve_unit_field(&inner_start, image, &mut inverse, &options, check)?;
            let mg = &inverse.multigrid;
            let flat: Vec<f64> = out.solution.quaternions.iter().flat_map(|q| *q).collect();
            out.solution.quaternions = quaternions_of(&mg.to_external(&flat));
            // A hierarchy that has drifted too far from the matrix (too many
            // inner iterations per solve) is dropped and rebuilt next time.
            let per_solve = out.inner_iterations as f64 / out.solution.iterations.max(1) as f64;
            if per_solve <= params.refactor_iterations as f64 {
                ws.solvers.keep(inverse.multigrid, served);
            }
            out
        }
    };
    let flat: Vec<f64> = out.solution.quaternions.iter().flat_map(|q| *q).collect();
    out.solution.eigenvalue = rayleigh_quotient(system, &flat);
    stats.inner_iterations += out.inner_iterations;
    Ok(out.solution)
}

fn quaternions_of(flat: &[f64]) -> Vec<Quat> {
    flat.chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect()
}

/// The relaxed field: the smallest eigenvector ([`crate::field_eigenvector`]).
fn solve_relaxed(
    ws: &Workspace,
    system: &FieldSystem,
    start: &[Quat],
    params: &RoundingParams,
    stats: &mut SolveStats,
    check: &dyn Fn() -> Result<(), StageError>,
) -> Result<FieldSolution, StageError> {
    let setup = Instant::now();
    let (tol, max_it) = (params.tolerance, params.max_solver_iterations);
    let solution = match params.solver {
        FieldSolver::Exact | FieldSolver::Scalar => {
            let pre = if params.solver == FieldSolver::Exact {
                stats.factorizations += 1;
                FieldPreconditioner::exact(system)?
            } else {
                FieldPreconditioner::scalar(system)?
            };
            stats.setup_s += setup.elapsed().as_secs_f64();
            let mut scratch = Vec::new();
            solve_field(
                system,
                start,
                &mut |r| pre.apply(r, &mut scratch),
                tol,
                max_it,
                check,
            )?
        }
        FieldSolver::Multigrid => {
            let shift = params.shift * system.norm_bound();
            let (multigrid, served) =
                ws.solvers
                    .multigrid(system, shift, params.refactor_every, stats)?;
            stats.setup_s += setup.elapsed().as_secs_f64();
            let mut out = vec![0.0; system.dimension()];
            let solution = solve_field(
                system,
                start,
                &mut |r| {
                    multigrid.apply(r, &mut out);
                    r.copy_from_slice(&out);
                },
                tol,
                max_it,
                check,
            )?;
            if solution.iterations <= params.refactor_iterations {
                ws.solvers.keep(multigrid, served);
            }
            solution
        }
    };
    Ok(solution)
}
