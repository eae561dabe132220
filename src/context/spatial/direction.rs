//! ResolveSpatialDirection: left / right / in front / behind, relative to the observer.

use super::proximity::unordered;
use super::*;
use crate::context::graph::*;
use crate::context::knowledge::np;
use crate::context::passes::{PassContext, Step, drive};

/// (axis, sign) of a direction: x for left/right, depth for front/behind; sign +1 when
/// the subject has the smaller coordinate.
pub(super) fn axis(p: Predicate) -> Option<(u8, bool)> {
    match p {
        Predicate::LeftOf => Some((0, true)),
        Predicate::RightOf => Some((0, false)),
        Predicate::InFrontOf => Some((1, true)),
        Predicate::Behind => Some((1, false)),
        _ => None,
    }
}

/// Whether `a` comes before `b` on `ax` through the relations (transitively).
pub(super) fn ordered(g: &SceneGraph, ax: u8, a: &str, b: &str) -> bool {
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
pub(super) fn observer(g: &mut SceneGraph, cx: &PassContext) -> String {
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
        // Said again: the relation holds once (each repetition added a copy before).
        if g.holds(&c.subject, pred, &c.object) {
            return Step::Again;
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
        imply_near(g, &c.subject, &c.object);
        g.explain(format!(
            "ResolveSpatialDirection: {} {} {} (stated, relative to {obs})",
            c.subject,
            pred.name(),
            c.object
        ));
        Step::Again
    })
}

/// Two entities in a direction relation are near unless said otherwise: a near of
/// degree not yet drawn, unless the pair has a proximity already (a stated far stays).
/// Added with the direction, so no pass has to look for pairs without one.
fn imply_near(g: &mut SceneGraph, a: &str, b: &str) {
    let pair = unordered(a, b);
    if g.relations.iter().any(|r| {
        matches!(r.predicate, Predicate::Near | Predicate::Far)
            && unordered(&r.subject, &r.object) == pair
    }) {
        return;
    }
    let mut r = relation(
        a,
        Predicate::Near,
        b,
        None,
        format!("{a} and {b} are in a direction relation: near unless said otherwise"),
    );
    r.degree = None;
    g.relations.push(r.into());
}
