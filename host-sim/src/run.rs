//! `host-sim run <SCENARIO>`: one scenario, its outputs in a folder, a summary table.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::scenario::Scenario;
use crate::sim::Simulation;
use crate::{plot, replay};

/// Arguments of `host-sim run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// Seed (overrides the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output folder (default: `out/<scenario name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Also write the run as MCAP to this file, for Foxglove.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
}

/// A progress bar on stderr for a run of `name`, unless quiet.
pub fn progress_bar(name: &str, quiet: bool) -> indicatif::ProgressBar {
    if quiet {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(1000);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix:>18} [{bar:40}] {percent:>3}% {elapsed_precise}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_prefix(name.to_string());
    bar
}

/// Runs `scenario` with `seed` to the end, with a progress bar.
///
/// # Errors
/// The scenario cannot be set up.
pub fn simulate(scenario: Scenario, seed: u64, quiet: bool) -> anyhow::Result<Simulation> {
    let bar = progress_bar(&scenario.name, quiet);
    let mut sim = Simulation::new(scenario, seed)?;
    sim.run(|f| bar.set_position((f * 1000.0) as u64));
    bar.finish_and_clear();
    Ok(sim)
}

/// Writes a finished run's trajectories (CSV), metrics (JSON), plots (SVG) and replay page
/// (`replay.html`, see [`crate::replay`]) into `dir`.
///
/// # Errors
/// The folder or a file cannot be written.
pub fn write_outputs(sim: &Simulation, dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut csv = std::io::BufWriter::new(std::fs::File::create(dir.join("trajectories.csv"))?);
    writeln!(
        csv,
        "t_s,robot,name,x_m,y_m,theta_rad,estimate_x_m,estimate_y_m,target_x_m,target_y_m,holding,validity"
    )?;
    for r in &sim.metrics.trajectories {
        let (x, y, th) = r.truth;
        let (ex, ey) = r.estimate;
        let (tx, ty) = r.target.map_or((String::new(), String::new()), |(a, b)| {
            (format!("{a:.4}"), format!("{b:.4}"))
        });
        writeln!(
            csv,
            "{:.2},{},{},{x:.4},{y:.4},{th:.4},{ex:.4},{ey:.4},{tx},{ty},{},{:.3}",
            r.t, r.robot, sim.robots[r.robot].name, r.holding as u8, r.validity
        )?;
    }
    csv.flush()?;
    let metrics = serde_json::to_string_pretty(&sim.metrics)?;
    std::fs::write(dir.join("metrics.json"), metrics + "\n")?;
    plot::trajectories(sim, &dir.join("trajectories.svg"))?;
    plot::formation_error(sim, &dir.join("formation_error.svg"))?;
    if sim.record {
        replay::write(sim, &dir.join("replay.html"))?;
    }
    Ok(())
}

/// The summary of a run as rows of (quantity, value).
pub fn summary_rows(sim: &Simulation) -> Vec<(String, String)> {
    let m = &sim.metrics;
    let last = m.series.last();
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
    let threshold = sim.scenario.stop.converged_m;
    let from = m.formations.last().map_or(0.0, |f| f.0);
    vec![
        ("simulated time".into(), format!("{:.1} s", m.duration_s)),
        ("robots".into(), sim.robots.len().to_string()),
        (
            "formation sequence".into(),
            m.formations
                .iter()
                .map(|(t, s)| format!("{s:?}@{t:.0}s"))
                .collect::<Vec<_>>()
                .join(" → "),
        ),
        (
            "converged (last formation)".into(),
            m.converged_at(threshold, from)
                .map_or("no".into(), |t| format!("at {t:.1} s")),
        ),
        (
            "formation error x̄ (m)".into(),
            fmt(last.and_then(|s| s.error_bar)),
        ),
        (
            "formation error, true (m)".into(),
            fmt(last.and_then(|s| s.error_true)),
        ),
        (
            "reached the goal".into(),
            if last.is_some_and(|s| s.at_goal) {
                "yes".into()
            } else {
                "no".into()
            },
        ),
        ("collisions".into(), m.collisions.to_string()),
    ]
}

/// Prints a two-column table.
pub fn print_table(title: &str, rows: &[(String, String)]) {
    let w = rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(0);
    println!("{title}");
    for (k, v) in rows {
        println!("  {k:<w$}  {v}");
    }
}

/// `host-sim run`.
///
/// # Errors
/// A bad scenario file, or outputs that cannot be written.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.scenario)?;
    let seed = args.seed.unwrap_or(scenario.seed);
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&scenario.name));
    let name = scenario.name.clone();
    let sim = simulate(scenario, seed, args.quiet)?;
    write_outputs(&sim, &dir)?;
    if let Some(path) = &args.mcap {
        crate::mcap_export::write(&sim, path)?;
    }
    print_table(
        &format!("{name} (seed {seed}) → {}", dir.display()),
        &summary_rows(&sim),
    );
    Ok(())
}
