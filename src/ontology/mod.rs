//! K, the world ontology: OWL 2 read with horned-owl, indexed for the questions context
//! understanding asks (is-a closure, restrictions inherited through the taxonomy,
//! disjointness, labels and numeric annotations).
//!
//! K is dynamic: components can be added and retracted at run time (the indexes follow)
//! and the whole can be saved as one OWL functional-syntax document and read again.

pub mod load;

use horned_owl::model::{
    AnnotatedComponent, Annotation, AnnotationAssertion, AnnotationProperty, AnnotationSubject,
    AnnotationValue, ArcStr, Build, Class, ClassExpression, Component, DeclareClass, Literal,
    ObjectPropertyExpression, OntologyID, SubClassOf,
};
use load::{OntologyDocument, OntologyError, read_import_closure};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// `rdfs:label`.
pub const RDFS_LABEL: &str = "http://www.w3.org/2000/01/rdf-schema#label";
/// `skos:altLabel`.
pub const SKOS_ALT_LABEL: &str = "http://www.w3.org/2004/02/skos/core#altLabel";

/// What a class restriction says about its property.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RestrictionKind {
    /// `ObjectSomeValuesFrom`: at least one filler.
    Some,
    /// `ObjectAllValuesFrom`: only fillers.
    All,
    /// `ObjectMinCardinality`.
    Min(u32),
    /// `ObjectMaxCardinality`.
    Max(u32),
    /// `ObjectExactCardinality`.
    Exact(u32),
    /// `ObjectHasValue`: the filler is an individual.
    HasValue,
}

/// A restriction `class ⊑ kind property . fillers` (fillers: a union of named classes).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Restriction {
    /// The restricted class.
    pub class: String,
    /// The object property (`inverse(...)` for inverse properties).
    pub property: String,
    /// Quantifier or cardinality.
    pub kind: RestrictionKind,
    /// Named classes (or the individual for `HasValue`) the restriction ranges over;
    /// `not(C)` for a complement.
    pub fillers: Vec<String>,
    /// Annotations on the axiom: (property IRI, value), such as a probability.
    pub annotations: Vec<(String, String)>,
}

