//! Observation explanation over the emulations X(k) a narrative leaves open (section
//! III.G, equation (1)): the scene graphs that differ in what there is to see (the
//! yellow fluid in the narrative's bottle, or in an imagined flask) are fitted to the
//! data in one search, each weighed by its prior from C(t) and by how well the data fits
//! into it, and resampled.

use super::PerceptionError;
use super::bop::Estimate;
pub use super::explanation::EmulationWeight;
use super::fit::{Explanation, FitParams, ObjectModel, POSTERIOR_TEMPERATURE, Target};
use super::observation::Observation;
use super::perceive::perceive_image;
use super::targets::{targets_of_graph, understand_for_perception};
use crate::context::{Knowledge, SceneGraph};
use crate::ontology::WorldOntology;
use crate::perception::kernels::PerceptionKernels;
use crate::render::GpuContext;
use rand_core::SeedableRng;

/// Log-likelihood ratio an emulation pays per refinement step that still moved one of
/// its imagined entities: of two emulations the data fits as well, the one it had to be
/// pushed harder into is the less probable (the paper's effort).
pub const EFFORT_LLR: f64 = 2.0;

/// Emulations kept, the most probable first.
pub const MAX_EMULATIONS: usize = 16;

/// Draws of the resampling (as many as the graphs a step samples by default).
pub const EMULATION_DRAWS: usize = 32;

/// What one group of the narrative's scene graphs asks to be seen, and its prior.
#[derive(Clone, Debug)]
pub struct Emulation {
    /// P(X(k) | C(t)): the weight of its graphs among the step's leaves.
    pub prior: f64,
    /// The entities to look for.
    pub targets: Vec<Target>,
    /// Where its graphs put the narrative's fluids ("fluid_1 in flask_1 (imagined)").
    pub summary: String,
}

/// The emulations of a narrative: its last step's leaves ([`emulations_of_graphs`]).
pub fn emulations_from_narrative(
    text: &str,
    k: &WorldOntology,
    models: &[ObjectModel],
    seed: u64,
) -> Result<Vec<Emulation>, PerceptionError> {
    let cu = understand_for_perception(text, k, seed)?;
    emulations_of_graphs(&Knowledge::new(cu.ontology()), cu.leaves(), models)
}

/// The emulations of weighted scene graphs (a step's leaves, or a belief's graphs):
/// grouped by the targets they ask to be seen, priors summed, the most probable
/// [`MAX_EMULATIONS`] kept and their priors normalised.
pub fn emulations_of_graphs(
    kb: &Knowledge,
    graphs: &[SceneGraph],
    models: &[ObjectModel],
) -> Result<Vec<Emulation>, PerceptionError> {
    let mut groups: Vec<(String, Emulation, Vec<String>)> = Vec::new();
    for g in graphs {
        let targets = targets_of_graph(kb, g, models);
        let key = format!(
            "{:?}",
            targets
                .iter()
                .map(|t| (
                    t.stands_for.as_ref().unwrap_or(&t.entity),
                    &t.candidates,
                    t.placement,
                    t.support_heights.map(|(a, b)| (a.to_bits(), b.to_bits()))
                ))
                .collect::<Vec<_>>()
        );
        let summary = fluids_summary(kb, g);
        match groups.iter_mut().find(|(k, _, _)| *k == key) {
            Some((_, e, said)) => {
                e.prior += g.weight;
                if !said.contains(&summary) {
                    said.push(summary);
                }
            }
            None => groups.push((
                key,
                Emulation {
                    prior: g.weight,
                    targets,
                    summary: String::new(),
                },
                vec![summary],
            )),
        }
    }
    if groups.is_empty() {
        return Err(PerceptionError::Input(
            "the narrative gives no scene graph".into(),
        ));
    }
    // Stable: the tree's order breaks ties.
    groups.sort_by(|a, b| b.1.prior.total_cmp(&a.1.prior));
    groups.truncate(MAX_EMULATIONS);
    let total: f64 = groups.iter().map(|g| g.1.prior).sum();
    Ok(groups
        .into_iter()
        .map(|(_, mut e, said)| {
            e.prior /= total;
            e.summary = said.join(" or ");
            e
        })
        .collect())
}

/// Where graph `g` puts the narrative's fluids.
fn fluids_summary(kb: &Knowledge, g: &SceneGraph) -> String {
    let said: Vec<String> = g
        .entities
        .iter()
        .filter(|e| kb.entity_facts(e).fluid && !e.inferred)
        .filter_map(|e| {
            let vessel = g.placement(&e.id)?;
            let how = match g.entity(&vessel.object) {
                Some(v) if v.inferred => "imagined",
                _ => "the narrative's",
            };
            Some(format!("{} in {} ({how})", e.id, vessel.object))
        })
        .collect();
    if said.is_empty() {
        "as the narrative says it".into()
    } else {
        said.join(", ")
    }
}

