//! `railopt track`.

/// Arguments of `railopt track`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `railopt track`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`railopt track` is not available yet")
}
