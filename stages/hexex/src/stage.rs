//! The built-in `extract_hex` stage: grid points, hexes, then the quality
//! report, after Lyon et al. 2016 specialized to polycube maps (Sec. 8).

use std::sync::Arc;
use std::time::Instant;

use polycube_mesh::hex_mesh::{BoundaryFace, NO_PATCH};
use polycube_mesh::{HexMesh, TetMesh, Vec3};
use polycube_pipeline::labeling::state_label_structure;
use polycube_pipeline::{
    Cut, ParamSpec, ParamType, Params, PipelineState, RunContext, Stage, StageError, StageInfo,
    StageKind, Transition, check_params,
};
use serde_json::{Value, json};

use crate::boundary_patches::{input_facets_under_faces, tag_faces};
use crate::grid_points::{DEFAULT_TOLERANCE, GridPoints, find_grid_points};
use crate::hex_cells::{HexCells, extract_cells};
use crate::histogram::histogram_json;
use crate::quality_report::{QualityReport, quality_report};
use crate::tet_charts::TetCharts;

/// Default bound on the hex count: beyond it the map's scale is a mistake
/// (tens of gigabytes of output), so the stage refuses before working.
pub const DEFAULT_MAX_HEXES: usize = 20_000_000;

/// Options of [`extract_hex`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtractOptions {
    /// Point-in-tet tolerance in grid units ([`DEFAULT_TOLERANCE`]).
    pub tolerance: f64,
    /// Refuse maps whose domain volume promises more hexes than this.
    pub max_hexes: usize,
}

impl Default for ExtractOptions {
    fn default() -> Self {
        ExtractOptions {
            tolerance: DEFAULT_TOLERANCE,
            max_hexes: DEFAULT_MAX_HEXES,
        }
    }
}

/// What extraction produced and how it went.
#[derive(Debug, Clone)]
pub struct Extraction {
    /// The hexes and their counts.
    pub cells: HexCells,
    /// Identified grid points found (before dropping those no hex uses).
    pub grid_points: usize,
    /// (tet, point) sightings of grid points.
    pub grid_entries: usize,
    /// Facet points the neighbour did not see.
    pub unmatched_facet_points: usize,
    /// Tets skipped as degenerate in the map.
    pub degenerate_tets: usize,
    /// Tets inverted in the map.
    pub inverted_tets: usize,
    /// Domain volume: the hex count a perfect map gives.
    pub domain_volume: f64,
    /// Largest |f_to - transition(f_from)| on cut facets.
    pub cut_mismatch: f64,
    /// Largest distance of a transition translation from an integer.
    pub translation_rounding: f64,
    /// Seconds in charts, grid points and cells.
    pub seconds: [f64; 3],
    /// The tolerance used.
    pub tolerance: f64,
    /// Per boundary face of the hex mesh ([`HexMesh::boundary_faces`]
    /// order), the input boundary facet under it (`NONE` where unknown).
    pub facets_under_faces: Vec<usize>,
}

impl Extraction {
    /// The extraction counts, for the `extraction` (and `hex`) report section.
    pub fn to_json(&self) -> Value {
        let c = &self.cells;
        json!({
            "tolerance": self.tolerance,
            "domain_volume": self.domain_volume,
            "grid_points": self.grid_points,
            "grid_point_sightings": self.grid_entries,
            "vertices": c.hex.positions.len(),
            "unresolved_points": self.unmatched_facet_points,
            "unresolved_cubes": c.unresolved_total(),
            "unresolved_cubes_by_reason": {
                "left_domain": c.unresolved_cubes[0],
                "stuck": c.unresolved_cubes[1],
                "walk_too_long": c.unresolved_cubes[2],
            },
            "collapsed_cubes": c.collapsed_cubes,
            "cube_centre_sightings": c.centre_sightings,
            "cubes": c.cubes,
            "duplicate_cubes": c.duplicate_cubes,
            "cube_centres_in_inverted_tets": c.centres_in_inverted_tets,
            "degenerate_tets": self.degenerate_tets,
            "inverted_tets": self.inverted_tets,
            "longest_walk": c.longest_walk,
            "cut_mismatch": self.cut_mismatch,
            "translation_rounding": self.translation_rounding,
        })
    }
}

