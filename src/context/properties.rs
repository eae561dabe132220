//! ResolveObjectProperties (line 20 of Algorithm 1): colour, material, size, shape, mass
//! of every entity, stated where the narrative says them, else from K's defaults and
//! ranges, drawn where K leaves a choice.

use super::graph::*;
use super::knowledge::{Knowledge, np, short};
use super::passes::{PassContext, Step, drive, fork_draws, fork_each};
use crate::narrative::WordClass;

/// Probability of a stated property changing between steps with nothing to explain it.
pub const UNEXPLAINED_PROPERTY_CHANGE: f64 = 0.05;

/// The solid materials K knows (what a thing without a default may be made of).
fn solid_materials(kb: &Knowledge) -> Vec<String> {
    kb.subclasses(&np("Material"))
        .into_iter()
        .filter(|m| !["Liquid", "Granular", "Fabric"].contains(&short(m).as_str()))
        .collect()
}

/// A stated mass (`a`, quoted `quote`) for entity `i`: checked against K's range and
/// against a mass the same step stated before.
fn apply_stated_mass(
    g: &mut SceneGraph,
    i: usize,
    cx: &PassContext,
    a: &StatedAttribute,
    quote: &str,
) {
    let Some(m) = a.mass_kg else { return };
    let (id, class) = (g.entities[i].id.clone(), g.entities[i].class_iri.clone());
    let lo = cx.kb.number(&class, "massMinKg");
    let hi = cx.kb.number(&class, "massMaxKg");
    if let (Some((lo, from)), Some((hi, _))) = (lo, hi)
        && (m < lo || m > hi)
    {
        g.flag(
                Verdict::Implausible,
                format!(
                    "{quote}: a {} of {m} kg is outside K's range {lo}..{hi} kg (np:massMinKg/np:massMaxKg on {})",
                    cx.kb.label(&class),
                    short(&from)
                ),
                Some(a.statement),
            );
        return;
    }
    // Two masses stated in one step for one object cannot both hold; a later
    // step may weigh it again (what is in it changed).
    if let Some(old) = &g.entities[i].properties.mass_kg
        && let Some(before) = old.stated.filter(|s| s.step == a.statement.step)
        && (old.value - m).abs() > 1e-9
    {
        let reason = format!(
            "{quote} contradicts {}: {id} cannot weigh {} kg and {m} kg at once",
            cx.quote(before),
            old.value
        );
        g.flag(Verdict::Contradictory, reason.clone(), Some(a.statement));
        g.explain(format!("ResolveObjectProperties: not applied: {reason}"));
        return;
    }
    g.entity_at_mut(i).properties.mass_kg = Some(Valued {
        value: m,
        stated: Some(a.statement),
        why: format!("stated: {quote}"),
    });
}

fn apply_stated(g: &mut SceneGraph, i: usize, cx: &mut PassContext) {
    let stated = std::mem::take(&mut g.entity_at_mut(i).stated);
    let id = g.entities[i].id.clone();
    for a in stated {
        let quote = cx.quote(a.statement);
        if a.class == WordClass::MassUnit {
            apply_stated_mass(g, i, cx, &a, &quote);
            continue;
        }
        let Some(iri) = a.iri.clone() else { continue };
        let step = cx.step;
        let e = g.entity_at_mut(i);
        let Some(s) = e.properties.slot_mut(a.class) else {
            continue;
        };
        let mut warning = None;
        let mut contradiction = None;
        match s {
            Some(old) if old.value == iri => {
                if old.stated.is_none() {
                    old.stated = Some(a.statement);
                    old.why = format!("stated: {quote}");
                }
                continue;
            }
            Some(old) if old.stated.is_some_and(|o| o.step == step) => {
                contradiction = Some(format!(
                    "{quote}: {id} cannot be {} and {}: K makes them disjoint",
                    short(&old.value),
                    short(&iri)
                ));
            }
            Some(old) if old.stated.is_some() => {
                warning = Some(format!(
                    "{id} changed from {} to {} without an action that explains it ({quote})",
                    short(&old.value),
                    short(&iri)
                ));
            }
            _ => {}
        }
        if let Some(c) = contradiction {
            g.flag(Verdict::Contradictory, c, Some(a.statement));
            continue;
        }
        *s = Some(Valued {
            value: iri.clone(),
            stated: Some(a.statement),
            why: format!("stated: {quote}"),
        });
        if a.class == WordClass::Size {
            e.properties.size_m = None;
        }
        if a.class == WordClass::Material {
            e.properties.color = e.properties.color.take().filter(|c| c.stated.is_some());
        }
        if let Some(w) = warning {
            g.transition.push((UNEXPLAINED_PROPERTY_CHANGE, w));
        }
        g.explain(format!(
            "ResolveObjectProperties: {id} {} {} (stated)",
            a.class.name(),
            short(&iri)
        ));
    }
}

