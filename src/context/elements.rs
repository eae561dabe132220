//! The elements of a scene graph C(t): entities with their stated and resolved
//! properties, relations, roles, events, claims waiting for the passes, plausibility
//! issues and the explanation. Plain data; every element says why it is there.

use crate::narrative::WordClass;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Where a statement is: time step and index within the step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct StatementRef {
    /// Time step t.
    pub step: usize,
    /// Index of the statement in the step.
    pub index: usize,
}

/// A stated attribute waiting for the object-properties pass.
#[derive(Clone, Debug, PartialEq)]
pub struct StatedAttribute {
    /// Colour, material, size, shape, tightness or mass.
    pub class: WordClass,
    /// The ontology class it names.
    pub iri: Option<String>,
    /// A mass in kg.
    pub mass_kg: Option<f64>,
    /// The words.
    pub text: String,
    /// Where it was said.
    pub statement: StatementRef,
    /// "The bowl is red." (true) rather than "the red bowl" (false).
    pub predicative: bool,
}

/// A noun phrase not yet resolved to an entity.
#[derive(Clone, Debug, PartialEq)]
pub struct Mention {
    /// "the", "a", "this", ...
    pub determiner: Option<String>,
    /// The noun as written.
    pub noun: String,
    /// Where it was said.
    pub statement: StatementRef,
}

/// A property value with the reason it has that value.
#[derive(Clone, Debug, PartialEq)]
pub struct Valued<T> {
    /// The value.
    pub value: T,
    /// The statement that said it; `None` when inferred.
    pub stated: Option<StatementRef>,
    /// Why.
    pub why: String,
}

/// What imagination needs of an entity.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Properties {
    /// Colour class IRI.
    pub color: Option<Valued<String>>,
    /// Material class IRI (one per entity: parts have their own entity).
    pub material: Option<Valued<String>>,
    /// Size word class IRI (Small, Medium, Large), when said.
    pub size_class: Option<Valued<String>>,
    /// Shape class IRI, when said.
    pub shape: Option<Valued<String>>,
    /// Tightness class IRI, when said.
    pub tightness: Option<Valued<String>>,
    /// Bounding size x y z in metres.
    pub size_m: Option<Valued<[f64; 3]>>,
    /// Mass in kilograms.
    pub mass_kg: Option<Valued<f64>>,
    /// Shape family of the shape library.
    pub shape_family: Option<Valued<String>>,
    /// Fraction of its container a fluid fills.
    pub fill_fraction: Option<Valued<f64>>,
}

impl Properties {
    /// The property an adjective of `class` sets (colour, material, size, shape,
    /// tightness); `None` for other word classes.
    pub fn slot(&self, class: WordClass) -> Option<&Option<Valued<String>>> {
        Some(match class {
            WordClass::Color => &self.color,
            WordClass::Material => &self.material,
            WordClass::Size => &self.size_class,
            WordClass::Shape => &self.shape,
            WordClass::Tightness => &self.tightness,
            _ => return None,
        })
    }

    /// [`Properties::slot`], to set.
    pub fn slot_mut(&mut self, class: WordClass) -> Option<&mut Option<Valued<String>>> {
        Some(match class {
            WordClass::Color => &mut self.color,
            WordClass::Material => &mut self.material,
            WordClass::Size => &mut self.size_class,
            WordClass::Shape => &mut self.shape,
            WordClass::Tightness => &mut self.tightness,
            _ => return None,
        })
    }
}

/// Whether `id` is a mention not yet resolved to an entity (`?m3`).
pub fn is_mention(id: &str) -> bool {
    id.starts_with('?')
}

/// An entity of the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Entity {
    /// `bowl_1`; a mention not yet resolved has a temporary `?m3`.
    pub id: String,
    /// Its class IRI.
    pub class_iri: String,
    /// Inferred by a pass rather than named by the narrative.
    pub inferred: bool,
    /// Why it exists.
    pub why: String,
    /// The whole it is a part of (a mug's handle).
    pub part_of: Option<String>,
    /// The entity it was inferred for (the milk a vessel holds).
    pub inferred_for: Option<String>,
    /// Set while the entity is an unresolved mention.
    pub mention: Option<Mention>,
    /// Attributes said of it, not yet resolved into properties.
    pub stated: Vec<StatedAttribute>,
    /// Resolved properties.
    pub properties: Properties,
    /// K's [`ClassFacts`](super::knowledge::ClassFacts) of `class_iri`, remembered for
    /// the [`Knowledge`](super::Knowledge) that answered them (the passes ask
    /// them of every entity at every scan); not part of the graph's content. The
    /// passes never change an entity's class, so nothing has to forget them.
    pub facts: Memo,
}

