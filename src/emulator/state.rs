//! State explanation, {X(t+1), U(t)} ~ P(. | C(t), X(t), Z(t+1)): given the belief
//! before and what was observed after (the spoon is out of the bowl), which of the
//! actions the robot might have taken explains it, and how it happened. Each candidate
//! program is run from the same imagined worlds; P(Z | U) is the share of particles
//! whose run shows every observed change, softened by a slack for what the simulation
//! misses; the candidates' prior is uniform. What was observed comes from two
//! observation explanations, before and after ([`changes_between`]), or is named.

use super::belief::Emulator;
use super::error::EmulatorError;
use crate::imagination::actions;
use crate::perception::fit::{Explanation, ObjectModel};
use crate::physics::events::{EventKind, PhysicalEvent};
use crate::physics::particles;

/// P(Z | a particle's run) when the run does not show the observed change: the
/// simulation may miss what happened (friction, a nudge), so a mismatch is unlikely,
/// not impossible.
pub const MISMATCH_LIKELIHOOD: f64 = 0.05;

/// A change observed after the step: `subject` did `kind` (left its container, fell).
#[derive(Clone, Debug, PartialEq)]
pub struct ObservedChange {
    /// What happened.
    pub kind: EventKind,
    /// To which entity.
    pub subject: String,
}

/// One candidate action, weighed by how well it explains the observed changes.
#[derive(Clone, Debug, PartialEq)]
pub struct ActionExplanation {
    /// The program's text.
    pub program: String,
    /// P(U | Z, X(t)).
    pub posterior: f64,
    /// Share of particles whose run shows every observed change.
    pub agreeing: f64,
    /// Mean time of the first observed change in the agreeing runs, seconds.
    pub when: Option<f32>,
}

/// What happened between the belief and the observation, most probable first.
#[derive(Clone, Debug, PartialEq)]
pub struct StateExplanation {
    /// The candidates, most probable first.
    pub actions: Vec<ActionExplanation>,
    /// In words: the change, its most probable cause and the runner-up.
    pub text: String,
}

impl Emulator {
    /// State explanation: each of `candidates` (programs, [`actions::parse_program`]) run
    /// for `horizon_s` from the belief's worlds as imagined for the last step (the belief
    /// itself is not changed), weighed by P(Z | U) = mean over particles of 1 where the
    /// run shows every change of `observed`, [`MISMATCH_LIKELIHOOD`] where not.
    pub fn explain_state(
        &self,
        observed: &[ObservedChange],
        candidates: &[&str],
        horizon_s: f32,
    ) -> Result<StateExplanation, EmulatorError> {
        if candidates.is_empty() || observed.is_empty() {
            return Err(EmulatorError::Input(
                "state explanation needs at least one observed change and one candidate action"
                    .into(),
            ));
        }
        let kb = crate::context::Knowledge::new(self.context.ontology());
        let mut weighed = Vec::new();
        for text in candidates {
            let program = actions::parse_program(text)?;
            let mut worlds = self.imagined_worlds(&kb);
            let runs = particles::run_particles(&mut worlds, &kb, Some(&program), horizon_s);
            let shown: Vec<Option<f32>> = runs.iter().map(|r| first_shown(r, observed)).collect();
            let n = shown.len().max(1) as f64;
            let agreeing = shown.iter().filter(|s| s.is_some()).count() as f64 / n;
            let times: Vec<f32> = shown.iter().flatten().copied().collect();
            weighed.push(ActionExplanation {
                program: text.to_string(),
                posterior: agreeing + (1.0 - agreeing) * MISMATCH_LIKELIHOOD,
                agreeing,
                when: (!times.is_empty()).then(|| times.iter().sum::<f32>() / times.len() as f32),
            });
        }
        let total: f64 = weighed.iter().map(|a| a.posterior).sum();
        for a in &mut weighed {
            a.posterior /= total;
        }
        // Stable: the order given breaks ties.
        weighed.sort_by(|a, b| b.posterior.total_cmp(&a.posterior));
        let text = state_text(observed, &weighed);
        Ok(StateExplanation {
            actions: weighed,
            text,
        })
    }
}

