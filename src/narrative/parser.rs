//! The ACDL grammar of the paper (section III.C), extended with predicate adjectives,
//! multi-word nouns and prepositions, and definitions:
//!
//! ```text
//! context    := (statement delimiter)*          delimiter := "." | "," | "and"
//! statement  := np verb np | np "is" adjective ("and" adjective)* | np "is" np
//! verb       := "is" preposition | event-verb
//! np         := [determiner] (adjective | NUMBER mass-unit)* noun
//! ```
//!
//! Parsing never aborts: a statement with an error is skipped up to the next delimiter
//! and reported; the rest still parses.

use super::lexer::{Span, Token, TokenKind, line_column, tokenize};
use super::syntax::{Attribute, Diagnostic, NounPhrase, Predicate, Statement};
use super::vocabulary::{Vocabulary, WordClass};

const ADJECTIVES: [WordClass; 5] = [
    WordClass::Color,
    WordClass::Material,
    WordClass::Size,
    WordClass::Shape,
    WordClass::Tightness,
];

struct Cursor<'a> {
    text: &'a str,
    tokens: &'a [Token],
    pos: usize,
    vocabulary: &'a Vocabulary,
}

// Boxed: a diagnostic is large and the happy path should not carry it.
type Parse<T> = Result<T, Box<Diagnostic>>;

