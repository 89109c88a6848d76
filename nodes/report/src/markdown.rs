//! `report.md`: the report's blocks as CommonMark with GitHub tables.
//!
//! Every block ends in a blank line, so the markdown of consecutive
//! sections is the concatenation of their own.

use std::fmt::Write as _;

use super::document::{Block, Span};

/// The markdown of `blocks`.
pub(super) fn render(blocks: &[Block]) -> String {
    let mut out = String::new();
    for block in blocks {
        push_block(&mut out, block);
    }
    out
}

fn push_block(out: &mut String, block: &Block) {
    match block {
        Block::Heading { level, text } => {
            let _ = writeln!(
                out,
                "{} {}\n",
                "#".repeat(usize::from(*level)),
                escape(text)
            );
        }
        Block::Paragraph(spans) => {
            let _ = writeln!(out, "{}\n", inline(spans));
        }
        Block::List(items) => {
            for item in items {
                let _ = writeln!(out, "- {}", inline(item));
            }
            out.push('\n');
        }
        Block::Table { header, rows } => table(out, header, rows),
        Block::Figure { file, alt } => {
            let alt = escape(alt).replace('[', "\\[").replace(']', "\\]");
            let _ = writeln!(out, "![{alt}]({file})\n");
        }
        Block::Rule => out.push_str("---\n\n"),
    }
}

fn inline(spans: &[Span]) -> String {
    spans
        .iter()
        .map(|span| match span {
            Span::Text(s) => escape(s),
            Span::Strong(s) => format!("**{}**", escape(s)),
            // Code is literal: only a backtick inside needs a longer fence.
            Span::Code(s) if s.contains('`') => format!("`` {s} ``"),
            Span::Code(s) => format!("`{s}`"),
        })
        .collect()
}

/// A table followed by a blank line; a `|` inside a cell is escaped so it
/// does not split the cell.
fn table(out: &mut String, header: &[String], rows: &[Vec<String>]) {
    let row = |cells: &[String]| {
        cells
            .iter()
            .map(|c| escape(c).replace('|', "\\|"))
            .collect::<Vec<_>>()
            .join(" | ")
    };
    let _ = writeln!(out, "| {} |", row(header));
    let _ = writeln!(out, "|{}|", vec!["---"; header.len()].join("|"));
    for cells in rows {
        let _ = writeln!(out, "| {} |", row(cells));
    }
    out.push('\n');
}

/// Plain text with the characters that would start markup escaped. An
/// underscore inside a word (`w_front`) starts no emphasis and stays as it
/// is, so column names read the same as in the CSV files.
pub(super) fn escape(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    for (k, &c) in chars.iter().enumerate() {
        let inside_word = || {
            k > 0
                && chars[k - 1].is_alphanumeric()
                && chars.get(k + 1).is_some_and(|n| n.is_alphanumeric())
        };
        let markup = match c {
            '\\' | '`' | '*' | '<' => true,
            '_' => !inside_word(),
            _ => false,
        };
        if markup {
            out.push('\\');
        }
        out.push(c);
    }
    out
}
