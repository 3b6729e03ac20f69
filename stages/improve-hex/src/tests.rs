//! Padding and smoothing together on the case Sec. 10 describes: a hex
//! squeezed flat where a polycube edge lies on a smooth (here: planar) part
//! of the boundary.

use polycube_hexex::hex_boundary;
use polycube_mesh::{HexMesh, Vec3};

use crate::padding::{DEFAULT_DEPTH, pad};
use crate::smoothing::{SmoothOptions, smooth};
use crate::surface::SurfaceQuery;
use crate::test_meshes::{grid, min_sj, no_cancel, surface_of};

/// A 3 x 3 x 2 block whose edge x = y = 3 is pushed in at mid-height onto
/// the line through (3, 2) and (2, 3): the two corner hexes there have their
/// two boundary faces meeting at 180 degrees, squeezed flat (scaled
/// Jacobian 0) as at a polycube edge on a smooth part of the boundary.
fn dented_block() -> HexMesh {
    let mut hex = grid([3, 3, 2], 1.0);
    let v = 3 + 4 * (3 + 4);
    hex.positions[v] = Vec3::new(2.5, 2.5, 1.0);
    hex
}

#[test]
fn a_flat_corner_needs_the_layer_and_becomes_positive_with_it() {
    let raw = dented_block();
    let surface = surface_of(&raw);
    assert!(min_sj(&raw).abs() < 1e-12, "{}", min_sj(&raw));
    let options = SmoothOptions::default();

    // Without the layer the flat faces stay in the chamfer plane: still inverted.
    let mut unpadded = raw.clone();
    smooth(&mut unpadded, Some(&surface), &options, &no_cancel).unwrap();
    assert!(min_sj(&unpadded) <= 0.0, "{}", min_sj(&unpadded));

    let padded = pad(&raw, DEFAULT_DEPTH, options.floor);
    let quads = hex_boundary(&raw).quads.len();
    assert_eq!(padded.hex.hexes.len(), raw.hexes.len() + quads);
    let mut hex = padded.hex;
    let s = smooth(&mut hex, Some(&surface), &options, &no_cancel).unwrap();
    println!(
        "dented block: raw min SJ {:.3}, smoothed {:.3}, padded and smoothed {:.3}",
        min_sj(&raw),
        min_sj(&unpadded),
        min_sj(&hex)
    );
    assert!(min_sj(&hex) > 0.2, "min scaled Jacobian {}", min_sj(&hex));
    assert!(hex_boundary(&hex).closed_manifold());
    // Stated tolerance: every boundary vertex on the input surface within
    // 1e-12 (unit hexes); sliding ones by projection, fixed ones unmoved.
    let query = SurfaceQuery::new(&surface);
    let mut hint = 0;
    for q in hex_boundary(&hex).quads {
        for v in q {
            let d = query.distance(&hex.positions[v], &mut hint);
            assert!(d < 1e-12, "boundary vertex {v} is {d} off the surface");
        }
    }
    assert!(s.sliding_vertices > 0 && s.max_sliding_distance < 1e-12);
}
