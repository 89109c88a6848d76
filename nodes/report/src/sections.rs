//! The sections of the report other than Fig. 8, in report order, one
//! function each. Every function reads only the plan and the results and
//! returns its blocks together with the CSV files and figures it owns.

use railopt_analysis::feasibility::LimitsOutcome;
use railopt_analysis::study::{ConditionSet, Sample, StudyResults};
use railopt_analysis::taguchi::ResponseTable;
use railopt_simulator::modes::{Motion, vehicle_modes};
use railopt_simulator::{AirSpring, Load, Simulator, SolverKind};

use super::format::{
    anova_rows, comparison_header, comparison_rows, condition_rows, f3, fmt_control, fmt_origin,
    output_label, response_rows, set_names, strings,
};
use super::history::base_condition;
use super::{Inputs, PAPER_MEAN_IMPROVEMENT_PERCENT, PAPER_RANGE_REDUCTION_PERCENT, Section, Span};
use railopt_study::factors::PAPER_CONTROL;
use railopt_study::study::StudyPlan;

use crate::ReportError;
use crate::plot::{self, Chart, Series};

/// The title and the conclusions: what an engineer asks before anything
/// else, each bullet pointing to the section that backs it.
pub(super) fn conclusions(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let Inputs { plan, results, .. } = inputs;
    let robust = &results.robust;
    let analysis = &robust.analysis;
    let mut md = Section::default();
    let chosen = robust.candidates.first();
    md.heading(1, format!("railopt study report: {}", results.name));
    md.heading(2, "Conclusions");
    if let (Some(chosen), Some(cmp)) = (chosen, results.validation.comparisons.first()) {
        md.item(lead(
            format!("Robust choice ({}):", chosen.name),
            format!(
                " {}. Origin: {}.",
                fmt_control(&chosen.control),
                fmt_origin(&chosen.origin)
            ),
        ));
        md.item(lead(
            "Checked on the simulator",
            format!(
                " at the {} outer-array conditions against the initial suspension ({}): mean W {} → {} ({:+.2} % improvement; the paper reports {PAPER_MEAN_IMPROVEMENT_PERCENT} %), range of W {} → {} ({:+.1} % reduction; the paper reports {PAPER_RANGE_REDUCTION_PERCENT} %).",
                results.validation.conditions.len(),
                fmt_control(&plan.control_values(plan.initial_control())),
                f3(cmp.mean_before),
                f3(cmp.mean_after),
                cmp.mean_improvement_percent,
                f3(cmp.range_before),
                f3(cmp.range_after),
                cmp.range_reduction_percent,
            ),
        ));
    }
    for (candidate, cmp) in robust
        .candidates
        .iter()
        .zip(&results.validation.comparisons)
        .skip(1)
    {
        md.item(vec![
            Span::text("Candidate "),
            Span::strong(&candidate.name),
            Span::text(format!(
                " ({}): mean W {:+.2} %, range {:+.1} % against the initial suspension.",
                fmt_control(&candidate.control),
                cmp.mean_improvement_percent,
                cmp.range_reduction_percent
            )),
        ]);
    }
    if let Some((best, cmp)) = robust
        .candidates
        .iter()
        .zip(&results.validation.comparisons)
        .max_by(|a, b| {
            a.1.mean_improvement_percent
                .total_cmp(&b.1.mean_improvement_percent)
        })
    {
        md.item(lead(
            "Best on the simulator:",
            format!(
                " {} ({:+.2} % mean W at the outer-array conditions).",
                best.name, cmp.mean_improvement_percent
            ),
        ));
    }
    if let Some(chosen) = chosen {
        let bounds = plan.robust_box();
        let names = plan.factors().short_names();
        let at_bound: Vec<&str> = chosen
            .control
            .numbers()
            .iter()
            .zip(&bounds)
            .zip(&names)
            .filter(|((value, (lo, hi)), _)| {
                let tol = 1e-6 * (hi - lo).abs();
                (**value - lo).abs() <= tol || (**value - hi).abs() <= tol
            })
            .map(|(_, name)| name.as_str())
            .collect();
        if !at_bound.is_empty() {
            md.item(lead(
                "The chosen parameters sit on the edge of the design box",
                format!(
                    " in {}: the bounds of the box, not an interior optimum, decide them; widen the levels (within what the standard allows) to see whether the trend goes on.",
                    at_bound.join(", ")
                ),
            ));
        }
    }
    if let Some(limits) = &robust.limits {
        md.item(limits_conclusion(results, limits));
    }
    if let Some(extra) = &results.extra_validation {
        for (candidate, cmp) in robust.candidates.iter().zip(&extra.comparisons) {
            md.item(vec![
                Span::text(format!(
                    "At {} further running conditions not used in the design, ",
                    extra.conditions.len()
                )),
                Span::strong(&candidate.name),
                Span::text(format!(
                    ": mean W {:+.2} %, range {:+.1} %.",
                    cmp.mean_improvement_percent, cmp.range_reduction_percent
                )),
            ]);
        }
    }
    let metrics = &results.surrogate.metrics;
    md.item(lead(
        "Surrogate honesty:",
        format!(
            " leave-one-out RMSE {:.4} (Q² {:.3}){}{}.",
            metrics.loo_rmse,
            metrics.loo_q2,
            metrics.holdout.as_ref().map_or(String::new(), |h| format!(
                ", hold-out RMSE {:.4} (R² {:.3}, {} points)",
                h.rmse, h.r2, h.n
            )),
            results.truth.as_ref().map_or(String::new(), |t| format!(
                ", and against the simulator on all {} crossed-design points RMSE {:.4}, max error {:.4}, Kendall τ of the S/N ranking {:.3}",
                results.extrapolation.points_total, t.rmse, t.max_abs, t.kendall_tau_sn
            ))
        ),
    ));
    if let Some(truth) = &results.truth {
        let same = |agrees: bool| if agrees { "same" } else { "different" };
        md.item(lead(
            "Does the optimum survive the truth check?",
            format!(
                " Best inner run: surrogate T{}, simulator T{} ({}). Main-effects optimum levels: {}.",
                analysis.best_run + 1,
                truth.analysis.best_run + 1,
                same(truth.best_run_agrees),
                same(truth.main_effects_agrees)
            ),
        ));
    }
    let ex = &results.extrapolation;
    if ex.points_outside > 0 {
        md.item(vec![
            Span::strong("Extrapolation:"),
            Span::text(format!(
                " {} of {} crossed-design points lie outside the surrogate's training box (in {}). Set ",
                ex.points_outside,
                ex.points_total,
                ex.factors_outside.join(", ")
            )),
            Span::code("training.span = \"robust-box\""),
            Span::text(" to train over the whole robust-design box."),
        ]);
    } else {
        md.item(lead(
            "Extrapolation:",
            " none; every crossed-design point lies inside the training box.",
        ));
    }
    if let Some(top) = robust
        .noise_anova
        .rows
        .iter()
        .max_by(|a, b| a.percent.total_cmp(&b.percent))
    {
        md.item(lead(
            "Which running condition drives W:",
            format!(
                " {} ({:.1} % of the variation of mean W over the outer array).",
                top.source, top.percent
            ),
        ));
    }
    if let Some(mc) = &results.montecarlo
        && let (Some(initial), Some(chosen)) = (mc.sets.first(), mc.sets.get(1))
        && let Some(paired) = &chosen.vs_initial
    {
        md.item(lead(
            "Robustness measured directly",
            format!(
                " (section 9, {} sampled conditions, each on its own track): {} has mean W {} → {} (paired difference {:+.3}, 95 % CI [{:+.3}, {:+.3}], better in {:.0} % of the samples), P(W > {}) {:.1} % → {:.1} %; Taguchi's ranking of the candidates {} under the Monte Carlo mean.",
                chosen.runs,
                chosen.name,
                f3(initial.mean_w),
                f3(chosen.mean_w),
                paired.mean_difference,
                paired.mean_difference_ci.low,
                paired.mean_difference_ci.high,
                100.0 * paired.share_better,
                mc.limit_w,
                100.0 * initial.p_exceed,
                100.0 * chosen.p_exceed,
                if mc.mean_ranking_holds() {
                    "holds"
                } else {
                    "does not hold"
                },
            ),
        ));
    }
    if !results.failures.is_empty() {
        md.item(lead(
            format!("{} simulations failed", results.failures.len()),
            "; see the end of the report.",
        ));
    }
    Ok(md)
}

