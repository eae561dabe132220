//! C(t): a weighted socio-physical scene graph with its explanation, as the passes of
//! Algorithm 1 build it. Plain data; every element says why it is there.

pub use super::elements::{
    Claim, Entity, Event, Explanation, Issue, Memo, Mention, Predicate, Properties, Relation, Role,
    StatedAttribute, StatementRef, Valued, Verdict, is_mention,
};
pub use super::hashing::Shared;
use super::hashing::{FastHash, FastMap, text_key as id_key};
use super::knowledge::{Knowledge, short};
pub use super::relations::Relations;
use serde_json::{Value, json};
use std::collections::HashMap;

/// One weighted scene graph with its explanation.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneGraph {
    /// Product of the branch probabilities that led to it (normalised at the end).
    pub weight: f64,
    /// Entities.
    pub entities: Vec<Shared<Entity>>,
    /// Relations.
    pub relations: Relations,
    /// Events.
    pub events: Vec<Event>,
    /// Statements not yet turned into relations and events.
    pub claims: Vec<Shared<Claim>>,
    /// What each pass did, in order.
    pub explanation: Explanation,
    /// Plausibility problems found.
    pub issues: Vec<Issue>,
    /// Transition factors and warnings of the last step.
    pub transition: Vec<(f64, String)>,
    /// Counter for temporary mention ids.
    pub next_mention: usize,
    /// Index of the previous step's graph this one refines.
    pub origin: usize,
    /// Where each entity id sits in `entities`; not part of the graph's content.
    pub lookup: EntityLookup,
}

/// Where each entity id sits in [`SceneGraph::entities`], so that finding an entity by
/// id costs a hash rather than a scan (the passes ask for entities by id in every rule,
/// and a long narrative has thousands). Every answer is checked against the vector: an
/// entry left stale by a removal rebuilds the map, an id missing from it (renamed, or
/// pushed without [`SceneGraph::push_entity`]) is found by a scan and added. Shared by
/// the graphs cloned from one another until one of them changes it. Ids are unique in a
/// graph (coreference gives a new entity the next free number), which is what makes an
/// entry that names its own entity right. Keyed by the id's 64-bit hash, not the id: a
/// graph that adds an entity copies a shared map, and copying ids was most of that.
#[derive(Default)]
pub struct EntityLookup(std::sync::Mutex<std::sync::Arc<IdPositions>>);

type IdPositions = HashMap<u64, usize, FastHash>;

impl EntityLookup {
    fn position(&self, entities: &[Shared<Entity>], id: &str) -> Option<usize> {
        let key = id_key(id);
        let mut map = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let names = |i: usize| entities.get(i).is_some_and(|e| e.id == id);
        match map.get(&key) {
            Some(&i) if names(i) => return Some(i),
            Some(_) => {
                *map = std::sync::Arc::new(Self::build(entities));
                match map.get(&key) {
                    Some(&i) if names(i) => return Some(i),
                    // Another id with the same hash (never seen, but possible): a scan.
                    Some(_) => return entities.iter().position(|e| e.id == id),
                    None => {}
                }
            }
            None => {}
        }
        let i = entities.iter().position(|e| e.id == id)?;
        std::sync::Arc::make_mut(&mut map).insert(key, i);
        Some(i)
    }

    fn build(entities: &[Shared<Entity>]) -> IdPositions {
        let mut m = HashMap::with_capacity_and_hasher(entities.len(), FastHash::default());
        for (i, e) in entities.iter().enumerate() {
            m.entry(id_key(&e.id)).or_insert(i);
        }
        m
    }

    fn pushed(&self, id: &str, i: usize) {
        let mut map = self.0.lock().unwrap_or_else(|e| e.into_inner());
        std::sync::Arc::make_mut(&mut map)
            .entry(id_key(id))
            .or_insert(i);
    }
}

impl Clone for EntityLookup {
    fn clone(&self) -> EntityLookup {
        let map = self.0.lock().unwrap_or_else(|e| e.into_inner());
        EntityLookup(std::sync::Mutex::new(map.clone()))
    }
}

impl std::fmt::Debug for EntityLookup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("EntityLookup")
    }
}

impl PartialEq for EntityLookup {
    fn eq(&self, _: &EntityLookup) -> bool {
        true
    }
}

