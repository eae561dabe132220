//! ResolveSpatialDirection: left / right / in front / behind, relative to the observer.

use super::containment::{checked_claim, take_resolved_claims};
use super::lookup::relation;
use super::proximity::unordered;
use crate::context::graph::*;
use crate::context::knowledge::np;
use crate::context::passes::{PassContext, Step, drive};
// The passes' maps hash with the fixed fast hasher: SipHash cost more than the lookups.
use crate::context::hashing::{FastMap as HashMap, FastSet as HashSet};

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
/// sees them; a cycle (a left of b left of a) is a contradiction. A graph's direction
/// claims are applied in one visit, in the order they were said, through one index of
/// its relations.
pub fn resolve_spatial_direction(graphs: Vec<SceneGraph>, cx: &mut PassContext) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        let claims = take_resolved_claims(g, Predicate::is_direction);
        if claims.is_empty() {
            return Step::Done;
        }
        let mut ix = DirectionIndex::new(g, cx.step, claims.len());
        let mut obs = None;
        for c in claims {
            apply_direction_claim(g, cx, &mut ix, &mut obs, c);
        }
        Step::Again
    })
}

fn apply_direction_claim(
    g: &mut SceneGraph,
    cx: &PassContext,
    ix: &mut DirectionIndex,
    obs: &mut Option<String>,
    c: Claim,
) {
    let Some((c, pred, quote)) = checked_claim(g, cx, c, "ResolveSpatialDirection") else {
        return;
    };
    let at = Some(c.statement);
    let (ax, first) = axis(pred).expect("direction");
    let (lo, hi) = if first {
        (&c.subject, &c.object)
    } else {
        (&c.object, &c.subject)
    };
    // An earlier step's relation between the pair on this axis is replaced.
    if ix.earlier_between(g, ax, &c.subject, &c.object) {
        let step = cx.step;
        g.relations.retain(|r| {
            !(axis(r.predicate).is_some_and(|(a, _)| a == ax)
                && ((r.subject == c.subject && r.object == c.object)
                    || (r.subject == c.object && r.object == c.subject))
                && r.statement.is_some_and(|s| s.step < step))
        });
        g.explain(format!("ResolveSpatialDirection: implicit negation: {quote} replaces an earlier direction between {} and {}", c.subject, c.object));
        ix.rebuild(g);
    }
    // Said again: the relation holds once (each repetition added a copy before).
    if ix.holds(g, &c.subject, pred, &c.object) {
        return;
    }
    if ix.ordered(g, ax, hi, lo) {
        let reason = format!(
            "{quote} contradicts the directions already stated: {} would be on both sides of {}",
            c.subject, c.object
        );
        g.flag(Verdict::Contradictory, reason.clone(), at);
        g.explain(format!("ResolveSpatialDirection: not applied: {reason}"));
        return;
    }
    let obs = obs.get_or_insert_with(|| observer(g, cx)).clone();
    let mut r = relation(
        &c.subject,
        pred,
        &c.object,
        at,
        format!("stated: {quote}; as {obs} sees it"),
    );
    r.frame = Some(obs.clone());
    ix.add(&r);
    g.relations.push(r.into());
    imply_near(g, ix, &c.subject, &c.object);
    g.explain(format!(
        "ResolveSpatialDirection: {} {} {} (stated, relative to {obs})",
        c.subject,
        pred.name(),
        c.object
    ));
}