/// The Conclusions' bullet on the limits: how many inner runs keep them,
/// whether the simulator confirms every candidate, and what binds.
fn limits_conclusion(results: &StudyResults, limits: &LimitsOutcome) -> Vec<Span> {
    let feasible = limits.inner_feasible.iter().filter(|&&f| f).count();
    let names: Vec<String> = limits
        .limits
        .iter()
        .map(|l| format!("{} {} {}", output_label(&l.output), l.relation(), f3(l.max)))
        .collect();
    let mut text = format!(
        " ({}): {feasible} of {} inner runs keep them on the surrogate with a margin",
        names.join(", "),
        limits.inner_feasible.len()
    );
    if let Some(confirmed) = &results.limits_confirmed {
        let broken: Vec<&str> = confirmed
            .sets
            .iter()
            .zip(&confirmed.feasible)
            .skip(1)
            .filter(|(_, ok)| !**ok)
            .map(|(name, _)| name.as_str())
            .collect();
        if broken.is_empty() {
            text.push_str(&format!(
                "; the simulator confirms every candidate at the {} validation conditions",
                confirmed.conditions
            ));
        } else {
            text.push_str(&format!(
                "; on the simulator {} break a limit at the validation conditions",
                broken.join(", ")
            ));
        }
        if confirmed.feasible.first() == Some(&false) {
            text.push_str(" (so does the initial suspension)");
        }
    }
    text.push('.');
    if let Some(binding) = &limits.binding {
        text.push(' ');
        text.push_str(&super::limits::binding_sentence(binding));
    }
    lead("Limits beside W", text)
}

