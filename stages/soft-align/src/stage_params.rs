//! The parameters of the stage I stages, read from the pipeline's string
//! parameters with [`RoundingParams::default`] for anything not given.

use polycube_pipeline::{ParamSpec, ParamType, Params, StageError};

use crate::successive_rounding::{FieldSolver, RoundingParams};

/// The parameters both stage I stages take (`quaternion_field` and
/// `rounding` read the same [`RoundingParams`]).
pub const ROUNDING_PARAMETERS: [ParamSpec; 20] = [
    ParamSpec::new(
        "omega",
        ParamType::Float,
        "10",
        "alignment penalty (Sec. 5.2)",
    ),
    ParamSpec::new(
        "recheck",
        ParamType::Bool,
        "true",
        "re-check labels fixed earlier every iteration",
    ),
    ParamSpec::new(
        "max_label_changes",
        ParamType::Unsigned,
        "3",
        "how often re-checking may change one facet's label",
    ),
    ParamSpec::new(
        "max_steps",
        ParamType::Unsigned,
        "0",
        "iterations per call (0: to completion)",
    ),
    ParamSpec::new(
        "reach",
        ParamType::Float,
        "0.05",
        "geodesic reach of each iteration beyond the front, relative",
    ),
    ParamSpec::new(
        "tie_angle",
        ParamType::Float,
        "5",
        "degrees within which the neighbours' label wins",
    ),
    ParamSpec::new(
        "ring_normals",
        ParamType::Bool,
        "true",
        "label front facets by their ring's normal under f",
    ),
    ParamSpec::new(
        "cure_islands",
        ParamType::Bool,
        "true",
        "relabel facets no labelled neighbour agrees with",
    ),
    ParamSpec::new(
        "unit",
        ParamType::Bool,
        "true",
        "a unit quaternion per tet rather than the relaxed eigenvector",
    ),
    ParamSpec::new(
        "solver",
        ParamType::Choice(&["auto", "exact", "scalar", "multigrid"]),
        "auto (multigrid)",
        "how the linear algebra is done",
    ),
    ParamSpec::new(
        "shift",
        ParamType::Float,
        "1e-9",
        "the shift of M + s I, relative to M's norm bound",
    ),
    ParamSpec::new(
        "tolerance",
        ParamType::Float,
        "1e-9",
        "relaxed field: the eigensolver's relative residual",
    ),
    ParamSpec::new(
        "max_solver_iterations",
        ParamType::Unsigned,
        "500",
        "relaxed field: eigensolver iterations per solve",
    ),
    ParamSpec::new(
        "angle_tolerance",
        ParamType::Float,
        "3e-3",
        "unit field: stop once no rotation moves more (radians)",
    ),
    ParamSpec::new(
        "max_unit_iterations",
        ParamType::Unsigned,
        "50",
        "unit field: iterations per solve",
    ),
    ParamSpec::new(
        "anderson_memory",
        ParamType::Unsigned,
        "5",
        "unit field: Anderson acceleration memory (0: none)",
    ),
    ParamSpec::new(
        "inner_iterations",
        ParamType::Unsigned,
        "2",
        "unit field: CG iterations per unit iteration",
    ),
    ParamSpec::new(
        "inner_tolerance",
        ParamType::Float,
        "1e-3",
        "unit field: relative residual ending an inner solve",
    ),
    ParamSpec::new(
        "refactor_every",
        ParamType::Unsigned,
        "1",
        "multigrid: solves per hierarchy",
    ),
    ParamSpec::new(
        "refactor_iterations",
        ParamType::Unsigned,
        "30",
        "multigrid: rebuild early above this many inner iterations",
    ),
];

/// Reads the parameters of stage I; every bad value is an
/// [`StageError::InvalidParameter`] naming it.
pub fn rounding_params(params: &Params) -> Result<RoundingParams, StageError> {
    let d = RoundingParams::default();
    let solver = match params.0.get("solver").map(String::as_str) {
        None | Some("auto") => d.solver,
        Some(name) => FieldSolver::from_name(name).ok_or_else(|| {
            StageError::invalid_parameter(format!(
                "solver = {name:?}: expected \"auto\", \"exact\", \"scalar\" or \"multigrid\""
            ))
        })?,
    };
    let p = RoundingParams {
        omega: params.f64("omega", d.omega)?,
        recheck: params.bool("recheck", d.recheck)?,
        max_label_changes: params
            .usize("max_label_changes", d.max_label_changes as usize)?
            .min(u32::MAX as usize) as u32,
        max_steps: params.usize("max_steps", d.max_steps)?,
        reach: params.f64("reach", d.reach)?,
        tie_angle: params.f64("tie_angle", d.tie_angle)?,
        ring_normals: params.bool("ring_normals", d.ring_normals)?,
        cure_islands: params.bool("cure_islands", d.cure_islands)?,
        unit_per_tet: params.bool("unit", d.unit_per_tet)?,
        solver,
        shift: params.f64("shift", d.shift)?,
        tolerance: params.f64("tolerance", d.tolerance)?,
        max_solver_iterations: params.usize("max_solver_iterations", d.max_solver_iterations)?,
        angle_tolerance: params.f64("angle_tolerance", d.angle_tolerance)?,
        max_unit_iterations: params.usize("max_unit_iterations", d.max_unit_iterations)?,
        anderson_memory: params.usize("anderson_memory", d.anderson_memory)?,
        inner_iterations: params.usize("inner_iterations", d.inner_iterations)?,
        inner_tolerance: params.f64("inner_tolerance", d.inner_tolerance)?,
        refactor_every: params.usize("refactor_every", d.refactor_every)?.max(1),
        refactor_iterations: params.usize("refactor_iterations", d.refactor_iterations)?,
    };
    let positive = [
        ("omega", p.omega),
        ("tolerance", p.tolerance),
        ("angle_tolerance", p.angle_tolerance),
        ("inner_tolerance", p.inner_tolerance),
        ("shift", p.shift),
    ];
    for (name, value) in positive {
        if !(value > 0.0 && value.is_finite()) {
            return Err(StageError::out_of_range(name, value, "must be positive"));
        }
    }
    if !(p.reach >= 0.0 && p.reach.is_finite()) {
        return Err(StageError::out_of_range(
            "reach",
            p.reach,
            "must not be negative",
        ));
    }
    if !(p.tie_angle >= 0.0 && p.tie_angle < 90.0) {
        return Err(StageError::out_of_range(
            "tie_angle",
            p.tie_angle,
            "must lie in [0, 90) degrees",
        ));
    }
    for (name, value) in [
        ("max_unit_iterations", p.max_unit_iterations),
        ("max_solver_iterations", p.max_solver_iterations),
        ("inner_iterations", p.inner_iterations),
    ] {
        if value == 0 {
            return Err(StageError::invalid_parameter(format!(
                "{name} must be at least 1"
            )));
        }
    }
    Ok(p)
}
