//! Events per particle (an object leaves its support or container, falls, tips over,
//! spills, touches the robot) and anticipation: their probability over the weighted
//! particles, with timing.

use super::ParticleWorld;
use crate::context::graph::Predicate;
use crate::imagination::compiler::{Body, Motion, centre_of, lowest_point};
use glam::{Affine3A, Vec3};
use serde_json::{Value, json};
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// What happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum EventKind {
    /// The object dropped more than 10 cm below where it rested.
    Falls,
    /// The object is no longer above its support's top.
    LeavesSupport,
    /// The object is no longer inside its container's cavity.
    LeavesContainer,
    /// The object's up axis leans more than 60°.
    TipsOver,
    /// The vessel leans past the angle its filling pours at.
    Spills,
    /// The object touches the robot.
    CollidesWithRobot,
}

impl EventKind {
    /// The name in JSON.
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Falls => "falls",
            EventKind::LeavesSupport => "leaves_support",
            EventKind::LeavesContainer => "leaves_container",
            EventKind::TipsOver => "tips_over",
            EventKind::Spills => "spills",
            EventKind::CollidesWithRobot => "collides_with_robot",
        }
    }
}

/// One event in one particle.
#[derive(Clone, Debug, PartialEq)]
pub struct PhysicalEvent {
    /// What.
    pub kind: EventKind,
    /// The entity it happened to.
    pub subject: String,
    /// Its support, container or vessel.
    pub object: Option<String>,
    /// Seconds after the start of the program.
    pub time: f32,
}

#[derive(Clone, Debug)]
struct Baseline {
    height: f32,
    upright: bool,
}

/// Watches one particle for events.
#[derive(Clone, Debug, Default)]
pub struct EventMonitor {
    baseline: BTreeMap<String, Baseline>,
    seen: BTreeSet<(EventKind, String)>,
    /// Events so far, in order.
    pub events: Vec<PhysicalEvent>,
}

fn flat(b: &Body) -> bool {
    let (lo, hi) = b.mesh.bounds();
    let s = hi - lo;
    s.y < 0.3 * s.x.max(s.z)
}

fn up_angle(p: &Affine3A) -> f32 {
    p.transform_vector3(Vec3::Y)
        .normalize()
        .dot(Vec3::Y)
        .clamp(-1.0, 1.0)
        .acos()
}

impl EventMonitor {
    /// Starts watching `p` in its present (settled) state.
    pub fn new(p: &ParticleWorld) -> EventMonitor {
        let baseline = p
            .scene
            .bodies
            .iter()
            .filter(|b| matches!(b.motion, Motion::Dynamic))
            .map(|b| {
                (
                    b.id.clone(),
                    Baseline {
                        height: centre_of(b).y,
                        upright: !flat(b) && up_angle(&b.world_from_object) < 0.3,
                    },
                )
            })
            .collect();
        EventMonitor {
            baseline,
            ..Default::default()
        }
    }

    fn record(&mut self, kind: EventKind, subject: &str, object: Option<String>, time: f32) {
        if self.seen.insert((kind, subject.to_string())) {
            self.events.push(PhysicalEvent {
                kind,
                subject: subject.to_string(),
                object,
                time,
            });
        }
    }

    /// Looks at the particle after a step.
    pub fn observe(&mut self, p: &ParticleWorld) {
        let held = p.held.as_ref().map(|h| h.0.as_str());
        let by_id: HashMap<&str, &Body> =
            p.scene.bodies.iter().map(|b| (b.id.as_str(), b)).collect();
        for b in &p.scene.bodies {
            // What the robot holds or tilts moves by the program, not by an event.
            let driven = p
                .handles
                .get(&b.id)
                .and_then(|h| p.world.bodies.get(*h))
                .is_some_and(|rb| !rb.is_dynamic());
            if held != Some(b.id.as_str()) && !driven {
                self.observe_body(b, &by_id, p.time);
            }
        }
        self.observe_spills(&p.scene.bodies, &by_id, p.time);
        self.observe_robot_contacts(p, held);
    }

    /// Falls, tips and leaving its container or support, of one body that moves freely.
    fn observe_body(&mut self, b: &Body, by_id: &HashMap<&str, &Body>, t: f32) {
        let Some(base) = self.baseline.get(&b.id).cloned() else {
            return;
        };
        let c = centre_of(b);
        if c.y < base.height - 0.1 {
            let support = b.placement.as_ref().map(|x| x.1.clone());
            self.record(EventKind::Falls, &b.id, support, t);
        }
        if base.upright && up_angle(&b.world_from_object) > 60f32.to_radians() {
            self.record(EventKind::TipsOver, &b.id, None, t);
        }
        match &b.placement {
            Some((Predicate::In, cid)) => {
                if let Some(cb) = by_id.get(cid.as_str())
                    && let Some(cav) = cb.cavity
                {
                    let local = cb
                        .world_from_object
                        .inverse()
                        .transform_point3(lowest_point(b));
                    if !cav.contains(local, 0.015) {
                        self.record(EventKind::LeavesContainer, &b.id, Some(cid.clone()), t);
                    }
                }
            }
            Some((Predicate::On, sid)) => {
                if let Some(sb) = by_id.get(sid.as_str()) {
                    let local = sb.world_from_object.inverse().transform_point3(c);
                    let (lo, hi) = sb.mesh.bounds();
                    let off = local.x < lo.x - 0.01
                        || local.x > hi.x + 0.01
                        || local.z < lo.z - 0.01
                        || local.z > hi.z + 0.01;
                    if off || local.y < sb.top - 0.05 {
                        self.record(EventKind::LeavesSupport, &b.id, Some(sid.clone()), t);
                    }
                }
            }
            _ => {}
        }
    }

