//! The built-in `repair` stage, [`FoldoverFree`]: the quantized map with its
//! inverted tets removed (Sec. 8, last paragraph) and its boundary facets
//! unfolded in their planes ([`crate::boundary_orientation`]), planes, edge
//! lines, corners and transitions untouched.

use std::time::Instant;

use polycube_mesh::Vec3;
use polycube_pipeline::{
    ParamSpec, ParamType, Params, PipelineState, RunContext, Stage, StageError, StageInfo,
    StageKind,
};

use crate::boundary_orientation::{FacetElements, folded_boundary_facets};
use crate::foldover_free::{
    FoldoverFreeEnergy, Reference, UntangleOptions, UntangleResult, UntangleStatus, untangle,
};
use crate::forced_degeneracy::forced_degeneracy;
use crate::reduced_map::ReducedMap;

/// The `foldover-free` implementation of the `repair` stage.
///
/// Parameters (all optional):
/// - `max_iterations` (default 20000): L-BFGS iterations in total at most.
/// - `inner_iterations` (default 20): L-BFGS iterations per value of eps.
/// - `lambda` (default 1/128): weight of the volume term against the shape
///   term, in [0, 1] (Garanzha et al.'s theta).
/// - `tolerance` (default 1e-5): converged once a minimization lowers the
///   energy by less than this fraction, with no tet inverted.
/// - `memory` (default 10): L-BFGS correction pairs.
/// - `stop_when_injective` (default false): end as soon as no tet is
///   inverted, leaving the rest of the map as close to its input as possible.
/// - `reference` (default `input`): `input` measures distortion against the
///   input tets, `regular` against regular tets of the same volume.
/// - `patience` (default 50): stop once this many values of eps in a row
///   have not lowered the number of inverted tets.
/// - `allow_inverted` (default false): hand on a map with tets still
///   inverted instead of failing (to look at what extraction makes of it;
///   the verdict then says the mesh is invalid).
///
/// A map that stays non-injective fails the stage with
/// [`StageError::Unusable`] naming the count: no valid hex mesh can come
/// from it, and passing it on would only move the failure out of sight.
pub struct FoldoverFree;

/// What one repair did, for the `repair` report section.
#[derive(Debug, Clone, PartialEq)]
pub struct RepairOutcome {
    /// The repaired map, one position per chart vertex.
    pub map: Vec<Vec3>,
    /// The optimization's result.
    pub result: UntangleResult,
    /// Free coordinates.
    pub variables: usize,
    /// Canonical coordinates fixed by planes.
    pub fixed_coordinates: usize,
    /// Tets the constraints force flat, left out of the energy.
    pub forced: crate::forced_degeneracy::ForcedDegeneracy,
    /// Tets with det <= 0 in the input map, all tets counted.
    pub inverted_before: usize,
    /// Tets with det <= 0 in the repaired map, all tets counted.
    pub inverted_after: usize,
    /// Of those, tets the constraints force flat.
    pub inverted_after_forced: usize,
    /// Boundary facets folded over in their plane (or flat) in the input
    /// map ([`crate::boundary_orientation`]).
    pub folded_facets_before: usize,
    /// Boundary facets folded over in their plane (or flat) after repair.
    pub folded_facets_after: usize,
    /// Boundary facets the constraints fix flat or flipped, left out.
    pub forced_folded_facets: usize,
    /// Boundary facets whose corners are not pinned to one plane, left out.
    pub nonplanar_facets: usize,
    /// The smallest det J (relative volume) of the input map, all tets.
    pub min_det_before: f64,
    /// The smallest det J of the repaired map, all tets; the result's
    /// `after.min_det` leaves the forced tets out.
    pub min_det_after: f64,
    /// Largest coordinate change of any chart vertex.
    pub max_displacement: f64,
    /// Seconds spent.
    pub seconds: f64,
}

impl RepairOutcome {
    /// The `repair` report section.
    pub fn report(&self, options: &UntangleOptions) -> serde_json::Value {
        let r = &self.result;
        serde_json::json!({
            "method": "foldover-free",
            "inverted_before": self.inverted_before,
            "inverted_after": self.inverted_after,
            "inverted_after_forced": self.inverted_after_forced,
            "forced_flat_tets": self.forced.flat_tets,
            "forced_flat_facets": self.forced.flat_facets,
            "forced_flat_edges": self.forced.flat_edges,
            "forced_tets": self.forced.tets.len(),
            "folded_facets_before": self.folded_facets_before,
            "folded_facets_after": self.folded_facets_after,
            "forced_folded_facets": self.forced_folded_facets,
            "nonplanar_facets": self.nonplanar_facets,
            "min_det_before": self.min_det_before,
            "min_det_after": self.min_det_after,
            "min_det_after_unforced": r.after.min_det,
            "iterations": r.after.iterations,
            "outer_iterations": r.after.outer_iterations,
            "evaluations": r.after.evaluations,
            "stop": r.stop.name(),
            "final_epsilon": r.after.epsilon,
            "energy": r.energy,
            "free_coordinates": self.variables,
            "fixed_coordinates": self.fixed_coordinates,
            "max_displacement": self.max_displacement,
            "lambda": options.lambda,
            "time_s": self.seconds,
        })
    }
}