/// Extracts the hex mesh of `map` (one position per chart vertex of `cut`,
/// the grid being Z^3) with one transition per cut patch. `cancelled` is
/// polled between units of work.
pub fn extract_hex(
    mesh: &TetMesh,
    cut: &Cut,
    transitions: &[Transition],
    map: &[Vec3],
    options: &ExtractOptions,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Extraction, StageError> {
    if !(options.tolerance > 0.0 && options.tolerance < 0.1) {
        return Err(StageError::out_of_range(
            "tolerance",
            options.tolerance,
            "must lie in (0, 0.1) grid units",
        ));
    }
    let start = Instant::now();
    let charts = TetCharts::build(mesh, cut, transitions, map, options.tolerance)?;
    let domain_volume: f64 = charts
        .corners
        .iter()
        .map(|u| (u[1] - u[0]).cross(&(u[2] - u[0])).dot(&(u[3] - u[0])) / 6.0)
        .sum();
    if domain_volume > options.max_hexes as f64 {
        return Err(StageError::Failed(format!(
            "the map's domain has volume {domain_volume:.3e}, about as many hexes, more than max_hexes = {}: \
             quantize at a coarser scale or raise max_hexes",
            options.max_hexes
        )));
    }
    let t_charts = start.elapsed().as_secs_f64();
    cancelled()?;

    let start = Instant::now();
    let limit = 64 * options.max_hexes as u64 + 1_000_000;
    let points: GridPoints = find_grid_points(mesh, &charts, options.tolerance, limit, cancelled)?;
    let t_points = start.elapsed().as_secs_f64();

    let start = Instant::now();
    let cells = extract_cells(&charts, &points, options.tolerance, cancelled)?;
    cancelled()?;
    let facets_under_faces =
        input_facets_under_faces(&charts, &cells, mesh.conn(), options.tolerance);
    let t_cells = start.elapsed().as_secs_f64();
    Ok(Extraction {
        grid_points: points.vertex_count(),
        grid_entries: points.entries.len(),
        unmatched_facet_points: points.unmatched_facet_points,
        degenerate_tets: points.degenerate_tets,
        inverted_tets: points.inverted_tets,
        domain_volume,
        cut_mismatch: charts.cut_mismatch,
        translation_rounding: charts.translation_rounding,
        seconds: [t_charts, t_points, t_cells],
        tolerance: options.tolerance,
        facets_under_faces,
        cells,
    })
}

/// The `extraction` report section: the quality report, the extraction
/// counts, the histograms and the times.
pub fn hex_report(extraction: &Extraction, quality: &QualityReport, report_seconds: f64) -> Value {
    let mut section = quality.to_json();
    if let (Some(obj), Value::Object(counts)) = (section.as_object_mut(), extraction.to_json()) {
        obj.extend(counts);
        obj.insert("histogram".into(), histogram_json(&quality.quality));
        obj.insert(
            "time_s".into(),
            json!({
                "charts": extraction.seconds[0],
                "grid_points": extraction.seconds[1],
                "cells": extraction.seconds[2],
                "quality_report": report_seconds,
            }),
        );
    }
    section
}

/// The `boundary_patches` figures of a hex mesh's tagged boundary faces:
/// how many faces, how many of them name no patch, how many patches.
pub fn boundary_patches_json(faces: &[BoundaryFace]) -> Value {
    let patches: std::collections::BTreeSet<u32> = faces
        .iter()
        .map(|f| f.patch)
        .filter(|&p| p != NO_PATCH)
        .collect();
    json!({
        "faces": faces.len(),
        "untagged_faces": faces.iter().filter(|f| f.patch == NO_PATCH).count(),
        "patches": patches.len(),
    })
}

/// The `hex` section of `hex`, a mesh a later stage made from the extracted
/// one (improve_hex), measured by [`quality_report`] against `input` as
/// extraction measures its mesh. It has the keys of the `extraction`
/// section (when given): its counts of how the mesh was extracted are kept,
/// every figure of the mesh itself is recomputed. The quality report comes
/// with it, for figures drawn from it.
pub fn hex_section(
    hex: &HexMesh,
    input: &TetMesh,
    extraction: Option<&Value>,
) -> (Value, QualityReport) {
    let start = Instant::now();
    let quality = quality_report(hex, input);
    let seconds = start.elapsed().as_secs_f64();
    let mut section = match extraction {
        Some(Value::Object(e)) => e.clone(),
        _ => serde_json::Map::new(),
    };
    if let Value::Object(figures) = quality.to_json() {
        section.extend(figures);
    }
    section.insert("vertices".into(), json!(hex.positions.len()));
    section.insert("histogram".into(), histogram_json(&quality.quality));
    section.insert(
        "boundary_patches".into(),
        boundary_patches_json(&hex.boundary),
    );
    section.insert("time_s".into(), json!({"quality_report": seconds}));
    (Value::Object(section), quality)
}

/// Runs extraction and the report on a state; the new hex mesh and its
/// section (the report's `extraction` and, until improve_hex, `hex`).
pub fn extract_and_report(
    state: &PipelineState,
    options: &ExtractOptions,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<(HexMesh, Value), StageError> {
    let mesh = state.mesh.mesh();
    let stage = StageKind::ExtractHex;
    let cut = state.require_cut(stage)?;
    let map = state.require_map(stage, "a quantized map")?;
    let transitions: &[Transition] = state.require_transitions(stage, cut)?;
    let extraction = extract_hex(mesh, cut, transitions, map, options, cancelled)?;
    if extraction.cells.hex.hexes.is_empty() {
        return Err(StageError::Failed(format!(
            "no hex could be extracted (domain volume {:.3}, {} unresolved cubes, {} inverted and {} degenerate tets): \
             quantize at a finer scale or repair the map",
            extraction.domain_volume,
            extraction.cells.unresolved_total(),
            extraction.inverted_tets,
            extraction.degenerate_tets
        )));
    }
    cancelled()?;
    let start = Instant::now();
    let quality = quality_report(&extraction.cells.hex, mesh);
    let mut section = hex_report(&extraction, &quality, start.elapsed().as_secs_f64());
    let mut hex = extraction.cells.hex;
    let (patch_of, labels) = match (state_label_structure(state), &state.labels) {
        (Some(s), Some(l)) => (s.patch_of, l.clone()),
        _ => (Vec::new(), Vec::new()),
    };
    let (faces, _) = tag_faces(
        &hex,
        &extraction.facets_under_faces,
        &patch_of,
        &labels,
        &state.mesh.boundary_refs,
    );
    if let Some(obj) = section.as_object_mut() {
        obj.insert("boundary_patches".into(), boundary_patches_json(&faces));
    }
    hex.boundary = faces;
    Ok((hex, section))
}

/// The built-in `extract_hex` stage. Parameters: `tolerance` (grid units,
/// default 1e-6) and `max_hexes` (default 20 000 000).
pub struct ExtractHex;

/// The parameters of [`ExtractHex`].
pub const PARAMETERS: [ParamSpec; 2] = [
    ParamSpec::new(
        "tolerance",
        ParamType::Float,
        "1e-6",
        "point-in-tet tolerance in grid units",
    ),
    ParamSpec::new(
        "max_hexes",
        ParamType::Unsigned,
        "20000000",
        "refuse to extract more hexes than this",
    ),
];

impl Stage for ExtractHex {
    fn info(&self) -> StageInfo {
        StageInfo::builtin(
            StageKind::ExtractHex,
            "polycube-hexex",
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
        let options = ExtractOptions {
            tolerance: params.f64("tolerance", DEFAULT_TOLERANCE)?,
            max_hexes: params.usize("max_hexes", DEFAULT_MAX_HEXES)?,
        };
        ctx.progress(Some(0.0), "extracting hexes");
        let (hex, section) = extract_and_report(state, &options, &|| ctx.check_cancelled())?;
        ctx.progress(Some(1.0), format!("{} hexes extracted", hex.hexes.len()));
        let mut next = state.clone();
        next.hex = Some(Arc::new(hex));
        // `hex` describes the mesh as it stands (improve_hex replaces it);
        // `extraction` keeps the extracted mesh's figures for improve_hex's
        // side by side and the raw histogram.
        next.report.insert("extraction".into(), section.clone());
        next.report.insert("hex".into(), section);
        Ok(next)
    }
}