    /// Fillings pour out when their vessel leans past the free height over the radius.
    fn observe_spills(&mut self, bodies: &[Body], by_id: &HashMap<&str, &Body>, t: f32) {
        for b in bodies {
            let Motion::Attached { to, .. } = &b.motion else {
                continue;
            };
            let Some(v) = by_id.get(to.as_str()) else {
                continue;
            };
            let Some(cav) = v.cavity else {
                continue;
            };
            let (_, hi) = b.mesh.bounds();
            let free = (cav.rim - hi.y).max(0.0);
            let spill = free.atan2(cav.radius_top.max(1e-3));
            if up_angle(&v.world_from_object) > spill {
                self.record(EventKind::Spills, &b.id, Some(to.clone()), t);
            }
        }
    }

    /// Contacts of the robot's kinematic bodies with what it does not hold.
    fn observe_robot_contacts(&mut self, p: &ParticleWorld, held: Option<&str>) {
        let robot_bodies: Vec<_> = [p.robot_base, p.robot_arm].into_iter().flatten().collect();
        if robot_bodies.is_empty() {
            return;
        }
        let by_handle: HashMap<rapier3d::prelude::RigidBodyHandle, &String> =
            p.handles.iter().map(|(id, h)| (*h, id)).collect();
        let parent = |c| {
            p.world
                .colliders
                .get(c)
                .and_then(|c: &rapier3d::prelude::Collider| c.parent())
        };
        let mut touching = Vec::new();
        for pair in p.world.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let (Some(a), Some(b)) = (parent(pair.collider1), parent(pair.collider2)) else {
                continue;
            };
            let other = if robot_bodies.contains(&a) {
                b
            } else if robot_bodies.contains(&b) {
                a
            } else {
                continue;
            };
            if let Some(&id) = by_handle.get(&other)
                && held != Some(id.as_str())
                && self.baseline.contains_key(id)
            {
                touching.push(id.clone());
            }
        }
        for id in touching {
            self.record(EventKind::CollidesWithRobot, &id, None, p.time);
        }
    }
}

/// An anticipated event: its probability over the particles and when.
#[derive(Clone, Debug, PartialEq)]
pub struct Anticipation {
    /// What.
    pub kind: EventKind,
    /// To what.
    pub subject: String,
    /// Its support, container or vessel (the most frequent).
    pub object: Option<String>,
    /// Weighted fraction of particles in which it happens.
    pub probability: f64,
    /// Weighted mean time of occurrence, seconds.
    pub mean_time: f32,
    /// Latest time of occurrence over the particles where it happens, seconds.
    pub within: f32,
}

impl Anticipation {
    /// "spoon_1 falls: p = 0.80 within 1.2 s".
    pub fn sentence(&self) -> String {
        format!(
            "{} {}{}: p = {:.2} within {:.1} s",
            self.subject,
            self.kind.name().replace('_', " "),
            self.object
                .as_ref()
                .map(|o| format!(" ({o})"))
                .unwrap_or_default(),
            self.probability,
            self.within
        )
    }

    /// As JSON.
    pub fn to_json(&self) -> Value {
        json!({"event": self.kind.name(), "subject": self.subject, "object": self.object,
            "probability": self.probability, "mean_time_s": self.mean_time, "within_s": self.within,
            "text": self.sentence()})
    }
}

/// Anticipation over particles: `(weight, events)` per particle.
pub fn anticipate(particles: &[(f64, Vec<PhysicalEvent>)]) -> Vec<Anticipation> {
    let total: f64 = particles.iter().map(|p| p.0).sum::<f64>().max(1e-300);
    let mut groups: BTreeMap<(EventKind, String), Vec<(f64, &PhysicalEvent)>> = BTreeMap::new();
    for (w, events) in particles {
        for e in events {
            groups
                .entry((e.kind, e.subject.clone()))
                .or_default()
                .push((*w, e));
        }
    }
    let mut out: Vec<Anticipation> = groups
        .into_iter()
        .map(|((kind, subject), list)| {
            let w: f64 = list.iter().map(|x| x.0).sum();
            let mean = list.iter().map(|x| x.0 * x.1.time as f64).sum::<f64>() / w.max(1e-300);
            let within = list.iter().map(|x| x.1.time).fold(0.0, f32::max);
            let mut objects: BTreeMap<&str, f64> = BTreeMap::new();
            for (wi, e) in &list {
                if let Some(o) = &e.object {
                    *objects.entry(o).or_default() += wi;
                }
            }
            let object = objects
                .into_iter()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map(|x| x.0.to_string());
            Anticipation {
                kind,
                subject,
                object,
                probability: w / total,
                mean_time: mean as f32,
                within,
            }
        })
        .collect();
    out.sort_by(|a, b| {
        b.probability
            .total_cmp(&a.probability)
            .then(a.subject.cmp(&b.subject))
    });
    out
}
