//! The report's text conventions: number formats, CSV files, and the
//! table rows that more than one section prints.
//!
//! A table appears in `report.md`, in `report.html` and as a CSV file, all
//! from the same header and rows, so they can never disagree.

use railopt_analysis::study::{ConditionSet, LevelChoice, Origin, RunPool, StudyResults};
use railopt_analysis::taguchi::ResponseTable;
use railopt_study::factors::{FactorValue, FactorValues, StudyFactor, unit_and_short_name};

use crate::ReportError;

/// A number to about four significant figures, for a factor without a
/// format of its own.
pub(super) fn fmt_number(value: f64) -> String {
    if value == 0.0 || !value.is_finite() {
        return format!("{value}");
    }
    let magnitude = value.abs().log10().floor();
    // At most 6 decimals; never negative ones.
    let decimals = (3.0 - magnitude).clamp(0.0, 6.0) as usize;
    format!("{value:.decimals$}")
}

/// A factor's value in a sentence or a table cell: stiffness to 0.1 kN/m,
/// damping to 0.01 kN·s/m (the paper's precision), any other number to
/// four significant figures, a load by its name.
fn fmt_value(value: FactorValue, unit: &str) -> String {
    match value {
        FactorValue::Load(load) => load.name().to_owned(),
        FactorValue::Number(v) => match unit {
            "kN/m" => format!("{v:.1}"),
            "kN·s/m" => format!("{v:.2}"),
            _ => fmt_number(v),
        },
    }
}

/// Capitalised, as a parameter's symbol reads in a sentence (`Kpz`).
fn symbol(short: &str) -> String {
    let mut chars = short.chars();
    chars.next().map_or_else(String::new, |first| {
        first.to_uppercase().chain(chars).collect()
    })
}

