//! Learning, K(t+1) ~ P(K | K(t), experience): the probabilities K annotates on its
//! alternatives (milk is in a bottle 0.6, a carton 0.3, a cup 0.1) move toward the
//! outcomes observed across steps: the mean of a Dirichlet whose prior is K's first
//! probabilities counted as [`PRIOR_STRENGTH`] observations. The updated K is the one
//! the next step understands with, and it can be saved as OWL.

use super::error::EmulatorError;
use crate::context::knowledge::np;
use crate::context::{ContextUnderstanding, Knowledge};

/// How many observations K's annotated probabilities count as.
pub const PRIOR_STRENGTH: f64 = 10.0;

/// One probability K changed, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbabilityUpdate {
    /// The axiom (`Milk ⊑ ∃isIn.MilkCarton`).
    pub axiom: String,
    /// Its probability before and after.
    pub before: f64,
    /// After.
    pub after: f64,
    /// In words.
    pub why: String,
}

/// What was seen of one class and property so far: K's first probabilities and the
/// outcomes counted.
#[derive(Clone, Debug, Default)]
struct Experience {
    prior: Vec<(String, f64)>,
    counts: Vec<usize>,
}

/// Everything seen so far, per class and property (`np:Milk`, `np:isIn`).
#[derive(Clone, Debug, Default)]
pub struct Learning {
    experience: std::collections::BTreeMap<(String, String), Experience>,
}

impl Learning {
    /// Learning: `observed` outcomes (filler class IRI, times seen) of `class property`
    /// (`np:Milk`, `np:isIn`) counted with everything seen before; every alternative K
    /// annotates gets p = (N0 p0 + n_f) / (N0 + n), N0 = [`PRIOR_STRENGTH`], p0 its first
    /// probability. An outcome K does not list is refused (K's alternatives are what can
    /// be learnt here).
    pub fn learn_probabilities(
        &mut self,
        context: &mut ContextUnderstanding,
        class: &str,
        property: &str,
        observed: &[(&str, usize)],
    ) -> Result<Vec<ProbabilityUpdate>, EmulatorError> {
        let alternatives = Knowledge::new(context.ontology()).probable_fillers(class, property);
        if alternatives.is_empty() {
            return Err(EmulatorError::Input(format!(
                "K annotates no probabilities on {class} {property}: nothing to learn"
            )));
        }
        let key = (class.to_string(), property.to_string());
        let seen = self.experience.entry(key).or_insert_with(|| Experience {
            prior: alternatives
                .iter()
                .map(|a| (a.class.clone(), a.probability))
                .collect(),
            counts: vec![0; alternatives.len()],
        });
        // Every outcome checked before any is counted: a refusal changes nothing.
        let mut index = Vec::with_capacity(observed.len());
        for (filler, n) in observed {
            let Some(i) = seen.prior.iter().position(|(c, _)| c == filler) else {
                return Err(EmulatorError::Input(format!(
                    "{filler} is not one of K's alternatives for {class} {property}: {}",
                    seen.prior
                        .iter()
                        .map(|(c, _)| c.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            };
            index.push((i, *n));
        }
        for (i, n) in index {
            seen.counts[i] += n;
        }
        let total: usize = seen.counts.iter().sum();
        let mut updates = Vec::new();
        for ((filler, p0), &n) in seen.prior.iter().zip(&seen.counts) {
            let before = alternatives
                .iter()
                .find(|a| &a.class == filler)
                .map(|a| a.probability)
                .unwrap_or(*p0);
            let after = (PRIOR_STRENGTH * p0 + n as f64) / (PRIOR_STRENGTH + total as f64);
            let axiom = format!(
                "{} ⊑ ∃{}.{}",
                crate::context::knowledge::short(class),
                crate::context::knowledge::short(property),
                crate::context::knowledge::short(filler)
            );
            updates.push(ProbabilityUpdate {
                why: format!(
                    "{axiom}: p {before:.3} -> {after:.3} ({n} of {total} outcomes seen; K's {p0:.2} counts as {PRIOR_STRENGTH} observations)"
                ),
                axiom,
                before,
                after,
            });
        }
        let values: Vec<(&str, f64)> = seen
            .prior
            .iter()
            .zip(&updates)
            .map(|((filler, _), u)| (filler.as_str(), u.after))
            .collect();
        context.ontology_mut().set_some_values_annotations(
            (class, property),
            &np("probability"),
            &values,
        );
        Ok(updates)
    }

    /// Learning from perception: every vessel an observation explanation found holding
    /// one of the context's fluids (an entity the imagination inferred for it) is one
    /// outcome of `fluid isIn` for [`Learning::learn_probabilities`], counted as the
    /// alternative K annotates that its fitted model's class is. Returns the updates and,
    /// in words, each outcome that could not be counted (K annotates nothing for the
    /// fluid's class, or the class found is none of its alternatives).
    pub fn learn_from_explanation(
        &mut self,
        context: &mut ContextUnderstanding,
        ex: &crate::perception::fit::Explanation,
        models: &[crate::perception::fit::ObjectModel],
    ) -> (Vec<ProbabilityUpdate>, Vec<String>) {
        let is_in = np("isIn");
        let mut outcomes: Vec<(String, String)> = Vec::new();
        let mut notes = Vec::new();
        {
            let kb = Knowledge::new(context.ontology());
            for f in &ex.found {
                let fluid = context.leaves().iter().find_map(|g| {
                    let vessel = g.entity(&f.entity)?;
                    g.entity(vessel.inferred_for.as_deref()?).cloned()
                });
                let Some(fluid) = fluid else { continue };
                let found = &models[f.model].iri;
                let alternatives = kb.probable_fillers(&fluid.class_iri, &is_in);
                match alternatives.iter().find(|a| kb.is_a(found, &a.class)) {
                    Some(a) => outcomes.push((fluid.class_iri.clone(), a.class.clone())),
                    None => notes.push(format!(
                        "{} was seen in {} ({}): {}, so there is nothing to learn from it",
                        fluid.id,
                        f.entity,
                        kb.label(found),
                        if alternatives.is_empty() {
                            format!(
                                "K annotates no probabilities on {} isIn",
                                crate::context::knowledge::short(&fluid.class_iri)
                            )
                        } else {
                            "it is none of the alternatives K annotates".to_string()
                        }
                    )),
                }
            }
        }
        if outcomes.is_empty() && notes.is_empty() {
            notes.push(
                "the observation found no vessel holding one of the context's fluids: nothing to learn"
                    .into(),
            );
        }
        let mut updates = Vec::new();
        for (class, filler) in outcomes {
            match self.learn_probabilities(context, &class, &is_in, &[(&filler, 1)]) {
                Ok(u) => updates.extend(u),
                Err(e) => notes.push(e.to_string()),
            }
        }
        (updates, notes)
    }
}
