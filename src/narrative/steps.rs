//! A narrative file as time steps (lines that hold only `---` separate them), each
//! parsed with its lines counted in the whole file: what `naivphys parse` prints.

use super::{Diagnostic, Statement, Vocabulary, parse_narrative, states_nothing};

/// Splits a narrative file into time steps at lines that hold only `---`; each with the
/// 0-based line where it starts.
pub fn split_steps(text: &str) -> Vec<(usize, String)> {
    let mut out = vec![(0, String::new())];
    for (i, line) in text.lines().enumerate() {
        if line.trim() == "---" {
            out.push((i + 1, String::new()));
        } else {
            let cur = &mut out.last_mut().expect("one step").1;
            cur.push_str(line);
            cur.push('\n');
        }
    }
    out
}

/// A narrative file parsed step by step.
#[derive(Clone, Debug, Default)]
pub struct ParsedSteps {
    /// Each statement with the time step it was said in (0-based).
    pub statements: Vec<(usize, Statement)>,
    /// Every diagnostic, its line counted in the whole file.
    pub diagnostics: Vec<Diagnostic>,
}

/// Parses `text` step by step as `understand` reads it ([`split_steps`]).
pub fn parse_steps(text: &str, vocabulary: &Vocabulary) -> ParsedSteps {
    let mut out = ParsedSteps {
        statements: Vec::new(),
        diagnostics: states_nothing(text).into_iter().collect(),
    };
    for (t, (line0, step)) in split_steps(text).into_iter().enumerate() {
        let (st, mut d) = parse_narrative(&step, vocabulary);
        for x in &mut d {
            x.line += line0;
        }
        out.statements.extend(st.into_iter().map(|s| (t, s)));
        out.diagnostics.extend(d);
    }
    out
}

impl ParsedSteps {
    /// `{"statements": [...], "errors": [...]}`: each statement's step, text, span,
    /// subject and triples; each error's line, column, message, what was expected,
    /// suggestions and context.
    pub fn to_json(&self) -> serde_json::Value {
        let st: Vec<_> = self
            .statements
            .iter()
            .map(|(t, s)| {
                serde_json::json!({"step": t, "text": s.text, "span": [s.span.start, s.span.end],
                    "subject": {"noun": s.subject.noun, "class": s.subject.class_iri},
                    "triples": s.triples().iter().map(|(a, b, c)| [a, b, c]).collect::<Vec<_>>()})
            })
            .collect();
        let errors: Vec<_> = self
            .diagnostics
            .iter()
            .map(|d| serde_json::json!({"line": d.line, "column": d.column, "message": d.message, "expected": d.expected, "suggestions": d.suggestions, "context": d.context}))
            .collect();
        serde_json::json!({"statements": st, "errors": errors})
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_count_their_lines_in_the_whole_file() {
        let text = "a\nb\n---\nc\n";
        assert_eq!(
            split_steps(text),
            vec![(0, "a\nb\n".to_string()), (3, "c\n".to_string())]
        );
    }
}
