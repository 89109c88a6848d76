//! `railopt simulate`: one run of the vehicle over the track, printing its
//! Sperling ride index (text or `--json`), optionally writing the recorded
//! floor accelerations as CSV; or, with `--job`, the built-in model serving
//! jobs of the protocol `railopt-job/1`, so it can stand as a study's
//! external model.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use railopt_simulator::{
    Load, ModelKind, ModelOutputs, RunOutput, SimulationCase, SolverKind, protocol,
};
use serde::Serialize;

/// Arguments of `railopt simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Primary vertical stiffness per axle box (kN/m; Table 1: 1000).
    #[arg(long, value_name = "KN_PER_M", allow_hyphen_values = true)]
    pub kpz: Option<f64>,
    /// Primary vertical damping per axle box (kN·s/m; Table 1: 25).
    #[arg(long, value_name = "KNS_PER_M", allow_hyphen_values = true)]
    pub cpz: Option<f64>,
    /// Secondary vertical stiffness per air spring (kN/m; Table 1: 154).
    #[arg(long, value_name = "KN_PER_M", allow_hyphen_values = true)]
    pub ksz: Option<f64>,
    /// Secondary vertical damping per damper (kN·s/m; Table 1: 40).
    #[arg(long, value_name = "KNS_PER_M", allow_hyphen_values = true)]
    pub csz: Option<f64>,
    /// Running speed (km/h; default 300).
    #[arg(long, value_name = "KMH", allow_hyphen_values = true)]
    pub speed: Option<f64>,
    /// Passenger load: no, half or full (default no).
    #[arg(long, value_name = "no|half|full")]
    pub load: Option<Load>,
    /// Curve radius (m); the section runs tangent → transition → curve.
    #[arg(
        long,
        value_name = "M",
        conflicts_with = "straight",
        allow_hyphen_values = true
    )]
    pub radius: Option<f64>,
    /// Straight track (the default).
    #[arg(long)]
    pub straight: bool,
    /// Solver: time or freq (default time; freq needs straight track).
    #[arg(long, value_name = "time|freq|hybrid", value_parser = parse_solver)]
    pub solver: Option<SolverKind>,
    /// Car-body model: rigid or flexible (default rigid).
    #[arg(long, value_name = "rigid|flexible", value_parser = parse_model)]
    pub model: Option<ModelKind>,
    /// Seed of the track irregularity phases (default 1).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// A TOML simulation case (vehicle, suspension, condition, settings);
    /// the flags above override it.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write time and floor accelerations as CSV
    /// (`time_s,front_m_s2,centre_m_s2,rear_m_s2`).
    #[arg(long, value_name = "FILE.csv")]
    pub write_history: Option<PathBuf>,
    /// Run the jobs (protocol railopt-job/1) in FILE, `-` for stdin, one
    /// after the other, printing one result line per job as soon as it is
    /// done: the built-in model as an external model.
    #[arg(long, value_name = "FILE|-", conflicts_with_all = [
        "kpz", "cpz", "ksz", "csz", "speed", "load", "radius", "straight",
        "solver", "model", "seed", "config", "json", "write_history",
    ])]
    pub job: Option<PathBuf>,
}

/// Parses `time|freq|hybrid`.
pub fn parse_solver(text: &str) -> Result<SolverKind, String> {
    match text {
        "time" => Ok(SolverKind::Time),
        "freq" => Ok(SolverKind::Freq),
        "hybrid" => Ok(SolverKind::Hybrid),
        other => Err(format!(
            "unknown solver `{other}` (expected time, freq or hybrid)"
        )),
    }
}

/// Parses `rigid|flexible`.
pub fn parse_model(text: &str) -> Result<ModelKind, String> {
    match text {
        "rigid" => Ok(ModelKind::Rigid),
        "flexible" => Ok(ModelKind::Flexible),
        other => Err(format!(
            "unknown model `{other}` (expected rigid or flexible)"
        )),
    }
}

/// The JSON printed by `--json`.
#[derive(Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    output: &'a RunOutput,
    speed_kmh: f64,
    load: Load,
    radius_m: Option<f64>,
    solver: SolverKind,
    model: ModelKind,
    seed: u64,
}

