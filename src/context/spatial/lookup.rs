//! What the spatial passes look up in a graph: a relation made by a pass, the room an
//! entity is in, who holds it.

use crate::context::graph::*;
use crate::context::graph_index::GraphIndex;
use crate::context::knowledge::{Knowledge, np};

pub(super) fn relation(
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
        degree: Some(1.0),
        inferred: statement.is_none(),
        frame: None,
        statement,
        why,
    }
}

/// The room entity an entity is in, through its containers and supports.
pub fn room_of(kb: &Knowledge, g: &SceneGraph, id: &str) -> Option<String> {
    GraphIndex::new(kb, g).room_of(id).map(str::to_string)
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
