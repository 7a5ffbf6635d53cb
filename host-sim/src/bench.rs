//! `host-sim bench --robots N`: how fast the simulator runs the real firmware at scale. Teams of
//! ten robots, each team in its own 30 m cell with eight landmarks, every robot a full
//! Controller (particle filter on landmark sightings, formation protocol, avoidance) at 10 Hz.
//! Prints one JSON line a size; `--json-out` writes them to a figures file
//! (`host-sim/expected/bench.json`) and `--readme` renders the README's scale table from it.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use serde_json::{Value, json};

use crate::readme::Section;

use crate::scenario::{LandmarkSpec, LocalizationSpec, Mode, Range, Region, RobotSpec, Scenario};
use crate::sim::Simulation;

/// Arguments of `host-sim bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Robots (in teams of ten); a comma-separated list runs each size in turn.
    #[arg(long, value_delimiter = ',', default_value = "100")]
    pub robots: Vec<usize>,
    /// Particles per robot: 64, 128, 256 or 512.
    #[arg(long, default_value_t = 64)]
    pub particles: usize,
    /// Simulated seconds.
    #[arg(long, default_value_t = 20.0)]
    pub seconds: f64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write the runs' figures to this file (the checked-in one is host-sim/expected/bench.json).
    #[arg(long)]
    pub json_out: Option<PathBuf>,
    /// Run nothing: read the figures from this file (with --readme, only re-render the table).
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// Rewrite this README's scale table from the figures.
    #[arg(long)]
    pub readme: Option<PathBuf>,
}

/// The README's generated scale table.
pub const README: Section = Section {
    begin: "<!-- bench:begin: generated from host-sim/expected/bench.json by `host-sim bench --from host-sim/expected/bench.json --readme README.md`; do not edit -->",
    end: "<!-- bench:end -->",
};

/// The README's scale table from a figures file (`{"runs": [...]}`, one object a size).
///
/// # Errors
/// A run without the figures the table shows.
pub fn readme_table(figures: &Value) -> anyhow::Result<String> {
    let runs = figures["runs"]
        .as_array()
        .context("the figures have no runs")?;
    let mut s = String::from(
        "| robots | particles | threads | robot-ticks per second | real-time factor | collisions |\n\
         | ---: | ---: | ---: | ---: | ---: | ---: |\n",
    );
    for r in runs {
        let n = |k: &str| r[k].as_f64().with_context(|| format!("a run has no {k}"));
        s.push_str(&format!(
            "| {} | {} | {} | {} | {}× | {} |\n",
            thousands(n("robots")? as u64),
            n("particles")?,
            n("threads")?,
            thousands(n("robot_ticks_per_s")? as u64),
            n("real_time_factor")?,
            n("collisions")?,
        ));
    }
    Ok(s)
}

/// 12345 as "12,345".
fn thousands(v: u64) -> String {
    let digits = v.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// The benchmark's scenario.
///
/// # Errors
/// A robot count of zero, or an invalid particle count.
pub fn scenario(robots: usize, particles: usize, seconds: f64) -> anyhow::Result<Scenario> {
    anyhow::ensure!(robots > 0, "--robots must be at least 1");
    let teams = robots.div_ceil(10);
    let side = (teams as f64).sqrt().ceil() as usize;
    let cell = 30.0;
    let mut specs = Vec::new();
    let mut landmarks = Vec::new();
    for t in 0..teams {
        let (cx, cy) = ((t % side) as f64 * cell, (t / side) as f64 * cell);
        specs.push(RobotSpec {
            name: format!("T{t}-"),
            count: (robots - t * 10).min(10),
            team: t,
            role: crate::scenario::RoleSpec::Independent,
            body: crate::scenario::BodyPreset::Pioneer,
            body_overrides: Default::default(),
            alpha: Range::Uniform([-0.1, 0.1]),
            fixed_q: None,
            start: None,
            placement: None,
            goals: None,
            region: Some(Region {
                x: [cx - 6.0, cx + 6.0],
                y: [cy - 6.0, cy + 6.0],
            }),
            goal: None,
            odometry: Default::default(),
            // Independent robots use landmarks only: their cameras need not look for markers.
            camera: Some(crate::world::sensors::CameraSpec {
                landmark_range: 10.0,
                fov_deg: 90.0,
                sequenced_range: 0.0,
                single_range: 0.0,
                ..Default::default()
            }),
            laser: None,
            particles,
            start_sigma_m: 0.1,
            localization: LocalizationSpec::Filter,
            approach: Vec::new(),
            route_speed: 0.15,
        });
        // Eight landmarks round the team's 12 m square, within 6 m of its middle: the robots
        // localize to about 3 cm and form their circle without touching (with four at the
        // corners, 11 m out, they were off by 0.2 m and bumped into each other).
        let ring = [
            (-5.0, -5.0),
            (5.0, -5.0),
            (5.0, 5.0),
            (-5.0, 5.0),
            (0.0, -6.0),
            (6.0, 0.0),
            (0.0, 6.0),
            (-6.0, 0.0),
        ];
        for (k, (dx, dy)) in ring.into_iter().enumerate() {
            landmarks.push(LandmarkSpec {
                id: k as u8,
                team: Some(t),
                x: cx + dx,
                y: cy + dy,
            });
        }
    }
    let text = format!(
        r#"name = "bench"
robots = []
duration_s = {seconds}
dt_s = 0.05
control_hz = 10
[protocol]
epsilon = 0.3
slot_s = 0.5
[radio]
range = 15.0
[[formations]]
shape = "circle"
scale = 1.2
"#
    );
    let mut s: Scenario = toml::from_str(&text)?;
    s.mode = Mode::Formation;
    s.robots = specs;
    s.landmarks = landmarks;
    s.validate()?;
    Ok(s)
}

/// `host-sim bench`.
///
/// # Errors
/// Bad arguments.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let figures = match &args.from {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            serde_json::from_str(&text).with_context(|| path.display().to_string())?
        }
        None => {
            if let Some(n) = args.threads {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build_global()?;
            }
            let mut runs = Vec::new();
            for &robots in &args.robots {
                let run = run_one(robots, args.particles, args.seconds)?;
                println!("{run}");
                runs.push(run);
            }
            json!({ "runs": runs })
        }
    };
    if let Some(path) = &args.json_out {
        let text = serde_json::to_string_pretty(&figures)? + "\n";
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(readme) = &args.readme {
        let changed = README.update(readme, &readme_table(&figures)?)?;
        let state = if changed {
            "updated"
        } else {
            "already up to date"
        };
        println!("{} {state}", readme.display());
    }
    Ok(())
}

/// One run of `robots` robots: its figures.
fn run_one(robots: usize, particles: usize, seconds: f64) -> anyhow::Result<Value> {
    let s = scenario(robots, particles, seconds)?;
    let setup = Instant::now();
    let mut sim = Simulation::new(s, 1)?;
    sim.record = false;
    let setup_s = setup.elapsed().as_secs_f64();
    let start = Instant::now();
    sim.run(|_| {});
    let wall = start.elapsed().as_secs_f64();
    let ticks = robots as f64 * sim.time() * 10.0;
    Ok(json!({
        "robots": robots,
        "particles": particles,
        "control_hz": 10,
        "simulated_s": sim.time(),
        "wall_s": (wall * 1000.0).round() / 1000.0,
        "setup_s": (setup_s * 1000.0).round() / 1000.0,
        "robot_ticks_per_s": (ticks / wall).round(),
        "real_time_factor": (sim.time() / wall * 100.0).round() / 100.0,
        "threads": rayon::current_num_threads(),
        "collisions": sim.world.collisions,
    }))
}
