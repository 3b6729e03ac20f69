//! What the `improve_hex` section reports of a mesh and of each step, as
//! JSON: the figures put side by side, the smoothing, the snap and the ascent.

use polycube_hexex::{QualityReport, Summary};
use serde_json::{Value, json};

use crate::crease_snapping::CreaseSnapping;
use crate::smoothing::Smoothing;
use crate::stage::FarSnap;
use crate::worst_hex::Ascent;

/// The figures of one mesh that the section puts side by side.
pub fn figures(q: &QualityReport) -> Value {
    let short = |s: &Summary| json!({"min": finite(s.min), "mean": finite(s.mean), "p1": finite(s.percentiles[0])});
    json!({
        "hexes": q.hexes,
        "min_scaled_jacobian": finite(q.scaled_jacobian.min),
        "mean_scaled_jacobian": finite(q.scaled_jacobian.mean),
        "negative_scaled_jacobian": finite(q.scaled_jacobian.negative_fraction),
        "nonpositive_scaled_jacobian": finite(q.scaled_jacobian.nonpositive_fraction),
        "shape": short(&q.shape),
        "stretch": short(&q.stretch),
        "edge_length": {"min": finite(q.edge_length.min), "mean": finite(q.edge_length.mean), "max": finite(q.edge_length.max)},
        "hausdorff_rel": finite(q.hausdorff_relative()),
        "volume_ratio": finite(q.volume_ratio()),
        "closed_manifold": q.boundary.closed_manifold(),
        "boundary_quads": q.boundary.quads.len(),
    })
}

/// [`figures`] read from a full quality section (the report's `extraction`
/// or `hex`, which hold [`QualityReport::to_json`]'s keys), so the raw mesh
/// is not measured a second time; `None` when it lacks them.
pub fn figures_of_section(section: &Value) -> Option<Value> {
    let short = |key: &str, third: &str| {
        let s = &section[key];
        json!({"min": s["min"], "mean": s["mean"], third: s[third]})
    };
    let figures = json!({
        "hexes": section.get("hexes")?.as_u64()?,
        "min_scaled_jacobian": section.get("min_scaled_jacobian")?,
        "mean_scaled_jacobian": section.get("mean_scaled_jacobian")?,
        "negative_scaled_jacobian": section.get("negative_scaled_jacobian")?,
        "nonpositive_scaled_jacobian": section.get("nonpositive_scaled_jacobian")?,
        "shape": short("shape", "p1"),
        "stretch": short("stretch", "p1"),
        "edge_length": short("edge_length", "max"),
        "hausdorff_rel": section.get("hausdorff_rel")?,
        "volume_ratio": section.get("volume_ratio")?,
        "closed_manifold": section.get("closed_manifold")?.as_bool()?,
        "boundary_quads": section["boundary"].get("quads")?.as_u64()?,
    });
    Some(figures)
}

pub(crate) fn finite(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

pub(crate) fn smoothing_json(s: &Smoothing, diagonal: f64) -> Value {
    json!({
        "sweeps": s.sweeps,
        "global_sweeps": s.global_sweeps,
        "accepted_steps": s.accepted_steps,
        "interior_vertices": s.interior_vertices,
        "sliding_vertices": s.sliding_vertices,
        "fixed_vertices": s.fixed_vertices,
        "max_sliding_distance_rel": finite(s.max_sliding_distance / diagonal),
    })
}

pub(crate) fn snapping_json(
    s: &CreaseSnapping,
    enabled: bool,
    kept: bool,
    far: &FarSnap,
    diagonal: f64,
) -> Value {
    let why = &s.left_because;
    let point = |p: &polycube_mesh::Vec3| json!([p.x, p.y, p.z]);
    json!({
        "enabled": enabled,
        "kept": kept,
        "chains": s.chains,
        "followed": s.followed,
        "snapped": s.snapped,
        "left": s.left,
        "left_because": {
            "no_path": why.no_path,
            "no_movable_vertex": why.no_movable_vertex,
            "unsafe_moves": why.unsafe_moves,
            "not_nearer": why.not_nearer,
        },
        "worst_left": s.worst_left.map(|(d, from, to)| json!({
            "distance_rel": finite(d / diagonal),
            "from": point(&from),
            "to": point(&to),
        })),
        "moved_vertices": s.moved_vertices,
        "reach_corners": {
            "tried": far.tried,
            "snapped": far.snapped,
            "kept": far.kept,
            "hausdorff_rel": if far.snapped {
                json!([finite(far.hausdorff_rel[0]), finite(far.hausdorff_rel[1])])
            } else {
                Value::Null
            },
        },
    })
}

pub(crate) fn ascent_json(a: &Ascent) -> Value {
    json!({
        "rounds": a.rounds,
        "moves": a.moves,
        "crease_vertices": a.crease_vertices,
        "min_scaled_jacobian": [finite(a.min_scaled_jacobian[0]), finite(a.min_scaled_jacobian[1])],
        "hexes_below": a.below,
    })
}
