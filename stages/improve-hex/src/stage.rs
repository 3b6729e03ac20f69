//! The built-in `improve_hex` stage (Sec. 10): padding, then smoothing, with
//! the quality of the extracted and of the final mesh side by side.
//!
//! A layer costs quality where the raw mesh is already good: at a sharp
//! feature the new hexes are wedges that no vertex kept on the feature can
//! square. So by default (`pad = true`) the stage tries the layer only when
//! the raw minimum is below the smoothing target. Then the unpadded mesh and,
//! when `local_padding` finds a part of the boundary to pad, the mesh with
//! the layer there only are smoothed and raised (the worst-hex ascent) side
//! by side; the mesh with the whole layer is added when there is no local
//! one, or when neither reaches both targets (a worst hex at the smoothing
//! target and a mean of [`GOOD_MEAN`]). They are ranked by the targets they
//! reach, then by the figure of the first target they miss (with both
//! reached: the worst hex), and the first is kept (the first of a tie
//! in the order unpadded, local, whole; rocker: the local layer, 0.36 / mean
//! 0.93, beats the whole one, 0.40 / 0.90, whose wedges cost the mean);
//! `pad = always` forces the whole layer, `pad = false` never adds one.
//! Before all that, `crease_snapping` puts hex edges on the input creases
//! the extracted boundary cuts across; when the best candidate's worst hex
//! then misses the target, the candidates of the unsnapped mesh compete too.
//! When the written mesh then misses the Hausdorff target, the mesh whose
//! snap also takes the worst left crease's path end to its corner competes
//! (`reach_corners`). Last, on the mesh chosen,
//! the mean ascent where its mean misses [`GOOD_MEAN`] ([`raise_mean`]) and
//! the chord balance where its volume is off.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use polycube_hexex::quality_report::hex_volume;
use polycube_hexex::{
    QualityReport, Summary, bounding_box_diagonal, hex_boundary, hex_quality, hex_section,
    histogram_json, quality_report, relative_hausdorff,
};
use polycube_mesh::HexMesh;
use polycube_pipeline::verdict::HAUSDORFF_TOLERANCE;
use polycube_pipeline::{
    ParamSpec, ParamType, Params, PipelineState, RunContext, Stage, StageError, StageInfo,
    StageKind,
};
use serde_json::{Value, json};

use crate::chord_balance::{ChordBalance, balance_chords};
use crate::crease_snapping::{CreaseSnapping, snap_to_creases, snap_to_creases_reaching};
use crate::local_padding::quads_to_pad;
use crate::padding::{DEFAULT_DEPTH, pad, pad_quads};
use crate::smoothing::{RELEASE_BELOW, SmoothOptions, Smoothing, release_flat, smooth};
use crate::surface::{DEFAULT_FEATURE_ANGLE, Surface, SurfaceQuery};
use crate::worst_hex::{Ascent, AscentOptions, VolumeGuard, raise_mean, raise_minimum};

/// Default most rounds of the mean ascent. Rocker at 1974 hexes (on the
/// mesh of its far snap, which was written then): 0.909 ->
/// 0.934, 0.937, 0.939 and 0.941 after 4, 6, 8 and 12 rounds, for 0.15,
/// 0.30, 0.29 and 0.46 s more in all (nut at 312 hexes: 0.923 -> 0.942,
/// 0.943, 0.944, 0.945); six reach [`GOOD_MEAN`] on both with room.
pub const DEFAULT_MEAN_ROUNDS: usize = 6;

/// The parameters `improve_hex` reads.
pub const PARAMETERS: [ParamSpec; 13] = [
    ParamSpec::new(
        "enabled",
        ParamType::Bool,
        "true",
        "false passes the extracted mesh through",
    ),
    ParamSpec::new(
        "pad",
        ParamType::Choice(&["true", "always", "false"]),
        "true",
        "a boundary layer: where it helps, always or never",
    ),
    ParamSpec::new(
        "snap_creases",
        ParamType::Bool,
        "true",
        "put hex edges on the input creases the extracted boundary cuts across",
    ),
    ParamSpec::new(
        "reach_corners",
        ParamType::Bool,
        "true",
        "where the boundary misses the 1% Hausdorff target, also try the snap that takes the worst left crease's path end to its corner",
    ),
    ParamSpec::new(
        "smooth",
        ParamType::Bool,
        "true",
        "smooth, keeping every hex positive",
    ),
    ParamSpec::new(
        "iterations",
        ParamType::Unsigned,
        "40",
        "smoothing sweeps (the first 8 to 16 over the whole mesh)",
    ),
    ParamSpec::new(
        "raise_rounds",
        ParamType::Unsigned,
        "30",
        "rounds of the worst-hex ascent after smoothing (0: none)",
    ),
    ParamSpec::new(
        "raise_below",
        ParamType::Float,
        "0.6",
        "scaled Jacobian below which the ascent moves a hex's vertices, in (0, 1]",
    ),
    ParamSpec::new(
        "mean_rounds",
        ParamType::Unsigned,
        "6",
        "most rounds of the mean ascent on a mesh whose mean scaled Jacobian is below 0.93; 0: none",
    ),
    ParamSpec::new(
        "depth",
        ParamType::Float,
        "0.3",
        "padding depth in boundary edge lengths, in (0, 1)",
    ),
    ParamSpec::new(
        "floor",
        ParamType::Float,
        "0.1",
        "the scaled Jacobian no move may go below, in [0, 1)",
    ),
    ParamSpec::new(
        "feature_angle",
        ParamType::Float,
        "35",
        "dihedral angle (degrees) above which a boundary edge is a feature",
    ),
    ParamSpec::new(
        "volume_slack",
        ParamType::Float,
        "0.01",
        "volume error (a fraction) above which boundary vertices leave a curved surface to balance their chords; 1: never",
    ),
];

