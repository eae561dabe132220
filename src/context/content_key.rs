//! A graph's identity as a 64-bit key: everything but the explanation, hashed field by
//! field (the stability test and the merging of equal leaves ask it of every graph at
//! every repetition of the passes, so it must cost less than the passes).
//!
//! Each struct lists its fields by destructuring, so a field added later either enters
//! the key or fails to compile.

use super::elements::{
    Claim, Entity, Event, Memo, Mention, Properties, Relation, Role, StatedAttribute, StatementRef,
    Valued,
};
use super::graph::SceneGraph;
use super::hashing::{ContentKey, KeyHasher, key_by_hash};
use std::hash::Hasher;

key_by_hash!(
    StatementRef,
    super::elements::Predicate,
    crate::narrative::WordClass
);

macro_rules! key_by_fields {
    ($t:ident $(<$g:ident>)? { $($f:ident),* }) => {
        impl$(<$g: ContentKey>)? ContentKey for $t$(<$g>)? {
            fn key(&self, h: &mut KeyHasher) {
                let $t { $($f),* } = self;
                $($f.key(h);)*
            }
        }
    };
}

key_by_fields!(StatedAttribute {
    class,
    iri,
    mass_kg,
    text,
    statement,
    predicative
});
key_by_fields!(Mention {
    determiner,
    noun,
    statement
});
key_by_fields!(Valued<T> { value, stated, why });
key_by_fields!(Properties {
    color,
    material,
    size_class,
    shape,
    tightness,
    size_m,
    mass_kg,
    shape_family,
    fill_fraction
});
key_by_fields!(Entity {
    id,
    class_iri,
    inferred,
    why,
    part_of,
    inferred_for,
    mention,
    stated,
    properties,
    facts
});

/// Remembered answers of K are not content.
impl ContentKey for Memo {
    fn key(&self, _: &mut KeyHasher) {}
}
key_by_fields!(Relation {
    subject,
    predicate,
    object,
    degree,
    inferred,
    frame,
    statement,
    why
});
key_by_fields!(Role {
    name,
    property,
    filler,
    min,
    max,
    candidates,
    axiom
});
key_by_fields!(Event {
    id,
    class_iri,
    stated_players,
    roles,
    participants,
    steps,
    inferred,
    statement,
    why
});
key_by_fields!(Claim {
    subject,
    property,
    object,
    statement,
    predicate,
    vessel_order
});

/// The key of what the containment pass reads of a graph: all of its content but the
/// events' roles and reasons. A graph whose key equals the one it had when the pass last
/// left it unchanged is left unchanged again.
pub fn containment_input_key(g: &SceneGraph) -> u64 {
    let mut h = KeyHasher::default();
    g.entities.key(&mut h);
    g.relations.key(&mut h);
    g.claims.key(&mut h);
    for e in &g.events {
        // Everything but the roles and the reasons, which the containment pass does not
        // read (the role players' pass changes the candidates after every new entity).
        let Event {
            id,
            class_iri,
            stated_players,
            roles: _,
            participants,
            steps,
            inferred,
            statement,
            why: _,
        } = e;
        id.key(&mut h);
        class_iri.key(&mut h);
        stated_players.key(&mut h);
        participants.key(&mut h);
        steps.key(&mut h);
        inferred.key(&mut h);
        statement.key(&mut h);
    }
    h.finish()
}

impl SceneGraph {
    /// Everything but the explanation, for the stability test and for merging equal graphs.
    pub fn content_key(&self) -> u64 {
        graph_content_key(self)
    }
}

/// The key of a graph's content: entities, relations, events and claims.
pub fn graph_content_key(g: &SceneGraph) -> u64 {
    let mut h = KeyHasher::default();
    g.entities.key(&mut h);
    g.relations.key(&mut h);
    g.events.key(&mut h);
    g.claims.key(&mut h);
    h.finish()
}
