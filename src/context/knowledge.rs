//! The questions the context passes ask K, answered from [`WorldOntology`] and phrased so
//! that the answer can be quoted in an explanation.

use super::elements::Entity;
use super::hashing::{FastHash, text_key};
use crate::ontology::{Restriction, RestrictionKind, WorldOntology};
use std::cell::RefCell;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

/// `np:` namespace.
pub const NP: &str = "http://www.naivphys.org/ont/naivphys.owl#";
/// SOMA namespace.
pub const SOMA: &str = "http://www.ease-crc.org/ont/SOMA.owl#";

/// An `np:` IRI.
pub fn np(name: &str) -> String {
    format!("{NP}{name}")
}

/// A SOMA IRI.
pub fn soma(name: &str) -> String {
    format!("{SOMA}{name}")
}

/// The local name of an IRI (`SOMA:Bowl` → `Bowl`); `not(X)` keeps its wrapper.
pub fn short(iri: &str) -> String {
    if let Some(inner) = iri.strip_prefix("not(").and_then(|r| r.strip_suffix(')')) {
        return format!("¬{}", short(inner));
    }
    iri.rsplit(['#', '/']).next().unwrap_or(iri).to_string()
}

/// An alternative the ontology gives for an uncertain element, with its probability.
#[derive(Clone, Debug, PartialEq)]
pub struct Alternative {
    /// The filler class.
    pub class: String,
    /// Its probability (annotated, or uniform).
    pub probability: f64,
    /// The axiom it comes from, readable.
    pub axiom: String,
}

/// Answers already looked up: (class, property) → answer, under the two texts' 64-bit
/// hashes (two strings hashed once, one probe; two maps keyed by copies of the texts
/// cost more than the answers). The passes ask the same few questions of every entity
/// of every graph at every repetition; K does not change while a `Knowledge` lives, so
/// each is answered once.
type Memo<T> = RefCell<HashMap<(u64, u64), T, FastHash>>;

fn memo_key(class: &str, property: &str) -> (u64, u64) {
    (text_key(class), text_key(property))
}

/// What the passes ask of an entity's class at every scan, answered together: one
/// lookup per entity instead of one per question.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ClassFacts {
    /// Its members have ingredients (a breakfast): imagined as them.
    pub aggregate: bool,
    /// ⊑ np:Fluid.
    pub fluid: bool,
    /// A designed container that holds what is poured in (not furniture, a room or a
    /// fluid).
    pub vessel: bool,
    /// ⊑ np:Room.
    pub room: bool,
    /// np:standsOnFloor (furniture, agents, rooms).
    pub stands_on_floor: bool,
    /// Has a canSupport restriction: things can rest on it.
    pub supports: bool,
    /// K gives a size range (np:sizeMinMetres).
    pub sized: bool,
    /// K gives a mass range (np:massMinKg).
    pub weighed: bool,
    /// Has hasPart or hasIngredient restrictions.
    pub decomposed: bool,
}

impl ClassFacts {
    fn bits(self) -> u16 {
        [
            self.aggregate,
            self.fluid,
            self.vessel,
            self.room,
            self.stands_on_floor,
            self.supports,
            self.sized,
            self.weighed,
            self.decomposed,
        ]
        .iter()
        .enumerate()
        .fold(0, |b, (i, &x)| b | (x as u16) << i)
    }

    fn from_bits(b: u16) -> ClassFacts {
        let x = |i: u32| b >> i & 1 == 1;
        ClassFacts {
            aggregate: x(0),
            fluid: x(1),
            vessel: x(2),
            room: x(3),
            stands_on_floor: x(4),
            supports: x(5),
            sized: x(6),
            weighed: x(7),
            decomposed: x(8),
        }
    }
}

/// K as the passes query it.
pub struct Knowledge<'a> {
    /// The ontology.
    pub k: &'a WorldOntology,
    is_a: Memo<bool>,
    disjoint: Memo<bool>,
    triples: Memo<Option<([f64; 3], String)>>,
    numbers: Memo<Option<(f64, String)>>,
    texts: Memo<String>,
    subclass_lists: Memo<Vec<String>>,
    flags: Memo<bool>,
    dispositions: Memo<bool>,
    class_facts: RefCell<HashMap<String, ClassFacts, FastHash>>,
    generation: u64,
    inherited: Memo<Option<(String, String)>>,
    restrictions: Memo<Vec<&'a Restriction>>,
}

