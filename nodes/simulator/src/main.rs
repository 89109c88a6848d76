//! `railopt-simulator`: one simulator worker of a running study.

use clap::Parser;

fn main() -> std::process::ExitCode {
    match railopt_simulator::cli::run(railopt_simulator::cli::Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            railopt_messages::log_line!("railopt-simulator: error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
