//! `railopt fit`: fit an RBF surrogate to samples and report honest errors.

use anyhow::{Context, bail};
use railopt_surrogate::{FitError, FitOptions, Kernel, RbfModel, Shape, fit};
use std::path::{Path, PathBuf};

/// Arguments of `railopt fit`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
CSV format: a header row, then one row per sample; one column per factor and \
a last column named `w` holding the response. The hold-out file has the same \
columns. The model scales inputs to the box of the training samples; quality \
is reported as leave-one-out (LOO) and hold-out errors, never as R² on the \
training points (an interpolant reproduces those exactly).")]
pub struct Args {
    /// Training samples (CSV: factor columns, last column `w`).
    #[arg(long, value_name = "SAMPLES.csv")]
    pub input: PathBuf,
    /// Radial basis function: imq (the paper's), mq, gaussian, cubic or tps.
    #[arg(long, default_value = "imq")]
    pub kernel: Kernel,
    /// Shape parameter c in unit-box coordinates, or `auto` (leave-one-out).
    #[arg(
        long,
        default_value = "auto",
        value_name = "auto|C",
        allow_hyphen_values = true
    )]
    pub shape: Shape,
    /// Points not used for fitting, for RMSE, R² and max error (same columns).
    #[arg(long, value_name = "FILE.csv")]
    pub holdout: Option<PathBuf>,
    /// Write the fitted model as JSON (atomically).
    #[arg(long, value_name = "MODEL.json")]
    pub out: Option<PathBuf>,
    /// Print the metrics as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Fit in raw units like the paper (distances in the factors' own units).
    #[arg(long)]
    pub raw_units: bool,
    /// Refuse interpolation systems with a larger 1-norm condition number.
    #[arg(long, default_value_t = 1e12)]
    pub max_condition: f64,
}

/// Samples read from a CSV file.
pub(crate) struct Samples {
    pub names: Vec<String>,
    pub points: Vec<Vec<f64>>,
    pub values: Vec<f64>,
}

/// Reads a CSV of factor columns and a last column `w`.
pub(crate) fn read_samples(path: &Path) -> anyhow::Result<Samples> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    let header: Vec<String> = reader
        .headers()
        .with_context(|| format!("cannot read the header of {}", path.display()))?
        .iter()
        .map(str::to_owned)
        .collect();
    let Some((last, names)) = header.split_last() else {
        bail!("{}: empty header", path.display());
    };
    if !last.eq_ignore_ascii_case("w") || names.is_empty() {
        bail!(
            "{}: expected factor columns followed by a last column `w`, found header {:?}",
            path.display(),
            header
        );
    }
    let mut points = Vec::new();
    let mut values = Vec::new();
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
        let row: Vec<f64> = record
            .iter()
            .enumerate()
            .map(|(j, field)| super::files::number(path, line, &header[j], field))
            .collect::<anyhow::Result<_>>()?;
        let (w, x) = row
            .split_last()
            .map(|(w, x)| (*w, x.to_vec()))
            .unwrap_or_default();
        points.push(x);
        values.push(w);
    }
    if points.is_empty() {
        bail!("{}: no data rows", path.display());
    }
    Ok(Samples {
        names: names.to_vec(),
        points,
        values,
    })
}

/// Restates a data error in the file's terms: the library counts data rows
/// and columns from 0, while the file has a header line and named columns.
fn in_file_terms(error: FitError, names: &[String]) -> anyhow::Error {
    let line = |row: usize| row + 2;
    match error {
        FitError::ConstantColumn { dim, value } => anyhow::anyhow!(
            "column `{}` is constant ({value}) in the training data",
            names.get(dim).map_or("?", String::as_str)
        ),
        FitError::DuplicatePoints { first, second } => anyhow::anyhow!(
            "duplicate points: lines {} and {} coincide",
            line(first),
            line(second)
        ),
        FitError::NonFinite { what, index } => {
            anyhow::anyhow!("non-finite {what} on line {}", line(index))
        }
        other => other.into(),
    }
}

