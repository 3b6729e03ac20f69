//! Stage II's constrained Poisson problem (Sec. 6.1, 7.2: eq. 5, 7-9)
//! rebuilt from a pipeline state, so quantization (Sec. 8) can re-solve it
//! with variables fixed.
//!
//! The state keeps what stage II decided (cleaned labels, transition
//! rotations, the field) but not its factored system, so it is built again
//! here. Stage II's map is only needed to choose the coordinate of each
//! eq. 8 edge and the pinned vertex; when the state no longer holds it (a
//! second `Quantize` after the first replaced the map), the Poisson map of
//! the field (stage I's map for these labels) stands in for it.

use polycube_hard_align::patches::{Patches, find_patches};
use polycube_hard_align::seams::BoundaryGraph;
use polycube_hard_align::{AlignmentInput, AlignmentSystem};
use polycube_mesh::Vec3;
use polycube_pipeline::{Axis, CubeRotation, PipelineState, StageError, StageKind};
use polycube_soft_align::poisson_map::PoissonSystem;

/// Which map chose the eq. 8 coordinates and the pin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapSource {
    /// The state's map, written by stage II.
    HardAlign,
    /// The Poisson map of the state's field (the state's map came from elsewhere).
    FieldPoisson,
}

impl MapSource {
    /// Name for the report.
    pub fn name(self) -> &'static str {
        match self {
            MapSource::HardAlign => "hard_align",
            MapSource::FieldPoisson => "field_poisson",
        }
    }
}

/// The stage II problem of a state, eliminated and factored.
#[derive(Debug)]
pub struct AlignedProblem {
    /// The factored system with its reduced variables.
    pub system: AlignmentSystem,
    /// One label per boundary facet (all set).
    pub labels: Vec<Axis>,
    /// One rotation per cut patch.
    pub rotations: Vec<CubeRotation>,
    /// The patches of the labels.
    pub patches: Patches,
    /// The boundary facet graph for the rotations.
    pub graph: BoundaryGraph,
    /// The exact stage II solution: every unknown of the system.
    pub solution: Vec<f64>,
    /// Stage II's map at every chart vertex (model units).
    pub map: Vec<Vec3>,
    /// Which map chose the eq. 8 coordinates.
    pub map_source: MapSource,
}

/// Rebuilds the stage II problem of `state`, which must hold a cut, a label
/// for every boundary facet, a field, one transition per cut patch and a map.
pub fn rebuild(state: &PipelineState) -> Result<AlignedProblem, StageError> {
    let mesh = state.mesh.mesh();
    let stage = StageKind::Quantize;
    let cut = state.require_cut(stage)?;
    let quaternions = state.require_quaternions(stage)?;
    let raw = state.require_labels(stage)?;
    if raw.len() != state.boundary_facet_count() {
        return Err(StageError::precondition(format!(
            "{} labels for {} boundary facets",
            raw.len(),
            state.boundary_facet_count()
        )));
    }
    let labels: Vec<Axis> = raw
        .iter()
        .enumerate()
        .map(|(b, l)| {
            l.ok_or_else(|| StageError::precondition(format!("boundary facet {b} has no label")))
        })
        .collect::<Result<_, _>>()?;
    let rotations: Vec<CubeRotation> = state
        .require_transitions(stage, cut)?
        .iter()
        .map(|t| t.rotation)
        .collect();
    if rotations.len() != cut.patch_count {
        return Err(StageError::precondition(format!(
            "{} transitions for {} cut patches",
            rotations.len(),
            cut.patch_count
        )));
    }
    let nc = cut.chart.vertex_count();
    let (map_in, map_source) = match state.map.as_deref() {
        Some(m) if m.len() == nc && state.map_stage == Some(StageKind::HardAlign) => {
            (m.to_vec(), MapSource::HardAlign)
        }
        _ => (
            PoissonSystem::new(mesh, &cut.chart)?.solve(quaternions),
            MapSource::FieldPoisson,
        ),
    };
    let graph = BoundaryGraph::build(mesh, Some(cut), &rotations)?;
    let patches = find_patches(mesh, cut, &graph, &rotations, &labels);
    let input = AlignmentInput {
        mesh,
        cut,
        labels: &labels,
        patch_of: &patches.patch_of,
        patch_count: patches.count(),
        rotations: &rotations,
        quaternions,
        map: &map_in,
        graph: &graph,
    };
    let mut system = AlignmentSystem::build(&input)?;
    let stage2 = system.solve(&[])?;
    let map = system.map(&stage2);
    if map.iter().any(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(StageError::Failed(
            "the stage II solve gave a non-finite map".into(),
        ));
    }
    Ok(AlignedProblem {
        system,
        labels,
        rotations,
        patches,
        graph,
        solution: stage2.values,
        map,
        map_source,
    })
}

/// Sum of signed tet volumes of `map` over the chart (model units cubed).
pub fn domain_volume(state: &PipelineState, map: &[Vec3]) -> f64 {
    let Some(cut) = state.cut.as_deref() else {
        return 0.0;
    };
    cut.chart.mapped_volume(map)
}
