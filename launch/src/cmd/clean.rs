//! `railopt clean --study ID`: removes what an ended study left in
//! `/dev/shm` and iceoryx2's root folder (iceoryx2 keeps a domain's
//! management segment after its last node exits). `railopt study` does this
//! itself; a script that starts the nodes on its own calls this at the end.

use iceoryx2::prelude::ipc;

/// Arguments of `railopt clean`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Id of the ended study.
    #[arg(long)]
    pub study: String,
}

/// Runs `railopt clean`: refuses while any node of the study runs.
pub fn run(args: Args) -> anyhow::Result<()> {
    let removed = railopt_messages::sweep_ended_study::<ipc::Service>(&args.study)?;
    railopt_messages::log_line!("railopt: removed {removed} files of study {}", args.study);
    Ok(())
}
