//! The belief loop of the paper's equations (1): an [`Emulator`] is configured once (K,
//! the number of particles, the seed), then stepped with a narrative increment N(t), an
//! optional action U(t) and an optional observation Z(t). Each inference task is one
//! public method named for it; [`Emulator::step`] runs them in the paper's order.

use super::error::EmulatorError;
use super::learning::{Learning, ProbabilityUpdate};
use crate::context::{
    ContextUnderstanding, Knowledge, Plausibility, StepUnderstanding, UnderstandingParams,
};
use crate::imagination::actions;
use crate::ontology::WorldOntology;
use crate::perception::emulations::{emulations_of_graphs, explain_emulations};
use crate::perception::fit::{Explanation, FitParams, ObjectModel};
use crate::perception::kernels::PerceptionKernels;
use crate::perception::observation::Observation;
use crate::physics::events::Anticipation;
use crate::physics::particles::{self, Particle};
use crate::render::GpuContext;
use std::time::Instant;

/// How an [`Emulator`] runs.
#[derive(Clone, Debug)]
pub struct EmulatorConfig {
    /// K: particles of the belief (scene graphs sampled per step, each imagined).
    pub particles: usize,
    /// Seed of every draw: the same seed gives the same belief.
    pub seed: u64,
    /// Seconds a particle may take to come to rest after it is imagined.
    pub settle_s: f32,
    /// Context understanding's parameters (its `samples` and `seed` are the above).
    pub understanding: UnderstandingParams,
}

impl Default for EmulatorConfig {
    fn default() -> EmulatorConfig {
        EmulatorConfig {
            particles: 8,
            seed: 0,
            settle_s: 3.0,
            understanding: UnderstandingParams::default(),
        }
    }
}

/// An observation Z(t) to explain, with the object models to look for.
pub struct ObservationInput<'a> {
    /// The device the hypotheses are rendered on.
    pub gpu: &'a GpuContext,
    /// Its geometry kernels, built once for every observation.
    pub kernels: &'a PerceptionKernels,
    /// The image and its camera.
    pub observation: &'a Observation,
    /// The models of the classes the narrative may name.
    pub models: &'a [ObjectModel],
    /// The fit's settings.
    pub fit: FitParams,
}

/// One step's input: N(t), U(t) with its horizon, Z(t); each may be absent.
#[derive(Default)]
pub struct StepInput<'a> {
    /// The narrative increment.
    pub narrative: Option<&'a str>,
    /// The robot's program ([`actions::parse_program`]) and the seconds to anticipate;
    /// `Some((None, s))` lets the narrative's own events run.
    pub action: Option<(Option<&'a str>, f32)>,
    /// The observation.
    pub observation: Option<ObservationInput<'a>>,
}

/// What one step of the loop did.
#[derive(Debug)]
pub struct BeliefStep {
    /// t.
    pub t: usize,
    /// The narrative increment understood, and its plausibility.
    pub context: Option<(String, Plausibility)>,
    /// Particles in the belief after the step.
    pub particles: usize,
    /// The events anticipated under the action, with their probabilities.
    pub anticipations: Vec<Anticipation>,
    /// The observation explained.
    pub explanation: Option<Explanation>,
    /// Seconds each inference task took, in the order run.
    pub seconds: Vec<(&'static str, f64)>,
}

/// The belief over time: context C(t), its particle worlds X(t), what they anticipate.
pub struct Emulator {
    config: EmulatorConfig,
    pub(super) context: ContextUnderstanding,
    belief: Vec<Particle>,
    anticipations: Vec<Anticipation>,
    learning: Learning,
}

impl Emulator {
    /// An emulator with K and nothing believed yet (C(0) = ∅).
    pub fn new(k: &WorldOntology, config: EmulatorConfig) -> Emulator {
        let params = UnderstandingParams {
            samples: config.particles.max(1),
            seed: config.seed,
            ..config.understanding.clone()
        };
        Emulator {
            context: ContextUnderstanding::new(k, params),
            config,
            belief: Vec::new(),
            anticipations: Vec::new(),
            learning: Learning::default(),
        }
    }

    /// Context understanding, C(t) ~ P(C(t) | N(t), K, C(t-1)): the increment refines the
    /// previous step's graphs (Algorithm 1).
    pub fn understand_context(
        &mut self,
        narrative: &str,
    ) -> Result<&StepUnderstanding, EmulatorError> {
        self.context
            .understand_step(narrative)
            .map_err(|d| EmulatorError::Narrative(crate::narrative::describe(&d, None)))
    }

    /// Imagination, X ~ P(X | C(t)): one particle world per sampled graph of the last
    /// step, imagined and settled; it replaces the belief.
    pub fn imagine(&mut self) -> &[Particle] {
        let kb = Knowledge::new(self.context.ontology());
        self.belief = self.imagined_worlds(&kb);
        &self.belief
    }

