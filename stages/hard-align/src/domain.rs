//! The polycube domain: the cut-open mesh under f, with the labels of its
//! boundary facets, ready for the `polycube_mesh::io` writers.

use polycube_mesh::io::{Cells, DataArray, Facets, MeshOutput};
use polycube_pipeline::{Axis, PipelineState, StageError};

/// Facet label of a cut facet's side in [`DomainMesh::facet_labels`]; boundary
/// facets carry their axis index 0..6 (+x, -x, +y, -y, +z, -z).
pub const CUT_SIDE_LABEL: i64 = 6;

/// The integer code of a boundary facet's label in written meshes: its axis
/// index 0..6 (+x, -x, +y, -y, +z, -z), -1 when unset.
pub fn label_code(label: Option<Axis>) -> i64 {
    label.map_or(-1, |a| a.index() as i64)
}

/// The cut-open mesh under the map, chart vertices as vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct DomainMesh {
    /// f at every chart vertex.
    pub positions: Vec<[f64; 3]>,
    /// Tets in chart vertices, in the mesh's tet order.
    pub tets: Vec<[usize; 4]>,
    /// Boundary facets (outward) then both sides of every cut facet, in chart vertices.
    pub facets: Vec<[usize; 3]>,
    /// Per facet: the axis index of a boundary facet, [`CUT_SIDE_LABEL`] for a cut side.
    pub facet_labels: Vec<i64>,
}

impl DomainMesh {
    /// The mesh as writer input, with the facet labels as the `label` array.
    pub fn output(&self) -> MeshOutput<'_> {
        let mut out = MeshOutput::new(&self.positions, Cells::Tets(&self.tets));
        out.facets = Facets::Triangles(&self.facets);
        out.facet_data
            .push(DataArray::int("label", self.facet_labels.clone()));
        out
    }
}

/// The domain of `state`'s current map: needs the cut, the labels and a map.
pub fn domain_mesh(state: &PipelineState) -> Result<DomainMesh, StageError> {
    let mesh = state.mesh.mesh();
    let conn = mesh.conn();
    let (Some(cut), Some(map)) = (state.cut.as_ref(), state.map.as_ref()) else {
        return Err(StageError::precondition(
            "the polycube domain needs a cut and a map: run the stages up to HardAlign",
        ));
    };
    let chart = &cut.chart;
    if map.len() != chart.vertex_count() {
        return Err(StageError::precondition(format!(
            "the map has {} positions for {} chart vertices",
            map.len(),
            chart.vertex_count()
        )));
    }
    let corner = |t: usize, v: usize| chart.corner(mesh.tets(), t, v);
    let mut facets = Vec::new();
    let mut facet_labels = Vec::new();
    for (b, facet) in conn.boundary.iter().enumerate() {
        facets.push(facet.vertices.map(|v| corner(facet.tet, v)));
        let label = state
            .labels
            .as_ref()
            .and_then(|l| l.get(b).copied().flatten());
        facet_labels.push(label_code(label));
    }
    for &f in &cut.cut_facets {
        for t in conn.facet_tets[f] {
            let k = (0..4)
                .find(|&k| conn.tet_facets[t][k] == f)
                .expect("facet of its tet");
            let face = polycube_mesh::geometry::TET_FACES[k];
            facets.push(face.map(|l| chart.tet_vertices[t][l]));
            facet_labels.push(CUT_SIDE_LABEL);
        }
    }
    Ok(DomainMesh {
        positions: map.iter().map(|p| [p.x, p.y, p.z]).collect(),
        tets: chart.tet_vertices.clone(),
        facets,
        facet_labels,
    })
}