impl Default for SceneGraph {
    fn default() -> SceneGraph {
        SceneGraph {
            weight: 1.0,
            entities: Vec::new(),
            relations: Relations::default(),
            events: Vec::new(),
            claims: Vec::new(),
            explanation: Explanation::default(),
            issues: Vec::new(),
            transition: Vec::new(),
            next_mention: 0,
            origin: 0,
            lookup: EntityLookup::default(),
        }
    }
}

/// `bowl` for `SOMA:Bowl`: entity id stem from the class's local name in snake case.
pub fn id_stem(class_iri: &str) -> String {
    let mut out = String::new();
    for (i, c) in short(class_iri).chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            out.push('_');
        }
        out.extend(c.to_lowercase());
    }
    out
}

impl SceneGraph {
    /// A copy of the graph for a branch of a fork: the explanation's lines so far become
    /// shared by the graph and its copies instead of copied into each.
    pub fn fork(&mut self) -> SceneGraph {
        self.explanation.share();
        self.clone()
    }

    /// The entity with `id`.
    pub fn entity(&self, id: &str) -> Option<&Entity> {
        let i = self.lookup.position(&self.entities, id)?;
        Some(&self.entities[i])
    }

    /// The entity with `id`, mutable (this graph's own copy: entities are shared with
    /// the graphs it was cloned from until one changes).
    pub fn entity_mut(&mut self, id: &str) -> Option<&mut Entity> {
        let i = self.lookup.position(&self.entities, id)?;
        Some(self.entities[i].make_mut())
    }

    /// The `i`-th entity, mutable (this graph's own copy, as [`SceneGraph::entity_mut`]).
    pub fn entity_at_mut(&mut self, i: usize) -> &mut Entity {
        self.entities[i].make_mut()
    }

    /// Rebuilds the map from entity ids to places, after many ids changed at once.
    pub fn reindex_entities(&mut self) {
        self.lookup = EntityLookup(std::sync::Mutex::new(std::sync::Arc::new(
            EntityLookup::build(&self.entities),
        )));
    }

    /// Adds an entity.
    pub fn push_entity(&mut self, e: Entity) {
        self.lookup.pushed(&e.id, self.entities.len());
        self.entities.push(Shared::new(e));
    }

    /// The class of entity `id` ("" when none).
    pub fn class_of(&self, id: &str) -> &str {
        self.entity(id).map(|e| e.class_iri.as_str()).unwrap_or("")
    }

    /// A fresh id `stem_n` (n one more than the largest in use).
    pub fn new_id(&self, stem: &str) -> String {
        format!("{stem}_{}", self.largest_id_number(stem) + 1)
    }

    /// The largest n of the entity and event ids `stem_n` in use (0 when none).
    pub fn largest_id_number(&self, stem: &str) -> usize {
        let s = stem.as_bytes();
        // The byte after the stem first: most ids are of another stem, and comparing
        // every id's prefix was most of a long narrative's inferring.
        let number = |id: &str| {
            let b = id.as_bytes();
            if b.len() <= s.len() + 1 || b[s.len()] != b'_' || !b.starts_with(s) {
                return None;
            }
            id[s.len() + 1..].parse::<usize>().ok()
        };
        self.entities
            .iter()
            .map(|e| e.id.as_str())
            .chain(self.events.iter().map(|e| e.id.as_str()))
            .filter_map(number)
            .max()
            .unwrap_or(0)
    }

    /// Adds an inferred entity of `class_iri`; returns its id.
    pub fn add_inferred(&mut self, class_iri: &str, why: String) -> String {
        let id = self.new_id(&id_stem(class_iri));
        self.push_inferred(id, class_iri, why)
    }

    /// As [`SceneGraph::new_id`], numbered from `last` (each stem's number given last)
    /// once it holds the stem: a visit that takes many ids, and nothing else that takes
    /// ids, asks the graph for a stem's largest number once, not per id.
    pub fn new_id_counted(&self, stem: &str, last: &mut FastMap<String, usize>) -> String {
        let n = match last.get(stem) {
            Some(&n) => n,
            None => self.largest_id_number(stem),
        } + 1;
        last.insert(stem.to_string(), n);
        format!("{stem}_{n}")
    }

    /// As [`SceneGraph::add_inferred`], its id from [`SceneGraph::new_id_counted`].
    pub fn add_inferred_counted(
        &mut self,
        class_iri: &str,
        why: String,
        last: &mut FastMap<String, usize>,
    ) -> String {
        let id = self.new_id_counted(&id_stem(class_iri), last);
        self.push_inferred(id, class_iri, why)
    }

