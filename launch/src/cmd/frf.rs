//! `railopt frf`: magnitude of the car-body floor acceleration per unit rail
//! displacement (same profile on both rails, each wheelset delayed), on the
//! centreline above the front bogie, at the car centre and above the rear
//! bogie, in (m/s²)/m.

use std::io::Write;

use railopt_simulator::{Load, ModelKind, Suspension, VehicleParams};

use super::simulate::parse_model;

/// Arguments of `railopt frf`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Running speed (km/h).
    #[arg(
        long,
        value_name = "KMH",
        default_value_t = 300.0,
        allow_hyphen_values = true
    )]
    pub speed: f64,
    /// Frequencies START:STOP:STEP in Hz, e.g. 0.5:20:0.1.
    #[arg(long, value_name = "START:STOP:STEP", allow_hyphen_values = true)]
    pub freq: String,
    /// Car-body model: rigid or flexible.
    #[arg(long, value_name = "rigid|flexible", value_parser = parse_model, default_value = "rigid")]
    pub model: ModelKind,
    /// Passenger load: no, half or full.
    #[arg(long, value_name = "no|half|full", default_value = "no")]
    pub load: Load,
    /// Print `{"freq_hz": [...], "front": [...], "centre": [...], "rear": [...]}`.
    #[arg(long)]
    pub json: bool,
}

/// Largest number of frequencies accepted.
const MAX_FREQUENCIES: f64 = 1e6;

/// Parses `START:STOP:STEP` into the list of frequencies.
pub fn parse_range(text: &str) -> anyhow::Result<Vec<f64>> {
    let parts: Vec<&str> = text.split(':').collect();
    let [start, stop, step] = parts.as_slice() else {
        anyhow::bail!("--freq `{text}`: expected START:STOP:STEP");
    };
    let number = |name: &str, s: &str| -> anyhow::Result<f64> {
        let v: f64 = s
            .trim()
            .parse()
            .map_err(|_| anyhow::anyhow!("--freq {name} `{s}` is not a number"))?;
        if !v.is_finite() || v <= 0.0 {
            anyhow::bail!("--freq {name} must be a positive number, got {s}");
        }
        Ok(v)
    };
    let (start, stop, step) = (
        number("START", start)?,
        number("STOP", stop)?,
        number("STEP", step)?,
    );
    if stop < start {
        anyhow::bail!("--freq STOP ({stop}) is below START ({start})");
    }
    let count = ((stop - start) / step + 1e-9).floor() + 1.0;
    if count > MAX_FREQUENCIES {
        anyhow::bail!("--freq gives {count} frequencies, more than {MAX_FREQUENCIES}");
    }
    Ok((0..count as usize)
        .map(|i| start + i as f64 * step)
        .collect())
}

/// Runs `railopt frf`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let freqs = parse_range(&args.freq)?;
    let response = railopt_simulator::frf(
        &VehicleParams::default(),
        &Suspension::default(),
        args.load,
        args.model,
        args.speed,
        &freqs,
    )?;
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    if args.json {
        writeln!(out, "{}", serde_json::to_string(&response)?)?;
    } else {
        writeln!(out, "freq_hz,front,centre,rear")?;
        for i in 0..response.freq_hz.len() {
            writeln!(
                out,
                "{},{},{},{}",
                response.freq_hz[i], response.front[i], response.centre[i], response.rear[i]
            )?;
        }
    }
    out.flush()?;
    Ok(())
}
