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

#[cfg(test)]
mod tests {
    use super::*;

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
