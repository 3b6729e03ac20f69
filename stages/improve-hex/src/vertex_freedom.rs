//! Where each vertex may move in the ascents of [`crate::worst_hex`]
//! (Sec. 10): interior vertices anywhere, boundary ones on the input
//! surface away from its creases, crease vertices along their crease away
//! from its corners, a polycube corner on a smooth crease a little across
//! it, released vertices within the depth of their release, corners not at
//! all.

use polycube_hexex::hex_boundary;
use polycube_mesh::{HexMesh, Vec3};

use crate::smoothing::{Adjacency, CREASE_GAP, ON_CREASE, local_length};
use crate::surface::SurfaceQuery;
use crate::worst_hex::AscentOptions;

/// Where a vertex may move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Freedom {
    Free,
    /// On the surface, at least this far from any crease.
    Surface {
        crease_guard: f64,
    },
    /// Along the creases, at least this far from any corner.
    Crease {
        corner_guard: f64,
    },
    /// Anywhere within this distance of where it was: a polycube corner
    /// on a smooth crease (see the module comment).
    Cut {
        reach: f64,
    },
    /// Released from a flat hex (off the surface): anywhere within `depth`
    /// of `foot`, its closest point on the input surface as the ascent
    /// starts, `depth` being the furthest any released vertex then is from
    /// the surface, so the hex boundary strays from the input no further
    /// than the release took it.
    Released {
        foot: Vec3,
        depth: f64,
    },
    Fixed,
}

/// How far, in local edge lengths, a polycube corner on a smooth crease may
/// cut it: moved that far across the crease it opens the flat angle of its
/// face quad to about 145 degrees, for a Hausdorff cost of a fraction of an
/// edge length.
pub(crate) const CUT_REACH: f64 = 0.3;

/// The angle, in degrees, between two crease edges of one boundary quad
/// above which their common vertex is a polycube corner on a smooth crease.
const FLAT_CORNER_DEG: f64 = 150.0;

/// Where each vertex may go, found as the ascent first visits it, and where
/// it was and its local edge length when the ascent started.
pub(crate) struct Places {
    boundary: Vec<bool>,
    freedom: Vec<Option<Freedom>>,
    flat_corner: Vec<Option<f64>>,
    pub(crate) start: Vec<Vec3>,
    pub(crate) start_length: Vec<f64>,
    pub(crate) hints: Hints,
}

impl Places {
    pub(crate) fn new(
        hex: &HexMesh,
        adjacency: &Adjacency,
        query: Option<&SurfaceQuery>,
        options: &AscentOptions,
    ) -> Self {
        let quads = hex_boundary(hex).quads;
        let mut boundary = vec![false; hex.positions.len()];
        for &v in quads.iter().flatten() {
            boundary[v] = true;
        }
        let mut hints = Hints::default();
        let (freedom, flat_corner) = boundary_freedom(
            hex, adjacency, &quads, &boundary, query, options, &mut hints,
        );
        let start_length = (0..hex.positions.len())
            .map(|v| local_length(hex, adjacency.of(v), v))
            .collect();
        Places {
            boundary,
            freedom,
            flat_corner,
            start: hex.positions.clone(),
            start_length,
            hints,
        }
    }

    /// Where vertex `v` (its hexes `around`) may go ([`classify`], once).
    pub(crate) fn freedom(
        &mut self,
        hex: &HexMesh,
        around: &[(usize, usize)],
        v: usize,
        query: Option<&SurfaceQuery>,
    ) -> Freedom {
        let place = Place {
            on_boundary: self.boundary[v],
            flat_corner: self.flat_corner[v],
        };
        let hints = &mut self.hints;
        *self.freedom[v].get_or_insert_with(|| classify(hex, around, v, place, query, hints))
    }
}

/// The freedoms known before the ascent (the released vertices and the
/// boundary vertices of their hexes, see [`hold_released`]; the others are
/// classified when first visited) and the polycube corners on smooth
/// creases with their reach ([`flat_crease_corners`]).
fn boundary_freedom(
    hex: &HexMesh,
    adjacency: &Adjacency,
    quads: &[[usize; 4]],
    boundary: &[bool],
    query: Option<&SurfaceQuery>,
    options: &AscentOptions,
    hints: &mut Hints,
) -> (Vec<Option<Freedom>>, Vec<Option<f64>>) {
    let mut freedom: Vec<Option<Freedom>> = vec![None; hex.positions.len()];
    let mut flat_corner = vec![None; hex.positions.len()];
    if let Some(q) = query {
        hold_released(
            hex,
            adjacency,
            boundary,
            q,
            options.move_released,
            &mut freedom,
            hints,
        );
        flat_corner = flat_crease_corners(hex, adjacency, quads, q, hints);
    }
    (freedom, flat_corner)
}

