//! The study report: `report.md`, `results.json`, one CSV per table and
//! the SVG figures, rendered from [`StudyResults`] as in-memory files.
//!
//! Rendering is pure: the node adapter writes the files (atomically). The
//! only simulations here are the two floor-acceleration histories of the
//! paper's Fig. 8, run in-process because they are two runs and their
//! samples are too many for a result message; they come from the same
//! deterministic simulator as every other number.

use std::fmt::Write as _;

use railopt_planner::study::{SURROGATE_FACTORS, StudyPlan, SweepVariable};
use railopt_simulator::ride::{Direction, b_weighting};
use railopt_simulator::{History, RunCondition, Suspension};
use realfft::RealFftPlanner;

use crate::AnalysisError;
use crate::plot::{self, Chart, Series};
use crate::study::{ConditionSet, StudyResults};
use crate::taguchi::ResponseTable;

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

/// The floor-acceleration history of one parameter set at the sweep base
/// condition (the paper's S11).
#[derive(Clone, Debug)]
pub struct NamedHistory {
    /// Parameter-set name.
    pub name: String,
    /// The history.
    pub history: History,
}

fn plot_error(error: plot::PlotError) -> AnalysisError {
    AnalysisError::Report {
        reason: error.to_string(),
    }
}

/// Simulates the histories of Fig. 8: the initial suspension and the first
/// candidate at the sweep base condition.
pub fn histories(
    plan: &StudyPlan,
    results: &StudyResults,
) -> Result<Vec<NamedHistory>, AnalysisError> {
    let s = &plan.config.sweeps;
    let condition = RunCondition {
        speed_kmh: s.base_speed_kmh,
        load: s.base_load,
        radius_m: Some(s.base_radius_m),
    };
    let mut sets = vec![("initial".to_owned(), plan.config.initial)];
    if let Some(first) = results.robust.candidates.first() {
        sets.push((first.name.clone(), first.suspension));
    }
    sets.into_iter()
        .map(|(name, suspension)| {
            let checked = plan.case(suspension, condition).check()?;
            let (_, history) = checked.run_with_history()?;
            Ok(NamedHistory { name, history })
        })
        .collect()
}

/// Averaged one-sided amplitude spectrum (Hann windows with amplitude
/// correction, 50 % overlap), the view in which the Sperling index weighs
/// each frequency. Returns (frequency, amplitude) pairs above 0.
pub fn amplitude_spectrum(
    signal: &[f64],
    rate_hz: f64,
    window_s: f64,
) -> Result<(Vec<f64>, Vec<f64>), AnalysisError> {
    let n = ((window_s * rate_hz).round() as usize).min(signal.len());
    if n < 8 {
        return Err(AnalysisError::Report {
            reason: "signal too short for a spectrum".to_owned(),
        });
    }
    let hann: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
        .collect();
    let gain: f64 = hann.iter().sum::<f64>() / n as f64;
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(n);
    let mut input = fft.make_input_vec();
    let mut output = fft.make_output_vec();
    let bins = output.len();
    let mut sum = vec![0.0; bins];
    let mut windows = 0usize;
    let step = (n / 2).max(1);
    let mut start = 0;
    while start + n <= signal.len() {
        for (slot, (x, w)) in input
            .iter_mut()
            .zip(signal[start..start + n].iter().zip(&hann))
        {
            *slot = x * w;
        }
        fft.process(&mut input, &mut output)
            .map_err(|error| AnalysisError::Report {
                reason: error.to_string(),
            })?;
        for (acc, value) in sum.iter_mut().zip(&output) {
            *acc += 2.0 * value.norm() / (n as f64 * gain);
        }
        windows += 1;
        start += step;
    }
    let df = rate_hz / n as f64;
    let (freq, amp): (Vec<f64>, Vec<f64>) = (1..bins)
        .map(|k| (k as f64 * df, sum[k] / windows as f64))
        .unzip();
    Ok((freq, amp))
}

fn fmt_suspension(s: &Suspension) -> String {
    format!(
        "Kpz {:.1} kN/m, Cpz {:.2} kN·s/m, Ksz {:.1} kN/m, Csz {:.2} kN·s/m",
        s.kpz_kn_per_m, s.cpz_kns_per_m, s.ksz_kn_per_m, s.csz_kns_per_m
    )
}

