//! The one error type of perception: what the observation, the dataset or the request
//! gets wrong, and what the renderer or a file refused.

use super::bop::BopError;
use crate::io::FileError;
use crate::render::RenderError;
use crate::scene::SceneError;

/// Why perceiving, fitting or evaluating failed.
#[derive(Debug, thiserror::Error)]
pub enum PerceptionError {
    /// The hypothesis stage or an edge kernel failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// A BOP file is malformed.
    #[error(transparent)]
    Bop(#[from] BopError),
    /// A model or scene file could not be read.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A file or folder could not be read or written.
    #[error(transparent)]
    File(#[from] FileError),
    /// An observation or request the fit cannot take (images of different sizes, a
    /// camera with no focal length, no target to fit); the message says which and why.
    #[error("{0}")]
    Input(String),
    /// The narrative does not parse; the message holds its diagnostics.
    #[error("{0}")]
    Narrative(String),
    /// A JSON document could not be written.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// The work's estimate is past a bound the user can raise.
    #[error(transparent)]
    Budget(#[from] crate::budget::BudgetError),
    /// An image file could not be decoded or encoded; the message names the file.
    #[error("{0}")]
    Image(String),
}