impl<'a> Cursor<'a> {
    fn words_here(&self) -> Vec<&'a str> {
        self.tokens[self.pos..]
            .iter()
            .map_while(|t| {
                if let TokenKind::Word(w) = &t.kind {
                    Some(w.as_str())
                } else {
                    None
                }
            })
            .collect()
    }

    fn at_end(&self) -> bool {
        self.pos >= self.tokens.len()
    }

    /// The longest lexeme of `class` here: (lexeme words, iri, length in tokens).
    fn lexeme(&self, class: WordClass) -> Option<(String, Option<String>, usize, Option<f64>)> {
        let words = self.words_here();
        self.vocabulary.matches(&words, class).map(|l| {
            (
                l.words.join(" "),
                l.iri.clone(),
                l.words.len(),
                l.kg_per_unit,
            )
        })
    }

    fn span_of(&self, from: usize, to: usize) -> Span {
        let start = self
            .tokens
            .get(from)
            .map(|t| t.span.start)
            .unwrap_or(self.text.len());
        let end = if to > from {
            self.tokens[to - 1].span.end
        } else {
            start
        };
        start..end
    }

    fn error(&self, message: String, expected: &[&str]) -> Box<Diagnostic> {
        let (span, found) = match self.tokens.get(self.pos) {
            Some(t) => (t.span.clone(), Some(&t.kind)),
            // The end of the statement is just after its last word (not past a newline
            // the caller may have appended).
            None => {
                let end = self.tokens.last().map_or(0, |t| t.span.end);
                (end..end, None)
            }
        };
        let suggestions = match found {
            Some(TokenKind::Word(w)) if !self.vocabulary.knows(w) => self.vocabulary.closest(w),
            _ => Vec::new(),
        };
        let (line, column) = line_column(self.text, span.start);
        let lo = self.text[..span.start]
            .char_indices()
            .rev()
            .nth(20)
            .map(|(i, _)| i)
            .unwrap_or(0);
        let hi = self.text[span.end..]
            .char_indices()
            .nth(20)
            .map(|(i, _)| span.end + i)
            .unwrap_or(self.text.len());
        Box::new(Diagnostic {
            line,
            column,
            span,
            message,
            expected: expected.iter().map(|s| s.to_string()).collect(),
            suggestions,
            context: self.text[lo..hi].replace('\n', " ").trim().to_string(),
        })
    }

    fn found(&self) -> String {
        match self.tokens.get(self.pos).map(|t| &t.kind) {
            None => "the end of the statement".into(),
            Some(TokenKind::Word(w)) if !self.vocabulary.knows(w) => {
                format!("the unknown word '{w}'")
            }
            Some(TokenKind::Word(w)) => format!("'{w}'"),
            Some(TokenKind::Number(n)) => format!("the number {n}"),
            Some(TokenKind::Unknown(c)) => format!("the character '{c}'"),
            Some(TokenKind::FullStop) => "'.'".into(),
            Some(TokenKind::Comma) => "','".into(),
        }
    }

    fn adjective(&self) -> Option<(WordClass, String, Option<String>, usize)> {
        ADJECTIVES
            .iter()
            .filter_map(|&c| self.lexeme(c).map(|(w, iri, n, _)| (c, w, iri, n)))
            .max_by_key(|a| a.3)
    }

    /// Whether the words after `skip` tokens can continue a noun phrase.
    fn continues_noun_phrase(&self, skip: usize) -> bool {
        let probe = Cursor {
            pos: self.pos + skip,
            ..*self
        };
        probe.lexeme(WordClass::Noun).is_some() || probe.adjective().is_some()
    }

    /// "A pitcher is ...": an unknown word after "a"/"an" and before "is" names a new class.
    fn new_noun_here(&self, determiner: &Option<String>) -> Option<String> {
        let indefinite = matches!(determiner.as_deref(), Some("a") | Some("an"));
        let next = Cursor {
            pos: self.pos + 1,
            ..*self
        };
        match self.tokens.get(self.pos).map(|t| &t.kind) {
            Some(TokenKind::Word(w))
                if indefinite
                    && !self.vocabulary.knows(w)
                    && next.lexeme(WordClass::Copula).is_some() =>
            {
                Some(w.clone())
            }
            _ => None,
        }
    }

    /// A mass ("200 g") where a number stands, as an attribute; None where none does.
    fn mass(&mut self) -> Parse<Option<Attribute>> {
        let Some(TokenKind::Number(value)) = self.tokens.get(self.pos).map(|t| t.kind.clone())
        else {
            return Ok(None);
        };
        let at = self.pos;
        self.pos += 1;
        let Some((unit, _, n, Some(kg))) = self.lexeme(WordClass::MassUnit) else {
            return Err(self.error(
                format!(
                    "A number must be followed by a mass unit, not {}.",
                    self.found()
                ),
                &["g", "kg"],
            ));
        };
        self.pos += n;
        Ok(Some(Attribute {
            class: WordClass::MassUnit,
            text: format!("{value} {unit}"),
            iri: None,
            mass_kg: Some(value * kg),
            span: self.span_of(at, self.pos),
        }))
    }

    fn noun_phrase(&mut self) -> Parse<NounPhrase> {
        let start = self.pos;
        let determiner = self.lexeme(WordClass::Determiner).map(|(w, _, n, _)| {
            self.pos += n;
            w
        });
        let mut attributes = Vec::new();
        loop {
            if let Some(mass) = self.mass()? {
                attributes.push(mass);
                continue;
            }
            let noun = self.lexeme(WordClass::Noun);
            let adjective = self.adjective();
            match (noun, adjective) {
                (Some((w, iri, n, _)), adj)
                    if adj.as_ref().is_none_or(|a| {
                        n > a.3 || (n == a.3 && !self.continues_noun_phrase(n))
                    }) =>
                {
                    self.pos += n;
                    let span = self.span_of(start, self.pos);
                    return Ok(NounPhrase {
                        determiner,
                        attributes,
                        noun: w,
                        class_iri: iri.unwrap_or_default(),
                        span,
                    });
                }
                (_, Some((class, w, iri, n))) => {
                    let span = self.span_of(self.pos, self.pos + n);
                    self.pos += n;
                    attributes.push(Attribute {
                        class,
                        text: w,
                        iri,
                        mass_kg: None,
                        span,
                    });
                }
                (None, None) => {
                    let Some(noun) = self.new_noun_here(&determiner) else {
                        return Err(self.error(
                            format!("Expected a noun, found {}.", self.found()),
                            &["a noun (an object, agent or place)", "an adjective"],
                        ));
                    };
                    self.pos += 1;
                    let span = self.span_of(start, self.pos);
                    return Ok(NounPhrase {
                        determiner,
                        attributes,
                        noun,
                        class_iri: String::new(),
                        span,
                    });
                }
                _ => unreachable!("a noun alone is taken by the first arm"),
            }
        }
    }

    fn predicate_adjectives(&mut self) -> Parse<Vec<Attribute>> {
        let mut list = Vec::new();
        loop {
            let Some((class, w, iri, n)) = self.adjective() else {
                return Err(self.error(
                    format!("Expected an adjective after 'and', found {}.", self.found()),
                    &["an adjective"],
                ));
            };
            let span = self.span_of(self.pos, self.pos + n);
            self.pos += n;
            list.push(Attribute {
                class,
                text: w,
                iri,
                mass_kg: None,
                span,
            });
            // "and" continues the list only when an adjective follows; otherwise it ends the statement.
            let and = self.lexeme(WordClass::Conjunction);
            let next = Cursor {
                pos: self.pos + 1,
                ..*self
            };
            if and.is_some() && next.adjective().is_some() && next.lexeme(WordClass::Noun).is_none()
            {
                self.pos += 1;
            } else {
                return Ok(list);
            }
        }
    }

    fn statement(&mut self) -> Parse<Statement> {
        let start = self.pos;
        let subject = self.noun_phrase()?;
        let predicate = if let Some((_, _, n, _)) = self.lexeme(WordClass::Copula) {
            self.pos += n;
            if let Some((prep, iri, n, _)) = self.lexeme(WordClass::Preposition) {
                self.pos += n;
                Predicate::Relation {
                    preposition: prep,
                    property_iri: iri.unwrap_or_default(),
                    object: self.noun_phrase()?,
                }
            } else if self.adjective().is_some() && !self.continues_noun_phrase_after_adjectives() {
                Predicate::Attributes(self.predicate_adjectives()?)
            } else if self.lexeme(WordClass::Determiner).is_some()
                || self.lexeme(WordClass::Noun).is_some()
                || self.adjective().is_some()
            {
                Predicate::Definition(self.noun_phrase()?)
            } else {
                return Err(self.error(
                    format!(
                        "Expected a preposition or an adjective after 'is', found {}.",
                        self.found()
                    ),
                    &[
                        "a preposition such as 'in', 'on', 'left to'",
                        "an adjective",
                    ],
                ));
            }
        } else if let Some((verb, iri, n, _)) = self.lexeme(WordClass::EventVerb) {
            self.pos += n;
            Predicate::Event {
                verb,
                event_iri: iri.unwrap_or_default(),
                object: self.noun_phrase()?,
            }
        } else {
            return Err(self.error(
                format!(
                    "Expected a verb after '{}', found {}.",
                    subject.noun,
                    self.found()
                ),
                &["'is'", "an event verb such as 'observes'"],
            ));
        };
        if subject.class_iri.is_empty() && !matches!(predicate, Predicate::Definition(_)) {
            let at = Cursor {
                pos: start + usize::from(subject.determiner.is_some()),
                ..*self
            };
            let n = &subject.noun;
            return Err(at.error(format!("The unknown word '{n}' can only be introduced by a definition (\"A {n} is a ...\")."), &["a known noun"]));
        }
        let span = self.span_of(start, self.pos);
        Ok(Statement {
            subject,
            predicate,
            text: self.text[span.clone()].to_string(),
            span,
        })
    }

    /// "The bowl is red plastic." is attributes; "A beaker is a glassy container." is not.
    fn continues_noun_phrase_after_adjectives(&self) -> bool {
        let mut probe = Cursor { ..*self };
        while let Some((_, _, _, n)) = probe.adjective() {
            if probe
                .lexeme(WordClass::Noun)
                .is_some_and(|(_, _, m, _)| m >= n)
            {
                break;
            }
            probe.pos += n;
        }
        probe.lexeme(WordClass::Noun).is_some()
    }

    fn skip_to_delimiter(&mut self) {
        while let Some(t) = self.tokens.get(self.pos) {
            if matches!(t.kind, TokenKind::FullStop | TokenKind::Comma) {
                return;
            }
            self.pos += 1;
        }
    }
}

