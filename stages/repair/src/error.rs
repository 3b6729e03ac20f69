//! Why the repair's inputs cannot be used: [`RepairError`]. The stage
//! reports each as a failure with the same message.

use crate::chart_gluing::GluingError;

/// Malformed or unusable input to the repair's building blocks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RepairError {
    /// The cut, chart and transitions do not glue.
    #[error("{0}")]
    Gluing(#[from] GluingError),
    /// The map does not have one position per chart vertex.
    #[error("the map has {positions} positions, the chart has {vertices} vertices")]
    MapLength {
        /// Positions given.
        positions: usize,
        /// Chart vertices.
        vertices: usize,
    },
    /// A map position is NaN or infinite.
    #[error("the map position of chart vertex {0} is not finite")]
    NotFinite(usize),
    /// The labels do not have one entry per boundary facet.
    #[error("{labels} labels for {facets} boundary facets")]
    LabelCount {
        /// Labels given.
        labels: usize,
        /// Boundary facets.
        facets: usize,
    },
    /// Copies of a chart vertex across the cut disagree with the transitions.
    #[error(
        "the map does not follow the transitions across the cut: copies differ by up to {0:.3e}"
    )]
    GluingMismatch(f64),
    /// A boundary facet has no label (`mesh_facet`: its facet in the mesh, when known).
    #[error("boundary facet {facet}{} has no label", .mesh_facet.map_or(String::new(), |f| format!(" (mesh facet {f})")))]
    Unlabelled {
        /// The boundary facet.
        facet: usize,
        /// Its mesh facet.
        mesh_facet: Option<usize>,
    },
    /// A boundary facet's vertex is not one of its tet's.
    #[error("boundary facet {facet} has vertex {vertex} that its tet {tet} does not contain")]
    VertexNotInTet {
        /// The boundary facet.
        facet: usize,
        /// The vertex.
        vertex: usize,
        /// The facet's tet.
        tet: usize,
    },
    /// A degenerate boundary facet.
    #[error("boundary facet {0} has no area")]
    NoArea(usize),
    /// A degenerate input tet.
    #[error("input tet {tet} has volume {volume:e}: it cannot serve as a reference")]
    DegenerateTet {
        /// The tet.
        tet: usize,
        /// Its signed volume.
        volume: f64,
    },
    /// The shape-volume weight outside [0, 1].
    #[error("lambda = {0} is outside [0, 1]")]
    Lambda(f64),
    /// The map turns the solid inside out (or flattens it).
    #[error(
        "the map's tets have total signed volume {0:e}: it is not an orientation-preserving map"
    )]
    NotOrientationPreserving(f64),
}
