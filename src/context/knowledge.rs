//! The questions the context passes ask K, answered from [`WorldOntology`] and phrased so
//! that the answer can be quoted in an explanation.

use crate::ontology::{Restriction, RestrictionKind, WorldOntology};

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

/// K as the passes query it.
pub struct Knowledge<'a> {
    /// The ontology.
    pub k: &'a WorldOntology,
}

impl<'a> Knowledge<'a> {
    /// Wraps `k`.
    pub fn new(k: &'a WorldOntology) -> Knowledge<'a> {
        Knowledge { k }
    }

    /// `sub ⊑ sup`.
    pub fn is_a(&self, sub: &str, sup: &str) -> bool {
        self.k.is_subclass_of(sub, sup)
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

    /// Annotation `property` (an `np:` local name) of `class` or, failing that, of the
    /// nearest superclass that has one; with the class that carries it.
    pub fn inherited(&self, class: &str, property: &str) -> Option<(String, String)> {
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
        let (v, from) = self.inherited(class, property)?;
        let n: Vec<f64> = v
            .split_whitespace()
            .filter_map(|x| x.parse().ok())
            .collect();
        (n.len() == 3).then(|| ([n[0], n[1], n[2]], from))
    }

    /// A numeric annotation.
    pub fn number(&self, class: &str, property: &str) -> Option<(f64, String)> {
        let (v, from) = self.inherited(class, property)?;
        v.trim().parse().ok().map(|x| (x, from))
    }

    /// Whether the inherited annotation `property` is "true".
    pub fn flag(&self, class: &str, property: &str) -> bool {
        self.inherited(class, property)
            .is_some_and(|(v, _)| v.trim() == "true")
    }

    /// Restrictions of `class` (inherited) on `property` (an IRI).
    pub fn restrictions(&self, class: &str, property: &str) -> Vec<&'a Restriction> {
        self.k
            .restrictions_of(class)
            .into_iter()
            .filter(|r| r.property == property)
            .collect()
    }

    /// Whether `class` has the disposition `disposition` (a SOMA local name).
    pub fn has_disposition(&self, class: &str, disposition: &str) -> bool {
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
        self.k
            .classes()
            .filter(|c| *c != sup && self.is_a(c, sup))
            .filter(|c| !self.k.annotation_values(c, &np("shapeFamily")).is_empty())
            .filter(|c| !self.is_a(c, &np("Furniture")))
            .map(str::to_string)
            .collect()
    }

    /// Every named subclass of `sup` (transitively), without `sup`.
    pub fn subclasses(&self, sup: &str) -> Vec<String> {
        self.k
            .classes()
            .filter(|c| *c != sup && self.is_a(c, sup))
            .map(str::to_string)
            .collect()
    }

    /// An aggregate (a breakfast): a class whose members have ingredients; it is imagined
    /// as its ingredients where it is.
    pub fn is_aggregate(&self, class: &str) -> bool {
        !self.restrictions(class, &np("hasIngredient")).is_empty()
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
