//! The study report: `report.md`, `results.json`, one CSV per table and
//! the SVG figures, rendered from [`StudyResults`] as in-memory files.
//!
//! The report is a sequence of sections (module `sections`, and module
//! `history` for the paper's Fig. 8), each of which produces its markdown together with
//! the CSV files and figures it tabulates or links, so one section can be
//! built and checked on its own. [`render`] concatenates them in report
//! order and adds `results.json`.
//!
//! Rendering is pure: the node adapter writes the files (atomically). The
//! only simulations are the two floor-acceleration histories of Fig. 8
//! ([`histories`]), which the caller runs before rendering.

use std::fmt;

use railopt_planner::study::StudyPlan;

use crate::AnalysisError;
use crate::plot;
use crate::study::StudyResults;

mod format;
mod history;
mod sections;
#[cfg(test)]
mod tests;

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

/// One part of `report.md` with the files it refers to. A section that has
/// nothing to say (no truth check, no failures) is empty.
#[derive(Debug, Default)]
struct Section {
    markdown: String,
    files: Vec<ReportFile>,
}

impl fmt::Write for Section {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.markdown.push_str(s);
        Ok(())
    }
}

impl Section {
    /// A markdown table.
    fn table(&mut self, header: &[String], rows: &[Vec<String>]) {
        format::md_table(&mut self.markdown, header, rows);
    }

    /// A markdown table and the same table as a CSV file.
    fn table_and_csv(
        &mut self,
        name: &str,
        header: &[String],
        rows: &[Vec<String>],
    ) -> Result<(), AnalysisError> {
        self.table(header, rows);
        self.csv(name, header, rows)
    }

    /// A CSV file without a markdown table.
    fn csv(
        &mut self,
        name: &str,
        header: &[String],
        rows: &[Vec<String>],
    ) -> Result<(), AnalysisError> {
        let contents = format::csv_bytes(header, rows)?;
        self.file(name, contents);
        Ok(())
    }

    /// A figure.
    fn svg(
        &mut self,
        name: &str,
        svg: Result<String, plot::PlotError>,
    ) -> Result<(), AnalysisError> {
        let svg = svg.map_err(|error| AnalysisError::Report {
            reason: error.to_string(),
        })?;
        self.file(name, svg.into_bytes());
        Ok(())
    }

    fn file(&mut self, name: &str, contents: Vec<u8>) {
        self.files.push(ReportFile {
            name: name.to_owned(),
            contents,
        });
    }
}

type SectionFn = fn(Inputs<'_>) -> Result<Section, AnalysisError>;

/// The sections in the order of `report.md`: the headline figures first,
/// then the stages of the study in the order they ran.
const SECTIONS: [SectionFn; 18] = [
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
    sections::truth_check,
    sections::extrapolation,
    sections::validation,
    sections::second_set,
    sections::sweeps,
    history::floor_acceleration,
    sections::failures,
    sections::footer,
];

/// Renders the whole report: every section in order, `report.md` from
/// their markdown, then `results.json`.
pub fn render(
    plan: &StudyPlan,
    results: &StudyResults,
    histories: &[NamedHistory],
) -> Result<Vec<ReportFile>, AnalysisError> {
    let inputs = Inputs {
        plan,
        results,
        histories,
    };
    let mut markdown = String::new();
    let mut files = Vec::new();
    for section in SECTIONS {
        let section = section(inputs)?;
        markdown.push_str(&section.markdown);
        files.extend(section.files);
    }
    files.push(ReportFile {
        name: "report.md".to_owned(),
        contents: markdown.into_bytes(),
    });
    let json = serde_json::to_vec_pretty(results).map_err(|error| AnalysisError::Report {
        reason: error.to_string(),
    })?;
    files.push(ReportFile {
        name: "results.json".to_owned(),
        contents: json,
    });
    Ok(files)
}
