//! X given Z, perception: explaining an observation by fitting it into imagined worlds.
//!
//! This module holds, so far, the parts that do not depend on the fitting loop: the
//! RGB-D sensor model and its per-pixel likelihood (`sensor`), the BOP file formats
//! (`bop`), the BOP pose-error functions (`metrics`), the average recall over a
//! dataset (`evaluate`) and the project's object models in BOP form (`models`).

pub mod bop;
pub mod dataset;
pub mod evaluate;
pub mod metrics;
pub mod models;
pub mod observation;
pub mod sensor;
