//! `host-sim run <SCENARIO>`: one scenario, its outputs in a folder, a summary table.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::scenario::{Mode, Scenario, memory};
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
    /// Record trajectory rows and the series every S seconds (default: rows every 0.1 s, the
    /// series every control step); for long runs that would not fit in memory.
    #[arg(long, value_name = "S", value_parser = output_period)]
    pub output_period: Option<f64>,
}

/// `--output-period`: a positive number of seconds.
fn output_period(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(format!("must be a positive number of seconds, not {v}")),
        Err(_) => Err(format!(
            "must be a positive number of seconds, not {text:?}"
        )),
    }
}

/// Arguments of `host-sim check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// Seed to place random starts and goals with (default: the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// As `run --output-period`, for the memory estimate.
    #[arg(long, value_name = "S", value_parser = output_period)]
    pub output_period: Option<f64>,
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
    simulate_every(scenario, seed, quiet, None)
}

/// As [`simulate`], recording every `period_s` seconds (see `Metrics::period_s`).
///
/// # Errors
/// The scenario cannot be set up.
pub fn simulate_every(
    scenario: Scenario,
    seed: u64,
    quiet: bool,
    period_s: Option<f64>,
) -> anyhow::Result<Simulation> {
    let bar = progress_bar(&scenario.name, quiet);
    let mut sim = Simulation::new(scenario, seed)?;
    sim.metrics.period_s = period_s;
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
    // Streamed, not built in memory: a long run's series is large.
    let mut json = std::io::BufWriter::new(std::fs::File::create(dir.join("metrics.json"))?);
    serde_json::to_writer_pretty(&mut json, &sim.metrics)?;
    writeln!(json)?;
    json.flush()?;
    plot::trajectories(sim, &dir.join("trajectories.svg"))?;
    match sim.scenario.mode {
        Mode::Formation => plot::formation_error(sim, &dir.join("formation_error.svg"))?,
        Mode::Goals => goal_distance_plot(sim, &dir.join("goal_distance.svg"))?,
    }
    if sim.record {
        replay::write(sim, &dir.join("replay.html"))?;
    }
    Ok(())
}

/// Each robot's distance to its goal over time, summarised as the median and the farthest
/// robot (a goals-mode run has no formation error to plot).
fn goal_distance_plot(sim: &Simulation, path: &Path) -> anyhow::Result<()> {
    let goals = sim.goals();
    let mut median = Vec::new();
    let mut worst = Vec::new();
    let mut at = 0;
    let rows = &sim.metrics.trajectories;
    while at < rows.len() {
        let t = rows[at].t;
        let mut d: Vec<f64> = rows[at..]
            .iter()
            .take_while(|r| r.t == t)
            .filter_map(|r| {
                let g = goals.get(r.robot).copied().flatten()?;
                Some((r.truth.0 - g.x).hypot(r.truth.1 - g.y))
            })
            .collect();
        at += rows[at..].iter().take_while(|r| r.t == t).count();
        if d.is_empty() {
            continue;
        }
        d.sort_by(f64::total_cmp);
        median.push((t, d[d.len() / 2]));
        worst.push((t, d[d.len() - 1]));
    }
    plot::lines(
        path,
        &format!("{}: distance to goal", sim.scenario.name),
        "time (s)",
        "distance (m)",
        &[("median robot", median), ("farthest robot", worst)],
    )
}

/// The summary of a run as rows of (quantity, value): formation rows in formation mode, goal
/// rows in goals mode.
pub fn summary_rows(sim: &Simulation) -> Vec<(String, String)> {
    let m = &sim.metrics;
    let last = m.series.last();
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
    let mut rows: Vec<(String, String)> = vec![
        ("simulated time".into(), format!("{:.1} s", m.duration_s)),
        ("robots".into(), sim.robots.len().to_string()),
    ];
    match sim.scenario.mode {
        Mode::Formation => {
            let threshold = sim.scenario.stop.converged_m;
            let from = m.formations.last().map_or(0.0, |f| f.0);
            rows.extend([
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
                    "why not converged".into(),
                    match crate::sim::diagnosis::unconverged_reasons(sim).join("; ") {
                        r if r.is_empty() => "-".into(),
                        r => r,
                    },
                ),
                (
                    "reached the goal".into(),
                    if last.is_some_and(|s| s.at_goal) {
                        "yes".into()
                    } else {
                        "no".into()
                    },
                ),
            ]);
        }
        Mode::Goals => {
            let tolerance = sim.scenario.stop.goal_m;
            let at_goal = sim
                .robots
                .iter()
                .zip(sim.goals())
                .filter(|(r, g)| {
                    let p = sim.world.bodies[r.index].position;
                    g.is_some_and(|g| (p.x - g.x).hypot(p.y - g.y) < tolerance)
                })
                .count();
            rows.push((
                format!("at their goals (within {tolerance} m)"),
                format!("{at_goal} of {}", sim.robots.len()),
            ));
        }
    }
    rows.push(("collisions".into(), m.collisions.to_string()));
    rows
}

/// Prints a two-column table.
pub fn print_table(title: &str, rows: &[(String, String)]) {
    let w = rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(0);
    println!("{title}");
    for (k, v) in rows {
        println!("  {k:<w$}  {v}");
    }
}

/// Refuses, before it starts, a run of `scenario` recording every `period_s` that would not fit
/// in memory; returns the estimate.
///
/// # Errors
/// The estimate exceeds what this process may allocate (with a way out in the message).
pub fn check_memory(
    scenario: &Scenario,
    period_s: Option<f64>,
) -> anyhow::Result<memory::Estimate> {
    memory::check(scenario, period_s, memory::available(), "--output-period")
        .map_err(|e| scenario.error(e))
}

/// `host-sim run`.
///
/// # Errors
/// A bad scenario file, a run that would not fit in memory, or outputs that cannot be written.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.scenario)?;
    check_memory(&scenario, args.output_period)?;
    let seed = args.seed.unwrap_or(scenario.seed);
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&scenario.name));
    let name = scenario.name.clone();
    let sim = simulate_every(scenario, seed, args.quiet, args.output_period)?;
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

/// `host-sim check`: validates a scenario (every field, the memory estimate, and the robots'
/// placement and firmware configuration) without running it.
///
/// # Errors
/// The first thing that would stop `host-sim run` before it starts.
pub fn check(args: &CheckArgs) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.scenario)?;
    let estimate = check_memory(&scenario, args.output_period)?;
    let seed = args.seed.unwrap_or(scenario.seed);
    let (name, duration) = (scenario.name.clone(), scenario.duration_s);
    let sim = Simulation::new(scenario, seed)?;
    let teams = sim.teams().iter().copied().max().map_or(0, |t| t + 1);
    println!(
        "{}: ok ({name}: {} robots in {teams} team{}, {} s; about {} in memory)",
        args.scenario.display(),
        sim.robots.len(),
        if teams == 1 { "" } else { "s" },
        crate::scenario::check::num(duration),
        memory::human(estimate.total())
    );
    Ok(())
}
