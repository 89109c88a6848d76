//! Each section of the report on a small fixed study: every job's W comes
//! from a smooth formula instead of the simulator, so the fixture is quick
//! and its numbers are known. The tests read the numbers back out of the
//! markdown and the CSV files and compare them with the fixture.

use std::collections::BTreeMap;
use std::sync::LazyLock;

use railopt_analysis::outcomes::Outcomes;
use railopt_analysis::study::{FailedJob, Sample, StudyResults, assemble, decide, fit_surrogates};
use railopt_simulator::{History, Window};
use railopt_simulator::{ModelOutputs, RunFigures};
use railopt_study::factors::FactorValue;
use railopt_study::study::{Job, ParamSet, Stage, StudyConfig, StudyPlan};

use super::format::{fmt_control, fmt_origin, output_label, worst_case_axis};
use super::history::{floor_acceleration, spectra};
use super::limits::limits;
use super::montecarlo::montecarlo;
use super::sections::*;
use super::{Inputs, NamedHistory, ReportFile, SECTIONS, Section, render};

mod html;

/// The default study with fewer hold-out points, extra conditions, sweep
/// values and optimiser starts.
const SMALL: &str = r#"
[study]
name = "report-fixture"
[training]
holdout_runs = 5
[validation]
extra_conditions = 3
[sweeps]
speed_kmh = [200.0, 260.0, 300.0]
radius_m = [6000.0, 9000.0]
[continuous]
starts = 1
[montecarlo]
runs = 40
bootstrap_resamples = 200
limit_w = 3.2
"#;

/// W of a design point (the surrogate inputs kpz, cpz, ksz, csz, speed,
/// load, radius): smooth, positive, with an interior optimum in cpz.
fn fake_w(x: &[f64]) -> f64 {
    1.2 + 4e-4 * x[0] + 2e-3 * (x[1] - 24.0).powi(2) + 2e-3 * x[2] + 1.2e-2 * x[3] + 2.5e-3 * x[4]
        - 0.15 * x[5]
        + 1e4 / x[6]
}

/// The surrogate input of a built-in case of the paper's factors, read off
/// the case itself: `[kpz, cpz, ksz, csz, speed, load share, radius]`.
fn point_of(case: &railopt_simulator::SimulationCase) -> Vec<f64> {
    let c = &case.condition;
    let mut point = case.suspension.values().to_vec();
    point.extend([
        c.speed_kmh,
        c.load.fraction(),
        c.radius_m.unwrap_or(f64::INFINITY),
    ]);
    point
}

/// [`point_of`] the plan's case of `control` at `noise`.
fn case_point(plan: &StudyPlan, control: &[f64], noise: &[f64]) -> Vec<f64> {
    point_of(&plan.case_at(&plan.point(control, noise)).expect("a case"))
}

/// The initial design in the report's words.
fn initial_words(plan: &StudyPlan) -> String {
    fmt_control(&plan.control_values(plan.initial_control()))
}

/// The air springs' worst travel (mm): larger for soft air springs and
/// at speed, so the default 50 mm limit refuses the soft corner.
fn fake_secondary_travel(x: &[f64]) -> f64 {
    10.0 + 3500.0 / x[2] + 0.03 * x[4]
}

fn run(plan: &StudyPlan, jobs: &[Job], outcomes: &mut Outcomes) {
    for job in jobs {
        let x = point_of(&job.case);
        // The plan's point of a job is the one its case holds.
        assert_eq!(x, job.point, "job {}", job.id);
        assert_eq!(
            plan.case_at(&job.point).ok().map(|c| point_of(&c)),
            Some(x.clone())
        );
        let w = fake_w(&x);
        let ride = RunFigures {
            secondary_travel_max_mm: fake_secondary_travel(&x),
            primary_travel_max_mm: 6.0 + 2000.0 / x[0],
            wheel_unloading_max: 0.3 + 5e-4 * x[4],
            w,
            w_front: w,
            w_rear: w - 0.01,
            w_centre: w - 0.2,
            rms_front_m_s2: 0.1 * w,
            rms_centre_m_s2: 0.08 * w,
            rms_rear_m_s2: 0.09 * w,
            ..RunFigures::default()
        };
        outcomes.insert(job.id, Ok(ride.into()));
    }
}

struct Fixture {
    plan: StudyPlan,
    results: StudyResults,
    /// Every job's outcome, as the analyzer received it.
    outcomes: Outcomes,
}

static FIXTURE: LazyLock<Fixture> = LazyLock::new(|| {
    let plan = StudyConfig::from_toml(SMALL)
        .and_then(|config| config.check())
        .expect("the fixture study is valid");
    let mut outcomes = Outcomes::new();
    run(&plan, &plan.phase_one(), &mut outcomes);
    let surrogates =
        fit_surrogates(&plan, &outcomes).expect("the fake outputs are smooth enough to fit");
    let robust = decide(&plan, &surrogates, &outcomes).expect("decision");
    // As the analyzer node does once it has decided.
    outcomes.set_montecarlo(robust.phase_two.montecarlo.ids());
    let phase_two = plan.phase_two(&robust.decision).expect("phase two");
    run(&plan, &phase_two.jobs(&plan), &mut outcomes);
    let results = assemble(&plan, &surrogates, &robust, &outcomes).expect("assembled results");
    Fixture {
        plan,
        results,
        outcomes,
    }
});

fn fixture() -> &'static Fixture {
    &FIXTURE
}

fn inputs<'a>(results: &'a StudyResults, histories: &'a [NamedHistory]) -> Inputs<'a> {
    Inputs {
        plan: &fixture().plan,
        results,
        histories,
    }
}

fn section(build: super::SectionFn, results: &StudyResults) -> Section {
    build(inputs(results, &[])).expect("the section renders")
}

// ---- reading a section back --------------------------------------------

#[derive(Debug, PartialEq)]
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn column(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }

    /// The row whose first cell is `key`.
    fn row(&self, key: &str) -> &[String] {
        self.rows
            .iter()
            .find(|r| r[0] == key)
            .unwrap_or_else(|| panic!("no row {key}"))
    }

    /// The last cell of the row whose first cell is `key`.
    fn value(&self, key: &str) -> f64 {
        let row = self.row(key);
        num(&row[row.len() - 1])
    }
}

/// The cells of a markdown table row, unescaped. An escaped `|` has a
/// backslash before it, so it never reads as " | ".
fn cells(line: &str) -> Vec<String> {
    let inner = line
        .strip_prefix("| ")
        .and_then(|l| l.strip_suffix(" |"))
        .unwrap_or_else(|| panic!("not a table row: {line:?}"));
    inner.split(" | ").map(unescape).collect()
}

/// Markdown text with its backslash escapes resolved.
fn unescape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        match c {
            '\\' => out.extend(chars.next()),
            c => out.push(c),
        }
    }
    out
}

/// The markdown tables of a text, in order.
fn tables(markdown: &str) -> Vec<Table> {
    let mut out = Vec::new();
    let mut lines = markdown.lines().peekable();
    while let Some(line) = lines.next() {
        if !line.starts_with('|') {
            continue;
        }
        let header = cells(line);
        let rule = lines.next().expect("a header is followed by its rule");
        assert_eq!(rule, format!("|{}|", vec!["---"; header.len()].join("|")));
        let mut rows = Vec::new();
        while let Some(row) = lines.next_if(|l| l.starts_with('|')) {
            let row = cells(row);
            assert_eq!(row.len(), header.len(), "{row:?}");
            rows.push(row);
        }
        out.push(Table { header, rows });
    }
    out
}

