//! The candidates `improve_hex` compares (Sec. 10): the extracted mesh
//! without a boundary layer, with one under the poor part of the boundary
//! and with one under all of it, each smoothed and raised, ranked by the
//! targets they reach; and the release of a best one that is still flat.

use std::sync::atomic::{AtomicBool, Ordering};

use polycube_hexex::{hex_boundary, hex_quality, relative_hausdorff};
use polycube_mesh::HexMesh;
use polycube_pipeline::StageError;
use polycube_pipeline::verdict::HAUSDORFF_TOLERANCE;
use serde_json::{Value, json};

use crate::figures::{ascent_json, finite, smoothing_json};
use crate::local_padding::quads_to_pad;
use crate::options::{ImproveOptions, PadMode};
use crate::padding::{pad, pad_quads};
use crate::smoothing::{RELEASE_BELOW, release_flat, smooth};
use crate::surface::Surface;
use crate::worst_hex::{AscentOptions, raise_minimum};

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

pub(crate) fn mean_scaled_jacobian(hex: &HexMesh) -> f64 {
    let sj = hex_quality(hex).scaled_jacobian;
    sj.iter().sum::<f64>() / sj.len().max(1) as f64
}

pub(crate) fn min_scaled_jacobian(hex: &HexMesh) -> f64 {
    hex_quality(hex)
        .scaled_jacobian
        .into_iter()
        .fold(f64::INFINITY, f64::min)
}

/// One candidate: the mesh, its worst scaled Jacobian and what was done.
pub(crate) struct Candidate {
    pub(crate) hex: HexMesh,
    pub(crate) min: f64,
    pub(crate) mean: f64,
    pub(crate) padding: Value,
    pub(crate) smoothing: Value,
    pub(crate) ascent: Value,
}

impl Candidate {
    /// What it is ranked by ([`choice_key`]).
    pub(crate) fn key(&self, target: f64) -> (u8, f64) {
        choice_key(self.min, self.mean, target)
    }

    /// The layer it got.
    pub(crate) fn layer(&self) -> LayerKind {
        match &self.padding {
            Value::Null => LayerKind::None,
            p if p["local"] == json!(true) => LayerKind::Local,
            _ => LayerKind::Whole,
        }
    }
}

/// Which boundary layer a candidate got.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LayerKind {
    None,
    Local,
    Whole,
}

impl LayerKind {
    /// The name the report's `candidates` give it.
    pub(crate) fn name(self) -> &'static str {
        match self {
            LayerKind::None => "unpadded",
            LayerKind::Local => "locally_padded",
            LayerKind::Whole => "padded",
        }
    }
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
pub(crate) fn best_candidate(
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
        let name = c.layer().name();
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
pub(crate) fn release_and_raise(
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
