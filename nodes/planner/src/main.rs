//! `railopt-planner`: the conductor and work dispatcher of one study.

use clap::Parser;

fn main() -> std::process::ExitCode {
    match railopt_planner::cli::run(railopt_planner::cli::Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            railopt_messages::log_line!("railopt-planner: error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
