//! What perception looks for: a narrative's entities as targets (the graph's placement,
//! the models their classes admit, what the observing events say of them) and a BOP
//! models folder as the fit's models.

use super::PerceptionError;
use super::appearance::ChromaDensity;
use super::attention::Attended;
use super::bop::read_json;
use super::bop_frames::mesh_from_model;
use super::evaluate::EvalModel;
use super::fit::{ObjectModel, Placement, Rests, Target};
use super::stances::{ClassSize, cache_dir, model_rests, searched_stances};
use crate::context::{Knowledge, SceneGraph, UnderstandingParams, understand_context};
use crate::ontology::WorldOntology;
use crate::physics::resting::DropParams;
use std::collections::BTreeMap;
use std::path::Path;

/// The fit's models from a BOP models folder (`models_info.json`, PLY in mm, in any
/// frame) and its `models_classes.json` (obj_id to class, IRI, material); a class given
/// by label only is grounded in K. One model per way it rests on a support
/// ([`super::stances`]), its mesh in its own frame.
pub fn load_object_models(
    dir: &Path,
    models: &BTreeMap<u32, EvalModel>,
    kb: &Knowledge,
    rests: Rests,
) -> Result<Vec<ObjectModel>, PerceptionError> {
    let path = dir.join("models_classes.json");
    let classes = read_json(&path).map_err(|e| {
        PerceptionError::Input(format!("{e}; perception needs it to know what each model is (obj_id to {{\"class\", \"material\"}})"))
    })?;
    let mut out = Vec::new();
    for (&id, m) in models {
        let entry = classes.get(id.to_string()).ok_or_else(|| {
            PerceptionError::Input(format!(
                "{}: obj_id {id} has a model but no entry (expected \"{id}\": {{\"class\": ..., \"material\": ...}})",
                path.display()
            ))
        })?;
        let class = super::declared::entry_word(entry).ok_or_else(|| {
            PerceptionError::Input(format!(
                "{}: obj_id {id}: expected a \"class\" (or \"label\") string",
                path.display()
            ))
        })?;
        let iri = class_iri(entry, class, id, &path, kb)?;
        let glass = entry.get("material").and_then(|c| c.as_str()) == Some("glass");
        let mut mesh = mesh_from_model(&m.points, &m.triangles);
        mesh.colors.clone_from(&m.colors);
        let mut model = ObjectModel::new(id, class, &iri, glass, mesh, false);
        if !glass {
            model.appearance = ChromaDensity::of(model.mesh.colors.iter().copied());
        }
        if rests == Rests::ModelUp {
            // More than a handful of symmetries about the up axis: a body of revolution.
            let symmetric = m.symmetries.len() > 8;
            out.push(model.in_stance(Default::default(), symmetric));
            continue;
        }
        let found = model_rests(m, &DropParams::default(), cache_dir().as_deref()).ok_or_else(|| {
            PerceptionError::Input(format!(
                "{}: obj_id {id}: its model's vertices span no volume (or one is not finite): it has no way to rest on a support; check the PLY file",
                dir.display()
            ))
        })?;
        let size = class_size(kb, &iri);
        for (stance, symmetric) in searched_stances(m, &found, size.as_ref()) {
            out.push(model.clone().in_stance(stance, symmetric));
        }
    }
    Ok(out)
}

