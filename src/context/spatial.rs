//! The spatial passes of Algorithm 1: containment (in / on), direction (left / right /
//! in front / behind, relative to the observer) and proximity (near / far, with degree).

use super::content_key::FastHash;
use super::graph::*;
use super::graph_index::GraphIndex;
use super::knowledge::{Alternative, Knowledge, axiom_text, np, short};
use super::passes::{PassContext, Step, drive, fork_draws};
use crate::ontology::{Restriction, RestrictionKind};

/// Why `subject predicate object` goes against K, if it does.
pub fn placement_violation(
    kb: &Knowledge,
    g: &SceneGraph,
    subject: &str,
    predicate: Predicate,
    object: &str,
) -> Option<String> {
    let (cs, co) = (g.class_of(subject), g.class_of(object));
    let (ls, lo) = (kb.label(cs), kb.label(co));
    let property = match predicate {
        Predicate::In => np("isIn"),
        _ => np("isOn"),
    };
    for r in kb.restrictions(cs, &property) {
        match r.kind {
            RestrictionKind::All if !kb.admits(&r.fillers, co) => {
                return Some(format!(
                    "a {ls} cannot be {} a {lo}: {}",
                    predicate.name(),
                    axiom_text(r)
                ));
            }
            RestrictionKind::Max(0) if kb.admits(&r.fillers, co) => {
                return Some(format!(
                    "a {ls} cannot be {} anything: {}",
                    predicate.name(),
                    axiom_text(r)
                ));
            }
            _ => {}
        }
    }
    match predicate {
        Predicate::In => {
            if !kb.has_disposition(co, "Containment") {
                return Some(format!(
                    "a {lo} is not a container: K gives {} no disposition SOMA:Containment, so nothing can be in it",
                    short(co)
                ));
            }
            let contain = np("canContain");
            for r in kb.restrictions(co, &contain) {
                match r.kind {
                    RestrictionKind::All if !kb.admits(&r.fillers, cs) => {
                        return Some(format!("a {lo} cannot contain a {ls}: {}", axiom_text(r)));
                    }
                    RestrictionKind::Max(n) if kb.admits(&r.fillers, cs) => {
                        let inside = g
                            .relations
                            .iter()
                            .filter(|x| x.object == object && x.predicate == Predicate::In)
                            .filter(|x| x.subject != subject)
                            .filter(|x| kb.admits(&r.fillers, g.class_of(&x.subject)))
                            .count() as u32;
                        if inside + 1 > n {
                            return Some(format!(
                                "a {lo} can contain at most {n} of {}: {}",
                                short(r.fillers.first().map(String::as_str).unwrap_or("")),
                                axiom_text(r)
                            ));
                        }
                    }
                    _ => {}
                }
            }
        }
        _ => {
            if kb.has_disposition(co, "Pourable") {
                return Some(format!(
                    "a {lo} cannot support anything: it is pourable ({} ⊑ ∃hasDisposition.Pourable)",
                    short(co)
                ));
            }
        }
    }
    None
}

/// The weight factor of a stated containment that K does not list but physics allows.
pub const UNUSUAL_WEIGHT: f64 = 0.3;

/// Why a stated `subject in object` that K's closed list of contents rules out is only
/// unusual: the container is a vessel (not a room, furniture or a fluid), what fails is
/// only a positive list of contents (`∀canContain.(Spoon ⊔ Milk ⊔ Water)`, not a
/// definitional exclusion such as `∀canContain.¬Agent`), the count limits hold and the
/// subject passes the opening (its two smallest dimensions within the container's
/// horizontal size; a knife sticks out of a mug, a plate does not go in). K's lists say
/// what is usual, not what is possible (open world). Err when it stays implausible, with
/// the physical reason when that is why (it does not pass the opening).
pub fn unusual_containment(
    kb: &Knowledge,
    g: &SceneGraph,
    subject: &str,
    predicate: Predicate,
    object: &str,
) -> Result<String, Option<String>> {
    let (cs, co) = (g.class_of(subject), g.class_of(object));
    if predicate != Predicate::In || !is_vessel(kb, co) || kb.is_a(cs, &np("Agent")) {
        return Err(None);
    }
    let contain = np("canContain");
    let lists: Vec<&Restriction> = kb
        .restrictions(co, &contain)
        .into_iter()
        .filter(|r| r.kind == RestrictionKind::All && !kb.admits(&r.fillers, cs))
        .collect();
    if lists.is_empty()
        || lists
            .iter()
            .any(|r| r.fillers.iter().any(|f| f.starts_with("not(")))
    {
        return Err(None);
    }
    // Nothing else may be wrong: the same test without the lists.
    let other_violation = kb
        .restrictions(co, &contain)
        .into_iter()
        .filter(|r| !matches!(r.kind, RestrictionKind::All))
        .any(|r| matches!(r.kind, RestrictionKind::Max(n) if kb.admits(&r.fillers, cs) && {
            g.relations
                .iter()
                .filter(|x| x.object == object && x.predicate == Predicate::In && x.subject != subject)
                .filter(|x| kb.admits(&r.fillers, g.class_of(&x.subject)))
                .count() as u32 + 1 > n
        }));
    if other_violation {
        return Err(None);
    }
    // The subject's two smallest dimensions must pass the container's opening (its
    // horizontal size; K's sizes are x, y up, z); its longest may stick out.
    if let (Some((a, _)), Some((b, _))) = (
        kb.triple(cs, "sizeMinMetres"),
        kb.triple(co, "sizeMaxMetres"),
    ) {
        let mut a = a;
        a.sort_by(f64::total_cmp);
        let opening = (b[0].min(b[2]), b[0].max(b[2]));
        if a[0] >= opening.0 || a[1] >= opening.1 {
            return Err(Some(format!(
                "a {} ({:.2} x {:.2} m at least across) does not pass the opening of a {} ({:.2} x {:.2} m at most): K's sizes",
                short(cs),
                a[0],
                a[1],
                short(co),
                opening.0,
                opening.1
            )));
        }
    }
    Ok(format!(
        "K lists what a {} usually holds ({}), and a {} is not among it, but it passes the opening (K's sizes) and nothing defines it out",
        short(co),
        lists
            .iter()
            .map(|r| axiom_text(r))
            .collect::<Vec<_>>()
            .join("; "),
        short(cs)
    ))
}

