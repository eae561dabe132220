//! X(t) ~ P(X(t) | U, X, Z(t), C(t)): the observation fitted into the imagined world.
//!
//! The narrative's movable entities are imagined where the graph puts them (resting on
//! the support, or held in the robot's gripper in front of its camera) with the shapes
//! of their classes; each is then fitted into the data by a batched, coarse-to-fine
//! search over its pose and over the models its class leaves open. Every step renders
//! all its hypotheses through the hypothesis stage in one submission and scores each by
//! the log-likelihood ratio of the observation under "this object stands here" against
//! "only what is already explained stands here": the sensor's per-pixel depth mixture
//! (so a hole in the depth where glass stands is evidence for it) plus the colour's
//! figure-against-support ratio. Entities are explained in turn, largest first, each
//! joining the explained world the next is rendered into (explaining away, occlusion).
//!
//! One concept a file: [`scorer`] scores pose hypotheses of one model in an explained
//! world (the GPU kernel's host side in [`gpu_score`], the per-pixel terms in
//! [`crate::perception::likelihood`]); [`proposals`] says where to start, [`refinement`]
//! moves from there, [`assignment`] gives each target its own place, [`posterior`] weighs
//! a target's models; [`rounds`] and [`second_round`] are the two rounds of
//! [`explain_observation`]; [`plan`] estimates a fit before it runs; [`slivers`] drops
//! what explains only a sliver of a larger figure.

pub mod assignment;
pub mod evidence_map;
pub mod gpu_score;
pub mod order;
pub mod params;
pub mod plan;
pub mod posterior;
pub mod proposals;
pub mod refinement;
pub mod rounds;
pub mod scorer;
pub mod search_pose;
pub mod second_round;
pub mod slivers;
#[cfg(test)]
mod tests;
pub mod world;

pub use super::explanation::{Cues, EmulationWeight, Explanation, Fitted, Looked, NotFound};
pub use super::model::{ObjectModel, Placement, Target};
pub use evidence_map::evidence_map;
pub use order::explanation_order;
pub use params::{FitParams, Rests, Scoring};
pub use plan::{PlannedFit, check_fit_memory, planned_fit};
pub use posterior::{POSTERIOR_TEMPERATURE, class_posterior};
pub use rounds::explain_observation;
pub use scorer::PoseScorer;
pub use slivers::{MIN_FIGURE_SHARE, figure_parts};
