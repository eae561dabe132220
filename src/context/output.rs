//! What `naivphys understand` prints: every step as text or as one JSON document, written
//! piece by piece. A long narrative's whole document did not fit in memory, and building
//! it took longer than understanding the narrative, so a few steps at a time are
//! rendered in parallel and handed out in order.

use super::graph::History;
use super::{ContextUnderstanding, Knowledge};
use rayon::prelude::*;

/// How the steps are written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OutputOptions {
    /// One JSON document `{"steps": [...]}` (as `serde_json::to_string_pretty` prints
    /// it) instead of text.
    pub json: bool,
    /// Every step's graphs with their whole explanation; otherwise only the last step's,
    /// and earlier steps give the lines they added ([`History::Step`]).
    pub full_history: bool,
}

/// The explanation history step `t` of `steps` shows under `options`.
fn history_of(options: OutputOptions, t: usize, steps: usize) -> History {
    if options.full_history || t + 1 == steps {
        History::Full
    } else {
        History::Step
    }
}

/// Writes the understanding of every step through `emit`, in order: the pieces
/// concatenated are the whole output (text, or the JSON document).
pub fn write_understanding<E: From<serde_json::Error>>(
    cu: &ContextUnderstanding,
    options: OutputOptions,
    mut emit: impl FnMut(&str) -> Result<(), E>,
) -> Result<(), E> {
    let n = cu.steps.len();
    let root = Knowledge::new(cu.ontology());
    if options.json {
        if n == 0 {
            return emit("{\n  \"steps\": []\n}\n");
        }
        emit("{\n  \"steps\": [\n")?;
    }
    let render = |kb: &Knowledge, t: usize| -> Result<String, serde_json::Error> {
        let s = &cu.steps[t];
        let history = history_of(options, t, n);
        if !options.json {
            return Ok(s.to_text_with(kb, history));
        }
        let v = s.to_json_with(kb, history);
        let pretty = serde_json::to_string_pretty(&v)?;
        // Nested two levels deep in the document, as the whole document would print it.
        let mut out = String::with_capacity(pretty.len() + pretty.len() / 8);
        for (i, line) in pretty.lines().enumerate() {
            if i > 0 {
                out.push('\n');
            }
            out.push_str("    ");
            out.push_str(line);
        }
        out.push_str(if t + 1 < n { ",\n" } else { "\n" });
        Ok(out)
    };
    // Steps rendered at a time: two per core keep the cores busy, and their text stays
    // small beside the graphs. One K per slot of the window (K's memos are not shared
    // between threads), reused window after window.
    let width = (2 * rayon::current_num_threads()).clamp(1, n.max(1));
    let mut kbs: Vec<Knowledge> = (0..width).map(|_| root.sibling()).collect();
    let all: Vec<usize> = (0..n).collect();
    for window in all.chunks(width) {
        let pieces: Vec<Result<String, serde_json::Error>> = window
            .par_iter()
            .zip(kbs.par_iter_mut())
            .map(|(&t, kb)| render(kb, t))
            .collect();
        for p in pieces {
            emit(&p?)?;
        }
    }
    if options.json {
        emit("  ]\n}\n")?;
    }
    Ok(())
}
