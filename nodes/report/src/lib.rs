//! railopt-report: the study report, `report.md`, its self-contained twin
//! `report.html`, `results.json`, one CSV per table and the SVG figures,
//! rendered from [`StudyResults`] as in-memory files.
//!
//! The report is a sequence of sections (module `sections`, and module
//! `history` for the paper's Fig. 8), each of which produces its blocks
//! (module `document`: headings, paragraphs, tables, figure references)
//! together with the CSV files and figures ([`plot`]) it tabulates or
//! shows, so one section can be built and checked on its own. [`render`]
//! walks the blocks of every section in report order twice, once as
//! markdown and once as HTML with the figures inline, and adds
//! `results.json` (module `json`).
//!
//! Rendering is pure: the node adapter writes the files (atomically). The
//! only simulations are the two floor-acceleration histories of Fig. 8
//! ([`histories`]), which the caller runs before rendering.

use railopt_analysis::outcomes::Outcomes;
use railopt_analysis::study::{RobustOutcome, StudyResults, assemble};
use railopt_study::study::StudyPlan;
use railopt_surrogate::Surrogates;

mod document;
pub mod error;
mod format;
mod history;
mod html;
mod json;
mod limits;
mod markdown;
mod montecarlo;
pub mod plot;
mod sections;
#[cfg(test)]
mod tests;

use document::{Block, Span};
pub use error::ReportError;
pub use history::{NamedHistory, histories};

/// The paper's reported validation figures (its Table 7 and abstract).
pub const PAPER_MEAN_IMPROVEMENT_PERCENT: f64 = 7.55;
/// The paper's reported range reduction.
pub const PAPER_RANGE_REDUCTION_PERCENT: f64 = 31.0;

/// One output file of the report.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportFile {
    /// File name inside the output directory.
    pub name: String,
    /// Contents.
    pub contents: Vec<u8>,
}

/// Everything a section may read.
#[derive(Clone, Copy)]
struct Inputs<'a> {
    plan: &'a StudyPlan,
    results: &'a StudyResults,
    histories: &'a [NamedHistory],
}

/// One part of the report with the files it refers to. A section that has
/// nothing to say (no truth check, no failures) is empty.
#[derive(Debug, Default)]
struct Section {
    blocks: Vec<Block>,
    files: Vec<ReportFile>,
}

impl Section {
    /// A heading of `level` (1 is the title).
    fn heading(&mut self, level: u8, text: impl Into<String>) {
        self.blocks.push(Block::Heading {
            level,
            text: text.into(),
        });
    }

    /// A paragraph of plain text.
    fn paragraph(&mut self, text: impl Into<String>) {
        self.blocks.push(Block::Paragraph(vec![Span::text(text)]));
    }

    /// A paragraph with emphasis or code in it.
    fn paragraph_spans(&mut self, spans: Vec<Span>) {
        self.blocks.push(Block::Paragraph(spans));
    }

    /// An item of the bulleted list this section is writing; the first
    /// item starts the list.
    fn item(&mut self, spans: Vec<Span>) {
        if let Some(Block::List(items)) = self.blocks.last_mut() {
            items.push(spans);
        } else {
            self.blocks.push(Block::List(vec![spans]));
        }
    }

    /// A horizontal rule.
    fn rule(&mut self) {
        self.blocks.push(Block::Rule);
    }

    /// A table.
    fn table(&mut self, header: &[String], rows: &[Vec<String>]) {
        self.blocks.push(Block::Table {
            header: header.to_vec(),
            rows: rows.to_vec(),
        });
    }

    /// A table and the same table as a CSV file.
    fn table_and_csv(
        &mut self,
        name: &str,
        header: &[String],
        rows: &[Vec<String>],
    ) -> Result<(), ReportError> {
        self.table(header, rows);
        self.csv(name, header, rows)
    }

    /// A CSV file without a table in the report.
    fn csv(
        &mut self,
        name: &str,
        header: &[String],
        rows: &[Vec<String>],
    ) -> Result<(), ReportError> {
        let contents = format::csv_bytes(header, rows)?;
        self.file(name, contents);
        Ok(())
    }

    /// A figure at this point of the section, and its SVG file: the
    /// reference and the file come into being together.
    fn figure(
        &mut self,
        name: &str,
        alt: &str,
        svg: Result<String, plot::PlotError>,
    ) -> Result<(), ReportError> {
        let svg = svg.map_err(|source| ReportError::Figure {
            file: name.to_owned(),
            source,
        })?;
        self.file(name, svg.into_bytes());
        self.blocks.push(Block::Figure {
            file: name.to_owned(),
            alt: alt.to_owned(),
        });
        Ok(())
    }

    fn file(&mut self, name: &str, contents: Vec<u8>) {
        self.files.push(ReportFile {
            name: name.to_owned(),
            contents,
        });
    }

    /// This section's part of `report.md`.
    #[cfg(test)]
    fn markdown(&self) -> String {
        markdown::render(&self.blocks)
    }
}

type SectionFn = fn(Inputs<'_>) -> Result<Section, ReportError>;

/// The sections in the order of `report.md`: the headline figures first,
/// then the stages of the study in the order they ran.
const SECTIONS: [SectionFn; 21] = [
    sections::conclusions,
    sections::what_was_run,
    sections::training_samples,
    sections::surrogate,
    sections::crossed_surrogate,
    sections::sn_response,
    sections::mean_response,
    sections::sn_anova,
    sections::noise_anova,
    sections::candidates,
    limits::limits,
    sections::modes,
    sections::truth_check,
    sections::extrapolation,
    sections::validation,
    sections::second_set,
    sections::sweeps,
    montecarlo::montecarlo,
    history::floor_acceleration,
    sections::failures,
    sections::footer,
];

/// Renders the whole report: every section in order, `report.md` and
/// `report.html` from their blocks, then `results.json`.
pub fn render(
    plan: &StudyPlan,
    results: &StudyResults,
    histories: &[NamedHistory],
) -> Result<Vec<ReportFile>, ReportError> {
    let inputs = Inputs {
        plan,
        results,
        histories,
    };
    let mut blocks = Vec::new();
    let mut files = Vec::new();
    for section in SECTIONS {
        let section = section(inputs)?;
        blocks.extend(section.blocks);
        files.extend(section.files);
    }
    let page = html::render(&blocks, &files)?;
    files.push(ReportFile {
        name: "report.md".to_owned(),
        contents: markdown::render(&blocks).into_bytes(),
    });
    files.push(ReportFile {
        name: "report.html".to_owned(),
        contents: page.into_bytes(),
    });
    let json = json::results_json(results).map_err(|error| ReportError::Json {
        reason: error.to_string(),
    })?;
    files.push(ReportFile {
        name: "results.json".to_owned(),
        contents: json,
    });
    Ok(files)
}

/// Stages 4–8 in one call, for the analyzer node: assembles the results,
/// simulates the Fig. 8 histories and renders every report file
/// (`report.md`, `results.json`, CSVs, SVGs). The caller writes them.
pub fn report_files(
    plan: &StudyPlan,
    surrogates: &Surrogates,
    robust: &RobustOutcome,
    results: &Outcomes,
) -> Result<Vec<ReportFile>, ReportError> {
    let assembled = assemble(plan, surrogates, robust, results)?;
    let histories = histories(plan, &assembled)?;
    render(plan, &assembled, &histories)
}
