//! The pipeline state: everything a stage reads and writes. The protobuf
//! messages and the plugin ABI carry exactly this.

use std::collections::BTreeMap;
use std::sync::Arc;

use serde_json::Value;

use polycube_mesh::{HexMesh, PreparedMesh, SurfaceMesh, Vec3};

use crate::axis::Axis;
use crate::cube_rotation::CubeRotation;
use crate::error::{Precondition, StageError};
use crate::stage::StageKind;

/// The cut of Sec. 7.1 that opens the solid into one simply-connected chart.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Cut {
    /// Cut facets (indices into the mesh's facets), ascending.
    pub cut_facets: Vec<usize>,
    /// For each cut facet, its two tets `[from, to]`: the transition of its
    /// patch maps the chart on the `from` side to the `to` side. Sides are
    /// oriented coherently over each patch.
    pub sides: Vec<[usize; 2]>,
    /// For each cut facet, its cut patch.
    pub patch_of: Vec<usize>,
    /// Number of cut patches.
    pub patch_count: usize,
    /// Interior edges incident to at least one cut facet, ascending.
    pub cut_edges: Vec<usize>,
    /// Cut edges incident to more than two cut facets, ascending.
    pub complex_edges: Vec<usize>,
    /// The cut-open vertex indexing: chart vertex of each tet corner.
    pub chart: Chart,
}

impl Cut {
    /// Per mesh facet: its index in `cut_facets`, or `None` when not cut.
    pub fn cut_index_of_facets(&self, facet_count: usize) -> Vec<Option<usize>> {
        let mut index = vec![None; facet_count];
        for (i, &f) in self.cut_facets.iter().enumerate() {
            index[f] = Some(i);
        }
        index
    }
}

/// The cut-open mesh: tet corners glued across every facet that is not cut.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Chart {
    /// Chart vertex of each tet corner, parallel to the mesh's tets.
    pub tet_vertices: Vec<[usize; 4]>,
    /// Mesh vertex of each chart vertex.
    pub vertex_origin: Vec<usize>,
}

impl Chart {
    /// The chart vertex at mesh vertex `v` of tet `t`, with `tets` the
    /// mesh's tets; `None` when `t` does not hold `v`.
    pub fn try_corner(&self, tets: &[[usize; 4]], t: usize, v: usize) -> Option<usize> {
        let k = tets[t].iter().position(|&x| x == v)?;
        Some(self.tet_vertices[t][k])
    }

    /// [`Chart::try_corner`] for a vertex known to be one of the tet's.
    ///
    /// # Panics
    /// When tet `t` does not hold `v`.
    pub fn corner(&self, tets: &[[usize; 4]], t: usize, v: usize) -> usize {
        self.try_corner(tets, t, v).expect("vertex of its tet")
    }

    /// Number of chart vertices.
    pub fn vertex_count(&self) -> usize {
        self.vertex_origin.len()
    }

    /// Sum of the signed volumes of the chart's tets under `map` (one
    /// position per chart vertex): the volume of the domain when no tet is
    /// inverted.
    pub fn mapped_volume(&self, map: &[Vec3]) -> f64 {
        self.tet_vertices
            .iter()
            .map(|c| {
                polycube_mesh::geometry::signed_volume(
                    &map[c[0]], &map[c[1]], &map[c[2]], &map[c[3]],
                )
            })
            .sum()
    }

    /// The identity map: each chart vertex at the position of its mesh vertex.
    pub fn identity_map(&self, positions: &[Vec3]) -> Vec<Vec3> {
        self.vertex_origin.iter().map(|&v| positions[v]).collect()
    }
}

/// A grid-preserving transition across a cut patch: x -> rotation x + translation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// One of the 24 chiral cube rotations.
    pub rotation: CubeRotation,
    /// The translation, integral after quantization.
    pub translation: Vec3,
}

/// Where the rounding of stage I stands, so a step can resume it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RoundingProgress {
    /// Iterations run so far.
    pub iterations: usize,
    /// How often each boundary facet's label has changed since it was fixed.
    pub label_changes: Vec<u32>,
    /// True once every boundary facet is labelled.
    pub complete: bool,
}