fn remembered<T: Clone>(
    memo: &Memo<T>,
    class: &str,
    property: &str,
    answer: impl FnOnce() -> T,
) -> T {
    let key = memo_key(class, property);
    if let Some(v) = memo.borrow().get(&key) {
        return v.clone();
    }
    let v = answer();
    memo.borrow_mut().insert(key, v.clone());
    v
}

/// Generations of [`Knowledge`]: each instance answers with its own, so an entity's
/// remembered facts ([`Memo`]) are never read back by another (K may have changed).
static GENERATION: AtomicU64 = AtomicU64::new(1);

impl<'a> Knowledge<'a> {
    /// Wraps `k`.
    pub fn new(k: &'a WorldOntology) -> Knowledge<'a> {
        Knowledge {
            k,
            generation: GENERATION.fetch_add(1, Relaxed),
            is_a: RefCell::default(),
            disjoint: RefCell::default(),
            triples: RefCell::default(),
            numbers: RefCell::default(),
            texts: RefCell::default(),
            subclass_lists: RefCell::default(),
            flags: RefCell::default(),
            dispositions: RefCell::default(),
            class_facts: RefCell::default(),
            inherited: RefCell::default(),
            restrictions: RefCell::default(),
        }
    }

    /// The same K answering with the same generation (an entity's remembered facts
    /// stay valid between the two) and memos of its own, for another thread.
    pub fn sibling(&self) -> Knowledge<'a> {
        Knowledge {
            generation: self.generation,
            ..Knowledge::new(self.k)
        }
    }

    /// This instance's generation (never 0): answers remembered with it in graph
    /// elements are its own.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// `sub ⊑ sup`.
    pub fn is_a(&self, sub: &str, sup: &str) -> bool {
        remembered(&self.is_a, sub, sup, || self.k.is_subclass_of(sub, sup))
    }

    /// Whether K says no individual is both an `a` and a `b` (through their classes'
    /// disjointness axioms; coreference asks it for every candidate of every mention).
    pub fn are_disjoint(&self, a: &str, b: &str) -> bool {
        remembered(&self.disjoint, a, b, || self.k.are_disjoint(a, b))
    }

    /// The first label of `iri`, or its local name.
    pub fn label(&self, iri: &str) -> String {
        self.k
            .labels(iri)
            .first()
            .map(|s| s.to_string())
            .unwrap_or_else(|| short(iri))
    }

    /// The class IRI with local name `name` (annotation values name classes so).
    pub fn class_named(&self, name: &str) -> Option<String> {
        self.k.class_named(name.trim()).map(str::to_string)
    }

    /// The class a word names, as a user writes it in a file: a label or alternative
    /// label of one of K's classes (any case; of several, the most specific), else a
    /// class IRI, else a class's local name. When none matches: the labels K has that
    /// lie nearest to it (by edit distance, at most three), for the message.
    pub fn class_of_word(&self, word: &str) -> Result<String, Vec<String>> {
        let word = word.trim();
        let lower = word.to_lowercase();
        let labelled = self
            .k
            .classes()
            .filter(|c| self.k.labels(c).iter().any(|l| l.to_lowercase() == lower))
            .max_by(|a, b| {
                let depth = |c: &str| self.k.superclasses(c).len();
                depth(a).cmp(&depth(b)).then_with(|| b.cmp(a))
            });
        if let Some(c) = labelled {
            return Ok(c.to_string());
        }
        if self.k.classes().any(|c| c == word) {
            return Ok(word.to_string());
        }
        if let Some(c) = self.class_named(word) {
            return Ok(c);
        }
        let mut labels: Vec<(usize, String)> = self
            .k
            .classes()
            .flat_map(|c| self.k.labels(c))
            .map(|l| {
                let d = crate::narrative::vocabulary::edit_distance(&lower, &l.to_lowercase());
                (d, l.to_string())
            })
            .collect();
        labels.sort();
        labels.dedup_by(|a, b| a.1 == b.1);
        Err(labels.into_iter().take(3).map(|(_, l)| l).collect())
    }

    /// Annotation `property` (an `np:` local name) of `class` or, failing that, of the
    /// nearest superclass that has one; with the class that carries it.
    pub fn inherited(&self, class: &str, property: &str) -> Option<(String, String)> {
        remembered(&self.inherited, class, property, || {
            self.inherited_uncached(class, property)
        })
    }