    fn push_inferred(&mut self, id: String, class_iri: &str, why: String) -> String {
        self.push_entity(Entity {
            id: id.clone(),
            class_iri: class_iri.to_string(),
            inferred: true,
            why,
            part_of: None,
            inferred_for: None,
            mention: None,
            stated: Vec::new(),
            properties: Properties::default(),
            facts: Memo::default(),
        });
        id
    }

    /// The `in`/`on` relation placing `id`, if any.
    pub fn placement(&self, id: &str) -> Option<&Relation> {
        self.relations.placement(id)
    }

    /// The chain of containers and supports above `id` (nearest first).
    pub fn ancestors(&self, id: &str) -> Vec<String> {
        let mut out = Vec::new();
        let mut cur = id.to_string();
        while let Some(r) = self.placement(&cur) {
            if out.contains(&r.object) || r.object == id {
                break;
            }
            out.push(r.object.clone());
            cur = r.object.clone();
        }
        out
    }

    /// Whether the graph holds `subject predicate object`.
    pub fn holds(&self, subject: &str, predicate: Predicate, object: &str) -> bool {
        self.relations.holds(subject, predicate, object)
    }

    /// Appends an explanation line.
    pub fn explain(&mut self, line: String) {
        self.explanation.push(line);
    }

    /// Records a plausibility problem once.
    pub fn flag(&mut self, verdict: Verdict, reason: String, statement: Option<StatementRef>) {
        let issue = Issue {
            verdict,
            reason,
            statement,
        };
        if !self.issues.contains(&issue) {
            self.issues.push(issue);
        }
    }

    /// The graph as the JSON of `naivphys understand --json`, its whole explanation.
    pub fn to_json(&self, kb: &Knowledge) -> Value {
        self.to_json_with(kb, History::Full)
    }

    /// The graph as JSON with the explanation `history` asks for; where earlier steps'
    /// lines are left out, `explanation_omitted` counts them.
    pub fn to_json_with(&self, kb: &Knowledge, history: History) -> Value {
        let entities: Vec<Value> = self.entities.iter().map(|e| entity_json(e, kb)).collect();
        let relations: Vec<Value> = self
            .relations
            .iter()
            .map(|r| {
                let mut v = json!({"subject": r.subject, "predicate": r.predicate.name(),
                    "object": r.object, "degree": r.degree.map(round), "inferred": r.inferred,
                    "why": r.why});
                if let Some(f) = &r.frame {
                    v["frame"] = json!(f);
                }
                v
            })
            .collect();
        let events: Vec<Value> = self
            .events
            .iter()
            .map(|e| {
                json!({"id": e.id, "class": short(&e.class_iri), "iri": e.class_iri,
                    "inferred": e.inferred, "participants": e.participants,
                    "steps": e.steps.iter().map(|s| short(s)).collect::<Vec<_>>(),
                    "roles": e.roles.iter().map(|r| json!({"role": r.name,
                        "filler": short(&r.filler), "min": r.min, "max": r.max,
                        "candidates": r.candidates, "axiom": r.axiom})).collect::<Vec<_>>(),
                    "why": e.why})
            })
            .collect();
        let (omitted, lines) = history.lines(&self.explanation);
        let mut v = json!({"weight": round(self.weight), "entities": entities,
            "relations": relations, "events": events, "explanation": lines});
        if omitted > 0 {
            v["explanation_omitted"] = json!(omitted);
        }
        v
    }

