//! `railopt frf`.

/// Arguments of `railopt frf`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `railopt frf`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`railopt frf` is not available yet")
}