/// The state of one mesh in the pipeline. Each stage takes a state and
/// returns the next; a failed stage returns nothing, so the state it was given
/// stands unchanged.
#[derive(Debug, Clone)]
pub struct PipelineState {
    /// The input surface, when the file was one (STL, OBJ, PLY, OFF); never changes.
    pub surface: Option<Arc<SurfaceMesh>>,
    /// The tet mesh, validated and split: the input itself, or what
    /// `tetrahedralize` made of the surface (the empty placeholder
    /// [`PreparedMesh::empty`] until then). Only `tetrahedralize` changes it.
    pub mesh: Arc<PreparedMesh>,
    /// The cut and the cut-open vertex indexing.
    pub cut: Option<Arc<Cut>>,
    /// One quaternion (w, x, y, z) per tet, for the rotation field R.
    pub quaternions: Option<Vec<[f64; 4]>>,
    /// The axis label of each boundary facet (`None`: not yet fixed).
    pub labels: Option<Vec<Option<Axis>>>,
    /// Progress of successive rounding.
    pub rounding: Option<RoundingProgress>,
    /// One transition per cut patch.
    pub transitions: Option<Vec<Transition>>,
    /// The map f: one position per chart vertex.
    pub map: Option<Vec<Vec3>>,
    /// The stage that last wrote `map`.
    pub map_stage: Option<StageKind>,
    /// The hex mesh: the one `improve_hex` made once it has run, else the extracted one.
    pub hex: Option<Arc<HexMesh>>,
    /// The mesh `extract_hex` produced, kept by `run_stage` when `improve_hex`
    /// replaces `hex`, so running `improve_hex` again starts from it.
    pub raw_hex: Option<Arc<HexMesh>>,
    /// The stages run so far, in order, with the implementation used.
    pub history: Vec<(StageKind, String)>,
    /// Report sections by name ("model", "cut", "labeling", ...), each a JSON object.
    pub report: BTreeMap<String, Value>,
}

impl PipelineState {
    /// A fresh state for a loaded mesh, with its `model` report section.
    pub fn new(mesh: Arc<PreparedMesh>) -> Self {
        let mut state = PipelineState {
            surface: None,
            mesh,
            cut: None,
            quaternions: None,
            labels: None,
            rounding: None,
            transitions: None,
            map: None,
            map_stage: None,
            hex: None,
            raw_hex: None,
            history: Vec::new(),
            report: BTreeMap::new(),
        };
        state
            .report
            .insert("model".into(), model_report(&state.mesh));
        state
    }

    /// A fresh state for a loaded surface, with its `model` report section;
    /// `tetrahedralize` fills it with tets.
    pub fn new_surface(surface: Arc<SurfaceMesh>) -> Self {
        let mut state = PipelineState::new(Arc::new(PreparedMesh::empty(&surface.name)));
        state
            .report
            .insert("model".into(), surface_report(&surface));
        state.surface = Some(surface);
        state
    }

    /// The extrinsic starting point of stage II, for benchmarks and tests:
    /// after `cut`, every boundary facet labeled by the world axis closest to
    /// its normal, an identity field and the identity map.
    pub fn closest_axis_labeled(mesh: Arc<PreparedMesh>, cut: Cut) -> Self {
        let mut state = PipelineState::new(mesh);
        let m = state.mesh.mesh();
        state.map = Some(cut.chart.identity_map(m.positions()));
        state.quaternions = Some(vec![[1.0, 0.0, 0.0, 0.0]; m.tet_count()]);
        state.labels = Some(
            m.conn()
                .boundary
                .iter()
                .map(|b| Some(Axis::closest(&b.normal)))
                .collect(),
        );
        state.cut = Some(Arc::new(cut));
        state
    }

    /// Whether `kind` has run (and not been invalidated by re-running an earlier stage).
    pub fn has_run(&self, kind: StageKind) -> bool {
        self.history.iter().any(|(k, _)| *k == kind)
    }

    /// Drops everything stages after `kind` produced, before `kind` runs again.
    pub fn invalidate_from(&mut self, kind: StageKind) {
        use StageKind::*;
        self.history.retain(|(k, _)| *k < kind);
        if kind <= Tetrahedralize
            && let Some(surface) = &self.surface
        {
            self.mesh = Arc::new(PreparedMesh::empty(&surface.name));
            self.report.insert("model".into(), surface_report(surface));
        }
        if kind <= Cut {
            self.cut = None;
        }
        if kind <= QuaternionField {
            self.quaternions = None;
            self.labels = None;
            self.rounding = None;
        }
        if kind <= HardAlign {
            self.transitions = None;
        }
        if self.map_stage.is_some_and(|s| s >= kind) {
            self.map = None;
            self.map_stage = None;
        }
        if kind <= ExtractHex {
            self.hex = None;
            self.raw_hex = None;
        } else if kind <= ImproveHex
            && let Some(raw) = self.raw_hex.take()
        {
            self.hex = Some(raw);
        }
        for section in kind.report_sections_from() {
            self.report.remove(*section);
        }
        // `hex` describes the mesh in `hex`: the extracted one again.
        if kind == ImproveHex
            && let Some(extraction) = self.report.get("extraction").cloned()
        {
            self.report.insert("hex".into(), extraction);
        }
        if let Some(timings) = self
            .report
            .get_mut("timings_s")
            .and_then(|t| t.as_object_mut())
        {
            for later in StageKind::ALL.into_iter().filter(|k| *k > kind) {
                let key = crate::runner::timing_key(later);
                if key != crate::runner::timing_key(kind) {
                    timings.remove(key);
                }
            }
        }
    }

    /// The number of boundary facets.
    pub fn boundary_facet_count(&self) -> usize {
        self.mesh.mesh().conn().boundary.len()
    }