    fn inherited_uncached(&self, class: &str, property: &str) -> Option<(String, String)> {
        let prop = np(property);
        let mut level = vec![class.to_string()];
        let mut seen = std::collections::BTreeSet::new();
        while !level.is_empty() {
            for c in &level {
                if let Some(v) = self.k.annotation_values(c, &prop).first() {
                    return Some((v.to_string(), c.clone()));
                }
            }
            let mut next = Vec::new();
            for c in &level {
                if !seen.insert(c.clone()) {
                    continue;
                }
                for s in self.direct_supers(c) {
                    next.push(s);
                }
            }
            level = next;
        }
        None
    }

    fn direct_supers(&self, class: &str) -> Vec<String> {
        self.k
            .direct_superclasses(class)
            .map(str::to_string)
            .collect()
    }

    /// A numeric triple annotation ("0.10 0.04 0.10").
    pub fn triple(&self, class: &str, property: &str) -> Option<([f64; 3], String)> {
        remembered(&self.triples, class, property, || {
            let (v, from) = self.inherited(class, property)?;
            let n: Vec<f64> = v
                .split_whitespace()
                .filter_map(|x| x.parse().ok())
                .collect();
            (n.len() == 3).then(|| ([n[0], n[1], n[2]], from))
        })
    }

    /// A numeric annotation.
    pub fn number(&self, class: &str, property: &str) -> Option<(f64, String)> {
        remembered(&self.numbers, class, property, || {
            let (v, from) = self.inherited(class, property)?;
            v.trim().parse().ok().map(|x| (x, from))
        })
    }

    /// A text made from what K says of `class` (a reason quoting K's values), made once
    /// per class and `what` (every drawn size of a class gives the same reason, and
    /// formatting it was a twentieth of a long narrative).
    pub fn text_of(&self, class: &str, what: &str, make: impl FnOnce() -> String) -> String {
        remembered(&self.texts, class, what, make)
    }

    /// Whether the inherited annotation `property` is "true".
    pub fn flag(&self, class: &str, property: &str) -> bool {
        remembered(&self.flags, class, property, || {
            self.inherited(class, property)
                .is_some_and(|(v, _)| v.trim() == "true")
        })
    }