    /// The last step's graphs imagined and settled, with a seed of the step (the same
    /// worlds each time it is asked).
    pub(super) fn imagined_worlds(&self, kb: &Knowledge) -> Vec<Particle> {
        let graphs = self
            .context
            .steps
            .last()
            .map(|s| s.graphs.clone())
            .unwrap_or_default();
        let seed = self.config.seed ^ ((self.context.steps.len() as u64) << 40);
        particles::imagine_particles(&graphs, kb, seed, self.config.settle_s)
    }

    /// Transition and observation anticipation, X(t+1) ~ P(X(t+1) | U(t), X(t)): every
    /// particle run under the program (`None`: the narrative's own events) for
    /// `horizon_s`, and the events the particles agree on, with their probabilities.
    pub fn anticipate(
        &mut self,
        program: Option<&str>,
        horizon_s: f32,
    ) -> Result<&[Anticipation], EmulatorError> {
        if !(horizon_s.is_finite() && horizon_s >= 0.0) {
            return Err(EmulatorError::Input(format!(
                "the horizon must be a finite number of seconds >= 0, not {horizon_s}"
            )));
        }
        let program = program.map(actions::parse_program).transpose()?;
        let kb = Knowledge::new(self.context.ontology());
        let events = particles::run_particles(&mut self.belief, &kb, program.as_ref(), horizon_s);
        self.anticipations = super::imagine::anticipate_observation(&self.belief, &events);
        Ok(&self.anticipations)
    }

    /// Observation explanation, X(t) ~ P(X(t) | U, X, Z(t), C(t)): the observation fitted
    /// into the emulations the last step's graphs leave open, each weighed by the data.
    pub fn explain_observation(&self, z: &ObservationInput) -> Result<Explanation, EmulatorError> {
        let kb = Knowledge::new(self.context.ontology());
        let graphs = self.context.leaves();
        let emulations = emulations_of_graphs(&kb, graphs, z.models)?;
        let (ex, _) = explain_emulations(
            (z.gpu, z.kernels),
            z.observation,
            &emulations,
            z.models,
            &z.fit,
            (0, self.context.steps.len().saturating_sub(1) as u32),
        )?;
        Ok(ex)
    }

    /// One step of the loop: context understanding and imagination when there is a
    /// narrative increment, anticipation when there is an action, observation
    /// explanation when there is an observation.
    pub fn step(&mut self, input: StepInput) -> Result<BeliefStep, EmulatorError> {
        let mut seconds = Vec::new();
        let mut timed = |name: &'static str, started: Instant| {
            seconds.push((name, started.elapsed().as_secs_f64()));
        };
        let mut context = None;
        if let Some(n) = input.narrative {
            let started = Instant::now();
            let s = self.understand_context(n)?;
            context = Some((s.narrative.clone(), s.plausibility.clone()));
            timed("context understanding", started);
            let started = Instant::now();
            self.imagine();
            timed("imagination", started);
        }
        let mut anticipations = Vec::new();
        if let Some((program, horizon)) = input.action {
            let started = Instant::now();
            anticipations = self.anticipate(program, horizon)?.to_vec();
            timed("anticipation", started);
        }
        let mut explanation = None;
        if let Some(z) = &input.observation {
            let started = Instant::now();
            explanation = Some(self.explain_observation(z)?);
            timed("observation explanation", started);
        }
        Ok(BeliefStep {
            t: self.context.steps.len().saturating_sub(1),
            context,
            particles: self.belief.len(),
            anticipations,
            explanation,
            seconds,
        })
    }

    /// The particle worlds believed now.
    pub fn belief(&self) -> &[Particle] {
        &self.belief
    }

    /// The context understood so far, step by step.
    pub fn context(&self) -> &ContextUnderstanding {
        &self.context
    }
}

/// Learning, K(t+1) ~ P(K | K(t), experience), on the emulator's context
/// ([`Learning`]).
impl Emulator {
    /// [`Learning::learn_probabilities`] on this emulator's K.
    pub fn learn_probabilities(
        &mut self,
        class: &str,
        property: &str,
        observed: &[(&str, usize)],
    ) -> Result<Vec<ProbabilityUpdate>, EmulatorError> {
        self.learning
            .learn_probabilities(&mut self.context, class, property, observed)
    }

    /// [`Learning::learn_from_explanation`] on this emulator's context.
    pub fn learn_from_explanation(
        &mut self,
        ex: &crate::perception::fit::Explanation,
        models: &[crate::perception::fit::ObjectModel],
    ) -> (Vec<ProbabilityUpdate>, Vec<String>) {
        self.learning
            .learn_from_explanation(&mut self.context, ex, models)
    }

    /// K as learnt so far, written to `path` as one OWL functional-syntax document.
    pub fn save_ontology(
        &self,
        path: &std::path::Path,
        ontology_iri: &str,
    ) -> Result<(), EmulatorError> {
        Ok(self.context.ontology().save(path, ontology_iri)?)
    }
}
