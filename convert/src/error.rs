//! Why a protobuf message is not a valid pipeline state.

use polycube_mesh::MeshError;

/// A decoded message that does not describe a consistent state: a wrong
/// length, an index out of range, a non-finite number, a malformed report.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConversionError {
    /// A field's value is inconsistent with the rest of the state.
    #[error("{field}: {problem}")]
    Invalid {
        /// The field, as a protobuf path ("cut.sides").
        field: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The mesh's positions and tets do not make a valid mesh.
    #[error("mesh: {0}")]
    Mesh(#[from] MeshError),
}

impl ConversionError {
    /// An [`ConversionError::Invalid`] for `field`.
    pub fn invalid(field: impl Into<String>, problem: impl Into<String>) -> Self {
        ConversionError::Invalid {
            field: field.into(),
            problem: problem.into(),
        }
    }
}
