//! N, the narrative: ACDL, the abstract context description language of the paper
//! (section III.C), its vocabulary grounded in the ontology K.

pub mod lexer;
pub mod parser;
pub mod syntax;
pub mod vocabulary;

pub use parser::parse_narrative;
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
            shift(&mut st.span);
        }
        for d in &mut diagnostics {
            shift(&mut d.span);
            (d.line, d.column) = lexer::line_column(&self.text, d.span.start);
        }
        (statements, diagnostics)
    }
}