fn is_fluid(kb: &Knowledge, class: &str) -> bool {
    kb.facts(class).fluid
}

/// A vessel: a designed container that holds what is poured into it (not furniture
/// such as a fridge, not a room).
fn is_vessel(kb: &Knowledge, class: &str) -> bool {
    kb.facts(class).vessel
}

fn stands_on_floor(kb: &Knowledge, class: &str) -> bool {
    kb.facts(class).stands_on_floor
}

/// The vessels a fluid can be in: K's annotated alternatives, else (uniformly) every
/// imaginable container whose restrictions admit it.
pub fn vessel_alternatives(kb: &Knowledge, fluid: &str) -> Vec<Alternative> {
    let alts = kb.probable_fillers(fluid, &np("isIn"));
    if !alts.is_empty() {
        return alts;
    }
    let all: Vec<String> = kb
        .imaginable_subclasses(&super::knowledge::soma("DesignedContainer"))
        .into_iter()
        .filter(|c| is_vessel(kb, c))
        .filter(|c| {
            kb.restrictions(c, &np("canContain"))
                .iter()
                .all(|r| r.kind != RestrictionKind::All || kb.admits(&r.fillers, fluid))
        })
        .collect();
    let n = all.len().max(1) as f64;
    all.into_iter()
        .map(|c| Alternative {
            class: c,
            probability: 1.0 / n,
            axiom: format!(
                "{} ⊑ ∃isIn.DesignedContainer, uniform over the imaginable vessels",
                short(fluid)
            ),
        })
        .collect()
}

fn relation(
    subject: &str,
    predicate: Predicate,
    object: &str,
    statement: Option<StatementRef>,
    why: String,
) -> Relation {
    Relation {
        subject: subject.into(),
        predicate,
        object: object.into(),
        degree: 1.0,
        inferred: statement.is_none(),
        frame: None,
        statement,
        why,
    }
}

/// The room entity an entity is in, through its containers and supports.
pub fn room_of(kb: &Knowledge, g: &SceneGraph, id: &str) -> Option<String> {
    GraphIndex::new(kb, g).room_of(kb, id).map(str::to_string)
}

fn remove_placement(g: &mut SceneGraph, id: &str) -> Option<Shared<Relation>> {
    let i = g
        .relations
        .iter()
        .position(|r| r.subject == id && r.predicate.is_placement())?;
    Some(g.relations.remove(i))
}

/// ResolveSpatialContainment (line 17): stated `in` / `on` checked against K and
/// applied (a later step's placement replaces an earlier one: implicit negation); a
/// fluid gets a vessel; an aggregate's ingredients are where it is; everything that does
/// not stand on the floor gets a support; everything gets a room.
pub fn resolve_spatial_containment(
    graphs: Vec<SceneGraph>,
    cx: &mut PassContext,
) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        if let Some(s) = apply_placement_claim(g, cx) {
            return s;
        }
        if let Some(s) = place_by_events(g, cx) {
            return s;
        }
        if let Some(s) = place_ingredients(g, cx) {
            return s;
        }
        if !cx.guess {
            return Step::Done;
        }
        // What is missing, from one index of the graph (each give_ changes the graph
        // only when it returns a step).
        let (fluid, roots, support) = {
            let ix = GraphIndex::new(&cx.kb, g);
            (
                fluid_without_vessel(&cx.kb, g, &ix),
                unplaced_roots(&cx.kb, g, &ix),
                support_needed(&cx.kb, g, &ix),
            )
        };
        if let Some(s) = fluid.and_then(|f| give_fluids_vessels(g, cx, f)) {
            return s;
        }
        if let Some(s) = give_rooms(g, cx, roots) {
            return s;
        }
        if let Some(s) = support.and_then(|n| give_supports(g, cx, n)) {
            return s;
        }
        drop_empty_vessels(g);
        Step::Done
    })
}

/// The placement claim to apply next: the first `in` a vessel (fluids into vessels
/// first: "on the table" then moves the vessel, not the fluid), else the first `in` or
/// `on`. Asks K once per class: this runs once per claim applied.
fn first_placement_claim(kb: &Knowledge, g: &SceneGraph) -> Option<usize> {
    let mut best: Option<(u8, usize)> = None;
    let mut vessel: Vec<(&str, bool)> = Vec::new();
    for (i, c) in g.claims.iter().enumerate() {
        let Some(p) = Predicate::from_property(&c.property).filter(|p| p.is_placement()) else {
            continue;
        };
        if is_mention(&c.subject) || is_mention(&c.object) {
            continue;
        }
        let order = if p == Predicate::In {
            let class = g.class_of(&c.object);
            let v = match vessel.iter().find(|(k, _)| *k == class) {
                Some(&(_, v)) => v,
                None => {
                    let v = is_vessel(kb, class);
                    vessel.push((class, v));
                    v
                }
            };
            if v { 0 } else { 1 }
        } else {
            1
        };
        if best.is_none_or(|(o, _)| order < o) {
            best = Some((order, i));
            if order == 0 {
                break;
            }
        }
    }
    best.map(|(_, i)| i)
}

