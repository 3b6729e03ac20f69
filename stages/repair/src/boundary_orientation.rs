//! Boundary facets folded over in their plane, and the barrier that keeps
//! them unfolded (an addition to Garanzha et al. 2021, for the polycube map
//! of Sec. 8).
//!
//! Positive tets do not make the map injective at the boundary: boundary
//! vertices slide in their planes, and a boundary facet may flip within its
//! plane while its tet stays positive by lying on the outer side of the
//! plane. The polycube then folds over its own boundary, and the hex mesh
//! extracted from it is not a closed manifold (two hexes meeting along an
//! edge only). So every boundary facet gets a virtual tet: the facet plus an
//! apex off its centroid along the facet's outward label direction. Its
//! determinant is the facet's area in the plane, signed by whether the
//! facet faces outward, times a constant, so the same regularized barrier
//! that keeps tets positive keeps facets unfolded, and the same Jacobian
//! energy keeps them well shaped. Facets the constraints fix with zero or
//! negative area (three corners on one polycube edge line, or every
//! in-plane coordinate pinned) are left out, as forced tets are, and so are
//! facets whose corners are not pinned to one plane (labels the map does
//! not follow, as in synthetic tests): their area in a plane means nothing.

use nalgebra::Matrix3;

use polycube_mesh::{TetMesh, Vec3};
use polycube_pipeline::{Axis, Chart};

use crate::error::RepairError;
use crate::forced_degeneracy::shares_pinned_value;
use crate::reduced_map::ReducedMap;

/// The virtual tets over the boundary facets.
#[derive(Debug, Clone, Default)]
pub struct FacetElements {
    /// Per element, the chart vertices of its facet, outward order.
    corners: Vec<[usize; 3]>,
    /// Per element, the apex's offset from the facet centroid in the map:
    /// the outward label direction times the reference height.
    offset: Vec<Vec3>,
    /// Per element, the inverse of the scaled reference edge matrix.
    inverse_reference: Vec<Matrix3<f64>>,
    /// Per element, its reference volume over the input volume.
    weight: Vec<f64>,
    /// The boundary facet of each element.
    facet: Vec<usize>,
    /// Boundary facets the constraints fix flat or flipped.
    forced: usize,
    /// Boundary facets whose corners are not pinned to one plane.
    nonplanar: usize,
}

impl FacetElements {
    /// One element per boundary facet of `mesh` under `labels`, except the
    /// facets `reduced` fixes flat or flipped at `map`; references scaled by
    /// `scale` like the tets' ([`crate::FoldoverFreeEnergy::reference_scale`]).
    pub fn new(
        mesh: &TetMesh,
        chart: &Chart,
        labels: &[Option<Axis>],
        reduced: &ReducedMap,
        map: &[Vec3],
        scale: f64,
    ) -> Result<Self, RepairError> {
        let input_volume = mesh.volume();
        let mut out = FacetElements::default();
        for (b, facet) in mesh.conn().boundary.iter().enumerate() {
            let axis = labels
                .get(b)
                .copied()
                .flatten()
                .ok_or(RepairError::Unlabelled {
                    facet: b,
                    mesh_facet: None,
                })?;
            let mut corners = [0; 3];
            for (k, &v) in facet.vertices.iter().enumerate() {
                corners[k] = chart.try_corner(mesh.tets(), facet.tet, v).ok_or(
                    RepairError::VertexNotInTet {
                        facet: b,
                        vertex: v,
                        tet: facet.tet,
                    },
                )?;
            }
            let d = axis.dimension();
            if !shares_pinned_value(reduced, &corners, d) {
                out.nonplanar += 1;
                continue;
            }
            let in_plane = [(d + 1) % 3, (d + 2) % 3];
            let all_pinned = corners
                .iter()
                .all(|&c| in_plane.iter().all(|&e| reduced.is_pinned(c, e)));
            let outward = axis_vector(axis);
            let area = signed_area(&corners.map(|c| map[c]), &outward);
            if in_plane
                .iter()
                .any(|&e| shares_pinned_value(reduced, &corners, e))
                || (all_pinned && !(area > 0.0))
            {
                out.forced += 1;
                continue;
            }
            let p = facet.vertices.map(|v| mesh.positions()[v]);
            let height = facet.area.sqrt();
            let centroid = (p[0] + p[1] + p[2]) / 3.0;
            let apex = centroid + facet.normal * height;
            let m = Matrix3::from_columns(&[p[1] - p[0], p[2] - p[0], apex - p[0]]) * scale;
            let inverse = m
                .try_inverse()
                .filter(|_| facet.area > 0.0)
                .ok_or(RepairError::NoArea(b))?;
            out.corners.push(corners);
            out.offset.push(outward * (height * scale));
            out.inverse_reference.push(inverse);
            out.weight.push(facet.area * height / 3.0 / input_volume);
            out.facet.push(b);
        }
        Ok(out)
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.corners.len()
    }

