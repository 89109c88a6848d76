//! `railopt track`: a random track irregularity profile as CSV
//! (`position_m,left_m,right_m`) on standard output.

use std::io::Write;

use railopt_simulator::{
    DEFAULT_MAX_WAVELENGTH_M, DEFAULT_MIN_WAVELENGTH_M, Spectrum, TrackSettings, VehicleParams,
    track,
};

/// Arguments of `railopt track`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Spectrum: german-high or german-low.
    #[arg(long, value_name = "german-high|german-low", value_parser = parse_spectrum, default_value = "german-high")]
    pub spectrum: Spectrum,
    /// Section length (m); the profile is periodic with this length.
    #[arg(
        long,
        value_name = "M",
        default_value_t = TrackSettings::default().section_length_m,
        allow_hyphen_values = true
    )]
    pub length: f64,
    /// Distance between output points (m).
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.25,
        allow_hyphen_values = true
    )]
    pub step: f64,
    /// Seed of the random phases.
    #[arg(long, value_name = "N", default_value_t = TrackSettings::default().seed)]
    pub seed: u64,
    /// A factor on the irregularity's amplitude (1: the spectrum as given).
    #[arg(long, value_name = "Q", default_value_t = TrackSettings::default().quality)]
    pub quality: f64,
    /// Shortest wavelength of the band (m); the study's default band.
    #[arg(
        long,
        value_name = "M",
        default_value_t = DEFAULT_MIN_WAVELENGTH_M,
        allow_hyphen_values = true
    )]
    pub min_wavelength: f64,
    /// Longest wavelength of the band (m); the study's default band.
    #[arg(
        long,
        value_name = "M",
        default_value_t = DEFAULT_MAX_WAVELENGTH_M,
        allow_hyphen_values = true
    )]
    pub max_wavelength: f64,
}

fn parse_spectrum(text: &str) -> Result<Spectrum, String> {
    match text {
        "german-high" => Ok(Spectrum::GermanHigh),
        "german-low" => Ok(Spectrum::GermanLow),
        other => Err(format!(
            "unknown spectrum `{other}` (expected german-high or german-low)"
        )),
    }
}

/// Runs `railopt track`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let settings = TrackSettings {
        spectrum: args.spectrum,
        min_wavelength_m: args.min_wavelength,
        max_wavelength_m: args.max_wavelength,
        section_length_m: args.length,
        seed: args.seed,
        quality: args.quality,
    };
    let b = VehicleParams::default().contact_semi_spacing_m;
    let t = track::generate(&settings, b, args.step)?;
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    writeln!(out, "position_m,left_m,right_m")?;
    for i in 0..t.position_m.len() {
        writeln!(out, "{},{},{}", t.position_m[i], t.left_m[i], t.right_m[i])?;
    }
    out.flush()?;
    Ok(())
}
