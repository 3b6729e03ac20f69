//! The three scenes: the input's boundary coloured by axis label, the
//! polycube domain (the cut-open mesh at the map's positions, same
//! colours), and the hex mesh with the half nearer the viewer cut away,
//! each visible face coloured by its hex's scaled Jacobian.

use std::collections::HashMap;

use polycube_mesh::hex_mesh::HEX_FACES;
use polycube_mesh::quality::hex_scaled_jacobian;
use polycube_mesh::{HexMesh, Vec3};
use polycube_pipeline::{Axis, PipelineState};

use crate::raster::{Scene, view_direction};

/// Label colours: x red, y green, z blue, the negative side darker; grey unset.
pub fn label_colour(label: Option<Axis>) -> [u8; 3] {
    match label.map(|a| a.index()) {
        Some(0) => [228, 72, 60],
        Some(1) => [150, 40, 36],
        Some(2) => [90, 190, 90],
        Some(3) => [44, 120, 50],
        Some(4) => [80, 130, 230],
        Some(5) => [40, 70, 160],
        _ => [190, 190, 190],
    }
}

/// Scaled Jacobian colours: red at 0, yellow at 0.5, green at 1; magenta
/// for a non-positive hex, so a bad one cannot be missed.
pub fn jacobian_colour(j: f64) -> [u8; 3] {
    // Written so a NaN (a hex too broken to measure) is bad too.
    if !(j > 0.0) {
        return [220, 0, 220];
    }
    let t = j.min(1.0);
    if t < 0.5 {
        [230, (70.0 + 330.0 * t) as u8, 50]
    } else {
        [(230.0 - 300.0 * (t - 0.5)) as u8, 235, 50]
    }
}

/// The input: the tet mesh's boundary (or the surface, before
/// tetrahedralize) coloured by the current labels.
pub fn input_scene(state: &PipelineState) -> Scene {
    let mut scene = Scene {
        what: "input".into(),
        ..Scene::default()
    };
    if let (true, Some(surface)) = (state.mesh.is_empty(), &state.surface) {
        for t in &surface.triangles {
            scene.facets.push(
                t.iter()
                    .map(|&v| Vec3::from(surface.positions[v]))
                    .collect(),
            );
            scene.colours.push(label_colour(None));
        }
        return scene;
    }
    let m = state.mesh.mesh();
    for (b, facet) in m.conn().boundary.iter().enumerate() {
        scene
            .facets
            .push(facet.vertices.iter().map(|&v| m.positions()[v]).collect());
        let label = state
            .labels
            .as_ref()
            .and_then(|l| l.get(b).copied().flatten());
        scene.colours.push(label_colour(label));
    }
    scene
}

/// The polycube domain: each boundary facet at the map's positions of its
/// corners in its tet's chart; `None` before the map exists.
pub fn domain_scene(state: &PipelineState) -> Option<Scene> {
    let (cut, map) = (state.cut.as_ref()?, state.map.as_ref()?);
    let m = state.mesh.mesh();
    let mut scene = Scene {
        what: "polycube domain".into(),
        ..Scene::default()
    };
    for (b, facet) in m.conn().boundary.iter().enumerate() {
        let tet = m.tets()[facet.tet];
        let corners: Option<Vec<Vec3>> = facet
            .vertices
            .iter()
            .map(|&v| {
                let k = tet.iter().position(|&c| c == v)?;
                map.get(cut.chart.tet_vertices.get(facet.tet)?[k]).copied()
            })
            .collect();
        if let Some(c) = corners {
            scene.facets.push(c);
            let label = state
                .labels
                .as_ref()
                .and_then(|l| l.get(b).copied().flatten());
            scene.colours.push(label_colour(label));
        }
    }
    Some(scene)
}

/// The hex mesh with every hex whose centre lies on the viewer's side of
/// the plane through the mesh's centre removed: the faces of the kept hexes
/// that no other kept hex shares, coloured by their hex's scaled Jacobian,
/// edges drawn.
pub fn hex_scene(hex: &HexMesh) -> Scene {
    let d = view_direction();
    let centres: Vec<Vec3> = hex
        .hexes
        .iter()
        .map(|h| h.iter().map(|&v| hex.positions[v]).sum::<Vec3>() / 8.0)
        .collect();
    let middle = if centres.is_empty() {
        0.0
    } else {
        let mut depths: Vec<f64> = centres.iter().map(|c| c.dot(&d)).collect();
        depths.sort_by(f64::total_cmp);
        depths[depths.len() / 2]
    };
    let kept: Vec<usize> = (0..hex.hexes.len())
        .filter(|&h| centres[h].dot(&d) <= middle)
        .collect();
    let mut count: HashMap<[usize; 4], u8> = HashMap::with_capacity(6 * kept.len());
    for &h in &kept {
        for f in HEX_FACES {
            let mut key = f.map(|l| hex.hexes[h][l]);
            key.sort_unstable();
            *count.entry(key).or_default() += 1;
        }
    }
    let mut scene = Scene {
        edges: true,
        what: "hex mesh".into(),
        ..Scene::default()
    };
    for &h in &kept {
        let corners = hex.hexes[h].map(|v| hex.positions[v]);
        let colour = jacobian_colour(hex_scaled_jacobian(&corners));
        for f in HEX_FACES {
            let quad = f.map(|l| hex.hexes[h][l]);
            let mut key = quad;
            key.sort_unstable();
            if count[&key] == 1 {
                scene
                    .facets
                    .push(quad.iter().map(|&v| hex.positions[v]).collect());
                scene.colours.push(colour);
            }
        }
    }
    scene
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cut_away_keeps_the_far_half_and_shows_its_cut_faces() {
        // A 4 x 4 x 4 block of unit hexes.
        let n = 4;
        let id = |i: usize, j: usize, k: usize| i + (n + 1) * (j + (n + 1) * k);
        let mut positions = Vec::new();
        for k in 0..=n {
            for j in 0..=n {
                for i in 0..=n {
                    positions.push(Vec3::new(i as f64, j as f64, k as f64));
                }
            }
        }
        let mut hexes = Vec::new();
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    hexes.push([
                        id(i, j, k),
                        id(i + 1, j, k),
                        id(i + 1, j + 1, k),
                        id(i, j + 1, k),
                        id(i, j, k + 1),
                        id(i + 1, j, k + 1),
                        id(i + 1, j + 1, k + 1),
                        id(i, j + 1, k + 1),
                    ]);
                }
            }
        }
        let hex = HexMesh::new(positions, hexes);
        let scene = hex_scene(&hex);
        let whole_boundary = 6 * n * n;
        // Removing hexes exposes inner faces: more faces than the far part's
        // share of the outer boundary alone.
        assert!(
            scene.facets.len() > whole_boundary / 2,
            "{}",
            scene.facets.len()
        );
        assert!(scene.colours.iter().all(|&c| c == jacobian_colour(1.0)));
        let png = crate::render_png(&scene, 200, 150).unwrap();
        assert!(png.starts_with(b"\x89PNG"));
        assert_eq!(jacobian_colour(-0.1), [220, 0, 220]);
    }
}
