//! The stages as a client sees them: their names (as on the command line,
//! in reports and in `StageChoice`) and the order RunPipeline runs them in.
//! The enum's numbers are not that order (tetrahedralize, added later, is
//! 9 and runs first).

use crate::pb::Stage;

impl Stage {
    /// Every stage in the order RunPipeline runs them.
    pub const PIPELINE: [Stage; 9] = [
        Stage::Tetrahedralize,
        Stage::Cut,
        Stage::QuaternionField,
        Stage::Rounding,
        Stage::HardAlign,
        Stage::Quantize,
        Stage::Repair,
        Stage::ExtractHex,
        Stage::ImproveHex,
    ];

    /// The stage's name: `cut`, `quaternion_field`, ...; `?` for
    /// [`Stage::Unspecified`].
    pub fn name(self) -> &'static str {
        match self {
            Stage::Unspecified => "?",
            Stage::Tetrahedralize => "tetrahedralize",
            Stage::Cut => "cut",
            Stage::QuaternionField => "quaternion_field",
            Stage::Rounding => "rounding",
            Stage::HardAlign => "hard_align",
            Stage::Quantize => "quantize",
            Stage::Repair => "repair",
            Stage::ExtractHex => "extract_hex",
            Stage::ImproveHex => "improve_hex",
        }
    }

    /// The stage named `name` (see [`Stage::name`]).
    pub fn from_name(name: &str) -> Option<Stage> {
        Stage::PIPELINE.into_iter().find(|s| s.name() == name)
    }

    /// The name of the stage with enum value `value`; `?` for an
    /// unspecified or unknown value.
    pub fn name_of(value: i32) -> &'static str {
        Stage::try_from(value).map_or("?", Stage::name)
    }

    /// The stages RunPipeline runs from `first` to `last` (enum values, as
    /// in `RunPipelineRequest`), in order; 0 or an unknown value means cut
    /// for `first` and improve_hex for `last`.
    pub fn range(first: i32, last: i32) -> Vec<Stage> {
        let position = |value: i32, default: Stage| {
            let stage = match Stage::try_from(value) {
                Ok(Stage::Unspecified) | Err(_) => default,
                Ok(s) => s,
            };
            Stage::PIPELINE
                .iter()
                .position(|s| *s == stage)
                .unwrap_or(0)
        };
        let (from, to) = (
            position(first, Stage::Cut),
            position(last, Stage::ImproveHex),
        );
        Stage::PIPELINE
            .get(from..=to)
            .map(<[Stage]>::to_vec)
            .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_ranges_follow_the_pipeline_order() {
        for s in Stage::PIPELINE {
            assert_eq!(Stage::from_name(s.name()), Some(s));
            assert_eq!(Stage::name_of(s as i32), s.name());
        }
        assert_eq!(Stage::name_of(0), "?");
        assert_eq!(Stage::name_of(99), "?");
        assert_eq!(Stage::from_name("nonsense"), None);
        assert_eq!(Stage::range(0, 0), Stage::PIPELINE[1..].to_vec());
        assert_eq!(
            Stage::range(Stage::Tetrahedralize as i32, 0),
            Stage::PIPELINE.to_vec()
        );
        assert_eq!(
            Stage::range(Stage::Rounding as i32, Stage::HardAlign as i32),
            vec![Stage::Rounding, Stage::HardAlign]
        );
        assert!(Stage::range(Stage::Repair as i32, Stage::Cut as i32).is_empty());
    }
}
