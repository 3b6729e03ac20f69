//! Sec. 7.1: cutting the solid into one simply-connected chart.
//!
//! [`compute_cut`] marks cut facets off a dual spanning tree, retracts
//! dangling ones, groups them into patches, builds the cut-open chart and
//! checks that every boundary surface of the chart is a sphere.
//! [`SpanningTreeCut`] is the built-in `cut` stage.

pub mod chart;
pub mod cut_patches;
pub mod spanning_tree_cut;

use std::sync::Arc;

use polycube_mesh::TetMesh;
use polycube_pipeline::{
    Cut, ParamSpec, Params, PipelineState, RunContext, Stage, StageError, StageInfo, StageKind,
    check_params,
};

pub use chart::{ChartSurface, chart_boundary_surfaces, cut_open_chart};
pub use cut_patches::{CutStructure, cut_structure};
pub use spanning_tree_cut::cut_facet_marks;

/// Cuts `mesh` (one connected solid) into one simply-connected chart.
///
/// Fails if the cut-open mesh is not simply connected, which would be a bug:
/// every boundary surface of the chart must have Euler characteristic 2 (a
/// solid without voids becomes a topological ball; voids stay voids).
pub fn compute_cut(mesh: &TetMesh) -> Result<Cut, StageError> {
    let is_cut = cut_facet_marks(mesh);
    let cut_facets: Vec<usize> = (0..is_cut.len()).filter(|&f| is_cut[f]).collect();
    let structure = cut_structure(mesh, &cut_facets).map_err(|e| {
        StageError::Failed(format!(
            "cut patch at facet {} is one-sided; transitions cannot be defined",
            e.facet
        ))
    })?;
    let chart = cut_open_chart(mesh, &is_cut);
    let surfaces = chart_boundary_surfaces(mesh, &is_cut, &chart);
    if let Some(bad) = surfaces.iter().find(|s| s.euler_characteristic != 2) {
        return Err(StageError::Failed(format!(
            "the cut-open mesh is not simply connected: a boundary surface of {} faces has Euler characteristic {}",
            bad.faces, bad.euler_characteristic
        )));
    }
    Ok(Cut {
        cut_facets,
        sides: structure.sides,
        patch_of: structure.patch_of,
        patch_count: structure.patch_count,
        cut_edges: structure.cut_edges,
        complex_edges: structure.complex_edges,
        chart,
    })
}

/// The `cut` report section.
pub fn cut_report(mesh: &TetMesh, cut: &Cut) -> serde_json::Value {
    let mut is_cut = vec![false; mesh.conn().facets.len()];
    for &f in &cut.cut_facets {
        is_cut[f] = true;
    }
    let surfaces = chart_boundary_surfaces(mesh, &is_cut, &cut.chart);
    serde_json::json!({
        "cut_facets": cut.cut_facets.len(),
        "cut_patches": cut.patch_count,
        "cut_edges": cut.cut_edges.len(),
        "complex_cut_edges": cut.complex_edges.len(),
        "chart_vertices": cut.chart.vertex_count(),
        "chart_boundary_surfaces": surfaces.len(),
        "chart_simply_connected": surfaces.iter().all(|s| s.euler_characteristic == 2),
    })
}

/// The built-in `cut` stage: [`compute_cut`].
pub struct SpanningTreeCut;

impl Stage for SpanningTreeCut {
    fn info(&self) -> StageInfo {
        StageInfo::builtin(StageKind::Cut, "spanning-tree", env!("CARGO_PKG_VERSION"))
    }

    /// None: the cut is determined by the mesh.
    fn parameters(&self) -> Option<&'static [ParamSpec]> {
        Some(&[])
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        check_params(self, params)?;
        let mesh = state.mesh.mesh();
        ctx.progress(Some(0.0), "cutting into one simply-connected chart");
        let cut = compute_cut(mesh)?;
        let mut next = state.clone();
        next.report.insert("cut".into(), cut_report(mesh, &cut));
        next.cut = Some(Arc::new(cut));
        Ok(next)
    }
}