/// When to add the boundary layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PadMode {
    /// Never.
    Never,
    /// When smoothing alone leaves a hex below the target and the layer
    /// gives a better worst hex.
    WhereItHelps,
    /// Always.
    Always,
}

/// Options of [`improve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImproveOptions {
    /// When to add the boundary layer.
    pub pad: PadMode,
    /// Snap hex edges onto the input creases the raw boundary cuts across
    /// ([`snap_to_creases`]).
    pub snap_creases: bool,
    /// Where the written boundary misses [`HAUSDORFF_TARGET`], also try the
    /// mesh of [`snap_to_creases_reaching`] and keep it when it is better.
    pub reach_corners: bool,
    /// Smooth (else padding only).
    pub smooth: bool,
    /// Inward offset of the old boundary, in mean boundary edge lengths.
    pub depth: f64,
    /// Input edges sharper than this (degrees) are creases boundary vertices keep.
    pub feature_angle_deg: f64,
    /// The smoothing options (its `floor` also bounds the padding moves, its
    /// `target` decides whether padding is tried).
    pub smoothing: SmoothOptions,
    /// The worst-hex ascent after smoothing ([`raise_minimum`]; 0 rounds: none).
    pub ascent: AscentOptions,
    /// Most rounds of the mean ascent ([`raise_mean`]) on a chosen mesh
    /// whose mean is below [`GOOD_MEAN`]; 0: none.
    pub mean_rounds: usize,
    /// The volume error (a fraction of the input's) above which the
    /// boundary's chords are balanced ([`balance_chords`]); 1: never.
    pub volume_slack: f64,
}

impl Default for ImproveOptions {
    fn default() -> Self {
        ImproveOptions {
            pad: PadMode::WhereItHelps,
            snap_creases: true,
            reach_corners: true,
            smooth: true,
            depth: DEFAULT_DEPTH,
            feature_angle_deg: DEFAULT_FEATURE_ANGLE,
            smoothing: SmoothOptions::default(),
            ascent: AscentOptions::default(),
            mean_rounds: DEFAULT_MEAN_ROUNDS,
            volume_slack: DEFAULT_VOLUME_SLACK,
        }
    }
}

impl ImproveOptions {
    /// The options of `params`, refusing unknown names and values out of range.
    pub fn from_params(params: &Params) -> Result<Self, StageError> {
        params.check_known(&PadAndSmooth.info(), &PARAMETERS)?;
        let d = ImproveOptions::default();
        let pad = match params.0.get("pad").map(String::as_str) {
            None | Some("true") => PadMode::WhereItHelps,
            Some("false") => PadMode::Never,
            Some("always") => PadMode::Always,
            Some(other) => {
                return Err(StageError::invalid_parameter(format!(
                    "pad = {other:?} must be true (where it helps), always or false"
                )));
            }
        };
        let o = ImproveOptions {
            pad,
            snap_creases: params.bool("snap_creases", d.snap_creases)?,
            reach_corners: params.bool("reach_corners", d.reach_corners)?,
            smooth: params.bool("smooth", d.smooth)?,
            depth: params.f64("depth", d.depth)?,
            feature_angle_deg: params.f64("feature_angle", d.feature_angle_deg)?,
            smoothing: SmoothOptions {
                iterations: params.usize("iterations", d.smoothing.iterations)?,
                floor: params.f64("floor", d.smoothing.floor)?,
                ..d.smoothing
            },
            ascent: AscentOptions {
                rounds: params.usize("raise_rounds", d.ascent.rounds)?,
                below: params.f64("raise_below", d.ascent.below)?,
                ..d.ascent
            },
            mean_rounds: params.usize("mean_rounds", d.mean_rounds)?,
            volume_slack: params.f64("volume_slack", d.volume_slack)?,
        };
        if !(o.depth > 0.0 && o.depth < 1.0) {
            return Err(StageError::out_of_range(
                "depth",
                o.depth,
                "must lie in (0, 1) boundary edge lengths",
            ));
        }
        if !(o.smoothing.floor >= 0.0 && o.smoothing.floor < 1.0) {
            return Err(StageError::out_of_range(
                "floor",
                o.smoothing.floor,
                "must lie in [0, 1)",
            ));
        }
        if !(o.ascent.below > 0.0 && o.ascent.below <= 1.0) {
            return Err(StageError::out_of_range(
                "raise_below",
                o.ascent.below,
                "must lie in (0, 1]",
            ));
        }
        if !(o.volume_slack >= 0.0 && o.volume_slack <= 1.0) {
            return Err(StageError::out_of_range(
                "volume_slack",
                o.volume_slack,
                "must lie in [0, 1]",
            ));
        }
        if !(o.feature_angle_deg >= 0.0 && o.feature_angle_deg <= 180.0) {
            return Err(StageError::out_of_range(
                "feature_angle",
                o.feature_angle_deg,
                "must lie in [0, 180] degrees",
            ));
        }
        Ok(o)
    }
}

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

