//! The built-in `hard_align` stage: transitions (Sec. 7.3), clean-up (Sec. 6)
//! and the hard-aligned Poisson map (Sec. 6.1), in that order.

use std::time::Instant;

use polycube_mesh::Vec3;
use polycube_pipeline::{
    Axis, Origin, Params, PipelineState, RunContext, Stage, StageError, StageInfo, StageKind,
    Transition,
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
    /// The factored system, for quantization to re-solve.
    pub system: AlignmentSystem,
    /// The patches of the final labels.
    pub patches: Patches,
    /// What the clean-up changed.
    pub cleanup: CleanupReport,
    /// Constraint violations of the result.
    pub violations: Violations,
    /// Tets with det grad f <= 0.
    pub inverted_tets: usize,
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
            "patches": self.patches.count(),
            "corners": self.patches.corners.len(),
            "edges": self.patches.edge_count,
            "cleanup": self.cleanup.to_json(),
            "field_resolved": self.quaternions.is_some(),
            "transitions": {
                "implied_at_complex_edges": self.rounded.implied,
                "fit": self.rounded.fit,
                "rotations": self.transitions.iter().map(|t| t.rotation.index()).collect::<Vec<_>>(),
                "translations": self.transitions.iter().map(|t| [t.translation.x, t.translation.y, t.translation.z]).collect::<Vec<_>>(),
            },
            "reduced_variables": self.system.variables().len(),
            "free_coordinates": self.system.free_coordinates(),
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

/// Runs stage II on `state` (which must hold a cut, a complete labelling, a
/// field and a stage I map). `cancelled` is polled between the parts.
pub fn hard_align(
    state: &PipelineState,
    options: &HardAlignOptions,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<HardAlignResult, StageError> {
    let mesh = state.mesh.mesh();
    let need = |what: &str| {
        StageError::Precondition(format!(
            "stage hard_align needs {what}: run the stages before it"
        ))
    };
    let cut = state.cut.as_deref().ok_or_else(|| need("a cut"))?;
    let quaternions = state
        .quaternions
        .as_deref()
        .ok_or_else(|| need("a rotation field"))?;
    let map = state.map.as_deref().ok_or_else(|| need("a stage I map"))?;
    let raw = state.labels.as_deref().ok_or_else(|| need("labels"))?;
    let mut labels = Vec::with_capacity(raw.len());
    for (b, l) in raw.iter().enumerate() {
        labels.push(l.ok_or_else(|| {
            StageError::Precondition(format!(
                "boundary facet {b} has no label: run RunRounding to completion"
            ))
        })?);
    }
    if labels.len() != state.boundary_facet_count() {
        return Err(StageError::Precondition(format!(
            "{} labels for {} boundary facets",
            labels.len(),
            state.boundary_facet_count()
        )));
    }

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
    times.cleanup = start.elapsed().as_secs_f64();
    cancelled()?;

    let (mut quaternions, mut map) = (quaternions, map);
    let mut resolve_stats = None;
    let resolved = if options.resolve_field && cleanup.relabeled_facets > 0 {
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
    times.alignment = start.elapsed().as_secs_f64();
    Ok(HardAlignResult {
        labels,
        transitions,
        rounded,
        map: new_map,
        quaternions: resolved.map(|(q, _)| q),
        system,
        patches,
        cleanup,
        violations,
        inverted_tets: inverted,
        times,
        resolve_stats,
    })
}

/// The built-in stage II: Gregson-style clean-up, then the hard-aligned
/// Poisson map. Parameters: `cleanup` (`true` | `false`, default `true`).
pub struct GregsonPoisson;

impl Stage for GregsonPoisson {
    fn info(&self) -> StageInfo {
        StageInfo {
            kind: StageKind::HardAlign,
            name: "gregson-poisson".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            origin: Origin::Builtin,
        }
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        if let Some(unknown) = params
            .0
            .keys()
            .find(|k| !["cleanup", "resolve_field"].contains(&k.as_str()))
        {
            return Err(StageError::InvalidParameter(format!(
                "stage hard_align (gregson-poisson) has no parameter {unknown:?}; it takes cleanup=true|false and resolve_field=true|false"
            )));
        }
        let options = HardAlignOptions {
            cleanup: params.bool("cleanup", true)?,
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