fn only_table(section: &Section) -> Table {
    let mut all = tables(&section.markdown());
    assert_eq!(all.len(), 1, "{}", section.markdown());
    all.remove(0)
}

fn file<'a>(section: &'a Section, name: &str) -> &'a ReportFile {
    section
        .files
        .iter()
        .find(|f| f.name == name)
        .unwrap_or_else(|| panic!("{name} missing"))
}

fn csv_table(section: &Section, name: &str) -> Table {
    let mut reader = csv::Reader::from_reader(file(section, name).contents.as_slice());
    let header = reader
        .headers()
        .expect("a CSV header")
        .iter()
        .map(str::to_owned)
        .collect();
    let rows = reader
        .records()
        .map(|r| r.expect("a CSV record").iter().map(str::to_owned).collect())
        .collect();
    Table { header, rows }
}

/// Names of the images the markdown links.
fn figure_links(markdown: &str) -> Vec<String> {
    markdown
        .split("![")
        .skip(1)
        .map(|rest| {
            let start = rest.find("](").expect("an image link") + 2;
            let end = rest[start..].find(')').expect("a closing parenthesis") + start;
            rest[start..end].to_owned()
        })
        .collect()
}

/// Every linked figure is an SVG of the section, every SVG is linked, and
/// the section's links are `expected`.
fn assert_figures(section: &Section, expected: &[&str]) {
    let links = figure_links(&section.markdown());
    assert_eq!(links, expected);
    for link in &links {
        let text = std::str::from_utf8(&file(section, link).contents).expect("UTF-8 SVG");
        assert!(text.starts_with("<svg"), "{link}");
        assert!(text.trim_end().ends_with("</svg>"), "{link}");
        assert!(
            text.contains("<path") || text.contains("<polyline"),
            "{link}"
        );
    }
    for f in section.files.iter().filter(|f| f.name.ends_with(".svg")) {
        assert!(links.contains(&f.name), "{} is not linked", f.name);
    }
}

fn num(cell: &str) -> f64 {
    cell.trim()
        .trim_matches(|c| c == '(' || c == ')' || c == ',' || c == '.' || c == ':')
        .parse()
        .unwrap_or_else(|_| panic!("not a number: {cell:?}"))
}

/// `printed` is `value` rounded to `decimals`.
fn assert_printed(printed: f64, value: f64, decimals: i32) {
    let tolerance = 0.5 * 10f64.powi(-decimals) * (1.0 + 1e-9) + 1e-12 * value.abs();
    assert!(
        (printed - value).abs() <= tolerance,
        "{printed} does not print {value} to {decimals} decimals"
    );
}

fn assert_cell(cell: &str, value: f64, decimals: i32) {
    assert_printed(num(cell), value, decimals);
}

/// The number right after the first `marker` in `text`.
fn number_after(text: &str, marker: &str) -> f64 {
    let start = text
        .find(marker)
        .unwrap_or_else(|| panic!("{marker:?} not in {text:?}"))
        + marker.len();
    num(text[start..]
        .split_whitespace()
        .next()
        .expect("a number after the marker"))
}

/// The number right before the first `marker` in `text`.
fn number_before(text: &str, marker: &str) -> f64 {
    let end = text
        .find(marker)
        .unwrap_or_else(|| panic!("{marker:?} not in {text:?}"));
    num(text[..end]
        .split_whitespace()
        .last()
        .expect("a number before the marker"))
}

fn line_with<'a>(markdown: &'a str, marker: &str) -> &'a str {
    markdown
        .lines()
        .find(|l| l.contains(marker))
        .unwrap_or_else(|| panic!("no line with {marker:?}"))
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn range(x: &[f64]) -> f64 {
    x.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - x.iter().copied().fold(f64::INFINITY, f64::min)
}

fn set_names(results: &StudyResults) -> Vec<String> {
    std::iter::once("initial".to_owned())
        .chain(results.robust.candidates.iter().map(|c| c.name.clone()))
        .collect()
}

/// A history whose front acceleration is `amplitude` cos(2π f t) + `offset`
/// over whole periods, sampled at the study's rate.
fn cosine_history(name: &str, amplitude: f64, f: f64, offset: f64) -> NamedHistory {
    let rate = fixture().plan.config.settings.sample_rate_hz;
    let n = (20.0 * rate) as usize;
    let time_s: Vec<f64> = (0..n).map(|i| i as f64 / rate).collect();
    let front_m_s2: Vec<f64> = time_s
        .iter()
        .map(|t| offset + amplitude * (std::f64::consts::TAU * f * t).cos())
        .collect();
    NamedHistory {
        name: name.to_owned(),
        history: History {
            centre_m_s2: vec![0.0; n],
            rear_m_s2: front_m_s2.clone(),
            front_m_s2,
            time_s,
        },
    }
}

// ---- the sections ------------------------------------------------------