/// `subject pred object` would close a loop of supports or containers when `object`
/// already rests, through its chain, on `subject` (the plate on the bowl, the bowl on the
/// plate): nothing would hold either up. Stated in the same step, the claims contradict
/// each other: flagged, and the new one is not applied (`Some`). A link from an earlier
/// step or an inferred one is what the new statement changes: it is removed, and the
/// claim goes on (`None`).
fn break_placement_cycle(
    g: &mut SceneGraph,
    cx: &PassContext,
    subject: &str,
    pred: Predicate,
    object: &str,
    quote: &str,
) -> Option<Step> {
    let chain = g.ancestors(object);
    let k = chain.iter().position(|a| a == subject)?;
    let on_subject = if k == 0 {
        object.to_string()
    } else {
        chain[k - 1].clone()
    };
    let link = g.placement(&on_subject).cloned()?;
    let loop_text = std::iter::once(subject.to_string())
        .chain(std::iter::once(object.to_string()))
        .chain(chain[..=k].iter().cloned())
        .collect::<Vec<_>>()
        .join(" -> ");
    match link.statement {
        Some(s) if s.step == cx.step => {
            let reason = format!(
                "{quote} contradicts {}: {subject} {} {object} would close the loop {loop_text}, where nothing holds the others up",
                cx.quote(s),
                pred.name()
            );
            g.flag(Verdict::Contradictory, reason.clone(), Some(s));
            g.explain(format!("ResolveSpatialContainment: not applied: {reason}"));
            Some(Step::Again)
        }
        _ => {
            remove_placement(g, &on_subject);
            g.explain(format!(
                "ResolveSpatialContainment: {quote} ends {on_subject} {} {subject} ({}): the two cannot each rest on the other",
                link.predicate.name(),
                if link.statement.is_some() { "stated before" } else { "inferred" }
            ));
            None
        }
    }
}

/// Index of the first claim of a predicate `want` accepts whose ends are both entities.
fn resolved_claim(g: &SceneGraph, want: impl Fn(Predicate) -> bool) -> Option<usize> {
    g.claims.iter().position(|c| {
        !is_mention(&c.subject)
            && !is_mention(&c.object)
            && Predicate::from_property(&c.property).is_some_and(&want)
    })
}

/// Takes claim `i` out of the graph. An entity in a spatial relation with itself is
/// absurd: flagged, explained by `pass`, and `None`.
fn take_claim(
    g: &mut SceneGraph,
    cx: &PassContext,
    i: usize,
    pass: &str,
) -> Option<(Claim, Predicate, String)> {
    let c = g.claims.remove(i);
    let pred = Predicate::from_property(&c.property).expect("a spatial claim");
    let quote = cx.quote(c.statement);
    if c.subject == c.object {
        g.flag(
            Verdict::Absurd,
            format!("{quote}: {} cannot be {} itself", c.subject, pred.name()),
            Some(c.statement),
        );
        g.explain(format!(
            "{pass}: not applied {quote}: an entity in a spatial relation with itself"
        ));
        return None;
    }
    Some((c, pred, quote))
}

/// A placement claim being applied: the claim, and the entity it places (the claim's
/// subject, or the vessel of a fluid, `via` saying so).
struct Placing {
    claim: Claim,
    pred: Predicate,
    quote: String,
    subject: String,
    via: String,
}

fn apply_placement_claim(g: &mut SceneGraph, cx: &mut PassContext) -> Option<Step> {
    let i = first_placement_claim(&cx.kb, g)?;
    let Some((claim, pred, quote)) = take_claim(g, cx, i, "ResolveSpatialContainment") else {
        return Some(Step::Again);
    };
    let at = Some(claim.statement);
    let p = match placed_entity(g, cx, i, claim, pred, quote) {
        Ok(p) => p,
        Err(step) => return Some(step),
    };
    if !admitted_by_k(g, &cx.kb, &p) {
        return Some(Step::Again);
    }
    let (subject, object) = (&p.subject, &p.claim.object);
    if g.holds(subject, pred, object) {
        if let Some(r) = g
            .relations
            .iter_mut()
            .find(|r| r.subject == *subject && r.predicate == pred && r.object == *object)
            && r.statement.is_none()
        {
            let r = r.make_mut();
            r.statement = at;
            r.inferred = false;
            r.why = format!("stated: {}{}", p.quote, p.via);
        }
        return Some(Step::Again);
    }
    if let Some(old) = g.placement(subject).cloned() {
        match old.statement {
            Some(s) if s.step == cx.step => return Some(placed_twice_in_one_step(g, cx, &p, &old)),
            Some(s) => {
                remove_placement(g, subject);
                g.explain(format!(
                    "ResolveSpatialContainment: implicit negation: {} replaces {subject} {} {} stated at t={}",
                    p.quote, old.predicate.name(), old.object, s.step
                ));
            }
            None => {
                remove_placement(g, subject);
                g.explain(format!(
                    "ResolveSpatialContainment: {} replaces the inferred {subject} {} {}",
                    p.quote,
                    old.predicate.name(),
                    old.object
                ));
            }
        }
    }
    if let Some(step) = break_placement_cycle(g, cx, subject, pred, object, &p.quote) {
        return Some(step);
    }
    g.relations.push(
        relation(
            subject,
            pred,
            object,
            at,
            format!("stated: {}{}", p.quote, p.via),
        )
        .into(),
    );
    g.explain(format!(
        "ResolveSpatialContainment: {subject} {} {object} (stated{})",
        pred.name(),
        p.via
    ));
    Some(Step::Again)
}

