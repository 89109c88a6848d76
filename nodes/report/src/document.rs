//! The report as a document: the headings, paragraphs, lists, tables and
//! figure references the sections produce, before any output format.
//!
//! `report.md` (module `markdown`) and `report.html` (module `html`) are two
//! walks over the same blocks, so the two reports cannot say different
//! things. Text is kept as plain text here; each renderer escapes it for its
//! own format.

/// A run of text inside a paragraph or a list item.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Span {
    /// Ordinary text.
    Text(String),
    /// Emphasised text (the lead-in of a conclusion).
    Strong(String),
    /// A config key or a file name, shown as code.
    Code(String),
}

impl Span {
    pub(super) fn text(text: impl Into<String>) -> Self {
        Self::Text(text.into())
    }

    pub(super) fn strong(text: impl Into<String>) -> Self {
        Self::Strong(text.into())
    }

    pub(super) fn code(text: impl Into<String>) -> Self {
        Self::Code(text.into())
    }
}

/// One block of the report.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Block {
    /// A heading; level 1 is the report's title.
    Heading {
        /// 1 to 3.
        level: u8,
        /// Its text.
        text: String,
    },
    /// A paragraph.
    Paragraph(Vec<Span>),
    /// A bulleted list, one entry per item.
    List(Vec<Vec<Span>>),
    /// A table; every row has as many cells as the header.
    Table {
        /// Column names.
        header: Vec<String>,
        /// The rows, as printed.
        rows: Vec<Vec<String>>,
    },
    /// A figure of the report, by the name of its SVG file.
    Figure {
        /// The SVG file among the report's files.
        file: String,
        /// What the figure shows, for readers who cannot see it.
        alt: String,
    },
    /// A horizontal rule before the closing notes.
    Rule,
}
