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

/// Which cue of the score says what of one pose: each term summed over the pixels the
/// object covers, weighed by the attention as the score is. Their sum is the pose's
/// log-likelihood ratio at full resolution.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Cues {
    /// The sensor's depth mixture against the explained world's (holes where glass
    /// stands included).
    pub depth: f64,
    /// The colour against the support's and the background's (figure against ground).
    pub colour: f64,
    /// The model's own colours against the image's.
    pub appearance: f64,
    /// The outline on the image's edges.
    pub outline: f64,
    /// Pixels summed over.
    pub pixels: usize,
}

impl Cues {
    /// The cues by name, in a fixed order.
    pub fn named(&self) -> [(&'static str, f64); 4] {
        [
            ("depth", self.depth),
            ("colour", self.colour),
            ("appearance", self.appearance),
            ("outline", self.outline),
        ]
    }

    /// Their sum: the log-likelihood ratio.
    pub fn total(&self) -> f64 {
        self.depth + self.colour + self.appearance + self.outline
    }

    /// The cue that speaks most for the pose (None where none speaks for it).
    pub fn carried_by(&self) -> Option<&'static str> {
        self.named()
            .into_iter()
            .filter(|(_, v)| *v > 0.0)
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(n, _)| n)
    }

    /// The cue that speaks most against the pose (None where none does).
    pub fn against_most(&self) -> Option<&'static str> {
        self.named()
            .into_iter()
            .filter(|(_, v)| *v < 0.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(n, _)| n)
    }

    /// The cue on which `other` falls furthest behind these, with by how much (None
    /// where it is behind on none).
    pub fn wins_over(&self, other: &Cues) -> Option<(&'static str, f64)> {
        self.named()
            .into_iter()
            .zip(other.named())
            .map(|((n, a), (_, b))| (n, a - b))
            .filter(|(_, d)| *d > 0.0)
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }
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
    /// What each cue says of the chosen pose.
    pub cues: Cues,
    /// The best other model at the same place, with its log-likelihood ratio.
    pub runner_up: Option<(usize, f64)>,
    /// What each cue says of the runner-up's pose.
    pub runner_up_cues: Option<Cues>,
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
    /// Its best place, where the fit looked for it (None where it looked nowhere).
    pub looked: Option<Looked>,
}

/// The best place of an entity not found, and what each cue said there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Looked {
    /// The model (index into the fit's models).
    pub model: usize,
    /// Its pose in the renderer's world.
    pub world_from_object: Affine3A,
    /// What each cue said there, in the world the fit last weighed it in (alone where
    /// no place was left for it; among what was explained before it where that world
    /// explained it away); their sum is its log-likelihood ratio there.
    pub cues: Cues,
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
