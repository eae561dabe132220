//! X given Z, perception: explaining an observation by fitting it into imagined worlds.
//!
//! The sensor model and its per-pixel likelihood (`sensor`), the BOP formats (`bop`),
//! pose errors (`metrics`), average recall (`evaluate`), datasets on disk (`dataset`),
//! BOP-to-renderer conversions (`observation`), the project's models in BOP form
//! (`models`); the observation's figure-ground split (`evidence`) and Gestalt edges
//! (`edges`, on the GPU) after its grouping into regions with closure (`regions`, on the
//! GPU), the fit of the
//! narrative's entities into it (`fit`, [`fit::explain_observation`]), the emulations a
//! narrative leaves open weighed by the data (`emulations`,
//! [`emulations::explain_emulations`]), one image to estimates and explanations
//! (`perceive`) and the `perceive` and `eval` commands (`commands`).

pub mod appearance;
pub mod attention;
pub mod bop;
pub mod commands;
pub mod dataset;
pub mod declared;
pub mod edges;
pub mod emulations;
pub mod error;
pub mod evaluate;
pub mod evidence;
pub mod explanation;
pub mod fit;
pub mod gravity;
pub mod kernels;
pub mod layout;
pub mod likelihood;
pub mod model;

pub mod bop_frames;
pub mod metrics;
pub mod models;
pub mod observation;
pub mod perceive;
pub mod preflight;
pub mod reframe;
pub mod regions;
pub mod reports;
pub mod sensor;
pub mod stances;
pub mod support_colours;
pub mod synthetic;
pub mod targets;

pub use error::PerceptionError;
pub use kernels::PerceptionKernels;