/// Two entities in a direction relation are near unless said otherwise: a near of
/// degree not yet drawn, unless the pair has a proximity already (a stated far stays).
/// Added with the direction, so no pass has to look for pairs without one.
fn imply_near(g: &mut SceneGraph, ix: &mut DirectionIndex, a: &str, b: &str) {
    if ix.has_proximity(g, a, b) {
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
    ix.add(&r);
    g.relations.push(r.into());
}

/// The direction and proximity relations of one graph, indexed for the claims of one
/// visit when there are enough of them to pay for it (a long narrative's one step); a few
/// claims (one step of many) ask the relations directly. Either way a claim is answered
/// the same.
struct DirectionIndex {
    step: usize,
    maps: Option<DirectionMaps>,
}

/// Who comes before whom on each axis, which direction relations hold, which pairs have
/// a proximity, which pairs have a direction from an earlier step.
struct DirectionMaps {
    after: [HashMap<String, Vec<String>>; 2],
    holding: HashSet<(String, Predicate, String)>,
    proximity: HashSet<(String, String)>,
    earlier: HashSet<(u8, String, String)>,
}

/// Claims in one visit from which the maps are built: below it, scanning the relations
/// per claim costs less than building them.
const INDEXED_CLAIMS: usize = 8;

impl DirectionIndex {
    fn new(g: &SceneGraph, step: usize, claims: usize) -> Self {
        DirectionIndex {
            step,
            maps: (claims >= INDEXED_CLAIMS).then(|| DirectionMaps::new(g, step)),
        }
    }

    /// The maps built again after relations were removed (when there are maps).
    fn rebuild(&mut self, g: &SceneGraph) {
        if self.maps.is_some() {
            self.maps = Some(DirectionMaps::new(g, self.step));
        }
    }

    fn add(&mut self, r: &Relation) {
        if let Some(m) = &mut self.maps {
            m.add(r);
        }
    }

    /// Whether the pair has a direction on `ax` from an earlier step (asked once per
    /// claim, before it is applied).
    fn earlier_between(&mut self, g: &SceneGraph, ax: u8, a: &str, b: &str) -> bool {
        match &mut self.maps {
            Some(m) => m.earlier.remove(&pair_key(ax, a, b)),
            None => g.relations.iter().any(|r| {
                axis(r.predicate).is_some_and(|(x, _)| x == ax)
                    && unordered(&r.subject, &r.object) == unordered(a, b)
                    && r.statement.is_some_and(|s| s.step < self.step)
            }),
        }
    }

    fn holds(&self, g: &SceneGraph, s: &str, p: Predicate, o: &str) -> bool {
        match &self.maps {
            Some(m) => m.holding.contains(&(s.to_string(), p, o.to_string())),
            None => g.holds(s, p, o),
        }
    }

    fn has_proximity(&self, g: &SceneGraph, a: &str, b: &str) -> bool {
        let (x, y) = unordered(a, b);
        match &self.maps {
            Some(m) => m.proximity.contains(&(x.to_string(), y.to_string())),
            None => g.relations.iter().any(|r| {
                matches!(r.predicate, Predicate::Near | Predicate::Far)
                    && unordered(&r.subject, &r.object) == (x, y)
            }),
        }
    }

    /// Whether `a` comes before `b` on `ax` through the relations (transitively).
    fn ordered(&self, g: &SceneGraph, ax: u8, a: &str, b: &str) -> bool {
        let after = |x: &str| -> Vec<&str> {
            match &self.maps {
                Some(m) => m.after[ax as usize]
                    .get(x)
                    .into_iter()
                    .flatten()
                    .map(String::as_str)
                    .collect(),
                None => g
                    .relations
                    .iter()
                    .filter_map(|r| {
                        let (rax, first) = axis(r.predicate)?;
                        let (lo, hi) = if first {
                            (&r.subject, &r.object)
                        } else {
                            (&r.object, &r.subject)
                        };
                        (rax == ax && lo == x).then_some(hi.as_str())
                    })
                    .collect(),
            }
        };
        let mut stack = vec![a];
        let mut seen = HashSet::default();
        while let Some(x) = stack.pop() {
            if !seen.insert(x) {
                continue;
            }
            for hi in after(x) {
                if hi == b {
                    return true;
                }
                stack.push(hi);
            }
        }
        false
    }
}

impl DirectionMaps {
    fn new(g: &SceneGraph, step: usize) -> DirectionMaps {
        let mut maps = DirectionMaps {
            after: [HashMap::default(), HashMap::default()],
            holding: HashSet::default(),
            proximity: HashSet::default(),
            earlier: HashSet::default(),
        };
        for r in g.relations.iter() {
            maps.add(r);
            if let Some((ax, _)) = axis(r.predicate)
                && r.statement.is_some_and(|s| s.step < step)
            {
                maps.earlier.insert(pair_key(ax, &r.subject, &r.object));
            }
        }
        maps
    }

    fn add(&mut self, r: &Relation) {
        if matches!(r.predicate, Predicate::Near | Predicate::Far) {
            let (a, b) = unordered(&r.subject, &r.object);
            self.proximity.insert((a.into(), b.into()));
        }
        if let Some((ax, first)) = axis(r.predicate) {
            self.holding
                .insert((r.subject.clone(), r.predicate, r.object.clone()));
            let (lo, hi) = if first {
                (&r.subject, &r.object)
            } else {
                (&r.object, &r.subject)
            };
            self.after[ax as usize]
                .entry(lo.clone())
                .or_default()
                .push(hi.clone());
        }
    }
}

fn pair_key(ax: u8, a: &str, b: &str) -> (u8, String, String) {
    let (a, b) = unordered(a, b);
    (ax, a.into(), b.into())
}