#[test]
fn conclusions_state_the_fixtures_comparisons() {
    let f = fixture();
    let results = &f.results;
    let md = section(conclusions, results).markdown();
    assert_eq!(
        md.lines().next(),
        Some(format!("# railopt study report: {}", results.name).as_str())
    );
    let candidates = &results.robust.candidates;
    let validation = &results.validation;
    assert!(candidates.len() >= 2, "the fixture has several candidates");

    let checked = line_with(&md, "**Checked on the simulator**");
    let first = &validation.comparisons[0];
    assert_eq!(
        number_after(checked, "at the ") as usize,
        validation.conditions.len()
    );
    assert_printed(number_after(checked, "mean W "), first.mean_before, 3);
    assert_printed(number_after(checked, "→ "), first.mean_after, 3);
    assert_printed(
        number_before(checked, " % improvement"),
        first.mean_improvement_percent,
        2,
    );
    assert_printed(
        number_before(checked, " % reduction"),
        first.range_reduction_percent,
        1,
    );
    // The percentages are those of the validation W themselves.
    let improvement = 100.0 * (1.0 - mean(&validation.candidates[0]) / mean(&validation.initial));
    assert_printed(number_before(checked, " % improvement"), improvement, 2);
    assert!(checked.contains(&initial_words(&f.plan)));

    let choice = line_with(&md, "**Robust choice");
    assert!(choice.contains(&format!("({})", candidates[0].name)));
    assert!(choice.contains(&fmt_control(&candidates[0].control)));

    for (candidate, cmp) in candidates.iter().zip(&validation.comparisons).skip(1) {
        let line = line_with(&md, &format!("Candidate **{}**", candidate.name));
        assert_printed(
            number_after(line, "mean W "),
            cmp.mean_improvement_percent,
            2,
        );
        assert_printed(number_after(line, "range "), cmp.range_reduction_percent, 1);
    }
    let best = candidates
        .iter()
        .zip(&validation.comparisons)
        .max_by(|a, b| {
            a.1.mean_improvement_percent
                .total_cmp(&b.1.mean_improvement_percent)
        })
        .expect("candidates");
    let line = line_with(&md, "**Best on the simulator:**");
    assert!(line.contains(&format!(":** {} (", best.0.name)), "{line}");
    assert_printed(number_after(line, " ("), best.1.mean_improvement_percent, 2);

    let extra = results.extra_validation.as_ref().expect("a second set");
    for (candidate, cmp) in candidates.iter().zip(&extra.comparisons) {
        let line = line_with(&md, &format!("design, **{}**", candidate.name));
        assert_eq!(number_after(line, "At ") as usize, extra.conditions.len());
        assert_printed(
            number_after(line, "mean W "),
            cmp.mean_improvement_percent,
            2,
        );
        assert_printed(number_after(line, "range "), cmp.range_reduction_percent, 1);
    }

    // The edge-of-box warning names exactly the parameters on a bound.
    let values = candidates[0].control.numbers();
    let on_edge: Vec<&str> = ["kpz", "cpz", "ksz", "csz"]
        .into_iter()
        .zip(values.iter().zip(f.plan.robust_box()))
        .filter(|(_, (v, (lo, hi)))| {
            let tolerance = 1e-6 * (hi - lo);
            (**v - lo).abs() <= tolerance || (**v - hi).abs() <= tolerance
        })
        .map(|(name, _)| name)
        .collect();
    match md.lines().find(|l| l.contains("edge of the design box")) {
        Some(line) => assert!(
            line.contains(&format!("box** in {}:", on_edge.join(", "))),
            "{line} vs {on_edge:?}"
        ),
        None => assert!(on_edge.is_empty(), "{on_edge:?} on the edge, not said"),
    }

    let metrics = &results.surrogate.metrics;
    let honesty = line_with(&md, "**Surrogate honesty:**");
    assert_printed(number_after(honesty, "RMSE "), metrics.loo_rmse, 4);
    assert_printed(number_after(honesty, "Q² "), metrics.loo_q2, 3);
    let holdout = metrics.holdout.as_ref().expect("hold-out metrics");
    assert_printed(number_after(honesty, "hold-out RMSE "), holdout.rmse, 4);
    assert_eq!(number_before(honesty, " points)") as usize, holdout.n);
    let truth = results.truth.as_ref().expect("a truth check");
    assert_printed(number_after(honesty, "points RMSE "), truth.rmse, 4);
    assert_printed(number_after(honesty, "max error "), truth.max_abs, 4);

    let survive = line_with(&md, "survive the truth check");
    assert!(survive.contains(&format!(
        "surrogate T{}, simulator T{}",
        results.robust.analysis.best_run + 1,
        truth.analysis.best_run + 1
    )));

    let ex = &results.extrapolation;
    let line = line_with(&md, "**Extrapolation:**");
    if ex.points_outside > 0 {
        assert_eq!(number_after(line, ":** ") as usize, ex.points_outside);
        assert_eq!(number_after(line, " of ") as usize, ex.points_total);
    } else {
        assert!(line.contains("none"));
    }

    let top = results
        .robust
        .noise_anova
        .rows
        .iter()
        .max_by(|a, b| a.percent.total_cmp(&b.percent))
        .expect("noise factors");
    let line = line_with(&md, "drives W:**");
    assert!(line.contains(&format!(":** {} (", top.source)), "{line}");
    assert_printed(number_after(line, " ("), top.percent, 1);
    assert!(!md.contains("simulations failed"));
    assert!(md.ends_with("\n\n"), "a blank line closes the list");
}

#[test]
fn what_was_run_counts_the_simulations_and_designs() {
    let f = fixture();
    let results = &f.results;
    let table = only_table(&section(what_was_run, results));
    assert_eq!(table.value("simulations") as usize, results.simulations);
    assert_eq!(
        results.simulations,
        f.plan.phase_one().len()
            + f.plan
                .phase_two(&results.robust.decision)
                .expect("phase two")
                .len()
    );
    let training = &table.row("training design")[1];
    assert_eq!(
        number_before(training, " runs)") as usize,
        results.training.len()
    );
    assert_eq!(
        number_before(training, " hold-out") as usize,
        results.holdout.len()
    );
    let crossed = f.plan.crossed_design();
    assert_eq!(
        number_before(&table.row("crossed design")[1], " combinations") as usize,
        crossed.inner.runs().len() * crossed.outer.runs().len()
    );
    let ride = &f.plan.config.settings.ride;
    let cell = &table.row("ride index")[1];
    assert_eq!(number_after(cell, "window "), ride.window_s);
    assert_eq!(number_after(cell, "overlap "), ride.overlap);
}

#[test]
fn the_report_names_settings_as_a_reader_knows_them_never_by_their_code_names() {
    let f = fixture();
    let settings = &f.plan.config.settings;
    let run = only_table(&section(what_was_run, &f.results));
    let model = &run.row("vehicle model")[1];
    assert!(
        model.contains(&format!(
            "{} car body, {} solver",
            settings.model.label(),
            settings.solver.label()
        )),
        "{model}"
    );
    assert!(run.row("track")[1].starts_with(settings.track.spectrum.label()));
    let ride = &run.row("ride index")[1];
    assert!(ride.starts_with(&format!(
        "{}, {} window",
        settings.ride.method.label(),
        settings.ride.window.label()
    )));
    let surrogate = only_table(&section(surrogate, &f.results));
    assert!(
        surrogate.row("kernel, shape c")[1].starts_with(f.results.surrogate.kernel.label()),
        "{:?}",
        surrogate.row("kernel, shape c")
    );
    // The Debug forms of every setting, wherever they would show.
    let debug_names: Vec<String> = [
        format!("{:?}", settings.model),
        format!("{:?}", settings.solver),
        format!("{:?}", settings.track.spectrum),
        format!("{:?}", settings.ride.method),
        format!("{:?}", f.results.surrogate.kernel),
    ]
    .into_iter()
    .filter(|name| name.chars().any(|c| c.is_ascii_uppercase()))
    .collect();
    for table in [&run, &surrogate] {
        for row in &table.rows {
            for name in &debug_names {
                assert!(!row[1].contains(name.as_str()), "{name} in {row:?}");
            }
        }
    }
}

/// The text an SVG shows: every `<text>` element's contents.
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|rest| rest.split_once('>'))
        .filter_map(|(_, rest)| rest.split_once("</text>"))
        .map(|(text, _)| unescape(text.trim()))
        .collect()
}

#[test]
fn figures_name_an_output_as_an_engineer_would_never_by_its_field_name() {
    let f = fixture();
    let s = section(limits, &f.results);
    let figure = file(&s, "limits_trade_off.svg");
    let texts = svg_texts(std::str::from_utf8(&figure.contents).expect("UTF-8 SVG"));
    let limits = f
        .results
        .robust
        .limits
        .as_ref()
        .expect("the fixture has limits");
    let outputs: Vec<&str> = limits.limits.iter().map(|l| l.output.as_str()).collect();
    assert!(!outputs.is_empty());
    // Its x axis is one of the limits' worst cases, unit last.
    assert!(
        outputs
            .iter()
            .any(|output| texts.contains(&worst_case_axis(output))),
        "{texts:?}"
    );
    assert_eq!(
        worst_case_axis("secondary_travel_max_mm"),
        "air-spring travel, worst case over the outer array (mm)"
    );
    assert_eq!(
        worst_case_axis("wheel_unloading_max"),
        "wheel unloading ΔQ/Q, worst case over the outer array"
    );
    // No field name shows anywhere in any figure of the report.
    let all = render(&f.plan, &f.results, &[]).expect("the report renders");
    for svg in all.iter().filter(|file| file.name.ends_with(".svg")) {
        let texts = svg_texts(std::str::from_utf8(&svg.contents).expect("UTF-8 SVG"));
        for output in &outputs {
            assert!(
                !texts.iter().any(|text| text.contains(output)),
                "{output} in {}: {texts:?}",
                svg.name
            );
        }
    }
}