/// A design's control values with their units, as the conclusions and the
/// candidate table print them: "Kpz 1000.0 kN/m, Cpz 25.00 kN·s/m, …".
pub(super) fn fmt_control(values: &FactorValues) -> String {
    values
        .0
        .iter()
        .map(|(name, value)| {
            let (unit, short) = unit_and_short_name(name);
            match value {
                FactorValue::Load(load) => format!("{} load", load.name()),
                _ if unit.is_empty() => format!("{} {}", symbol(short), fmt_value(*value, unit)),
                _ => format!("{} {} {unit}", symbol(short), fmt_value(*value, unit)),
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// A running condition in words: "260 km/h, full load, R 8000 m".
pub(super) fn fmt_condition(noise: &FactorValues) -> String {
    noise
        .0
        .iter()
        .map(|(name, value)| match (name.as_str(), value) {
            ("speed_kmh", FactorValue::Number(v)) => format!("{v:.0} km/h"),
            ("radius_m", FactorValue::Number(v)) if v.is_finite() => format!("R {v:.0} m"),
            ("radius_m", _) => "straight track".to_owned(),
            (_, FactorValue::Load(load)) => format!("{} load", load.name()),
            _ => {
                let (unit, short) = unit_and_short_name(name);
                format!("{short} {} {unit}", fmt_value(*value, unit))
                    .trim_end()
                    .to_owned()
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// How a candidate was chosen, in words: its origin in the candidates
/// table, the conclusions and `results.json`.
pub(super) fn fmt_origin(origin: &Origin) -> String {
    const BOX: &str = "S/N maximised on the surrogate over the whole robust-design box";
    const PER_FACTOR: &str = "per factor, the level of largest mean S/N (additive model)";
    match origin {
        Origin::BestRun { run, among } => {
            let run = run + 1;
            match among {
                RunPool::All => format!(
                    "inner run T{run} of the crossed design, the largest S/N (the paper's rule)"
                ),
                RunPool::Feasible { feasible, runs } => format!(
                    "inner run T{run}, the largest S/N among the {feasible} of {runs} inner runs that keep every limit on the surrogate"
                ),
                RunPool::NoneFeasible => format!(
                    "inner run T{run}: no inner run keeps every limit on the surrogate; this one exceeds them least"
                ),
            }
        }
        Origin::MainEffects { levels } => match levels {
            LevelChoice::Kept => PER_FACTOR.to_owned(),
            LevelChoice::Feasible => "the level combination of largest S/N by the additive model that keeps every limit on the surrogate".to_owned(),
            LevelChoice::NoneFeasible => {
                format!("{PER_FACTOR}; no level combination keeps every limit on the surrogate")
            }
        },
        Origin::Continuous { binding: None } => BOX.to_owned(),
        Origin::Continuous {
            binding: Some(active),
        } if active.is_empty() => format!("{BOX}; no limit binds there"),
        Origin::Continuous {
            binding: Some(active),
        } => format!(
            "{BOX}, subject to every limit with its margin (binding: {})",
            active.join(", ")
        ),
    }
}

/// Three decimals; a failed simulation (NaN) reads "failed".
pub(super) fn f3(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.3}")
    } else {
        "failed".to_owned()
    }
}

/// Owned strings, for headers.
/// A short column label of a limited output: the built-in model's outputs
/// by what they bound (narrow enough for print), others by their name.
pub(super) fn output_label(output: &str) -> String {
    match output {
        "secondary_travel_max_mm" => "air-spring travel (mm)".to_owned(),
        "primary_travel_max_mm" => "axle-box travel (mm)".to_owned(),
        "wheel_unloading_max" => "wheel unloading ΔQ/Q".to_owned(),
        other => other.replace('_', " "),
    }
}

/// [`output_label`] without its unit: what the output is, for a sentence
/// or a title ("air-spring travel").
pub(super) fn output_name(output: &str) -> String {
    let label = output_label(output);
    match label.rsplit_once(" (") {
        Some((name, unit)) if unit.ends_with(')') => name.to_owned(),
        _ => label,
    }
}

/// The axis label of an output's worst case over the outer array, its unit
/// last as an engineer writes it: "air-spring travel, worst case over the
/// outer array (mm)".
pub(super) fn worst_case_axis(output: &str) -> String {
    let label = output_label(output);
    let name = output_name(output);
    let unit = label.strip_prefix(name.as_str()).unwrap_or_default();
    format!("{name}, worst case over the outer array{unit}")
}

pub(super) fn strings(items: &[&str]) -> Vec<String> {
    items.iter().map(|&s| s.to_owned()).collect()
}

/// A CSV file of one table.
pub(super) fn csv_bytes(header: &[String], rows: &[Vec<String>]) -> Result<Vec<u8>, ReportError> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    let fail = |error: csv::Error| ReportError::Csv {
        reason: error.to_string(),
    };
    writer.write_record(header).map_err(fail)?;
    for row in rows {
        writer.write_record(row).map_err(fail)?;
    }
    writer.into_inner().map_err(|error| ReportError::Csv {
        reason: error.to_string(),
    })
}

/// The parameter sets in report order: the initial suspension, then the
/// candidates in decision order.
pub(super) fn set_names(results: &StudyResults) -> Vec<String> {
    let mut names = vec!["initial".to_owned()];
    names.extend(results.robust.candidates.iter().map(|c| c.name.clone()));
    names
}

/// Minitab's layout of a response table: one row per level, then Delta
/// and Rank.
pub(super) fn response_rows(table: &ResponseTable) -> (Vec<String>, Vec<Vec<String>>) {
    let levels = table
        .factors
        .iter()
        .map(|f| f.level_means.len())
        .max()
        .unwrap_or(0);
    let mut header = vec!["level".to_owned()];
    header.extend(table.factors.iter().map(|f| f.name.clone()));
    let mut rows: Vec<Vec<String>> = (0..levels)
        .map(|level| {
            let mut row = vec![(level + 1).to_string()];
            row.extend(
                table
                    .factors
                    .iter()
                    .map(|f| f.level_means.get(level).map_or(String::new(), |v| f3(*v))),
            );
            row
        })
        .collect();
    let mut delta = vec!["Delta".to_owned()];
    delta.extend(table.factors.iter().map(|f| f3(f.delta)));
    let mut rank = vec!["Rank".to_owned()];
    rank.extend(table.factors.iter().map(|f| f.rank.to_string()));
    rows.push(delta);
    rows.push(rank);
    (header, rows)
}

/// An ANOVA table with its error and total rows.
pub(super) fn anova_rows(anova: &railopt_analysis::Anova) -> (Vec<String>, Vec<Vec<String>>) {
    let header = strings(&["source", "DOF", "SS", "MS", "F", "contribution %", "pooled"]);
    let mut rows: Vec<Vec<String>> = anova
        .rows
        .iter()
        .map(|row| {
            vec![
                row.source.clone(),
                row.dof.to_string(),
                format!("{:.4}", row.ss),
                format!("{:.4}", row.ms),
                row.f.map_or("–".to_owned(), |f| format!("{f:.2}")),
                format!("{:.1}", row.percent),
                if row.pooled { "yes" } else { "" }.to_owned(),
            ]
        })
        .collect();
    rows.push(vec![
        "error".to_owned(),
        anova.error.dof.to_string(),
        format!("{:.4}", anova.error.ss),
        anova.error.ms.map_or("–".to_owned(), |m| format!("{m:.4}")),
        String::new(),
        format!("{:.1}", anova.error.percent),
        anova.error.pooled_sources.join(", "),
    ]);
    rows.push(vec![
        "total".to_owned(),
        anova.total.dof.to_string(),
        format!("{:.4}", anova.total.ss),
        String::new(),
        String::new(),
        "100.0".to_owned(),
        String::new(),
    ]);
    (header, rows)
}

/// W of every parameter set at each condition of a set: a column per
/// noise factor, then one per set.
pub(super) fn condition_rows(
    set: &ConditionSet,
    noise: &[StudyFactor],
    names: &[String],
) -> (Vec<String>, Vec<Vec<String>>) {
    let mut header = strings(&["condition"]);
    header.extend(noise.iter().map(|f| {
        if f.is_load() {
            f.short.to_string()
        } else {
            format!("{} {}", f.short, f.unit).trim_end().to_owned()
        }
    }));
    header.extend(names.iter().map(|n| format!("W {n}")));
    let rows = set
        .conditions
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let mut row = vec![format!("S{}", k + 1)];
            row.extend(
                c.0.iter()
                    .map(|(name, value)| match (name.as_str(), value) {
                        ("speed_kmh", FactorValue::Number(v)) => format!("{v:.1}"),
                        ("radius_m", FactorValue::Number(v)) if v.is_finite() => format!("{v:.0}"),
                        ("radius_m", _) => "straight".to_owned(),
                        _ => fmt_value(*value, unit_and_short_name(name).0),
                    }),
            );
            row.push(f3(set.initial[k]));
            row.extend(set.candidates.iter().map(|w| f3(w[k])));
            row
        })
        .collect();
    (header, rows)
}

/// Header of [`comparison_rows`].
pub(super) fn comparison_header() -> Vec<String> {
    strings(&[
        "candidate",
        "mean W before",
        "mean W after",
        "mean improvement %",
        "range before",
        "range after",
        "range reduction %",
    ])
}

/// Each candidate against the initial suspension over a condition set.
pub(super) fn comparison_rows(set: &ConditionSet, results: &StudyResults) -> Vec<Vec<String>> {
    set.comparisons
        .iter()
        .zip(&results.robust.candidates)
        .map(|(c, candidate)| {
            vec![
                candidate.name.clone(),
                f3(c.mean_before),
                f3(c.mean_after),
                format!("{:.2}", c.mean_improvement_percent),
                f3(c.range_before),
                f3(c.range_after),
                format!("{:.1}", c.range_reduction_percent),
            ]
        })
        .collect()
}