fn finite(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// Mean scaled Jacobian of a good mesh: a candidate whose worst hex reaches
/// the target and whose mean reaches this beats one whose mean does not.
pub const GOOD_MEAN: f64 = 0.93;

/// The first part of [`choice_key`] of a candidate that reaches both targets.
const BOTH_TARGETS: u8 = 2;

/// What candidates are compared by, the larger the better: the targets
/// reached (none; the worst hex at `target`; that and a mean of
/// [`GOOD_MEAN`]), then the figure of the first target they miss (the worst
/// hex, or with the worst hex at the target the mean), and with both
/// reached the worst hex.
fn choice_key(min: f64, mean: f64, target: f64) -> (u8, f64) {
    let reached = match (min >= target, mean >= GOOD_MEAN) {
        (false, _) => 0,
        (true, false) => 1,
        (true, true) => BOTH_TARGETS,
    };
    (reached, if reached == 1 { mean } else { min })
}

fn mean_scaled_jacobian(hex: &HexMesh) -> f64 {
    let sj = hex_quality(hex).scaled_jacobian;
    sj.iter().sum::<f64>() / sj.len().max(1) as f64
}

fn min_scaled_jacobian(hex: &HexMesh) -> f64 {
    hex_quality(hex)
        .scaled_jacobian
        .into_iter()
        .fold(f64::INFINITY, f64::min)
}

fn smoothing_json(s: &Smoothing, diagonal: f64) -> Value {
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

fn snapping_json(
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

fn ascent_json(a: &Ascent) -> Value {
    json!({
        "rounds": a.rounds,
        "moves": a.moves,
        "crease_vertices": a.crease_vertices,
        "min_scaled_jacobian": [finite(a.min_scaled_jacobian[0]), finite(a.min_scaled_jacobian[1])],
        "hexes_below": a.below,
    })
}

/// One candidate: the mesh, its worst scaled Jacobian and what was done.
struct Candidate {
    hex: HexMesh,
    min: f64,
    mean: f64,
    padding: Value,
    smoothing: Value,
    ascent: Value,
}

impl Candidate {
    /// What it is ranked by ([`choice_key`]).
    fn key(&self, target: f64) -> (u8, f64) {
        choice_key(self.min, self.mean, target)
    }

    /// The layer it got.
    fn layer(&self) -> LayerKind {
        match &self.padding {
            Value::Null => LayerKind::None,
            p if p["local"] == json!(true) => LayerKind::Local,
            _ => LayerKind::Whole,
        }
    }
}

/// Which boundary layer a candidate got.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LayerKind {
    None,
    Local,
    Whole,
}

/// The boundary layer a candidate gets.
#[derive(Clone, Copy)]
enum Layer<'a> {
    None,
    /// Under the marked boundary quads only (`local_padding`).
    Local(&'a [[usize; 4]], &'a [bool]),
    Whole,
}

fn candidate(
    raw: &HexMesh,
    layer: Layer,
    surface: &Surface,
    diagonal: f64,
    options: &ImproveOptions,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Candidate, StageError> {
    let padding = match layer {
        Layer::None => None,
        Layer::Whole => Some(pad(raw, options.depth, options.smoothing.floor)),
        Layer::Local(quads, selected) => Some(pad_quads(
            raw,
            quads,
            selected,
            options.depth,
            options.smoothing.floor,
        )),
    };
    let (mut hex, padding) = match padding {
        Some(p) => {
            let info = json!({
                "new_hexes": p.boundary_quads,
                "new_vertices": p.new_vertices,
                "shortened_moves": p.shortened_moves,
                "local": matches!(layer, Layer::Local(..)),
            });
            (p.hex, info)
        }
        None => (raw.clone(), Value::Null),
    };
    cancelled()?;
    let smoothing = if options.smooth {
        let s = smooth(&mut hex, Some(surface), &options.smoothing, cancelled)?;
        smoothing_json(&s, diagonal)
    } else {
        Value::Null
    };
    // The worst hexes of each candidate are raised before they are compared;
    // a flat hex waits for the release in `improve`, since the ascent cannot
    // open it and its moves would pin the release.
    let mut min = min_scaled_jacobian(&hex);
    let mut ascent = Value::Null;
    if options.smooth && options.ascent.rounds > 0 && min > RELEASE_BELOW {
        let a = raise_minimum(&mut hex, Some(surface), &options.ascent, cancelled)?;
        min = a.min_scaled_jacobian[1];
        ascent = ascent_json(&a);
    }
    Ok(Candidate {
        min,
        mean: mean_scaled_jacobian(&hex),
        hex,
        padding,
        smoothing,
        ascent,
    })
}

/// The candidates of `layers`, built on threads side by side, in that order.
fn side_by_side<'a>(
    layers: &[Layer<'a>],
    build: &(dyn Fn(Layer<'a>) -> Result<Candidate, StageError> + Sync),
) -> Result<Vec<Candidate>, StageError> {
    std::thread::scope(|scope| {
        let others: Vec<_> = layers[1..]
            .iter()
            .map(|&layer| scope.spawn(move || build(layer)))
            .collect();
        let mut all = vec![build(layers[0])];
        all.extend(others.into_iter().map(|t| {
            t.join().unwrap_or_else(|_| {
                Err(StageError::Failed("padding and smoothing panicked".into()))
            })
        }));
        all.into_iter().collect()
    })
}

/// The unpadded and the `local` candidate side by side, and the whole
/// layer only when neither reaches both targets: its wedges at every convex
/// edge cost the mean (on the shared and cad models it never won against a
/// candidate that did). So as not to wait for the local candidate, the whole
/// layer starts on the unpadded candidate's thread once that one falls short,
/// and is cancelled when the local one reaches both targets; whatever the
/// timing, it counts only when neither did.
fn with_whole_if_needed<'a>(
    build: &(
         dyn Fn(Layer<'a>, &dyn Fn() -> Result<(), StageError>) -> Result<Candidate, StageError>
             + Sync
     ),
    local: Layer<'a>,
    target: f64,
    cancelled: &(dyn Fn() -> Result<(), StageError> + Sync),
) -> Result<Vec<Candidate>, StageError> {
    let reached = |c: &Result<Candidate, StageError>| {
        c.as_ref().is_ok_and(|c| c.key(target).0 == BOTH_TARGETS)
    };
    let enough = AtomicBool::new(false);
    let (unpadded, local, whole) = std::thread::scope(|scope| {
        let local = scope.spawn(|| {
            let c = build(local, cancelled);
            if reached(&c) {
                enough.store(true, Ordering::Relaxed);
            }
            c
        });
        let unpadded = build(Layer::None, cancelled);
        let whole = (!reached(&unpadded)).then(|| {
            let not_needed = || {
                cancelled()?;
                if enough.load(Ordering::Relaxed) {
                    Err(StageError::Cancelled)
                } else {
                    Ok(())
                }
            };
            build(Layer::Whole, &not_needed)
        });
        let local = local
            .join()
            .unwrap_or_else(|_| Err(StageError::Failed("padding and smoothing panicked".into())));
        (unpadded, local, whole)
    });
    cancelled()?;
    let needed = !reached(&unpadded) && !reached(&local);
    let mut built = vec![unpadded?, local?];
    if needed {
        built.push(whole.expect("started when the unpadded one fell short")?);
    }
    Ok(built)
}

/// The candidates of `raw` (see the module comment), the best of them and
/// what each reached (the report's `candidates`); with `only`, the
/// candidate of that layer alone (a local one where `raw` has a part of the
/// boundary to pad, else all).
fn best_candidate(
    raw: &HexMesh,
    raw_min: f64,
    surface: &Surface,
    diagonal: f64,
    options: &ImproveOptions,
    only: Option<LayerKind>,
    cancelled: &(dyn Fn() -> Result<(), StageError> + Sync),
) -> Result<(Candidate, serde_json::Map<String, Value>), StageError> {
    let build_with = |layer: Layer, cancelled: &dyn Fn() -> Result<(), StageError>| {
        candidate(raw, layer, surface, diagonal, options, cancelled)
    };
    let build = |layer: Layer| build_with(layer, cancelled);
    // The first candidate, and the padded ones when they compete with it.
    // Smoothing never lowers the minimum: from a raw minimum at the target
    // the unpadded result reaches it too and the layer is never tried.
    // Otherwise all may be needed, so they are built side by side.
    let boundary_quads;
    let local;
    let candidates: Vec<Candidate> = match (options.pad, only) {
        (PadMode::Never, _) | (_, Some(LayerKind::None)) => vec![build(Layer::None)?],
        (PadMode::Always, _) | (_, Some(LayerKind::Whole)) => vec![build(Layer::Whole)?],
        (PadMode::WhereItHelps, None) if raw_min >= options.smoothing.target => {
            vec![build(Layer::None)?]
        }
        (PadMode::WhereItHelps, _) => {
            boundary_quads = hex_boundary(raw).quads;
            let poor: Vec<bool> = hex_quality(raw)
                .scaled_jacobian
                .iter()
                .map(|&q| q < options.smoothing.target)
                .collect();
            local = quads_to_pad(raw, &boundary_quads, &poor, options.feature_angle_deg);
            // All compete after the ascent: an unpadded mesh the ascent
            // lifts past the target can still lose to the layer (the knot:
            // 0.59 against 0.81, mean 0.73 against 0.94).
            match &local {
                None => side_by_side(&[Layer::None, Layer::Whole], &build)?,
                Some(selected) if only == Some(LayerKind::Local) => {
                    vec![build(Layer::Local(&boundary_quads, selected))?]
                }
                Some(selected) => {
                    let local = Layer::Local(&boundary_quads, selected);
                    with_whole_if_needed(&build_with, local, options.smoothing.target, cancelled)?
                }
            }
        }
    };
    let mut tried = serde_json::Map::new();
    for c in &candidates {
        let name = match c.layer() {
            LayerKind::None => "unpadded",
            LayerKind::Local => "locally_padded",
            LayerKind::Whole => "padded",
        };
        tried.insert(format!("{name}_min_scaled_jacobian"), finite(c.min));
        tried.insert(format!("{name}_mean_scaled_jacobian"), finite(c.mean));
    }
    let target = options.smoothing.target;
    let best = candidates
        .into_iter()
        .reduce(|best, c| {
            if c.key(target) > best.key(target) {
                c
            } else {
                best
            }
        })
        .expect("at least one candidate");
    Ok((best, tried))
}

/// Flat even with the layer: the last resort lets the boundary of those
/// hexes leave the surface a little (`smoothing::release_flat`), then the
/// ascent the flat hexes held back raises them, the released vertices
/// moving too; should that take the boundary beyond what a valid mesh
/// allows, the ascent runs again with them where the release left them.
/// The report's `release` section (null without a release).
fn release_and_raise(
    best: &mut Candidate,
    input: &polycube_mesh::TetMesh,
    surface: &Surface,
    diagonal: f64,
    options: &ImproveOptions,
    cancelled: &(dyn Fn() -> Result<(), StageError> + Sync),
) -> Result<Value, StageError> {
    if !options.smooth || best.min > RELEASE_BELOW {
        return Ok(Value::Null);
    }
    let r = release_flat(&mut best.hex, Some(surface), &options.smoothing, cancelled)?;
    best.min = min_scaled_jacobian(&best.hex);
    let release = json!({
        "released_vertices": r.released_vertices,
        "max_release_distance_rel": finite(r.max_release_distance / diagonal),
        "min_scaled_jacobian": finite(best.min),
    });
    if options.ascent.rounds > 0 {
        let released = best.hex.clone();
        let mut a = raise_minimum(&mut best.hex, Some(surface), &options.ascent, cancelled)?;
        if relative_hausdorff(&best.hex, input) > HAUSDORFF_TOLERANCE {
            best.hex = released;
            let held = AscentOptions {
                move_released: false,
                ..options.ascent
            };
            a = raise_minimum(&mut best.hex, Some(surface), &held, cancelled)?;
        }
        best.min = a.min_scaled_jacobian[1];
        best.ascent = ascent_json(&a);
    }
    Ok(release)
}

/// The volume of `hex` over `input` (the input's volume).
fn volume_ratio(hex: &HexMesh, input: f64) -> f64 {
    (0..hex.hexes.len())
        .map(|h| hex_volume(&hex.hexes[h].map(|v| hex.positions[v])))
        .sum::<f64>()
        / input
}

/// When the chosen mesh's mean scaled Jacobian is below [`GOOD_MEAN`], the
/// mean ascent ([`raise_mean`], `options.mean_rounds` rounds at most) on
/// it, its volume held within `options.volume_slack` of the input's or, if
/// it is off by more, no further off; the report's `mean_ascent` section
/// (null when it did not run).
fn raise_mean_if_low(
    best: &mut Candidate,
    input: &polycube_mesh::TetMesh,
    surface: &Surface,
    options: &ImproveOptions,
    cancelled: &(dyn Fn() -> Result<(), StageError> + Sync),
) -> Result<Value, StageError> {
    best.mean = mean_scaled_jacobian(&best.hex);
    if !options.smooth || options.mean_rounds == 0 || best.mean >= GOOD_MEAN {
        return Ok(Value::Null);
    }
    let mean_options = AscentOptions {
        rounds: options.mean_rounds,
        ..options.ascent
    };
    // The chord balance after it corrects a volume off by more than the
    // slack, so the ascent takes it no further than that.
    let guard = VolumeGuard {
        input: input.volume(),
        slack: options.volume_slack,
    };
    let before = volume_ratio(&best.hex, guard.input);
    let a = raise_mean(
        &mut best.hex,
        Some(surface),
        &mean_options,
        Some(guard),
        cancelled,
    )?;
    best.min = a.min_scaled_jacobian[1];
    best.mean = a.mean_scaled_jacobian[1];
    Ok(json!({
        "rounds": a.rounds,
        "moves": a.moves,
        "mean_scaled_jacobian": [finite(a.mean_scaled_jacobian[0]), finite(a.mean_scaled_jacobian[1])],
        "min_scaled_jacobian": [finite(a.min_scaled_jacobian[0]), finite(a.min_scaled_jacobian[1])],
        "volume_ratio": [finite(before), finite(volume_ratio(&best.hex, guard.input))],
    }))
}

/// The volume error of the written mesh below which its boundary vertices
/// stay on the input surface: half the verdict's tolerance.
pub const DEFAULT_VOLUME_SLACK: f64 = 0.01;

/// The chords of `best` balanced ([`balance_chords`]) when its volume is
/// off the input's by more than `options.volume_slack`; the worst hex is
/// kept. The report's `chord_balance` section.
fn balance_if_off(
    best: &mut Candidate,
    input: &polycube_mesh::TetMesh,
    surface: &Surface,
    diagonal: f64,
    options: &ImproveOptions,
) -> Value {
    let volume = |hex: &HexMesh| volume_ratio(hex, input.volume());
    let before = volume(&best.hex);
    // A slack of 1 turns the balance off, however far off the volume is.
    let applied = options.volume_slack < 1.0 && (before - 1.0).abs() > options.volume_slack;
    let mut b = ChordBalance::default();
    let mut after = before;
    if applied {
        b = balance_chords(&mut best.hex, &SurfaceQuery::new(surface), best.min);
        after = volume(&best.hex);
        best.min = min_scaled_jacobian(&best.hex);
        best.mean = mean_scaled_jacobian(&best.hex);
    }
    json!({
        "applied": applied,
        "moved_vertices": b.moved_vertices,
        "held_vertices": b.held_vertices,
        "max_offset_rel": finite(b.max_offset / diagonal),
        "volume_ratio": [finite(before), finite(after)],
    })
}

/// What [`improve`] made: the final mesh and its two report sections.
#[derive(Debug, Clone)]
pub struct Improved {
    /// The final hex mesh.
    pub hex: HexMesh,
    /// The `improve_hex` section: raw and final figures side by side, what was tried.
    pub section: Value,
    /// The `hex` section of the final mesh ([`hex_section`]).
    pub hex_section: Value,
}

/// The raw mesh's figures and worst scaled Jacobian: from the report's
/// `extraction` section when it is there (extraction measured the same mesh,
/// Hausdorff distance included), else measured now.
fn raw_figures(state: &PipelineState, raw: &HexMesh) -> (Value, f64) {
    if let Some(figures) = state.report.get("extraction").and_then(figures_of_section)
        && figures["hexes"].as_u64() == Some(raw.hexes.len() as u64)
    {
        let min = figures["min_scaled_jacobian"].as_f64().unwrap_or(f64::NAN);
        return (figures, min);
    }
    let q = quality_report(raw, state.mesh.mesh());
    (figures(&q), q.scaled_jacobian.min)
}

/// What [`improve`] starts every mesh from.
struct Start<'a> {
    state: &'a PipelineState,
    raw: &'a HexMesh,
    raw_min: f64,
    surface: &'a Surface,
    diagonal: f64,
    options: &'a ImproveOptions,
    cancelled: &'a (dyn Fn() -> Result<(), StageError> + Sync),
}

/// Seconds spent, as the section's `time_s` gives them.
#[derive(Debug, Default)]
struct Times {
    snapping: f64,
    improve: f64,
    report: f64,
}

/// A mesh [`improve`] may write: how it was made, the snap it started
/// from, and its `hex` section and quality report once measured.
struct Chosen {
    outcome: Outcome,
    snapping: CreaseSnapping,
    measured: Option<(Value, QualityReport)>,
}

/// What [`Start::improve_snapped`] made of one start.
struct Outcome {
    best: Candidate,
    tried: serde_json::Map<String, Value>,
    snap_kept: bool,
    release: Value,
}

impl Start<'_> {
    /// The mesh made from `raw` snapped as `snapping` says (`snapped`: the
    /// snapped mesh, none when the snap moved nothing); `only` as in
    /// [`best_candidate`].
    fn chosen(
        &self,
        snapping: CreaseSnapping,
        snapped: Option<&HexMesh>,
        only: Option<LayerKind>,
        times: &mut Times,
    ) -> Result<Chosen, StageError> {
        let start = Instant::now();
        let outcome = self.improve_snapped(snapped, only)?;
        times.improve += start.elapsed().as_secs_f64();
        (self.cancelled)()?;
        Ok(Chosen {
            outcome,
            snapping,
            measured: None,
        })
    }

    /// The `hex` section and quality report of `hex`.
    fn measurement(&self, hex: &HexMesh, times: &mut Times) -> (Value, QualityReport) {
        let start = Instant::now();
        let input = self.state.mesh.mesh();
        let measured = hex_section(hex, input, self.state.report.get("extraction"));
        times.report += start.elapsed().as_secs_f64();
        measured
    }

    /// `chosen`'s `hex` section and quality report, measured once.
    fn measure<'c>(&self, chosen: &'c mut Chosen, times: &mut Times) -> &'c (Value, QualityReport) {
        let hex = &chosen.outcome.best.hex;
        chosen
            .measured
            .get_or_insert_with(|| self.measurement(hex, times))
    }

    /// The best candidate of the snapped mesh (or of `raw` without one), the
    /// unsnapped mesh's competing when the snapped one misses the target,
    /// then the release.
    fn improve_snapped(
        &self,
        snapped: Option<&HexMesh>,
        only: Option<LayerKind>,
    ) -> Result<Outcome, StageError> {
        let (raw, raw_min, surface, diagonal) =
            (self.raw, self.raw_min, self.surface, self.diagonal);
        let (options, cancelled) = (self.options, self.cancelled);
        let input = self.state.mesh.mesh();
        let (mut best, mut tried) = match snapped {
            Some(mesh) => {
                let min = min_scaled_jacobian(mesh);
                best_candidate(mesh, min, surface, diagonal, options, only, cancelled)?
            }
            None => best_candidate(raw, raw_min, surface, diagonal, options, only, cancelled)?,
        };
        // The snap fixes vertices on creases, and those can hold the layer
        // and the ascent back elsewhere (rocker at 57K tets: 0.30 against
        // 0.38); when the worst hex misses the target, the extracted mesh
        // competes too.
        let target = options.smoothing.target;
        let mut snap_kept = snapped.is_some();
        if snap_kept && best.min < target {
            let (unsnapped, _) =
                best_candidate(raw, raw_min, surface, diagonal, options, only, cancelled)?;
            tried.insert(
                "without_snapping_min_scaled_jacobian".into(),
                finite(unsnapped.min),
            );
            if unsnapped.key(target) > best.key(target) {
                best = unsnapped;
                snap_kept = false;
            }
        }
        let release = release_and_raise(&mut best, input, surface, diagonal, options, cancelled)?;
        Ok(Outcome {
            best,
            tried,
            snap_kept,
            release,
        })
    }

    /// Where `chosen`'s boundary is farther off the input than the
    /// Hausdorff target and a crease left cut across is off by more, the
    /// mesh whose snap takes that crease's path end to its corner
    /// ([`snap_to_creases_reaching`]) competes; it replaces `chosen` when
    /// [`far_is_better`]. The candidates' figures get its own either way.
    fn reach_corners(&self, chosen: &mut Chosen, times: &mut Times) -> Result<FarSnap, StageError> {
        let options = self.options;
        let beyond = HAUSDORFF_TARGET * self.diagonal;
        let mut far = FarSnap::default();
        if !(options.snap_creases
            && options.reach_corners
            && chosen.snapping.worst_left.is_some_and(|w| w.0 > beyond)
            && self.measure(chosen, times).1.hausdorff_relative() > HAUSDORFF_TARGET)
        {
            return Ok(far);
        }
        let start = Instant::now();
        let mut mesh = self.raw.clone();
        let reaching = snap_to_creases_reaching(&mut mesh, self.surface, beyond);
        times.snapping += start.elapsed().as_secs_f64();
        far.tried = true;
        far.snapped = reaching.far_snapped;
        if !reaching.far_snapped {
            return Ok(far);
        }
        // The snap moves the vertices along one crease; only the layer that
        // won without it is tried with it (the quality bench's two rocker
        // rows: 2.8 s of CPU instead of 3.4, the same meshes).
        let layer = chosen.outcome.best.layer();
        let mut other = self.chosen(reaching, Some(&mesh), Some(layer), times)?;
        let near = &self.measure(chosen, times).1;
        let far_quality = &self.measure(&mut other, times).1;
        far.hausdorff_rel = [near.hausdorff_relative(), far_quality.hausdorff_relative()];
        far.kept = far_is_better(near, far_quality);
        let mut tried = std::mem::take(&mut chosen.outcome.tried);
        let sj = &far_quality.scaled_jacobian;
        for (key, value) in [("min", sj.min), ("mean", sj.mean)] {
            tried.insert(
                format!("reaching_corners_{key}_scaled_jacobian"),
                finite(value),
            );
        }
        if far.kept {
            std::mem::swap(chosen, &mut other);
        }
        chosen.outcome.tried = tried;
        Ok(far)
    }
}