    /// Restrictions of `class` (inherited) on `property` (an IRI).
    pub fn restrictions(&self, class: &str, property: &str) -> Vec<&'a Restriction> {
        let key = self.remember_restrictions(class, property);
        self.restrictions.borrow()[&key].clone()
    }

    /// Whether `class` (inherited) has a restriction on `property` (an IRI); as
    /// `!restrictions(..).is_empty()`, without copying them.
    pub fn has_restrictions(&self, class: &str, property: &str) -> bool {
        let key = self.remember_restrictions(class, property);
        !self.restrictions.borrow()[&key].is_empty()
    }

    fn remember_restrictions(&self, class: &str, property: &str) -> (u64, u64) {
        let key = memo_key(class, property);
        if self.restrictions.borrow().contains_key(&key) {
            return key;
        }
        let found: Vec<&'a Restriction> = self
            .k
            .restrictions_of(class)
            .into_iter()
            .filter(|r| r.property == property)
            .collect();
        self.restrictions.borrow_mut().insert(key, found);
        key
    }

    /// The [`ClassFacts`] of `class`.
    pub fn facts(&self, class: &str) -> ClassFacts {
        if let Some(f) = self.class_facts.borrow().get(class) {
            return *f;
        }
        let fluid = self.is_a(class, &np("Fluid"));
        let room = self.is_a(class, &np("Room"));
        let f = ClassFacts {
            aggregate: self.has_restrictions(class, &np("hasIngredient")),
            fluid,
            vessel: self.has_disposition(class, "Containment")
                && !self.is_a(class, &np("Furniture"))
                && !room
                && !fluid,
            room,
            stands_on_floor: self.flag(class, "standsOnFloor"),
            supports: self.has_restrictions(class, &np("canSupport")),
            sized: self.triple(class, "sizeMinMetres").is_some(),
            weighed: self.number(class, "massMinKg").is_some(),
            decomposed: self.has_restrictions(class, &np("hasPart"))
                || self.has_restrictions(class, &np("hasIngredient")),
        };
        self.class_facts.borrow_mut().insert(class.to_string(), f);
        f
    }

    /// The [`ClassFacts`] of entity `e`'s class, remembered in the entity.
    #[inline]
    pub fn entity_facts(&self, e: &Entity) -> ClassFacts {
        let memo = e.facts.0.load(Relaxed);
        if memo >> 16 == self.generation {
            return ClassFacts::from_bits(memo as u16);
        }
        self.entity_facts_asked(e)
    }

    #[cold]
    fn entity_facts_asked(&self, e: &Entity) -> ClassFacts {
        let f = self.facts(&e.class_iri);
        e.facts
            .0
            .store(self.generation << 16 | f.bits() as u64, Relaxed);
        f
    }

    /// Whether `class` has the disposition `disposition` (a SOMA local name).
    pub fn has_disposition(&self, class: &str, disposition: &str) -> bool {
        remembered(&self.dispositions, class, disposition, || {
            self.has_disposition_uncached(class, disposition)
        })
    }

    fn has_disposition_uncached(&self, class: &str, disposition: &str) -> bool {
        let d = soma(disposition);
        self.restrictions(class, &soma("hasDisposition"))
            .iter()
            .any(|r| r.kind == RestrictionKind::Some && r.fillers.iter().any(|f| self.is_a(f, &d)))
    }

    /// Whether `class` belongs to the union of `fillers` (`not(X)` entries are complements).
    pub fn admits(&self, fillers: &[String], class: &str) -> bool {
        if fillers.is_empty() {
            return true;
        }
        fillers.iter().any(|f| match f.strip_prefix("not(") {
            Some(inner) => !self.is_a(class, inner.trim_end_matches(')')),
            None => self.is_a(class, f),
        })
    }

    /// The alternatives of an existential restriction on `property` for `class`: annotated
    /// ones with their probabilities; without annotations, none.
    pub fn probable_fillers(&self, class: &str, property: &str) -> Vec<Alternative> {
        self.restrictions(class, property)
            .into_iter()
            .filter(|r| r.kind == RestrictionKind::Some)
            .filter_map(|r| {
                let p = WorldOntology::restriction_number(r, &np("probability"))?;
                Some(Alternative {
                    class: r.fillers.first()?.clone(),
                    probability: p,
                    axiom: axiom_text(r),
                })
            })
            .collect()
    }

    /// Named classes that have a shape family, are subclasses of `sup` and not `Furniture`:
    /// the imaginable kinds of a general class.
    pub fn imaginable_subclasses(&self, sup: &str) -> Vec<String> {
        remembered(&self.subclass_lists, sup, "imaginable", || {
            let furniture = np("Furniture");
            let shape = np("shapeFamily");
            self.subclasses(sup)
                .into_iter()
                .filter(|c| !self.k.annotation_values(c, &shape).is_empty())
                .filter(|c| !self.is_a(c, &furniture))
                .collect()
        })
    }

    /// Every named subclass of `sup` (transitively), without `sup`. Remembered: the
    /// defaults ask for every material and colour at every open choice, and each ask
    /// walked every class of K.
    pub fn subclasses(&self, sup: &str) -> Vec<String> {
        remembered(&self.subclass_lists, sup, "all", || {
            self.k
                .classes()
                .filter(|c| *c != sup && self.is_a(c, sup))
                .map(str::to_string)
                .collect()
        })
    }

    /// An aggregate (a breakfast): a class whose members have ingredients; it is imagined
    /// as its ingredients where it is.
    pub fn is_aggregate(&self, class: &str) -> bool {
        self.facts(class).aggregate
    }

    /// The role name of an event property (`np:roleName`).
    pub fn role_name(&self, property: &str) -> Option<String> {
        self.k
            .annotation_values(property, &np("roleName"))
            .first()
            .map(|s| s.to_string())
    }
}

/// A restriction as readable DL: `Refrigerator ⊑ ∀canContain.¬Agent`.
pub fn axiom_text(r: &Restriction) -> String {
    let filler = if r.fillers.is_empty() {
        "Thing".to_string()
    } else {
        r.fillers
            .iter()
            .map(|f| short(f))
            .collect::<Vec<_>>()
            .join(" ⊔ ")
    };
    let q = match &r.kind {
        RestrictionKind::Some => "∃".to_string(),
        RestrictionKind::All => "∀".to_string(),
        RestrictionKind::Min(n) => format!("≥{n} "),
        RestrictionKind::Max(n) => format!("≤{n} "),
        RestrictionKind::Exact(n) => format!("={n} "),
        RestrictionKind::HasValue => "∋".to_string(),
    };
    let mut s = format!("{} ⊑ {q}{}.{filler}", short(&r.class), short(&r.property));
    if let Some(p) = WorldOntology::restriction_number(r, &np("probability")) {
        s.push_str(&format!(" (p = {p})"));
    }
    s
}