/// What claim `i` (taken out of the graph) places: its subject, or for a fluid the
/// vessel it is in. A fluid in no vessel yet forks over K's vessels first (the claim
/// put back, to be applied to the vessel), or is implausible when K knows none.
fn placed_entity(
    g: &mut SceneGraph,
    cx: &mut PassContext,
    i: usize,
    claim: Claim,
    pred: Predicate,
    quote: String,
) -> Result<Placing, Step> {
    let kb = &cx.kb;
    let mut p = Placing {
        subject: claim.subject.clone(),
        via: String::new(),
        claim,
        pred,
        quote,
    };
    let subject = p.subject.clone();
    if !is_fluid(kb, g.class_of(&subject))
        || (pred == Predicate::In && is_vessel(kb, g.class_of(&p.claim.object)))
    {
        return Ok(p);
    }
    match g.placement(&subject) {
        Some(r) if r.predicate == Predicate::In && is_vessel(kb, g.class_of(&r.object)) => {
            p.via = format!(
                " (through {}, the vessel of {subject}: a fluid is where its vessel is)",
                r.object
            );
            p.subject = r.object.clone();
            Ok(p)
        }
        _ => {
            let alts = vessel_alternatives(kb, g.class_of(&subject));
            if alts.is_empty() {
                let reason = format!(
                    "{}: K knows no vessel for a {}",
                    p.quote,
                    kb.label(g.class_of(&subject))
                );
                g.flag(Verdict::Implausible, reason, Some(p.claim.statement));
                return Err(Step::Again);
            }
            g.claims.insert(i, p.claim.clone());
            Err(fork_vessel(g, cx, &subject, &alts))
        }
    }
}

/// Whether K admits the placement: as it is, or as unusual (a lower weight, flagged);
/// an implausible one is flagged and explained, and not applied.
fn admitted_by_k(g: &mut SceneGraph, kb: &Knowledge, p: &Placing) -> bool {
    let (subject, object, at) = (&p.subject, &p.claim.object, Some(p.claim.statement));
    let Some(reason) = placement_violation(kb, g, subject, p.pred, object) else {
        return true;
    };
    match unusual_containment(kb, g, subject, p.pred, object) {
        Ok(why) => {
            g.weight *= UNUSUAL_WEIGHT;
            g.flag(Verdict::Unusual, format!("{}: {why}", p.quote), at);
            g.explain(format!(
                "ResolveSpatialContainment: {} is unusual, not implausible (weight x {UNUSUAL_WEIGHT}): {why}",
                p.quote
            ));
            true
        }
        Err(physical) => {
            let reason = physical.unwrap_or(reason);
            g.flag(Verdict::Implausible, format!("{}: {reason}", p.quote), at);
            g.explain(format!(
                "ResolveSpatialContainment: not applied {}: {reason}",
                p.quote
            ));
            false
        }
    }
}

/// A second placement of one entity in one step: consistent through the chain (in the
/// bowl that is on the table), or by moving the first placement's free parent (the bowl
/// the spoon is in goes on the table), else contradictory.
fn placed_twice_in_one_step(
    g: &mut SceneGraph,
    cx: &PassContext,
    p: &Placing,
    old: &Relation,
) -> Step {
    let kb = &cx.kb;
    let (subject, object, pred, quote) = (&p.subject, &p.claim.object, p.pred, &p.quote);
    if g.ancestors(subject).contains(object) {
        g.explain(format!(
            "ResolveSpatialContainment: {quote} holds through {}: {subject} {} {}",
            old.object,
            old.predicate.name(),
            old.object
        ));
        return Step::Again;
    }
    let parent = old.object.clone();
    let parent_free = g.placement(&parent).is_none_or(|r| r.inferred);
    if parent_free
        && !kb.is_a(g.class_of(&parent), &np("Room"))
        && placement_violation(kb, g, &parent, pred, object).is_none()
    {
        remove_placement(g, &parent);
        g.relations.push(
            relation(
                &parent,
                pred,
                object,
                None,
                format!(
                    "{subject} is {} {parent} and, by {quote}, {} {object}: so {parent} is {} {object}",
                    old.predicate.name(),
                    pred.name(),
                    pred.name(),
                ),
            )
            .into(),
        );
        g.explain(format!(
            "ResolveSpatialContainment: {parent} {} {object} (inferred: {quote} and {subject} {} {parent}){}",
            pred.name(),
            old.predicate.name(),
            p.via
        ));
        return Step::Again;
    }
    let reason = format!(
        "{quote} contradicts {}: {} cannot be {} {} and {} {object} at once",
        old.statement.map(|s| cx.quote(s)).unwrap_or_default(),
        if p.via.is_empty() {
            subject.clone()
        } else {
            format!("{} (in its vessel)", p.claim.subject)
        },
        old.predicate.name(),
        old.object,
        pred.name(),
    );
    g.flag(
        Verdict::Contradictory,
        reason.clone(),
        Some(p.claim.statement),
    );
    g.explain(format!("ResolveSpatialContainment: not applied: {reason}"));
    Step::Again
}