/// An answer a pass remembers in a graph element (0: not asked yet), shared by the
/// graphs that share the element; not part of the graph's content. An entity's holds
/// the answering [`Knowledge`](super::Knowledge)'s generation (upper 48 bits)
/// and the facts as bits.
#[derive(Default)]
pub struct Memo(pub std::sync::atomic::AtomicU64);

impl Clone for Memo {
    fn clone(&self) -> Memo {
        Memo(std::sync::atomic::AtomicU64::new(
            self.0.load(std::sync::atomic::Ordering::Relaxed),
        ))
    }
}

impl std::fmt::Debug for Memo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Memo")
    }
}

impl PartialEq for Memo {
    fn eq(&self, _: &Memo) -> bool {
        true
    }
}

/// Names of the relations of a graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Predicate {
    /// Inside the object's cavity.
    In,
    /// Resting on the object.
    On,
    /// Left of, as the observer sees it.
    LeftOf,
    /// Right of, as the observer sees it.
    RightOf,
    /// Between the observer and the object.
    InFrontOf,
    /// Farther from the observer than the object.
    Behind,
    /// Near, with a degree.
    Near,
    /// Far, with a degree.
    Far,
    /// The object is a part of the subject.
    HasPart,
    /// The object is an ingredient of the subject.
    HasIngredient,
}

impl Predicate {
    /// The name in the JSON output.
    pub fn name(self) -> &'static str {
        match self {
            Predicate::In => "in",
            Predicate::On => "on",
            Predicate::LeftOf => "left_of",
            Predicate::RightOf => "right_of",
            Predicate::InFrontOf => "in_front_of",
            Predicate::Behind => "behind",
            Predicate::Near => "near",
            Predicate::Far => "far",
            Predicate::HasPart => "has_part",
            Predicate::HasIngredient => "has_ingredient",
        }
    }

    /// The predicate of an ontology object property (`np:isIn` → `In`).
    pub fn from_property(iri: &str) -> Option<Predicate> {
        Some(match iri.rsplit(['#', '/']).next().unwrap_or(iri) {
            "isIn" => Predicate::In,
            "isOn" => Predicate::On,
            "isLeftOf" => Predicate::LeftOf,
            "isRightOf" => Predicate::RightOf,
            "isInFrontOf" => Predicate::InFrontOf,
            "isBehind" => Predicate::Behind,
            "isNear" => Predicate::Near,
            "isFarFrom" => Predicate::Far,
            "hasPart" => Predicate::HasPart,
            "hasIngredient" => Predicate::HasIngredient,
            _ => return None,
        })
    }

    /// `in` and `on`: the placement of the subject.
    pub fn is_placement(self) -> bool {
        matches!(self, Predicate::In | Predicate::On)
    }

    /// Left/right/front/behind.
    pub fn is_direction(self) -> bool {
        matches!(
            self,
            Predicate::LeftOf | Predicate::RightOf | Predicate::InFrontOf | Predicate::Behind
        )
    }
}

/// A relation between two entities.
#[derive(Clone, Debug, PartialEq)]
pub struct Relation {
    /// Subject entity id.
    pub subject: String,
    /// What it says.
    pub predicate: Predicate,
    /// Object entity id.
    pub object: String,
    /// Membership degree in [0, 1] (1 for crisp relations); `None` while a fuzzy
    /// relation's degree is still to be drawn by the proximity pass.
    pub degree: Option<f64>,
    /// Inferred rather than stated.
    pub inferred: bool,
    /// The observer whose view directions refer to.
    pub frame: Option<String>,
    /// The statement that said it, if stated.
    pub statement: Option<StatementRef>,
    /// Why.
    pub why: String,
}

/// A participant role of an event, from the event class's restrictions.
#[derive(Clone, Debug, PartialEq)]
pub struct Role {
    /// Name in the output ("agent").
    pub name: String,
    /// The object property.
    pub property: String,
    /// Class a player must belong to.
    pub filler: String,
    /// Players required.
    pub min: u32,
    /// Players allowed.
    pub max: Option<u32>,
    /// Entities that could play it.
    pub candidates: Vec<String>,
    /// The axiom it comes from.
    pub axiom: String,
}

/// An event (action) of the context.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// `observe_1`.
    pub id: String,
    /// Event class IRI.
    pub class_iri: String,
    /// Stated subject, verb and object: (subject id, object id).
    pub stated_players: Option<(String, String)>,
    /// Roles from the ontology.
    pub roles: Vec<Role>,
    /// Role name → entity id.
    pub participants: BTreeMap<String, String>,
    /// Step classes in plan order.
    pub steps: Vec<String>,
    /// Inferred rather than stated.
    pub inferred: bool,
    /// The statement that said it.
    pub statement: Option<StatementRef>,
    /// Why it is there and why its players play.
    pub why: Vec<String>,
}

