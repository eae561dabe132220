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

pub use super::explanation::{EmulationWeight, Explanation, Fitted, NotFound};
pub use super::model::{ObjectModel, Placement, Target};
use crate::budget::Bounds;
use crate::perception::likelihood::PixelModel;
pub use evidence_map::evidence_map;
pub use plan::{PlannedFit, check_fit_memory, planned_fit};
pub use posterior::{POSTERIOR_TEMPERATURE, class_posterior};
pub use rounds::{explain_observation, explanation_order};
pub use scorer::PoseScorer;
pub use slivers::{MIN_FIGURE_SHARE, figure_parts};

/// Which evidence the score uses (the ablations of the acceptance).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scoring {
    /// Sensor mixture on depth plus colour figure-ground.
    Full,
    /// Depth agreement only: +1 per pixel within 3 sigma, -1 otherwise, no mixture, no
    /// colour.
    DepthOnly,
}

/// Search settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitParams {
    /// Seed of the random refinement moves.
    pub seed: u64,
    /// Hypotheses per refinement step.
    pub refine_hypotheses: usize,
    /// Refinement steps (each halves the move radius).
    pub refine_steps: usize,
    /// Which evidence the score uses.
    pub scoring: Scoring,
    /// Whether the second round weighs each pixel's evidence by the attention
    /// ([`super::attention`]); false: every pixel alike (the ablation).
    pub attention: bool,
    /// The time and memory the fit of one image may be estimated to take before it
    /// starts ([`crate::budget`]); [`Bounds::NONE`] measures nothing.
    pub bounds: Bounds,
    /// The per-pixel likelihood hypotheses are scored by (the sensor model among it).
    pub pixel_model: PixelModel,
}

impl Default for FitParams {
    fn default() -> Self {
        FitParams {
            seed: 0,
            refine_hypotheses: 32,
            refine_steps: 3,
            scoring: Scoring::Full,
            attention: true,
            bounds: Bounds::NONE,
            pixel_model: PixelModel::default(),
        }
    }
}

/// Fewest visible pixels, and least log-likelihood ratio, of a found entity.
pub(super) const MIN_PIXELS: usize = 20;

pub(super) const MIN_LLR: f64 = 10.0;