/// A list item that opens with its point in bold.
fn lead(point: impl Into<String>, rest: impl Into<String>) -> Vec<Span> {
    vec![Span::strong(point), Span::text(rest)]
}

/// Where the track band's long end comes from, and up to which speed it
/// excites the whole ride band.
fn track_band_source(settings: &railopt_simulator::SimSettings) -> String {
    let covered_kmh = settings.ride.min_frequency_hz * settings.track.max_wavelength_m * 3.6;
    let reach = format!(
        "{} Hz reached up to {covered_kmh:.0} km/h",
        settings.ride.min_frequency_hz
    );
    if settings.track.max_wavelength_m == railopt_simulator::DEFAULT_MAX_WAVELENGTH_M {
        format!(
            "the default band: the ride band's {reach}, EN 13848-1's band D3 for high-speed lines included"
        )
    } else {
        format!("set by the study; the ride band's {reach}")
    }
}

/// Section 1: the settings and designs of the study.
pub(super) fn what_was_run(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let Inputs { plan, results, .. } = inputs;
    let settings = &plan.config.settings;
    let mut md = Section::default();
    md.heading(2, "1. What was run");
    md.table(
        &strings(&["item", "value"]),
        &[
            vec!["simulations".into(), results.simulations.to_string()],
            vec![
                "vehicle model".into(),
                match &plan.simulator {
                    Simulator::Builtin => format!(
                        "built-in, {} car body, {} solver",
                        settings.model.label(),
                        settings.solver.label()
                    ),
                    Simulator::External(spec) => format!(
                        "external (railopt-job/1, {}): `{}`",
                        spec.mode.label(),
                        spec.command.join(" ")
                    ),
                },
            ],
            vec![
                "track".into(),
                format!(
                    "{}, wavelengths {}–{} m ({}), section {} m, seed {}",
                    settings.track.spectrum.label(),
                    settings.track.min_wavelength_m,
                    settings.track.max_wavelength_m,
                    track_band_source(settings),
                    settings.track.section_length_m,
                    settings.track.seed
                ),
            ],
            vec![
                "roll and curves".into(),
                format!(
                    "anti-roll bar {} kN·m/rad per bogie beside the air springs, the car body's weight above them destabilising (m·g·(h_cg − h_s)); curves: {}",
                    plan.config.vehicle.anti_roll_bar_knm_per_rad,
                    railopt_simulator::curve::RAMP_NOTE
                ),
            ],
            vec![
                "ride index".into(),
                format!(
                    "{}, {} window {} s, overlap {}, {}–{} Hz; per point the {} of the {} windows of a {} s record (the same at every speed); W = max(front, rear), 1 m off the centreline",
                    settings.ride.method.label(),
                    settings.ride.window.label(),
                    settings.ride.window_s,
                    settings.ride.overlap,
                    settings.ride.min_frequency_hz,
                    settings.ride.max_frequency_hz,
                    settings.ride.statistic.name(),
                    railopt_simulator::ride::windows_in(&settings.ride, settings.record_s),
                    settings.record_s
                ),
            ],
            vec![
                "time step / output rate / warm-up".into(),
                match settings.solver {
                    // The hybrid starts in the periodic steady state.
                    SolverKind::Hybrid => format!(
                        "{} s (curve part) / {} Hz / none (periodic steady state)",
                        settings.time_step_s, settings.sample_rate_hz
                    ),
                    SolverKind::Time => format!(
                        "{} s / {} Hz / {} s",
                        settings.time_step_s, settings.sample_rate_hz, settings.warmup_s
                    ),
                    SolverKind::Freq => format!(
                        "– / {} Hz / none (periodic steady state)",
                        settings.sample_rate_hz
                    ),
                },
            ],
            vec![
                "training design".into(),
                format!(
                    "{} ({} runs) + {} hold-out points",
                    plan.training_design_name(),
                    results.training.len(),
                    results.holdout.len()
                ),
            ],
            vec![
                "crossed design".into(),
                format!(
                    "inner {} × outer {} = {} combinations",
                    plan.crossed_design().inner.array_name(),
                    plan.crossed_design().outer.array_name(),
                    results.extrapolation.points_total
                ),
            ],
        ],
    );
    Ok(md)
}

