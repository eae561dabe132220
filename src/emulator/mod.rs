//! The system's pipelines across the variables, for the commands and for library users:
//! the belief loop of equations (1) ([`Emulator`], `belief`) with state explanation
//! (`state`) and learning (`learning`), and `imagine` (C(t) from
//! N(t) and K, then X from C) and `anticipate` (X(t+1) from X and U) for the commands,
//! each one function that returns a typed report; writing the report is separate.

pub mod belief;
pub mod demo;
pub mod error;
pub mod ground_truth;
pub mod imagine;
pub mod learning;
pub mod report;
pub mod state;

pub use belief::{BeliefStep, Emulator, EmulatorConfig, ObservationInput, StepInput};
pub use error::EmulatorError;
pub use learning::{Learning, ProbabilityUpdate};
pub use state::{ActionExplanation, ObservedChange, StateExplanation};

pub use imagine::{
    AnticipationRequest, ImaginationReport, anticipate_observation, imagine_particles_for,
    write_imagination,
};
