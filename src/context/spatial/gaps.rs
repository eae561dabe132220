//! ResolveSpatialContainment's gap filling, for what the narrative left unsaid: placements
//! from events, vessels for fluids, ingredients where their aggregate is, rooms, and
//! supports for what does not stand on the floor.

use super::containment::*;
use super::lookup::relation;
use crate::context::graph::*;
use crate::context::graph_index::GraphIndex;
use crate::context::hashing::FastHash;
use crate::context::knowledge::{Knowledge, axiom_text, np, short};
use crate::context::passes::{PassContext, Step};
use crate::ontology::RestrictionKind;

/// An agent an event places: a navigation of this step moves its agent to its
/// destination; an event's location places an agent that is nowhere yet.
pub(super) fn place_by_events(g: &mut SceneGraph, cx: &mut PassContext) -> Option<Step> {
    let (agent, room, why) = event_placement(&cx.kb, g, cx.step)?;
    remove_placement(g, &agent);
    g.relations
        .push(relation(&agent, Predicate::In, &room, None, why.clone()).into());
    g.explain(format!(
        "ResolveSpatialContainment: {agent} in {room}: {why}"
    ));
    Some(Step::Again)
}

/// The first (agent, room, reason) of [`place_by_events`], from one index of the graph
/// (built when an event names a room).
fn event_placement(
    kb: &Knowledge,
    g: &SceneGraph,
    step: usize,
) -> Option<(String, String, String)> {
    let (navigating_class, room_class) = (np("Navigating"), np("Room"));
    let mut ix = None;
    for ev in &g.events {
        let Some(agent) = ev.participants.get("agent") else {
            continue;
        };
        let navigating = kb.is_a(&ev.class_iri, &navigating_class);
        let target = if navigating {
            ev.participants.get("destination")
        } else {
            ev.participants.get("location")
        };
        let Some(room) = target else { continue };
        if !kb.is_a(g.class_of(room), &room_class) {
            continue;
        }
        let ix = ix.get_or_insert_with(|| GraphIndex::new(kb, g));
        if ix.room_of(agent) == Some(room.as_str()) {
            continue;
        }
        // (Letting both move it made a making-breakfast in the kitchen and a later "goes
        // to the toilet" move the robot back and forth forever.)
        let moves = if navigating {
            ev.statement.is_some_and(|s| s.step == step)
        } else {
            ix.placement(agent).is_none()
        };
        if !moves {
            continue;
        }
        let why = if navigating {
            format!("{} takes {agent} to {room}", ev.id)
        } else {
            format!("{agent} is where {} happens ({room})", ev.id)
        };
        return Some((agent.clone(), room.clone(), why));
    }
    None
}

/// The fluids that are in no vessel (and are no ingredient), in order. Each fluid's own
/// relations are asked (an index lookup in a long graph), not every relation of the
/// graph for every application.
pub(super) fn fluids_without_vessel(
    kb: &Knowledge,
    g: &SceneGraph,
    ix: &GraphIndex,
) -> Vec<String> {
    let in_vessel = |id: &str| {
        g.relations
            .of_subject(id)
            .any(|r| r.predicate == Predicate::In && is_vessel(kb, g.class_of(&r.object)))
    };
    g.entities
        .iter()
        .filter(|e| !is_mention(&e.id) && kb.entity_facts(e).fluid)
        .filter(|e| !ix.is_ingredient(&e.id) && !in_vessel(&e.id))
        .map(|e| e.id.clone())
        .collect()
}

/// Every fluid of `fluids` a vessel (FillGap: a fluid needs one), in order, in one
/// visit while each fork changes the graph itself (beyond the leaf cap); a fork into
/// several graphs ends the visit, and each branch goes on with the fluids left.
pub(super) fn give_fluids_vessels(
    g: &mut SceneGraph,
    cx: &mut PassContext,
    fluids: Vec<String>,
) -> Option<Step> {
    let mut empty = EmptyVessels::default();
    let mut done = None;
    for fluid in fluids {
        let alts = vessel_alternatives(&cx.kb, g.class_of(&fluid));
        if alts.is_empty() {
            continue;
        }
        // What placed the fluid (in the fridge) now places its vessel.
        let old = g.placement(&fluid).cloned();
        let branches = vessel_branches(cx, &alts);
        match fork_vessel(g, cx, &fluid, &alts, branches, old.as_ref(), &mut empty) {
            Step::Again => done = Some(Step::Again),
            step => return Some(step),
        }
    }
    done
}

