//! `host-sim bench --robots N`: how fast the simulator runs the real firmware at scale. Teams of
//! ten robots, each team in its own 30 m cell with eight landmarks, every robot a full
//! Controller (particle filter on landmark sightings, formation protocol, avoidance) at 10 Hz.
//! Prints one JSON line.

use std::time::Instant;

use serde_json::json;

use crate::scenario::{LandmarkSpec, LocalizationSpec, Mode, Range, Region, RobotSpec, Scenario};
use crate::sim::Simulation;

/// Arguments of `host-sim bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Robots (in teams of ten).
    #[arg(long, default_value_t = 100)]
    pub robots: usize,
    /// Particles per robot: 64, 128, 256 or 512.
    #[arg(long, default_value_t = 64)]
    pub particles: usize,
    /// Simulated seconds.
    #[arg(long, default_value_t = 20.0)]
    pub seconds: f64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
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
    if let Some(n) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()?;
    }
    let s = scenario(args.robots, args.particles, args.seconds)?;
    let setup = Instant::now();
    let mut sim = Simulation::new(s, 1)?;
    sim.record = false;
    let setup_s = setup.elapsed().as_secs_f64();
    let start = Instant::now();
    sim.run(|_| {});
    let wall = start.elapsed().as_secs_f64();
    let ticks = args.robots as f64 * sim.time() * 10.0;
    println!(
        "{}",
        json!({
            "robots": args.robots,
            "particles": args.particles,
            "control_hz": 10,
            "simulated_s": sim.time(),
            "wall_s": (wall * 1000.0).round() / 1000.0,
            "setup_s": (setup_s * 1000.0).round() / 1000.0,
            "robot_ticks_per_s": (ticks / wall).round(),
            "real_time_factor": (sim.time() / wall * 100.0).round() / 100.0,
            "threads": rayon::current_num_threads(),
            "collisions": sim.world.collisions,
        })
    );
    Ok(())
}
