//! `railopt taguchi`: Taguchi analysis of a crossed design read from CSV.

use anyhow::{Context, bail};
use railopt_analysis::{Goal, InnerArray, Optimum, ResponseTable, TaguchiAnalysis, analyze};
use serde_json::{Value, json};
use std::path::PathBuf;

/// Arguments of `railopt taguchi`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
CROSSED.csv has the shape of the study's Table 5: a header row, then one row \
per inner run. The first N columns (N = --factors, default 4) hold the inner \
factors' level codes, 1-based integers, named by their header; every further \
column is one outer condition (running condition) and holds the response of \
that inner run under it. A factor's level count is its largest code.\n\n\
Output: per run mean, standard deviation and S/N; response tables for S/N and \
means (level averages, Delta, Rank); ANOVA on S/N; the best run (largest S/N, \
what the study chose) and the main-effects optimum (best level of each \
factor, possibly no run of the array), both with additive-model predictions. \
Runs and levels are 1-based in the output.")]
pub struct Args {
    /// Crossed design (CSV: N code columns, then one column per outer condition).
    #[arg(long, value_name = "CROSSED.csv")]
    pub input: PathBuf,
    /// S/N ratio: smaller (the ride index), larger or nominal.
    #[arg(long, default_value = "smaller")]
    pub goal: Goal,
    /// Number of leading inner-factor code columns.
    #[arg(long, default_value_t = 4, value_name = "N")]
    pub factors: usize,
    /// Pool factors contributing less than this percent into the ANOVA error.
    #[arg(long, default_value_t = 0.0, value_name = "PERCENT")]
    pub pool: f64,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `railopt taguchi`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let path = &args.input;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    let header: Vec<String> = reader.headers()?.iter().map(str::to_owned).collect();
    let k = args.factors;
    if k == 0 {
        bail!("--factors must be at least 1");
    }
    if header.len() <= k {
        bail!(
            "{}: {} columns, but {k} code columns plus at least one outer condition are needed (see --factors)",
            path.display(),
            header.len()
        );
    }
    let mut codes = Vec::new();
    let mut responses = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let line = i + 2;
        let record = record.with_context(|| format!("{}: line {line}", path.display()))?;
        if record.len() != header.len() {
            bail!(
                "{}: line {line} has {} fields, the header {}",
                path.display(),
                record.len(),
                header.len()
            );
        }
        let mut row = Vec::with_capacity(k);
        for (j, field) in record.iter().take(k).enumerate() {
            let code: usize = field.parse().ok().filter(|&c| c >= 1).with_context(|| {
                format!(
                    "{}: line {line}, column `{}`: level codes are 1-based integers, got '{field}'",
                    path.display(),
                    header[j]
                )
            })?;
            row.push(code - 1);
        }
        let y: Vec<f64> = record
            .iter()
            .enumerate()
            .skip(k)
            .map(|(j, field)| super::files::number(path, line, &header[j], field))
            .collect::<anyhow::Result<_>>()?;
        codes.push(row);
        responses.push(y);
    }
    let inner = InnerArray::from_codes(header[..k].to_vec(), codes)
        .with_context(|| format!("{}", path.display()))?;
    let analysis = analyze(&inner, &responses, args.goal, args.pool)
        .with_context(|| format!("analysing {}", path.display()))?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&to_json(&inner, &header[k..], &analysis))?
        );
    } else {
        print_text(&inner, &analysis);
    }
    Ok(())
}

fn one_based(levels: &[usize]) -> Vec<usize> {
    levels.iter().map(|l| l + 1).collect()
}

fn optimum_json(o: &Optimum) -> Value {
    json!({
        "levels": one_based(&o.levels),
        "predicted_sn": o.predicted_sn,
        "predicted_mean": o.predicted_mean,
        "is_array_run": o.is_array_run.map(|r| r + 1),
    })
}

fn to_json(inner: &InnerArray, outer: &[String], a: &TaguchiAnalysis) -> Value {
    let runs: Vec<Value> = a
        .runs
        .iter()
        .zip(&inner.codes)
        .enumerate()
        .map(|(i, (r, c))| {
            json!({"run": i + 1, "levels": one_based(c), "mean": r.mean, "std_dev": r.std_dev, "sn": r.sn})
        })
        .collect();
    json!({
        "goal": a.goal,
        "factors": inner.factor_names,
        "levels": inner.levels,
        "outer_conditions": outer,
        "runs": runs,
        "sn": a.runs.iter().map(|r| r.sn).collect::<Vec<_>>(),
        "mean": a.runs.iter().map(|r| r.mean).collect::<Vec<_>>(),
        "sn_table": a.sn_table,
        "mean_table": a.mean_table,
        "anova": a.anova,
        "best_run": a.best_run + 1,
        "best_run_prediction": optimum_json(&a.best_run_prediction),
        "main_effects_optimum": optimum_json(&a.main_effects_optimum),
    })
}

