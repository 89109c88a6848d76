//! `railopt predict`.

/// Arguments of `railopt predict`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `railopt predict`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`railopt predict` is not available yet")
}
