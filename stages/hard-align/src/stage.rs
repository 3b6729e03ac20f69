//! The built-in `hard_align` stage: transitions (Sec. 7.3), clean-up (Sec. 6)
//! and the hard-aligned Poisson map (Sec. 6.1), in that order.

use std::time::Instant;

use polycube_mesh::Vec3;
use polycube_pipeline::{
    Axis, ParamSpec, ParamType, Params, PipelineState, RunContext, Stage, StageError, StageInfo,
    StageKind, Transition, check_params,
};

use crate::cleanup::{CleanupReport, clean_up};
use crate::field_resolve::resolve_field;
use crate::hard_alignment::{AlignmentInput, AlignmentSystem};
use crate::patches::{Patches, find_patches};
use crate::seams::BoundaryGraph;
use crate::transitions::{RoundedTransitions, round_transitions};
use crate::validation::{Violations, inverted_tets, violations};

/// Options of [`hard_align`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HardAlignOptions {
    /// Run the label clean-up before aligning.
    pub cleanup: bool,
    /// Repair labels that break the polycube conditions ([`crate::label_repair`]).
    pub repair_labels: bool,
    /// Try the injectivity repair on the aligned map, to tell whether the
    /// labels are realizable ([`crate::realizability`]).
    pub trial_repair: bool,
    /// When they are not, try the extrinsic labelling as a last resort.
    pub fallback_extrinsic: bool,
    /// Re-solve the field and map when the clean-up changed labels, so R
    /// fits the final labels (see [`crate::field_resolve`]).
    pub resolve_field: bool,
    /// The re-solve stops once no tet's rotation moves by more than this
    /// in an iteration (radians; see [`crate::field_resolve::RESOLVE_TOLERANCE`]).
    pub resolve_tolerance: f64,
}

impl Default for HardAlignOptions {
    fn default() -> Self {
        HardAlignOptions {
            cleanup: true,
            repair_labels: true,
            trial_repair: true,
            fallback_extrinsic: true,
            resolve_field: true,
            resolve_tolerance: crate::field_resolve::RESOLVE_TOLERANCE,
        }
    }
}

/// Wall-clock seconds of the parts of stage II; they add up to the whole
/// call (up to the input checks).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageTimes {
    /// Rounding the transitions and building the boundary graph (twice when
    /// the field is re-solved).
    pub transitions: f64,
    /// The label clean-up and the patches of its labels.
    pub cleanup: f64,
    /// Re-solving the field and map after the clean-up (0 when skipped).
    pub resolve: f64,
    /// Building and solving the hard-aligned system, and validating it.
    pub alignment: f64,
}

impl StageTimes {
    /// The four parts together.
    pub fn total(&self) -> f64 {
        self.transitions + self.cleanup + self.resolve + self.alignment
    }
}

/// What the field re-solve after the clean-up did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ResolveStats {
    /// Seconds building stage I's workspace (mostly the Poisson factor).
    pub setup_s: f64,
    /// Seconds in the field solve.
    pub field_s: f64,
    /// Of `field_s`, seconds building the multigrid hierarchy.
    pub preconditioner_s: f64,
    /// Seconds in the Poisson solve for the map.
    pub map_s: f64,
    /// Unit field iterations.
    pub iterations: usize,
    /// Inner (conjugate gradient) iterations, summed.
    pub inner_iterations: usize,
    /// Whether the field met its tolerance.
    pub converged: bool,
    /// Cut patches whose rounded transition rotation differs from the one
    /// rounded from stage I's field (the clean-up compared labels across
    /// seams through the old ones).
    pub rotations_changed: usize,
}