/// The K class a `models_classes.json` entry names: its "iri" when K has that class,
/// else its word (`class`) grounded in K's labels.
fn class_iri(
    entry: &serde_json::Value,
    class: &str,
    id: u32,
    path: &Path,
    kb: &Knowledge,
) -> Result<String, PerceptionError> {
    match entry.get("iri").and_then(|c| c.as_str()) {
        Some(i) if !kb.k.classes().any(|c| c == i) => Err(PerceptionError::Input(format!(
                "{}: obj_id {id}: the \"iri\" <{i}> is no class of K{}",
                path.display(),
                kb.class_of_word(class)
                    .ok()
                    .map(|known| format!(" (its \"class\" '{class}' is <{known}>: give that IRI, or leave \"iri\" out)"))
                    .unwrap_or_else(|| ": give an IRI of K's classes, or a \"class\" label K knows".into())
            ))),
        Some(i) => Ok(i.to_string()),
        None => kb.class_of_word(class).map_err(|nearest| {
            PerceptionError::Input(format!(
                "{}: obj_id {id}: the class '{class}' is no class of K: no label, IRI or local name of one (nearest labels: {}; or give its \"iri\")",
                path.display(),
                nearest
                    .iter()
                    .map(|l| format!("'{l}'"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        }),
    }
}

/// K's size of the class at `iri`, unless K measured it on the very mesh being loaded
/// (a size from a mesh cannot say how the class stands).
fn class_size(kb: &Knowledge, iri: &str) -> Option<ClassSize> {
    let measured = |from: &str| {
        kb.inherited(iri, super::declared::SIZE_FROM_MESH)
            .is_some_and(|(_, on)| on == from)
    };
    match (
        kb.triple(iri, "sizeMinMetres"),
        kb.triple(iri, "sizeMaxMetres"),
    ) {
        (Some((min, from)), Some((max, _))) if !measured(&from) => Some(ClassSize { min, max }),
        _ => None,
    }
}

/// The movable entities of the narrative's most probable scene graph with the models
/// their classes admit (the class's own, else its subclasses'); supports, agents, rooms
/// and parts are not looked for. (All the graphs the narrative leaves open:
/// [`super::emulations::emulations_from_narrative`].)
pub fn targets_from_narrative(
    text: &str,
    k: &WorldOntology,
    models: &[ObjectModel],
    seed: u64,
) -> Result<Vec<Target>, PerceptionError> {
    let cu = understand_for_perception(text, k, seed)?;
    let kb = Knowledge::new(cu.ontology());
    let step = cu
        .steps
        .last()
        .ok_or(PerceptionError::Input("the narrative is empty".into()))?;
    let g = step
        .graphs
        .iter()
        .max_by(|a, b| a.weight.total_cmp(&b.weight))
        .ok_or(PerceptionError::Input(
            "the narrative gives no scene graph".into(),
        ))?;
    Ok(targets_of_graph(&kb, g, models))
}

/// The targets of BOP's 6D localisation task: per (obj_id, instance count), that many
/// entities (`obj_000005_1`, ...) of the model's class, each with every stance of that
/// model, resting on the support; an obj_id with no model gets no candidates (reported
/// as not found).
pub fn targets_of_bop(objects: &[(u32, usize)], models: &[ObjectModel]) -> Vec<Target> {
    let mut out = Vec::new();
    for &(obj_id, count) in objects {
        let candidates: Vec<usize> = (0..models.len())
            .filter(|&i| models[i].obj_id == obj_id)
            .collect();
        let class = candidates
            .first()
            .map(|&c| models[c].class.clone())
            .unwrap_or_else(|| format!("obj_id {obj_id}"));
        for n in 1..=count {
            out.push(Target {
                entity: format!("obj_{obj_id:06}_{n}"),
                class: class.clone(),
                candidates: candidates.clone(),
                placement: Placement::Resting,
                support_heights: None,
                stands_for: None,
                attended: Attended::Unstated,
            });
        }
    }
    out
}

/// The narrative understood as perception reads it (M = 4, `seed`).
pub fn understand_for_perception(
    text: &str,
    k: &WorldOntology,
    seed: u64,
) -> Result<crate::context::ContextUnderstanding, PerceptionError> {
    let params = UnderstandingParams {
        samples: 4,
        seed,
        ..Default::default()
    };
    understand_context(text, k, params)
        .map_err(|d| PerceptionError::Narrative(crate::narrative::describe(&d, None)))
}

/// The entities of one scene graph to look for: the movable ones the narrative states,
/// and the vessels imagined for its fluids (the data may show which); supports, agents,
/// rooms, parts and fluids in a vessel are not looked for.
pub fn targets_of_graph(kb: &Knowledge, g: &SceneGraph, models: &[ObjectModel]) -> Vec<Target> {
    let np = crate::context::knowledge::np;
    let mut out = Vec::new();
    // Classes the narrative names: one entity's vaguer word does not stand for a class
    // another entity is named by ("a cup and a mug": the cup is not the mug).
    let named: Vec<&str> = g
        .entities
        .iter()
        .filter(|e| !e.inferred)
        .map(|e| e.class_iri.as_str())
        .collect();
    let attended = attended_entities(kb, g);
    for e in &g.entities {
        let vessel_of = e.inferred_for.as_ref().filter(|_| e.inferred);
        // A fluid is seen through its vessel.
        let in_vessel = kb.entity_facts(e).fluid && g.placement(&e.id).is_some();
        let skip = (e.inferred && vessel_of.is_none())
            || in_vessel
            || e.part_of.is_some()
            || kb.is_a(&e.class_iri, &np("Agent"))
            || kb.is_a(&e.class_iri, &np("Room"))
            || g.relations
                .iter()
                .any(|r| r.object == e.id && r.predicate == crate::context::Predicate::On);
        if skip {
            continue;
        }
        // The narrative's word is the most specific name the speaker used: its own
        // class's models when there are any, else those of its subclasses that no other
        // entity is named by (a "rinse fluid bottle" without a model of its own may be
        // the large or the medium one; the data decides).
        let own: Vec<usize> = (0..models.len())
            .filter(|&i| models[i].iri == e.class_iri)
            .collect();
        let candidates = if own.is_empty() {
            (0..models.len())
                .filter(|&i| {
                    kb.is_a(&models[i].iri, &e.class_iri)
                        && !named.contains(&models[i].iri.as_str())
                })
                .collect()
        } else {
            own
        };
        let placement = if crate::context::spatial::held_by(kb, g, &e.id).is_some() {
            Placement::Held
        } else {
            Placement::Resting
        };
        let support_heights = g.placement(&e.id).and_then(|r| {
            let class = g.class_of(&r.object);
            let lo = kb.triple(class, "sizeMinMetres")?.0[1];
            let hi = kb.triple(class, "sizeMaxMetres")?.0[1];
            (r.predicate == crate::context::Predicate::On).then_some((lo as f32, hi as f32))
        });
        out.push(Target {
            entity: e.id.clone(),
            class: kb.label(&e.class_iri),
            candidates,
            placement,
            support_heights,
            stands_for: vessel_of.map(|f| format!("the vessel of {f}")),
            attended: match &attended {
                None => Attended::Unstated,
                Some(a) if a.contains(&e.id) => Attended::Looked,
                Some(a) if g.ancestors(&e.id).iter().any(|p| a.contains(p)) => Attended::OnLooked,
                Some(_) => Attended::Elsewhere,
            },
        });
    }
    out
}

/// What the robot looks at: the objects of the narrative's observing events and what
/// their agents hold; None when it says nothing of looking.
fn attended_entities(kb: &Knowledge, g: &SceneGraph) -> Option<Vec<String>> {
    let np = crate::context::knowledge::np;
    let looking: Vec<_> = g
        .events
        .iter()
        .filter(|ev| kb.is_a(&ev.class_iri, &np("Observing")))
        .collect();
    if looking.is_empty() {
        return None;
    }
    let agents: Vec<&String> = looking
        .iter()
        .filter_map(|ev| ev.participants.get("agent"))
        .collect();
    let mut out: Vec<String> = looking
        .iter()
        .filter_map(|ev| ev.participants.get("object").cloned())
        .collect();
    out.extend(g.entities.iter().filter_map(|e| {
        let holder = crate::context::spatial::held_by(kb, g, &e.id)?;
        agents
            .iter()
            .any(|a| a.as_str() == holder)
            .then(|| e.id.clone())
    }));
    Some(out)
}
