//! `railopt-worker`: one simulator worker of a running study.

use clap::Parser;

fn main() -> std::process::ExitCode {
    // A mask inherited from a moment when iceoryx2 had changed it must not
    // lock this process out of its own folders.
    railopt_messages::umask::keep_owner_access();
    match railopt_worker::cli::run(railopt_worker::cli::Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            railopt_messages::log_line!("railopt-worker: error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
