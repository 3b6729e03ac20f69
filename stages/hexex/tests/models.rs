//! Every shared model under a map that is not a polycube map: f = scaled
//! position, the grid cutting through curved boundaries. Extraction must
//! neither fail nor panic; it keeps exactly the unit cubes lying inside the
//! solid (perfect hexes) and counts the cubes cut by the boundary as
//! unresolved.

mod common;

use common::{model, models_dir, state};
use polycube_cut::compute_cut;
use polycube_hexex::{ExtractOptions, extract_and_report};
use polycube_mesh::Vec3;
use polycube_pipeline::{CubeRotation, Transition};
use polycube_testkit::synthetic::map_of_positions;

#[test]
fn every_model_voxelizes_without_failing() {
    let Some(dir) = models_dir() else { return };
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".mesh"))
        .collect();
    names.sort();
    assert!(names.len() >= 14, "{names:?}");
    for name in names {
        let mesh = model(&name).unwrap();
        let m = mesh.mesh();
        let cut = compute_cut(m).unwrap();
        let lo = m
            .positions()
            .iter()
            .fold(Vec3::repeat(f64::INFINITY), |a, p| a.inf(p));
        // About 300 cells in the volume, offset so no plane is integral.
        let scale = (300.0 / m.volume()).cbrt();
        let map = map_of_positions(m, &cut, |p| (p - lo) * scale + Vec3::new(0.31, 0.17, 0.23));
        // A map of positions is continuous across the cut: identity transitions.
        let identity = vec![
            Transition {
                rotation: CubeRotation::IDENTITY,
                translation: Vec3::zeros()
            };
            cut.patch_count
        ];
        let (hex, report) = extract_and_report(
            &state(mesh.clone(), cut, identity, map),
            &ExtractOptions::default(),
            &|| Ok(()),
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        let n = |k: &str| {
            report[k]
                .as_f64()
                .unwrap_or_else(|| panic!("{name}: no {k}"))
        };
        assert!(!hex.hexes.is_empty(), "{name}");
        assert!(n("min_scaled_jacobian") > 1.0 - 1e-9, "{name}: {report:#}");
        assert_eq!(
            n("hexes") + n("unresolved_cubes") + n("collapsed_cubes") + n("duplicate_cubes"),
            n("cubes"),
            "{name}"
        );
        assert!(
            n("unresolved_cubes") > 0.0,
            "{name}: the boundary cuts cubes"
        );
        assert!(n("volume_ratio") < 1.0, "{name}: {report:#}");
        // Each kept hex is a unit cube of the grid: volume 1 / scale^3.
        assert!(
            (n("hex_volume") * scale.powi(3) - n("hexes")).abs() < 1e-6 * n("hexes"),
            "{name}"
        );
        eprintln!(
            "{name}: {} hexes, {} cubes cut by the boundary, {}",
            report["hexes"], report["unresolved_cubes"], report["time_s"]
        );
    }
}
