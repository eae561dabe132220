//! Classes a models folder declares that K lacks (the dynamic ontology): an entry of
//! `models_classes.json` whose word is no class of K and that names a `"parent"` (a
//! class or label of K) becomes a class of K at run time, labelled with its word, a
//! subclass of its parent, sized from its mesh as it most commonly rests, with its
//! material when given. So a BOP dataset's objects need one line each, no OWL.

use super::PerceptionError;
use super::bop::read_json;
use super::evaluate::EvalModel;
use super::stances::{cache_dir, model_rests, searched_stances};
use crate::context::Knowledge;
use crate::context::knowledge::NP;
use crate::ontology::WorldOntology;
use crate::physics::resting::DropParams;
use glam::Vec3;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// The annotation that marks a class's size as measured on its own mesh.
pub const SIZE_FROM_MESH: &str = "sizeFromMesh";

/// A declared class's size range around its mesh's upright extent, as a share of it.
pub const DECLARED_SIZE_SPREAD: f64 = 0.15;

/// The word an entry names its class by: `"class"`, else `"label"`.
pub fn entry_word(entry: &Value) -> Option<&str> {
    entry
        .get("class")
        .or_else(|| entry.get("label"))
        .and_then(|c| c.as_str())
}

/// The x, height, z extent of model `m` resting as it most commonly does (metres).
fn upright_extent(m: &EvalModel) -> Option<Vec3> {
    let rests = model_rests(m, &DropParams::default(), cache_dir().as_deref())?;
    let (stance, _) = *searched_stances(m, &rests, None).first()?;
    let (lo, hi) = m.points.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| {
            let q = stance.upright_from_model * (*p * 1e-3).as_vec3();
            (lo.min(q), hi.max(q))
        },
    );
    Some(hi - lo)
}

fn metres(v: Vec3, scale: f64) -> String {
    format!(
        "{:.4} {:.4} {:.4}",
        v.x as f64 * scale,
        v.y as f64 * scale,
        v.z as f64 * scale
    )
}

/// The components that declare class `iri` named `word` under `parent`: its label, its
/// size measured on model `m` (marked as such), its material when `entry` gives one.
fn declared_components(
    iri: &str,
    word: &str,
    parent: &str,
    m: &EvalModel,
    entry: &Value,
) -> Vec<horned_owl::model::AnnotatedComponent<horned_owl::model::ArcStr>> {
    let mut components = WorldOntology::class_definition(iri, Some(word.trim()), Some(parent));
    if let Some(e) = upright_extent(m) {
        components.push(WorldOntology::literal_annotation(
            iri,
            &format!("{NP}sizeMinMetres"),
            &metres(e, 1.0 - DECLARED_SIZE_SPREAD),
        ));
        components.push(WorldOntology::literal_annotation(
            iri,
            &format!("{NP}sizeMaxMetres"),
            &metres(e, 1.0 + DECLARED_SIZE_SPREAD),
        ));
        // Measured on the mesh as it most commonly rests, so it says nothing of how
        // the class stands: the fit must not choose rests by it.
        components.push(WorldOntology::literal_annotation(
            iri,
            &format!("{NP}{SIZE_FROM_MESH}"),
            "true",
        ));
    }
    if let Some(material) = entry.get("material").and_then(|v| v.as_str()) {
        let mut c = material.chars();
        let named: String = c
            .next()
            .map(|f| f.to_uppercase().chain(c).collect())
            .unwrap_or_default();
        components.push(WorldOntology::literal_annotation(
            iri,
            &format!("{NP}defaultMaterial"),
            &named,
        ));
    }
    components
}

/// K with the classes `dir/models_classes.json` declares (see the module's
/// documentation); K itself when it declares none. An entry whose word K lacks and
/// that names no parent, or a parent K lacks, is refused with the nearest labels.
pub fn with_declared_classes(
    k: &WorldOntology,
    dir: &Path,
    models: &BTreeMap<u32, EvalModel>,
) -> Result<WorldOntology, PerceptionError> {
    let path = dir.join("models_classes.json");
    let Ok(classes) = read_json(&path) else {
        // load_object_models says what is wrong with it.
        return Ok(k.clone());
    };
    let mut out = k.clone();
    for (&id, m) in models {
        let Some(entry) = classes.get(id.to_string()) else {
            continue;
        };
        let Some(word) = entry_word(entry) else {
            continue;
        };
        if entry.get("iri").is_some() || Knowledge::new(&out).class_of_word(word).is_ok() {
            continue;
        }
        let nearest = |n: Vec<String>| {
            n.iter()
                .map(|l| format!("'{l}'"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let Some(parent_word) = entry.get("parent").and_then(|p| p.as_str()) else {
            let n = Knowledge::new(&out).class_of_word(word).unwrap_err();
            return Err(PerceptionError::Input(format!(
                "{}: obj_id {id}: the class '{word}' is no class of K (nearest labels: {}); to add it, give its \"parent\" (a class or label K knows, e.g. \"parent\": \"container\")",
                path.display(),
                nearest(n)
            )));
        };
        let parent = Knowledge::new(&out).class_of_word(parent_word).map_err(|n| {
            PerceptionError::Input(format!(
                "{}: obj_id {id}: the \"parent\" '{parent_word}' of '{word}' is no class of K (nearest labels: {})",
                path.display(),
                nearest(n)
            ))
        })?;
        let iri = crate::narrative::new_class_iri(word);
        let components = declared_components(&iri, word, &parent, m, entry);
        for c in components {
            out.add(c);
        }
    }
    Ok(out)
}
