//! `railopt sperling`.

/// Arguments of `railopt sperling`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `railopt sperling`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`railopt sperling` is not available yet")
}
