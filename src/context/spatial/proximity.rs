//! ResolveSpatialProximity: near / far, with a fuzzy degree drawn p times.

use super::containment::{checked_claim, take_resolved_claims};
use super::lookup::relation;
use crate::context::graph::*;
use crate::context::knowledge::{Knowledge, np};
use crate::context::passes::{PassContext, Step, drive, fork_draws};

/// ResolveSpatialProximity (line 19): near / far with a membership degree drawn p times
/// (a stated relation holds to at least 0.5; the degrees are drawn by
/// [`draw_proximity_degrees`]); a stated one replaces the near a direction implied.
pub fn resolve_spatial_proximity(graphs: Vec<SceneGraph>, cx: &mut PassContext) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        let claims = take_resolved_claims(g, |p| matches!(p, Predicate::Near | Predicate::Far));
        if claims.is_empty() {
            return Step::Done;
        }
        for c in claims {
            apply_proximity_claim(g, cx, c);
        }
        Step::Again
    })
}

fn apply_proximity_claim(g: &mut SceneGraph, cx: &PassContext, c: Claim) {
    let Some((c, pred, quote)) = checked_claim(g, cx, c, "ResolveSpatialProximity") else {
        return;
    };
    let at = Some(c.statement);
    let step = cx.step;
    let (a, b) = (c.subject.as_str(), c.object.as_str());
    let proximity_of_pair = |r: &Relation| {
        matches!(r.predicate, Predicate::Near | Predicate::Far)
            && ((r.subject == a && r.object == b) || (r.subject == b && r.object == a))
    };
    g.relations.remove_of_subjects(&[a, b], |r| {
        proximity_of_pair(r) && r.statement.is_none_or(|s| s.step < step)
    });
    let said = [a, b]
        .into_iter()
        .flat_map(|x| g.relations.of_subject(x))
        .find(|r| proximity_of_pair(r))
        .map(|r| r.predicate);
    if let Some(said) = said {
        if said != pred {
            let reason = format!(
                "{quote}: {} cannot be near and far from {} at once",
                c.subject, c.object
            );
            g.flag(Verdict::Contradictory, reason, at);
        }
        return;
    }
    let mut r = relation(&c.subject, pred, &c.object, at, format!("stated: {quote}"));
    r.degree = None;
    g.relations.push(r.into());
}

/// ResolveSpatialProximity's continuous part: the degrees of near and far not yet
/// drawn, p joint draws per graph. No other pass reads a degree, so they are drawn once
/// the graphs are stable, not inside the repetitions (a draw there doubled the graphs
/// every later pass and repetition went through).
pub fn draw_proximity_degrees(graphs: Vec<SceneGraph>, cx: &mut PassContext) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        if g.relations.iter().any(|r| r.degree.is_none()) {
            return fork_draws(
                g,
                cx,
                "ResolveSpatialProximity: degrees drawn",
                |child, cx| {
                    for r in child.relations.iter_mut().filter(|r| r.degree.is_none()) {
                        let r = r.make_mut();
                        let lo = if r.inferred { 0.2 } else { 0.5 };
                        let degree = cx.between(lo, 1.0);
                        r.degree = Some(degree);
                        r.why = format!("{}; degree {degree:.2} drawn in [{lo}, 1]", r.why);
                    }
                },
            );
        }
        Step::Done
    })
}

/// A pair whatever its order, for proximity (near and far are symmetric).
pub(super) fn unordered<'s>(a: &'s str, b: &'s str) -> (&'s str, &'s str) {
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
