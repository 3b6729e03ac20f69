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
//! then misses the target, the unsnapped mesh's candidate with the layer
//! that won competes too.
//! When the written mesh then misses the Hausdorff target, the mesh whose
//! snap also takes the worst left crease's path end to its corner competes
//! (`reach_corners`, in `far_snap`: made on a thread of its own beside the
//! usual candidates). Last, on the mesh chosen,
//! the mean ascent where its mean misses [`GOOD_MEAN`] ([`raise_mean`]) and
//! the chord balance where its volume is off.

mod far_snap;

use std::sync::Arc;
use std::time::Instant;

use polycube_hexex::quality_report::hex_volume;
use polycube_hexex::{
    QualityReport, bounding_box_diagonal, hex_section, histogram_json, quality_report,
};
use polycube_mesh::HexMesh;
use polycube_pipeline::{
    ParamSpec, Params, PipelineState, RunContext, Stage, StageError, StageInfo, StageKind,
};
use serde_json::{Value, json};

use crate::candidates::{
    Candidate, GOOD_MEAN, LayerKind, best_candidate, mean_scaled_jacobian, min_scaled_jacobian,
    release_and_raise,
};
use crate::chord_balance::{ChordBalance, balance_chords};
use crate::crease_snapping::{CreaseSnapping, snap_to_creases};
use crate::figures::{figures, figures_of_section, finite, snapping_json};
use crate::options::{ImproveOptions, PARAMETERS, PadMode};
use crate::surface::{Surface, SurfaceQuery};
use crate::worst_hex::{AscentOptions, VolumeGuard, raise_mean};
pub(crate) use far_snap::FarSnap;
pub use far_snap::HAUSDORFF_TARGET;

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
#[derive(Clone, Copy)]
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
    /// The report's `mean_ascent` section once the mean ascent has run on it.
    mean_ascent: Option<Value>,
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
            mean_ascent: None,
        })
    }

    /// [`raise_mean_if_low`] on `best`: its `mean_ascent` section.
    fn raise_mean(&self, best: &mut Candidate) -> Result<Value, StageError> {
        let input = self.state.mesh.mesh();
        raise_mean_if_low(best, input, self.surface, self.options, self.cancelled)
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
    /// unsnapped mesh's (with the layer that won) competing when the snapped
    /// one misses the target, then the release.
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
        // competes too, with the layer that won on the snapped one: the
        // snap moves vertices along a few creases, not where the layer goes
        // (ribbed_bracket: the unpadded mesh wins both ways, and its two
        // padded candidates cost 1.1-1.3 s each).
        let target = options.smoothing.target;
        let mut snap_kept = snapped.is_some();
        if snap_kept && best.min < target {
            let layer = only.or(Some(best.layer()));
            let (unsnapped, _) =
                best_candidate(raw, raw_min, surface, diagonal, options, layer, cancelled)?;
            tried.insert(
                "without_snapping_min_scaled_jacobian".into(),
                finite(unsnapped.min),
            );
            tried.insert(
                "without_snapping_layer".into(),
                unsnapped.layer().name().into(),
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
}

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
    let (mut chosen, far) = from.chosen_and_far(snapping, snapped.as_ref(), &mut times)?;
    // The mean ascent and the chord balance last, on the mesh chosen: the
    // ascent would slide the balanced vertices back onto the surface.
    let start = Instant::now();
    let mean_ascent = match chosen.mean_ascent.take() {
        Some(section) => section,
        None => from.raise_mean(&mut chosen.outcome.best)?,
    };
    let best = &mut chosen.outcome.best;
    let chord_balance = balance_if_off(best, input, &surface, diagonal, options);
    if !mean_ascent.is_null() || chord_balance["applied"] == json!(true) {
        chosen.measured = None;
    }
    times.improve += start.elapsed().as_secs_f64();
    cancelled()?;
    let (hex_section, final_figures, histogram) = match unchanged_section(state, raw, &chosen) {
        Some(section) => {
            let histogram = section["histogram"].clone();
            (section, raw_figures.clone(), histogram)
        }
        None => {
            let (section, quality) = match chosen.measured.take() {
                Some(measured) => measured,
                None => from.measurement(&chosen.outcome.best.hex, &mut times),
            };
            (section, figures(&quality), histogram_json(&quality.quality))
        }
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
        "final": final_figures,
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
        "histogram": histogram,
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

/// The `hex` section of a `chosen` mesh that is the extracted mesh bit for
/// bit (nothing moved: a cube's grid is already perfect): extraction's own,
/// which measured that very mesh, its `time_s` saying that no quality report
/// ran again. `None` where the mesh changed or extraction left no section
/// of it.
fn unchanged_section(state: &PipelineState, raw: &HexMesh, chosen: &Chosen) -> Option<Value> {
    let extraction = state.report.get("extraction")?;
    let same = chosen.outcome.best.hex == *raw
        && extraction["hexes"].as_u64() == Some(raw.hexes.len() as u64)
        && extraction.get("histogram").is_some();
    if !same {
        return None;
    }
    let mut section = extraction.clone();
    section["time_s"] = json!({"quality_report": 0.0});
    Some(section)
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
