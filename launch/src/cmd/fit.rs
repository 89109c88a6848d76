//! `railopt fit`.

/// Arguments of `railopt fit`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `railopt fit`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`railopt fit` is not available yet")
}