#[test]
fn training_tables_list_every_sample() {
    let results = &fixture().results;
    let s = section(training_samples, results);
    let table = only_table(&s);
    assert_eq!(table, csv_table(&s, "training.csv"));
    let holdout = csv_table(&s, "holdout.csv");
    assert_eq!(holdout.header, table.header);
    for (table, samples) in [(&table, &results.training), (&holdout, &results.holdout)] {
        assert_eq!(table.rows.len(), samples.len());
        let w = table.column("w");
        for (row, sample) in table.rows.iter().zip(samples) {
            // Inputs print in full precision.
            let inputs: Vec<f64> = row[1..w].iter().map(|c| num(c)).collect();
            assert_eq!(inputs, sample.inputs);
            assert_cell(&row[w], sample.ride.w, 3);
            assert_cell(
                &row[w + 2],
                sample.ride.get("w_rear").expect("the built-in outputs"),
                3,
            );
        }
    }
    assert_figures(&s, &[]);
}

#[test]
fn surrogate_metrics_are_the_models() {
    let results = &fixture().results;
    let s = section(surrogate, results);
    let table = only_table(&s);
    let metrics = &results.surrogate.metrics;
    let holdout = metrics.holdout.as_ref().expect("hold-out metrics");
    assert_printed(table.value("LOO RMSE"), metrics.loo_rmse, 4);
    assert_printed(table.value("LOO Q²"), metrics.loo_q2, 4);
    assert_printed(table.value("LOO max |error|"), metrics.loo_max_abs, 4);
    assert_printed(table.value("hold-out RMSE"), holdout.rmse, 4);
    assert_printed(table.value("hold-out R²"), holdout.r2, 4);
    let condition = table.value("condition number");
    assert!((condition / metrics.condition_number - 1.0).abs() < 1e-3);
    assert_figures(&s, &["surrogate_vs_simulator.svg"]);

    // Without hold-out points the table is shorter and the figure still
    // shows the crossed design.
    let mut without = results.clone();
    without.surrogate.metrics.holdout = None;
    let s = section(surrogate, &without);
    let table = only_table(&s);
    assert_eq!(table.rows.len(), 5);
    assert!(table.rows.iter().all(|r| !r[0].starts_with("hold-out")));
    assert_figures(&s, &["surrogate_vs_simulator.svg"]);
}

#[test]
fn crossed_surrogate_table_is_the_surrogate_w() {
    let f = fixture();
    let robust = &f.results.robust;
    let s = section(crossed_surrogate, &f.results);
    let table = only_table(&s);
    assert_eq!(table, csv_table(&s, "crossed_surrogate.csv"));
    let crossed = f.plan.crossed_design();
    assert_eq!(table.rows.len(), crossed.inner.runs().len());
    let outer = f.plan.outer_conditions().len();
    let first_w = table.column("S1");
    assert_eq!(table.column(&format!("S{outer}")), first_w + outer - 1);
    for (run, row) in table.rows.iter().enumerate() {
        assert_eq!(row[0], format!("T{}", run + 1));
        let levels: Vec<f64> = row[1..first_w].iter().map(|c| num(c)).collect();
        assert_eq!(levels, crossed.inner.values(run));
        let printed: Vec<f64> = row[first_w..first_w + outer]
            .iter()
            .map(|c| num(c))
            .collect();
        for (p, w) in printed.iter().zip(&robust.surrogate_w[run]) {
            assert_printed(*p, *w, 3);
        }
        let mean_cell = num(&row[table.column("mean")]);
        assert_printed(mean_cell, robust.analysis.runs[run].mean, 3);
        assert!((mean_cell - mean(&printed)).abs() < 1e-3);
        assert_cell(&row[table.column("S/N")], robust.analysis.runs[run].sn, 3);
    }
    assert_figures(&s, &["fig6_mean_sn.svg"]);
}

#[test]
fn the_inner_runs_worst_cases_and_feasibility_are_the_decisions() {
    let f = fixture();
    let outcome = f
        .results
        .robust
        .limits
        .as_ref()
        .expect("the default limits");
    let s = section(limits, &f.results);
    let table = tables(&s.markdown()).swap_remove(1);
    assert_eq!(table, csv_table(&s, "limits_inner.csv"));
    assert_eq!(table.rows.len(), outcome.inner_worst.len());
    for (run, row) in table.rows.iter().enumerate() {
        for (k, limit) in outcome.limits.iter().enumerate() {
            let cell = &row[table.column(&format!("worst {}", output_label(&limit.output)))];
            assert_cell(cell, outcome.inner_worst[run][k], 3);
        }
        let feasible = if outcome.inner_feasible[run] {
            "yes"
        } else {
            "no"
        };
        assert_eq!(row[table.column("feasible")], feasible);
    }
}

#[test]
fn the_limits_section_refuses_the_soft_corner_and_confirms_the_candidates_on_the_runs() {
    let f = fixture();
    let robust = &f.results.robust;
    let outcome = robust.limits.as_ref().expect("the default limits");
    let s = section(limits, &f.results);
    let md = s.markdown();
    let all = tables(&md);
    assert_eq!(all.len(), 3, "{md}");
    assert_eq!(all[0], csv_table(&s, "limits.csv"));
    assert_eq!(all[2], csv_table(&s, "limits_confirmed.csv"));
    // The limits with their margins: the larger of 5 % and the error.
    let limit_table = &all[0];
    assert_eq!(limit_table.rows.len(), 3);
    for (row, limit) in limit_table.rows.iter().zip(&outcome.limits) {
        assert_eq!(row[0], output_label(&limit.output));
        assert!(md.contains(&limit.source), "{md}");
        assert_cell(&row[limit_table.column("limit")], limit.max, 3);
        let crossed = limit
            .crossed_shortfall
            .expect("the fixture simulates the crossed design");
        assert_eq!(
            limit.margin,
            (0.05 * limit.max).max(limit.surrogate_error).max(crossed)
        );
        assert_cell(&row[limit_table.column("margin")], limit.margin, 3);
    }
    // The fake travel exceeds 50 mm for soft air springs at speed: the
    // unconstrained best run is refused, and every candidate keeps 50 mm
    // less the margin on the surrogate.
    let feasible = outcome.inner_feasible.iter().filter(|&&ok| ok).count();
    assert!(feasible > 0 && feasible < outcome.inner_feasible.len());
    assert_eq!(
        number_before(&md, " of 16 inner runs keep every limit") as usize,
        feasible
    );
    assert!(outcome.refused.iter().any(|r| r.candidate == "best-run"));
    assert!(
        md.contains("breaks secondary_travel_max_mm on the surrogate"),
        "{md}"
    );
    let travel = outcome
        .limits
        .iter()
        .position(|l| l.output == "secondary_travel_max_mm")
        .expect("the travel limit");
    for worst in &outcome.candidate_worst {
        let limit = &outcome.limits[travel];
        assert!(
            worst[travel] <= limit.surrogate_bound() + 1e-9 * limit.max,
            "{worst:?}"
        );
    }
    // On the simulator (here the fake formula): the worst over the outer
    // array of each set, recomputed from the formula at the conditions.
    let confirmed = &all[2];
    let outer = f.plan.outer_conditions();
    let mut sets = vec![f.plan.initial_control().to_vec()];
    sets.extend(robust.candidates.iter().map(|c| c.control.numbers()));
    let travel_label = output_label("secondary_travel_max_mm");
    let travel_rows: Vec<&Vec<String>> = confirmed
        .rows
        .iter()
        .filter(|row| row[confirmed.column("limit on")] == travel_label)
        .collect();
    assert_eq!(travel_rows.len(), sets.len());
    assert_eq!(confirmed.rows.len(), sets.len() * outcome.limits.len());
    for (row, control) in travel_rows.into_iter().zip(sets) {
        let worst = outer
            .iter()
            .map(|c| fake_secondary_travel(&case_point(&f.plan, &control, c)))
            .fold(f64::NEG_INFINITY, f64::max);
        assert_cell(&row[confirmed.column("simulator worst")], worst, 3);
    }
    assert_figures(&s, &["limits_trade_off.svg"]);
    let conclusions = section(conclusions, &f.results).markdown();
    assert!(conclusions.contains("Limits beside W"), "{conclusions}");
    assert!(
        conclusions.contains(&format!("{feasible} of 16 inner runs keep them")),
        "{conclusions}"
    );
}

