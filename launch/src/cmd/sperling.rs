//! `railopt sperling`: Sperling ride index of a one-column acceleration
//! signal (m/s²), GB 5599 spectral method or filter method.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use railopt_simulator::ride::{self, Direction};
use railopt_simulator::{RideMethod, RideSettings, Window};
use serde::Serialize;

/// Arguments of `railopt sperling`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// One-column CSV of accelerations in m/s² (an optional header line).
    #[arg(long, value_name = "FILE.csv")]
    pub input: PathBuf,
    /// Sample rate (Hz).
    #[arg(long, value_name = "HZ", allow_hyphen_values = true)]
    pub rate: f64,
    /// Method: gb5599 (spectral) or filter.
    #[arg(long, value_name = "gb5599|filter", value_parser = parse_method, default_value = "gb5599")]
    pub method: RideMethod,
    /// Spectral window: hann or rect.
    #[arg(long, value_name = "hann|rect", value_parser = parse_window, default_value = "hann")]
    pub window: Window,
    /// Direction of the signal: vertical or lateral weighting.
    #[arg(long, value_name = "vertical|lateral", value_parser = parse_direction, default_value = "vertical")]
    pub direction: Direction,
    /// Print `{"w": ..., "window_w": [...]}`.
    #[arg(long)]
    pub json: bool,
}

fn parse_method(text: &str) -> Result<RideMethod, String> {
    match text {
        "gb5599" => Ok(RideMethod::Gb5599),
        "filter" => Ok(RideMethod::Filter),
        other => Err(format!(
            "unknown method `{other}` (expected gb5599 or filter)"
        )),
    }
}

fn parse_window(text: &str) -> Result<Window, String> {
    match text {
        "hann" => Ok(Window::Hann),
        "rect" => Ok(Window::Rect),
        other => Err(format!("unknown window `{other}` (expected hann or rect)")),
    }
}

fn parse_direction(text: &str) -> Result<Direction, String> {
    match text {
        "vertical" => Ok(Direction::Vertical),
        "lateral" => Ok(Direction::Lateral),
        other => Err(format!(
            "unknown direction `{other}` (expected vertical or lateral)"
        )),
    }
}

/// Reads a one-column signal; a first line that is not a number is a header.
pub fn read_signal(text: &str) -> anyhow::Result<Vec<f64>> {
    let mut signal = Vec::new();
    let mut seen_line = false;
    for (index, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if line.contains(',') || line.contains(';') || line.contains('\t') {
            anyhow::bail!("line {}: expected one column, got `{line}`", index + 1);
        }
        match line.parse::<f64>() {
            Ok(v) => signal.push(v),
            Err(_) if !seen_line => {}
            Err(_) => anyhow::bail!("line {}: `{line}` is not a number", index + 1),
        }
        seen_line = true;
    }
    Ok(signal)
}

#[derive(Serialize)]
struct Report<'a> {
    w: f64,
    window_w: &'a [f64],
}

/// Runs `railopt sperling`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.input)
        .with_context(|| format!("cannot read {}", args.input.display()))?;
    let signal = read_signal(&text).with_context(|| format!("{}", args.input.display()))?;
    let settings = RideSettings {
        method: args.method,
        window: args.window,
        ..RideSettings::default()
    };
    let result = ride::sperling(&signal, args.rate, &settings, args.direction)?;
    let mut out = std::io::stdout().lock();
    if args.json {
        let report = Report {
            w: result.w,
            window_w: &result.window_w,
        };
        writeln!(out, "{}", serde_json::to_string(&report)?)?;
    } else {
        writeln!(
            out,
            "W = {:.4}  ({} windows)",
            result.w,
            result.window_w.len()
        )?;
    }
    Ok(())
}