fn fork_vessel(g: &SceneGraph, cx: &mut PassContext, fluid: &str, alts: &[Alternative]) -> Step {
    let w: Vec<f64> = alts.iter().map(|a| a.probability).collect();
    let branches = cx.branches(&w);
    let kb = &cx.kb;
    let children = branches
        .into_iter()
        .map(|(b, factor)| {
            let a = &alts[b];
            let mut child = g.clone();
            // Prefer a vessel of that class the narrative already has and that holds nothing.
            let existing = child
                .entities
                .iter()
                .filter(|e| !is_mention(&e.id) && kb.is_a(&e.class_iri, &a.class))
                .find(|e| {
                    !child
                        .relations
                        .iter()
                        .any(|r| r.object == e.id && r.predicate == Predicate::In)
                })
                .map(|e| e.id.clone());
            let (vessel, how) = match existing {
                Some(v) => (v, "the narrative's"),
                None => {
                    let v = child.add_inferred(
                        &a.class,
                        format!(
                            "the vessel of {fluid}: a fluid needs one ({}); {}",
                            "Fluid ⊑ ∃isIn.DesignedContainer", a.axiom
                        ),
                    );
                    child.entity_mut(&v).expect("added").inferred_for = Some(fluid.to_string());
                    (v, "inferred")
                }
            };
            remove_placement(&mut child, fluid);
            child.relations.push(
                relation(
                    fluid,
                    Predicate::In,
                    &vessel,
                    None,
                    format!("a fluid needs a vessel; {}", a.axiom),
                )
                .into(),
            );
            child.explain(format!(
                "ResolveSpatialContainment: {fluid} in {how} {vessel} ({}; branch p = {})",
                a.axiom, a.probability
            ));
            (factor, child)
        })
        .collect();
    Step::Fork(children)
}

fn place_by_events(g: &mut SceneGraph, cx: &mut PassContext) -> Option<Step> {
    let kb = &cx.kb;
    for ev in g.events.clone() {
        let Some(agent) = ev.participants.get("agent") else {
            continue;
        };
        let target = if kb.is_a(&ev.class_iri, &np("Navigating")) {
            ev.participants.get("destination")
        } else {
            ev.participants.get("location")
        };
        let Some(room) = target else { continue };
        if !kb.is_a(g.class_of(room), &np("Room")) || room_of(kb, g, agent).as_deref() == Some(room)
        {
            continue;
        }
        // A navigation of this step moves its agent; an event's location only places an
        // agent that is nowhere yet. (Letting both move it made a making-breakfast in the
        // kitchen and a later "goes to the toilet" move the robot back and forth forever.)
        let navigating = kb.is_a(&ev.class_iri, &np("Navigating"));
        let moves = if navigating {
            ev.statement.is_some_and(|s| s.step == cx.step)
        } else {
            g.placement(agent).is_none()
        };
        if !moves {
            continue;
        }
        remove_placement(g, agent);
        let why = if navigating {
            format!("{} takes {agent} to {room}", ev.id)
        } else {
            format!("{agent} is where {} happens ({room})", ev.id)
        };
        g.relations
            .push(relation(agent, Predicate::In, room, None, why.clone()).into());
        g.explain(format!(
            "ResolveSpatialContainment: {agent} in {room}: {why}"
        ));
        return Some(Step::Again);
    }
    None
}

/// The first fluid that is in no vessel (and is no ingredient).
fn fluid_without_vessel(kb: &Knowledge, g: &SceneGraph, ix: &GraphIndex) -> Option<String> {
    let in_vessel: std::collections::HashSet<&str, FastHash> = g
        .relations
        .iter()
        .filter(|r| r.predicate == Predicate::In && is_vessel(kb, ix.class_of(&r.object)))
        .map(|r| r.subject.as_str())
        .collect();
    g.entities
        .iter()
        .filter(|e| !is_mention(&e.id) && is_fluid(kb, &e.class_iri))
        .find(|e| !in_vessel.contains(e.id.as_str()) && !ix.is_ingredient(&e.id))
        .map(|e| e.id.clone())
}

fn give_fluids_vessels(g: &mut SceneGraph, cx: &mut PassContext, fluid: String) -> Option<Step> {
    let kb = &cx.kb;
    let alts = vessel_alternatives(kb, g.class_of(&fluid));
    if alts.is_empty() {
        return None;
    }
    // What placed the fluid (in the fridge) now places its vessel.
    let old = g.placement(&fluid).cloned();
    let Step::Fork(children) = fork_vessel(g, cx, &fluid, &alts) else {
        unreachable!()
    };
    let children = children
        .into_iter()
        .map(|(p, mut child)| {
            if let Some(o) = &old {
                let vessel = child
                    .placement(&fluid)
                    .map(|r| r.object.clone())
                    .expect("vessel");
                if child.placement(&vessel).is_none() {
                    let mut r = o.clone();
                    r.subject = vessel.clone();
                    r.why = format!("{}, through its vessel {vessel}", r.why);
                    child.relations.push(r.into());
                }
            }
            (p, child)
        })
        .collect();
    Some(Step::Fork(children))
}