#[test]
fn response_tables_are_the_analysis_tables() {
    let f = fixture();
    let analysis = &f.results.robust.analysis;
    for (build, table, key) in [
        (sn_response as super::SectionFn, &analysis.sn_table, "sn"),
        (mean_response, &analysis.mean_table, "mean"),
    ] {
        let s = section(build, &f.results);
        let printed = only_table(&s);
        assert_eq!(printed, csv_table(&s, &format!("response_{key}.csv")));
        let levels = table
            .factors
            .iter()
            .map(|f| f.level_means.len())
            .max()
            .expect("factors");
        assert_eq!(printed.rows.len(), levels + 2);
        let mut deltas = Vec::new();
        for (k, factor) in table.factors.iter().enumerate() {
            let column = printed.column(&factor.name);
            assert_eq!(column, k + 1);
            let means: Vec<f64> = printed.rows[..factor.level_means.len()]
                .iter()
                .map(|r| num(&r[column]))
                .collect();
            for (p, m) in means.iter().zip(&factor.level_means) {
                assert_printed(*p, *m, 3);
            }
            let delta = num(&printed.row("Delta")[column]);
            assert_printed(delta, factor.delta, 3);
            assert!((delta - range(&means)).abs() < 1.5e-3);
            assert_eq!(num(&printed.row("Rank")[column]) as usize, factor.rank);
            deltas.push((delta, factor.rank));
        }
        // Rank 1 is the largest Delta.
        deltas.sort_by(|a, b| b.0.total_cmp(&a.0));
        let ranks: Vec<usize> = deltas.iter().map(|d| d.1).collect();
        assert_eq!(ranks, (1..=deltas.len()).collect::<Vec<_>>());
        assert_figures(&s, &[format!("main_effects_{key}.svg").as_str()]);
    }
}

/// The ANOVA table of a section, checked for its own arithmetic and
/// against `anova`.
fn check_anova(s: &Section, csv: &str, anova: &railopt_analysis::Anova) {
    let table = only_table(s);
    assert_eq!(table, csv_table(s, csv));
    assert_eq!(table.rows.len(), anova.rows.len() + 2);
    let (ss, percent, pooled) = (
        table.column("SS"),
        table.column("contribution %"),
        table.column("pooled"),
    );
    for (row, source) in table.rows.iter().zip(&anova.rows) {
        assert_eq!(row[0], source.source);
        assert_eq!(num(&row[1]) as usize, source.dof);
        assert_cell(&row[ss], source.ss, 4);
        assert_cell(&row[percent], source.percent, 1);
        assert_eq!(row[pooled] == "yes", source.pooled);
    }
    let error = table.row("error");
    assert_cell(&error[ss], anova.error.ss, 4);
    assert_cell(&error[percent], anova.error.percent, 1);
    assert_eq!(error[pooled], anova.error.pooled_sources.join(", "));
    let mut pooled_rows: Vec<&str> = table
        .rows
        .iter()
        .filter(|r| r[pooled] == "yes")
        .map(|r| r[0].as_str())
        .collect();
    let mut pooled_sources: Vec<&str> = anova
        .error
        .pooled_sources
        .iter()
        .map(String::as_str)
        .collect();
    pooled_rows.sort_unstable();
    pooled_sources.sort_unstable();
    assert_eq!(pooled_rows, pooled_sources);
    let total = table.row("total");
    assert_eq!(num(&total[1]) as usize, anova.total.dof);
    assert_cell(&total[ss], anova.total.ss, 4);
    if anova.orthogonal {
        // The unpooled factors and the error (which holds the pooled ones)
        // add up to the total.
        let kept: Vec<&Vec<String>> = table
            .rows
            .iter()
            .filter(|r| r[0] != "total" && r[pooled] != "yes")
            .collect();
        let ss_sum: f64 = kept.iter().map(|r| num(&r[ss])).sum();
        assert!((ss_sum - num(&total[ss])).abs() <= 1e-4 * kept.len() as f64);
        let percent_sum: f64 = kept.iter().map(|r| num(&r[percent])).sum();
        assert!((percent_sum - 100.0).abs() <= 0.05 * kept.len() as f64);
        let dof_sum: usize = kept.iter().map(|r| num(&r[1]) as usize).sum();
        assert_eq!(dof_sum, anova.total.dof);
    }
    assert_figures(s, &[]);
}

#[test]
fn sn_anova_is_the_analysis_anova() {
    let f = fixture();
    let s = section(sn_anova, &f.results);
    check_anova(&s, "anova_sn.csv", &f.results.robust.analysis.anova);
    assert_eq!(
        number_after(&s.markdown(), "effects under "),
        f.plan.config.robust.pool_below_percent
    );
}

#[test]
fn noise_anova_lists_the_noise_factors() {
    let f = fixture();
    let s = section(noise_anova, &f.results);
    check_anova(&s, "anova_noise.csv", &f.results.robust.noise_anova);
    let mut sources: Vec<String> = only_table(&s).rows.iter().map(|r| r[0].clone()).collect();
    sources.sort_unstable();
    assert_eq!(sources, ["error", "load", "radius", "speed", "total"]);
    // Radius cannot act on a linear vertical model: pooled, and said first.
    let anova = &f.results.robust.noise_anova;
    assert_eq!(anova.error.pooled_sources, ["radius"]);
    let markdown = s.markdown();
    let statement = markdown
        .find("Curve radius cannot change W")
        .expect("radius first");
    assert!(statement < markdown.find('|').expect("a table"));
}

#[test]
fn candidates_table_has_one_row_per_candidate() {
    let robust = &fixture().results.robust;
    let s = section(candidates, &fixture().results);
    let table = only_table(&s);
    assert_eq!(table.rows.len(), robust.candidates.len());
    for (row, c) in table.rows.iter().zip(&robust.candidates) {
        assert_eq!(row[0], c.name);
        assert_eq!(row[1], fmt_control(&c.control));
        assert_cell(&row[table.column("predicted S/N")], c.predicted_sn, 3);
        assert_cell(&row[table.column("predicted mean W")], c.predicted_mean, 3);
    }
    let continuous = robust.continuous.as_ref().expect("a continuous search");
    assert_eq!(
        number_after(&s.markdown(), "search used ") as usize,
        continuous.evaluations
    );
    assert_printed(
        number_after(&s.markdown(), "reached S/N "),
        continuous.sn,
        3,
    );
    assert_printed(
        number_before(&s.markdown(), " dB for the best"),
        robust.candidates[0].predicted_sn,
        3,
    );
    assert_figures(&s, &[]);
}