/// The Hausdorff distance of the written mesh issue 11 asks for, a fraction
/// of the bounding-box diagonal (the verdict allows twice as much).
pub const HAUSDORFF_TARGET: f64 = 0.01;

/// Whether the retry that snaps the worst crease's ends to its corners was
/// made, moved anything, was kept, and the Hausdorff distance of the
/// written mesh without and with it.
#[derive(Debug, Default)]
struct FarSnap {
    tried: bool,
    snapped: bool,
    kept: bool,
    hausdorff_rel: [f64; 2],
}

/// Whether the mesh of the far snap (`far`) beats the usual one (`near`):
/// it must bring the Hausdorff distance within [`HAUSDORFF_TARGET`], which
/// `near` misses, and lose no more than [`SAME_FIGURE`] of the worst or the
/// mean scaled Jacobian (the worst hex first: rocker at 1974 hexes keeps
/// its 0.320 and its 1.21% rather than 0.309 and 0.92%; rocker at its
/// default size gets 0.73% for the same worst hex and a mean 0.0006 lower).
/// A mesh whose distance is within the target never gets here.
fn far_is_better(near: &QualityReport, far: &QualityReport) -> bool {
    let (n, f) = (&near.scaled_jacobian, &far.scaled_jacobian);
    near.hausdorff_relative() > HAUSDORFF_TARGET
        && far.hausdorff_relative() <= HAUSDORFF_TARGET
        && f.min >= n.min - SAME_FIGURE
        && f.mean >= n.mean - SAME_FIGURE
}

