//! ResolveSpatialContainment's stated part: `in` / `on` claims checked against K and
//! applied, placement cycles broken, a fluid's vessel forked; the plausibility of a
//! placement (`placement_violation`, `unusual_containment`).

use super::lookup::relation;
use crate::context::graph::*;
use crate::context::hashing::Shared;
use crate::context::knowledge::{Alternative, Knowledge, axiom_text, np, short};
use crate::context::passes::{PassContext, Step, fork_each};
use crate::ontology::{Restriction, RestrictionKind};
use std::collections::VecDeque;
// The passes' maps hash with the fixed fast hasher: SipHash cost more than the lookups.
use crate::context::hashing::FastMap as HashMap;

/// Why `subject predicate object` goes against K, if it does.
pub fn placement_violation(
    kb: &Knowledge,
    g: &SceneGraph,
    subject: &str,
    predicate: Predicate,
    object: &str,
) -> Option<String> {
    let (cs, co) = (g.class_of(subject), g.class_of(object));
    // The labels are for the reason only: most placements break nothing.
    let ls = || kb.label(cs);
    let lo = || kb.label(co);
    let property = match predicate {
        Predicate::In => np("isIn"),
        _ => np("isOn"),
    };
    for r in kb.restrictions(cs, &property) {
        match r.kind {
            RestrictionKind::All if !kb.admits(&r.fillers, co) => {
                return Some(format!(
                    "a {} cannot be {} a {}: {}",
                    ls(),
                    predicate.name(),
                    lo(),
                    axiom_text(r)
                ));
            }
            RestrictionKind::Max(0) if kb.admits(&r.fillers, co) => {
                return Some(format!(
                    "a {} cannot be {} anything: {}",
                    ls(),
                    predicate.name(),
                    axiom_text(r)
                ));
            }
            _ => {}
        }
    }
    match predicate {
        Predicate::In => container_violation(kb, g, subject, object),
        _ if kb.has_disposition(co, "Pourable") => Some(format!(
            "a {} cannot support anything: it is pourable ({} ⊑ ∃hasDisposition.Pourable)",
            lo(),
            short(co)
        )),
        _ => None,
    }
}

