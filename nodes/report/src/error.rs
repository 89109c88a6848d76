//! The one error type of the report library.

use railopt_analysis::AnalysisError;
use railopt_simulator::SimError;
use thiserror::Error;

use crate::plot::PlotError;

/// Everything that can go wrong in assembling and rendering the report.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ReportError {
    /// The analysis the report reads failed (assembling the results).
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// A figure could not be drawn.
    #[error("report: {source}")]
    Figure {
        /// The figure's file.
        file: String,
        /// Why it could not be drawn.
        source: PlotError,
    },
    /// A figure the HTML page inlines is not a usable SVG file of the
    /// report.
    #[error("report: figure {file}: {reason}")]
    Inline {
        /// The figure's file.
        file: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A table's CSV file could not be written.
    #[error("report: {reason}")]
    Csv {
        /// The CSV writer's message.
        reason: String,
    },
    /// `results.json` could not be written.
    #[error("report: {reason}")]
    Json {
        /// The serializer's message.
        reason: String,
    },
    /// A simulation run by the report itself (Fig. 8) failed.
    #[error("simulation: {0}")]
    Simulation(#[from] SimError),
    /// A design of the results is no point of the study (a corrupt
    /// result).
    #[error("report: {reason}")]
    Study {
        /// What the study model said.
        reason: String,
    },
}

impl From<railopt_study::study::StudyError> for ReportError {
    fn from(error: railopt_study::study::StudyError) -> Self {
        Self::Study {
            reason: error.to_string(),
        }
    }
}
