//! `host-sim`: the hetform firmware in a simulated world.

use clap::{Parser, Subcommand};
use host_sim::{mrclam, run};

#[derive(Debug, Parser)]
#[command(name = "host-sim", version, about = "hetform's host simulator")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run one scenario file; writes trajectories, metrics and plots.
    Run(run::Args),
    /// Replay the localization filter on the UTIAS MRCLAM dataset; prints one JSON line.
    Mrclam(mrclam::Args),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Run(args) => run::run(&args),
        Command::Mrclam(args) => mrclam::run(&args),
    }
}