/// What `object` as a container breaks by holding `subject` too: K gives it no
/// containment, it cannot contain the subject's class, or it is full.
fn container_violation(
    kb: &Knowledge,
    g: &SceneGraph,
    subject: &str,
    object: &str,
) -> Option<String> {
    let (cs, co) = (g.class_of(subject), g.class_of(object));
    let (ls, lo) = (|| kb.label(cs), || kb.label(co));
    if !kb.has_disposition(co, "Containment") {
        return Some(format!(
            "a {} is not a container: K gives {} no disposition SOMA:Containment, so nothing can be in it",
            lo(),
            short(co)
        ));
    }
    for r in kb.restrictions(co, &np("canContain")) {
        match r.kind {
            RestrictionKind::All if !kb.admits(&r.fillers, cs) => {
                return Some(format!(
                    "a {} cannot contain a {}: {}",
                    lo(),
                    ls(),
                    axiom_text(r)
                ));
            }
            RestrictionKind::Max(n) if kb.admits(&r.fillers, cs) => {
                let inside = g
                    .relations
                    .contents_of(object)
                    .filter(|x| x.subject != subject)
                    .filter(|x| kb.admits(&r.fillers, g.class_of(&x.subject)))
                    .count() as u32;
                if inside + 1 > n {
                    return Some(format!(
                        "a {} can contain at most {n} of {}: {}",
                        lo(),
                        short(r.fillers.first().map(String::as_str).unwrap_or("")),
                        axiom_text(r)
                    ));
                }
            }
            _ => {}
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

pub(super) fn is_fluid(kb: &Knowledge, class: &str) -> bool {
    kb.facts(class).fluid
}

/// A vessel: a designed container that holds what is poured into it (not furniture
/// such as a fridge, not a room).
pub(super) fn is_vessel(kb: &Knowledge, class: &str) -> bool {
    kb.facts(class).vessel
}

/// The vessels a fluid can be in: K's annotated alternatives, else (uniformly) every
/// imaginable container whose restrictions admit it.
pub fn vessel_alternatives(kb: &Knowledge, fluid: &str) -> Vec<Alternative> {
    let alts = kb.probable_fillers(fluid, &np("isIn"));
    if !alts.is_empty() {
        return alts;
    }
    let all: Vec<String> = kb
        .imaginable_subclasses(&crate::context::knowledge::soma("DesignedContainer"))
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

pub(super) fn remove_placement(g: &mut SceneGraph, id: &str) -> Option<Shared<Relation>> {
    let at = g
        .relations
        .of_subject(id)
        .find(|r| r.predicate.is_placement())?
        .as_ptr();
    // Addresses, not ids: comparing pointers is what a long list can afford.
    let i = g.relations.iter().position(|r| r.as_ptr() == at)?;
    Some(g.relations.remove(i))
}

/// The placement claims between two entities, taken out of the graph in the order they
/// are applied: the `in` a vessel first (fluids into vessels first: "on the table" then
/// moves the vessel, not the fluid), then the other `in` and `on`, each in the order said.
/// Asks K once per class.
pub(super) fn take_placement_claims(kb: &Knowledge, g: &mut SceneGraph) -> VecDeque<Claim> {
    use std::sync::atomic::Ordering::Relaxed;
    let taken = take_resolved_claims(g, Predicate::is_placement);
    let mut vessel: HashMap<&str, bool> = HashMap::default();
    let mut ordered: Vec<(u64, Claim)> = taken
        .into_iter()
        .map(|c| {
            let order = match c.vessel_order.0.load(Relaxed) {
                0 => {
                    let order = if c.predicate == Some(Predicate::In) {
                        let class = g.class_of(&c.object);
                        let v = *vessel.entry(class).or_insert_with(|| is_vessel(kb, class));
                        if v { 0 } else { 1 }
                    } else {
                        1
                    };
                    c.vessel_order.0.store(order + 1, Relaxed);
                    order
                }
                o => o - 1,
            };
            (order, c)
        })
        .collect();
    // Stable: the order said within each kind.
    ordered.sort_by_key(|(order, _)| *order);
    ordered.into_iter().map(|(_, c)| c).collect()
}

/// `subject pred object` would close a loop of supports or containers when `object`
/// already rests, through its chain, on `subject` (the plate on the bowl, the bowl on the
/// plate): nothing would hold either up. Stated in the same step, the claims contradict
/// each other: flagged, and the new one is not applied (`Some`). A link from an earlier
/// step or an inferred one is what the new statement changes: it is removed, and the
/// claim goes on (`None`).
pub(super) fn break_placement_cycle(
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

/// The claims of a predicate `want` accepts whose ends are both entities, taken out of
/// the graph in the order they were said (a pass that applies them in one visit scans
/// the claims once, not once per claim).
pub(super) fn take_resolved_claims(
    g: &mut SceneGraph,
    want: impl Fn(Predicate) -> bool,
) -> Vec<Claim> {
    let taken = |c: &Claim| {
        !is_mention(&c.subject) && !is_mention(&c.object) && c.predicate.is_some_and(&want)
    };
    if !g.claims.iter().any(|c| taken(c)) {
        return Vec::new();
    }
    let (out, kept): (Vec<_>, Vec<_>) = std::mem::take(&mut g.claims)
        .into_iter()
        .partition(|c| taken(c));
    g.claims = kept;
    out.iter().map(|c| Claim::clone(c)).collect()
}

/// A spatial claim taken out of its graph, with its predicate and quote; an entity in a
/// spatial relation with itself is absurd: flagged, explained by `pass`, and `None`.
pub(super) fn checked_claim(
    g: &mut SceneGraph,
    cx: &PassContext,
    c: Claim,
    pass: &str,
) -> Option<(Claim, Predicate, String)> {
    let pred = c.predicate.expect("a spatial claim");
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
pub(super) struct Placing {
    claim: Claim,
    pred: Predicate,
    quote: String,
    subject: String,
    via: String,
}

/// The graph's placement claims applied in one visit, in the order
/// [`take_placement_claims`] gives; a fork into several graphs ends the visit (the claims
/// not yet applied go with each branch).
pub(super) fn apply_placement_claims(g: &mut SceneGraph, cx: &mut PassContext) -> Option<Step> {
    let mut queue = take_placement_claims(&cx.kb, g);
    if queue.is_empty() {
        return None;
    }
    let mut empty = EmptyVessels::default();
    while let Some(claim) = queue.pop_front() {
        if let Step::Fork(children) = apply_placement_claim(g, cx, claim, &mut queue, &mut empty) {
            return Some(Step::Fork(children));
        }
    }
    Some(Step::Again)
}

fn apply_placement_claim(
    g: &mut SceneGraph,
    cx: &mut PassContext,
    claim: Claim,
    queue: &mut VecDeque<Claim>,
    empty: &mut EmptyVessels,
) -> Step {
    let Some((claim, pred, quote)) = checked_claim(g, cx, claim, "ResolveSpatialContainment")
    else {
        return Step::Again;
    };
    let at = Some(claim.statement);
    let p = match placed_entity(g, cx, claim, pred, quote, queue, empty) {
        Ok(p) => p,
        Err(step) => return step,
    };
    if !admitted_by_k(g, &cx.kb, &p) {
        return Step::Again;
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
        return Step::Again;
    }
    if let Some(old) = g.placement(subject).cloned() {
        match old.statement {
            Some(s) if s.step == cx.step => return placed_twice_in_one_step(g, cx, &p, &old),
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
        return step;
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
    Step::Again
}

/// What a claim (taken out of the graph) places: its subject, or for a fluid the
/// vessel it is in. A fluid in no vessel yet forks over K's vessels first (the claim
/// put back first in `queue`, to be applied to the vessel), or is implausible when K
/// knows none.
pub(super) fn placed_entity(
    g: &mut SceneGraph,
    cx: &mut PassContext,
    claim: Claim,
    pred: Predicate,
    quote: String,
    queue: &mut VecDeque<Claim>,
    empty: &mut EmptyVessels,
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
            let branches = vessel_branches(cx, &alts);
            queue.push_front(p.claim.clone());
            // The claims still to apply go into the graph when it forks, so that each
            // branch has them; a fork that changes the graph itself leaves them queued
            // (moving the queue for every fluid made a long narrative quadratic).
            if branches.len() > 1 {
                g.claims.extend(queue.drain(..).map(Shared::new));
            }
            Err(fork_vessel(g, cx, &subject, &alts, branches, None, empty))
        }
    }
}

/// Whether K admits the placement: as it is, or as unusual (a lower weight, flagged);
/// an implausible one is flagged and explained, and not applied.
pub(super) fn admitted_by_k(g: &mut SceneGraph, kb: &Knowledge, p: &Placing) -> bool {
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
pub(super) fn placed_twice_in_one_step(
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

/// The narrative's vessels that hold nothing, by class, for the fluids given vessels in
/// one visit of a graph: each class's entities listed once and extended by those added
/// since (entities are only added while claims are applied), each asked whether it
/// holds anything through the relations' contents index. Built per claim, the list made
/// a long narrative's fluids quadratic.
#[derive(Default)]
pub(super) struct EmptyVessels {
    of_class: HashMap<String, (Vec<String>, usize)>,
}

impl EmptyVessels {
    /// The first entity (in graph order) of `class` that holds nothing.
    fn first(&mut self, kb: &Knowledge, g: &SceneGraph, class: &str) -> Option<String> {
        let (ids, seen) = self.of_class.entry(class.to_string()).or_default();
        if *seen > g.entities.len() {
            // Entities were removed: list the class again.
            ids.clear();
            *seen = 0;
        }
        ids.extend(
            g.entities[*seen..]
                .iter()
                .filter(|e| !is_mention(&e.id) && kb.is_a(&e.class_iri, class))
                .map(|e| e.id.clone()),
        );
        *seen = g.entities.len();
        ids.iter()
            .find(|id| g.entity(id).is_some() && g.relations.contents_of(id).next().is_none())
            .cloned()
    }
}

/// The branches of a fork over the vessels `alts` ([`PassContext::branches`] of their
/// probabilities): drawn before [`fork_vessel`], so that a caller knows whether the
/// graph will be copied.
pub(super) fn vessel_branches(cx: &mut PassContext, alts: &[Alternative]) -> Vec<(usize, f64)> {
    let w: Vec<f64> = alts.iter().map(|a| a.probability).collect();
    cx.branches(&w)
}

/// Forks `g` over the vessels `alts` a fluid can be in (`branches`, from
/// [`vessel_branches`]): in each branch the fluid is in a
/// vessel of that class (the narrative's, when one of the class holds nothing, else an
/// inferred one), and what placed the fluid before (`old`: in the fridge) places the
/// vessel. `empty` lists the vessels of each class asked in this visit of `g`.
pub(super) fn fork_vessel(
    g: &mut SceneGraph,
    cx: &mut PassContext,
    fluid: &str,
    alts: &[Alternative],
    branches: Vec<(usize, f64)>,
    old: Option<&Relation>,
    empty: &mut EmptyVessels,
) -> Step {
    let kb = &cx.kb;
    let existing: Vec<Option<String>> = branches
        .iter()
        .map(|&(b, _)| empty.first(kb, g, &alts[b].class))
        .collect();
    let mut k = 0;
    fork_each(g, branches, |child, b| {
        let a = &alts[b];
        let (vessel, how) = match existing[k].clone() {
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
        k += 1;
        remove_placement(child, fluid);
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
        if let Some(o) = old
            && child.placement(&vessel).is_none()
        {
            let mut r = o.clone();
            r.subject = vessel.clone();
            r.why = format!("{}, through its vessel {vessel}", r.why);
            child.relations.push(r.into());
        }
    })
}