/// The container an unplaced product's making uses (a tool of the event producing it),
/// if K lets it hold the product.
fn tool_container(kb: &Knowledge, g: &SceneGraph, whole: &str) -> Option<String> {
    g.events
        .iter()
        .filter(|e| e.participants.get("product").map(String::as_str) == Some(whole))
        .flat_map(|e| {
            e.participants
                .iter()
                .filter(|(k, _)| k.starts_with("tool"))
                .map(|(_, v)| v.clone())
                .collect::<Vec<_>>()
        })
        .find(|t| placement_violation(kb, g, whole, Predicate::In, t).is_none())
}

/// A fork over the containers whose restrictions name the aggregate `whole` (a bowl for
/// a breakfast), one inferred container per branch; `None` when K names none.
fn fork_holder(g: &mut SceneGraph, cx: &mut PassContext, whole: &str) -> Option<Step> {
    let kb = &cx.kb;
    // Else a container whose restrictions name the aggregate (a bowl for a breakfast).
    let class = g.class_of(whole).to_string();
    let holders: Vec<String> = kb
        .imaginable_subclasses(&crate::context::knowledge::soma("DesignedContainer"))
        .into_iter()
        .filter(|c| {
            kb.restrictions(c, &np("canContain")).iter().any(|r| {
                r.kind == RestrictionKind::All
                    && r.fillers
                        .iter()
                        .any(|f| !f.starts_with("not(") && kb.is_a(&class, f))
            })
        })
        .collect();
    if holders.is_empty() {
        return None;
    }
    let p = 1.0 / holders.len() as f64;
    let branches = cx.branches(&vec![p; holders.len()]);
    let kb = &cx.kb;
    let children = branches
        .into_iter()
        .map(|(b, factor)| {
            let h = &holders[b];
            let mut child = g.fork();
            let c = child.add_inferred(
                h,
                format!(
                    "the container of {whole}: K lets a {} contain it",
                    kb.label(h)
                ),
            );
            child.relations.push(
                relation(
                    whole,
                    Predicate::In,
                    &c,
                    None,
                    format!("{whole} needs a container; branch p = {p:.3}"),
                )
                .into(),
            );
            child.explain(format!(
                "ResolveSpatialContainment: {whole} in inferred {c} (branch p = {p:.3})"
            ));
            (factor, child)
        })
        .collect();
    Some(Step::Fork(children))
}

pub(super) fn place_ingredients(g: &mut SceneGraph, cx: &mut PassContext) -> Option<Step> {
    let ingredients: Vec<usize> = (0..g.relations.len())
        .filter(|&i| g.relations[i].predicate == Predicate::HasIngredient)
        .collect();
    for i in ingredients {
        let r = g.relations[i].clone();
        let whole = &r.subject;
        let container = match g.placement(whole) {
            Some(p) if p.predicate == Predicate::In => p.object.clone(),
            Some(_) => continue,
            None => {
                if let Some(t) = tool_container(&cx.kb, g, whole) {
                    g.relations.push(relation(whole, Predicate::In, &t, None, format!(
                        "a product is in the container its making uses ({t} is a tool of the event producing {whole})")).into());
                    g.explain(format!("ResolveSpatialContainment: {whole} in {t} (the tool container of its making)"));
                    return Some(Step::Again);
                }
                if !cx.guess {
                    continue;
                }
                match fork_holder(g, cx, whole) {
                    Some(step) => return Some(step),
                    None => continue,
                }
            }
        };
        let ingredient = &r.object;
        if g.placement(ingredient).is_none()
            && placement_violation(&cx.kb, g, ingredient, Predicate::In, &container).is_none()
        {
            g.relations.push(
                relation(
                    ingredient,
                    Predicate::In,
                    &container,
                    None,
                    format!("{ingredient} is an ingredient of {whole}, which is in {container}"),
                )
                .into(),
            );
            g.explain(format!(
                "ResolveSpatialContainment: {ingredient} in {container} (ingredient of {whole})"
            ));
            return Some(Step::Again);
        }
    }
    None
}