#[test]
fn truth_check_tables_are_the_simulated_w() {
    let results = &fixture().results;
    let truth = results.truth.as_ref().expect("a truth check");
    let s = section(truth_check, results);
    let all = tables(&s.markdown());
    assert_eq!(all.len(), 2);
    let measures = &all[0];
    assert_printed(measures.value("RMSE surrogate − simulator"), truth.rmse, 4);
    assert_printed(measures.value("max |error|"), truth.max_abs, 4);
    assert_printed(measures.value("R² (simulator as truth)"), truth.r2, 4);
    assert_printed(
        measures.value("Kendall τ-b of S/N per inner run"),
        truth.kendall_tau_sn,
        3,
    );
    assert_eq!(
        measures.row("best run (surrogate / simulator)")[1],
        format!(
            "T{} / T{}",
            results.robust.analysis.best_run + 1,
            truth.analysis.best_run + 1
        )
    );
    let simulated = &all[1];
    assert_eq!(simulated, &csv_table(&s, "crossed_simulated.csv"));
    assert_eq!(simulated.rows.len(), truth.simulated_w.len());
    for (row, (w, run)) in simulated
        .rows
        .iter()
        .zip(truth.simulated_w.iter().zip(&truth.analysis.runs))
    {
        assert_eq!(row.len(), 1 + w.len() + 2);
        for (cell, w) in row[1..=w.len()].iter().zip(w) {
            assert_cell(cell, *w, 3);
        }
        assert_cell(&row[simulated.column("mean")], run.mean, 3);
        assert_cell(&row[simulated.column("S/N")], run.sn, 3);
    }
    // The fixture's simulator is the formula itself.
    let f = fixture();
    let crossed = f.plan.crossed_design();
    let outer = f.plan.outer_conditions();
    assert_eq!(
        truth.simulated_w[0][0],
        fake_w(&case_point(&f.plan, &f.plan.inner_control(0), &outer[0]))
    );
    assert_eq!(crossed.outer.runs().len(), outer.len());
    assert_figures(&s, &[]);

    let mut without = results.clone();
    without.truth = None;
    let s = section(truth_check, &without);
    assert!(s.markdown().is_empty() && s.files.is_empty());
}

#[test]
fn extrapolation_marks_the_inputs_outside_the_training_box() {
    let ex = &fixture().results.extrapolation;
    let s = section(extrapolation, &fixture().results);
    let table = only_table(&s);
    assert_eq!(table.rows.len(), ex.factors.len());
    let interval = |cell: &str| -> (f64, f64) {
        let (lo, hi) = cell.split_once(" – ").expect("an interval");
        (num(lo), num(hi))
    };
    for (k, row) in table.rows.iter().enumerate() {
        assert_eq!(row[0], ex.factors[k]);
        assert_eq!(interval(&row[1]), ex.training_box[k]);
        assert_eq!(interval(&row[2]), ex.robust_box[k]);
        let (lo, hi) = ex.training_box[k];
        let (rlo, rhi) = ex.robust_box[k];
        // The default robust box is wider than the training box in the
        // suspension parameters, so those must be marked outside.
        if k < 4 {
            assert!(rlo < lo && rhi > hi);
        }
        assert_eq!(row[3] == "outside", ex.factors_outside.contains(&row[0]));
    }
    assert!(ex.factors_outside.iter().any(|f| f == "kpz"));
    assert_eq!(
        number_before(&s.markdown(), " of ") as usize,
        ex.points_outside
    );
    assert_eq!(
        number_before(&s.markdown(), " crossed-design points lie") as usize,
        ex.points_total
    );
    assert_figures(&s, &[]);
}

/// The two tables of a condition set: W per condition as in the set and
/// the CSV file, and comparisons that follow from those W.
fn check_condition_set(s: &Section, csv: &str, set: &railopt_analysis::study::ConditionSet) {
    let results = &fixture().results;
    let all = tables(&s.markdown());
    assert_eq!(all.len(), 2);
    let (per_condition, comparisons) = (&all[0], &all[1]);
    assert_eq!(per_condition, &csv_table(s, csv));
    assert_eq!(per_condition.rows.len(), set.conditions.len());
    let names = set_names(results);
    let columns: Vec<usize> = names
        .iter()
        .map(|n| per_condition.column(&format!("W {n}")))
        .collect();
    let mut printed = vec![Vec::new(); names.len()];
    for (k, (row, condition)) in per_condition.rows.iter().zip(&set.conditions).enumerate() {
        assert_eq!(row[0], format!("S{}", k + 1));
        let speed = condition.get("speed_kmh").expect("a speed").number();
        assert_cell(&row[1], speed, 1);
        let Some(FactorValue::Load(load)) = condition.get("load") else {
            panic!("a load in {condition:?}")
        };
        assert_eq!(row[2], load.name());
        for (p, &column) in printed.iter_mut().zip(&columns) {
            p.push(num(&row[column]));
        }
        assert_cell(&row[columns[0]], set.initial[k], 3);
        for (&column, w) in columns[1..].iter().zip(&set.candidates) {
            assert_cell(&row[column], w[k], 3);
        }
    }
    assert_eq!(comparisons.rows.len(), results.robust.candidates.len());
    let improvement = comparisons.column("mean improvement %");
    let reduction = comparisons.column("range reduction %");
    for (k, (row, cmp)) in comparisons.rows.iter().zip(&set.comparisons).enumerate() {
        assert_eq!(row[0], names[k + 1]);
        assert_cell(&row[1], cmp.mean_before, 3);
        assert_cell(&row[2], cmp.mean_after, 3);
        assert_cell(&row[improvement], cmp.mean_improvement_percent, 2);
        assert_cell(&row[reduction], cmp.range_reduction_percent, 1);
        // And they follow from the W printed above, up to their rounding.
        let (before, after) = (&printed[0], &printed[k + 1]);
        let from_table = 100.0 * (1.0 - mean(after) / mean(before));
        assert!((num(&row[improvement]) - from_table).abs() < 0.1);
        assert!((num(&row[1]) - mean(before)).abs() < 1.5e-3);
        assert!((num(&row[4]) - range(before)).abs() < 1.5e-3);
    }
}

#[test]
fn validation_tables_agree_with_the_comparisons() {
    let results = &fixture().results;
    let s = section(validation, results);
    check_condition_set(&s, "validation.csv", &results.validation);
    let plan = &fixture().plan;
    let outer: Vec<_> = plan
        .outer_conditions()
        .iter()
        .map(|noise| plan.noise_values(noise))
        .collect();
    assert_eq!(results.validation.conditions, outer);
    assert_figures(&s, &["fig7_validation.svg"]);
}

#[test]
fn second_set_tables_agree_with_the_comparisons() {
    let results = &fixture().results;
    let extra = results.extra_validation.as_ref().expect("a second set");
    let s = section(second_set, results);
    check_condition_set(&s, "extra_validation.csv", extra);
    assert_eq!(
        number_after(&s.markdown(), "Second set: ") as usize,
        extra.conditions.len()
    );
    assert_figures(&s, &[]);

    let mut without = results.clone();
    without.extra_validation = None;
    let s = section(second_set, &without);
    assert!(s.markdown().is_empty() && s.files.is_empty());
}