/// Runs `railopt fit`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let samples = read_samples(&args.input)?;
    let options = FitOptions {
        kernel: args.kernel,
        shape: args.shape,
        max_condition: args.max_condition,
        unit_box: !args.raw_units,
        ..FitOptions::default()
    };
    let mut model = fit(&samples.points, &samples.values, None, &options)
        .map_err(|e| in_file_terms(e, &samples.names))
        .with_context(|| format!("fitting {}", args.input.display()))?
        .with_names(samples.names.clone())?;
    if let Some(path) = &args.holdout {
        let holdout = read_samples(path)?;
        if holdout.names != samples.names {
            bail!(
                "{}: columns {:?} differ from the training columns {:?}",
                path.display(),
                holdout.names,
                samples.names
            );
        }
        let metrics = model
            .holdout(&holdout.points, &holdout.values)
            .map_err(|e| in_file_terms(e, &holdout.names))
            .with_context(|| format!("evaluating {}", path.display()))?;
        model = model.with_holdout(metrics);
    }
    if let Some(out) = &args.out {
        super::files::write_atomically(out, model.to_json().as_bytes())?;
    }
    if args.json {
        let summary = serde_json::json!({
            "kernel": model.kernel,
            "shape": model.shape,
            "unit_box": model.unit_box,
            "n": model.weights.len(),
            "factors": model.names,
            "lower": model.lower,
            "upper": model.upper,
            "metrics": model.metrics,
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_text(&model, &args);
    }
    Ok(())
}

fn print_text(model: &RbfModel, args: &Args) {
    let m = &model.metrics;
    println!(
        "kernel {}  shape c = {:.6}{}  ({} points, {} factors: {})",
        model.kernel,
        model.shape,
        if model.kernel.has_shape() {
            ""
        } else {
            " (unused)"
        },
        model.weights.len(),
        model.dims(),
        model.names.join(", ")
    );
    println!(
        "inputs: {}",
        if model.unit_box {
            "scaled to the unit box of the training samples"
        } else {
            "raw units"
        }
    );
    println!("condition number (1-norm): {:.3e}", m.condition_number);
    println!(
        "leave-one-out: RMSE {:.6}  Q2 {:.6}  max |e| {:.6}",
        m.loo_rmse, m.loo_q2, m.loo_max_abs
    );
    if let Some(h) = &m.holdout {
        println!(
            "hold-out ({} points, {} outside the training box): RMSE {:.6}  R2 {:.6}  max |e| {:.6}",
            h.n, h.extrapolated, h.rmse, h.r2, h.max_abs
        );
    } else {
        println!("hold-out: none given (--holdout FILE.csv)");
    }
    for w in &m.warnings {
        println!("warning: {}", serde_json::to_string(w).unwrap_or_default());
    }
    if let Some(out) = &args.out {
        println!("model written to {}", out.display());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("railopt-fit-test-{}-{name}", std::process::id()))
    }

    #[test]
    fn samples_need_a_last_w_column_and_numbers() {
        let path = scratch("samples.csv");
        std::fs::write(&path, "a, b, w\n1, 2, 3\n4, 5, 6\n").unwrap_or_else(|e| panic!("{e}"));
        let s = read_samples(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.names, vec!["a", "b"]);
        assert_eq!(s.points, vec![vec![1.0, 2.0], vec![4.0, 5.0]]);
        assert_eq!(s.values, vec![3.0, 6.0]);
        std::fs::write(&path, "a,b,y\n1,2,3\n").unwrap_or_else(|e| panic!("{e}"));
        assert!(read_samples(&path).is_err());
        std::fs::write(&path, "a,b,w\n1,oops,3\n").unwrap_or_else(|e| panic!("{e}"));
        let message = format!(
            "{:#}",
            read_samples(&path).err().map_or(anyhow::anyhow!(""), |e| e)
        );
        assert!(
            message.contains("line 2") && message.contains("`b`"),
            "{message}"
        );
        std::fs::remove_file(&path).unwrap_or_else(|e| panic!("{e}"));
    }
}
