//! What parsing an ACDL narrative produces: statements with their syntactic structure
//! (which later becomes part of the explanation) and diagnostics.

use super::lexer::Span;
use super::vocabulary::WordClass;

/// An adjective or a mass ("200 g") of a noun phrase, or a predicate adjective.
#[derive(Clone, Debug, PartialEq)]
pub struct Attribute {
    /// Its class (colour, material, size, shape, tightness; `MassUnit` for a mass).
    pub class: WordClass,
    /// The words as written (lower case).
    pub text: String,
    /// The ontology class it names.
    pub iri: Option<String>,
    /// Mass in kilograms, for a mass.
    pub mass_kg: Option<f64>,
    /// Where it is.
    pub span: Span,
}

/// `[determinant] adjective* noun`.
#[derive(Clone, Debug, PartialEq)]
pub struct NounPhrase {
    /// "the", "a", "this", ...
    pub determiner: Option<String>,
    /// Adjectives and masses before the noun.
    pub attributes: Vec<Attribute>,
    /// The noun as written (lower case, possibly several words).
    pub noun: String,
    /// The ontology class of the noun.
    pub class_iri: String,
    /// Where it is.
    pub span: Span,
}

/// What the statement says of its subject.
#[derive(Clone, Debug, PartialEq)]
pub enum Predicate {
    /// "is" + preposition + object: a spatial relation.
    Relation {
        /// The preposition as written ("left to").
        preposition: String,
        /// Its object property.
        property_iri: String,
        /// The related object.
        object: NounPhrase,
    },
    /// Event verb + object ("observes the table").
    Event {
        /// The verb as written.
        verb: String,
        /// The event class.
        event_iri: String,
        /// The participant.
        object: NounPhrase,
    },
    /// "is" + adjectives ("is large and glassy").
    Attributes(Vec<Attribute>),
    /// "A beaker is a glassy container.": a definition of the subject's class.
    Definition(NounPhrase),
}

/// One statement: subject, verb, object.
#[derive(Clone, Debug, PartialEq)]
pub struct Statement {
    /// The subject.
    pub subject: NounPhrase,
    /// The predicate and its object.
    pub predicate: Predicate,
    /// Where the statement is.
    pub span: Span,
    /// The statement's text.
    pub text: String,
}

fn shift(span: &mut Span, by: usize) {
    *span = span.start + by..span.end + by;
}

impl NounPhrase {
    fn shift_spans(&mut self, by: usize) {
        shift(&mut self.span, by);
        for a in &mut self.attributes {
            shift(&mut a.span, by);
        }
    }
}

impl Statement {
    /// Moves every span by `by` bytes (for text parsed out of a longer narrative).
    pub fn shift_spans(&mut self, by: usize) {
        shift(&mut self.span, by);
        self.subject.shift_spans(by);
        match &mut self.predicate {
            Predicate::Relation { object, .. }
            | Predicate::Event { object, .. }
            | Predicate::Definition(object) => object.shift_spans(by),
            Predicate::Attributes(list) => list.iter_mut().for_each(|a| shift(&mut a.span, by)),
        }
    }

    /// The statement as (subject, predicate, object) triples, words as written.
    pub fn triples(&self) -> Vec<(String, String, String)> {
        let s = &self.subject.noun;
        let mut out: Vec<(String, String, String)> = Vec::new();
        let attrs = |np: &NounPhrase, out: &mut Vec<(String, String, String)>| {
            for a in &np.attributes {
                out.push((
                    np.noun.clone(),
                    attribute_predicate(a.class).into(),
                    a.text.clone(),
                ));
            }
        };
        attrs(&self.subject, &mut out);
        match &self.predicate {
            Predicate::Relation {
                preposition,
                object,
                ..
            } => {
                out.push((
                    s.clone(),
                    preposition.replace(' ', "_"),
                    object.noun.clone(),
                ));
                attrs(object, &mut out);
            }
            Predicate::Event { verb, object, .. } => {
                out.push((s.clone(), verb.replace(' ', "_"), object.noun.clone()));
                attrs(object, &mut out);
            }
            Predicate::Attributes(list) => {
                for a in list {
                    out.push((
                        s.clone(),
                        attribute_predicate(a.class).into(),
                        a.text.clone(),
                    ));
                }
            }
            Predicate::Definition(object) => {
                out.push((s.clone(), "is_a".into(), object.noun.clone()));
                attrs(object, &mut out);
            }
        }
        out
    }
}

fn attribute_predicate(c: WordClass) -> &'static str {
    match c {
        WordClass::Color => "has_color",
        WordClass::Material => "has_material",
        WordClass::Size => "has_size",
        WordClass::Shape => "has_shape",
        WordClass::Tightness => "has_tightness",
        _ => "has_mass",
    }
}

/// A problem in the narrative, with where it is and what would have fitted.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    /// 1-based line.
    pub line: usize,
    /// 1-based column (characters).
    pub column: usize,
    /// Bytes concerned.
    pub span: Span,
    /// A full sentence.
    pub message: String,
    /// What the grammar expected there.
    pub expected: Vec<String>,
    /// Known words close to an unknown one.
    pub suggestions: Vec<String>,
    /// The text around the problem.
    pub context: String,
}

impl std::fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "line {}, column {}: {}",
            self.line, self.column, self.message
        )?;
        if !self.expected.is_empty() {
            write!(f, " Expected {}.", self.expected.join(" or "))?;
        }
        if !self.suggestions.is_empty() {
            write!(
                f,
                " Did you mean {}?",
                self.suggestions
                    .iter()
                    .map(|s| format!("'{s}'"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )?;
        }
        write!(f, " Here: \"{}\"", self.context)
    }
}