/// A change of a scaled Jacobian figure too small to count as a loss: a
/// thousandth, the precision the quality bench prints (the same worst hex
/// reached by another smoothing path differs by 5e-10 on rocker).
const SAME_FIGURE: f64 = 1e-3;

/// Pads and smooths `raw` against the input of `state` (see the module
/// comment for when it pads); the final mesh and its sections.
pub fn improve(
    state: &PipelineState,
    raw: &HexMesh,
    options: &ImproveOptions,
    cancelled: &(dyn Fn() -> Result<(), StageError> + Sync),
) -> Result<Improved, StageError> {
    let input = state.mesh.mesh();
    let mut times = Times::default();
    let start = Instant::now();
    let (raw_figures, raw_min) = raw_figures(state, raw);
    times.report = start.elapsed().as_secs_f64();
    cancelled()?;
    let surface = Surface::of_input(input, options.feature_angle_deg);
    let diagonal = bounding_box_diagonal(input);

    let start = Instant::now();
    let mut snapping = CreaseSnapping::default();
    let mut snapped = None;
    if options.snap_creases {
        let mut mesh = raw.clone();
        snapping = snap_to_creases(&mut mesh, &surface);
        snapped = (snapping.moved_vertices > 0).then_some(mesh);
    }
    times.snapping = start.elapsed().as_secs_f64();
    cancelled()?;
    let from = Start {
        state,
        raw,
        raw_min,
        surface: &surface,
        diagonal,
        options,
        cancelled,
    };
    let mut chosen = from.chosen(snapping, snapped.as_ref(), None, &mut times)?;
    let far = from.reach_corners(&mut chosen, &mut times)?;
    // The mean ascent and the chord balance last, on the mesh chosen: the
    // ascent would slide the balanced vertices back onto the surface.
    let start = Instant::now();
    let best = &mut chosen.outcome.best;
    let mean_ascent = raise_mean_if_low(best, input, &surface, options, cancelled)?;
    let chord_balance = balance_if_off(best, input, &surface, diagonal, options);
    if !mean_ascent.is_null() || chord_balance["applied"] == json!(true) {
        chosen.measured = None;
    }
    times.improve += start.elapsed().as_secs_f64();
    cancelled()?;
    let (hex_section, quality) = match chosen.measured.take() {
        Some(measured) => measured,
        None => from.measurement(&chosen.outcome.best.hex, &mut times),
    };
    let Chosen {
        outcome, snapping, ..
    } = chosen;
    let best = outcome.best;
    let section = json!({
        "enabled": true,
        "padded": !best.padding.is_null(),
        "smoothed": options.smooth,
        "raw": raw_figures,
        "final": figures(&quality),
        "crease_snapping": snapping_json(&snapping, options.snap_creases, outcome.snap_kept, &far, diagonal),
        "candidates": outcome.tried,
        "padding": best.padding,
        "smoothing": best.smoothing,
        "worst_hex_ascent": best.ascent,
        "release": outcome.release,
        "mean_ascent": mean_ascent,
        "chord_balance": chord_balance,
        "parameters": {
            "pad": match options.pad {
                PadMode::Never => "false",
                PadMode::WhereItHelps => "true",
                PadMode::Always => "always",
            },
            "snap_creases": options.snap_creases,
            "reach_corners": options.reach_corners,
            "depth": options.depth,
            "iterations": options.smoothing.iterations,
            "raise_rounds": options.ascent.rounds,
            "raise_below": options.ascent.below,
            "mean_rounds": options.mean_rounds,
            "floor": options.smoothing.floor,
            "target": options.smoothing.target,
            "feature_angle": options.feature_angle_deg,
            "volume_slack": options.volume_slack,
        },
        "histogram": histogram_json(&quality.quality),
        "time_s": {
            "crease_snapping": times.snapping,
            "padding_and_smoothing": times.improve,
            "quality_report": times.report,
        },
    });
    Ok(Improved {
        hex: best.hex,
        section,
        hex_section,
    })
}