/// What the training table's columns are in: the load's share and the
/// radius' metres, as the paper's table has them, and the unit of every
/// further factor that has one (the paper's suspension parameters and
/// speed are in the units its tables use).
fn units_sentence(plan: &StudyPlan) -> String {
    let mut parts = Vec::new();
    for factor in plan.factors().all() {
        match factor.name.as_str() {
            "load" => {
                parts.push("Load is the share of the passenger capacity (0, 0.5, 1)".to_owned())
            }
            "radius_m" => parts.push("radius in m".to_owned()),
            name if PAPER_CONTROL.contains(&name)
                || name == "speed_kmh"
                || factor.unit.is_empty() => {}
            _ => parts.push(format!("{} in {}", factor.short, factor.unit)),
        }
    }
    if parts.is_empty() {
        return "Every factor in the unit of its name.".to_owned();
    }
    let mut sentence = parts.join("; ");
    sentence.push('.');
    sentence
}

/// The outputs a sample table shows: W at the car's three points, or the
/// objective when it is another output.
fn sample_outputs(plan: &StudyPlan) -> Vec<String> {
    if plan.objective().is_w() {
        strings(&["w", "w_front", "w_rear"])
    } else {
        vec![plan.objective().output.clone()]
    }
}

fn sample_header(plan: &StudyPlan) -> Vec<String> {
    let mut header = strings(&["run"]);
    header.extend(plan.factors().short_names());
    header.extend(sample_outputs(plan));
    header
}

fn sample_rows(plan: &StudyPlan, samples: &[Sample]) -> Vec<Vec<String>> {
    let outputs = sample_outputs(plan);
    samples
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let mut row = vec![(k + 1).to_string()];
            row.extend(s.inputs.iter().map(|v| format!("{v}")));
            // An external model may not report the bogie points.
            row.extend(
                outputs
                    .iter()
                    .map(|name| s.ride.value(name).map_or_else(|| "–".to_owned(), f3)),
            );
            row
        })
        .collect()
}

/// Section 2: the training samples (the paper's Table 3), and the hold-out
/// samples as a CSV file only.
pub(super) fn training_samples(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let results = inputs.results;
    let mut md = Section::default();
    let header = sample_header(inputs.plan);
    md.heading(2, "2. Training samples (the paper's Table 3)");
    md.paragraph(units_sentence(inputs.plan));
    let plan = inputs.plan;
    md.table_and_csv(
        "training.csv",
        &header,
        &sample_rows(plan, &results.training),
    )?;
    md.csv("holdout.csv", &header, &sample_rows(plan, &results.holdout))?;
    Ok(md)
}

/// Section 3: the fitted surrogate, its honest errors, and the scatter of
/// its predictions against the simulator (hold-out and crossed design).
pub(super) fn surrogate(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let results = inputs.results;
    let metrics = &results.surrogate.metrics;
    let mut md = Section::default();
    md.heading(2, "3. Surrogate");
    let mut rows = vec![
        vec![
            "kernel, shape c".into(),
            format!(
                "{}, c = {:.4} (unit-box coordinates)",
                results.surrogate.kernel.label(),
                results.surrogate.shape
            ),
        ],
        vec![
            "condition number".into(),
            format!("{:.3e}", metrics.condition_number),
        ],
        vec!["LOO RMSE".into(), format!("{:.4}", metrics.loo_rmse)],
        vec!["LOO Q²".into(), format!("{:.4}", metrics.loo_q2)],
        vec![
            "LOO max |error|".into(),
            format!("{:.4}", metrics.loo_max_abs),
        ],
    ];
    if let Some(h) = &metrics.holdout {
        rows.push(vec!["hold-out RMSE".into(), format!("{:.4}", h.rmse)]);
        rows.push(vec!["hold-out R²".into(), format!("{:.4}", h.r2)]);
        rows.push(vec![
            "hold-out max |error|".into(),
            format!("{:.4}", h.max_abs),
        ]);
    }
    md.table(&strings(&["metric", "value"]), &rows);
    md.paragraph(
        "R² on the training points is not reported: an interpolant reproduces them exactly.",
    );
    let mut predicted = Vec::new();
    let mut actual = Vec::new();
    let mut groups = Vec::new();
    if let Some(h) = &metrics.holdout {
        predicted.extend(&h.predicted);
        actual.extend(&h.actual);
        groups.extend(std::iter::repeat_n(
            "hold-out".to_owned(),
            h.predicted.len(),
        ));
    }
    if let Some(t) = &results.truth {
        for (s, sim) in results
            .robust
            .surrogate_w
            .iter()
            .flatten()
            .zip(t.simulated_w.iter().flatten())
        {
            // A failed simulation has no point to draw.
            if sim.is_finite() {
                predicted.push(*s);
                actual.push(*sim);
                groups.push("crossed design".to_owned());
            }
        }
    }
    if !predicted.is_empty() {
        md.figure(
            "surrogate_vs_simulator.svg",
            "surrogate vs simulator",
            plot::scatter_predicted_actual(
                &Chart::new("Surrogate against simulator", "simulated W", "predicted W"),
                &predicted,
                &actual,
                Some(&groups),
            ),
        )?;
    }
    Ok(md)
}

