//! `railopt simulate`.

/// Arguments of `railopt simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `railopt simulate`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`railopt simulate` is not available yet")
}
