//! `railopt`: the front door. Each subcommand lives in its own module of
//! `railopt::cmd`; this file only parses arguments and reports errors.

use clap::Parser;
use clap::error::ErrorKind;

fn main() -> std::process::ExitCode {
    // A mask inherited from a moment when iceoryx2 had changed it must not
    // lock this process out of its own folders.
    railopt_messages::umask::keep_owner_access();
    let cli = match railopt::cmd::Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => {
            if matches!(
                error.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                error.exit();
            }
            // Scripts read the first line: keep bad usage to one line that
            // names the argument, like every other error of this tool.
            let rendered = error.render().to_string();
            let first = rendered
                .lines()
                .find(|line| !line.trim().is_empty())
                .unwrap_or("invalid arguments")
                .trim_start_matches("error: ");
            railopt_messages::log_line!("railopt: error: {first} (see `railopt --help`)");
            return std::process::ExitCode::from(2);
        }
    };
    match railopt::cmd::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // The reader of our output has all it wanted (`railopt track |
        // head`): end quietly, as other Unix tools do.
        Err(error) if closed_output(&error) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            railopt_messages::log_line!("railopt: error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Whether `error` is a write to an output whose reader has gone.
fn closed_output(error: &anyhow::Error) -> bool {
    error.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