#[test]
fn sweeps_table_covers_every_swept_value() {
    let results = &fixture().results;
    let s = section(sweeps, results);
    let table = only_table(&s);
    assert_eq!(table, csv_table(&s, "sweeps.csv"));
    let total: usize = results.sweeps.iter().map(|s| s.values.len()).sum();
    assert_eq!(table.rows.len(), total);
    let mut rows = table.rows.iter();
    for sweep in &results.sweeps {
        for (k, value) in sweep.values.iter().enumerate() {
            let row = rows.next().expect("a row per value");
            assert_eq!(num(&row[1]), *value);
            assert_cell(&row[2], sweep.initial[k], 3);
            for (cell, w) in row[3..].iter().zip(&sweep.candidates) {
                assert_cell(cell, w[k], 3);
            }
        }
    }
    let base = &fixture().plan.config.sweeps;
    assert_eq!(number_after(&s.markdown(), "around "), base.base_speed_kmh);
    assert_figures(&s, &["fig9_speed.svg", "fig9_radius.svg", "fig9_load.svg"]);

    // A sweep without values has no figure and no rows.
    let mut fewer = results.clone();
    for sweep in &mut fewer.sweeps {
        if sweep.variable.as_str() == "load" {
            sweep.values.clear();
        }
    }
    let s = section(sweeps, &fewer);
    assert_figures(&s, &["fig9_speed.svg", "fig9_radius.svg"]);
    let load = results
        .sweeps
        .iter()
        .find(|s| s.variable.as_str() == "load")
        .expect("a load sweep");
    assert_eq!(only_table(&s).rows.len(), total - load.values.len());
}

#[test]
fn floor_acceleration_reports_rms_peak_and_the_ride_spectrum() {
    let results = &fixture().results;
    let histories = [
        cosine_history("initial", 0.3, 2.0, 0.0),
        cosine_history("best-run", 0.2, 2.0, 0.0),
    ];
    let s = floor_acceleration(inputs(results, &histories)).expect("the section renders");
    let table = only_table(&s);
    for (row, amplitude) in table.rows.iter().zip([0.3, 0.2]) {
        assert_cell(&row[1], amplitude / 2f64.sqrt(), 4);
        assert_cell(&row[2], amplitude, 4);
    }
    assert_eq!(table.rows[0][0], "initial");
    assert_figures(&s, &["fig8_time_history.svg", "spectrum.svg"]);

    let empty = floor_acceleration(inputs(results, &[])).expect("the section renders");
    assert!(empty.markdown().is_empty() && empty.files.is_empty());
}

#[test]
fn the_spectrum_figure_uses_the_studys_ride_index_windows() {
    let f = fixture();
    let ride = &f.plan.config.settings.ride;
    assert_eq!(ride.window, Window::Hann);
    let spectra_of = |plan: &StudyPlan, histories: &[NamedHistory]| {
        spectra(Inputs {
            plan,
            results: &f.results,
            histories,
        })
        .expect("spectra")
    };
    let histories = [
        cosine_history("initial", 0.3, 2.0, 0.0),
        cosine_history("best-run", 0.2, 2.0, 0.0),
    ];
    let hann = spectra_of(&f.plan, &histories);
    assert_eq!(hann.len(), 2);
    assert_eq!(hann[1].name, "best-run");
    // Only the ride index's band is drawn, on the bins of its windows.
    let df = 1.0 / ride.window_s;
    let first_bin = (ride.min_frequency_hz / df - 1e-9).ceil();
    let last_bin = (ride.max_frequency_hz / df + 1e-9).floor();
    for series in &hann {
        assert_eq!(series.x.len(), (last_bin - first_bin) as usize + 1);
        for (k, f) in series.x.iter().enumerate() {
            assert!((f / df - (first_bin + k as f64)).abs() < 1e-9, "{f} Hz");
        }
    }
    // The cosine sits on a bin: its amplitude there and, with Hann
    // windows, half of it either side.
    let k = hann[0]
        .x
        .iter()
        .position(|f| (f - 2.0).abs() < 1e-9)
        .expect("2 Hz is a bin");
    for (series, a) in hann.iter().zip([0.3, 0.2]) {
        assert!((series.y[k] / a - 1.0).abs() < 1e-9);
        assert!((series.y[k - 1] / (a / 2.0) - 1.0).abs() < 1e-9);
        assert!((series.y[k + 1] / (a / 2.0) - 1.0).abs() < 1e-9);
    }
    // A study with rectangular windows gets a rectangular-window figure.
    let mut rect_plan = f.plan.clone();
    rect_plan.config.settings.ride.window = Window::Rect;
    let rect = spectra_of(&rect_plan, &histories);
    for (series, a) in rect.iter().zip([0.3, 0.2]) {
        assert!((series.y[k] / a - 1.0).abs() < 1e-9);
        assert!(series.y[k + 1] < 1e-9 && series.y[k - 1] < 1e-9);
    }
    // Any signal: the figure is the ride module's spectrum (mean removal
    // included) over the band, bit for bit.
    let mut drifting = cosine_history("initial", 0.1, 3.0, 0.0);
    let rate = f.plan.config.settings.sample_rate_hz;
    for (i, a) in drifting.history.front_m_s2.iter_mut().enumerate() {
        *a += 0.05 * (i as f64 / rate).sqrt() + 0.02 * ((i * i) % 7) as f64;
    }
    for plan in [&f.plan, &rect_plan] {
        let settings = &plan.config.settings;
        let figure = spectra_of(plan, std::slice::from_ref(&drifting));
        let direct = railopt_simulator::ride::amplitude_spectrum(
            &drifting.history.front_m_s2,
            rate,
            &settings.ride,
        )
        .expect("a spectrum");
        let offset = direct
            .frequency_hz
            .iter()
            .position(|f| *f >= settings.ride.min_frequency_hz)
            .expect("a bin in the band");
        assert_eq!(
            figure[0].y,
            direct.amplitude[offset..offset + figure[0].y.len()]
        );
    }
}

#[test]
fn failures_are_listed_with_their_stage_and_reason() {
    let results = &fixture().results;
    let s = section(failures, results);
    assert!(s.markdown().is_empty() && s.files.is_empty());

    let mut failed = results.clone();
    failed.failures = vec![
        FailedJob {
            job: 17,
            stage: Stage::Truth { inner: 2, outer: 5 },
            reason: "solver diverged".to_owned(),
        },
        FailedJob {
            job: 301,
            stage: Stage::Training { run: 4 },
            reason: "signal too short".to_owned(),
        },
    ];
    let table = only_table(&section(failures, &failed));
    assert_eq!(table.rows.len(), 2);
    for (row, failure) in table.rows.iter().zip(&failed.failures) {
        assert_eq!(num(&row[0]) as u64, failure.job);
        assert_eq!(row[1], failure.stage.to_string());
        assert_eq!(row[2], failure.reason);
    }
    let md = section(conclusions, &failed).markdown();
    assert_eq!(
        number_after(line_with(&md, "simulations failed"), "- **") as usize,
        2
    );
}

#[test]
fn footer_names_every_parameter_set() {
    let f = fixture();
    let md = section(footer, &f.results).markdown();
    let sets = md
        .split("Parameter sets: ")
        .nth(1)
        .expect("the parameter sets")
        .trim_end()
        .trim_end_matches('.');
    let sets: Vec<&str> = sets.split("; ").collect();
    assert_eq!(sets[0], format!("initial = {}", initial_words(&f.plan)));
    assert_eq!(sets[1..], set_names(&f.results)[1..]);
    assert_eq!(number_after(sets[0], "Kpz "), f.plan.initial_control()[0]);
}

