//! Stage II (Sec. 6, 7.2-7.3): transitions, label clean-up and hard alignment.
//!
//! - [`transitions`]: rounding each cut patch's transition rotation so they
//!   compose to the identity around every cut edge (Sec. 7.3, eq. 10).
//! - [`cleanup`]: the label clean-up of Gregson et al. 2011, across seams.
//! - [`field_resolve`]: the field and map re-solved for the cleaned-up labels.
//! - [`hard_alignment`]: the constrained Poisson solve (eq. 5, 7-9) by
//!   elimination, kept as an [`AlignmentSystem`] quantization can re-solve.
//! - [`domain`]: the polycube domain as a writable mesh.
//! - [`stage`]: the built-in `hard_align` stage, [`GregsonPoisson`].

pub mod cleanup;
pub mod domain;
pub mod elimination;
pub mod field_resolve;
pub mod hard_alignment;
pub mod label_repair;
pub mod label_validity;
pub mod patches;
pub mod realizability;
pub mod seams;
pub mod sparse_solve;
pub mod stage;
pub mod transitions;
pub mod validation;

pub use domain::{DomainMesh, domain_mesh};
pub use field_resolve::Resolved;
pub use hard_alignment::{
    AlignmentInput, AlignmentSolution, AlignmentSystem, ReducedVariable, VariableKind,
};
pub use stage::{GregsonPoisson, HardAlignResult, ResolveStats, StageTimes, hard_align};
pub use transitions::{RoundedTransitions, cut_edge_compositions, round_transitions};

#[cfg(test)]
mod tests;

#[cfg(test)]
mod stage1_tests;

#[cfg(test)]
mod robustness_tests;
