//! The grid unit s of quantization (Sec. 8: "integral, or from sZ for a
//! scale factor s that controls the sizing").
//!
//! The user gives one of `scale` (s itself), `edge_length` (the target hex
//! edge, which is s since the map is near-isometric: grad f fits a rotation
//! field) or `hexes` (a target count: s = (V / hexes)^(1/3) with V the
//! volume of stage II's polycube domain). The default is the last with
//! [`DEFAULT_HEXES`]. Why volume: it is intrinsic, so a rotated or moved
//! input gets the same s (an axis-aligned bounding box would not), and
//! unlike a multiple of the mean tet edge length it does not depend on how
//! finely the input was tetrahedralized: the 4K- and 50K-tet versions of a
//! model get the same hex mesh resolution.
//!
//! Thin parts refine the default: every pair of walls facing each other
//! across a patch keeps at least one unit between them (the order
//! constraints), so a wall thinner than the unit gets one flattened layer.
//! The default unit is therefore at most the thinnest wall of stage II's
//! domain, so that layer is not flat, but no finer than half the volume's
//! unit (at most eight times the hexes): a part thinner than that is left to
//! the order constraints and, when the mesh comes out invalid, to the
//! pipeline's refinement. Gaps under an eighth of the volume's unit are not
//! walls but steps of a jagged patch border, and are not counted.

use polycube_pipeline::{ParamSpec, ParamType, Params, StageError};

/// Default target hex count: fine enough that each part of the shared
/// models gets a few layers, coarse enough for fast extraction.
pub const DEFAULT_HEXES: f64 = 3000.0;

/// Refuse scales promising more hexes than this (the extraction's default limit).
pub const MAX_HEXES: f64 = 2.0e7;

/// Where the scale came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScaleSource {
    /// The `scale` parameter.
    Scale,
    /// The `edge_length` parameter.
    EdgeLength,
    /// The `hexes` parameter.
    Hexes,
    /// [`DEFAULT_HEXES`].
    Default,
    /// The default, refined to the thinnest wall.
    ThinnestWall,
}

impl ScaleSource {
    /// Name for the report.
    pub fn name(self) -> &'static str {
        match self {
            ScaleSource::Scale => "scale",
            ScaleSource::EdgeLength => "edge_length",
            ScaleSource::Hexes => "hexes",
            ScaleSource::Default => "default",
            ScaleSource::ThinnestWall => "thinnest_wall",
        }
    }
}

/// The chosen grid unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    /// Model units per grid unit.
    pub unit: f64,
    /// Where it came from.
    pub source: ScaleSource,
    /// The hex count it aims at, `volume / unit^3`.
    pub target_hexes: f64,
}

/// The parameter names [`choose_scale`] reads.
pub const SCALE_PARAMS: [&str; 3] = ["scale", "edge_length", "hexes"];

/// The parameters [`choose_scale`] reads, for a stage's declared list: at
/// most one of them, the default from the volume and the thinnest wall.
pub const SCALE_PARAMETERS: [ParamSpec; 3] = [
    ParamSpec::new(
        "scale",
        ParamType::Float,
        "from the volume",
        "the grid unit in model units",
    ),
    ParamSpec::new(
        "edge_length",
        ParamType::Float,
        "from the volume",
        "the target hex edge length (the same as scale)",
    ),
    ParamSpec::new(
        "hexes",
        ParamType::Float,
        "3000",
        "the target hex count, from the polycube's volume",
    ),
];

/// How much finer than the volume's unit the thinnest wall may make the
/// default unit (see the module comment).
pub const THIN_WALL_REFINEMENT: f64 = 2.0;

/// Gaps below this fraction of the volume's unit are not walls.
pub const STEP_FRACTION: f64 = 0.125;

