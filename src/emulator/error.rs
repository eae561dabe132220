//! Why a pipeline of the emulator failed.

use crate::imagination::actions::ActionError;
use crate::io::FileError;
use crate::render::RenderError;
use crate::scene::SceneError;

/// Why a pipeline failed.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// The narrative does not parse; the message holds its diagnostics, each with its
    /// source, line and column.
    #[error("{0}")]
    Narrative(String),
    /// The action program does not parse or asks the impossible.
    #[error(transparent)]
    Action(#[from] ActionError),
    /// A request outside what the pipeline can do (an action on an entity the narrative
    /// does not have); the message names it and what there is.
    #[error("{0}")]
    Input(String),
    /// Rendering the views failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// A particle's scene could not be written.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A file or folder could not be written.
    #[error(transparent)]
    File(#[from] FileError),
    /// The report could not be written as JSON.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// The learnt ontology could not be written.
    #[error(transparent)]
    Save(#[from] crate::ontology::SaveError),
    /// The observation could not be explained.
    #[error(transparent)]
    Perception(#[from] crate::perception::PerceptionError),
}
