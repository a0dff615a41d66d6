//! Where in a TOML file something is: byte spans turned into the line and
//! column every configuration error names.

use std::fmt;
use std::ops::Range;

/// A 1-based line and column in a text file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LineColumn {
    /// Line, counting from 1.
    pub line: usize,
    /// Column in characters, counting from 1.
    pub column: usize,
}

impl LineColumn {
    /// The position of byte `offset` in `text` (clamped to its end).
    pub fn of_offset(text: &str, offset: usize) -> Self {
        let mut offset = offset.min(text.len());
        while !text.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &text[..offset];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        LineColumn {
            line,
            column: before[line_start..].chars().count() + 1,
        }
    }

    /// The start of `span` in `text`.
    pub fn of_span(text: &str, span: &Range<usize>) -> Self {
        Self::of_offset(text, span.start)
    }
}

impl fmt::Display for LineColumn {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

/// The dotted key path (`dynamometer.port`, `protocol[2].settle_s`) of the
/// deepest value in `text` whose span holds `span`, if any.
pub fn key_at(text: &str, span: &Range<usize>) -> Option<String> {
    use toml::de::{DeTable, DeValue};
    fn contains(outer: &Range<usize>, inner: &Range<usize>) -> bool {
        outer.start <= inner.start && inner.end <= outer.end.max(outer.start + 1)
    }
    // Tables' own spans may cover only their headers, so every table is
    // searched; scalars and inline arrays match by their spans.
    fn walk_value(
        value: &toml::Spanned<DeValue>,
        name: String,
        span: &Range<usize>,
    ) -> Option<String> {
        match value.get_ref() {
            DeValue::Table(t) => walk(t, &name, span),
            DeValue::Array(items) => {
                let inner = items
                    .iter()
                    .enumerate()
                    .find_map(|(i, item)| walk_value(item, format!("{name}[{i}]"), span));
                inner.or_else(|| contains(&value.span(), span).then_some(name))
            }
            _ => contains(&value.span(), span).then_some(name),
        }
    }
    fn walk(table: &DeTable, prefix: &str, span: &Range<usize>) -> Option<String> {
        table.iter().find_map(|(key, value)| {
            let name = if prefix.is_empty() {
                key.get_ref().to_string()
            } else {
                format!("{prefix}.{}", key.get_ref())
            };
            walk_value(value, name, span)
        })
    }
    let doc = DeTable::parse(text).ok()?;
    walk(doc.get_ref(), "", span)
}

/// A serde error from `toml` as one line, prefixed with the key it is about
/// when its own text does not say.
pub fn describe_toml_error(text: &str, e: &toml::de::Error) -> (LineColumn, String) {
    let span = e.span().unwrap_or(0..0);
    let message = with_suggestion(&e.message().trim().replace('\n', " "));
    let message = match key_at(text, &span) {
        Some(key) if !message.contains('`') || message.starts_with("invalid") => {
            format!("{key}: {message}")
        }
        _ => message,
    };
    (LineColumn::of_span(text, &span), message)
}

/// Edit distance between two short names (Levenshtein).
fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = (above + 1)
                .min(row[j] + 1)
                .min(diagonal + usize::from(ca != *cb));
            diagonal = above;
        }
    }
    row[b.len()]
}

/// serde's "unknown field `trails`, expected one of `kind`, …" with the
/// nearest valid key named first: "… did you mean `trials`?".
fn with_suggestion(message: &str) -> String {
    let Some(rest) = message.strip_prefix("unknown field `") else {
        return message.to_string();
    };
    let Some((given, expected)) = rest.split_once('`') else {
        return message.to_string();
    };
    let nearest = expected
        .split('`')
        .skip(1)
        .step_by(2)
        .map(|k| (distance(given, k), k))
        .min();
    match nearest {
        // Within a third of the name's length: a slip, not another word.
        Some((d, k)) if d > 0 && d <= given.chars().count().div_ceil(3).max(1) => {
            format!(
                "unknown field `{given}`: did you mean `{k}`? ({})",
                expected.trim_start_matches(", ").trim()
            )
        }
        _ => message.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_misspelled_key_gets_the_nearest_one() {
        let m = with_suggestion("unknown field `trails`, expected one of `kind`, `name`, `trials`");
        assert!(
            m.starts_with("unknown field `trails`: did you mean `trials`?"),
            "{m}"
        );
        let m = with_suggestion("unknown field `colour`, expected one of `name`, `seed`");
        assert_eq!(m, "unknown field `colour`, expected one of `name`, `seed`");
    }

    #[test]
    fn finds_the_key_of_a_value() {
        let text = "name = \"x\"\n[dynamometer]\nport = 3\n[[protocol]]\nkind = \"a\"\n[[protocol]]\nsettle_s = \"slow\"\n";
        let at = |needle: &str| {
            let i = text.find(needle).unwrap();
            key_at(text, &(i..i + needle.len()))
        };
        assert_eq!(at("3").as_deref(), Some("dynamometer.port"));
        assert_eq!(at("\"slow\"").as_deref(), Some("protocol[1].settle_s"));
        assert_eq!(at("\"x\"").as_deref(), Some("name"));
    }

    #[test]
    fn counts_lines_and_characters_from_one() {
        let text = "a = 1\nbé = 2\nc = 3";
        assert_eq!(
            LineColumn::of_offset(text, 0),
            LineColumn { line: 1, column: 1 }
        );
        let c = text.find('c').unwrap();
        assert_eq!(
            LineColumn::of_offset(text, c),
            LineColumn { line: 3, column: 1 }
        );
        let two = text.find('2').unwrap();
        // "bé = " is five characters though six bytes.
        assert_eq!(
            LineColumn::of_offset(text, two),
            LineColumn { line: 2, column: 6 }
        );
        assert_eq!(LineColumn::of_offset(text, 10_000).line, 3);
    }
}
