//! LSP positions (0-based line, UTF-16 column) and byte offsets.

use crate::source::{Source, Span};
use lsp_types as lsp;

pub fn offset_to_position(source: &Source, offset: usize) -> lsp::Position {
    let (line, _) = source.line_col(offset);
    let start = source.line_start(line);
    let offset = offset.clamp(start, source.text.len());
    let mut end = offset;
    while !source.text.is_char_boundary(end) {
        end -= 1;
    }
    let col: usize = source.text[start..end].chars().map(char::len_utf16).sum();
    lsp::Position::new((line - 1) as u32, col as u32)
}

/// The byte offset of a position, clamped to its line (and the text).
pub fn position_to_offset(source: &Source, pos: lsp::Position) -> usize {
    let line = pos.line as usize + 1;
    let start = source.line_start(line);
    let text = source.line_text(line);
    let mut units = 0;
    for (i, c) in text.char_indices() {
        if units >= pos.character as usize {
            return start + i;
        }
        units += c.len_utf16();
    }
    start + text.len()
}

pub fn range_of(source: &Source, span: Span) -> lsp::Range {
    lsp::Range::new(
        offset_to_position(source, span.start),
        offset_to_position(source, span.end),
    )
}