/// Section 4, first part: the crossed design on the surrogate (the paper's
/// Table 5) and its mean and S/N per inner run (Fig. 6).
pub(super) fn crossed_surrogate(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let Inputs { plan, results, .. } = inputs;
    let robust = &results.robust;
    let analysis = &robust.analysis;
    let crossed = plan.crossed_design();
    let outer = plan.outer_conditions().len();
    let mut md = Section::default();
    md.heading(2, "4. Robust design on the surrogate (the paper's Table 5)");
    md.paragraph(format!(
        "Outer conditions S1…S{outer} are listed in section 7."
    ));
    let mut header = strings(&["run"]);
    header.extend(plan.factors().control().iter().map(|f| f.short.to_string()));
    header.extend((1..=outer).map(|k| format!("S{k}")));
    header.extend(strings(&["mean", "S/N"]));
    let rows: Vec<Vec<String>> = (0..crossed.inner.runs().len())
        .map(|run| {
            let mut row = vec![format!("T{}", run + 1)];
            row.extend(crossed.inner.values(run).iter().map(|v| format!("{v}")));
            row.extend(robust.surrogate_w[run].iter().map(|w| f3(*w)));
            row.push(f3(analysis.runs[run].mean));
            row.push(f3(analysis.runs[run].sn));
            row
        })
        .collect();
    md.table_and_csv("crossed_surrogate.csv", &header, &rows)?;
    let mean: Vec<f64> = analysis.runs.iter().map(|r| r.mean).collect();
    let sn: Vec<f64> = analysis.runs.iter().map(|r| r.sn).collect();
    md.figure(
        "fig6_mean_sn.svg",
        "mean and S/N",
        plot::dual_axis_runs(
            &Chart::new(
                "Mean and S/N over the inner runs (surrogate)",
                "inner run",
                "mean W",
            ),
            &mean,
            &sn,
        ),
    )?;
    Ok(md)
}

/// A response table with its main-effects figure; `key` names both files
/// (`response_{key}.csv`, `main_effects_{key}.svg`).
fn response_section(
    inputs: Inputs<'_>,
    title: &str,
    table: &ResponseTable,
    key: &str,
    axis: &str,
) -> Result<Section, ReportError> {
    let inner = &inputs.plan.crossed_design().inner;
    let mut md = Section::default();
    let (header, rows) = response_rows(table);
    md.heading(3, title);
    md.table_and_csv(&format!("response_{key}.csv"), &header, &rows)?;
    let factors: Vec<(String, Vec<String>, Vec<f64>)> = table
        .factors
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let labels = inner.factors()[k]
                .levels
                .iter()
                .map(|l| l.display())
                .collect();
            (f.name.clone(), labels, f.level_means.clone())
        })
        .collect();
    let figure = format!("main_effects_{key}.svg");
    md.figure(
        &figure,
        "main effects",
        plot::main_effects(&format!("Main effects: {title}"), &factors, axis),
    )?;
    Ok(md)
}

/// Section 4: the S/N response table and its main effects.
pub(super) fn sn_response(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let table = &inputs.results.robust.analysis.sn_table;
    response_section(inputs, "S/N response table (dB)", table, "sn", "S/N (dB)")
}

/// Section 4: the mean response table and its main effects.
pub(super) fn mean_response(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let table = &inputs.results.robust.analysis.mean_table;
    response_section(inputs, "Mean response table (W)", table, "mean", "mean W")
}

/// Section 4: the ANOVA of the inner runs' S/N.
pub(super) fn sn_anova(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let mut md = Section::default();
    let (header, rows) = anova_rows(&inputs.results.robust.analysis.anova);
    md.heading(
        3,
        format!(
            "ANOVA of S/N (effects under {} % pooled into error)",
            inputs.plan.config.robust.pool_below_percent
        ),
    );
    md.table_and_csv("anova_sn.csv", &header, &rows)?;
    Ok(md)
}

/// Section 4: which running condition drives W, the curve radius first:
/// a linear vertical model cannot make it act, so it is pooled.
pub(super) fn noise_anova(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let mut md = Section::default();
    let anova = &inputs.results.robust.noise_anova;
    md.heading(3, "Noise factors: ANOVA of the mean W per outer condition");
    // What the built-in model makes of the curve radius; said only where
    // it runs the study and the radius is one of its noise factors.
    let radius_is_noise = inputs
        .plan
        .factors()
        .noise()
        .iter()
        .any(|f| f.name == "radius_m");
    if inputs.plan.simulator == Simulator::Builtin && radius_is_noise {
        md.paragraph_spans(vec![
            Span::strong("Curve radius cannot change W in this model."),
            Span::text(
                " In a linear vertical model the radius acts only through the cant: the transition's cant gradient is the cant rate over the design speed whatever the radius, and the circular curve is a static offset that the ride windows remove with their mean. What radius seems to explain is residual scatter, so it is pooled into the error below. The paper's own Table 3 shows no clear radius effect either: its radius means are not monotonic, and the residual scatter is as large as any main effect.",
            ),
        ]);
    }
    let pooled = &anova.error.pooled_sources;
    if !pooled.is_empty() {
        let shares: Vec<String> = anova
            .rows
            .iter()
            .filter(|row| row.pooled)
            .map(|row| format!("{} {:.1} %", row.source, row.percent))
            .collect();
        md.paragraph(format!(
            "Pooled into the error: {} of the variation of mean W (the rows marked pooled).",
            shares.join(", ")
        ));
    }
    let (header, rows) = anova_rows(anova);
    md.table_and_csv("anova_noise.csv", &header, &rows)?;
    Ok(md)
}

