//! `host-sim`: the hetform firmware in a simulated world.

use clap::error::ErrorKind;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use host_sim::scenario::check::num;
use host_sim::scenario::memory;
use host_sim::{bench, corridors, crowd, family, mrclam, paper, run, sweep};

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
    /// Check one scenario file without running it: every field (with its line), the memory
    /// estimate, the robots' placement and firmware configuration.
    Check(run::CheckArgs),
    /// Run every experiment of the paper's Section 4; writes DIR/summary.json and plots.
    Paper(paper::Args),
    /// Run one scenario over many seeds and parameter values; writes a CSV, a summary and box
    /// plots, and prints a table. `--merge DIR...` joins the folders of a sharded sweep.
    Sweep(sweep::Args),
    /// Generate a family of random formation scenes and run each; writes a table of what
    /// converged, collided, got lost or stalled, and why not.
    Family(family::Args),
    /// Generate a family of corridor scenes (and take the original corridor) and run each over
    /// seeds; prints whether the team reached F, when, and its collisions, or reported a dead end.
    Corridors(corridors::Args),
    /// How fast the simulator runs the firmware at scale; prints one JSON line.
    Bench(bench::Args),
    /// The crowd benchmark: each scene run by hetform and by an ORCA peer; prints one table.
    Crowd(crowd::Args),
    /// Replay the localization filter on the UTIAS MRCLAM dataset; prints one JSON line.
    Mrclam(mrclam::Args),
}

/// The checks of flag values that their types cannot make, each naming its flag.
fn check_flags(command: &Command) -> Result<(), String> {
    let particles = |p: usize| {
        firmware_core::localization::ParticleCount::new(p)
            .map(drop)
            .map_err(|e| format!("invalid value '{p}' for '--particles': {e}"))
    };
    match command {
        Command::Bench(a) => {
            if !(a.seconds.is_finite()
                && a.seconds > 0.0
                && a.seconds <= host_sim::scenario::MAX_TIME_S)
            {
                return Err(format!(
                    "invalid value '{}' for '--seconds': must be a positive number of simulated \
                     seconds",
                    num(a.seconds)
                ));
            }
            if a.robots.contains(&0) {
                return Err("invalid value '0' for '--robots': must be at least 1".into());
            }
            particles(a.particles)?;
            if let Some(n) = a.threads {
                let cores = std::thread::available_parallelism().map_or(1, usize::from);
                if !(1..=cores).contains(&n) {
                    return Err(format!(
                        "invalid value '{n}' for '--threads': must be from 1 to {cores}, this \
                         machine's hardware threads (more would only wait for a core)"
                    ));
                }
            }
            // Sizes run one after another: the largest is what must fit.
            let largest = a.robots.iter().copied().max().unwrap_or(0);
            let need = memory::robots_bytes(largest as u64, memory::runner_bytes(a.particles));
            if let Some(free) = memory::available()
                && need > free
            {
                return Err(format!(
                    "invalid value '{largest}' for '--robots': the robots would need about {} of \
                     memory, more than the {} available",
                    memory::human(need),
                    memory::human(free)
                ));
            }
        }
        Command::Mrclam(a) => {
            particles(a.particles)?;
            let t = a.teammate_error_time_s;
            if !(t.is_finite() && t >= 0.0) {
                return Err(format!(
                    "invalid value '{}' for '--teammate-error-time-s': must be 0 (off) or a \
                     positive number of seconds",
                    num(f64::from(t))
                ));
            }
        }
        _ => {}
    }
    Ok(())
}

/// The exit status of a process ended by SIGPIPE (128 + 13), what a shell shows for any Unix tool
/// whose reader went away.
const CLOSED_STDOUT_STATUS: i32 = 141;

/// `host-sim ... | head`: a reader that stops early is a normal end, not a crash. Rust ignores
/// SIGPIPE, so `println!` to the closed pipe panics; this ends the run quietly instead, with the
/// status the signal would have given. Any other panic is reported as before.
fn end_quietly_when_stdout_closes() {
    let report = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let message = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(CLOSED_STDOUT_STATUS);
        }
        report(info);
    }));
}

fn main() -> std::process::ExitCode {
    end_quietly_when_stdout_closes();
    // Negative numbers are values, so that `--seconds -1` meets its flag's range check rather
    // than being taken for an unknown flag.
    let mut cli = Cli::command();
    let names: Vec<String> = cli
        .get_subcommands()
        .map(|c| c.get_name().to_string())
        .collect();
    for name in names {
        cli = cli.mut_subcommand(name, |c| c.allow_negative_numbers(true));
    }
    let matches = cli.clone().get_matches();
    let command = match Cli::from_arg_matches(&matches) {
        Ok(c) => c.command,
        Err(e) => e.format(&mut cli).exit(),
    };
    if let Err(message) = check_flags(&command) {
        // With the subcommand's own usage line.
        let mut sub = matches
            .subcommand_name()
            .and_then(|n| cli.find_subcommand(n).cloned())
            .map_or(cli, |s| {
                let name = format!("host-sim {}", s.get_name());
                s.bin_name(name)
            });
        sub.error(ErrorKind::ValueValidation, message).exit();
    }
    let result = match command {
        Command::Run(args) => run::run(&args),
        Command::Check(args) => run::check(&args),
        Command::Paper(args) => paper::run(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::Family(args) => family::run(&args),
        Command::Corridors(args) => corridors::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Mrclam(args) => mrclam::run(&args),
        Command::Crowd(args) => crowd::run(&args),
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
