//! Section 9: the Monte Carlo stage, robustness measured directly: the
//! distribution of W of every parameter set over sampled conditions and
//! tracks, its statistics with their intervals, the paired comparison with
//! the initial suspension, and whether Taguchi's ranking holds.

use railopt_analysis::montecarlo::{ECDF_MAX_STEPS, Interval, MonteCarloResults, ecdf_steps};
use railopt_study::montecarlo::{Distribution, LoadWeights, NoiseDistribution, TrackSamples};
use railopt_study::study::StudyPlan;

use super::format::{f3, strings};
use super::{Inputs, Section};
use crate::ReportError;
use crate::plot::{self, Chart, Series};

fn interval(i: &Interval) -> String {
    format!("[{}, {}]", f3(i.low), f3(i.high))
}

fn percent(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

fn distribution(d: &Distribution, unit: &str) -> String {
    match d {
        Distribution::Range { min, max } => format!("uniform on {min}–{max} {unit}"),
        Distribution::Weighted { values, weights } => {
            let total: f64 = weights.iter().sum();
            let parts: Vec<String> = values
                .iter()
                .zip(weights)
                .map(|(v, w)| format!("{v} {unit} ({:.0} %)", 100.0 * w / total))
                .collect();
            parts.join(", ")
        }
    }
}

fn load_weights(weights: &LoadWeights) -> String {
    format!(
        "load no/half/full with weights {}/{}/{}",
        weights.no, weights.half, weights.full
    )
}

/// Each noise factor's distribution in words, in study order (the paper's
/// form in its own words: speed, load, radius).
fn distributions(plan: &StudyPlan) -> String {
    let config = &plan.config.montecarlo;
    if config.noise.is_empty() && plan.factors().has_paper_noise() {
        return format!(
            "speed {}, {}, radius {}",
            distribution(&config.speed_kmh, "km/h"),
            load_weights(&config.load),
            distribution(&config.radius_m, "m"),
        );
    }
    let robust = plan.robust_box();
    let noise_box = &robust[plan.factors().control().len()..];
    plan.factors()
        .noise()
        .iter()
        .zip(noise_box)
        .map(|(factor, (lo, hi))| match config.noise.get(&factor.name) {
            Some(NoiseDistribution::Loads(weights)) => load_weights(weights),
            Some(NoiseDistribution::Numbers(d)) => {
                format!("{} {}", factor.short, distribution(d, factor.unit))
            }
            None if factor.is_load() => {
                format!("{} over its robust levels, equally likely", factor.short)
            }
            None => format!(
                "{} {} (its robust levels' range)",
                factor.short,
                distribution(&Distribution::Range { min: *lo, max: *hi }, factor.unit)
            ),
        })
        .map(|words| words.trim_end().to_owned())
        .collect::<Vec<_>>()
        .join(", ")
}

fn ranking_sentence(mc: &MonteCarloResults) -> String {
    let order = |names: &[String]| names.join(" > ");
    let verdict = |holds: bool| if holds { "holds" } else { "does not hold" };
    format!(
        "Taguchi's ranking of the candidates by predicted S/N ({}) {} under the Monte Carlo mean ({}) and {} under its 95th percentile ({}).",
        order(&mc.taguchi_ranking),
        verdict(mc.mean_ranking_holds()),
        order(&mc.mean_ranking),
        verdict(mc.p95_ranking_holds()),
        order(&mc.p95_ranking),
    )
}

/// Section 9. Empty when the study ran no Monte Carlo stage.
pub(super) fn montecarlo(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let mut md = Section::default();
    let Some(mc) = &inputs.results.montecarlo else {
        return Ok(md);
    };
    let config = &inputs.plan.config.montecarlo;
    let runs = mc.sets.first().map_or(0, |set| set.runs);
    md.heading(2, "9. Monte Carlo: robustness measured directly");
    md.paragraph(format!(
        "Every parameter set ran at the same {} sampled running conditions (common random numbers): {}, {}. Intervals are {:.0} %: the mean's by percentile bootstrap ({} resamples), the 95th percentile's by order statistics, P(W > {}) by Wilson's score interval.",
        runs,
        distributions(inputs.plan),
        match config.track {
            TrackSamples::PerRun => "each on a new realisation of the track spectrum",
            TrackSamples::Fixed => "all on the study's one track",
        },
        100.0 * mc.confidence,
        mc.bootstrap_resamples,
        mc.limit_w,
    ));
    if mc.samples_dropped > 0 {
        md.paragraph(format!(
            "{} samples are left out of every set: some set's run of them failed.",
            mc.samples_dropped
        ));
    }
    let header = strings(&[
        "set",
        "runs",
        "mean W",
        "mean CI",
        "p95 W",
        "p95 CI",
        "P(W > limit)",
        "P CI",
        "Δ mean vs initial",
        "Δ CI",
        "better in",
    ]);
    let rows: Vec<Vec<String>> = mc
        .sets
        .iter()
        .map(|set| {
            let mut row = vec![
                set.name.clone(),
                set.runs.to_string(),
                f3(set.mean_w),
                interval(&set.mean_w_ci),
                f3(set.p95_w),
                interval(&set.p95_w_ci),
                percent(set.p_exceed),
                format!(
                    "[{}, {}]",
                    percent(set.p_exceed_ci.low),
                    percent(set.p_exceed_ci.high)
                ),
            ];
            match &set.vs_initial {
                Some(paired) => row.extend([
                    format!("{:+.4}", paired.mean_difference),
                    format!(
                        "[{:+.4}, {:+.4}]",
                        paired.mean_difference_ci.low, paired.mean_difference_ci.high
                    ),
                    percent(paired.share_better),
                ]),
                None => row.extend(["–".to_owned(), "–".to_owned(), "–".to_owned()]),
            }
            row
        })
        .collect();
    md.table_and_csv("montecarlo.csv", &header, &rows)?;
    md.paragraph(ranking_sentence(mc));
    let series: Vec<Series> = mc
        .sets
        .iter()
        .map(|set| {
            let (x, y) = ecdf_steps(&set.w, ECDF_MAX_STEPS);
            Series::new(set.name.clone(), x, y)
        })
        .collect();
    md.figure(
        "fig_montecarlo_ecdf.svg",
        "empirical distribution functions of W",
        plot::line_chart(
            &Chart::new(
                format!("Empirical distribution of W over {runs} sampled conditions"),
                "W",
                "share of runs with W ≤ x",
            ),
            &series,
            false,
        ),
    )?;
    Ok(md)
}