/// Builds the case from the config file and the flags.
fn case_from(args: &Args) -> anyhow::Result<SimulationCase> {
    let mut case = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            toml::from_str::<SimulationCase>(&text)
                .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.message()))?
        }
        None => SimulationCase::default(),
    };
    let s = &mut case.suspension;
    if let Some(v) = args.kpz {
        s.kpz_kn_per_m = v;
    }
    if let Some(v) = args.cpz {
        s.cpz_kns_per_m = v;
    }
    if let Some(v) = args.ksz {
        s.ksz_kn_per_m = v;
    }
    if let Some(v) = args.csz {
        s.csz_kns_per_m = v;
    }
    if let Some(v) = args.speed {
        case.condition.speed_kmh = v;
    }
    if let Some(v) = args.load {
        case.condition.load = v;
    }
    if args.straight {
        case.condition.radius_m = None;
    }
    if let Some(r) = args.radius {
        case.condition.radius_m = Some(r);
    }
    if let Some(v) = args.solver {
        case.settings.solver = v;
    }
    if let Some(v) = args.model {
        case.settings.model = v;
    }
    if let Some(v) = args.seed {
        case.settings.track.seed = v;
    }
    Ok(case)
}

/// Serves the jobs of `source` (a file, or stdin for `-`).
fn serve_jobs(source: &std::path::Path) -> anyhow::Result<()> {
    let input: Box<dyn std::io::Read> = if source == std::path::Path::new("-") {
        Box::new(std::io::stdin().lock())
    } else {
        Box::new(
            std::fs::File::open(source)
                .with_context(|| format!("cannot read the job file {}", source.display()))?,
        )
    };
    let mut stdout = std::io::stdout().lock();
    let served = protocol::serve_jobs(input, |job_id, case| {
        let figures = case.check()?.run()?.figures;
        let line = protocol::result_line(job_id, &ModelOutputs::from(figures))?;
        // Each result goes out at once: a persistent caller waits for it.
        writeln!(stdout, "{line}")
            .and_then(|()| stdout.flush())
            .map_err(|e| railopt_simulator::SimError::Protocol {
                reason: format!("writing the result of job {job_id}: {e}"),
            })
    })?;
    if served == 0 {
        anyhow::bail!("no job in {}", source.display());
    }
    Ok(())
}

/// Runs `railopt simulate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(source) = &args.job {
        return serve_jobs(source);
    }
    let case = case_from(&args)?;
    let checked = case.check()?;
    let output = match &args.write_history {
        Some(path) => {
            let (output, history) = checked.run_with_history()?;
            let mut text = String::from("time_s,front_m_s2,centre_m_s2,rear_m_s2\n");
            for i in 0..history.time_s.len() {
                text.push_str(&format!(
                    "{},{},{},{}\n",
                    history.time_s[i],
                    history.front_m_s2[i],
                    history.centre_m_s2[i],
                    history.rear_m_s2[i]
                ));
            }
            super::files::write_atomically(path, text.as_bytes())?;
            output
        }
        None => checked.run()?,
    };
    let mut stdout = std::io::stdout().lock();
    if args.json {
        let report = Report {
            output: &output,
            speed_kmh: case.condition.speed_kmh,
            load: case.condition.load,
            radius_m: case.condition.radius_m,
            solver: case.settings.solver,
            model: case.settings.model,
            seed: case.settings.track.seed,
        };
        writeln!(stdout, "{}", serde_json::to_string(&report)?)?;
    } else {
        writeln!(
            stdout,
            "W = {:.4}  (front {:.4}, rear {:.4}, centre {:.4})",
            output.figures.w,
            output.figures.w_front,
            output.figures.w_rear,
            output.figures.w_centre
        )?;
        writeln!(
            stdout,
            "RMS floor acceleration (m/s²): front {:.4}, centre {:.4}, rear {:.4}",
            output.figures.rms_front_m_s2,
            output.figures.rms_centre_m_s2,
            output.figures.rms_rear_m_s2
        )?;
    }
    Ok(())
}
