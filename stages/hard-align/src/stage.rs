//! The built-in `hard_align` stage: transitions (Sec. 7.3), clean-up (Sec. 6)
//! and the hard-aligned Poisson map (Sec. 6.1), in that order.

use std::time::Instant;

use polycube_mesh::Vec3;
use polycube_pipeline::{
    Axis, Origin, Params, PipelineState, RunContext, Stage, StageError, StageInfo, StageKind,
    Transition,
};

use polycube_soft_align::successive_rounding::{
    FieldSolver, RoundingParams, SolveStats, Workspace, solve_for_labels,
};

use crate::cleanup::{CleanupReport, clean_up};
use crate::hard_alignment::{AlignmentInput, AlignmentSystem};
use crate::patches::{Patches, find_patches};
use crate::seams::BoundaryGraph;
use crate::transitions::{RoundedTransitions, round_transitions};
use crate::validation::{Violations, inverted_tets, violations};

/// Options of [`hard_align`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HardAlignOptions {
    /// Run the label clean-up before aligning.
    pub cleanup: bool,
    /// Re-solve the field and map (stage I's solve: omega 10, the scalar
    /// eigensolver warm-started from the current field, relative residual
    /// 1e-6, at most 200 iterations) when the clean-up changed labels, so R
    /// fits the final labels.
    pub resolve_field: bool,
}

impl Default for HardAlignOptions {
    fn default() -> Self {
        HardAlignOptions {
            cleanup: true,
            resolve_field: true,
        }
    }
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
    /// Seconds spent in transitions, clean-up (with the field re-solve) and alignment.
    pub seconds: [f64; 3],
    /// Of the clean-up's seconds, those spent re-solving the field and map.
    pub resolve_seconds: f64,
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
            "time_s": {
                "transitions": self.seconds[0],
                "cleanup": self.seconds[1],
                "alignment": self.seconds[2],
                "field_resolve": self.resolve_seconds,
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

    let start = Instant::now();
    let mut rounded = round_transitions(mesh, cut, quaternions)?;
    let mut graph = BoundaryGraph::build(mesh, Some(cut), &rounded.rotations)?;
    let mut t_transitions = start.elapsed().as_secs_f64();
    let t_transitions_before = t_transitions;
    cancelled()?;

    let start = Instant::now();
    let mut cleanup = CleanupReport::default();
    let (mut quaternions, mut map) = (quaternions, map);
    let resolved;
    let mut resolve_seconds = 0.0;
    if options.cleanup {
        let (cleaned, report) = clean_up(mesh, cut, &graph, &rounded.rotations, &labels, map);
        labels = cleaned;
        cleanup = report;
    }
    if options.resolve_field && cleanup.relabeled_facets > 0 {
        let t = Instant::now();
        let ws = Workspace::new(&state.mesh, Some(cut))?;
        // Warm-started from stage I's field, which the few relabelled facets
        // barely move, the preconditioned eigensolver needs few iterations.
        // R only enters the Poisson energy, so a relative residual of 1e-6 is ample.
        let resolve_params = RoundingParams {
            solver: FieldSolver::Multigrid,
            tolerance: 1e-6,
            max_solver_iterations: 200,
            ..Default::default()
        };
        let optional: Vec<Option<Axis>> = labels.iter().map(|&l| Some(l)).collect();
        let mut stats = SolveStats::default();
        let (solution, new_map) = solve_for_labels(
            &ws,
            &optional,
            Some(quaternions),
            &resolve_params,
            &mut stats,
            cancelled,
        )?;
        resolved = Some((solution.quaternions, new_map));
        let (q, m) = resolved.as_ref().expect("just set");
        (quaternions, map) = (q.as_slice(), m.as_slice());
        resolve_seconds = t.elapsed().as_secs_f64();
        let t = Instant::now();
        rounded = round_transitions(mesh, cut, quaternions)?;
        graph = BoundaryGraph::build(mesh, Some(cut), &rounded.rotations)?;
        t_transitions += t.elapsed().as_secs_f64();
    } else {
        resolved = None;
    }
    let patches = find_patches(mesh, cut, &graph, &rounded.rotations, &labels);
    let t_cleanup = start.elapsed().as_secs_f64();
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
    let t_alignment = start.elapsed().as_secs_f64();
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
        seconds: [
            t_transitions,
            t_cleanup - (t_transitions - t_transitions_before),
            t_alignment,
        ],
        resolve_seconds,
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