/// The grid unit from `params` for a domain of `volume` (model units cubed)
/// whose facing walls are `wall_gaps` apart (ascending, model units).
pub fn choose_scale(params: &Params, volume: f64, wall_gaps: &[f64]) -> Result<Scale, StageError> {
    let given: Vec<&str> = SCALE_PARAMS
        .iter()
        .copied()
        .filter(|k| params.0.contains_key(*k))
        .collect();
    if given.len() > 1 {
        return Err(StageError::invalid_parameter(format!(
            "give at most one of scale, edge_length and hexes (got {})",
            given.join(", ")
        )));
    }
    if !(volume.is_finite() && volume > 0.0) {
        return Err(StageError::precondition(format!(
            "the polycube domain has volume {volume}: stage II produced no usable domain"
        )));
    }
    let positive = |name: &str| -> Result<f64, StageError> {
        let v = params.f64(name, 0.0)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(StageError::out_of_range(name, v, "must be positive"))
        }
    };
    let (unit, source) = match given.first().copied() {
        Some("scale") => (positive("scale")?, ScaleSource::Scale),
        Some("edge_length") => (positive("edge_length")?, ScaleSource::EdgeLength),
        Some(_) => ((volume / positive("hexes")?).cbrt(), ScaleSource::Hexes),
        None => {
            let unit = (volume / DEFAULT_HEXES).cbrt();
            let thinnest = wall_gaps
                .iter()
                .copied()
                .find(|&g| g >= STEP_FRACTION * unit);
            match thinnest {
                Some(t) if t < unit => (
                    t.max(unit / THIN_WALL_REFINEMENT),
                    ScaleSource::ThinnestWall,
                ),
                _ => (unit, ScaleSource::Default),
            }
        }
    };
    let target_hexes = volume / unit.powi(3);
    if target_hexes > MAX_HEXES {
        return Err(StageError::invalid_parameter(format!(
            "a grid unit of {unit:e} gives about {target_hexes:.3e} hexes on a domain of volume {volume:e}, \
             more than {MAX_HEXES:e}: choose a coarser scale"
        )));
    }
    Ok(Scale {
        unit,
        source,
        target_hexes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_parameter_sets_the_unit_and_only_one_is_allowed() {
        let volume = 8000.0;
        let s = choose_scale(&Params::default(), volume, &[]).unwrap();
        assert_eq!(s.source, ScaleSource::Default);
        assert!((s.target_hexes - DEFAULT_HEXES).abs() < 1e-6);
        let s = choose_scale(&Params::from_pairs([("hexes", "1000")]), volume, &[]).unwrap();
        assert!((s.unit - 2.0).abs() < 1e-12);
        let s = choose_scale(&Params::from_pairs([("edge_length", "4")]), volume, &[]).unwrap();
        assert_eq!((s.unit, s.target_hexes), (4.0, 125.0));
        let s = choose_scale(&Params::from_pairs([("scale", "0.5")]), volume, &[]).unwrap();
        assert_eq!(s.unit, 0.5);
        let both = choose_scale(
            &Params::from_pairs([("scale", "1"), ("hexes", "10")]),
            volume,
            &[],
        );
        assert!(matches!(both, Err(StageError::InvalidParameter(_))));
        let negative = choose_scale(&Params::from_pairs([("edge_length", "-1")]), volume, &[]);
        assert!(matches!(negative, Err(StageError::InvalidParameter(_))));
        let tiny = choose_scale(&Params::from_pairs([("scale", "1e-4")]), volume, &[]);
        assert!(matches!(tiny, Err(StageError::InvalidParameter(_))));
    }

    #[test]
    fn the_thinnest_wall_refines_the_default_at_most_twofold() {
        // Volume 8000 at 3000 hexes: unit 1.387.
        let unit = (8000.0f64 / DEFAULT_HEXES).cbrt();
        let s = choose_scale(&Params::default(), 8000.0, &[1.0, 3.0]).unwrap();
        assert_eq!((s.unit, s.source), (1.0, ScaleSource::ThinnestWall));
        let s = choose_scale(&Params::default(), 8000.0, &[0.3]).unwrap();
        assert!((s.unit - unit / 2.0).abs() < 1e-12);
        // A step far below the unit is no wall; walls thicker than the unit change nothing.
        let s = choose_scale(&Params::default(), 8000.0, &[0.1, 2.0]).unwrap();
        assert_eq!((s.unit, s.source), (unit, ScaleSource::Default));
        // A size the user asked for stands.
        let s = choose_scale(&Params::from_pairs([("hexes", "1000")]), 8000.0, &[0.5]).unwrap();
        assert_eq!(s.source, ScaleSource::Hexes);
    }
}
