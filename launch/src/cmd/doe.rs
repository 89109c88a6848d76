//! `railopt doe`.

/// Arguments of `railopt doe`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `railopt doe`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`railopt doe` is not available yet")
}