fn place_ingredients(g: &mut SceneGraph, cx: &mut PassContext) -> Option<Step> {
    let kb = &cx.kb;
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
                // An unplaced product is in the container its making uses.
                let tool = g
                    .events
                    .iter()
                    .filter(|e| e.participants.get("product") == Some(whole))
                    .flat_map(|e| {
                        e.participants
                            .iter()
                            .filter(|(k, _)| k.starts_with("tool"))
                            .map(|(_, v)| v.clone())
                            .collect::<Vec<_>>()
                    })
                    .find(|t| placement_violation(kb, g, whole, Predicate::In, t).is_none());
                if let Some(t) = tool {
                    g.relations.push(relation(whole, Predicate::In, &t, None, format!(
                        "a product is in the container its making uses ({t} is a tool of the event producing {whole})")).into());
                    g.explain(format!("ResolveSpatialContainment: {whole} in {t} (the tool container of its making)"));
                    return Some(Step::Again);
                }
                if !cx.guess {
                    continue;
                }
                // Else a container whose restrictions name the aggregate (a bowl for a breakfast).
                let class = g.class_of(whole).to_string();
                let holders: Vec<String> = kb
                    .imaginable_subclasses(&super::knowledge::soma("DesignedContainer"))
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
                    continue;
                }
                let p = 1.0 / holders.len() as f64;
                let branches = cx.branches(&vec![p; holders.len()]);
                let kb = &cx.kb;
                let children = branches
                    .into_iter()
                    .map(|(b, factor)| {
                        let h = &holders[b];
                        let mut child = g.clone();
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
                return Some(Step::Fork(children));
            }
        };
        let ingredient = &r.object;
        if g.placement(ingredient).is_none()
            && placement_violation(kb, g, ingredient, Predicate::In, &container).is_none()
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
fn placeable(kb: &Knowledge, ix: &GraphIndex, e: &Entity) -> bool {
    !is_mention(&e.id)
        && e.part_of.is_none()
        && !kb.is_aggregate(&e.class_iri)
        && !ix.is_ingredient(&e.id)
}

/// Roots that are not in a room.
fn unplaced_roots(kb: &Knowledge, g: &SceneGraph, ix: &GraphIndex) -> Vec<String> {
    g.entities
        .iter()
        .filter(|e| placeable(kb, ix, e) && !kb.facts(&e.class_iri).room)
        .filter(|e| ix.placement(&e.id).is_none())
        .map(|e| e.id.clone())
        .collect()
}

