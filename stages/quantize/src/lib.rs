//! Sec. 8: quantization of plane coordinates and transition translations by
//! greedy mixed-integer rounding, with the robustness of Sec. 10 added.
//!
//! - [`aligned_problem`]: stage II's factored system rebuilt from a state.
//! - [`variable_block`]: the energy over the reduced variables alone, and
//!   how each moves under a global translation.
//! - [`fixed_solve`]: the minimizer with variables fixed, gauge free.
//! - [`order_constraints`]: which planes must stay one unit apart so no
//!   part collapses; [`feasible_bounds`]: the integers that keeps allowed.
//! - [`greedy_rounding`]: the rounding loop. Other roundings (the
//!   `plain-rounding` plugin) plug into [`quantize_with`].
//! - [`quantized_map`]: the result in grid units and its figures.
//! - [`scale`]: the grid unit; [`stage`]: the built-in stage [`GreedyMip`].

pub mod aligned_problem;
pub mod feasible_bounds;
pub mod fixed_solve;
pub mod greedy_rounding;
pub mod order_constraints;
pub mod quantized_map;
pub mod scale;
pub mod stage;
pub mod variable_block;

pub use scale::{DEFAULT_HEXES, Scale, ScaleSource, choose_scale};
pub use stage::{
    GREEDY_MIP, GREEDY_MIP_PARAMETERS, GreedyMip, Outcome, Prepared, Rounding, apply, prepare,
    prepare_cached, quantize, quantize_with, report,
};
