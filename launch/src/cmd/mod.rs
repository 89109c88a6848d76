//! Subcommands of `railopt`, one module each.

use clap::{Parser, Subcommand};

pub mod clean;
pub mod doe;
pub mod files;
pub mod fit;
pub mod frf;
pub mod host;
pub mod node;
pub mod predict;
pub mod simulate;
pub mod sperling;
pub mod study;
pub mod taguchi;
pub mod tls_init;
pub mod track;
pub mod worker;

/// Robust optimisation of rail-vehicle suspension parameters.
#[derive(Debug, Parser)]
#[command(name = "railopt", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a whole robust-design study through the node set.
    Study(study::Args),
    /// Add a simulator worker to a running study.
    Worker(worker::Args),
    /// Join a study on another machine with this host's workers (over Zenoh).
    Host(host::Args),
    /// Simulate one run of the vehicle over the track and print its ride index.
    Simulate(simulate::Args),
    /// Car-body floor acceleration per unit rail displacement over frequency.
    Frf(frf::Args),
    /// Sperling ride index of an acceleration signal.
    Sperling(sperling::Args),
    /// Generate a random track irregularity profile as CSV.
    Track(track::Args),
    /// Orthogonal arrays, array selection and crossed designs.
    Doe(doe::Args),
    /// Fit an RBF surrogate to samples.
    Fit(fit::Args),
    /// Predict with a fitted surrogate.
    Predict(predict::Args),
    /// Taguchi analysis of a crossed design.
    Taguchi(taguchi::Args),
    /// Run one node of a study: how `railopt study` and launch/node-set.sh
    /// start them, one process each, from the study id and config alone.
    #[command(subcommand)]
    Node(node::Args),
    /// Remove the shared-memory files an ended study left behind.
    Clean(clean::Args),
    /// Write a new CA and the certificates for mutual TLS between a study
    /// and its hosts.
    TlsInit(tls_init::Args),
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Study(args) => study::run(args),
        Command::Worker(args) => worker::run(args),
        Command::Host(args) => host::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Frf(args) => frf::run(args),
        Command::Sperling(args) => sperling::run(args),
        Command::Track(args) => track::run(args),
        Command::Doe(args) => doe::run(args),
        Command::Fit(args) => fit::run(args),
        Command::Predict(args) => predict::run(args),
        Command::Taguchi(args) => taguchi::run(args),
        Command::Node(args) => node::run(args),
        Command::Clean(args) => clean::run(args),
        Command::TlsInit(args) => tls_init::run(args),
    }
}
