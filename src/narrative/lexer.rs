//! ACDL tokens with byte spans. Words are lower-cased for matching; the text keeps its case.

/// A byte range of the narrative text.
pub type Span = std::ops::Range<usize>;

/// What a token is.
#[derive(Clone, Debug, PartialEq)]
pub enum TokenKind {
    /// A word of letters (lower-cased), apostrophes and hyphens allowed inside.
    Word(String),
    /// A decimal number.
    Number(f64),
    /// `.`: ends a statement.
    FullStop,
    /// `,`: ends a statement.
    Comma,
    /// Anything else: reported, then skipped.
    Unknown(char),
}

/// A token and where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Token {
    /// Kind and value.
    pub kind: TokenKind,
    /// Bytes of the text it covers.
    pub span: Span,
}

/// Splits `text` into tokens; never fails (unknown characters become `Unknown`).
pub fn tokenize(text: &str) -> Vec<Token> {
    let mut out = Vec::new();
    let mut chars = text.char_indices().peekable();
    while let Some(&(start, c)) = chars.peek() {
        if c.is_whitespace() {
            chars.next();
        } else if c.is_alphabetic() {
            let mut end = start;
            while let Some(&(i, d)) = chars.peek() {
                if d.is_alphabetic() || ((d == '\'' || d == '-') && end > start) {
                    end = i + d.len_utf8();
                    chars.next();
                } else {
                    break;
                }
            }
            out.push(Token {
                kind: TokenKind::Word(text[start..end].to_lowercase()),
                span: start..end,
            });
        } else if c.is_ascii_digit() {
            let mut end = start;
            while let Some(&(i, d)) = chars.peek() {
                let after_point =
                    d == '.' && text[i + 1..].starts_with(|n: char| n.is_ascii_digit());
                if d.is_ascii_digit() || after_point {
                    end = i + 1;
                    chars.next();
                } else {
                    break;
                }
            }
            let value = text[start..end].parse().unwrap_or(0.0);
            out.push(Token {
                kind: TokenKind::Number(value),
                span: start..end,
            });
        } else {
            chars.next();
            let kind = match c {
                '.' => TokenKind::FullStop,
                ',' => TokenKind::Comma,
                other => TokenKind::Unknown(other),
            };
            out.push(Token {
                kind,
                span: start..start + c.len_utf8(),
            });
        }
    }
    out
}

/// 1-based line and column (in characters) of byte `offset`.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rsplit('\n')
        .next()
        .map(|l| l.chars().count())
        .unwrap_or(0)
        + 1;
    (line, column)
}