/// Entities that need a place of their own: not parts, not aggregates and not their
/// ingredients (which are where their aggregate is).
pub(super) fn placeable(kb: &Knowledge, ix: &GraphIndex, e: &Entity) -> bool {
    !is_mention(&e.id)
        && e.part_of.is_none()
        && !kb.entity_facts(e).aggregate
        && !ix.is_ingredient(&e.id)
}

/// Roots that are not in a room.
pub(super) fn unplaced_roots(kb: &Knowledge, g: &SceneGraph, ix: &GraphIndex) -> Vec<String> {
    g.entities
        .iter()
        .filter(|e| placeable(kb, ix, e) && !kb.entity_facts(e).room)
        .filter(|e| ix.placement(&e.id).is_none())
        .map(|e| e.id.clone())
        .collect()
}

/// "a, b, c, d and 7 more": a reason that names the first few of many entities (a long
/// narrative's reason listed thousands, each with its axiom, in every graph).
fn few_of(ids: &[&str]) -> String {
    const NAMED: usize = 4;
    match ids.len() {
        n if n <= NAMED => ids.join(", "),
        n => format!("{} and {} more", ids[..NAMED].join(", "), n - NAMED),
    }
}

/// The room classes an inferred room may be, with the reason: those whose ∃canContain
/// fillers admit the most entities (tied ones alike), else every room class of K.
fn room_candidates(kb: &Knowledge, g: &SceneGraph) -> Vec<(String, String)> {
    let room_class = np("Room");
    let mut best: Vec<(String, usize, String)> = Vec::new();
    for rc in kb.subclasses(&room_class) {
        let mut score = 0;
        let mut why = Vec::new();
        for r in kb.restrictions(&rc, &np("canContain")) {
            if r.kind != RestrictionKind::Some {
                continue;
            }
            let admitted: Vec<&str> = g
                .entities
                .iter()
                .filter(|e| kb.admits(&r.fillers, &e.class_iri))
                .map(|e| e.id.as_str())
                .collect();
            if admitted.is_empty() {
                continue;
            }
            score += admitted.len();
            why.push(format!("{} ({})", few_of(&admitted), axiom_text(r)));
        }
        if score > 0 {
            best.push((rc, score, why.join(", ")));
        }
    }
    let top = best.iter().map(|b| b.1).max().unwrap_or(0);
    let cands: Vec<(String, String)> = best
        .into_iter()
        .filter(|b| b.1 == top)
        .map(|b| (b.0, format!("it can contain {}", b.2)))
        .collect();
    if !cands.is_empty() {
        return cands;
    }
    kb.subclasses(&room_class)
        .into_iter()
        .map(|c| {
            (
                c,
                "no entity points to a room: uniform over K's rooms".to_string(),
            )
        })
        .collect()
}

