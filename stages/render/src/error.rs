//! The one error type of this crate.

/// Why a picture could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// The scene has no facets to draw.
    #[error("nothing to draw: the {0} has no facets")]
    Empty(String),
    /// The image size is zero or too large.
    #[error("image size {0} x {1} is not between 1 and 8192 pixels")]
    Size(u32, u32),
    /// The PNG encoder failed.
    #[error("encoding the PNG failed: {0}")]
    Encode(String),
}