    /// The graph as the text of `naivphys understand` (entities, relations, events and
    /// the explanation `history` asks for), indented under its step.
    pub fn to_text_with(&self, kb: &Knowledge, history: History) -> String {
        let mut s = String::new();
        for e in &self.entities {
            let p = &e.properties;
            let mut props = Vec::new();
            if let Some(c) = &p.color {
                props.push(short(&c.value));
            }
            if let Some(m) = &p.material {
                props.push(short(&m.value));
            }
            if let Some(z) = &p.size_m {
                props.push(format!(
                    "{:.3}x{:.3}x{:.3} m",
                    z.value[0], z.value[1], z.value[2]
                ));
            }
            if let Some(m) = &p.mass_kg {
                props.push(format!("{:.3} kg", m.value));
            }
            s.push_str(&format!(
                "    {} : {} ({}){} [{}] — {}\n",
                e.id,
                short(&e.class_iri),
                imagined_as(e, kb),
                if e.inferred { " (inferred)" } else { "" },
                props.join(", "),
                e.why
            ));
        }
        for r in &self.relations {
            s.push_str(&format!(
                "    {} {} {}{}{} — {}\n",
                r.subject,
                r.predicate.name(),
                r.object,
                match r.degree {
                    Some(d) if d < 1.0 => format!(" ({d:.2})"),
                    _ => String::new(),
                },
                if r.inferred { " (inferred)" } else { "" },
                r.why
            ));
        }
        for e in &self.events {
            let parts: Vec<String> = e
                .participants
                .iter()
                .map(|(k, v)| format!("{k}={v}"))
                .collect();
            s.push_str(&format!(
                "    {} : {} ({})\n",
                e.id,
                short(&e.class_iri),
                parts.join(", ")
            ));
        }
        let (omitted, lines) = history.lines(&self.explanation);
        if omitted > 0 {
            s.push_str(&format!(
                "    explanation (this step's; the {omitted} lines of earlier steps left out):\n"
            ));
        } else {
            s.push_str("    explanation:\n");
        }
        for l in lines {
            s.push_str(&format!("      {l}\n"));
        }
        s
    }
}

/// How much of a graph's explanation an output shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum History {
    /// Every line, those of earlier steps too.
    Full,
    /// Only the lines of the graph's own step: a long narrative's output then grows with
    /// its steps, not with their square (each step's graphs repeated every earlier line).
    Step,
}

impl History {
    /// (lines left out, lines shown) of `e`.
    pub fn lines(self, e: &Explanation) -> (usize, Vec<&String>) {
        match self {
            History::Full => (0, e.iter().collect()),
            History::Step => (e.frozen_len(), e.unfrozen().collect()),
        }
    }
}

fn round(x: f64) -> f64 {
    (x * 1e9).round() / 1e9
}

/// How imagination is to realise an entity.
pub fn imagined_as(e: &Entity, kb: &Knowledge) -> &'static str {
    use super::knowledge::np;
    if e.part_of.is_some() {
        "part"
    } else if kb.is_a(&e.class_iri, &np("Room")) {
        "room"
    } else if kb.is_a(&e.class_iri, &np("Agent")) {
        "agent"
    } else if kb.is_a(&e.class_iri, &np("Fluid")) {
        "fluid"
    } else if kb.is_aggregate(&e.class_iri) {
        "aggregate"
    } else if e.properties.shape_family.is_some() {
        "mesh"
    } else {
        "bulk"
    }
}

fn entity_json(e: &Entity, kb: &Knowledge) -> Value {
    let p = &e.properties;
    let mut props = serde_json::Map::new();
    let mut why = serde_json::Map::new();
    let mut put = |name: &str, v: Value, w: &str| {
        props.insert(name.into(), v);
        why.insert(name.into(), json!(w));
    };
    if let Some(c) = &p.color {
        put("color", json!(short(&c.value)), &c.why);
    }
    if let Some(m) = &p.material {
        put("material", json!(short(&m.value)), &m.why);
    }
    if let Some(s) = &p.size_class {
        put("size", json!(short(&s.value)), &s.why);
    }
    if let Some(s) = &p.shape {
        put("shape", json!(short(&s.value)), &s.why);
    }
    if let Some(s) = &p.tightness {
        put("tightness", json!(short(&s.value)), &s.why);
    }
    if let Some(s) = &p.size_m {
        put(
            "size_m",
            json!(s.value.iter().map(|x| round(*x)).collect::<Vec<_>>()),
            &s.why,
        );
    }
    if let Some(m) = &p.mass_kg {
        put("mass_kg", json!(round(m.value)), &m.why);
    }
    if let Some(s) = &p.shape_family {
        put("shape_family", json!(s.value), &s.why);
    }
    if let Some(f) = &p.fill_fraction {
        put("fill_fraction", json!(round(f.value)), &f.why);
    }
    if let Some(rgb) = p.color.as_ref().and_then(|c| kb.triple(&c.value, "rgb")) {
        props.insert("color_rgb".into(), json!(rgb.0));
    }
    let mut v = json!({"id": e.id, "class": short(&e.class_iri), "iri": e.class_iri,
        "label": kb.label(&e.class_iri), "inferred": e.inferred, "why": e.why,
        "imagined_as": imagined_as(e, kb), "properties": props, "properties_why": why});
    if let Some(w) = &e.part_of {
        v["part_of"] = json!(w);
    }
    v
}
