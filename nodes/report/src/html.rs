//! `report.html`: the report's blocks as one self-contained page, for
//! readers whose mail or office tools show neither markdown nor linked SVG.
//!
//! The figures are inlined as `<svg>` elements and the style sheet is part
//! of the page, so the file reads offline on its own and prints to PDF from
//! a browser (the print rules keep figures and table rows whole). A content
//! security policy forbids the page to load anything at all, so a reference
//! to an outside resource would fail visibly rather than leak a request.

use std::fmt::Write as _;

use super::ReportFile;
use super::document::{Block, Span};
use crate::ReportError;

/// Nothing may be loaded: no script, font, image or style from anywhere,
/// only the inline style sheet.
pub(super) const CONTENT_SECURITY_POLICY: &str =
    "default-src 'none'; style-src 'unsafe-inline'; img-src data:";

/// Inline SVG in HTML is in the SVG namespace without saying so; dropping
/// the declaration keeps the page free of any address.
const SVG_NAMESPACE: &str = " xmlns=\"http://www.w3.org/2000/svg\"";

const STYLE: &str = r#"
:root { color-scheme: light; }
body { margin: 0; color: #1d2329; background: #fff; line-height: 1.45;
  font-family: system-ui, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif; }
main { max-width: 1160px; margin: 0 auto; padding: 24px 32px 48px; }
h1 { font-size: 1.7rem; border-bottom: 3px solid #0072b2; padding-bottom: .3em; }
h2 { font-size: 1.3rem; margin-top: 2em; border-bottom: 1px solid #d0d7de; padding-bottom: .2em; }
h3 { font-size: 1.08rem; margin-top: 1.6em; }
li { margin: .3em 0; }
code { font-family: ui-monospace, Menlo, Consolas, monospace; font-size: .92em;
  background: #f2f4f7; padding: 0 .25em; border-radius: 3px; }
.table { overflow-x: auto; margin: .8em 0 1.2em; }
table { border-collapse: collapse; font-size: .82rem; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid #d0d7de; padding: .22em .35em; text-align: left; vertical-align: top; }
th { background: #eef2f6; font-weight: 600; }
tbody tr:nth-child(even) { background: #f8fafc; }
th.num, td.num { text-align: right; white-space: nowrap; }
figure { margin: 1em 0 1.6em; }
figure svg { display: block; max-width: 100%; height: auto; }
hr { border: 0; border-top: 1px solid #d0d7de; margin: 2.5em 0 1em; }
@page { size: A4; margin: 14mm 12mm; }
@media print {
  body { font-size: 9.5pt; }
  main { max-width: none; padding: 0; }
  h1, h2, h3 { break-after: avoid; }
  .table { overflow: visible; }
  table { font-size: 6.5pt; }
  th, td { padding: 1px 2px; }
  tr, figure { break-inside: avoid; }
  figure svg { max-height: 125mm; }
}
"#;

/// The page of `blocks`; a figure's SVG is taken from `files`.
pub(super) fn render(blocks: &[Block], files: &[ReportFile]) -> Result<String, ReportError> {
    let title = blocks
        .iter()
        .find_map(|b| match b {
            Block::Heading { level: 1, text } => Some(text.as_str()),
            _ => None,
        })
        .unwrap_or("railopt study report");
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta http-equiv=\"Content-Security-Policy\" content=\"{}\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<main>\n",
        escape(CONTENT_SECURITY_POLICY),
        escape(title)
    );
    for block in blocks {
        push_block(&mut out, block, files)?;
    }
    out.push_str("</main>\n</body>\n</html>\n");
    Ok(out)
}

fn push_block(out: &mut String, block: &Block, files: &[ReportFile]) -> Result<(), ReportError> {
    match block {
        Block::Heading { level, text } => {
            let _ = writeln!(out, "<h{level}>{}</h{level}>", escape(text));
        }
        Block::Paragraph(spans) => {
            let _ = writeln!(out, "<p>{}</p>", inline(spans));
        }
        Block::List(items) => {
            out.push_str("<ul>\n");
            for item in items {
                let _ = writeln!(out, "<li>{}</li>", inline(item));
            }
            out.push_str("</ul>\n");
        }
        Block::Table { header, rows } => table(out, header, rows),
        Block::Figure { file, alt } => {
            let svg = inline_svg(file, files)?;
            let _ = writeln!(
                out,
                "<figure>\n<svg role=\"img\" aria-label=\"{}\"{svg}\n</figure>",
                escape(alt)
            );
        }
        Block::Rule => out.push_str("<hr>\n"),
    }
    Ok(())
}

/// The SVG document of `file` after its opening `<svg`, ready to follow an
/// opening `<svg` with attributes of the page's own.
fn inline_svg(file: &str, files: &[ReportFile]) -> Result<String, ReportError> {
    let fail = |reason: &'static str| ReportError::Inline {
        file: file.to_owned(),
        reason,
    };
    let contents = files
        .iter()
        .find(|f| f.name == file)
        .ok_or_else(|| fail("not among the report's files"))?;
    let text = std::str::from_utf8(&contents.contents).map_err(|_| fail("not UTF-8"))?;
    let rest = text
        .strip_prefix("<svg")
        .ok_or_else(|| fail("does not start with <svg"))?;
    Ok(rest.replacen(SVG_NAMESPACE, "", 1).trim_end().to_owned())
}

fn inline(spans: &[Span]) -> String {
    spans
        .iter()
        .map(|span| match span {
            Span::Text(s) => escape(s),
            Span::Strong(s) => format!("<strong>{}</strong>", escape(s)),
            Span::Code(s) => format!("<code>{}</code>", escape(s)),
        })
        .collect()
}

fn table(out: &mut String, header: &[String], rows: &[Vec<String>]) {
    // A column of figures aligns on the right so its numbers compare; a
    // missing value ("–", "failed", empty) does not make it a text column.
    let is_number = |cell: &str| cell.trim().parse::<f64>().is_ok();
    let is_missing = |cell: &str| matches!(cell.trim(), "" | "–" | "failed");
    let numeric: Vec<bool> = (0..header.len())
        .map(|k| {
            let column: Vec<&str> = rows
                .iter()
                .filter_map(|row| row.get(k))
                .map(String::as_str)
                .collect();
            column.iter().any(|c| is_number(c))
                && column.iter().all(|c| is_number(c) || is_missing(c))
        })
        .collect();
    let class = |k: usize| {
        if numeric.get(k).copied().unwrap_or(false) {
            " class=\"num\""
        } else {
            ""
        }
    };
    out.push_str("<div class=\"table\"><table>\n<thead><tr>");
    for (k, cell) in header.iter().enumerate() {
        let _ = write!(out, "<th{}>{}</th>", class(k), escape(cell));
    }
    out.push_str("</tr></thead>\n<tbody>\n");
    for row in rows {
        out.push_str("<tr>");
        for (k, cell) in row.iter().enumerate() {
            let _ = write!(out, "<td{}>{}</td>", class(k), escape(cell));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody>\n</table></div>\n");
}

/// Text for an element or a quoted attribute.
pub(super) fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}