fn give_rooms(g: &mut SceneGraph, cx: &mut PassContext, roots: Vec<String>) -> Option<Step> {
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
    // No room known: the room classes whose ∃canContain fillers cover the most entities,
    // the most specific filler first.
    let mut best: Vec<(String, usize, String)> = Vec::new();
    for rc in kb.subclasses(&room_class) {
        let mut score = 0;
        let mut why = Vec::new();
        for r in kb.restrictions(&rc, &np("canContain")) {
            if r.kind != RestrictionKind::Some {
                continue;
            }
            for e in &g.entities {
                if kb.admits(&r.fillers, &e.class_iri) {
                    score += 1;
                    why.push(format!("{} ({})", e.id, axiom_text(r)));
                }
            }
        }
        if score > 0 {
            best.push((rc, score, why.join(", ")));
        }
    }
    let top = best.iter().map(|b| b.1).max().unwrap_or(0);
    let mut cands: Vec<(String, String)> = best
        .into_iter()
        .filter(|b| b.1 == top)
        .map(|b| (b.0, format!("it can contain {}", b.2)))
        .collect();
    if cands.is_empty() {
        cands = kb
            .subclasses(&room_class)
            .into_iter()
            .map(|c| {
                (
                    c,
                    "no entity points to a room: uniform over K's rooms".to_string(),
                )
            })
            .collect();
    }
    if cands.is_empty() {
        return None;
    }
    let p = 1.0 / cands.len() as f64;
    let children = cx
        .branches(&vec![p; cands.len()])
        .into_iter()
        .map(|(b, factor)| {
            let (class, why) = &cands[b];
            let mut child = g.clone();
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

/// The agent that holds entity `id` in its gripper (the agent of a Holding event whose
/// object it is): a held object needs no support.
pub fn held_by<'g>(kb: &Knowledge, g: &'g SceneGraph, id: &str) -> Option<&'g str> {
    g.events
        .iter()
        .filter(|e| kb.is_a(&e.class_iri, &np("Holding")))
        .filter(|e| e.participants.get("object").map(String::as_str) == Some(id))
        .find_map(|e| e.participants.get("agent").map(String::as_str))
}

/// An entity that needs a support (it does not stand on the floor, is not held, and is
/// only in a room), with its room and the first support of the narrative K allows.
struct SupportNeed {
    id: String,
    room: Option<String>,
    existing: Option<String>,
}

fn support_needed(kb: &Knowledge, g: &SceneGraph, ix: &GraphIndex) -> Option<SupportNeed> {
    let needy = g
        .entities
        .iter()
        .filter(|e| placeable(kb, ix, e))
        .find(|e| {
            !stands_on_floor(kb, &e.class_iri)
                && !is_fluid(kb, &e.class_iri)
                && ix.held_by(&e.id).is_none()
                && match ix.placement(&e.id) {
                    None => true,
                    Some(r) => kb.facts(ix.class_of(&r.object)).room,
                }
        })?;
    let id = needy.id.clone();
    let room = ix.room_of(kb, &id);
    let existing = g
        .entities
        .iter()
        .filter(|e| e.id != id && !is_mention(&e.id) && kb.facts(&e.class_iri).supports)
        .filter(|e| {
            room.is_none() || ix.room_of(kb, &e.id) == room || ix.placement(&e.id).is_none()
        })
        .filter(|e| placement_violation(kb, g, &id, Predicate::On, &e.id).is_none())
        .map(|e| e.id.clone())
        .next();
    Some(SupportNeed {
        id,
        room: room.map(str::to_string),
        existing,
    })
}

fn give_supports(g: &mut SceneGraph, cx: &mut PassContext, need: SupportNeed) -> Option<Step> {
    let kb = &cx.kb;
    let SupportNeed { id, room, existing } = need;
    let supports = |class: &str| kb.facts(class).supports;
    let (support, how) = match existing {
        Some(s) => (s, "the narrative's"),
        None => {
            // The room's typical support (a kitchen's table), else K's first support class.
            let from_room = room.as_ref().and_then(|r| {
                kb.restrictions(g.class_of(r), &np("canContain"))
                    .into_iter()
                    .filter(|x| x.kind == RestrictionKind::Some)
                    .flat_map(|x| x.fillers.clone())
                    .find(|f| supports(f))
            });
            let class =
                from_room.or_else(|| kb.k.classes().find(|c| supports(c)).map(str::to_string))?;
            let s = g.add_inferred(&class, format!(
                "a support for {id}: only furniture, agents and rooms stand on the floor (np:standsOnFloor), {} can support it",
                short(&class)));
            if let Some(r) = &room {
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
            (s, "inferred")
        }
    };
    let ax = kb
        .restrictions(g.class_of(&support), &np("canSupport"))
        .first()
        .map(|r| axiom_text(r))
        .unwrap_or_default();
    remove_placement(g, &id);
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
    Some(Step::Again)
}

fn drop_empty_vessels(g: &mut SceneGraph) {
    let empty: Vec<String> = g
        .entities
        .iter()
        .filter(|e| e.inferred_for.is_some())
        .filter(|e| {
            !g.relations
                .iter()
                .any(|r| r.object == e.id && r.predicate == Predicate::In)
        })
        .map(|e| e.id.clone())
        .collect();
    for id in empty {
        g.entities.retain(|e| e.id != id);
        g.relations.retain(|r| r.subject != id && r.object != id);
        g.explain(format!("ResolveSpatialContainment: dropped {id}: the vessel inferred for a fluid now holds nothing"));
    }
}

/// (axis, sign) of a direction: x for left/right, depth for front/behind; sign +1 when
/// the subject has the smaller coordinate.
fn axis(p: Predicate) -> Option<(u8, bool)> {
    match p {
        Predicate::LeftOf => Some((0, true)),
        Predicate::RightOf => Some((0, false)),
        Predicate::InFrontOf => Some((1, true)),
        Predicate::Behind => Some((1, false)),
        _ => None,
    }
}

/// Whether `a` comes before `b` on `ax` through the relations (transitively).
fn ordered(g: &SceneGraph, ax: u8, a: &str, b: &str) -> bool {
    let mut stack = vec![a.to_string()];
    let mut seen = std::collections::BTreeSet::new();
    while let Some(x) = stack.pop() {
        if !seen.insert(x.clone()) {
            continue;
        }
        for r in &g.relations {
            let Some((rax, first)) = axis(r.predicate) else {
                continue;
            };
            if rax != ax {
                continue;
            }
            let (lo, hi) = if first {
                (&r.subject, &r.object)
            } else {
                (&r.object, &r.subject)
            };
            if *lo == x {
                if hi == b {
                    return true;
                }
                stack.push(hi.clone());
            }
        }
    }
    false
}

/// The observer direction relations refer to: the agent of an observation, else the
/// robot, else a new inferred robot.
fn observer(g: &mut SceneGraph, cx: &PassContext) -> String {
    let kb = &cx.kb;
    if let Some(a) = g
        .events
        .iter()
        .filter(|e| kb.is_a(&e.class_iri, &np("Observing")))
        .find_map(|e| e.participants.get("agent").cloned())
    {
        return a;
    }
    if let Some(r) = g
        .entities
        .iter()
        .find(|e| !is_mention(&e.id) && kb.is_a(&e.class_iri, &np("Robot")))
    {
        return r.id.clone();
    }
    let id = g.add_inferred(
        &np("Robot"),
        "the observer: directions are as the robot whose context the narrative describes sees them"
            .into(),
    );
    g.explain(format!(
        "ResolveSpatialDirection: {id} inferred as the observer of direction relations"
    ));
    id
}

/// ResolveSpatialDirection (line 18): left / right / in front / behind as the observer
/// sees them; a cycle (a left of b left of a) is a contradiction.
pub fn resolve_spatial_direction(graphs: Vec<SceneGraph>, cx: &mut PassContext) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        let Some(i) = resolved_claim(g, Predicate::is_direction) else {
            return Step::Done;
        };
        let Some((c, pred, quote)) = take_claim(g, cx, i, "ResolveSpatialDirection") else {
            return Step::Again;
        };
        let at = Some(c.statement);
        let (ax, first) = axis(pred).expect("direction");
        let (lo, hi) = if first {
            (&c.subject, &c.object)
        } else {
            (&c.object, &c.subject)
        };
        // An earlier step's relation between the pair on this axis is replaced.
        let step = cx.step;
        let before = g.relations.len();
        g.relations.retain(|r| {
            !(axis(r.predicate).is_some_and(|(a, _)| a == ax)
                && ((r.subject == c.subject && r.object == c.object)
                    || (r.subject == c.object && r.object == c.subject))
                && r.statement.is_some_and(|s| s.step < step))
        });
        if g.relations.len() < before {
            g.explain(format!("ResolveSpatialDirection: implicit negation: {quote} replaces an earlier direction between {} and {}", c.subject, c.object));
        }
        if ordered(g, ax, hi, lo) {
            let reason = format!(
                "{quote} contradicts the directions already stated: {} would be on both sides of {}",
                c.subject, c.object
            );
            g.flag(Verdict::Contradictory, reason.clone(), at);
            g.explain(format!("ResolveSpatialDirection: not applied: {reason}"));
            return Step::Again;
        }
        let obs = observer(g, cx);
        let mut r = relation(
            &c.subject,
            pred,
            &c.object,
            at,
            format!("stated: {quote}; as {obs} sees it"),
        );
        r.frame = Some(obs.clone());
        g.relations.push(r.into());
        g.explain(format!(
            "ResolveSpatialDirection: {} {} {} (stated, relative to {obs})",
            c.subject,
            pred.name(),
            c.object
        ));
        Step::Again
    })
}