/// Uniform branches over `values` for property `what` of entity `i`.
fn fork_uniform(
    g: &mut SceneGraph,
    cx: &mut PassContext,
    i: usize,
    values: Vec<String>,
    what: WordClass,
    why: &str,
) -> Step {
    let p = 1.0 / values.len() as f64;
    let branches = cx.branches(&vec![p; values.len()]);
    fork_each(g, branches, |child, b| {
        let v = &values[b];
        let id = child.entities[i].id.clone();
        let s = child
            .entity_at_mut(i)
            .properties
            .slot_mut(what)
            .expect("slot");
        *s = Some(Valued {
            value: v.clone(),
            stated: None,
            why: format!("{why}; drawn uniformly (p = {p:.3})"),
        });
        child.explain(format!(
            "ResolveObjectProperties: {id} {} {} ({why}; branch p = {p:.3})",
            what.name(),
            short(v)
        ));
    })
}

/// K's defaults for every entity in one sweep (repeated while a part still waits for its
/// whole), so an application costs one scan, not one per default; the first entity whose
/// property K leaves open forks, the defaults of the entities before it applied.
/// `Some(Again)` when anything changed, `None` when nothing was left to do.
fn discrete_defaults(g: &mut SceneGraph, cx: &mut PassContext) -> Option<Step> {
    let mut changed = false;
    loop {
        let mut swept = false;
        for i in 0..g.entities.len() {
            let e = &g.entities[i];
            if is_mention(&e.id) || cx.kb.entity_facts(e).aggregate {
                continue;
            }
            if e.part_of.is_some() {
                swept |= part_like_whole(g, i);
                continue;
            }
            if g.entities[i].settled_in(cx.kb.generation()) {
                continue;
            }
            loop {
                match entity_defaults(g, i, cx) {
                    Defaults::Applied => swept = true,
                    // Settled depends on the entity and K only (nothing was changed).
                    Defaults::Settled => g.entities[i].mark_settled(cx.kb.generation()),
                    // One branch drawn (beyond the leaf cap): this graph took it; the
                    // same entity may still lack another property.
                    Defaults::Open(Step::Again) => {
                        swept = true;
                        continue;
                    }
                    Defaults::Open(fork) => return Some(fork),
                }
                break;
            }
        }
        if !swept {
            return changed.then_some(Step::Again);
        }
        changed = true;
    }
}

/// A part is made like its whole: its material and colour copied where it has none.
fn part_like_whole(g: &mut SceneGraph, i: usize) -> bool {
    let p = &g.entities[i].properties;
    if p.material.is_some() && p.color.is_some() {
        return false;
    }
    let Some(whole) = g.entities[i].part_of.clone() else {
        return false;
    };
    let Some(w) = g.entity(&whole).map(|w| w.properties.clone()) else {
        return false;
    };
    let p = &g.entities[i].properties;
    if !(p.material.is_none() && w.material.is_some() || p.color.is_none() && w.color.is_some()) {
        return false;
    }
    let e = g.entity_at_mut(i);
    let mut changed = false;
    for (mine, theirs) in [
        (&mut e.properties.material, &w.material),
        (&mut e.properties.color, &w.color),
    ] {
        if mine.is_none()
            && let Some(t) = theirs
        {
            *mine = Some(Valued {
                value: t.value.clone(),
                stated: None,
                why: format!("a part is made like its whole {whole}: one material per part"),
            });
            changed = true;
        }
    }
    changed
}

/// What K's defaults did to one entity.
enum Defaults {
    /// At least one property was set.
    Applied,
    /// Nothing was left to set.
    Settled,
    /// K leaves a property open: the uniform fork over its values.
    Open(Step),
}