fn fmt_condition(c: &RunCondition) -> String {
    format!(
        "{:.0} km/h, {} load, R {}",
        c.speed_kmh,
        c.load.name(),
        c.radius_m
            .map_or_else(|| "straight".to_owned(), |r| format!("{r:.0} m"))
    )
}

fn csv_bytes(header: &[String], rows: &[Vec<String>]) -> Result<Vec<u8>, AnalysisError> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    let fail = |error: csv::Error| AnalysisError::Report {
        reason: error.to_string(),
    };
    writer.write_record(header).map_err(fail)?;
    for row in rows {
        writer.write_record(row).map_err(fail)?;
    }
    writer.into_inner().map_err(|error| AnalysisError::Report {
        reason: error.to_string(),
    })
}

fn md_table(out: &mut String, header: &[String], rows: &[Vec<String>]) {
    let _ = writeln!(out, "| {} |", header.join(" | "));
    let _ = writeln!(
        out,
        "|{}|",
        header.iter().map(|_| "---").collect::<Vec<_>>().join("|")
    );
    for row in rows {
        let _ = writeln!(out, "| {} |", row.join(" | "));
    }
    out.push('\n');
}

fn strings(items: &[&str]) -> Vec<String> {
    items.iter().map(|&s| s.to_owned()).collect()
}

fn f3(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.3}")
    } else {
        "failed".to_owned()
    }
}

fn response_rows(table: &ResponseTable) -> (Vec<String>, Vec<Vec<String>>) {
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

fn anova_rows(anova: &crate::Anova) -> (Vec<String>, Vec<Vec<String>>) {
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

fn set_names(results: &StudyResults) -> Vec<String> {
    let mut names = vec!["initial".to_owned()];
    names.extend(results.robust.candidates.iter().map(|c| c.name.clone()));
    names
}

fn condition_rows(set: &ConditionSet, names: &[String]) -> (Vec<String>, Vec<Vec<String>>) {
    let mut header = strings(&["condition", "speed km/h", "load", "radius m"]);
    header.extend(names.iter().map(|n| format!("W {n}")));
    let rows = set
        .conditions
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let mut row = vec![
                format!("S{}", k + 1),
                format!("{:.1}", c.speed_kmh),
                c.load.name().to_owned(),
                c.radius_m
                    .map_or("straight".to_owned(), |r| format!("{r:.0}")),
                f3(set.initial[k]),
            ];
            row.extend(set.candidates.iter().map(|w| f3(w[k])));
            row
        })
        .collect();
    (header, rows)
}

