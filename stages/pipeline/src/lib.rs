//! The pipeline's shared vocabulary: the state every stage and plugin reads
//! and writes ([`PipelineState`]), the [`Stage`] trait implementations
//! register through, and the [`Registry`] of implementations.

pub mod axis;
pub mod cube_rotation;
pub mod error;
pub mod labeling;
mod memory;
pub mod quaternion;
pub mod registry;
pub mod runner;
pub mod stage;
pub mod state;
pub mod tetrahedralize;
pub mod verdict;

pub use axis::Axis;
pub use cube_rotation::CubeRotation;
pub use error::{ParamError, Precondition, StageError};
pub use labeling::{LabelStructure, label_structure, state_label_structure};
pub use registry::Registry;
pub use runner::{check_order, run_stage};
pub use stage::{
    Origin, ParamSpec, ParamType, Params, Progress, RunContext, Stage, StageCache, StageInfo,
    StageKind, check_params,
};
pub use state::{
    Chart, Cut, PipelineState, RoundingProgress, Transition, model_report, surface_report,
};
pub use verdict::{Verdict, verdict};