/// Section 4: natural frequency and damping ratio of the rigid modes for
/// the initial suspension and every candidate, empty and fully loaded,
/// from the built-in model's state matrix.
pub(super) fn modes(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let Inputs { plan, results, .. } = inputs;
    let mut md = Section::default();
    md.heading(3, "Modes of the initial and the chosen suspensions");
    if let Simulator::External(_) = &plan.simulator {
        md.paragraph(
            "The study ran an external model; the built-in model's modes would not describe it, so none are given.",
        );
        return Ok(md);
    }
    let config = &plan.config;
    // Each set's own vehicle and suspension: a control factor may be a
    // vehicle parameter.
    let mut sets = vec![("initial".to_owned(), plan.initial_control().to_vec())];
    sets.extend(
        results
            .robust
            .candidates
            .iter()
            .map(|c| (c.name.clone(), c.control.numbers())),
    );
    let suspensions = sets
        .into_iter()
        .map(|(name, control)| Ok((name, plan.case_at_base(&control)?)))
        .collect::<Result<Vec<_>, ReportError>>()?;
    // The CSV keeps a column per figure; the report's table puts a set's
    // three figures in one cell, so that four sets fit a printed page.
    let mut csv_header = strings(&["mode", "load"]);
    let mut header = strings(&["mode", "load"]);
    for (name, _) in &suspensions {
        csv_header.push(format!("{name} f_n (Hz)"));
        csv_header.push(format!("{name} f_d (Hz)"));
        csv_header.push(format!("{name} ζ"));
        header.push(format!("{name}: f_n / f_d (Hz) / ζ"));
    }
    let mut csv_rows = Vec::new();
    let mut rows = Vec::new();
    for load in [Load::No, Load::Full] {
        let per_suspension = suspensions
            .iter()
            .map(|(_, case)| {
                vehicle_modes(&case.vehicle, &case.suspension, load, config.settings.model)
            })
            .collect::<Result<Vec<_>, _>>()?;
        for motion in Motion::ALL {
            if per_suspension
                .iter()
                .all(|modes| modes.iter().all(|m| m.motion != motion))
            {
                continue;
            }
            let mut csv_row = vec![motion.label().to_owned(), load.name().to_owned()];
            let mut row = csv_row.clone();
            for modes in &per_suspension {
                let figures = match modes.iter().find(|m| m.motion == motion) {
                    Some(m) => [
                        format!("{:.2}", m.natural_frequency_hz),
                        match m.damped_frequency_hz {
                            Some(f) => format!("{f:.2}"),
                            None => "overdamped".to_owned(),
                        },
                        format!("{:.3}", m.damping_ratio),
                    ],
                    None => ["–".to_owned(), "–".to_owned(), "–".to_owned()],
                };
                row.push(figures.join(" / "));
                csv_row.extend(figures);
            }
            rows.push(row);
            csv_rows.push(csv_row);
        }
    }
    md.paragraph(format!(
        "Per mode: the undamped natural frequency f_n (an eigenvalue of K φ = ω² M φ, the figure of a data sheet), the damped frequency f_d = Im λ/2π at which it oscillates and the damping ratio ζ = −Re λ/|λ|, λ its eigenvalue of the state matrix; a mode with ζ ≥ 1 is overdamped and does not oscillate. The bogies' bounce is given as both its modes, in phase (with the car body's bounce) and anti-phase (with its pitch). {} car body, air springs {}, anti-roll bar {} kN·m/rad per bogie.",
        match config.settings.model {
            railopt_simulator::ModelKind::Rigid => "Rigid",
            railopt_simulator::ModelKind::Flexible => "Flexible",
        },
        match config.vehicle.air_spring {
            AirSpring::ConstantStiffness => "of constant stiffness",
            AirSpring::ConstantFrequency => "levelled (stiffness scaled with the body mass)",
        },
        config.vehicle.anti_roll_bar_knm_per_rad
    ));
    md.table(&header, &rows);
    md.csv("modes.csv", &csv_header, &csv_rows)?;
    Ok(md)
}