/// Shape family, material and colour of entity `i` from K, in that order (the colour
/// default may depend on the material).
fn entity_defaults(g: &mut SceneGraph, i: usize, cx: &mut PassContext) -> Defaults {
    let kb = &cx.kb;
    let p = &g.entities[i].properties;
    if p.shape_family.is_some() && p.material.is_some() && p.color.is_some() {
        return Defaults::Settled;
    }
    let (id, class) = (g.entities[i].id.clone(), g.entities[i].class_iri.clone());
    let mut applied = false;
    if g.entities[i].properties.shape_family.is_none()
        && let Some((f, from)) = kb.inherited(&class, "shapeFamily")
    {
        g.entity_at_mut(i).properties.shape_family = Some(Valued {
            value: f,
            stated: None,
            why: format!("np:shapeFamily of {}", short(&from)),
        });
        applied = true;
    }
    if g.entities[i].properties.material.is_none() {
        let found = default_material(kb, &class).map(|(iri, why, explained)| {
            if let Some(line) = explained {
                g.explain(format!("ResolveObjectProperties: {id} {line}"));
            }
            (iri, why)
        });
        let values = solid_materials;
        match default_or_fork(
            g,
            cx,
            i,
            WordClass::Material,
            found,
            values,
            "K gives no default material",
        ) {
            Ok(set) => applied |= set,
            Err(fork) => return Defaults::Open(fork),
        }
    }
    if g.entities[i].properties.color.is_none() {
        let material = g.entities[i]
            .properties
            .material
            .as_ref()
            .map(|m| m.value.clone());
        let found = default_color(&cx.kb, &class, material.as_deref());
        let values = |kb: &Knowledge| kb.subclasses(&np("Color"));
        let why = "K gives no default colour for the class or its material";
        match default_or_fork(g, cx, i, WordClass::Color, found, values, why) {
            Ok(set) => applied |= set,
            Err(fork) => return Defaults::Open(fork),
        }
    }
    if applied {
        Defaults::Applied
    } else {
        Defaults::Settled
    }
}

/// Property `what` of entity `i` set to K's default `found` (value, reason): `Ok(true)`;
/// with none, a uniform fork over `values` (`Err`), or nothing to choose from
/// (`Ok(false)`).
fn default_or_fork(
    g: &mut SceneGraph,
    cx: &mut PassContext,
    i: usize,
    what: WordClass,
    found: Option<(String, String)>,
    values: impl FnOnce(&Knowledge) -> Vec<String>,
    why_open: &str,
) -> Result<bool, Step> {
    if let Some((value, why)) = found {
        *g.entity_at_mut(i)
            .properties
            .slot_mut(what)
            .expect("an adjective slot") = Some(Valued {
            value,
            stated: None,
            why,
        });
        return Ok(true);
    }
    let values = values(&cx.kb);
    if values.is_empty() {
        return Ok(false);
    }
    Err(fork_uniform(g, cx, i, values, what, why_open))
}

/// The material K gives `class`: a definition's restriction ∃hasMaterial.X ("a glassy
/// container") first, else np:defaultMaterial; with the reason, and the line the
/// explanation gets for a default.
fn default_material(kb: &Knowledge, class: &str) -> Option<(String, String, Option<String>)> {
    let defined = kb
        .restrictions(class, &np("hasMaterial"))
        .into_iter()
        .find(|r| r.kind == crate::ontology::RestrictionKind::Some && !r.fillers.is_empty());
    if let Some(r) = defined {
        return Some((r.fillers[0].clone(), super::knowledge::axiom_text(r), None));
    }
    let (m, from) = kb.inherited(class, "defaultMaterial")?;
    let iri = kb.class_named(&m)?;
    let from = short(&from);
    Some((
        iri,
        format!("np:defaultMaterial of {from}"),
        Some(format!("material {m} (np:defaultMaterial of {from})")),
    ))
}

/// The colour K gives `class`: a restriction ∃hasColor.X, else np:defaultColor of the
/// class, else of its material.
fn default_color(kb: &Knowledge, class: &str, material: Option<&str>) -> Option<(String, String)> {
    let defined = kb
        .restrictions(class, &np("hasColor"))
        .into_iter()
        .find(|r| r.kind == crate::ontology::RestrictionKind::Some && !r.fillers.is_empty());
    if let Some(r) = defined {
        return Some((r.fillers[0].clone(), super::knowledge::axiom_text(r)));
    }
    let (c, from) = kb
        .inherited(class, "defaultColor")
        .or_else(|| material.and_then(|m| kb.inherited(m, "defaultColor")))?;
    let iri = kb.class_named(&c)?;
    Some((iri, format!("np:defaultColor of {}", short(&from))))
}

/// The size range of a class narrowed by a size word (small: lower third, ...).
fn size_range(
    kb: &Knowledge,
    class: &str,
    size_word: Option<&str>,
) -> Option<([f64; 3], [f64; 3], String)> {
    let (lo, from) = kb.triple(class, "sizeMinMetres")?;
    let (hi, _) = kb.triple(class, "sizeMaxMetres")?;
    let (a, b) = match size_word.map(short).as_deref() {
        Some("Small") => (0.0, 1.0 / 3.0),
        Some("Medium") => (1.0 / 3.0, 2.0 / 3.0),
        Some("Large") => (2.0 / 3.0, 1.0),
        _ => (0.0, 1.0),
    };
    let l = [0, 1, 2].map(|k| lo[k] + a * (hi[k] - lo[k]));
    let h = [0, 1, 2].map(|k| lo[k] + b * (hi[k] - lo[k]));
    Some((l, h, short(&from)))
}