/// The built-in `improve_hex` stage. Parameters: `enabled` (default true;
/// false passes the extracted mesh through and reports it), `pad` (true:
/// where it helps; always; false), `smooth` (true), `iterations` (40 sweeps,
/// the first 8 to 16 over the whole mesh), `depth` (0.3 boundary edge lengths),
/// `floor` (0.1), `feature_angle` (35 degrees).
pub struct PadAndSmooth;

impl Stage for PadAndSmooth {
    fn info(&self) -> StageInfo {
        StageInfo::builtin(
            StageKind::ImproveHex,
            "pad-and-smooth",
            env!("CARGO_PKG_VERSION"),
        )
    }

    fn parameters(&self) -> Option<&'static [ParamSpec]> {
        Some(&PARAMETERS)
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        let options = ImproveOptions::from_params(params)?;
        let enabled = params.bool("enabled", true)?;
        let raw = state.hex.clone().ok_or_else(|| {
            StageError::precondition("stage improve_hex needs a hex mesh: run ExtractHex first")
        })?;
        let mut next = state.clone();
        if !enabled {
            // The mesh passes through: `hex` already describes it.
            let (q, _) = raw_figures(state, &raw);
            next.report.insert(
                "improve_hex".into(),
                json!({"enabled": false, "raw": q.clone(), "final": q}),
            );
            return Ok(next);
        }
        ctx.progress(Some(0.0), "padding and smoothing the hex mesh");
        let flag = ctx.cancel_flag();
        let cancelled = || {
            if flag.load(std::sync::atomic::Ordering::Relaxed) {
                Err(StageError::Cancelled)
            } else {
                Ok(())
            }
        };
        let improved = improve(state, &raw, &options, &cancelled)?;
        ctx.progress(
            Some(1.0),
            format!(
                "{} hexes, min scaled Jacobian {}",
                improved.hex.hexes.len(),
                improved.section["final"]["min_scaled_jacobian"]
            ),
        );
        next.hex = Some(Arc::new(improved.hex));
        next.report.insert("improve_hex".into(), improved.section);
        next.report.insert("hex".into(), improved.hex_section);
        Ok(next)
    }
}

#[cfg(test)]
mod choice_tests {
    use super::choice_key;

    #[test]
    fn targets_reached_first_then_the_first_missed_then_the_worst_hex() {
        // Rocker: the local layer reaches both targets, the whole one only the first.
        assert!(choice_key(0.358, 0.933, 0.3) > choice_key(0.401, 0.897, 0.3));
        // Hollow box: all reach both; the best worst hex wins over a better mean.
        assert!(choice_key(0.696, 0.976, 0.3) > choice_key(0.606, 0.986, 0.3));
        // Rocker at 1329 hexes: the local layer, 0.321 / 0.910, and the
        // whole one, 0.352 / 0.864, reach the worst hex's target only; the
        // mean, the target they miss, decides.
        assert!(choice_key(0.321, 0.910, 0.3) > choice_key(0.352, 0.864, 0.3));
        // Below the target only the worst hex counts.
        assert!(choice_key(0.2, 0.90, 0.3) > choice_key(0.1, 0.99, 0.3));
        assert!(choice_key(0.31, 0.5, 0.3) > choice_key(0.29, 0.99, 0.3));
    }
}
