//! The system's pipelines across the variables, for the commands and for library users:
//! the belief loop of equations (1) ([`Emulator`], `belief`) with state explanation
//! (`state`) and learning (`learning`), and `imagine` (C(t) from
//! N(t) and K, then X from C) and `anticipate` (X(t+1) from X and U) for the commands,
//! each one function that returns a typed report; writing the report is separate.

pub mod belief;
pub mod demo;
pub mod imagine;
pub mod learning;
pub mod report;
pub mod state;

pub use belief::{BeliefStep, Emulator, EmulatorConfig, ObservationInput, StepInput};
pub use learning::{Learning, ProbabilityUpdate};
pub use state::{ActionExplanation, ObservedChange, StateExplanation};

pub use imagine::{
    AnticipationRequest, ImaginationReport, anticipate_observation, imagine_particles_for,
    write_imagination,
};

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