/// Parses a whole narrative: statements and diagnostics (never panics).
pub fn parse_narrative(text: &str, vocabulary: &Vocabulary) -> (Vec<Statement>, Vec<Diagnostic>) {
    let tokens = tokenize(text);
    let mut c = Cursor {
        text,
        tokens: &tokens,
        pos: 0,
        vocabulary,
    };
    let mut statements = Vec::new();
    let mut diagnostics: Vec<Diagnostic> = Vec::new();
    while !c.at_end() {
        if let Some(TokenKind::Unknown(ch)) = c.tokens.get(c.pos).map(|t| &t.kind) {
            diagnostics.push(*c.error(
                format!("The character '{ch}' is not part of ACDL."),
                &["a word", "'.'", "','"],
            ));
            c.pos += 1;
            continue;
        }
        if matches!(c.tokens[c.pos].kind, TokenKind::FullStop | TokenKind::Comma) {
            c.pos += 1;
            continue;
        }
        match c.statement() {
            Ok(s) => {
                statements.push(s);
                match c.tokens.get(c.pos).map(|t| &t.kind) {
                    None | Some(TokenKind::FullStop) | Some(TokenKind::Comma) => {}
                    Some(_) if c.lexeme(WordClass::Conjunction).is_some() => c.pos += 1,
                    Some(_) => {
                        diagnostics.push(*c.error(
                            format!("Expected the end of the statement, found {}.", c.found()),
                            &["'.'", "','", "'and'"],
                        ));
                        c.skip_to_delimiter();
                    }
                }
            }
            Err(d) => {
                diagnostics.push(*d);
                c.skip_to_delimiter();
            }
        }
    }
    (statements, diagnostics)
}
