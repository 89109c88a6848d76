//! `report.html` against `report.md` of the same fixture: the same
//! headings, text, tables and figures, the figures inline, text escaped,
//! and nothing the page would load from elsewhere.

use railopt_analysis::study::{FailedJob, StudyResults};
use railopt_study::study::Stage;

use super::super::html::CONTENT_SECURITY_POLICY;
use super::{Table, cosine_history, figure_links, fixture, tables};
use crate::{ReportFile, render};

fn report(results: &StudyResults) -> (String, String, Vec<ReportFile>) {
    let histories = [
        cosine_history("initial", 0.3, 2.0, 0.0),
        cosine_history("best-run", 0.2, 2.0, 0.0),
    ];
    let files = render(&fixture().plan, results, &histories).expect("the report renders");
    let text = |name: &str| {
        let file = files
            .iter()
            .find(|f| f.name == name)
            .unwrap_or_else(|| panic!("{name} missing"));
        String::from_utf8(file.contents.clone()).expect("UTF-8")
    };
    (text("report.md"), text("report.html"), files)
}

/// HTML text with the five escapes of the renderer resolved.
fn decode(text: &str) -> String {
    text.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&amp;", "&")
}

/// The contents of every `<tag>` element (not nested in itself), in order.
fn elements<'a>(html: &'a str, tag: &str) -> Vec<&'a str> {
    let open = format!("<{tag}");
    let close = format!("</{tag}>");
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(start) = rest.find(&open) {
        let after = &rest[start + open.len()..];
        // `<th` must not match `<thead`.
        if !after.starts_with(['>', ' ']) {
            rest = after;
            continue;
        }
        let body = after.find('>').expect("a closed tag") + 1;
        let end = after.find(&close).expect("a closing tag");
        out.push(&after[body..end]);
        rest = &after[end + close.len()..];
    }
    out
}

/// Text without its tags, entities decoded.
fn text_of(html: &str) -> String {
    let mut out = String::new();
    let mut in_tag = false;
    for c in html.chars() {
        match c {
            '<' => in_tag = true,
            '>' => in_tag = false,
            c if !in_tag => out.push(c),
            _ => {}
        }
    }
    decode(&out)
}

fn html_tables(html: &str) -> Vec<Table> {
    elements(html, "table")
        .into_iter()
        .map(|table| {
            let mut rows = elements(table, "tr").into_iter();
            let header = elements(rows.next().expect("a header row"), "th")
                .into_iter()
                .map(text_of)
                .collect();
            let rows = rows
                .map(|row| elements(row, "td").into_iter().map(text_of).collect())
                .collect();
            Table { header, rows }
        })
        .collect()
}

/// Markdown inline text as it reads: no emphasis or code marks, escapes
/// resolved, code spans literal.
fn plain(markdown: &str) -> String {
    let mut out = String::new();
    let mut chars = markdown.chars().peekable();
    let mut in_code = false;
    while let Some(c) = chars.next() {
        match c {
            '`' => in_code = !in_code,
            c if in_code => out.push(c),
            '\\' => out.extend(chars.next()),
            '*' if chars.next_if_eq(&'*').is_some() => {}
            c => out.push(c),
        }
    }
    out
}

/// The headings, paragraphs and list items of a markdown report, each as
/// (kind, text) in order.
fn markdown_text(markdown: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for line in markdown.lines() {
        let hashes = line.chars().take_while(|&c| c == '#').count();
        if hashes > 0 {
            out.push((format!("h{hashes}"), plain(&line[hashes + 1..])));
        } else if let Some(item) = line.strip_prefix("- ") {
            out.push(("li".to_owned(), plain(item)));
        } else if !(line.is_empty()
            || line.starts_with('|')
            || line.starts_with("![")
            || line == "---")
        {
            out.push(("p".to_owned(), plain(line)));
        }
    }
    out
}

/// The same of the page, in document order.
fn html_text(html: &str) -> Vec<(String, String)> {
    let main = elements(html, "main")[0];
    let mut found: Vec<(usize, String, String)> = Vec::new();
    for tag in ["h1", "h2", "h3", "p", "li"] {
        let mut from = 0;
        for element in elements(main, tag) {
            let at = main[from..].find(element).expect("in the page") + from;
            from = at + element.len();
            found.push((at, tag.to_owned(), text_of(element)));
        }
    }
    found.sort_by_key(|(at, ..)| *at);
    found
        .into_iter()
        .map(|(_, tag, text)| (tag, text))
        .collect()
}

