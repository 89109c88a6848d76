//! `railopt worker`.

/// Arguments of `railopt worker`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `railopt worker`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`railopt worker` is not available yet")
}