/// Why the ontology could not be written.
#[derive(Debug, thiserror::Error)]
pub enum SaveError {
    /// horned-owl's writer refused the axioms or the prefixes.
    #[error("cannot write the ontology as functional syntax: {0}")]
    Syntax(String),
    /// The file could not be written.
    #[error(transparent)]
    File(#[from] crate::io::FileError),
}

/// The world ontology K as context understanding queries it.
#[derive(Clone, Debug, Default)]
pub struct WorldOntology {
    /// The documents it was read from: (path, ontology IRI).
    pub documents: Vec<(PathBuf, Option<String>)>,
    /// Every component of every document, plus run-time changes: the source of the indexes.
    components: Vec<AnnotatedComponent<ArcStr>>,
    classes: BTreeSet<String>,
    /// The first class (in IRI order) of each local name: `class_named` is asked for
    /// every default of every entity, and a scan of every class was a twentieth of a
    /// long narrative.
    classes_by_name: BTreeMap<String, String>,
    object_properties: BTreeSet<String>,
    domains: BTreeMap<String, BTreeSet<String>>,
    ranges: BTreeMap<String, BTreeSet<String>>,
    individual_types: BTreeMap<String, BTreeSet<String>>,
    direct_supers: BTreeMap<String, BTreeSet<String>>,
    /// Every class's superclasses (transitive), built with the other indexes: context
    /// understanding asks for them for every claim of every graph.
    super_closure: BTreeMap<String, BTreeSet<String>>,
    restrictions: Vec<Restriction>,
    /// Indexes into `restrictions` by restricted class, in order.
    restrictions_by_class: BTreeMap<String, Vec<usize>>,
    disjoint: Vec<BTreeSet<String>>,
    annotations: BTreeMap<String, Vec<(String, String)>>,
}

fn annotation_text(v: &AnnotationValue<ArcStr>) -> String {
    match v {
        AnnotationValue::Literal(l) => l.literal().clone(),
        AnnotationValue::IRI(i) => i.to_string(),
        AnnotationValue::AnonymousIndividual(i) => i.to_string(),
    }
}

fn property_name(ope: &ObjectPropertyExpression<ArcStr>) -> String {
    match ope {
        ObjectPropertyExpression::ObjectProperty(p) => p.0.to_string(),
        ObjectPropertyExpression::InverseObjectProperty(p) => format!("inverse({})", &*p.0),
    }
}

/// Named classes of a filler: a class, or a union of classes.
fn fillers(ce: &ClassExpression<ArcStr>) -> Vec<String> {
    match ce {
        ClassExpression::Class(c) => vec![c.0.to_string()],
        ClassExpression::ObjectUnionOf(v) => v.iter().flat_map(fillers).collect(),
        ClassExpression::ObjectComplementOf(c) => fillers(c)
            .into_iter()
            .map(|f| format!("not({f})"))
            .collect(),
        _ => Vec::new(),
    }
}

/// The project's K as it was when the binary was built: `naivphys.ofn` and the modules
/// it imports, so that the tool works from any folder.
const EMBEDDED: [(&str, &str); 4] = [
    ("naivphys.ofn", include_str!("../../ontology/naivphys.ofn")),
    (
        "naivphys-core.ofn",
        include_str!("../../ontology/naivphys-core.ofn"),
    ),
    (
        "naivphys-kitchen.ofn",
        include_str!("../../ontology/naivphys-kitchen.ofn"),
    ),
    (
        "naivphys-lab.ofn",
        include_str!("../../ontology/naivphys-lab.ofn"),
    ),
];

impl WorldOntology {
    /// The project's K built into the binary (its four documents, named
    /// `<built-in>/naivphys.ofn` and so on).
    pub fn embedded() -> Result<WorldOntology, OntologyError> {
        let build = Build::new();
        let docs = EMBEDDED
            .iter()
            .map(|(name, text)| {
                load::read_document_text(&Path::new("<built-in>").join(name), text, &build)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self::from_documents(&docs))
    }

    /// K from `path` when given, else the default: `ontology/naivphys.ofn` under the working
    /// directory (a checkout, where K may have been edited) when it exists, else the K
    /// built into the binary.
    pub fn load_or_default(path: Option<&Path>) -> Result<WorldOntology, OntologyError> {
        match path {
            Some(p) => Self::load(p, &[]),
            None => {
                let local = Path::new("ontology").join("naivphys.ofn");
                if local.is_file() {
                    Self::load(&local, &[])
                } else {
                    Self::embedded()
                }
            }
        }
    }

    /// Reads `path` and its import closure (catalog beside each file, then `search_path`).
    pub fn load(path: &Path, search_path: &[PathBuf]) -> Result<WorldOntology, OntologyError> {
        let build = Build::new();
        Ok(Self::from_documents(&read_import_closure(
            path,
            search_path,
            &build,
        )?))
    }

    /// Indexes already-read documents.
    pub fn from_documents(docs: &[OntologyDocument]) -> WorldOntology {
        let mut k = WorldOntology::default();
        for doc in docs {
            k.documents.push((doc.path.clone(), doc.iri.clone()));
            k.components.extend(doc.ontology.iter().cloned());
        }
        // horned-owl's sets iterate in hash order; every answer (and every explanation
        // quoting K) must not depend on it.
        k.components.sort();
        k.components.dedup();
        k.reindex();
        k
    }

    fn reindex(&mut self) {
        let components = std::mem::take(&mut self.components);
        let documents = std::mem::take(&mut self.documents);
        *self = WorldOntology {
            documents,
            ..Default::default()
        };
        for ac in &components {
            let notes: Vec<(String, String)> = ac
                .ann
                .iter()
                .map(|a| (a.ap.0.to_string(), annotation_text(&a.av)))
                .collect();
            self.add_component(&ac.component, &notes);
        }
        self.components = components;
        self.super_closure = self
            .direct_supers
            .keys()
            .map(|c| (c.clone(), self.walk_superclasses(c)))
            .collect();
        for (i, r) in self.restrictions.iter().enumerate() {
            self.restrictions_by_class
                .entry(r.class.clone())
                .or_default()
                .push(i);
        }
    }

    /// Adds a component (axiom, declaration, annotation) at run time; answers follow.
    /// Returns false when it was already there.
    pub fn add(&mut self, component: AnnotatedComponent<ArcStr>) -> bool {
        if self.components.contains(&component) {
            return false;
        }
        self.components.push(component);
        self.reindex();
        true
    }

    /// Sets the annotation `annotation` of each axiom `class ⊑ ∃property.filler` of
    /// `values` (filler, decimal) to its value (replacing the one it had), then indexes K
    /// once; answers follow. Returns how many of the axioms K has.
    pub fn set_some_values_annotations(
        &mut self,
        (class, property): (&str, &str),
        annotation: &str,
        values: &[(&str, f64)],
    ) -> usize {
        let filler_of = |c: &Component<ArcStr>| match c {
            Component::SubClassOf(SubClassOf {
                sub: ClassExpression::Class(sub),
                sup: ClassExpression::ObjectSomeValuesFrom { ope, bce },
            }) if sub.0.as_ref() == class && property_name(ope) == property => match &**bce {
                ClassExpression::Class(f) => Some(f.0.to_string()),
                _ => None,
            },
            _ => None,
        };
        let b = Build::<ArcStr>::new_arc();
        let mut set = 0;
        for ac in &mut self.components {
            let Some(filler) = filler_of(&ac.component) else {
                continue;
            };
            let Some(&(_, value)) = values.iter().find(|(f, _)| *f == filler) else {
                continue;
            };
            ac.ann.retain(|a| a.ap.0.as_ref() != annotation);
            ac.ann.insert(Annotation {
                ap: AnnotationProperty(b.iri(annotation)),
                av: Literal::Datatype {
                    literal: format!("{value:.4}"),
                    datatype_iri: b.iri("http://www.w3.org/2001/XMLSchema#decimal"),
                }
                .into(),
                ann: Default::default(),
            });
            set += 1;
        }
        if set > 0 {
            self.reindex();
        }
        set
    }

    /// Retracts a component; returns whether it was there.
    pub fn retract(&mut self, component: &AnnotatedComponent<ArcStr>) -> bool {
        let before = self.components.len();
        self.components.retain(|c| c != component);
        let removed = self.components.len() != before;
        if removed {
            self.reindex();
        }
        removed
    }

    /// The components that declare `class` with an `rdfs:label` and a named superclass.
    pub fn class_definition(
        class: &str,
        label: Option<&str>,
        superclass: Option<&str>,
    ) -> Vec<AnnotatedComponent<ArcStr>> {
        let b = Build::<ArcStr>::new();
        let c = || Class(b.iri(class));
        let mut out = vec![AnnotatedComponent::from(Component::DeclareClass(
            DeclareClass(c()),
        ))];
        if let Some(sup) = superclass {
            let sc = SubClassOf {
                sub: ClassExpression::Class(c()),
                sup: ClassExpression::Class(Class(b.iri(sup))),
            };
            out.push(Component::SubClassOf(sc).into());
        }
        if let Some(l) = label {
            out.push(WorldOntology::literal_annotation(class, RDFS_LABEL, l));
        }
        out
    }

    /// The annotation assertion `property(subject, "value")` (a plain literal), as K's
    /// own annotations are written (`np:sizeMinMetres`, `np:defaultMaterial`).
    pub fn literal_annotation(
        subject: &str,
        property: &str,
        value: &str,
    ) -> AnnotatedComponent<ArcStr> {
        let b = Build::<ArcStr>::new();
        let ann = Annotation {
            ap: AnnotationProperty(b.iri(property)),
            av: Literal::Simple {
                literal: value.to_string(),
            }
            .into(),
            ann: Default::default(),
        };
        Component::AnnotationAssertion(AnnotationAssertion {
            subject: AnnotationSubject::IRI(b.iri(subject)),
            ann,
        })
        .into()
    }

    /// All components as one OWL functional-syntax document named `ontology_iri`
    /// (the documents' own ids and imports are left out: their content is inside).
    pub fn to_functional_syntax(&self, ontology_iri: &str) -> Result<String, SaveError> {
        use horned_owl::ontology::component_mapped::ComponentMappedOntology;
        let b = Build::<ArcStr>::new();
        let id = OntologyID {
            iri: Some(b.iri(ontology_iri)),
            viri: None,
        };
        let ont: ComponentMappedOntology<ArcStr, AnnotatedComponent<ArcStr>> =
            std::iter::once(AnnotatedComponent::from(Component::OntologyID(id)))
                .chain(self.axioms().into_iter().cloned())
                .collect();
        let mut prefixes = horned_owl::curie::PrefixMapping::default();
        for (p, iri) in [
            ("np", "http://www.naivphys.org/ont/naivphys.owl#"),
            ("SOMA", "http://www.ease-crc.org/ont/SOMA.owl#"),
            ("rdfs", "http://www.w3.org/2000/01/rdf-schema#"),
            ("skos", "http://www.w3.org/2004/02/skos/core#"),
            ("xsd", "http://www.w3.org/2001/XMLSchema#"),
            ("owl", "http://www.w3.org/2002/07/owl#"),
        ] {
            prefixes
                .add_prefix(p, iri)
                .map_err(|e| SaveError::Syntax(format!("prefix {p}: {e:?}")))?;
        }
        let bytes = horned_owl::io::ofn::writer::write(Vec::new(), &ont, Some(&prefixes))
            .map_err(|e| SaveError::Syntax(e.to_string()))?;
        String::from_utf8(bytes).map_err(|e| SaveError::Syntax(e.to_string()))
    }

    /// Writes [`Self::to_functional_syntax`] to `path` atomically.
    pub fn save(&self, path: &Path, ontology_iri: &str) -> Result<(), SaveError> {
        let text = self.to_functional_syntax(ontology_iri)?;
        Ok(crate::io::write(path, text.as_bytes())?)
    }

    /// The axioms and annotations (ids, imports and document IRIs left out), for comparisons.
    pub fn axioms(&self) -> std::collections::BTreeSet<&AnnotatedComponent<ArcStr>> {
        self.components
            .iter()
            .filter(|c| {
                !matches!(
                    c.component,
                    Component::OntologyID(_) | Component::Import(_) | Component::DocIRI(_)
                )
            })
            .collect()
    }

    fn add_component(&mut self, c: &Component<ArcStr>, notes: &[(String, String)]) {
        match c {
            Component::DeclareClass(d) => {
                let iri = d.0.0.to_string();
                let name = iri
                    .rsplit(['#', '/'])
                    .next()
                    .unwrap_or_default()
                    .to_string();
                let first = self
                    .classes_by_name
                    .entry(name)
                    .or_insert_with(|| iri.clone());
                if iri < *first {
                    *first = iri.clone();
                }
                self.classes.insert(iri);
            }
            Component::DeclareObjectProperty(d) => {
                self.object_properties.insert(d.0.0.to_string());
            }
            Component::ObjectPropertyDomain(d) => {
                self.domains
                    .entry(property_name(&d.ope))
                    .or_default()
                    .extend(fillers(&d.ce));
            }
            Component::ObjectPropertyRange(r) => {
                self.ranges
                    .entry(property_name(&r.ope))
                    .or_default()
                    .extend(fillers(&r.ce));
            }
            Component::ClassAssertion(a) => {
                self.individual_types
                    .entry(a.i.to_string())
                    .or_default()
                    .extend(fillers(&a.ce));
            }
            Component::SubClassOf(s) => {
                if let ClassExpression::Class(sub) = &s.sub {
                    self.add_definition(&sub.0, &s.sup, notes);
                }
            }
            Component::EquivalentClasses(e) => {
                let named: Vec<&str> =
                    e.0.iter()
                        .filter_map(|c| {
                            if let ClassExpression::Class(c) = c {
                                Some(&*c.0)
                            } else {
                                None
                            }
                        })
                        .collect();
                for a in &named {
                    for ce in &e.0 {
                        self.add_definition(a, ce, notes);
                    }
                }
            }
            Component::DisjointClasses(d) => {
                let named: BTreeSet<String> = d.0.iter().flat_map(fillers).collect();
                if named.len() > 1 {
                    self.disjoint.push(named);
                }
            }
            Component::AnnotationAssertion(a) => {
                if let AnnotationSubject::IRI(subject) = &a.subject {
                    let value = annotation_text(&a.ann.av);
                    self.annotations
                        .entry(subject.to_string())
                        .or_default()
                        .push((a.ann.ap.0.to_string(), value));
                }
            }
            _ => {}
        }
    }

    /// Records `class ⊑ ce`, splitting intersections into named supers and restrictions.
    fn add_definition(
        &mut self,
        class: &str,
        ce: &ClassExpression<ArcStr>,
        notes: &[(String, String)],
    ) {
        let mut restrict =
            |kind: RestrictionKind, ope: &ObjectPropertyExpression<ArcStr>, fill: Vec<String>| {
                self.restrictions.push(Restriction {
                    class: class.to_string(),
                    property: property_name(ope),
                    kind,
                    fillers: fill,
                    annotations: notes.to_vec(),
                });
            };
        match ce {
            ClassExpression::Class(c) if &*c.0 != class => {
                self.direct_supers
                    .entry(class.to_string())
                    .or_default()
                    .insert(c.0.to_string());
            }
            ClassExpression::ObjectIntersectionOf(parts) => {
                for p in parts {
                    self.add_definition(class, p, notes);
                }
            }
            ClassExpression::ObjectSomeValuesFrom { ope, bce } => {
                restrict(RestrictionKind::Some, ope, fillers(bce))
            }
            ClassExpression::ObjectAllValuesFrom { ope, bce } => {
                restrict(RestrictionKind::All, ope, fillers(bce))
            }
            ClassExpression::ObjectMinCardinality { n, ope, bce } => {
                restrict(RestrictionKind::Min(*n), ope, fillers(bce))
            }
            ClassExpression::ObjectMaxCardinality { n, ope, bce } => {
                restrict(RestrictionKind::Max(*n), ope, fillers(bce))
            }
            ClassExpression::ObjectExactCardinality { n, ope, bce } => {
                restrict(RestrictionKind::Exact(*n), ope, fillers(bce))
            }
            ClassExpression::ObjectHasValue { ope, i } => {
                restrict(RestrictionKind::HasValue, ope, vec![i.to_string()])
            }
            _ => {}
        }
    }

    /// Number of declared classes.
    pub fn class_count(&self) -> usize {
        self.classes.len()
    }

    /// Every declared class IRI.
    pub fn classes(&self) -> impl Iterator<Item = &str> {
        self.classes.iter().map(String::as_str)
    }

    /// Every declared object property IRI.
    pub fn object_properties(&self) -> impl Iterator<Item = &str> {
        self.object_properties.iter().map(String::as_str)
    }

    /// The IRI of the class whose IRI ends in `#name` or `/name`.
    pub fn class_named(&self, name: &str) -> Option<&str> {
        self.classes_by_name.get(name).map(String::as_str)
    }

    /// All named superclasses of `class`, transitively (equivalences included), not itself.
    pub fn superclasses(&self, class: &str) -> BTreeSet<String> {
        self.super_closure.get(class).cloned().unwrap_or_default()
    }

    fn walk_superclasses(&self, class: &str) -> BTreeSet<String> {
        let mut out = BTreeSet::new();
        let mut stack = vec![class.to_string()];
        while let Some(c) = stack.pop() {
            for s in self.direct_supers.get(&c).into_iter().flatten() {
                if s != class && out.insert(s.clone()) {
                    stack.push(s.clone());
                }
            }
        }
        out
    }

    /// The named classes `class` is asserted (or declared equivalent) to be a subclass of.
    pub fn direct_superclasses(&self, class: &str) -> impl Iterator<Item = &str> {
        self.direct_supers
            .get(class)
            .into_iter()
            .flatten()
            .map(String::as_str)
    }

    /// Whether `sub ⊑ sup` follows from the named-class hierarchy.
    pub fn is_subclass_of(&self, sub: &str, sup: &str) -> bool {
        sub == sup || self.super_closure.get(sub).is_some_and(|s| s.contains(sup))
    }

    /// Restrictions on `class` and, inherited, on its superclasses.
    pub fn restrictions_of(&self, class: &str) -> Vec<&Restriction> {
        let supers = self.super_closure.get(class);
        let mut at: Vec<usize> = std::iter::once(class)
            .chain(supers.into_iter().flatten().map(String::as_str))
            .filter_map(|c| self.restrictions_by_class.get(c))
            .flatten()
            .copied()
            .collect();
        // In K's order, as a scan of all restrictions would give them.
        at.sort_unstable();
        at.dedup();
        at.into_iter().map(|i| &self.restrictions[i]).collect()
    }

    /// Whether the taxonomy makes `a` and `b` disjoint (directly or through superclasses).
    pub fn are_disjoint(&self, a: &str, b: &str) -> bool {
        let sa = |c: &String| c == a || self.is_subclass_of(a, c);
        let sb = |c: &String| c == b || self.is_subclass_of(b, c);
        self.disjoint.iter().any(|set| {
            let ia: Vec<_> = set.iter().filter(|c| sa(c)).collect();
            let ib: Vec<_> = set.iter().filter(|c| sb(c)).collect();
            ia.iter().any(|x| ib.iter().any(|y| x != y))
        })
    }

    /// Values of annotation `property` on `subject`.
    pub fn annotation_values(&self, subject: &str, property: &str) -> Vec<&str> {
        self.annotations
            .get(subject)
            .into_iter()
            .flatten()
            .filter(|(p, _)| p == property)
            .map(|(_, v)| v.as_str())
            .collect()
    }

    /// `rdfs:label` and `skos:altLabel` values of `subject`.
    pub fn labels(&self, subject: &str) -> Vec<&str> {
        let mut l = self.annotation_values(subject, RDFS_LABEL);
        l.extend(self.annotation_values(subject, SKOS_ALT_LABEL));
        l
    }

    /// The number an annotation on a restriction carries, such as `np:probability`.
    pub fn restriction_number(r: &Restriction, property: &str) -> Option<f64> {
        r.annotations
            .iter()
            .find(|(p, _)| p == property)
            .and_then(|(_, v)| v.trim().parse().ok())
    }

    /// Named classes of the domain of `property`.
    pub fn domain_of(&self, property: &str) -> Vec<&str> {
        self.domains
            .get(property)
            .into_iter()
            .flatten()
            .map(String::as_str)
            .collect()
    }

    /// Named classes of the range of `property`.
    pub fn range_of(&self, property: &str) -> Vec<&str> {
        self.ranges
            .get(property)
            .into_iter()
            .flatten()
            .map(String::as_str)
            .collect()
    }

    /// The consistency check: every individual asserted to be in two disjoint classes, as
    /// (individual, class, class, the reason in words).
    pub fn inconsistencies(&self) -> Vec<(String, String, String, String)> {
        let mut out = Vec::new();
        for (ind, types) in &self.individual_types {
            let types: Vec<&String> = types.iter().collect();
            for (i, a) in types.iter().enumerate() {
                for b in &types[i + 1..] {
                    if self.are_disjoint(a, b) {
                        let why = format!(
                            "{ind} is asserted to be both {a} and {b}, which the ontology declares disjoint"
                        );
                        out.push((ind.clone(), a.to_string(), b.to_string(), why));
                    }
                }
            }
        }
        out
    }

    /// Number of annotation assertions (labels, imagination data, fuzzy bounds, ...).
    pub fn annotation_count(&self) -> usize {
        self.annotations.values().map(Vec::len).sum()
    }

    /// Every restriction, in reading order.
    pub fn restrictions(&self) -> &[Restriction] {
        &self.restrictions
    }
}