/// How far outside its container's rim a content's centre must be seen before it counts
/// as having left (metres): the fit's position is good to about a centimetre.
pub const LEFT_CONTAINER_MARGIN_M: f32 = 0.01;

/// The changes two observation explanations show, read against the context's graph:
/// an entity the graph puts `in` a container has left it when the first observation
/// sees its centre within the container's radius (+ [`LEFT_CONTAINER_MARGIN_M`]) of the
/// container's axis, horizontally, and the second sees it moved by more than that
/// radius and outside it (the container where the second observation sees it, else
/// where the first did). An entity the second observation does not find is no change
/// the data shows (it may be hidden).
pub fn changes_between(
    graph: &crate::context::SceneGraph,
    before: &Explanation,
    after: &Explanation,
    models: &[ObjectModel],
) -> Vec<ObservedChange> {
    let seen = |ex: &Explanation, id: &str| ex.found.iter().find(|f| f.entity == id).cloned();
    let mut out = Vec::new();
    for r in graph.relations.iter() {
        if r.predicate != crate::context::graph::Predicate::In {
            continue;
        }
        let (Some(was), Some(content)) = (seen(before, &r.subject), seen(after, &r.subject)) else {
            continue;
        };
        let Some(container) = seen(after, &r.object).or_else(|| seen(before, &r.object)) else {
            continue;
        };
        let centre = |f: &crate::perception::fit::Fitted| {
            let (lo, hi) = models[f.model].mesh.bounds();
            f.world_from_object.transform_point3((lo + hi) * 0.5)
        };
        let (now, then) = (centre(&content), centre(&was));
        let off = |p: glam::Vec3, c: &crate::perception::fit::Fitted| {
            let axis = glam::Vec3::from(c.world_from_object.translation);
            glam::Vec2::new(p.x - axis.x, p.z - axis.z).length()
        };
        let rim = models[container.model].radius + LEFT_CONTAINER_MARGIN_M;
        // A change is one the data shows: the first image saw the content in its
        // container (as the graph says), the second sees it out, and it moved. A content
        // the fit misplaces in the first image (a thin spoon) shows no change at all.
        let was_in = seen(before, &r.object).is_some_and(|c| off(then, &c) <= rim);
        let moved = now.distance(then) > models[container.model].radius;
        if was_in && moved && off(now, &container) > rim {
            out.push(ObservedChange {
                kind: EventKind::LeavesContainer,
                subject: r.subject.clone(),
            });
        }
    }
    out
}

/// When a run shows every observed change: the time of the first, else `None`.
fn first_shown(run: &[PhysicalEvent], observed: &[ObservedChange]) -> Option<f32> {
    let mut first = f32::INFINITY;
    for o in observed {
        let e = run
            .iter()
            .find(|e| e.kind == o.kind && e.subject == o.subject)?;
        first = first.min(e.time);
    }
    Some(first)
}

fn state_text(observed: &[ObservedChange], weighed: &[ActionExplanation]) -> String {
    let changes: Vec<String> = observed
        .iter()
        .map(|o| format!("{} {}", o.subject, o.kind.name().replace('_', " ")))
        .collect();
    let best = &weighed[0];
    let mut s = format!(
        "{}: most probably by '{}' (p = {:.2}; {:.0} % of the imagined worlds show it",
        changes.join(" and "),
        best.program,
        best.posterior,
        100.0 * best.agreeing
    );
    if let Some(t) = best.when {
        s += &format!(", after {t:.1} s");
    }
    s += ")";
    if let Some(next) = weighed.get(1) {
        s += &format!(
            "; '{}' explains it with p = {:.2} ({:.0} %)",
            next.program,
            next.posterior,
            100.0 * next.agreeing
        );
    }
    s
}
