//! `railopt worker`: adds a simulator worker to a running study.

/// Arguments of `railopt worker`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Id of the running study (printed by `railopt study`).
    #[arg(long)]
    pub study: String,
}

/// Runs `railopt worker`: serves jobs until the study ends.
pub fn run(args: Args) -> anyhow::Result<()> {
    railopt_worker::cli::run(railopt_worker::cli::Args {
        study: args.study,
        config: None,
        out: None,
        exit_with_parent: None,
    })
}
