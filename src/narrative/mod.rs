//! N, the narrative: ACDL, the abstract context description language of the paper
//! (section III.C), its vocabulary grounded in the ontology K.

pub mod generate;
pub mod lexer;
pub mod parser;
pub mod steps;
pub mod syntax;
pub mod vocabulary;

pub use parser::parse_narrative;
pub use steps::{ParsedSteps, parse_steps, split_steps};
pub use syntax::{Attribute, Diagnostic, NounPhrase, Predicate, Statement};
pub use vocabulary::{Vocabulary, WordClass};

/// Incremental parsing: statements can be fed one at a time; text after the last
/// delimiter waits for the next feed (or [`NarrativeParser::finish`]).
pub struct NarrativeParser {
    vocabulary: Vocabulary,
    text: String,
    parsed_to: usize,
}

impl NarrativeParser {
    /// A parser over `vocabulary`.
    pub fn new(vocabulary: Vocabulary) -> NarrativeParser {
        NarrativeParser {
            vocabulary,
            text: String::new(),
            parsed_to: 0,
        }
    }

    /// Appends `text`; returns the statements and diagnostics it completed.
    pub fn feed(&mut self, text: &str) -> (Vec<Statement>, Vec<Diagnostic>) {
        self.text.push_str(text);
        let end = self.text[self.parsed_to..]
            .rfind(['.', ','])
            .map(|i| self.parsed_to + i + 1);
        match end {
            Some(end) => self.parse_until(end),
            None => (Vec::new(), Vec::new()),
        }
    }

    /// Parses whatever is left.
    pub fn finish(&mut self) -> (Vec<Statement>, Vec<Diagnostic>) {
        self.parse_until(self.text.len())
    }

    /// Everything fed so far.
    pub fn text(&self) -> &str {
        &self.text
    }

    fn parse_until(&mut self, end: usize) -> (Vec<Statement>, Vec<Diagnostic>) {
        let base = self.parsed_to;
        let (mut statements, mut diagnostics) =
            parse_narrative(&self.text[base..end], &self.vocabulary);
        self.parsed_to = end;
        let shift = |s: &mut std::ops::Range<usize>| *s = s.start + base..s.end + base;
        for st in &mut statements {
            st.shift_spans(base);
        }
        for d in &mut diagnostics {
            shift(&mut d.span);
            (d.line, d.column) = lexer::line_column(&self.text, d.span.start);
        }
        (statements, diagnostics)
    }
}

/// The diagnostic for a narrative that states nothing: empty, blank, or punctuation only
/// (no word at all), so that no command goes on to imagine or perceive an empty world.
pub fn states_nothing(text: &str) -> Option<Diagnostic> {
    if text.chars().any(char::is_alphanumeric) {
        return None;
    }
    Some(Diagnostic {
        line: 1,
        column: 1,
        span: 0..text.len(),
        message: if text.trim().is_empty() {
            "The narrative is empty: there is nothing to understand.".into()
        } else {
            "The narrative holds no word, only punctuation: there is nothing to understand.".into()
        },
        expected: vec!["a statement such as 'The spoon is in the bowl.'".into()],
        suggestions: Vec::new(),
        context: text.chars().take(40).collect(),
    })
}

/// The diagnostics of a narrative as one text, a line each, each led by `source` (the
/// file or `--text`) when given.
pub fn describe(diagnostics: &[Diagnostic], source: Option<&str>) -> String {
    diagnostics
        .iter()
        .map(|d| match source {
            Some(s) => format!("{s}: {d}"),
            None => d.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

use crate::ontology::WorldOntology;
use horned_owl::model::{
    AnnotatedComponent, ArcStr, Build, Class, ClassExpression, Component, ObjectProperty,
    ObjectPropertyExpression, SubClassOf,
};

const NP: &str = "http://www.naivphys.org/ont/naivphys.owl#";

/// The IRI a new class named by `noun` gets: `np:` + the noun in UpperCamelCase.
pub fn new_class_iri(noun: &str) -> String {
    let camel: String = noun
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(|w| {
            let mut c = w.chars();
            c.next()
                .map(|f| f.to_uppercase().chain(c).collect::<String>())
                .unwrap_or_default()
        })
        .collect();
    format!("{NP}{camel}")
}

/// The ontology components a definitional statement ("A beaker is a glassy container.")
/// asserts: the subject class (declared and labelled when new) is a subclass of the
/// object's class and has the object's materials and colours; `None` when the
/// statement is no definition.
pub fn definition_components(statement: &Statement) -> Option<Vec<AnnotatedComponent<ArcStr>>> {
    let Predicate::Definition(object) = &statement.predicate else {
        return None;
    };
    let b = Build::<ArcStr>::new();
    let (class, mut out) = if statement.subject.class_iri.is_empty() {
        let iri = new_class_iri(&statement.subject.noun);
        let def = WorldOntology::class_definition(
            &iri,
            Some(&statement.subject.noun),
            Some(&object.class_iri),
        );
        (iri, def)
    } else {
        let sc = SubClassOf {
            sub: ClassExpression::Class(Class(b.iri(statement.subject.class_iri.as_str()))),
            sup: ClassExpression::Class(Class(b.iri(object.class_iri.as_str()))),
        };
        (
            statement.subject.class_iri.clone(),
            vec![Component::SubClassOf(sc).into()],
        )
    };
    for a in &object.attributes {
        let property = match a.class {
            WordClass::Material => "hasMaterial",
            WordClass::Color => "hasColor",
            _ => continue,
        };
        let Some(iri) = &a.iri else { continue };
        let restriction = ClassExpression::ObjectSomeValuesFrom {
            ope: ObjectPropertyExpression::ObjectProperty(ObjectProperty(
                b.iri(format!("{NP}{property}")),
            )),
            bce: Box::new(ClassExpression::Class(Class(b.iri(iri.as_str())))),
        };
        out.push(
            Component::SubClassOf(SubClassOf {
                sub: ClassExpression::Class(Class(b.iri(class.as_str()))),
                sup: restriction,
            })
            .into(),
        );
    }
    Some(out)
}