/// Everything stage II computes.
#[derive(Debug)]
pub struct HardAlignResult {
    /// Labels after clean-up.
    pub labels: Vec<Axis>,
    /// Transition rotations and translations per cut patch.
    pub transitions: Vec<Transition>,
    /// How the rotations were rounded.
    pub rounded: RoundedTransitions,
    /// f per chart vertex.
    pub map: Vec<Vec3>,
    /// The re-solved field, when the clean-up changed labels and the field was re-solved.
    pub quaternions: Option<Vec<[f64; 4]>>,
    /// Reduced variables of the aligned system (planes, edge lines, translations).
    pub reduced_variables: usize,
    /// Free vertex coordinates of the aligned system.
    pub free_coordinates: usize,
    /// The patches of the final labels.
    pub patches: Patches,
    /// What the clean-up changed.
    pub cleanup: CleanupReport,
    /// What the validity repair changed.
    pub label_repair: crate::label_repair::LabelRepairReport,
    /// The realizability trial and fallback, when they ran.
    pub realizability: Option<crate::realizability::Realizability>,
    /// Constraint violations of the result.
    pub violations: Violations,
    /// Tets with det grad f <= 0.
    pub inverted_tets: usize,
    /// The polycube conditions checked on the final labels.
    pub validity: crate::label_validity::LabelValidity,
    /// Where the time went.
    pub times: StageTimes,
    /// The field re-solve's work, when it ran.
    pub resolve_stats: Option<ResolveStats>,
}

impl HardAlignResult {
    /// The `alignment` report section.
    pub fn report(&self) -> serde_json::Value {
        serde_json::json!({
            "max_error": self.violations.max_relative(),
            "plane_error": self.violations.plane,
            "edge_error": self.violations.edge,
            "seam_error": self.violations.seam,
            "bounding_box_diagonal": self.violations.diagonal,
            "inverted_tets": self.inverted_tets,
            "label_validity": self.validity.to_json(),
            "label_violations": self.validity.violations.iter().take(40).map(|v| format!("{v:?}")).collect::<Vec<_>>(),
            "patches": self.patches.count(),
            "corners": self.patches.corners.len(),
            "edges": self.patches.edge_count,
            "cleanup": self.cleanup.to_json(),
            "label_repair": self.label_repair.to_json(),
            "realizability": self.realizability.as_ref().map(|r| r.to_json()),
            "field_resolved": self.quaternions.is_some(),
            "transitions": {
                "implied_at_complex_edges": self.rounded.implied,
                "fit": self.rounded.fit,
                "rotations": self.transitions.iter().map(|t| t.rotation.index()).collect::<Vec<_>>(),
                "translations": self.transitions.iter().map(|t| [t.translation.x, t.translation.y, t.translation.z]).collect::<Vec<_>>(),
            },
            "reduced_variables": self.reduced_variables,
            "free_coordinates": self.free_coordinates,
            "field_resolve": self.resolve_stats.map(|r| serde_json::json!({
                "setup_s": r.setup_s,
                "field_s": r.field_s,
                "preconditioner_s": r.preconditioner_s,
                "map_s": r.map_s,
                "iterations": r.iterations,
                "inner_iterations": r.inner_iterations,
                "converged": r.converged,
                "rotations_changed": r.rotations_changed,
            })),
            "time_s": {
                "transitions": self.times.transitions,
                "cleanup": self.times.cleanup,
                "field_resolve": self.times.resolve,
                "alignment": self.times.alignment,
                "total": self.times.total(),
            },
        })
    }
}

/// Stage II's inputs: a complete labelling with the field and map it was
/// rounded from (stage I's, or the extrinsic fallback's).
#[derive(Debug, Clone, Copy)]
pub struct Stage2Input<'a> {
    /// One label per boundary facet.
    pub labels: &'a [Axis],
    /// One quaternion per tet.
    pub quaternions: &'a [[f64; 4]],
    /// One position per chart vertex.
    pub map: &'a [Vec3],
}