/// The boundary vertices off the surface were released from a flat hex at
/// a knife edge (`smoothing::release_flat`): the on-surface boundary
/// vertices of their hexes stay fixed, since sliding them would uncover
/// the cut tip, and the released ones move within the depth the release
/// reached of their feet on the surface (`Freedom::Released`), so
/// the hexes it left at its floor can still be raised (ribbed_bracket's
/// rib ends, one hex thick).
fn hold_released(
    hex: &HexMesh,
    adjacency: &Adjacency,
    boundary: &[bool],
    query: &SurfaceQuery,
    move_released: bool,
    freedom: &mut [Option<Freedom>],
    hints: &mut Hints,
) {
    let mut released = Vec::new();
    for v in (0..hex.positions.len()).filter(|&v| boundary[v]) {
        let h = local_length(hex, adjacency.of(v), v);
        let (foot, _) = query.project(&hex.positions[v], &mut hints.surface);
        let depth = (foot - hex.positions[v]).norm();
        if depth > ON_CREASE * h {
            released.push((v, foot, depth));
            for &(hh, _) in adjacency.of(v) {
                for &u in &hex.hexes[hh] {
                    if boundary[u] {
                        freedom[u] = Some(Freedom::Fixed);
                    }
                }
            }
        }
    }
    if !move_released {
        return;
    }
    let depth = released.iter().map(|r| r.2).fold(0.0, f64::max);
    for (v, foot, _) in released {
        freedom[v] = Some(Freedom::Released { foot, depth });
    }
}

/// The vertices of a boundary quad whose two edges there run along a crease
/// at more than [`FLAT_CORNER_DEG`] (polycube corners on a smooth crease),
/// each with its reach: [`CUT_REACH`] local edge lengths of the mesh as the
/// ascent starts.
fn flat_crease_corners(
    hex: &HexMesh,
    adjacency: &Adjacency,
    quads: &[[usize; 4]],
    query: &SurfaceQuery,
    hints: &mut Hints,
) -> Vec<Option<f64>> {
    let mut on_crease: Vec<Option<bool>> = vec![None; hex.positions.len()];
    let mut is_on = |v: usize, hints: &mut Hints| {
        *on_crease[v].get_or_insert_with(|| {
            let h = local_length(hex, adjacency.of(v), v);
            query.crease_distance(&hex.positions[v], &mut hints.crease) <= ON_CREASE * h
        })
    };
    let cos_flat = FLAT_CORNER_DEG.to_radians().cos();
    let mut flat = vec![None; hex.positions.len()];
    for q in quads {
        for i in 0..4 {
            let (a, v, b) = (q[(i + 3) % 4], q[i], q[(i + 1) % 4]);
            let (ea, eb) = (
                hex.positions[a] - hex.positions[v],
                hex.positions[b] - hex.positions[v],
            );
            let cos = ea.dot(&eb) / (ea.norm() * eb.norm());
            if cos < cos_flat && is_on(v, hints) && is_on(a, hints) && is_on(b, hints) {
                flat[v] = Some(CUT_REACH * local_length(hex, adjacency.of(v), v));
            }
        }
    }
    flat
}

/// Where a vertex is, as [`classify`] needs it.
#[derive(Clone, Copy)]
struct Place {
    on_boundary: bool,
    /// A polycube corner on a smooth crease, with its reach
    /// ([`flat_crease_corners`]).
    flat_corner: Option<f64>,
}

/// The last triangle, crease and corner found: the next query starts there.
#[derive(Default)]
pub(crate) struct Hints {
    pub(crate) surface: usize,
    pub(crate) crease: usize,
    pub(crate) corner: usize,
}

fn classify(
    hex: &HexMesh,
    around: &[(usize, usize)],
    v: usize,
    place: Place,
    query: Option<&SurfaceQuery>,
    hints: &mut Hints,
) -> Freedom {
    if !place.on_boundary {
        return Freedom::Free;
    }
    let Some(query) = query else {
        return Freedom::Fixed;
    };
    let h = local_length(hex, around, v);
    if h.is_nan() || h <= 0.0 {
        return Freedom::Fixed;
    }
    let x = hex.positions[v];
    let gap = CREASE_GAP * h;
    let to_crease = query.crease_distance(&x, &mut hints.crease);
    if to_crease >= gap {
        return Freedom::Surface { crease_guard: gap };
    }
    if to_crease > ON_CREASE * h {
        // Near a crease but not on it (the border of a padded layer, say):
        // it may slide, but never nearer the crease, as in the smoothing.
        return Freedom::Surface {
            crease_guard: to_crease,
        };
    }
    let to_corner = query.corner_distance(&x, &mut hints.corner);
    if to_corner <= ON_CREASE * h {
        Freedom::Fixed
    } else if let Some(reach) = place.flat_corner {
        Freedom::Cut { reach }
    } else {
        Freedom::Crease {
            corner_guard: to_corner.min(gap),
        }
    }
}
