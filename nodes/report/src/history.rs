//! The paper's Fig. 8: floor-acceleration histories of the initial
//! suspension and the first candidate at the sweep base condition, and
//! their amplitude spectrum.
//!
//! These are the report's only simulations. They are run here, in-process,
//! rather than as jobs of the study because a history has tens of thousands
//! of samples, too many for a result message, and the figure needs only
//! two runs; they come from the same deterministic simulator as every other
//! number of the report.

use railopt_analysis::study::StudyResults;
use railopt_simulator::ride::{self, Direction, b_weighting};
use railopt_simulator::{History, Simulator};
use railopt_study::study::StudyPlan;

use super::format::{fmt_condition, strings};
use super::{Inputs, Section};
use crate::ReportError;
use crate::plot::{self, Chart, Series};

/// The floor-acceleration history of one parameter set at the sweep base
/// condition (the paper's S11).
#[derive(Clone, Debug)]
pub struct NamedHistory {
    /// Parameter-set name.
    pub name: String,
    /// The history.
    pub history: History,
}

/// The sweep base condition, where the histories are recorded, in words.
pub(super) fn base_condition(plan: &StudyPlan) -> String {
    fmt_condition(&plan.noise_values(plan.sweep_base()))
}

/// Simulates the histories of Fig. 8: the initial suspension and the first
/// candidate at the sweep base condition.
pub fn histories(
    plan: &StudyPlan,
    results: &StudyResults,
) -> Result<Vec<NamedHistory>, ReportError> {
    if plan.simulator != Simulator::Builtin {
        // Histories come from the built-in model only; drawing its
        // histories beside an external model's W would compare two models.
        return Ok(Vec::new());
    }
    let mut sets = vec![("initial".to_owned(), plan.initial_control().to_vec())];
    if let Some(first) = results.robust.candidates.first() {
        sets.push((first.name.clone(), first.control.numbers()));
    }
    sets.into_iter()
        .map(|(name, control)| {
            let checked = plan.case_at_base(&control)?.check()?;
            let (_, history) = checked.run_with_history()?;
            Ok(NamedHistory { name, history })
        })
        .collect()
}

/// The front-floor amplitude spectrum of each history inside the ride
/// index's band, windowed exactly as the study's ride index windows it
/// (`settings.ride`), so the figure shows what W weighs.
pub(super) fn spectra(inputs: Inputs<'_>) -> Result<Vec<Series>, ReportError> {
    let settings = &inputs.plan.config.settings;
    let index = &settings.ride;
    inputs
        .histories
        .iter()
        .map(|h| {
            let spectrum =
                ride::amplitude_spectrum(&h.history.front_m_s2, settings.sample_rate_hz, index)?;
            // The band's edges with the slack `sperling` gives them, so an
            // edge bin the index counts is drawn.
            let slack = 1e-9 * spectrum.frequency_hz.first().copied().unwrap_or(0.0);
            let (x, y) = spectrum
                .frequency_hz
                .iter()
                .zip(&spectrum.amplitude)
                .filter(|(f, _)| {
                    **f >= index.min_frequency_hz - slack && **f <= index.max_frequency_hz + slack
                })
                .map(|(f, a)| (*f, *a))
                .unzip();
            Ok(Series::new(h.name.clone(), x, y))
        })
        .collect()
}

/// Fig. 8: the time histories, their spectra against the Sperling
/// weighting, and RMS and peak of each. Empty without histories.
pub(super) fn floor_acceleration(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let mut section = Section::default();
    let histories = inputs.histories;
    if histories.is_empty() {
        if inputs.plan.simulator != Simulator::Builtin {
            section.heading(3, "Floor acceleration (the paper's Fig. 8)");
            section.paragraph(
                "Not drawn: this study ran an external model, which reports W, not time histories.",
            );
        }
        return Ok(section);
    }
    let base = base_condition(inputs.plan);
    section.heading(
        3,
        format!("Floor acceleration at {base} (the paper's Fig. 8)"),
    );
    let series: Vec<Series> = histories
        .iter()
        .map(|h| {
            Series::new(
                h.name.clone(),
                h.history.time_s.clone(),
                h.history.front_m_s2.clone(),
            )
        })
        .collect();
    section.figure(
        "fig8_time_history.svg",
        "time history",
        plot::time_history(
            &Chart::new(
                format!("Floor acceleration above the front bogie, {base}"),
                "time (s)",
                "acceleration (m/s²)",
            ),
            &series,
        ),
    )?;
    let spectra = spectra(inputs)?;
    if let Some(first) = spectra.first() {
        let weighting = Series::new(
            "Sperling weighting B(f)",
            first.x.clone(),
            first
                .x
                .iter()
                .map(|&f| b_weighting(Direction::Vertical, f))
                .collect(),
        );
        section.figure(
            "spectrum.svg",
            "spectrum",
            plot::spectrum_with_weighting(
                &Chart::new(
                    "Floor-acceleration amplitude spectrum above the front bogie",
                    "frequency (Hz)",
                    "amplitude (m/s²)",
                ),
                &spectra,
                &weighting,
            ),
        )?;
    }
    let rows: Vec<Vec<String>> = histories
        .iter()
        .map(|h| {
            let a = &h.history.front_m_s2;
            let rms = (a.iter().map(|x| x * x).sum::<f64>() / a.len().max(1) as f64).sqrt();
            let peak = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            vec![h.name.clone(), format!("{rms:.4}"), format!("{peak:.4}")]
        })
        .collect();
    section.table(
        &strings(&["parameters", "RMS front (m/s²)", "peak front (m/s²)"]),
        &rows,
    );
    Ok(section)
}
