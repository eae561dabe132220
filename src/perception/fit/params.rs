//! The fit's settings: which evidence it scores, how long it searches, the bounds it
//! runs under, the pixel model it scores by; and the least a found entity must earn.

use crate::budget::Bounds;
use crate::perception::likelihood::PixelModel;

/// Which evidence the score uses (the ablations of the acceptance).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scoring {
    /// Sensor mixture on depth plus colour figure-ground.
    Full,
    /// Depth agreement only: +1 per pixel within 3 sigma, -1 otherwise, no mixture, no
    /// colour.
    DepthOnly,
}

/// Where the ways a model rests on the support come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rests {
    /// From its mesh, in whatever frame it comes: imagined drops
    /// ([`crate::perception::stances`]).
    FromMesh,
    /// Its frame's +Y is up, as the project's own models are: upright only (the
    /// ablation, and how the fit worked before it read rests from meshes).
    ModelUp,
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
    /// ([`crate::perception::attention`]); false: every pixel alike (the ablation).
    pub attention: bool,
    /// The time and memory the fit of one image may be estimated to take before it
    /// starts ([`crate::budget`]); [`Bounds::NONE`] measures nothing.
    pub bounds: Bounds,
    /// The per-pixel likelihood hypotheses are scored by (the sensor model among it).
    pub pixel_model: PixelModel,
    /// Where the models' ways of resting come from.
    pub rests: Rests,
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
            rests: Rests::FromMesh,
        }
    }
}

/// Fewest visible pixels, and least log-likelihood ratio, of a found entity.
pub(super) const MIN_PIXELS: usize = 20;

pub(super) const MIN_LLR: f64 = 10.0;
