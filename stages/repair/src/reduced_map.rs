//! The unknowns of the repair: the map f over the cut-open chart reduced to
//! the coordinates that may move. Copies across a cut follow their canonical
//! copy through the transitions (eq. 9, [`crate::chart_gluing`]), and every
//! boundary vertex keeps the coordinate its facets' labels fix (eq. 7): a
//! vertex on one patch slides in its plane, on a polycube edge along its
//! line, and a corner does not move. Fixed coordinates are not variables at
//! all, so they keep their value bit for bit.

use polycube_mesh::{TetMesh, Vec3};
use polycube_pipeline::{Axis, Cut, Transition};

use crate::chart_gluing::ChartGluing;
use crate::error::RepairError;

/// Copies may disagree with their transitions by this much, relative to the
/// extent of the map, before the map is refused: the stages before write
/// them from one solution, so they agree up to rounding.
pub const GLUING_TOLERANCE: f64 = 1e-7;

/// The map as free coordinates plus fixed ones.
#[derive(Debug, Clone)]
pub struct ReducedMap {
    /// Canonical copies and the transforms to every other copy.
    pub gluing: ChartGluing,
    /// Per glued group: the canonical position, fixed coordinates at their
    /// value, free ones at their input value.
    pub base: Vec<Vec3>,
    /// Per glued group and coordinate: whether a plane fixes it.
    pub fixed: Vec<[bool; 3]>,
    /// Variable `k` is coordinate `variables[k].1` of group `variables[k].0`.
    pub variables: Vec<(usize, usize)>,
}

impl ReducedMap {
    /// Reduces `map` (one position per chart vertex) under the gluing of
    /// `cut` by `transitions` and the plane constraints of `labels` (one per
    /// boundary facet of `mesh`). Errors name the malformed input.
    pub fn new(
        mesh: &TetMesh,
        cut: &Cut,
        transitions: &[Transition],
        labels: &[Option<Axis>],
        map: &[Vec3],
    ) -> Result<Self, RepairError> {
        let n = cut.chart.vertex_count();
        if map.len() != n {
            return Err(RepairError::MapLength {
                positions: map.len(),
                vertices: n,
            });
        }
        if let Some(c) = map.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(RepairError::NotFinite(c));
        }
        let boundary = &mesh.conn().boundary;
        if labels.len() != boundary.len() {
            return Err(RepairError::LabelCount {
                labels: labels.len(),
                facets: boundary.len(),
            });
        }
        let gluing = ChartGluing::build(mesh, cut, transitions)?;
        let extent = map.iter().fold(0.0f64, |m, p| m.max(p.amax()));
        let mismatch = gluing.max_mismatch(map);
        if mismatch > GLUING_TOLERANCE * (1.0 + extent) {
            return Err(RepairError::GluingMismatch(mismatch));
        }
        let mut base = gluing.canonical_positions(map);
        let mut fixed = vec![[false; 3]; gluing.group_count()];
        for (b, facet) in boundary.iter().enumerate() {
            let axis = labels[b].ok_or(RepairError::Unlabelled {
                facet: b,
                mesh_facet: Some(facet.facet),
            })?;
            for v in facet.vertices {
                let c = cut.chart.try_corner(mesh.tets(), facet.tet, v).ok_or(
                    RepairError::VertexNotInTet {
                        facet: b,
                        vertex: v,
                        tet: facet.tet,
                    },
                )?;
                let group = gluing.group_of[c];
                let source = gluing.coordinate_source(c, axis.dimension());
                if !fixed[group][source.source] {
                    // The first facet (in facet order) to fix a coordinate
                    // gives its value; the copies agree within the tolerance.
                    fixed[group][source.source] = true;
                    base[group][source.source] =
                        source.sign * (map[c][axis.dimension()] - source.offset);
                }
            }
        }
        let mut variables = Vec::new();
        for (group, f) in fixed.iter().enumerate() {
            for (coordinate, &is_fixed) in f.iter().enumerate() {
                if !is_fixed {
                    variables.push((group, coordinate));
                }
            }
        }
        Ok(ReducedMap {
            gluing,
            base,
            fixed,
            variables,
        })
    }

    /// The value coordinate `d` of chart vertex `c` is pinned to, if a
    /// plane pins it.
    pub fn pinned_value(&self, c: usize, d: usize) -> Option<f64> {
        let g = self.gluing.group_of[c];
        let s = self.gluing.coordinate_source(c, d);
        self.fixed[g][s.source].then(|| s.sign * self.base[g][s.source] + s.offset)
    }

    /// Whether a plane pins coordinate `d` of chart vertex `c`.
    pub fn is_pinned(&self, c: usize, d: usize) -> bool {
        let g = self.gluing.group_of[c];
        self.fixed[g][self.gluing.coordinate_source(c, d).source]
    }

    /// Number of free coordinates.
    pub fn variable_count(&self) -> usize {
        self.variables.len()
    }

    /// Number of fixed canonical coordinates.
    pub fn fixed_count(&self) -> usize {
        self.fixed.iter().flatten().filter(|&&f| f).count()
    }

    /// The free coordinates of the input map.
    pub fn initial(&self) -> Vec<f64> {
        self.variables
            .iter()
            .map(|&(g, d)| self.base[g][d])
            .collect()
    }

    /// Canonical positions for free coordinates `x`.
    pub fn canonical_positions(&self, x: &[f64], out: &mut Vec<Vec3>) {
        out.clear();
        out.extend_from_slice(&self.base);
        for (&(g, d), &v) in self.variables.iter().zip(x) {
            out[g][d] = v;
        }
    }

    /// Every chart position for free coordinates `x`; `canonical` is scratch.
    pub fn chart_positions(&self, x: &[f64], canonical: &mut Vec<Vec3>, out: &mut [Vec3]) {
        self.canonical_positions(x, canonical);
        for (c, p) in out.iter_mut().enumerate() {
            *p = self
                .gluing
                .copy_position(c, &canonical[self.gluing.group_of[c]]);
        }
    }

    /// The map for free coordinates `x`: every copy exactly its canonical
    /// copy's transform.
    pub fn map(&self, x: &[f64]) -> Vec<Vec3> {
        let mut canonical = Vec::new();
        let mut out = vec![Vec3::zeros(); self.gluing.vertex_count()];
        self.chart_positions(x, &mut canonical, &mut out);
        out
    }

    /// The gradient with respect to the free coordinates of a function whose
    /// gradient with respect to chart positions is `chart_gradient`;
    /// `canonical` is scratch.
    pub fn pull_back(&self, chart_gradient: &[Vec3], canonical: &mut Vec<Vec3>, out: &mut [f64]) {
        canonical.clear();
        canonical.resize(self.gluing.group_count(), Vec3::zeros());
        for (c, g) in chart_gradient.iter().enumerate() {
            self.gluing
                .pull_back(c, g, &mut canonical[self.gluing.group_of[c]]);
        }
        for (o, &(g, d)) in out.iter_mut().zip(&self.variables) {
            *o = canonical[g][d];
        }
    }
}
