//! `host-sim`: the hetform firmware in a simulated world.

use clap::{Parser, Subcommand};
use host_sim::{bench, mrclam, paper, run, sweep};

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
    /// Run every experiment of the paper's Section 4; writes DIR/summary.json and plots.
    Paper(paper::Args),
    /// Run one scenario over many seeds and parameter values; writes a CSV, a summary and box
    /// plots, and prints a table. `--merge DIR...` joins the folders of a sharded sweep.
    Sweep(sweep::Args),
    /// How fast the simulator runs the firmware at scale; prints one JSON line.
    Bench(bench::Args),
    /// Replay the localization filter on the UTIAS MRCLAM dataset; prints one JSON line.
    Mrclam(mrclam::Args),
}

fn main() -> std::process::ExitCode {
    let result = match Cli::parse().command {
        Command::Run(args) => run::run(&args),
        Command::Paper(args) => paper::run(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Mrclam(args) => mrclam::run(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // The whole chain of causes, one line each; no backtrace for a user's mistake.
            eprintln!("host-sim: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
