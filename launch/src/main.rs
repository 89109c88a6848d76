//! `railopt`: the front door. Each subcommand lives in its own module of
//! `railopt::cmd`; this file only parses arguments and reports errors.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = railopt::cmd::Cli::parse();
    match railopt::cmd::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("railopt: error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
