//! `railopt study`.

/// Arguments of `railopt study`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `railopt study`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`railopt study` is not available yet")
}
