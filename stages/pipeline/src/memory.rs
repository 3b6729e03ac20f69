//! What a state takes in memory, for a daemon's admission control.

use crate::state::PipelineState;

impl PipelineState {
    /// An estimate of the heap bytes this state holds, counting each array once by
    /// its element size; connectivity and topology of the mesh are included.
    pub fn memory_bytes(&self) -> u64 {
        let m = self.mesh.mesh();
        let conn = m.conn();
        let (v, t) = (m.vertex_count() as u64, m.tet_count() as u64);
        let (f, e, b) = (
            conn.facets.len() as u64,
            conn.edges.len() as u64,
            conn.boundary.len() as u64,
        );
        // positions 24, tets 32, tet_origin 8, tet_facets/neighbors 64, tet_edges 48,
        // topology 8 per tet; facets 24 + facet_tets 16 + facet_edges 24 +
        // facet_boundary 8; edges 16, the edge-facet incidence (offset and about
        // five facets) 48, a flag; boundary facets about 80 each.
        let mut bytes = 24 * v + (32 + 8 + 64 + 48 + 8) * t + 72 * f + 72 * e + 96 * b;
        if let Some(s) = &self.surface {
            // positions 24, triangles 24, references and lines 16 per triangle.
            bytes += 24 * s.positions.len() as u64 + 40 * s.triangles.len() as u64;
        }
        if let Some(cut) = &self.cut {
            bytes += 8
                * (cut.cut_facets.len() * 4 + cut.cut_edges.len() + cut.complex_edges.len()) as u64;
            bytes += 32 * t + 8 * cut.chart.vertex_count() as u64;
        }
        if self.quaternions.is_some() {
            bytes += 32 * t;
        }
        if self.labels.is_some() {
            bytes += 2 * b;
        }
        if let Some(r) = &self.rounding {
            bytes += 4 * r.label_changes.len() as u64;
        }
        if let Some(tr) = &self.transitions {
            bytes += 32 * tr.len() as u64;
        }
        if let Some(map) = &self.map {
            bytes += 24 * map.len() as u64;
        }
        for hex in [&self.hex, &self.raw_hex].into_iter().flatten() {
            bytes += 24 * hex.positions.len() as u64 + 64 * hex.hexes.len() as u64;
        }
        bytes
            + self
                .report
                .values()
                .map(|s| s.to_string().len() as u64)
                .sum::<u64>()
    }
}