/// All emulations' targets as one search: those every emulation has, and for each
/// imagined entity ("the vessel of fluid_1") one target whose candidates are every
/// emulation's models for it, so that the data says which, if any, it shows. `None` when
/// the emulations differ in more than their imagined entities.
pub fn joint_targets(emulations: &[Emulation]) -> Option<Vec<Target>> {
    let said = |e: &Emulation| -> Vec<Target> {
        e.targets
            .iter()
            .filter(|t| t.stands_for.is_none())
            .cloned()
            .collect()
    };
    let first = said(emulations.first()?);
    let same = |a: &Target, b: &Target| {
        a.entity == b.entity
            && a.candidates == b.candidates
            && a.placement == b.placement
            && a.support_heights == b.support_heights
    };
    for e in emulations {
        let s = said(e);
        if s.len() != first.len() || !s.iter().zip(&first).all(|(a, b)| same(a, b)) {
            return None;
        }
    }
    let mut out = first;
    for e in emulations {
        for t in e.targets.iter().filter(|t| t.stands_for.is_some()) {
            let slot = t.stands_for.clone().expect("filtered");
            match out
                .iter_mut()
                .find(|x| x.stands_for.as_ref() == Some(&slot))
            {
                Some(x) => {
                    for &c in &t.candidates {
                        if !x.candidates.contains(&c) {
                            x.candidates.push(c);
                        }
                    }
                }
                None => out.push(Target {
                    entity: slot_entity(&slot),
                    class: slot.trim_start_matches("the ").to_string(),
                    ..t.clone()
                }),
            }
        }
    }
    out.retain(|t| t.stands_for.is_none() || !t.candidates.is_empty());
    Some(out)
}

/// The id the joint search gives an imagined entity ("the_vessel_of_fluid_1").
fn slot_entity(stands_for: &str) -> String {
    stands_for.replace(' ', "_")
}

/// Weighs each emulation by the joint explanation `ex` of [`joint_targets`]:
/// log w(k) = log prior(k) + (LLR(k) - EFFORT_LLR x effort(k)) / T, where LLR(k) is
/// what its own imagined entities earn (the best of its models at the place the data
/// chose for that entity; 0 where the data shows none, or where the class has no model
/// to look for), T = [`POSTERIOR_TEMPERATURE`]; then `draws` by systematic resampling
/// (seeded).
pub fn weigh_emulations(
    emulations: &[Emulation],
    ex: &Explanation,
    seed: u64,
    draws: usize,
) -> Vec<EmulationWeight> {
    let earned: Vec<(f64, usize)> = emulations
        .iter()
        .map(|e| {
            let mut llr = 0.0;
            let mut effort = 0;
            for t in e.targets.iter().filter(|t| t.stands_for.is_some()) {
                let slot = t.stands_for.as_deref().map(slot_entity);
                let Some(f) = ex.found.iter().find(|f| slot.as_ref() == Some(&f.entity)) else {
                    continue;
                };
                let own = f
                    .model_llrs
                    .iter()
                    .filter(|(m, _)| t.candidates.contains(m))
                    .map(|x| x.1)
                    .fold(f64::NEG_INFINITY, f64::max);
                if own.is_finite() {
                    llr += own;
                    effort += f.effort;
                }
            }
            (llr, effort)
        })
        .collect();
    let log_w: Vec<f64> = emulations
        .iter()
        .zip(&earned)
        .map(|(e, &(llr, effort))| {
            e.prior.ln() + (llr - EFFORT_LLR * effort as f64) / POSTERIOR_TEMPERATURE
        })
        .collect();
    let best = log_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let w: Vec<f64> = log_w.iter().map(|l| (l - best).exp()).collect();
    let sum: f64 = w.iter().sum();
    let posterior: Vec<f64> = w.iter().map(|x| x / sum).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0xe3a1);
    let counts = crate::random::systematic_counts(&posterior, draws, &mut rng);
    emulations
        .iter()
        .zip(earned)
        .zip(posterior.iter().zip(counts))
        .map(|((e, (llr, effort)), (&p, draws))| EmulationWeight {
            summary: e.summary.clone(),
            prior: e.prior,
            llr,
            effort,
            posterior: p,
            draws,
        })
        .collect()
}