/// Reads stage II's inputs from `state` (which must hold a cut, a complete
/// labelling, a field and a stage I map).
pub fn stage2_input(
    state: &PipelineState,
) -> Result<(Vec<Axis>, &[[f64; 4]], &[Vec3]), StageError> {
    let stage = StageKind::HardAlign;
    state.require_cut(stage)?;
    let quaternions = state.require_quaternions(stage)?;
    let map = state.require_map(stage, "a stage I map")?;
    let raw = state.require_labels(stage)?;
    let mut labels = Vec::with_capacity(raw.len());
    for (b, l) in raw.iter().enumerate() {
        labels.push(l.ok_or_else(|| {
            StageError::precondition(format!(
                "boundary facet {b} has no label: run RunRounding to completion"
            ))
        })?);
    }
    if labels.len() != state.boundary_facet_count() {
        return Err(StageError::precondition(format!(
            "{} labels for {} boundary facets",
            labels.len(),
            state.boundary_facet_count()
        )));
    }
    Ok((labels, quaternions, map))
}

/// Runs stage II on `state`: [`align`] on its labels, checked for
/// realizability and falling back as [`crate::realizability`] says.
pub fn hard_align(
    state: &PipelineState,
    options: &HardAlignOptions,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<HardAlignResult, StageError> {
    crate::realizability::align_realizably(state, options, cancelled)
}

/// One pass of stage II on `input`: transitions, clean-up, validity repair,
/// field re-solve and the hard-aligned map. `cancelled` is polled between
/// the parts.
pub fn align(
    state: &PipelineState,
    input: Stage2Input<'_>,
    options: &HardAlignOptions,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<HardAlignResult, StageError> {
    let mesh = state.mesh.mesh();
    let cut = state
        .cut
        .as_deref()
        .ok_or_else(|| StageError::precondition("stage hard_align needs a cut: run Cut first"))?;
    let (quaternions, map) = (input.quaternions, input.map);
    let mut labels = input.labels.to_vec();

    let mut times = StageTimes::default();
    let start = Instant::now();
    let mut rounded = round_transitions(mesh, cut, quaternions)?;
    let mut graph = BoundaryGraph::build(mesh, Some(cut), &rounded.rotations)?;
    times.transitions = start.elapsed().as_secs_f64();
    cancelled()?;

    let start = Instant::now();
    let mut cleanup = CleanupReport::default();
    if options.cleanup {
        let (cleaned, report) = clean_up(mesh, cut, &graph, &rounded.rotations, &labels, map);
        labels = cleaned;
        cleanup = report;
    }
    let mut label_repair = crate::label_repair::LabelRepairReport::default();
    if options.repair_labels {
        let surface = crate::label_repair::Surface::new(mesh, cut, &graph, &rounded.rotations, map);
        label_repair = crate::label_repair::repair_labels(&surface, &mut labels);
    }
    times.cleanup = start.elapsed().as_secs_f64();
    cancelled()?;

    let (mut quaternions, mut map) = (quaternions, map);
    let mut resolve_stats = None;
    let resolved = if options.resolve_field
        && (cleanup.relabeled_facets > 0 || label_repair.relabeled_facets > 0)
    {
        let start = Instant::now();
        let r = resolve_field(
            &state.mesh,
            cut,
            &labels,
            quaternions,
            options.resolve_tolerance,
            cancelled,
        )?;
        times.resolve = start.elapsed().as_secs_f64();
        resolve_stats = Some(r.stats);
        cancelled()?;
        Some((r.quaternions, r.map))
    } else {
        None
    };
    if let Some((q, m)) = &resolved {
        (quaternions, map) = (q.as_slice(), m.as_slice());
        let start = Instant::now();
        let before = std::mem::replace(&mut rounded, round_transitions(mesh, cut, quaternions)?);
        if let Some(stats) = resolve_stats.as_mut() {
            stats.rotations_changed = (before.rotations.iter())
                .zip(&rounded.rotations)
                .filter(|(a, b)| a != b)
                .count();
        }
        graph = BoundaryGraph::build(mesh, Some(cut), &rounded.rotations)?;
        times.transitions += start.elapsed().as_secs_f64();
    }

    let start = Instant::now();
    let patches = find_patches(mesh, cut, &graph, &rounded.rotations, &labels);
    times.cleanup += start.elapsed().as_secs_f64();
    cancelled()?;

    let start = Instant::now();
    let input = AlignmentInput {
        mesh,
        cut,
        labels: &labels,
        patch_of: &patches.patch_of,
        patch_count: patches.count(),
        rotations: &rounded.rotations,
        quaternions,
        map,
        graph: &graph,
    };
    let mut system = AlignmentSystem::build(&input)?;
    let solution = system.solve(&[])?;
    let new_map = system.map(&solution);
    let transitions: Vec<Transition> = rounded
        .rotations
        .iter()
        .zip(system.translations(&solution))
        .map(|(&rotation, translation)| Transition {
            rotation,
            translation,
        })
        .collect();
    let violations = violations(
        mesh,
        cut,
        &labels,
        &transitions,
        system.edge_constraints(),
        &new_map,
    );
    let inverted = inverted_tets(mesh, cut, &new_map);
    let validity = crate::label_validity::check(mesh, &graph, &labels, &patches);
    times.alignment = start.elapsed().as_secs_f64();
    // The system is not kept: its factor is stage II's largest allocation,
    // and a trial or a fallback attempt after this needs memory of its own
    // (quantization factors the system again for its variables).
    Ok(HardAlignResult {
        labels,
        transitions,
        rounded,
        map: new_map,
        quaternions: resolved.map(|(q, _)| q),
        reduced_variables: system.variables().len(),
        free_coordinates: system.free_coordinates(),
        patches,
        cleanup,
        label_repair,
        realizability: None,
        violations,
        inverted_tets: inverted,
        validity,
        times,
        resolve_stats,
    })
}

/// The built-in stage II: Gregson-style clean-up, then the hard-aligned
/// Poisson map. Parameters: `cleanup` (`true` | `false`, default `true`).
pub struct GregsonPoisson;

/// The parameters of [`GregsonPoisson`].
pub const PARAMETERS: [ParamSpec; 5] = [
    ParamSpec::new(
        "cleanup",
        ParamType::Bool,
        "true",
        "clean up the stage I labels (Gregson et al.)",
    ),
    ParamSpec::new(
        "repair_labels",
        ParamType::Bool,
        "true",
        "repair labels that break the polycube conditions",
    ),
    ParamSpec::new(
        "resolve_field",
        ParamType::Bool,
        "true",
        "re-solve the field for the cleaned labels",
    ),
    ParamSpec::new(
        "trial_repair",
        ParamType::Bool,
        "true",
        "try the injectivity repair on the stage II map",
    ),
    ParamSpec::new(
        "fallback",
        ParamType::Choice(&["extrinsic", "none"]),
        "extrinsic",
        "labels to fall back on when stage II's are not realizable",
    ),
];

impl Stage for GregsonPoisson {
    fn info(&self) -> StageInfo {
        StageInfo::builtin(
            StageKind::HardAlign,
            "gregson-poisson",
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
        check_params(self, params)?;
        let options = HardAlignOptions {
            cleanup: params.bool("cleanup", true)?,
            repair_labels: params.bool("repair_labels", true)?,
            trial_repair: params.bool("trial_repair", true)?,
            fallback_extrinsic: match params.0.get("fallback").map(String::as_str) {
                None | Some("extrinsic") => true,
                Some("none") => false,
                Some(other) => {
                    return Err(StageError::invalid_parameter(format!(
                        "stage hard_align: fallback = {other:?}; it takes extrinsic or none"
                    )));
                }
            },
            resolve_field: params.bool("resolve_field", true)?,
            ..Default::default()
        };
        ctx.progress(
            Some(0.0),
            "rounding transitions, cleaning labels up, aligning",
        );
        let result = hard_align(state, &options, &|| ctx.check_cancelled())?;
        ctx.progress(Some(1.0), "hard alignment done");
        let mut next = state.clone();
        next.report.insert("alignment".into(), result.report());
        next.labels = Some(result.labels.iter().map(|&l| Some(l)).collect());
        next.transitions = Some(result.transitions);
        next.map = Some(result.map);
        next.map_stage = Some(StageKind::HardAlign);
        if let Some(q) = result.quaternions {
            next.quaternions = Some(q);
        }
        Ok(next)
    }
}