/// Reads the stage parameters.
pub fn options_from_params(params: &Params) -> Result<UntangleOptions, StageError> {
    let defaults = UntangleOptions::default();
    params.check_known(&FoldoverFree.info(), &PARAMETERS)?;
    let lambda = params.f64("lambda", defaults.lambda)?;
    if !(0.0..=1.0).contains(&lambda) {
        return Err(StageError::out_of_range(
            "lambda",
            lambda,
            "must lie in [0, 1]",
        ));
    }
    let tolerance = params.f64("tolerance", defaults.tolerance)?;
    if !(tolerance >= 0.0) {
        return Err(StageError::out_of_range(
            "tolerance",
            tolerance,
            "must not be negative",
        ));
    }
    let reference = match params.0.get("reference").map(String::as_str) {
        None | Some("input") => Reference::Input,
        Some("regular") => Reference::Regular,
        Some(other) => {
            return Err(StageError::invalid_parameter(format!(
                "reference = {other:?}: expected \"input\" or \"regular\""
            )));
        }
    };
    Ok(UntangleOptions {
        lambda,
        max_iterations: params.usize("max_iterations", defaults.max_iterations)?,
        inner_iterations: params
            .usize("inner_iterations", defaults.inner_iterations)?
            .max(1),
        tolerance,
        memory: params.usize("memory", defaults.memory)?.max(1),
        stop_when_injective: params.bool("stop_when_injective", defaults.stop_when_injective)?,
        reference,
        patience: params.usize("patience", defaults.patience)?.max(1),
        extension: None,
    })
}