pub(super) fn give_rooms(
    g: &mut SceneGraph,
    cx: &mut PassContext,
    roots: Vec<String>,
) -> Option<Step> {
    let kb = &cx.kb;
    let room_class = np("Room");
    let root = roots.first()?.clone();
    let rooms: Vec<String> = g
        .entities
        .iter()
        .filter(|e| !is_mention(&e.id) && kb.is_a(&e.class_iri, &room_class))
        .map(|e| e.id.clone())
        .collect();
    if let Some(room) = rooms.last() {
        let why = if rooms.len() == 1 {
            format!("the narrative's only room is {room}")
        } else {
            format!("{room} is the room the narrative named last")
        };
        // Every root at once: placing one changes no other's.
        for root in &roots {
            g.relations
                .push(relation(root, Predicate::In, room, None, why.clone()).into());
            g.explain(format!(
                "ResolveSpatialContainment: {root} in {room} ({why})"
            ));
        }
        return Some(Step::Again);
    }
    let cands = room_candidates(kb, g);
    if cands.is_empty() {
        return None;
    }
    let p = 1.0 / cands.len() as f64;
    let children = cx
        .branches(&vec![p; cands.len()])
        .into_iter()
        .map(|(b, factor)| {
            let (class, why) = &cands[b];
            let mut child = g.fork();
            let room = child.add_inferred(class, format!("the room of the scene: {why}"));
            child.relations.push(
                relation(
                    &root,
                    Predicate::In,
                    &room,
                    None,
                    format!("inferred room: {why}"),
                )
                .into(),
            );
            child.explain(format!(
                "ResolveSpatialContainment: {root} in inferred {room} ({why}; branch p = {p:.3})"
            ));
            (factor, child)
        })
        .collect();
    Some(Step::Fork(children))
}

/// An entity that needs a support (it does not stand on the floor, is not held, and is
/// only in a room), with its room and the first support of the narrative K allows.
pub(super) struct SupportNeed {
    id: String,
    room: Option<String>,
    existing: Option<String>,
}

/// Every entity that needs a support, in order, each with its room and existing
/// support as this state of the graph gives them.
pub(super) fn support_needed(kb: &Knowledge, g: &SceneGraph, ix: &GraphIndex) -> Vec<SupportNeed> {
    // The entities that can support, with their rooms, listed once; whether K lets a
    // class stand on another asked once per pair (an `on` breaks K by class alone):
    // asked per entity in need, both made a long narrative quadratic.
    let supporters: Vec<(&str, Option<&str>, bool)> = g
        .entities
        .iter()
        .filter(|e| !is_mention(&e.id) && kb.entity_facts(e).supports)
        .map(|e| {
            (
                e.id.as_str(),
                ix.room_of(&e.id),
                ix.placement(&e.id).is_none(),
            )
        })
        .collect();
    let mut allowed: crate::context::hashing::FastMap<(&str, &str), bool> = Default::default();
    g.entities
        .iter()
        .filter(|e| placeable(kb, ix, e))
        .filter(|e| {
            let f = kb.entity_facts(e);
            !f.stands_on_floor
                && !f.fluid
                && ix.held_by(&e.id).is_none()
                && match ix.placement(&e.id) {
                    None => true,
                    Some(r) => ix.is_room(&r.object),
                }
        })
        .map(|needy| {
            let id = needy.id.clone();
            let room = ix.room_of(&id);
            let existing = supporters
                .iter()
                .filter(|(s, ..)| *s != id)
                .filter(|(_, r, unplaced)| room.is_none() || *r == room || *unplaced)
                .find(|(s, ..)| {
                    *allowed
                        .entry((needy.class_iri.as_str(), g.class_of(s)))
                        .or_insert_with(|| {
                            placement_violation(kb, g, &id, Predicate::On, s).is_none()
                        })
                })
                .map(|(s, ..)| s.to_string());
            SupportNeed {
                id,
                room: room.map(str::to_string),
                existing,
            }
        })
        .collect()
}

/// Supports for the entities of `needs`, in order, in one application: each gets what
/// it would get alone, as long as giving one changes nothing the next one's choice
/// read (an inferred support is a new entity the next could use; a support placed in
/// a room now has a room): the batch stops after such a one. One application per
/// support made a step's cost grow with the entities that needed one.
pub(super) fn give_supports(
    g: &mut SceneGraph,
    cx: &mut PassContext,
    needs: Vec<SupportNeed>,
) -> Option<Step> {
    let mut step = None;
    // The placements the supports replace (each entity's room), removed together at
    // the end: one removal per support walked and shifted the whole list, quadratic in
    // a long narrative. Until then a replaced one still precedes its entity's new `on`,
    // which the batch reads only as "has a placement", true either way.
    let mut replaced: Vec<(String, *const Relation)> = Vec::new();
    for need in needs {
        let Some((s, more)) = give_support(g, cx, need, &mut replaced) else {
            break;
        };
        step = Some(s);
        if !more {
            break;
        }
    }
    let ids: Vec<&str> = replaced.iter().map(|(id, _)| id.as_str()).collect();
    let gone: std::collections::HashSet<*const Relation, FastHash> =
        replaced.iter().map(|(_, p)| *p).collect();
    g.relations
        .remove_of_subjects(&ids, |r| gone.contains(&(r as *const Relation)));
    step
}