fn print_table(title: &str, t: &ResponseTable) {
    println!("\n{title} (grand mean {:.4})", t.grand_mean);
    let levels = t
        .factors
        .iter()
        .map(|f| f.level_means.len())
        .max()
        .unwrap_or(0);
    print!("{:<8}", "level");
    for f in &t.factors {
        print!("{:>12}", f.name);
    }
    println!();
    for l in 0..levels {
        print!("{:<8}", l + 1);
        for f in &t.factors {
            match f.level_means.get(l) {
                Some(m) => print!("{m:>12.4}"),
                None => print!("{:>12}", ""),
            }
        }
        println!();
    }
    print!("{:<8}", "Delta");
    for f in &t.factors {
        print!("{:>12.4}", f.delta);
    }
    println!();
    print!("{:<8}", "Rank");
    for f in &t.factors {
        print!("{:>12}", f.rank);
    }
    println!();
}

fn print_text(inner: &InnerArray, a: &TaguchiAnalysis) {
    println!("goal: {}-the-better; {} inner runs", a.goal, a.runs.len());
    println!(
        "{:>4}  {:<16}{:>10}{:>10}{:>10}",
        "run", "levels", "mean", "std", "S/N dB"
    );
    for (i, (r, c)) in a.runs.iter().zip(&inner.codes).enumerate() {
        let levels: Vec<String> = c.iter().map(|l| (l + 1).to_string()).collect();
        println!(
            "{:>4}  {:<16}{:>10.4}{:>10.4}{:>10.4}",
            i + 1,
            levels.join(" "),
            r.mean,
            r.std_dev,
            r.sn
        );
    }
    print_table("Response table for S/N ratios", &a.sn_table);
    print_table("Response table for means", &a.mean_table);
    println!(
        "\nANOVA of S/N ratios{}",
        if a.anova.orthogonal {
            ""
        } else {
            " (array not orthogonal: SS do not add up)"
        }
    );
    println!(
        "{:<12}{:>5}{:>14}{:>14}{:>10}{:>9}",
        "source", "DOF", "SS", "MS", "F", "%"
    );
    for r in &a.anova.rows {
        let f = match (r.pooled, r.f) {
            (true, _) => "pooled".to_owned(),
            (false, Some(f)) => format!("{f:.3}"),
            (false, None) => "-".to_owned(),
        };
        println!(
            "{:<12}{:>5}{:>14.6}{:>14.6}{:>10}{:>9.2}",
            r.source, r.dof, r.ss, r.ms, f, r.percent
        );
    }
    let e = &a.anova.error;
    let ms = e.ms.map_or("-".to_owned(), |m| format!("{m:.6}"));
    println!(
        "{:<12}{:>5}{:>14.6}{:>14}{:>10}{:>9.2}",
        "error", e.dof, e.ss, ms, "", e.percent
    );
    println!(
        "{:<12}{:>5}{:>14.6}",
        "total", a.anova.total.dof, a.anova.total.ss
    );
    let describe = |o: &Optimum| {
        let levels: Vec<String> = inner
            .factor_names
            .iter()
            .zip(&o.levels)
            .map(|(n, l)| format!("{n}={}", l + 1))
            .collect();
        format!(
            "{}  predicted S/N {:.4} dB, mean {:.4}{}",
            levels.join(" "),
            o.predicted_sn,
            o.predicted_mean,
            o.is_array_run
                .map_or(" (not a run of the array)".to_owned(), |r| format!(
                    " (run {})",
                    r + 1
                ))
        )
    };
    println!(
        "\nbest run: {} (S/N {:.4} dB, mean {:.4}); {}",
        a.best_run + 1,
        a.runs[a.best_run].sn,
        a.runs[a.best_run].mean,
        describe(&a.best_run_prediction)
    );
    println!(
        "main-effects optimum: {}",
        describe(&a.main_effects_optimum)
    );
}
