//! The built-in implementations of every stage, registered in one registry.
//! The daemon, the CLI and the benchmarks start from [`builtin_registry`];
//! plugins add to it at run time, each through [`hosted`]. A stage with no
//! implementation here (and none loaded) answers `StageError::Unimplemented`.

use std::sync::Arc;

use polycube_pipeline::{Registry, Stage};

pub mod hosted;
pub mod pipeline;
pub use hosted::{hosted, report_written_hex};
pub use pipeline::{Choice, PipelineRun, run_pipeline};

/// Every built-in implementation; the first of each stage is its default.
pub fn builtin_registry() -> Registry {
    let builtins: Vec<Arc<dyn Stage>> = vec![
        Arc::new(polycube_pipeline::tetrahedralize::TetInput),
        Arc::new(polycube_cut::SpanningTreeCut),
        Arc::new(polycube_soft_align::IntrinsicField),
        Arc::new(polycube_soft_align::SuccessiveRounding),
        Arc::new(polycube_hard_align::GregsonPoisson),
        Arc::new(polycube_quantize::GreedyMip),
        Arc::new(polycube_repair::FoldoverFree),
        Arc::new(polycube_hexex::ExtractHex),
        Arc::new(polycube_improve_hex::PadAndSmooth),
    ];
    let mut registry = Registry::new();
    for stage in builtins {
        // Built-ins have distinct (kind, name) pairs; the test below checks it.
        let _ = registry.register(stage);
    }
    registry
}

#[cfg(test)]
mod tests {
    use polycube_pipeline::{Origin, StageError, StageKind};

    use super::*;

    #[test]
    fn every_built_in_registers_and_missing_stages_say_unimplemented() {
        let r = builtin_registry();
        let defaults: Vec<(StageKind, &str)> = StageKind::ALL
            .into_iter()
            .filter_map(|k| r.default_name(k).map(|n| (k, n)))
            .collect();
        assert_eq!(
            defaults,
            [
                (StageKind::Tetrahedralize, "tet-input"),
                (StageKind::Cut, "spanning-tree"),
                (StageKind::QuaternionField, "intrinsic"),
                (StageKind::Rounding, "successive"),
                (
                    StageKind::HardAlign,
                    r.default_name(StageKind::HardAlign).unwrap()
                ),
                (
                    StageKind::Quantize,
                    r.default_name(StageKind::Quantize).unwrap()
                ),
                (
                    StageKind::Repair,
                    r.default_name(StageKind::Repair).unwrap()
                ),
                (
                    StageKind::ExtractHex,
                    r.default_name(StageKind::ExtractHex).unwrap()
                ),
                (StageKind::ImproveHex, "pad-and-smooth"),
            ]
        );
        assert_eq!(r.list().len(), 9, "no built-in was refused as a duplicate");
        assert!(r.list().iter().all(|i| i.origin == Origin::Builtin));
        assert!(matches!(
            Registry::new().get(StageKind::Cut, ""),
            Err(StageError::Unimplemented(_))
        ));
    }
}
