//! Injectivity repair of the quantized map by the foldover-free method of
//! Garanzha et al. 2021 (the paper's Sec. 8, last paragraph).
//!
//! - [`boundary_orientation`]: boundary facets folded over in their plane,
//!   and the virtual tets whose barrier keeps them unfolded.
//! - [`chart_gluing`]: canonical copies of chart vertices glued across the
//!   cut through the transitions (Sec. 7.2, eq. 9-10).
//! - [`reduced_map`]: the map as free coordinates, with plane, edge-line and
//!   corner coordinates fixed (eq. 7) and copies following the gluing.
//! - [`foldover_free`]: the regularized energy, its gradient, the eps
//!   schedule and the outer loop.
//! - [`forced_degeneracy`]: tets the constraints force flat, which no map
//!   can repair (they need a finer mesh).
//! - [`lbfgs`]: the quasi-Newton minimizer with a monotone line search.
//! - [`stage`]: the built-in `repair` stage, [`FoldoverFree`].
//! - [`synthetic`]: perturbed maps for tests and benchmarks.

pub mod boundary_orientation;
pub mod chart_gluing;
pub mod error;
pub mod foldover_free;
pub mod forced_degeneracy;
pub mod lbfgs;
pub mod reduced_map;
pub mod stage;
pub mod synthetic;

pub use chart_gluing::{ChartGluing, GluingError};
pub use error::RepairError;
pub use foldover_free::{
    FoldoverFreeEnergy, Reference, StopReason, UntangleOptions, UntangleResult, untangle,
};
pub use reduced_map::ReducedMap;
pub use stage::{FoldoverFree, RepairOutcome, options_from_params, repair};

#[cfg(test)]
mod tests;