fn needs_draw(kb: &Knowledge, e: &Entity) -> bool {
    let p = &e.properties;
    if p.size_m.is_some() && p.mass_kg.is_some() && p.fill_fraction.is_some()
        || is_mention(&e.id)
        || e.part_of.is_some()
    {
        return false;
    }
    let f = kb.entity_facts(e);
    if f.aggregate {
        return false;
    }
    (p.size_m.is_none() && f.sized)
        || (p.mass_kg.is_none() && f.weighed)
        || (p.fill_fraction.is_none() && f.fluid)
}

fn draw_continuous(g: &mut SceneGraph, cx: &mut PassContext) {
    for i in 0..g.entities.len() {
        if !needs_draw(&cx.kb, &g.entities[i]) {
            continue;
        }
        let class = g.entities[i].class_iri.clone();
        let word = g.entities[i]
            .properties
            .size_class
            .as_ref()
            .map(|v| v.value.clone());
        let mut t = None;
        if g.entities[i].properties.size_m.is_none()
            && let Some((lo, hi, from)) = size_range(&cx.kb, &class, word.as_deref())
        {
            let u = cx.uniform();
            t = Some(u);
            let v = [0, 1, 2].map(|k| lo[k] + u * (hi[k] - lo[k]));
            let what = format!("size {}", word.as_deref().unwrap_or(""));
            let why = cx.kb.text_of(&class, &what, || {
                let narrowed = word
                    .as_ref()
                    .map(|w| format!(", {}", short(w)))
                    .unwrap_or_default();
                format!("drawn in np:sizeMin/MaxMetres of {from}{narrowed}: {lo:?}..{hi:?}")
            });
            g.entity_at_mut(i).properties.size_m = Some(Valued {
                value: v,
                stated: None,
                why,
            });
        }
        if g.entities[i].properties.mass_kg.is_none()
            && let (Some((lo, from)), Some((hi, _))) = (
                cx.kb.number(&class, "massMinKg"),
                cx.kb.number(&class, "massMaxKg"),
            )
        {
            // Heavier with size: the size fraction, jittered.
            let base = t.unwrap_or_else(|| cx.uniform());
            let f = (base + cx.between(-0.15, 0.15)).clamp(0.0, 1.0);
            let why = cx.kb.text_of(&class, "mass", || {
                format!(
                    "drawn in np:massMin/MaxKg of {}: {lo}..{hi} kg, growing with size",
                    short(&from)
                )
            });
            g.entity_at_mut(i).properties.mass_kg = Some(Valued {
                value: lo + f * (hi - lo),
                stated: None,
                why,
            });
        }
        if g.entities[i].properties.fill_fraction.is_none() && cx.kb.is_a(&class, &np("Fluid")) {
            let f = cx.between(0.3, 0.9);
            g.entity_at_mut(i).properties.fill_fraction = Some(Valued {
                value: f,
                stated: None,
                why: "drawn in [0.3, 0.9]: a fluid fills part of its vessel".into(),
            });
        }
    }
}

/// ResolveObjectProperties (line 20), what was said: every stated colour, material,
/// size word and mass applied, checked against K's ranges and against what the same
/// step said before.
pub fn resolve_object_properties(graphs: Vec<SceneGraph>, cx: &mut PassContext) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        // Every entity with stated attributes in one visit, in order: applying one
        // changes no other's (a visit per entity rescanned the graph from its start).
        let mut applied = false;
        for i in 0..g.entities.len() {
            let e = &g.entities[i];
            if !is_mention(&e.id) && !e.stated.is_empty() {
                apply_stated(g, i, cx);
                applied = true;
            }
        }
        if applied { Step::Again } else { Step::Done }
    })
}

/// ResolveObjectProperties' gaps: the shape family, material and colour K gives each
/// entity (a uniform fork where it gives none), then sizes, masses and fill fractions
/// drawn in K's ranges (p joint draws per graph). No other pass reads these within a
/// step (coreference reads colour and material, but every mention is resolved before
/// gaps are filled), so they are filled once the graphs are stable, not inside the
/// repetitions: a fork here needs no second round to show that nothing else changes.
pub fn fill_object_properties(graphs: Vec<SceneGraph>, cx: &mut PassContext) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        if let Some(s) = discrete_defaults(g, cx) {
            return s;
        }
        if g.entities.iter().any(|e| needs_draw(&cx.kb, e)) {
            return fork_draws(
                g,
                cx,
                "ResolveObjectProperties: sizes and masses drawn in K's ranges",
                draw_continuous,
            );
        }
        Step::Done
    })
}