    /// Whether there is no element.
    pub fn is_empty(&self) -> bool {
        self.corners.is_empty()
    }

    /// Boundary facets left out: the constraints fix them flat or flipped.
    pub fn forced(&self) -> usize {
        self.forced
    }

    /// Boundary facets left out because their corners are not pinned to
    /// one plane.
    pub fn nonplanar(&self) -> usize {
        self.nonplanar
    }

    /// The edge matrix of element `k` in the map `x`.
    #[inline]
    fn edge_matrix(&self, k: usize, x: &[Vec3]) -> Matrix3<f64> {
        let [a, b, c] = self.corners[k].map(|v| x[v]);
        let apex = (a + b + c) / 3.0 + self.offset[k];
        Matrix3::from_columns(&[b - a, c - a, apex - a])
    }

    /// The Jacobian of element `k` under chart positions `x`.
    #[inline]
    pub fn jacobian(&self, k: usize, x: &[Vec3]) -> Matrix3<f64> {
        self.edge_matrix(k, x) * self.inverse_reference[k]
    }

    /// The weight of element `k` in the energy.
    #[inline]
    pub fn weight(&self, k: usize) -> f64 {
        self.weight[k]
    }

    /// Adds `weight(k) * dE/dJ` of element `k`, given as `g`, to the chart
    /// gradient: J = X M^-1 with the apex following the facet's centroid.
    #[inline]
    pub fn add_gradient(&self, k: usize, g: &Matrix3<f64>, gradient: &mut [Vec3]) {
        let [a, b, c] = self.corners[k];
        let [ga, gb, gc] = self.gradient_shares(k, g);
        gradient[a] += ga;
        gradient[b] += gb;
        gradient[c] += gc;
    }

    /// The chart vertices of element `k`'s facet.
    #[inline]
    pub fn corners(&self, k: usize) -> [usize; 3] {
        self.corners[k]
    }

    /// What [`Self::add_gradient`] adds to each of [`Self::corners`], for
    /// callers that compute on several threads and add in a fixed order.
    #[inline]
    pub fn gradient_shares(&self, k: usize, g: &Matrix3<f64>) -> [Vec3; 3] {
        let gx = g * self.inverse_reference[k].transpose();
        let (g1, g2, g3) = (
            gx.column(0).into_owned(),
            gx.column(1).into_owned(),
            gx.column(2).into_owned(),
        );
        // The apex is the centroid plus a fixed offset. (With the apex
        // straight over the centroid in map and reference alike, this share
        // only ever points along the pinned normal.)
        let apex_share = g3 / 3.0;
        [
            apex_share - (g1 + g2 + g3),
            g1 + apex_share,
            g2 + apex_share,
        ]
    }

    /// Boundary facets (of those with an element) folded over in their
    /// plane under chart positions `x`: det J <= 0.
    pub fn folded(&self, x: &[Vec3]) -> Vec<usize> {
        (0..self.len())
            .filter(|&k| !(self.jacobian(k, x).determinant() > 0.0))
            .map(|k| self.facet[k])
            .collect()
    }
}

/// The unit vector of `axis`.
fn axis_vector(axis: Axis) -> Vec3 {
    let mut v = Vec3::zeros();
    v[axis.dimension()] = axis.sign();
    v
}

/// Twice the area of triangle `p` projected along `outward`, positive when
/// it faces that way.
fn signed_area(p: &[Vec3; 3], outward: &Vec3) -> f64 {
    (p[1] - p[0]).cross(&(p[2] - p[0])).dot(outward)
}

/// Boundary facets of `mesh` whose map under `map` (chart positions) does
/// not face its label's direction: folded over in the plane, or flat.
pub fn folded_boundary_facets(
    mesh: &TetMesh,
    chart: &Chart,
    labels: &[Option<Axis>],
    map: &[Vec3],
) -> usize {
    mesh.conn()
        .boundary
        .iter()
        .enumerate()
        .filter(|(b, facet)| {
            let Some(axis) = labels.get(*b).copied().flatten() else {
                return false;
            };
            let p = facet.vertices.map(|v| {
                let c = chart.try_corner(mesh.tets(), facet.tet, v);
                map[c.unwrap_or(chart.tet_vertices[facet.tet][0])]
            });
            !(signed_area(&p, &axis_vector(axis)) > 0.0)
        })
        .count()
}