/// ResolveSpatialProximity (line 19): near / far with a membership degree drawn p times
/// (a stated relation holds to at least 0.5); two entities in a direction relation are
/// near unless said otherwise.
pub fn resolve_spatial_proximity(graphs: Vec<SceneGraph>, cx: &mut PassContext) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        if let Some(i) = resolved_claim(g, |p| matches!(p, Predicate::Near | Predicate::Far)) {
            let Some((c, pred, quote)) = take_claim(g, cx, i, "ResolveSpatialProximity") else {
                return Step::Again;
            };
            let at = Some(c.statement);
            let pair = |r: &Relation| {
                (r.subject == c.subject && r.object == c.object)
                    || (r.subject == c.object && r.object == c.subject)
            };
            let step = cx.step;
            g.relations.retain(|r| {
                !(matches!(r.predicate, Predicate::Near | Predicate::Far)
                    && pair(r)
                    && (r.statement.is_none_or(|s| s.step < step)))
            });
            if let Some(r) = g
                .relations
                .iter()
                .find(|r| matches!(r.predicate, Predicate::Near | Predicate::Far) && pair(r))
            {
                if r.predicate != pred {
                    let reason = format!(
                        "{quote}: {} cannot be near and far from {} at once",
                        c.subject, c.object
                    );
                    g.flag(Verdict::Contradictory, reason, at);
                }
                return Step::Again;
            }
            let mut r = relation(&c.subject, pred, &c.object, at, format!("stated: {quote}"));
            r.degree = f64::NAN;
            g.relations.push(r.into());
            return Step::Again;
        }
        // Direction pairs without proximity are near: all in one application (the pairs
        // known are looked up, not scanned for: a long narrative has thousands).
        let mut missing: Vec<(String, String)> = Vec::new();
        {
            let mut known: std::collections::HashSet<(&str, &str), FastHash> = g
                .relations
                .iter()
                .filter(|r| matches!(r.predicate, Predicate::Near | Predicate::Far))
                .map(|r| unordered(&r.subject, &r.object))
                .collect();
            for r in g.relations.iter().filter(|r| r.predicate.is_direction()) {
                if known.insert(unordered(&r.subject, &r.object)) {
                    missing.push((r.subject.clone(), r.object.clone()));
                }
            }
        }
        if !missing.is_empty() {
            for (a, b) in missing {
                let mut r = relation(
                    &a,
                    Predicate::Near,
                    &b,
                    None,
                    format!("{a} and {b} are in a direction relation: near unless said otherwise"),
                );
                r.degree = f64::NAN;
                g.relations.push(r.into());
            }
            return Step::Again;
        }
        // Degrees not yet drawn: p joint draws.
        if g.relations.iter().any(|r| r.degree.is_nan()) {
            return fork_draws(
                g,
                cx,
                "ResolveSpatialProximity: degrees drawn",
                |child, cx| {
                    for r in child.relations.iter_mut().filter(|r| r.degree.is_nan()) {
                        let r = r.make_mut();
                        let lo = if r.inferred { 0.2 } else { 0.5 };
                        r.degree = cx.between(lo, 1.0);
                        r.why = format!("{}; degree {:.2} drawn in [{lo}, 1]", r.why, r.degree);
                    }
                },
            );
        }
        Step::Done
    })
}

/// A pair whatever its order, for proximity (near and far are symmetric).
fn unordered<'s>(a: &'s str, b: &'s str) -> (&'s str, &'s str) {
    if a <= b { (a, b) } else { (b, a) }
}

/// The distance in metres (the gap between the two objects' footprints) a near/far
/// degree stands for, from K's fuzzy bounds
/// (`np:distanceMinMetres`, `np:distanceMaxMetres`): near falls from 1 at the minimum
/// to 0 at the maximum, far rises.
pub fn distance_of_degree(kb: &Knowledge, predicate: Predicate, degree: f64) -> Option<f64> {
    let iri = np(match predicate {
        Predicate::Near => "isNear",
        Predicate::Far => "isFarFrom",
        _ => return None,
    });
    let lo: f64 =
        kb.k.annotation_values(&iri, &np("distanceMinMetres"))
            .first()?
            .parse()
            .ok()?;
    let hi: f64 =
        kb.k.annotation_values(&iri, &np("distanceMaxMetres"))
            .first()?
            .parse()
            .ok()?;
    Some(match predicate {
        Predicate::Near => hi - degree * (hi - lo),
        _ => lo + degree * (hi - lo),
    })
}
