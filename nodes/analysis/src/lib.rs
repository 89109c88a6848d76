//! railopt-analysis: Taguchi statistics of the crossed design, validation
//! figures and rank agreement, and the study's analysis, whose outcome the
//! report (the crate `railopt-report`) renders.
//!
//! The science modules are pure: they take plain level codes and numbers, no
//! files, no processes.
//! They follow the study's S/N of eq. (4) and the Minitab conventions users
//! expect (response tables, ANOVA with pooling), report both the best inner
//! run (the study's choice, T9) and the main-effects optimum (which may be
//! no run of the array), and hold every candidate to the limits beside W
//! ([`feasibility`]).

pub mod anova;
pub mod error;
pub mod feasibility;
pub mod montecarlo;
pub mod optimize;
pub mod outcomes;
pub mod rank;
pub mod sn;
pub mod study;
pub mod taguchi;
pub mod validation;

pub use anova::{Anova, AnovaRow, ErrorRow, TotalRow, anova, anova_pooling};
pub use error::AnalysisError;
pub use sn::{Goal, mean_std, sn_ratio};
pub use taguchi::{
    FactorEffect, InnerArray, Optimum, ResponseTable, RunSummary, TaguchiAnalysis, analyze,
    noise_anova, predict_at, response_table,
};
pub use validation::{Comparison, compare};

#[cfg(test)]
mod tests;