#[test]
fn the_report_is_its_sections_in_order_with_every_linked_file() {
    let f = fixture();
    let histories = [
        cosine_history("initial", 0.3, 2.0, 0.0),
        cosine_history("best-run", 0.2, 2.0, 0.0),
    ];
    let files = render(&f.plan, &f.results, &histories).expect("the report renders");
    let report = files
        .iter()
        .find(|f| f.name == "report.md")
        .expect("report.md");
    let report = std::str::from_utf8(&report.contents).expect("UTF-8 report");
    // Numbered sections appear once each, in order.
    let mut last = 0;
    for line in report.lines().filter(|l| l.starts_with("## ")) {
        if let Some(number) = line[3..].split('.').next().and_then(|n| n.parse().ok()) {
            assert_eq!(number, last + 1, "{line}");
            last = number;
        }
    }
    assert_eq!(last, 9);
    // Every section contributes its markdown, separated by blank lines.
    let inputs = inputs(&f.results, &histories);
    let mut offset = 0;
    for build in SECTIONS {
        let md = build(inputs).expect("the section renders").markdown();
        let found = report[offset..]
            .find(&md)
            .expect("the section is in the report");
        assert_eq!(found, 0, "sections follow each other");
        offset += md.len();
        if !md.is_empty() && offset < report.len() {
            assert!(md.ends_with("\n\n"), "{md}");
        }
    }
    assert_eq!(offset, report.len());
    // File names are unique, and every linked figure is there.
    let mut names: Vec<&str> = files.iter().map(|f| f.name.as_str()).collect();
    names.sort_unstable();
    let before = names.len();
    names.dedup();
    assert_eq!(names.len(), before, "duplicate file names");
    for link in figure_links(report) {
        assert!(names.contains(&link.as_str()), "{link} missing");
    }
    for csv in [
        "training.csv",
        "holdout.csv",
        "crossed_surrogate.csv",
        "response_sn.csv",
        "response_mean.csv",
        "anova_sn.csv",
        "anova_noise.csv",
        "crossed_simulated.csv",
        "validation.csv",
        "extra_validation.csv",
        "sweeps.csv",
        "montecarlo.csv",
    ] {
        assert!(names.contains(&csv), "{csv} missing");
    }
    // results.json is the results as their types serialize them, which
    // read back as the results (the phase-two jobs are the plan's, not
    // results, and left out), with each candidate's origin in words.
    let json = files
        .iter()
        .find(|f| f.name == "results.json")
        .expect("results.json");
    let json: serde_json::Value =
        serde_json::from_slice(&json.contents).expect("results.json parses");
    let mut expected = serde_json::to_value(&f.results).expect("the results serialize");
    // Read back from the text: a JSON value keeps no key order, and a
    // design's values by name keep the study's.
    let text = serde_json::to_string(&f.results).expect("the results serialize");
    let back: StudyResults = serde_json::from_str(&text).expect("they read back");
    let mut unplanned = f.results.clone();
    unplanned.robust.phase_two = Default::default();
    assert_eq!(back, unplanned);
    let candidates = expected["robust"]["candidates"]
        .as_array_mut()
        .expect("candidates");
    for (candidate, info) in candidates.iter_mut().zip(&f.results.robust.candidates) {
        candidate["origin"] = fmt_origin(&info.origin).into();
    }
    // The decision's candidates name their control values.
    let decided: Vec<serde_json::Value> = f
        .results
        .robust
        .decision
        .candidates
        .iter()
        .map(|c| {
            serde_json::json!({
                "name": c.name,
                "suspension": f.plan.control_values(&c.control),
            })
        })
        .collect();
    expected["robust"]["decision"] = serde_json::json!({ "candidates": decided });
    assert_eq!(json, expected);
    let back = |field: &str| json[field].clone();
    let runs: BTreeMap<u64, ModelOutputs> = serde_json::from_value(back("runs")).expect("runs");
    let training: Vec<Sample> = serde_json::from_value(back("training")).expect("training");
    // Every run of the study but the Monte Carlo stage's is there with all
    // its outputs.
    let two = &f.results.robust.phase_two;
    let montecarlo = two.montecarlo.ids();
    assert!(
        !montecarlo.is_empty(),
        "the fixture has a Monte Carlo stage"
    );
    let planned = f.plan.phase_one().len() + two.len() - two.montecarlo.len();
    assert_eq!(runs.len(), planned);
    assert!(runs.keys().all(|id| !montecarlo.contains(id)));
    let first = training.first().expect("a training run");
    assert_eq!(runs[&first.job], first.ride);
    assert_eq!(
        first.ride.extra.len(),
        11,
        "the built-in model's eleven outputs"
    );
    // The limits beside W reach results.json under their names.
    for limit in [
        "secondary_travel_max_mm",
        "primary_travel_max_mm",
        "wheel_unloading_max",
    ] {
        assert!(first.ride.get(limit).is_some(), "{limit} missing");
    }
    assert!(names.contains(&"modes.csv"), "modes.csv missing");
}

/// The planner shows phase two's size before the decision, from the
/// candidates the config asks for; the decision names exactly those (the
/// ones that coincide with another as its `same_as`).
#[test]
fn the_decision_names_the_candidates_the_plan_predicts() {
    let fx = fixture();
    let robust = &fx.results.robust;
    let named: usize = robust.candidates.iter().map(|c| 1 + c.same_as.len()).sum();
    assert_eq!(named, fx.plan.planned_candidates());
    assert_eq!(
        robust.phase_two.len(),
        fx.plan.phase_two_jobs(robust.decision.candidates.len())
    );
    assert!(robust.phase_two.len() <= fx.plan.planned_phase_two_jobs());
}

/// The Monte Carlo table against the W of the stage's runs, gathered here
/// from the plan's jobs and the runs' outputs alone.
#[test]
fn the_monte_carlo_table_is_the_statistics_of_the_stages_runs() {
    let f = fixture();
    let md = section(montecarlo, &f.results).markdown();
    let table = &tables(&md)[0];
    let sets = set_names(&f.results);
    assert_eq!(table.rows.len(), sets.len());
    let mut by_set: BTreeMap<String, Vec<(usize, f64)>> = BTreeMap::new();
    for job in f.results.robust.phase_two.jobs(&f.plan) {
        if let Stage::MonteCarlo { set, sample } = job.stage {
            let name = match set {
                ParamSet::Initial => "initial".to_owned(),
                ParamSet::Candidate(k) => f.results.robust.decision.candidates[k].name.clone(),
            };
            by_set.entry(name).or_default().push((
                sample,
                f.outcomes.response(job.id).expect("held").expect("a run"),
            ));
        }
    }
    let limit = f.plan.config.montecarlo.limit_w;
    for (name, mut runs) in by_set {
        runs.sort_by_key(|(sample, _)| *sample);
        let w: Vec<f64> = runs.iter().map(|(_, w)| *w).collect();
        let row = table.row(&name);
        let cell = |column: &str| row[table.column(column)].clone();
        assert_eq!(cell("runs"), w.len().to_string());
        let mean = w.iter().sum::<f64>() / w.len() as f64;
        assert_eq!(cell("mean W"), format!("{mean:.3}"));
        let mut sorted = w.clone();
        sorted.sort_by(f64::total_cmp);
        // ⌈0.95 · 40⌉ = 38: the 38th smallest.
        assert_eq!(cell("p95 W"), format!("{:.3}", sorted[37]));
        let above = w.iter().filter(|&&x| x > limit).count();
        assert_eq!(
            cell("P(W > limit)"),
            format!("{:.1} %", 100.0 * above as f64 / w.len() as f64)
        );
    }
    assert!(md.contains("Taguchi's ranking of the candidates"));
    assert!(md.contains("fig_montecarlo_ecdf.svg"));
    // The conclusions quote the chosen candidate's Monte Carlo mean.
    let mc = f.results.montecarlo.as_ref().expect("a Monte Carlo stage");
    let conclusions = section(conclusions, &f.results).markdown();
    let quoted = format!("mean W {:.3} → {:.3}", mc.sets[0].mean_w, mc.sets[1].mean_w);
    assert!(
        conclusions.contains("Robustness measured directly") && conclusions.contains(&quoted),
        "{quoted} in {conclusions}"
    );
}
