//! naivphys: robot perception by cognitive emulation (NaivPhys4RP) in Rust.
//!
//! One module per variable of the model; see ARCHITECTURE.md for the map and the
//! conventions (frames, units, `a_from_b` transforms) written once.
#![warn(missing_docs)]

pub mod budget;
pub mod context;
pub mod emulator;
pub mod imagination;
pub mod io;
pub mod narrative;
pub mod ontology;
pub mod perception;
pub mod physics;
pub mod random;
pub mod render;
pub mod scene;

pub use emulator::{Emulator, EmulatorConfig};