/// Repairs the map of `state` (which must hold a cut, labels for every
/// boundary facet, transitions for every cut patch and a map).
pub fn repair(
    state: &PipelineState,
    options: &UntangleOptions,
    cancel: &dyn Fn() -> Result<(), StageError>,
    progress: &dyn Fn(&UntangleStatus),
) -> Result<RepairOutcome, StageError> {
    let start = Instant::now();
    let stage = StageKind::Repair;
    let mesh = state.mesh.mesh();
    let cut = state.require_cut(stage)?;
    let map = state.require_map(stage, "a map")?;
    let labels = state.require_labels(stage)?;
    let transitions = state.require_transitions(stage, cut)?;
    let reduced = ReducedMap::new(mesh, cut, transitions, labels, map)
        .map_err(|e| StageError::Failed(e.to_string()))?;
    let volume = cut.chart.mapped_volume(map);
    // Finite and not positive: a map turned inside out, which no repair of
    // single tets can turn back (a NaN is malformed input, refused below).
    if volume.is_finite() && volume <= 0.0 {
        let inverted = (cut.chart.tet_vertices.iter())
            .filter(|c| {
                let v = polycube_mesh::geometry::signed_volume(
                    &map[c[0]], &map[c[1]], &map[c[2]], &map[c[3]],
                );
                !(v > 0.0)
            })
            .count();
        return Err(StageError::Unusable {
            stage: "repair",
            cause: format!(
                "tets are inverted and the map turns the solid inside out (total signed volume {volume:.3e})"
            ),
            count: inverted,
        });
    }
    let mut energy =
        FoldoverFreeEnergy::new(mesh, &cut.chart, map, options.lambda, options.reference)
            .map_err(|e| StageError::Failed(e.to_string()))?;
    let forced = forced_degeneracy(mesh, cut, &reduced);
    energy.exclude(&forced.tets);
    let facets = FacetElements::new(
        mesh,
        &cut.chart,
        labels,
        &reduced,
        map,
        energy.reference_scale(),
    )
    .map_err(|e| StageError::Failed(e.to_string()))?;
    let (forced_folded_facets, nonplanar_facets) = (facets.forced(), facets.nonplanar());
    energy.add_boundary_facets(facets);
    let mut result = untangle(
        &reduced,
        &energy,
        reduced.initial(),
        options,
        cancel,
        progress,
    )?;
    // Once the other tets are positive, forced tets that came out positive
    // go back in, so the exact barrier keeps them positive while the rest
    // settles.
    let dets = energy.determinants(&reduced.map(&result.x));
    let positive: Vec<usize> = forced
        .tets
        .iter()
        .copied()
        .filter(|&t| dets[t] > 0.0)
        .collect();
    if !positive.is_empty()
        && result.after.inverted == 0
        && result.after.iterations < options.max_iterations
    {
        energy.restore(&positive);
        // It starts injective, so no first cap is there to go past.
        let rest = UntangleOptions {
            max_iterations: options.max_iterations - result.after.iterations,
            extension: None,
            ..options.clone()
        };
        let second = untangle(&reduced, &energy, result.x.clone(), &rest, cancel, progress)?;
        let (before, first, last) = (result.before, result.after, second.after);
        result = UntangleResult {
            before,
            after: UntangleStatus {
                outer_iterations: first.outer_iterations + last.outer_iterations,
                iterations: first.iterations + last.iterations,
                evaluations: first.evaluations + last.evaluations,
                ..last
            },
            ..second
        };
    }
    let new_map = reduced.map(&result.x);
    // Counted over every tet, forced ones included.
    let census = |m: &[Vec3]| -> (Vec<usize>, f64) {
        let d = energy.determinants(m);
        let inverted = (0..d.len()).filter(|&t| !(d[t] > 0.0)).collect();
        (inverted, d.iter().copied().fold(f64::INFINITY, f64::min))
    };
    let (before, min_det_before) = census(map);
    let (after, min_det_after) = census(&new_map);
    let inverted_after_forced = after
        .iter()
        .filter(|t| forced.tets.binary_search(t).is_ok())
        .count();
    let max_displacement = new_map
        .iter()
        .zip(map)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    let folded = |m: &[Vec3]| folded_boundary_facets(mesh, &cut.chart, labels, m);
    Ok(RepairOutcome {
        folded_facets_before: folded(map),
        folded_facets_after: folded(&new_map),
        forced_folded_facets,
        nonplanar_facets,
        inverted_before: before.len(),
        inverted_after: after.len(),
        inverted_after_forced,
        min_det_before,
        min_det_after,
        forced,
        map: new_map,
        variables: reduced.variable_count(),
        fixed_coordinates: reduced.fixed_count(),
        result,
        max_displacement,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The parameters of [`FoldoverFree`].
pub const PARAMETERS: [ParamSpec; 9] = [
    ParamSpec::new(
        "allow_inverted",
        ParamType::Bool,
        "false",
        "hand on a map that stays inverted instead of failing",
    ),
    ParamSpec::new(
        "max_iterations",
        ParamType::Unsigned,
        "20000",
        "L-BFGS iterations in total at most",
    ),
    ParamSpec::new(
        "inner_iterations",
        ParamType::Unsigned,
        "20",
        "L-BFGS iterations per value of eps at most",
    ),
    ParamSpec::new(
        "lambda",
        ParamType::Float,
        "0.0078125",
        "weight of the volume term against the shape term, in [0, 1]",
    ),
    ParamSpec::new(
        "tolerance",
        ParamType::Float,
        "1e-5",
        "converged once a minimization lowers the energy by less than this fraction",
    ),
    ParamSpec::new(
        "memory",
        ParamType::Unsigned,
        "10",
        "L-BFGS correction pairs",
    ),
    ParamSpec::new(
        "stop_when_injective",
        ParamType::Bool,
        "false",
        "stop as soon as no tet is inverted",
    ),
    ParamSpec::new(
        "reference",
        ParamType::Choice(&["input", "regular"]),
        "input",
        "the reference tets",
    ),
    ParamSpec::new(
        "patience",
        ParamType::Unsigned,
        "50",
        "values of eps in a row without fewer inverted tets before giving up",
    ),
];

impl Stage for FoldoverFree {
    fn info(&self) -> StageInfo {
        StageInfo::builtin(
            StageKind::Repair,
            "foldover-free",
            env!("CARGO_PKG_VERSION"),
        )
    }

    fn parameters(&self) -> Option<&'static [ParamSpec]> {
        Some(&PARAMETERS)
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        let options = options_from_params(params)?;
        ctx.progress(Some(0.0), "removing inverted tets (foldover-free)");
        let cancel = || ctx.check_cancelled();
        let max = options.max_iterations.max(1) as f64;
        let progress = |s: &UntangleStatus| {
            ctx.progress(
                Some((s.iterations as f64 / max).min(1.0)),
                format!(
                    "{} inverted tets, min det {:.3e}, after {} iterations",
                    s.inverted, s.min_det, s.iterations
                ),
            )
        };
        let outcome = repair(state, &options, &cancel, &progress)?;
        if outcome.inverted_after > 0 && !params.bool("allow_inverted", false)? {
            return Err(StageError::Unusable {
                stage: "repair",
                cause: format!(
                    "tets stay inverted after {} iterations ({}): the labels or the quantization leave no room for an injective map; allow_inverted=true hands it on anyway",
                    outcome.result.after.iterations,
                    outcome.result.stop.name()
                ),
                count: outcome.inverted_after,
            });
        }
        let mut next = state.clone();
        next.report
            .insert("repair".into(), outcome.report(&options));
        next.map = Some(outcome.map);
        next.map_stage = Some(StageKind::Repair);
        Ok(next)
    }
}
