//! The options of the `improve_hex` stage: the parameters it reads, their
//! defaults and the ranges it accepts.

use polycube_pipeline::{ParamSpec, ParamType, Params, Stage, StageError};

use crate::padding::DEFAULT_DEPTH;
use crate::smoothing::SmoothOptions;
use crate::stage::PadAndSmooth;
use crate::surface::DEFAULT_FEATURE_ANGLE;
use crate::worst_hex::AscentOptions;

/// Default most rounds of the mean ascent. Rocker at 1974 hexes (on the
/// mesh of its far snap, which was written then): 0.909 ->
/// 0.934, 0.937, 0.939 and 0.941 after 4, 6, 8 and 12 rounds, for 0.15,
/// 0.30, 0.29 and 0.46 s more in all (nut at 312 hexes: 0.923 -> 0.942,
/// 0.943, 0.944, 0.945); six reach [`GOOD_MEAN`](crate::GOOD_MEAN) on both with room.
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

/// Options of [`improve`](crate::improve).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImproveOptions {
    /// When to add the boundary layer.
    pub pad: PadMode,
    /// Snap hex edges onto the input creases the raw boundary cuts across
    /// ([`snap_to_creases`](crate::snap_to_creases)).
    pub snap_creases: bool,
    /// Where the written boundary misses
    /// [`HAUSDORFF_TARGET`](crate::HAUSDORFF_TARGET), also try the mesh of
    /// [`snap_to_creases_reaching`](crate::snap_to_creases_reaching) and
    /// keep it when it is better.
    pub reach_corners: bool,
    /// Make the mesh of `reach_corners` on a thread of its own while the
    /// usual candidates are made, with the layer they are expected to win
    /// with (else after them, with the layer that won): the same mesh either
    /// way, sooner on a second core. Not a stage parameter.
    pub far_ahead: bool,
    /// Smooth (else padding only).
    pub smooth: bool,
    /// Inward offset of the old boundary, in mean boundary edge lengths.
    pub depth: f64,
    /// Input edges sharper than this (degrees) are creases boundary vertices keep.
    pub feature_angle_deg: f64,
    /// The smoothing options (its `floor` also bounds the padding moves, its
    /// `target` decides whether padding is tried).
    pub smoothing: SmoothOptions,
    /// The worst-hex ascent after smoothing
    /// ([`raise_minimum`](crate::raise_minimum); 0 rounds: none).
    pub ascent: AscentOptions,
    /// Most rounds of the mean ascent ([`raise_mean`](crate::raise_mean)) on
    /// a chosen mesh whose mean is below [`GOOD_MEAN`](crate::GOOD_MEAN);
    /// 0: none.
    pub mean_rounds: usize,
    /// The volume error (a fraction of the input's) above which the
    /// boundary's chords are balanced
    /// ([`balance_chords`](crate::balance_chords)); 1: never.
    pub volume_slack: f64,
}

impl Default for ImproveOptions {
    fn default() -> Self {
        ImproveOptions {
            pad: PadMode::WhereItHelps,
            snap_creases: true,
            reach_corners: true,
            far_ahead: true,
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
            far_ahead: d.far_ahead,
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

/// The volume error of the written mesh below which its boundary vertices
/// stay on the input surface: half the verdict's tolerance.
pub const DEFAULT_VOLUME_SLACK: f64 = 0.01;
