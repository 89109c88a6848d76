//! The limits beside W in the report: which limits the design keeps, how
//! the margins came about, which choices the limits refused, what binds
//! the continuous optimum, the simulator's confirmation of every
//! candidate, and the trade-off between S/N and the limit nearest to
//! binding.

use railopt_analysis::feasibility::{Binding, BoxPosition, LimitsOutcome};

use super::format::{f3, fmt_control, output_label, output_name, strings, worst_case_axis};
use super::{Inputs, Section, Span};
use crate::ReportError;
use crate::plot::{self, Chart, Marker, Series};

fn yes_no(ok: bool) -> String {
    if ok { "yes" } else { "**no**" }.to_owned()
}

/// What decides the continuous optimum, in words: the limits that bind and
/// what they moved, or the bounds of the box that still decide.
pub(super) fn binding_sentence(binding: &Binding) -> String {
    let moved = binding.moved_inside();
    let on_bounds = binding.on_bounds();
    let bound_text = |factors: &[&railopt_analysis::feasibility::FactorPosition]| {
        factors
            .iter()
            .map(|f| {
                let side = match f.position {
                    BoxPosition::Lower => "lower",
                    BoxPosition::Upper => "upper",
                    BoxPosition::Inside => "no",
                };
                format!("{} at its {side} bound ({})", f.factor, f3(f.value))
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut text = if binding.active_limits.is_empty() {
        "No limit binds the continuous optimum: it is the unconstrained one.".to_owned()
    } else {
        format!(
            "{} binds the continuous optimum (S/N {:.3} dB against {:.3} dB without limits).",
            binding.active_limits.join(" and "),
            binding.sn,
            binding.unconstrained_sn
        )
    };
    if !moved.is_empty() {
        text.push_str(&format!(
            " The limits push the optimum inside the box in {}.",
            moved
                .iter()
                .map(|f| format!("{} ({} → {})", f.factor, f3(f.unconstrained), f3(f.value)))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    if on_bounds.is_empty() {
        text.push_str(" No bound of the box decides it.");
    } else {
        text.push_str(&format!(
            " The box still decides {}.",
            bound_text(&on_bounds)
        ));
    }
    text
}

/// Section 4c: the limits beside W. Empty when the study holds none.
pub(super) fn limits(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let Inputs { plan, results, .. } = inputs;
    let mut md = Section::default();
    let Some(outcome) = &results.robust.limits else {
        return Ok(md);
    };
    let robust = &results.robust;
    md.heading(3, "Limits beside W");
    md.paragraph(format!(
        "Every candidate must keep each limit at every one of the {} outer-array conditions (its worst case over them): on the surrogate below the limit minus a margin, then on the simulator below the limit itself. The margin is {:.0} % of the limit, the largest error the output's surrogate made on the hold-out points, or the largest amount by which its worst case of an inner run fell below the simulated one on the crossed design, whichever is largest.",
        plan.outer_conditions().len(),
        100.0 * plan.constraints().margin_share
    ));
    let limit_rows: Vec<Vec<String>> = outcome
        .limits
        .iter()
        .map(|l| {
            vec![
                output_label(&l.output),
                f3(l.max),
                format!(
                    "{} ({})",
                    f3(l.surrogate_error),
                    if l.error_from_holdout {
                        "hold-out"
                    } else {
                        "leave-one-out"
                    }
                ),
                l.crossed_shortfall.map_or_else(|| "–".to_owned(), f3),
                f3(l.margin),
                f3(l.surrogate_bound()),
            ]
        })
        .collect();
    md.table_and_csv(
        "limits.csv",
        &strings(&[
            "limit on",
            "limit",
            "surrogate max |error|",
            "crossed-design worst-case shortfall",
            "margin",
            "surrogate bound",
        ]),
        &limit_rows,
    )?;
    for l in &outcome.limits {
        md.item(vec![
            Span::code(&l.output),
            Span::text(format!(" {} {}: {}.", l.relation(), f3(l.max), l.source)),
        ]);
    }
    let feasible = outcome.inner_feasible.iter().filter(|&&f| f).count();
    md.paragraph(format!(
        "{feasible} of {} inner runs keep every limit on the surrogate; each run's worst case over the outer array:",
        outcome.inner_feasible.len()
    ));
    let crossed = plan.crossed_design();
    let mut header = strings(&["run"]);
    header.extend(plan.factors().control().iter().map(|f| f.short.to_string()));
    header.extend(
        outcome
            .limits
            .iter()
            .map(|l| format!("worst {}", output_label(&l.output))),
    );
    header.push("feasible".to_owned());
    let rows: Vec<Vec<String>> = (0..outcome.inner_worst.len())
        .map(|run| {
            let mut row = vec![format!("T{}", run + 1)];
            row.extend(crossed.inner.values(run).iter().map(|v| format!("{v}")));
            row.extend(outcome.inner_worst[run].iter().map(|w| f3(*w)));
            row.push(
                if outcome.inner_feasible[run] {
                    "yes"
                } else {
                    "no"
                }
                .to_owned(),
            );
            row
        })
        .collect();
    md.table_and_csv("limits_inner.csv", &header, &rows)?;
    for refused in &outcome.refused {
        md.item(vec![
            Span::strong(&refused.candidate),
            Span::text(format!(
                ": the unconstrained choice {} (S/N {:.3} dB) breaks {} on the surrogate, so it is not a candidate.",
                fmt_control(&refused.control),
                refused.sn,
                refused.breaks.join(", ")
            )),
        ]);
    }
    if let Some(binding) = &outcome.binding {
        md.paragraph(binding_sentence(binding));
    }

    // The candidates on the surrogate and on the simulator, side by side.
    // One row per set and limit: the table stays narrow in print whatever
    // the number of limits.
    let header = strings(&[
        "set",
        "limit on",
        "surrogate worst",
        "simulator worst",
        "limit",
        "kept (surrogate / simulator)",
    ]);
    let confirmed = results.limits_confirmed.as_ref();
    let mut rows: Vec<Vec<String>> = Vec::new();
    if let Some(c) = confirmed {
        for (row, set) in c.sets.iter().enumerate() {
            // Row 0 is the initial suspension, which has no surrogate
            // worst case of its own in the decision.
            let surrogate = row
                .checked_sub(1)
                .and_then(|k| outcome.candidate_worst.get(k));
            for (k, limit) in outcome.limits.iter().enumerate() {
                let on_surrogate = surrogate.map(|w| {
                    limit.excess(w[k], limit.surrogate_bound())
                        <= railopt_analysis::feasibility::TOLERANCE
                });
                let on_simulator = limit.excess(c.worst[row][k], limit.max) <= 0.0;
                rows.push(vec![
                    set.clone(),
                    output_label(&limit.output),
                    surrogate.map_or_else(|| "–".to_owned(), |w| f3(w[k])),
                    f3(c.worst[row][k]),
                    f3(limit.max),
                    format!(
                        "{} / {}",
                        on_surrogate.map_or_else(|| "–".to_owned(), yes_no),
                        yes_no(on_simulator)
                    ),
                ]);
            }
        }
    }
    if let Some(c) = confirmed {
        md.paragraph(format!(
            "Worst cases over the {} validation conditions (the outer array), on the surrogate and on the simulator:",
            c.conditions
        ));
        md.table_and_csv("limits_confirmed.csv", &header, &rows)?;
    }
    if let Some(closest) = outcome.closest_limit() {
        trade_off_figure(&mut md, robust, outcome, closest)?;
    }
    Ok(md)
}

/// S/N against the worst case of the limit nearest to binding, for every
/// inner run and candidate, with the limit and the surrogate bound drawn in.
fn trade_off_figure(
    md: &mut Section,
    robust: &railopt_analysis::study::RobustOutcome,
    outcome: &LimitsOutcome,
    closest: usize,
) -> Result<(), ReportError> {
    let limit = &outcome.limits[closest];
    let mut series = vec![Series::new(
        "inner runs (surrogate)",
        outcome.inner_worst.iter().map(|w| w[closest]).collect(),
        robust.analysis.runs.iter().map(|r| r.sn).collect(),
    )];
    series.extend(
        robust
            .candidates
            .iter()
            .zip(&outcome.candidate_worst)
            // Every point at the surrogate's own S/N, so that they compare.
            .map(|(c, w)| Series::new(c.name.clone(), vec![w[closest]], vec![c.surrogate_sn])),
    );
    let markers = [
        Marker {
            name: format!("limit {}", f3(limit.max)),
            x: limit.max,
        },
        Marker {
            name: format!("surrogate bound {}", f3(limit.surrogate_bound())),
            x: limit.surrogate_bound(),
        },
    ];
    md.figure(
        "limits_trade_off.svg",
        "S/N against the limit nearest to binding",
        plot::trade_off(
            &Chart::new(
                format!("S/N against the worst {}", output_name(&limit.output)),
                worst_case_axis(&limit.output),
                "S/N (dB)",
            ),
            &series,
            &markers,
        ),
    )
}