/// A support for one entity: the step, and whether the graph changed only in what
/// the next need's choice does not read.
fn give_support(
    g: &mut SceneGraph,
    cx: &mut PassContext,
    need: SupportNeed,
    replaced: &mut Vec<(String, *const Relation)>,
) -> Option<(Step, bool)> {
    let kb = &cx.kb;
    let SupportNeed { id, room, existing } = need;
    let mut more = existing.is_some();
    let (support, how) = match existing {
        Some(s) => (s, "the narrative's"),
        None => (inferred_support(g, kb, &id, room.as_deref())?, "inferred"),
    };
    let ax = kb
        .restrictions(g.class_of(&support), &np("canSupport"))
        .first()
        .map(|r| axiom_text(r))
        .unwrap_or_default();
    if let Some(old) = g.placement(&id) {
        replaced.push((id.clone(), old as *const Relation));
    }
    g.relations.push(
        relation(
            &id,
            Predicate::On,
            &support,
            None,
            format!(
                "a {} does not stand on the floor and needs a support; {ax}",
                kb.label(g.class_of(&id))
            ),
        )
        .into(),
    );
    if g.placement(&support).is_none()
        && let Some(r) = &room
    {
        more = false;
        g.relations.push(
            relation(
                &support,
                Predicate::In,
                r,
                None,
                format!("{support} stands in {r}, the room of {id}"),
            )
            .into(),
        );
    }
    g.explain(format!(
        "ResolveSpatialContainment: {id} on {how} {support} (needs a support; {ax})"
    ));
    Some((Step::Again, more))
}

/// A support imagined for `id` in `room`: the room's typical support (a kitchen's
/// table), else K's first support class; None when K has no support class.
fn inferred_support(
    g: &mut SceneGraph,
    kb: &Knowledge,
    id: &str,
    room: Option<&str>,
) -> Option<String> {
    let supports = |class: &str| kb.facts(class).supports;
    let from_room = room.and_then(|r| {
        kb.restrictions(g.class_of(r), &np("canContain"))
            .into_iter()
            .filter(|x| x.kind == RestrictionKind::Some)
            .flat_map(|x| x.fillers.clone())
            .find(|f| supports(f))
    });
    let class = from_room.or_else(|| kb.k.classes().find(|c| supports(c)).map(str::to_string))?;
    let s = g.add_inferred(&class, format!(
        "a support for {id}: only furniture, agents and rooms stand on the floor (np:standsOnFloor), {} can support it",
        short(&class)));
    if let Some(r) = room {
        g.relations.push(
            relation(
                &s,
                Predicate::In,
                r,
                None,
                format!("the support stands in {r}, the room of {id}"),
            )
            .into(),
        );
    }
    Some(s)
}

/// Whether any was dropped.
pub(super) fn drop_empty_vessels(g: &mut SceneGraph) -> bool {
    if g.entities.iter().all(|e| e.inferred_for.is_none()) {
        return false;
    }
    let holding: std::collections::HashSet<&str, FastHash> = g
        .relations
        .iter()
        .filter(|r| r.predicate == Predicate::In)
        .map(|r| r.object.as_str())
        .collect();
    let empty: Vec<String> = g
        .entities
        .iter()
        .filter(|e| e.inferred_for.is_some() && !holding.contains(e.id.as_str()))
        .map(|e| e.id.clone())
        .collect();
    let dropped = !empty.is_empty();
    for id in empty {
        g.entities.retain(|e| e.id != id);
        g.relations.retain(|r| r.subject != id && r.object != id);
        g.explain(format!("ResolveSpatialContainment: dropped {id}: the vessel inferred for a fluid now holds nothing"));
    }
    dropped
}
