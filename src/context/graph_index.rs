//! A graph's entities and relations indexed by id, built once for one application of a
//! pass: the passes ask, for every entity, where it is, what holds it and whether it is
//! an ingredient, and a scan of the relations per question made an application cost
//! O(entities x relations).

use super::graph::{Entity, Predicate, Relation, SceneGraph};
use super::hashing::FastHash;
use super::knowledge::{Knowledge, np};
use std::collections::{HashMap, HashSet};

/// Read-only lookups into one state of a graph (rebuild after changing it).
pub struct GraphIndex<'g> {
    graph: &'g SceneGraph,
    // Built on the first class lookup: most applications only ask where things are.
    entities: std::sync::OnceLock<HashMap<&'g str, &'g Entity, FastHash>>,
    rooms: HashSet<&'g str, FastHash>,
    placement: HashMap<&'g str, &'g Relation, FastHash>,
    ingredients: HashSet<&'g str, FastHash>,
    held_by: HashMap<&'g str, &'g str, FastHash>,
}

/// The first `in` or `on` relation of each subject, as [`GraphIndex::placement`] gives
/// it, without the rest of the index.
pub fn placements(g: &SceneGraph) -> HashMap<&str, &Relation, FastHash> {
    // Sized once: growing it rehashed every id several times per index.
    let mut placement = HashMap::with_capacity_and_hasher(g.entities.len(), FastHash::default());
    for r in g.relations.iter().filter(|r| r.predicate.is_placement()) {
        placement.entry(r.subject.as_str()).or_insert(&**r);
    }
    placement
}

impl<'g> GraphIndex<'g> {
    /// Indexes `g`; `kb` says which events hold an object (SOMA's Holding).
    pub fn new(kb: &Knowledge, g: &'g SceneGraph) -> GraphIndex<'g> {
        let placement = placements(g);
        let mut ingredients = HashSet::default();
        for r in &g.relations {
            if r.predicate == Predicate::HasIngredient {
                ingredients.insert(r.object.as_str());
            }
        }
        let holding = np("Holding");
        let mut held_by = HashMap::default();
        // (Only events with an object and an agent can hold: K is asked of those.)
        let holds = |e: &&super::graph::Event| {
            e.participants.contains_key("object")
                && e.participants.contains_key("agent")
                && kb.is_a(&e.class_iri, &holding)
        };
        for e in g.events.iter().filter(holds) {
            if let (Some(o), Some(a)) = (e.participants.get("object"), e.participants.get("agent"))
            {
                held_by.entry(o.as_str()).or_insert(a.as_str());
            }
        }
        GraphIndex {
            graph: g,
            entities: std::sync::OnceLock::new(),
            rooms: g
                .entities
                .iter()
                .filter(|e| kb.entity_facts(e).room)
                .map(|e| e.id.as_str())
                .collect(),
            placement,
            ingredients,
            held_by,
        }
    }

    fn entities(&self) -> &HashMap<&'g str, &'g Entity, FastHash> {
        self.entities.get_or_init(|| {
            let g = self.graph;
            let mut m = HashMap::with_capacity_and_hasher(g.entities.len(), FastHash::default());
            // The first entity of an id, as SceneGraph::entity finds it.
            m.extend(g.entities.iter().rev().map(|e| (e.id.as_str(), &**e)));
            m
        })
    }

    /// Whether `id` is an entity of a room class (⊑ np:Room).
    pub fn is_room(&self, id: &str) -> bool {
        self.rooms.contains(id)
    }

    /// The class of entity `id` ("" when none).
    pub fn class_of(&self, id: &str) -> &'g str {
        self.entities()
            .get(id)
            .map(|e| e.class_iri.as_str())
            .unwrap_or("")
    }

    /// The `in` or `on` relation of `id`.
    pub fn placement(&self, id: &str) -> Option<&'g Relation> {
        self.placement.get(id).copied()
    }

    /// Whether `id` is an ingredient of an aggregate.
    pub fn is_ingredient(&self, id: &str) -> bool {
        self.ingredients.contains(id)
    }

    /// The agent holding `id` in its gripper.
    pub fn held_by(&self, id: &str) -> Option<&'g str> {
        self.held_by.get(id).copied()
    }

    /// The room `id` is in, through its containers and supports (as
    /// `spatial::room_of`).
    pub fn room_of(&self, id: &str) -> Option<&'g str> {
        if let Some(&own) = self.rooms.get(id) {
            return Some(own);
        }
        let mut cur = self.placement(id)?.object.as_str();
        // A placement cycle is reported by the containment pass; here it ends the walk.
        for _ in 0..=self.placement.len() {
            if cur == id {
                return None;
            }
            if let Some(&room) = self.rooms.get(cur) {
                return Some(room);
            }
            cur = self.placement(cur)?.object.as_str();
        }
        None
    }
}
