//! What perception concludes of an image: the entities found with their pose and
//! evidence, those not found and why, and the weight the data gives each emulation of
//! the narrative. Plain data, written by the fit and read by the reports.

use glam::Affine3A;

/// A pose hypothesis's score: the log-likelihood ratio of the data with the object there
/// against without it, and the pixels of it seen.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Score {
    /// log P(data | object here) - log P(data | explained world only).
    pub llr: f64,
    /// Pixels of the object seen.
    pub visible: usize,
}

/// One entity explained by the data.
#[derive(Clone, Debug)]
pub struct Fitted {
    /// Entity id.
    pub entity: String,
    /// The model chosen (index into the fit's models).
    pub model: usize,
    /// Its pose in the renderer's world.
    pub world_from_object: Affine3A,
    /// Log-likelihood ratio of the observation with it against without it.
    pub llr: f64,
    /// Pixels of it the hypothesis sees (not hidden by what was explained before).
    pub visible_pixels: usize,
    /// Refinement steps that still improved the fit (the fit's effort).
    pub effort: usize,
    /// Spread of the best hypotheses of the last step: position (m) and yaw (degrees).
    pub spread: (f32, f32),
    /// The best other model at the same place, with its log-likelihood ratio.
    pub runner_up: Option<(usize, f64)>,
    /// P(model | data) of every model the class admits, fitted at this place, best
    /// first (see [`class_posterior`](super::fit::class_posterior)).
    pub class_posterior: Vec<(usize, f64)>,
    /// The log-likelihood ratio of each of those models at this place, best first.
    pub model_llrs: Vec<(usize, f64)>,
    /// Hypotheses rendered and scored for it.
    pub hypotheses: usize,
}

/// An entity the data cannot support.
#[derive(Clone, Debug, PartialEq)]
pub struct NotFound {
    /// Entity id.
    pub entity: String,
    /// Why.
    pub reason: String,
}

/// The observation explained.
#[derive(Clone, Debug)]
pub struct Explanation {
    /// The support's height (renderer world y) and where it came from.
    pub support: (f32, String),
    /// What was found, in the order it was explained.
    pub found: Vec<Fitted>,
    /// What was not.
    pub not_found: Vec<NotFound>,
    /// Hypotheses rendered and scored in all.
    pub hypotheses: usize,
    /// The emulations fitted (the graphs the narrative leaves open that differ in what
    /// is to be seen), weighed by the data; empty when the targets came from one graph.
    pub emulations: Vec<EmulationWeight>,
    /// Per image pixel, the attention the second round weighed its evidence by
    /// ([`super::attention::attention_map`]); empty where none was drawn.
    pub attention: Vec<f32>,
}

/// An emulation weighed by the data.
#[derive(Clone, Debug, PartialEq)]
pub struct EmulationWeight {
    /// [`Emulation::summary`](super::emulations::Emulation::summary).
    pub summary: String,
    /// Its prior.
    pub prior: f64,
    /// Log-likelihood ratio its imagined entities earn (0 for one that imagines nothing
    /// to see, or nothing the data shows).
    pub llr: f64,
    /// Refinement steps that still moved its imagined entities.
    pub effort: usize,
    /// P(X(k) | Z(t), C(t)).
    pub posterior: f64,
    /// Of [`EMULATION_DRAWS`](super::emulations::EMULATION_DRAWS) draws by systematic resampling.
    pub draws: usize,
}
