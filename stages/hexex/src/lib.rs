//! Hex extraction after Lyon et al. 2016 (HexEx) specialized to polycube
//! maps, and the hex quality report (Sec. 8, issue 6 items 3 and 4).
//!
//! The map f (one position per chart vertex, quantized so the hex grid is Z^3)
//! is read per tet in its own chart ([`tet_charts`]). Integer grid points are
//! found per tet and identified through mesh adjacency and the cut
//! transitions ([`grid_points`]); every unit cube whose centre lies in a tet
//! becomes a hex whose corners are reached by walking through adjacency
//! ([`hex_cells`]). [`quality_report`] measures the result: Verdict scaled
//! Jacobian, shape and stretch, the closed-manifold checks of
//! [`hex_boundary`], the Hausdorff distance of [`hausdorff`] and the volume
//! ratio; [`histogram_svg`] draws the measures like the paper's Fig. 13 and
//! [`write_hex`] writes Medit and VTK files with per-hex quality arrays;
//! [`boundary_patches`] tags each boundary face with the polycube patch,
//! label and input facet reference under it (`HexMesh::boundary`).
//! [`ExtractHex`] is the built-in `extract_hex` stage.

pub mod boundary_patches;
pub mod grid_points;
pub mod hausdorff;
pub mod hex_boundary;
pub mod hex_cells;
pub mod histogram;
pub mod quality_report;
pub mod stage;
pub mod tet_charts;
pub mod write;

pub use grid_points::{DEFAULT_TOLERANCE, GridPoints, find_grid_points};
pub use hex_boundary::{HexBoundary, hex_boundary};
pub use hex_cells::{HexCells, extract_cells};
pub use histogram::{
    histogram_json, histogram_svg, histogram_svg_of_counts, histogram_svg_of_section,
};
pub use quality_report::{
    HexQuality, QualityReport, Summary, bounding_box_diagonal, hex_quality, hex_volume,
    quality_report, relative_hausdorff,
};
pub use stage::{
    ExtractHex, ExtractOptions, Extraction, boundary_patches_json, extract_and_report, extract_hex,
    hex_report, hex_section,
};
pub use tet_charts::{GridMap, TetCharts, TetState};
pub use write::{hex_cell_data, write_hex};