/// A relation said by a statement, waiting for the spatial passes.
#[derive(Clone, Debug, PartialEq)]
pub struct Claim {
    /// Subject entity or mention id.
    pub subject: String,
    /// The object property.
    pub property: String,
    /// Object entity or mention id.
    pub object: String,
    /// Where it was said.
    pub statement: StatementRef,
    /// The spatial predicate of `property` (`None` for another property), read once.
    pub predicate: Option<Predicate>,
    /// For a placement between two entities: 1 when the object is a vessel, 2 when not,
    /// 0 until asked (the containment pass asks it of every claim at every claim it
    /// applies; an entity's class does not change within a step). Not content.
    pub vessel_order: Memo,
}

/// How bad a narrative is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Verdict {
    /// Nothing wrong.
    Plausible,
    /// Possible but not what K lists (a knife in a mug): a lower weight, with the reason.
    Unusual,
    /// Against the ontology (a fridge cannot contain a robot).
    Implausible,
    /// Two statements that cannot both hold.
    Contradictory,
    /// Meaningless (an entity in a spatial relation with itself).
    Absurd,
}

impl Verdict {
    /// Its name in the output.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Plausible => "plausible",
            Verdict::Unusual => "unusual",
            Verdict::Implausible => "implausible",
            Verdict::Contradictory => "contradictory",
            Verdict::Absurd => "absurd",
        }
    }
}

/// A plausibility problem, with the statement to blame.
#[derive(Clone, Debug, PartialEq)]
pub struct Issue {
    /// How bad.
    pub verdict: Verdict,
    /// Why, citing the ontology.
    pub reason: String,
    /// The offending statement.
    pub statement: Option<StatementRef>,
}

/// What the passes did to a graph, in order. Lines are frozen into chunks shared by
/// every graph that refines them: the history of earlier steps (a long narrative's
/// history is not copied into each of the hundreds of graphs of each step), and the
/// step's lines up to each fork ([`Explanation::share`]: the leaves of a long step held
/// thousands of copies of the same lines). The newest lines are the graph's own.
#[derive(Clone, Debug, Default)]
pub struct Explanation {
    earlier: Vec<Arc<[String]>>,
    /// Chunks of `earlier` that are earlier steps' lines.
    steps_before: usize,
    lines: Vec<String>,
}

impl PartialEq for Explanation {
    fn eq(&self, other: &Explanation) -> bool {
        self.frozen_len() == other.frozen_len() && self.iter().eq(other.iter())
    }
}

impl Explanation {
    /// Appends a line.
    pub fn push(&mut self, line: String) {
        self.lines.push(line);
    }

    /// Every line, oldest first.
    pub fn iter(&self) -> impl DoubleEndedIterator<Item = &String> {
        self.earlier
            .iter()
            .flat_map(|c| c.iter())
            .chain(&self.lines)
    }

    /// The newest line.
    pub fn last(&self) -> Option<&String> {
        self.iter().next_back()
    }

    /// Lines in all.
    pub fn len(&self) -> usize {
        self.earlier.iter().map(|c| c.len()).sum::<usize>() + self.lines.len()
    }

    /// No line yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The lines since the last [`Explanation::freeze`]: a step's own lines, since each
    /// step freezes the history it refines.
    pub fn unfrozen(&self) -> impl Iterator<Item = &String> {
        self.earlier[self.steps_before..]
            .iter()
            .flat_map(|c| c.iter())
            .chain(&self.lines)
    }

    /// Lines of the frozen history (those of earlier steps).
    pub fn frozen_len(&self) -> usize {
        self.earlier[..self.steps_before]
            .iter()
            .map(|c| c.len())
            .sum()
    }

    /// Makes the lines so far shared history, the end of a step: clones of the graph
    /// from now on share them, and [`Explanation::unfrozen`] starts after them.
    pub fn freeze(&mut self) {
        self.share();
        self.steps_before = self.earlier.len();
    }

    /// Makes the lines so far shared by the clones made from now on (before a fork),
    /// still the step's own.
    pub fn share(&mut self) {
        if !self.lines.is_empty() {
            self.earlier.push(std::mem::take(&mut self.lines).into());
        }
    }
}

impl Extend<String> for Explanation {
    fn extend<I: IntoIterator<Item = String>>(&mut self, lines: I) {
        self.lines.extend(lines);
    }
}

impl<'a> IntoIterator for &'a Explanation {
    type Item = &'a String;
    type IntoIter = Box<dyn DoubleEndedIterator<Item = &'a String> + 'a>;
    fn into_iter(self) -> Self::IntoIter {
        Box::new(self.iter())
    }
}

impl std::ops::Index<usize> for Explanation {
    type Output = String;
    fn index(&self, i: usize) -> &String {
        self.iter().nth(i).expect("explanation line in range")
    }
}