#[test]
fn the_page_has_the_markdowns_headings_text_and_tables() {
    let (markdown, html, _) = report(&fixture().results);
    let md_tables = tables(&markdown);
    assert!(md_tables.len() >= 18, "{} tables", md_tables.len());
    assert_eq!(html_tables(&html), md_tables);
    let text = markdown_text(&markdown);
    assert_eq!(html_text(&html), text);
    assert!(text.iter().filter(|(kind, _)| kind == "h2").count() >= 9);
    let title = &text[0];
    assert_eq!(title.0, "h1");
    assert_eq!(decode(elements(&html, "title")[0]), title.1);
}

#[test]
fn every_figure_of_the_markdown_is_inline_in_the_page() {
    let (markdown, html, files) = report(&fixture().results);
    let links = figure_links(&markdown);
    let svg_files = files.iter().filter(|f| f.name.ends_with(".svg")).count();
    assert_eq!(links.len(), svg_files);
    assert!(svg_files >= 10, "{svg_files} figures");
    let figures = elements(&html, "figure");
    assert_eq!(figures.len(), links.len());
    let alts: Vec<&str> = markdown
        .lines()
        .filter_map(|l| l.strip_prefix("![")?.split_once("](").map(|(alt, _)| alt))
        .collect();
    for ((figure, link), alt) in figures.iter().zip(&links).zip(alts) {
        let svg = files
            .iter()
            .find(|f| &f.name == link)
            .expect("the figure's file");
        let svg = std::str::from_utf8(&svg.contents).expect("UTF-8 SVG");
        // The file's drawing, attribute for attribute, less the namespace
        // that inline SVG implies.
        let (_, drawing) = svg.split_once('>').expect("an opening tag");
        assert!(figure.contains(drawing.trim_end()), "{link}");
        let open = figure.trim_start().split_once('>').expect("a tag").0;
        assert!(open.starts_with("<svg "), "{link}");
        assert!(open.contains(&format!("aria-label=\"{alt}\"")), "{link}");
        let (_, attributes) = svg.split_once(' ').expect("attributes");
        let attributes = attributes.split_once('>').expect("a tag").0;
        for attribute in attributes.split(' ').filter(|a| !a.starts_with("xmlns")) {
            assert!(open.contains(attribute), "{link}: {attribute}");
        }
    }
    assert_eq!(html.matches("<svg").count(), links.len());
    assert!(!html.contains("<img"));
}

#[test]
fn the_page_names_nothing_to_load() {
    let (_, html, _) = report(&fixture().results);
    let head = elements(&html, "head")[0];
    let policy = format!(
        "<meta http-equiv=\"Content-Security-Policy\" content=\"{}\">",
        CONTENT_SECURITY_POLICY.replace('\'', "&#39;")
    );
    // The policy comes before anything it must govern.
    assert!(head.find(&policy).expect("the policy") < head.find("<style>").expect("a style"));
    assert!(CONTENT_SECURITY_POLICY.starts_with("default-src 'none';"));
    for outside in [
        "http:", "https:", "<link", "<script", "src=", "url(", "@import",
    ] {
        assert!(!html.contains(outside), "the page contains {outside}");
    }
    let style = elements(head, "style")[0];
    assert!(style.contains("@media print") && style.contains("@page"));
}

#[test]
fn text_from_the_results_is_escaped_in_both_reports() {
    let hostile = r#"<script>alert("x & y")</script> | 'q' *a* `b` \c"#;
    let mut results = fixture().results.clone();
    results.name = hostile.to_owned();
    results.failures = vec![FailedJob {
        job: 3,
        stage: Stage::Training { run: 0 },
        reason: hostile.to_owned(),
    }];
    let (markdown, html, _) = report(&results);
    assert!(!html.contains("<script"));
    assert_eq!(
        decode(elements(&html, "title")[0]),
        format!("railopt study report: {hostile}")
    );
    let failures = |all: Vec<Table>| {
        all.into_iter()
            .find(|t| t.header == ["job", "stage", "reason"])
            .expect("the failures table")
    };
    let (md, page) = (failures(tables(&markdown)), failures(html_tables(&html)));
    assert_eq!(md.rows[0][2], hostile);
    assert_eq!(page, md);
    // In markdown, the `|` of the reason is escaped: only the four that
    // bound the three cells are not.
    let row = markdown
        .lines()
        .find(|l| l.starts_with('|') && l.contains("alert"))
        .expect("the failure's row");
    let separators = row
        .char_indices()
        .filter(|&(k, c)| c == '|' && !row[..k].ends_with('\\'))
        .count();
    assert_eq!(separators, 4, "{row}");
    let title = markdown.lines().next().expect("a title");
    assert_eq!(
        plain(&title[2..]),
        format!("railopt study report: {hostile}")
    );
    assert!(!title.contains("*a*") && !title.contains("`b`"), "{title}");
}