fn comparison_rows(set: &ConditionSet, results: &StudyResults) -> Vec<Vec<String>> {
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

/// Renders the whole report.
pub fn render(
    plan: &StudyPlan,
    results: &StudyResults,
    histories: &[NamedHistory],
) -> Result<Vec<ReportFile>, AnalysisError> {
    let mut files = Vec::new();
    let mut add = |name: &str, contents: Vec<u8>| {
        files.push(ReportFile {
            name: name.to_owned(),
            contents,
        });
    };
    let names = set_names(results);
    let robust = &results.robust;
    let analysis = &robust.analysis;
    let settings = &plan.config.settings;
    let mut md = String::new();

    // Headline figures first: what an engineer asks before anything else.
    let chosen = robust.candidates.first();
    let _ = writeln!(md, "# railopt study report: {}\n", results.name);
    let _ = writeln!(md, "## Conclusions\n");
    if let (Some(chosen), Some(cmp)) = (chosen, results.validation.comparisons.first()) {
        let _ = writeln!(
            md,
            "- **Robust choice ({}):** {}. Origin: {}.",
            chosen.name,
            fmt_suspension(&chosen.suspension),
            chosen.origin
        );
        let _ = writeln!(
            md,
            "- **Checked on the simulator** at the {} outer-array conditions against the initial suspension ({}): mean W {} → {} ({:+.2} % improvement; the paper reports {PAPER_MEAN_IMPROVEMENT_PERCENT} %), range of W {} → {} ({:+.1} % reduction; the paper reports {PAPER_RANGE_REDUCTION_PERCENT} %).",
            results.validation.conditions.len(),
            fmt_suspension(&plan.config.initial),
            f3(cmp.mean_before),
            f3(cmp.mean_after),
            cmp.mean_improvement_percent,
            f3(cmp.range_before),
            f3(cmp.range_after),
            cmp.range_reduction_percent,
        );
    }
    for (candidate, cmp) in robust
        .candidates
        .iter()
        .zip(&results.validation.comparisons)
        .skip(1)
    {
        let _ = writeln!(
            md,
            "- Candidate **{}** ({}): mean W {:+.2} %, range {:+.1} % against the initial suspension.",
            candidate.name,
            fmt_suspension(&candidate.suspension),
            cmp.mean_improvement_percent,
            cmp.range_reduction_percent
        );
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
        let _ = writeln!(
            md,
            "- **Best on the simulator:** {} ({:+.2} % mean W at the outer-array conditions).",
            best.name, cmp.mean_improvement_percent
        );
    }
    if let Some(chosen) = chosen {
        let bounds = plan.robust_box();
        let s = &chosen.suspension;
        let at_bound: Vec<&str> = [
            s.kpz_kn_per_m,
            s.cpz_kns_per_m,
            s.ksz_kn_per_m,
            s.csz_kns_per_m,
        ]
        .iter()
        .zip(&bounds)
        .zip(SURROGATE_FACTORS)
        .filter(|((value, (lo, hi)), _)| {
            let tol = 1e-6 * (hi - lo).abs();
            (**value - lo).abs() <= tol || (**value - hi).abs() <= tol
        })
        .map(|(_, name)| name)
        .collect();
        if !at_bound.is_empty() {
            let _ = writeln!(
                md,
                "- **The chosen parameters sit on the edge of the design box** in {}: the bounds of the box, not an interior optimum, decide them; widen the levels (within what the standard allows) to see whether the trend goes on.",
                at_bound.join(", ")
            );
        }
    }
    if let Some(extra) = &results.extra_validation {
        for (candidate, cmp) in robust.candidates.iter().zip(&extra.comparisons) {
            let _ = writeln!(
                md,
                "- At {} further running conditions not used in the design, **{}**: mean W {:+.2} %, range {:+.1} %.",
                extra.conditions.len(),
                candidate.name,
                cmp.mean_improvement_percent,
                cmp.range_reduction_percent
            );
        }
    }
    let metrics = &results.surrogate.metrics;
    let _ = writeln!(
        md,
        "- **Surrogate honesty:** leave-one-out RMSE {:.4} (Q² {:.3}){}{}.",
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
    );
    if let Some(truth) = &results.truth {
        let _ = writeln!(
            md,
            "- **Does the optimum survive the truth check?** Best inner run: surrogate T{}, simulator T{} ({}). Main-effects optimum levels: {}.",
            analysis.best_run + 1,
            truth.analysis.best_run + 1,
            if truth.best_run_agrees {
                "same"
            } else {
                "different"
            },
            if truth.main_effects_agrees {
                "same"
            } else {
                "different"
            }
        );
    }
    if results.extrapolation.points_outside > 0 {
        let _ = writeln!(
            md,
            "- **Extrapolation:** {} of {} crossed-design points lie outside the surrogate's training box (in {}). Set `training.span = \"robust-box\"` to train over the whole robust-design box.",
            results.extrapolation.points_outside,
            results.extrapolation.points_total,
            results.extrapolation.factors_outside.join(", ")
        );
    } else {
        let _ = writeln!(
            md,
            "- **Extrapolation:** none; every crossed-design point lies inside the training box."
        );
    }
    if let Some(top) = robust
        .noise_anova
        .rows
        .iter()
        .max_by(|a, b| a.percent.total_cmp(&b.percent))
    {
        let _ = writeln!(
            md,
            "- **Which running condition drives W:** {} ({:.1} % of the variation of mean W over the outer array).",
            top.source, top.percent
        );
    }
    if !results.failures.is_empty() {
        let _ = writeln!(
            md,
            "- **{} simulations failed**; see the end of the report.",
            results.failures.len()
        );
    }

    let _ = writeln!(md, "\n## 1. What was run\n");
    md_table(
        &mut md,
        &strings(&["item", "value"]),
        &[
            vec!["simulations".into(), results.simulations.to_string()],
            vec![
                "model / solver".into(),
                format!("{:?} / {:?}", settings.model, settings.solver),
            ],
            vec![
                "track".into(),
                format!(
                    "{:?}, wavelengths {}–{} m, section {} m, seed {}",
                    settings.track.spectrum,
                    settings.track.min_wavelength_m,
                    settings.track.max_wavelength_m,
                    settings.track.section_length_m,
                    settings.track.seed
                ),
            ],
            vec![
                "ride index".into(),
                format!(
                    "{:?}, {:?} window {} s, overlap {}, {}–{} Hz; W = max(front, rear), 1 m off the centreline",
                    settings.ride.method,
                    settings.ride.window,
                    settings.ride.window_s,
                    settings.ride.overlap,
                    settings.ride.min_frequency_hz,
                    settings.ride.max_frequency_hz
                ),
            ],
            vec![
                "time step / output rate / warm-up".into(),
                format!(
                    "{} s / {} Hz / {} s",
                    settings.time_step_s, settings.sample_rate_hz, settings.warmup_s
                ),
            ],
            vec![
                "training design".into(),
                format!(
                    "{} ({} runs) + {} hold-out points",
                    plan.training_design().array_name(),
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

    // Training samples.
    let mut header: Vec<String> = SURROGATE_FACTORS.iter().map(|&s| s.to_owned()).collect();
    header.insert(0, "run".into());
    header.extend(strings(&["w", "w_front", "w_rear"]));
    let sample_rows = |samples: &[crate::study::Sample]| -> Vec<Vec<String>> {
        samples
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let mut row = vec![(k + 1).to_string()];
                row.extend(s.inputs.iter().map(|v| format!("{v}")));
                row.extend([f3(s.ride.w), f3(s.ride.w_front), f3(s.ride.w_rear)]);
                row
            })
            .collect()
    };
    let training_rows = sample_rows(&results.training);
    let _ = writeln!(
        md,
        "## 2. Training samples (the paper's Table 3)\n\nLoad is the share of the passenger capacity (0, 0.5, 1); radius in m.\n"
    );
    md_table(&mut md, &header, &training_rows);
    add("training.csv", csv_bytes(&header, &training_rows)?);
    add(
        "holdout.csv",
        csv_bytes(&header, &sample_rows(&results.holdout))?,
    );

    // Surrogate.
    let _ = writeln!(md, "## 3. Surrogate\n");
    let mut rows = vec![
        vec![
            "kernel, shape c".into(),
            format!(
                "{:?}, c = {:.4} (unit-box coordinates)",
                results.surrogate.kernel, results.surrogate.shape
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
    md_table(&mut md, &strings(&["metric", "value"]), &rows);
    let _ = writeln!(
        md,
        "R² on the training points is not reported: an interpolant reproduces them exactly.\n\n![surrogate vs simulator](surrogate_vs_simulator.svg)\n"
    );
    {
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
            for (s, sim) in robust
                .surrogate_w
                .iter()
                .flatten()
                .zip(t.simulated_w.iter().flatten())
            {
                if sim.is_finite() {
                    predicted.push(*s);
                    actual.push(*sim);
                    groups.push("crossed design".to_owned());
                }
            }
        }
        if !predicted.is_empty() {
            let svg = plot::scatter_predicted_actual(
                &Chart::new("Surrogate against simulator", "simulated W", "predicted W"),
                &predicted,
                &actual,
                Some(&groups),
            )
            .map_err(plot_error)?;
            add("surrogate_vs_simulator.svg", svg.into_bytes());
        }
    }

    // Robust design.
    let crossed = plan.crossed_design();
    let outer_conditions = plan.outer_conditions();
    let _ = writeln!(
        md,
        "## 4. Robust design on the surrogate (the paper's Table 5)\n\nOuter conditions S1…S{} are listed in section 7.\n",
        outer_conditions.len()
    );
    let mut header = strings(&["run", "kpz", "cpz", "ksz", "csz"]);
    header.extend((1..=outer_conditions.len()).map(|k| format!("S{k}")));
    header.extend(strings(&["mean", "S/N"]));
    let crossed_rows: Vec<Vec<String>> = (0..crossed.inner.runs().len())
        .map(|run| {
            let mut row = vec![format!("T{}", run + 1)];
            row.extend(crossed.inner.values(run).iter().map(|v| format!("{v}")));
            row.extend(robust.surrogate_w[run].iter().map(|w| f3(*w)));
            row.push(f3(analysis.runs[run].mean));
            row.push(f3(analysis.runs[run].sn));
            row
        })
        .collect();
    md_table(&mut md, &header, &crossed_rows);
    add("crossed_surrogate.csv", csv_bytes(&header, &crossed_rows)?);
    let mean: Vec<f64> = analysis.runs.iter().map(|r| r.mean).collect();
    let sn: Vec<f64> = analysis.runs.iter().map(|r| r.sn).collect();
    add(
        "fig6_mean_sn.svg",
        plot::dual_axis_runs(
            &Chart::new(
                "Mean and S/N over the inner runs (surrogate)",
                "inner run",
                "mean W",
            ),
            &mean,
            &sn,
        )
        .map_err(plot_error)?
        .into_bytes(),
    );
    let _ = writeln!(md, "![mean and S/N](fig6_mean_sn.svg)\n");
    for (title, table, file) in [
        ("S/N response table (dB)", &analysis.sn_table, "response_sn"),
        (
            "Mean response table (W)",
            &analysis.mean_table,
            "response_mean",
        ),
    ] {
        let (header, rows) = response_rows(table);
        let _ = writeln!(md, "### {title}\n");
        md_table(&mut md, &header, &rows);
        add(&format!("{file}.csv"), csv_bytes(&header, &rows)?);
        let factors: Vec<(String, Vec<String>, Vec<f64>)> = table
            .factors
            .iter()
            .enumerate()
            .map(|(k, f)| {
                let labels = crossed.inner.factors()[k]
                    .levels
                    .iter()
                    .map(|l| l.display())
                    .collect();
                (f.name.clone(), labels, f.level_means.clone())
            })
            .collect();
        let svg = plot::main_effects(
            &format!("Main effects: {title}"),
            &factors,
            if file == "response_sn" {
                "S/N (dB)"
            } else {
                "mean W"
            },
        )
        .map_err(plot_error)?;
        add(
            &format!("main_effects_{}.svg", &file[9..]),
            svg.into_bytes(),
        );
        let _ = writeln!(md, "![main effects](main_effects_{}.svg)\n", &file[9..]);
    }
    let (header, rows) = anova_rows(&analysis.anova);
    let _ = writeln!(
        md,
        "### ANOVA of S/N (effects under {} % pooled into error)\n",
        plan.config.robust.pool_below_percent
    );
    md_table(&mut md, &header, &rows);
    add("anova_sn.csv", csv_bytes(&header, &rows)?);
    let (header, rows) = anova_rows(&robust.noise_anova);
    let _ = writeln!(
        md,
        "### Noise factors: ANOVA of the mean W per outer condition\n"
    );
    md_table(&mut md, &header, &rows);
    add("anova_noise.csv", csv_bytes(&header, &rows)?);
    let _ = writeln!(md, "### Candidates\n");
    let rows: Vec<Vec<String>> = robust
        .candidates
        .iter()
        .map(|c| {
            vec![
                c.name.clone(),
                fmt_suspension(&c.suspension),
                f3(c.predicted_sn),
                f3(c.predicted_mean),
                c.origin.clone(),
                c.same_as.join(", "),
            ]
        })
        .collect();
    md_table(
        &mut md,
        &strings(&[
            "candidate",
            "parameters",
            "predicted S/N",
            "predicted mean W",
            "origin",
            "same as",
        ]),
        &rows,
    );
    if let Some(c) = &robust.continuous {
        let _ = writeln!(
            md,
            "The continuous search used {} surrogate evaluations and reached S/N {:.3} dB (mean W {:.3}) against {:.3} dB for the best inner run.\n",
            c.evaluations, c.sn, c.mean, analysis.runs[analysis.best_run].sn
        );
    }

    // Truth check.
    if let Some(truth) = &results.truth {
        let _ = writeln!(
            md,
            "## 5. Truth check: the crossed design on the simulator\n"
        );
        md_table(
            &mut md,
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
                        "{:?} / {:?}",
                        analysis
                            .main_effects_optimum
                            .levels
                            .iter()
                            .map(|l| l + 1)
                            .collect::<Vec<_>>(),
                        truth
                            .analysis
                            .main_effects_optimum
                            .levels
                            .iter()
                            .map(|l| l + 1)
                            .collect::<Vec<_>>()
                    ),
                ],
            ],
        );
        let mut header = strings(&["run"]);
        header.extend((1..=outer_conditions.len()).map(|k| format!("S{k}")));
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
        md_table(&mut md, &header, &rows);
        add("crossed_simulated.csv", csv_bytes(&header, &rows)?);
    }

    // Extrapolation.
    let ex = &results.extrapolation;
    let _ = writeln!(md, "## 6. Extrapolation\n");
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
    md_table(
        &mut md,
        &strings(&[
            "input",
            "training box",
            "robust-design box",
            "crossed design",
        ]),
        &rows,
    );
    let _ = writeln!(
        md,
        "{} of {} crossed-design points lie outside the training box.\n",
        ex.points_outside, ex.points_total
    );

    // Validation.
    let _ = writeln!(
        md,
        "## 7. Validation on the simulator (the paper's Table 7)\n"
    );
    let cmp_header = strings(&[
        "candidate",
        "mean W before",
        "mean W after",
        "mean improvement %",
        "range before",
        "range after",
        "range reduction %",
    ]);
    let (header, rows) = condition_rows(&results.validation, &names);
    md_table(&mut md, &header, &rows);
    add("validation.csv", csv_bytes(&header, &rows)?);
    md_table(
        &mut md,
        &cmp_header,
        &comparison_rows(&results.validation, results),
    );
    let _ = writeln!(
        md,
        "The paper reports a {PAPER_MEAN_IMPROVEMENT_PERCENT} % mean improvement and a {PAPER_RANGE_REDUCTION_PERCENT} % range reduction for its choice.\n\n![validation](fig7_validation.svg)\n"
    );
    let categories: Vec<String> = (1..=results.validation.conditions.len())
        .map(|k| format!("S{k}"))
        .collect();
    let mut series = vec![Series::new(
        "initial",
        Vec::new(),
        results.validation.initial.clone(),
    )];
    for (name, w) in names.iter().skip(1).zip(&results.validation.candidates) {
        series.push(Series::new(name.clone(), Vec::new(), w.clone()));
    }
    add(
        "fig7_validation.svg",
        plot::grouped_bars(
            &Chart::new("W at the outer-array conditions", "condition", "W"),
            &categories,
            &series,
        )
        .map_err(plot_error)?
        .into_bytes(),
    );
    if let Some(extra) = &results.extra_validation {
        let _ = writeln!(
            md,
            "### Second set: {} running conditions not used in the design\n",
            extra.conditions.len()
        );
        let (header, rows) = condition_rows(extra, &names);
        md_table(&mut md, &header, &rows);
        add("extra_validation.csv", csv_bytes(&header, &rows)?);
        md_table(&mut md, &cmp_header, &comparison_rows(extra, results));
    }

    // Sweeps, history, spectrum.
    let s = &plan.config.sweeps;
    let base = RunCondition {
        speed_kmh: s.base_speed_kmh,
        load: s.base_load,
        radius_m: Some(s.base_radius_m),
    };
    let _ = writeln!(
        md,
        "## 8. Noise sweeps around {} (the paper's Fig. 9)\n",
        fmt_condition(&base)
    );
    let mut sweep_rows = Vec::new();
    for sweep in &results.sweeps {
        let (label, unit, file) = match sweep.variable {
            SweepVariable::Speed => ("speed", "km/h", "fig9_speed.svg"),
            SweepVariable::Radius => ("radius", "m", "fig9_radius.svg"),
            SweepVariable::Load => ("load", "share of capacity", "fig9_load.svg"),
        };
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
        add(
            file,
            plot::line_chart(
                &Chart::new(
                    format!("W against {label}"),
                    format!("{label} ({unit})"),
                    "W",
                ),
                &series,
                true,
            )
            .map_err(plot_error)?
            .into_bytes(),
        );
        let _ = writeln!(md, "![{label} sweep]({file})\n");
        for (k, value) in sweep.values.iter().enumerate() {
            let mut row = vec![label.to_owned(), format!("{value}"), f3(sweep.initial[k])];
            row.extend(sweep.candidates.iter().map(|w| f3(w[k])));
            sweep_rows.push(row);
        }
    }
    let mut header = strings(&["variable", "value"]);
    header.extend(names.iter().map(|n| format!("W {n}")));
    md_table(&mut md, &header, &sweep_rows);
    add("sweeps.csv", csv_bytes(&header, &sweep_rows)?);

    if !histories.is_empty() {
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
        add(
            "fig8_time_history.svg",
            plot::time_history(
                &Chart::new(
                    format!(
                        "Floor acceleration above the front bogie, {}",
                        fmt_condition(&base)
                    ),
                    "time (s)",
                    "acceleration (m/s²)",
                ),
                &series,
            )
            .map_err(plot_error)?
            .into_bytes(),
        );
        let mut spectra = Vec::new();
        for h in histories {
            let (f, a) = amplitude_spectrum(
                &h.history.front_m_s2,
                settings.sample_rate_hz,
                settings.ride.window_s,
            )?;
            let keep: Vec<usize> = (0..f.len())
                .filter(|&k| {
                    f[k] >= settings.ride.min_frequency_hz && f[k] <= settings.ride.max_frequency_hz
                })
                .collect();
            spectra.push(Series::new(
                h.name.clone(),
                keep.iter().map(|&k| f[k]).collect(),
                keep.iter().map(|&k| a[k]).collect(),
            ));
        }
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
            add(
                "spectrum.svg",
                plot::spectrum_with_weighting(
                    &Chart::new(
                        "Floor-acceleration amplitude spectrum above the front bogie",
                        "frequency (Hz)",
                        "amplitude (m/s²)",
                    ),
                    &spectra,
                    &weighting,
                )
                .map_err(plot_error)?
                .into_bytes(),
            );
        }
        let _ = writeln!(
            md,
            "### Floor acceleration at {} (the paper's Fig. 8)\n\n![time history](fig8_time_history.svg)\n\n![spectrum](spectrum.svg)\n",
            fmt_condition(&base)
        );
        let rows: Vec<Vec<String>> = histories
            .iter()
            .map(|h| {
                let a = &h.history.front_m_s2;
                let rms = (a.iter().map(|x| x * x).sum::<f64>() / a.len().max(1) as f64).sqrt();
                let peak = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                vec![h.name.clone(), format!("{rms:.4}"), format!("{peak:.4}")]
            })
            .collect();
        md_table(
            &mut md,
            &strings(&["parameters", "RMS front (m/s²)", "peak front (m/s²)"]),
            &rows,
        );
    }

    if !results.failures.is_empty() {
        let _ = writeln!(md, "## Failed simulations\n");
        let rows: Vec<Vec<String>> = results
            .failures
            .iter()
            .map(|f| {
                vec![
                    f.job.to_string(),
                    format!("{:?}", f.stage),
                    f.reason.clone(),
                ]
            })
            .collect();
        md_table(&mut md, &strings(&["job", "stage", "reason"]), &rows);
    }
    let _ = writeln!(
        md,
        "---\nEvery number above is also in `results.json`; every table is also a CSV file beside this report. Parameter sets: {}.",
        names
            .iter()
            .map(|n| {
                if n == "initial" {
                    format!("initial = {}", fmt_suspension(&plan.config.initial))
                } else {
                    n.clone()
                }
            })
            .collect::<Vec<_>>()
            .join("; ")
    );
    add("report.md", md.into_bytes());
    let json = serde_json::to_vec_pretty(results).map_err(|error| AnalysisError::Report {
        reason: error.to_string(),
    })?;
    add("results.json", json);
    Ok(files)
}
