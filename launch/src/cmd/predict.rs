//! `railopt predict`: evaluate a fitted surrogate at points from a CSV file.

use anyhow::{Context, bail};
use railopt_surrogate::RbfModel;
use std::path::PathBuf;

/// Arguments of `railopt predict`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
POINTS.csv: a header row and one column per factor, in the model's order (if \
the model stores factor names, the header must match them). A last column `w` \
is allowed and ignored. Output (stdout): CSV with the input columns, \
`prediction` and `extrapolated` (true when the point lies outside the \
training box; the surrogate is then not to be trusted).")]
pub struct Args {
    /// Model written by `railopt fit --out`.
    #[arg(long, value_name = "MODEL.json")]
    pub model: PathBuf,
    /// Points to evaluate (CSV with header).
    #[arg(long, value_name = "POINTS.csv")]
    pub input: PathBuf,
}

/// Runs `railopt predict`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.model)
        .with_context(|| format!("cannot read {}", args.model.display()))?;
    let model =
        RbfModel::from_json(&text).with_context(|| format!("loading {}", args.model.display()))?;
    let path = &args.input;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    let mut header: Vec<String> = reader.headers()?.iter().map(str::to_owned).collect();
    let d = model.dims();
    if header.len() == d + 1 && header.last().is_some_and(|h| h.eq_ignore_ascii_case("w")) {
        header.pop();
    }
    if header.len() != d {
        bail!(
            "{}: {} factor columns, the model has {d}",
            path.display(),
            header.len()
        );
    }
    if !model.names.is_empty() && header != model.names {
        bail!(
            "{}: columns {:?} differ from the model's factors {:?}",
            path.display(),
            header,
            model.names
        );
    }
    let mut writer = csv::Writer::from_writer(std::io::stdout().lock());
    let mut out_header = header.clone();
    out_header.push("prediction".to_owned());
    out_header.push("extrapolated".to_owned());
    writer.write_record(&out_header)?;
    let mut outside = 0usize;
    let mut rows = 0usize;
    for (i, record) in reader.records().enumerate() {
        let line = i + 2;
        let record = record.with_context(|| format!("{}: line {line}", path.display()))?;
        let x: Vec<f64> = record
            .iter()
            .take(d)
            .enumerate()
            .map(|(j, field)| super::files::number(path, line, &header[j], field))
            .collect::<anyhow::Result<_>>()?;
        let p = model
            .predict(&x)
            .with_context(|| format!("{}: line {line}", path.display()))?;
        outside += usize::from(p.extrapolated);
        rows += 1;
        let mut fields: Vec<String> = record.iter().take(d).map(str::to_owned).collect();
        fields.push(p.value.to_string());
        fields.push(p.extrapolated.to_string());
        writer.write_record(&fields)?;
    }
    writer.flush()?;
    if outside > 0 {
        railopt_messages::log_line!(
            "railopt: warning: {outside} of {rows} points lie outside the training box (extrapolated)"
        );
    }
    Ok(())
}