/// Observation explanation over the emulations: one image explained by all of them at
/// once ([`joint_targets`]), each weighed ([`weigh_emulations`]); an imagined entity
/// found is named as the most probable emulation that has it names it. Emulations that
/// differ in more than imagined entities are not fitted together: the most probable is
/// fitted, and the others keep their priors (said in the summaries).
pub fn explain_emulations(
    (gpu, kernels): (&GpuContext, &PerceptionKernels),
    obs: &Observation,
    emulations: &[Emulation],
    models: &[ObjectModel],
    params: &FitParams,
    ids: (u32, u32),
) -> Result<(Explanation, Vec<Estimate>), PerceptionError> {
    let first = emulations.first().ok_or(PerceptionError::Input(
        "the narrative gives no scene graph".into(),
    ))?;
    let joint = joint_targets(emulations);
    let targets = joint.clone().unwrap_or_else(|| first.targets.clone());
    let (mut ex, estimates) = perceive_image((gpu, kernels), obs, &targets, models, params, ids)?;
    if joint.is_none() {
        ex.emulations = emulations
            .iter()
            .map(|e| EmulationWeight {
                summary: format!("{} (not fitted: the graphs differ in more than what they imagine, so only the most probable was)", e.summary),
                prior: e.prior,
                llr: 0.0,
                effort: 0,
                posterior: e.prior,
                draws: 0,
            })
            .collect();
        return Ok((ex, estimates));
    }
    ex.emulations = weigh_emulations(emulations, &ex, params.seed, EMULATION_DRAWS);
    let best = (0..emulations.len())
        .max_by(|&a, &b| {
            ex.emulations[a]
                .posterior
                .total_cmp(&ex.emulations[b].posterior)
        })
        .expect("one or more");
    for f in &mut ex.found {
        if let Some(t) = emulations[best]
            .targets
            .iter()
            .find(|t| t.stands_for.as_deref().map(slot_entity).as_ref() == Some(&f.entity))
        {
            f.entity = t.entity.clone();
        }
    }
    Ok((ex, estimates))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::fit::{Fitted, Placement};
    use glam::Affine3A;

    fn target(entity: &str, candidates: Vec<usize>, stands_for: Option<&str>) -> Target {
        Target {
            entity: entity.into(),
            class: entity.into(),
            candidates,
            placement: Placement::Resting,
            support_heights: None,
            stands_for: stands_for.map(str::to_string),
            attended: crate::perception::attention::Attended::Unstated,
        }
    }

    fn found(entity: &str, model_llrs: Vec<(usize, f64)>, effort: usize) -> Fitted {
        Fitted {
            entity: entity.into(),
            model: model_llrs[0].0,
            world_from_object: Affine3A::IDENTITY,
            llr: model_llrs[0].1,
            visible_pixels: 100,
            effort,
            spread: (0.0, 0.0),
            cues: Default::default(),
            runner_up: None,
            runner_up_cues: None,
            class_posterior: Vec::new(),
            model_llrs,
            hypotheses: 0,
        }
    }

    #[test]
    fn emulations_are_weighed_by_what_their_imagined_entities_earn() {
        let slot = "the vessel of fluid_1";
        let said = target("mug_1", vec![0], None);
        let emulations = vec![
            Emulation {
                prior: 0.5,
                targets: vec![said.clone()],
                summary: "fluid_1 in mug_1 (the narrative's)".into(),
            },
            Emulation {
                prior: 0.25,
                targets: vec![said.clone(), target("flask_1", vec![1], Some(slot))],
                summary: "fluid_1 in flask_1 (imagined)".into(),
            },
            Emulation {
                prior: 0.25,
                targets: vec![said.clone(), target("vial_1", vec![2], Some(slot))],
                summary: "fluid_1 in vial_1 (imagined)".into(),
            },
        ];
        let joint = joint_targets(&emulations).expect("they differ only in the vessel");
        assert_eq!(joint.len(), 2);
        assert_eq!(joint[1].entity, "the_vessel_of_fluid_1");
        assert_eq!(joint[1].candidates, vec![1, 2]);
        let ex = Explanation {
            support: (0.0, String::new()),
            found: vec![
                found("mug_1", vec![(0, 900.0)], 1),
                found("the_vessel_of_fluid_1", vec![(1, 50.0), (2, 25.0)], 2),
            ],
            not_found: Vec::new(),
            hypotheses: 0,
            emulations: Vec::new(),
            attention: Vec::new(),
        };
        let w = weigh_emulations(&emulations, &ex, 0, 1000);
        // By hand: log w = ln prior + (llr - 2 effort) / 25.
        let raw = [
            0.5f64.ln(),
            0.25f64.ln() + (50.0 - 4.0) / 25.0,
            0.25f64.ln() + (25.0 - 4.0) / 25.0,
        ];
        let z: f64 = raw.iter().map(|l| l.exp()).sum();
        for (k, l) in raw.iter().enumerate() {
            assert!((w[k].posterior - l.exp() / z).abs() < 1e-12, "{w:?}");
        }
        assert_eq!(w[1].llr, 50.0);
        assert_eq!(w[0].llr, 0.0);
        // Systematic draws: each within one of 1000 times its posterior.
        for x in &w {
            assert!(
                (x.draws as f64 - 1000.0 * x.posterior).abs() <= 1.0,
                "{w:?}"
            );
        }
        assert_eq!(w.iter().map(|x| x.draws).sum::<usize>(), 1000);
        // Graphs that differ in what they say are not searched together.
        let other = Emulation {
            prior: 0.1,
            targets: vec![target("cup_1", vec![3], None)],
            summary: String::new(),
        };
        assert!(joint_targets(&[emulations[0].clone(), other]).is_none());
    }
}