/// Section 4: the candidates and the continuous search.
pub(super) fn candidates(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let robust = &inputs.results.robust;
    let mut md = Section::default();
    md.heading(3, "Candidates");
    let rows: Vec<Vec<String>> = robust
        .candidates
        .iter()
        .map(|c| {
            vec![
                c.name.clone(),
                fmt_control(&c.control),
                f3(c.predicted_sn),
                c.predicted_by.label().to_owned(),
                f3(c.surrogate_sn),
                f3(c.predicted_mean),
                fmt_origin(&c.origin),
                c.same_as.join(", "),
            ]
        })
        .collect();
    md.table(
        &strings(&[
            "candidate",
            "parameters",
            "predicted S/N",
            "predicted by",
            "surrogate S/N at the point",
            "predicted mean W",
            "origin",
            "same as",
        ]),
        &rows,
    );
    if let Some(c) = &robust.continuous {
        let analysis = &robust.analysis;
        md.paragraph(format!(
            "The continuous search used {} surrogate evaluations and reached S/N {:.3} dB (mean W {:.3}) against {:.3} dB for the best-run candidate.",
            c.evaluations,
            c.sn,
            c.mean,
            robust
                .candidates
                .first()
                .map_or(analysis.runs[analysis.best_run].sn, |best| best.surrogate_sn)
        ));
    }
    Ok(md)
}

/// Section 5: the crossed design on the simulator against the surrogate.
/// Empty when the study skipped the truth check.
pub(super) fn truth_check(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let Inputs { plan, results, .. } = inputs;
    let mut md = Section::default();
    let Some(truth) = &results.truth else {
        return Ok(md);
    };
    let analysis = &results.robust.analysis;
    let levels = |levels: &[usize]| {
        levels
            .iter()
            .map(|l| (l + 1).to_string())
            .collect::<Vec<_>>()
            .join("-")
    };
    md.heading(2, "5. Truth check: the crossed design on the simulator");
    md.table(
        &strings(&["measure", "value"]),
        &[
            vec![
                "RMSE surrogate − simulator".into(),
                format!("{:.4}", truth.rmse),
            ],
            vec!["max |error|".into(), format!("{:.4}", truth.max_abs)],
            vec!["R² (simulator as truth)".into(), format!("{:.4}", truth.r2)],
            vec![
                "Kendall τ-b of S/N per inner run".into(),
                format!("{:.3}", truth.kendall_tau_sn),
            ],
            vec![
                "best run (surrogate / simulator)".into(),
                format!(
                    "T{} / T{}",
                    analysis.best_run + 1,
                    truth.analysis.best_run + 1
                ),
            ],
            vec![
                "main-effects levels (surrogate / simulator)".into(),
                format!(
                    "{} / {}",
                    levels(&analysis.main_effects_optimum.levels),
                    levels(&truth.analysis.main_effects_optimum.levels)
                ),
            ],
        ],
    );
    let mut header = strings(&["run"]);
    header.extend((1..=plan.outer_conditions().len()).map(|k| format!("S{k}")));
    header.extend(strings(&["mean", "S/N"]));
    let rows: Vec<Vec<String>> = truth
        .simulated_w
        .iter()
        .enumerate()
        .map(|(run, ws)| {
            let mut row = vec![format!("T{}", run + 1)];
            row.extend(ws.iter().map(|w| f3(*w)));
            row.push(f3(truth.analysis.runs[run].mean));
            row.push(f3(truth.analysis.runs[run].sn));
            row
        })
        .collect();
    md.table_and_csv("crossed_simulated.csv", &header, &rows)?;
    Ok(md)
}

/// Section 6: where the crossed design leaves the surrogate's training box.
pub(super) fn extrapolation(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let ex = &inputs.results.extrapolation;
    let mut md = Section::default();
    md.heading(2, "6. Extrapolation");
    let rows: Vec<Vec<String>> = ex
        .factors
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let (tl, th) = ex.training_box[k];
            let (rl, rh) = ex.robust_box[k];
            vec![
                name.clone(),
                format!("{tl} – {th}"),
                format!("{rl} – {rh}"),
                if ex.factors_outside.contains(name) {
                    "outside"
                } else {
                    "inside"
                }
                .to_owned(),
            ]
        })
        .collect();
    md.table(
        &strings(&[
            "input",
            "training box",
            "robust-design box",
            "crossed design",
        ]),
        &rows,
    );
    md.paragraph(format!(
        "{} of {} crossed-design points lie outside the training box.",
        ex.points_outside, ex.points_total
    ));
    Ok(md)
}

/// W per condition of a set (also as `csv`) and the comparison table.
fn condition_set_tables(
    md: &mut Section,
    set: &ConditionSet,
    inputs: Inputs<'_>,
    csv: &str,
) -> Result<(), ReportError> {
    let (header, rows) = condition_rows(
        set,
        inputs.plan.factors().noise(),
        &set_names(inputs.results),
    );
    md.table_and_csv(csv, &header, &rows)?;
    md.table(&comparison_header(), &comparison_rows(set, inputs.results));
    Ok(())
}

