//! `railopt taguchi`.

/// Arguments of `railopt taguchi`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `railopt taguchi`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`railopt taguchi` is not available yet")
}
