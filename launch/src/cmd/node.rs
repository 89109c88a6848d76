//! `railopt node …`: runs one node of a study in this process.
//!
//! The launcher starts every node as `railopt node <role>`, so a study needs
//! only the one `railopt` executable; each node crate also builds its own
//! binary with the same arguments.

/// The node to run.
#[derive(Debug, clap::Subcommand)]
pub enum Args {
    /// The conductor and work dispatcher.
    Planner(railopt_planner::cli::Args),
    /// A simulator worker.
    Worker(railopt_worker::cli::Args),
    /// The surrogate fitter.
    Fitter(railopt_fitter::cli::Args),
    /// The Taguchi analyzer and report writer.
    Analyzer(railopt_analyzer::cli::Args),
}

/// Runs the node until its study ends.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args {
        Args::Planner(args) => railopt_planner::cli::run(args),
        Args::Worker(args) => railopt_worker::cli::run(args),
        Args::Fitter(args) => railopt_fitter::cli::run(args),
        Args::Analyzer(args) => railopt_analyzer::cli::run(args),
    }
}
