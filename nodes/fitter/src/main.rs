//! `railopt-fitter`: fits the surrogate of one study.

use clap::Parser;

fn main() -> std::process::ExitCode {
    match railopt_fitter::cli::run(railopt_fitter::cli::Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            railopt_messages::log_line!("railopt-fitter: error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