/// Section 7: the candidates against the initial suspension on the
/// simulator at the outer-array conditions (the paper's Table 7, Fig. 7).
pub(super) fn validation(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let results = inputs.results;
    let set = &results.validation;
    let mut md = Section::default();
    md.heading(2, "7. Validation on the simulator (the paper's Table 7)");
    condition_set_tables(&mut md, set, inputs, "validation.csv")?;
    md.paragraph(format!(
        "The paper reports a {PAPER_MEAN_IMPROVEMENT_PERCENT} % mean improvement and a {PAPER_RANGE_REDUCTION_PERCENT} % range reduction for its choice."
    ));
    let categories: Vec<String> = (1..=set.conditions.len())
        .map(|k| format!("S{k}"))
        .collect();
    let mut series = vec![Series::new("initial", Vec::new(), set.initial.clone())];
    for (name, w) in set_names(results).iter().skip(1).zip(&set.candidates) {
        series.push(Series::new(name.clone(), Vec::new(), w.clone()));
    }
    md.figure(
        "fig7_validation.svg",
        "validation",
        plot::grouped_bars(
            &Chart::new("W at the outer-array conditions", "condition", "W"),
            &categories,
            &series,
        ),
    )?;
    Ok(md)
}

/// Section 7: the same comparison at conditions the design did not use.
/// Empty when the study has no second set.
pub(super) fn second_set(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let mut md = Section::default();
    if let Some(extra) = &inputs.results.extra_validation {
        md.heading(
            3,
            format!(
                "Second set: {} running conditions not used in the design",
                extra.conditions.len()
            ),
        );
        condition_set_tables(&mut md, extra, inputs, "extra_validation.csv")?;
    }
    Ok(md)
}

/// Section 8: one-at-a-time noise sweeps around the base condition (the
/// paper's Fig. 9), one figure per swept variable and one table of all.
pub(super) fn sweeps(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let Inputs { plan, results, .. } = inputs;
    let names = set_names(results);
    let mut md = Section::default();
    md.heading(
        2,
        format!(
            "8. Noise sweeps around {} (the paper's Fig. 9)",
            base_condition(plan)
        ),
    );
    let mut rows = Vec::new();
    for sweep in &results.sweeps {
        let label = sweep.variable.as_str();
        let unit = plan
            .factors()
            .noise()
            .iter()
            .find(|f| f.short == sweep.variable)
            .map_or("", |f| f.unit);
        let file = format!("fig9_{label}.svg");
        if sweep.values.is_empty() {
            continue;
        }
        let mut series = vec![Series::new(
            "initial",
            sweep.values.clone(),
            sweep.initial.clone(),
        )];
        for (name, w) in names.iter().skip(1).zip(&sweep.candidates) {
            series.push(Series::new(name.clone(), sweep.values.clone(), w.clone()));
        }
        md.figure(
            &file,
            &format!("{label} sweep"),
            plot::line_chart(
                &Chart::new(
                    format!("W against {label}"),
                    format!("{label} ({unit})"),
                    "W",
                ),
                &series,
                true,
            ),
        )?;
        for (k, value) in sweep.values.iter().enumerate() {
            let mut row = vec![label.to_owned(), format!("{value}"), f3(sweep.initial[k])];
            row.extend(sweep.candidates.iter().map(|w| f3(w[k])));
            rows.push(row);
        }
    }
    let mut header = strings(&["variable", "value"]);
    header.extend(names.iter().map(|n| format!("W {n}")));
    md.table_and_csv("sweeps.csv", &header, &rows)?;
    Ok(md)
}

/// The jobs that failed on a worker. Empty when none did.
pub(super) fn failures(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let results = inputs.results;
    let mut md = Section::default();
    if !results.failures.is_empty() {
        md.heading(2, "Failed simulations");
        let rows: Vec<Vec<String>> = results
            .failures
            .iter()
            .map(|f| vec![f.job.to_string(), f.stage.to_string(), f.reason.clone()])
            .collect();
        md.table(&strings(&["job", "stage", "reason"]), &rows);
    }
    Ok(md)
}

/// Where the numbers are, and which parameter set each name stands for.
pub(super) fn footer(inputs: Inputs<'_>) -> Result<Section, ReportError> {
    let mut md = Section::default();
    let sets: Vec<String> = set_names(inputs.results)
        .into_iter()
        .map(|n| {
            if n == "initial" {
                format!(
                    "initial = {}",
                    fmt_control(&inputs.plan.control_values(inputs.plan.initial_control()))
                )
            } else {
                n
            }
        })
        .collect();
    md.rule();
    md.paragraph_spans(vec![
        Span::text("Every number above is also in "),
        Span::code("results.json"),
        Span::text(format!(
            "; every table is also a CSV file beside this report. Parameter sets: {}.",
            sets.join("; ")
        )),
    ]);
    Ok(md)
}