    /// The cut, which `stage` reads, or a precondition error saying what to run.
    pub fn require_cut(&self, stage: StageKind) -> Result<&Cut, StageError> {
        self.cut.as_deref().ok_or_else(|| missing(stage, "a cut"))
    }

    /// The rotation field, which `stage` reads.
    pub fn require_quaternions(&self, stage: StageKind) -> Result<&[[f64; 4]], StageError> {
        self.quaternions
            .as_deref()
            .ok_or_else(|| missing(stage, "a rotation field"))
    }

    /// The map, which `stage` reads; `what` names it in the error ("a
    /// stage I map", "a quantized map").
    pub fn require_map(&self, stage: StageKind, what: &'static str) -> Result<&[Vec3], StageError> {
        self.map.as_deref().ok_or_else(|| missing(stage, what))
    }

    /// The labels (one per boundary facet, some maybe unset), which `stage` reads.
    pub fn require_labels(&self, stage: StageKind) -> Result<&[Option<Axis>], StageError> {
        self.labels
            .as_deref()
            .ok_or_else(|| missing(stage, "labels"))
    }

    /// The transitions of `cut`'s patches, which `stage` reads: none needed
    /// when the cut has no patches.
    pub fn require_transitions(
        &self,
        stage: StageKind,
        cut: &Cut,
    ) -> Result<&[Transition], StageError> {
        match self.transitions.as_deref() {
            Some(t) => Ok(t),
            None if cut.patch_count == 0 => Ok(&[]),
            None => Err(missing(stage, "the transitions of the cut patches")),
        }
    }
}

/// `stage` lacks `what`: run the stage it needs first.
fn missing(stage: StageKind, what: &'static str) -> StageError {
    StageError::Precondition(Precondition::Missing {
        stage: stage.name(),
        what,
        run: stage
            .requires()
            .map_or("the stages before it", StageKind::rpc_name),
    })
}

/// The `model` section of a surface input before it is tetrahedralized.
pub fn surface_report(surface: &SurfaceMesh) -> Value {
    serde_json::json!({
        "name": surface.name,
        "input": "surface",
        "surface_vertices": surface.positions.len(),
        "surface_triangles": surface.triangles.len(),
        "surface_shells": surface.shells,
        "volume": surface.volume(),
        "area": surface.area(),
        "warnings": surface.warnings,
    })
}

/// The `model` section of the report.
pub fn model_report(mesh: &PreparedMesh) -> Value {
    let t = &mesh.topology;
    serde_json::json!({
        "name": mesh.name,
        "vertices": mesh.input_vertices,
        "tets": mesh.input_tets,
        "tets_after_split": mesh.mesh().tet_count(),
        "boundary_facets": mesh.mesh().conn().boundary.len(),
        "genus": t.genus(),
        "components": t.components(),
        "boundary_components": t.boundary_components.len(),
        "voids": t.voids(),
        "split_tets": mesh.split.split_tets,
        "split_edges": mesh.split.split_edges,
        "split_facets": mesh.split.split_facets,
        "volume": mesh.mesh().volume(),
        "warnings": mesh.warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use polycube_mesh::RawMesh;

    /// The unit cube with a trivial chart: every mesh vertex its own chart vertex.
    fn cube_with_trivial_cut() -> (Arc<PreparedMesh>, Cut) {
        let mesh = Arc::new(PreparedMesh::prepare(&RawMesh::unit_cube()).unwrap());
        let m = mesh.mesh();
        let cut = Cut {
            chart: Chart {
                tet_vertices: m.tets().to_vec(),
                vertex_origin: (0..m.positions().len()).collect(),
            },
            ..Cut::default()
        };
        (mesh, cut)
    }

    #[test]
    fn the_identity_map_keeps_positions_and_volume() {
        let (mesh, cut) = cube_with_trivial_cut();
        let map = cut.chart.identity_map(mesh.mesh().positions());
        assert_eq!(map, mesh.mesh().positions());
        assert!((cut.chart.mapped_volume(&map) - 1.0).abs() < 1e-12);
        // Mirrored, every tet turns over: the volume changes sign.
        let mirrored: Vec<Vec3> = map.iter().map(|p| Vec3::new(-p.x, p.y, p.z)).collect();
        assert!((cut.chart.mapped_volume(&mirrored) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn closest_axis_labels_spread_the_cube_facets_evenly_over_the_six_axes() {
        let (mesh, cut) = cube_with_trivial_cut();
        let state = PipelineState::closest_axis_labeled(mesh, cut);
        let labels = state.labels.as_ref().unwrap();
        assert_eq!(labels.len(), state.boundary_facet_count());
        for axis in Axis::ALL {
            assert_eq!(
                labels.iter().filter(|l| **l == Some(axis)).count(),
                labels.len() / 6
            );
        }
        assert_eq!(
            state.map.as_ref().unwrap().len(),
            state.mesh.mesh().positions().len()
        );
        assert!(
            state
                .quaternions
                .as_ref()
                .unwrap()
                .iter()
                .all(|q| *q == [1.0, 0.0, 0.0, 0.0])
        );
    }
}
