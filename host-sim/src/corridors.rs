//! `host-sim corridors`: a family of corridor scenes in the manner of the paper's corridor run
//! (Section 4.2), each run over seeds, with a table of whether the team reached F, when, and
//! with how many collisions (issue 21's check that the team finds its own way).
//!
//! Every generated scene has a straight route down the corridor's middle: the waypoints give
//! only the corridor's direction, and the team must find the way through each narrowing from
//! what its lasers see. Scene k of a family is drawn from ChaCha8 seeded by the family's seed,
//! stream k, from one of these kinds ([`KINDS`], in turn):
//! - `north`, `south`: one obstacle against a wall, its one gap on that side;
//! - `middle`: one obstacle in the middle, a gap on either side;
//! - `slalom`: two obstacles in a row, the first's gap on the north, the second's on the south;
//! - `dead-end`: a wall across the corridor with a slit too narrow for one robot.
//!
//! Each obstacle is a plate across the corridor (a wall segment, short along it): the team's
//! passage ends where the narrowing it first saw ends (see `controller::mission`), so a long
//! obstacle, whose far end the look-ahead does not reach, is not one of the family.
//!
//! Corridor widths are drawn from 2.5 to 5 m, gaps from 1.2 to 1.8 m (each at least one
//! Pioneer and the avoider's margins wide, and below the diamond's width plus the passage
//! clearance, so that the team must go to single file), slits from 0.1 to 0.4 m. Teams are of 4
//! (two Pioneers with lasers, two Aibos) or of 6 (two Pioneers and four Aibos, or three and
//! three): one or two Aibos a Pioneer. The diamond's scale is the largest up to the paper's
//! 1.5 m that leaves the passage clearance and a Pioneer's radius inside the corridor, so that
//! the corridor alone is no narrow passage. The original corridor (`scenarios/corridor.toml`,
//! its route placed by hand round the obstacle at E) is the family's first scene.
//!
//! A run's duration is five times the route's length over its speed (the original's 400 s
//! for its 15.5 m at 0.2 m/s).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::scenario::Scenario;
use crate::sim::Simulation;

/// Arguments of `host-sim corridors`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Generated scenes (the original corridor comes first, besides them).
    #[arg(long, default_value_t = 10)]
    pub count: usize,
    /// The family's seed: scene k is drawn from (seed, k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The run seeds, `A..B` (both included).
    #[arg(long, default_value = "1..12")]
    pub seeds: String,
    /// Output folder: the scenes' TOML (`scenes/`) and `corridors.json`.
    #[arg(long, default_value = "out/corridors")]
    pub out: PathBuf,
    /// Also write `corridors.json` here (the pinned figures: `host-sim/expected/corridors.json`).
    #[arg(long, value_name = "FILE")]
    pub figures: Option<PathBuf>,
    /// Only write the scenes, do not run them.
    #[arg(long)]
    pub scenes_only: bool,
}

/// The scene kinds, drawn in turn.
pub const KINDS: [&str; 5] = ["north", "south", "middle", "slalom", "dead-end"];

/// The corridor's first landmark and obstacle-free start, metres from its door.
const START_X: f64 = 4.0;
/// The route speed, m/s (the original's).
const ROUTE_SPEED: f64 = 0.2;
/// A Pioneer's radius, metres (`world::body`).
const PIONEER_R: f64 = 0.25;
/// The Controller's passage clearance, metres (`PassagePolicy::DEFAULT`).
const CLEARANCE_M: f64 = 0.8;
/// The Controller's passage look-ahead, metres (`PassagePolicy::DEFAULT`).
const LOOKAHEAD_M: f64 = 4.0;

/// One scene: its TOML and what it was drawn with.
#[derive(Debug, Clone, Serialize)]
pub struct Scene {
    /// `corridor` for the original, else `<kind>-<k>`.
    pub name: String,
    /// Its kind (`original` for the original corridor).
    pub kind: String,
    /// Corridor width, metres.
    pub width_m: f64,
    /// Robots, and Aibos among them.
    pub robots: usize,
    /// Aibos.
    pub aibos: usize,
    /// The gaps' free widths, metres (the slit's for a dead end).
    pub gaps_m: Vec<f64>,
    /// Whether a way through exists.
    pub passable: bool,
    /// For a dead end: where the wall across is, x metres.
    pub dead_end_x: Option<f64>,
    /// The scenario file's text.
    #[serde(skip)]
    pub toml: String,
}

/// The original corridor as the family's first scene.
///
/// # Errors
/// Never for the repository's file.
pub fn original() -> anyhow::Result<Scene> {
    let toml = crate::paper::CORRIDOR.to_owned();
    Scenario::parse(&toml).context("scenarios/corridor.toml")?;
    Ok(Scene {
        name: "corridor".into(),
        kind: "original".into(),
        width_m: 4.0,
        robots: 4,
        aibos: 2,
        gaps_m: vec![1.7],
        passable: true,
        dead_end_x: None,
        toml,
    })
}

/// Generated scene `k` of the family of `seed`.
///
/// # Errors
/// The generated text does not parse (a bug of the generator).
pub fn scene(seed: u64, k: usize) -> anyhow::Result<Scene> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(k as u64);
    let kind = KINDS[k % KINDS.len()];
    // The middle and the slalom need room for an obstacle beside two gaps, or a team of 6.
    let six = rng.random_bool(0.5);
    let narrowest = if kind == "middle" || six { 3.5 } else { 2.5 };
    let width: f64 = round2(rng.random_range(narrowest..=5.0));
    let (pioneers, aibos) = match (six, rng.random_bool(0.5)) {
        (false, _) => (2, 2),
        (true, true) => (2, 4),
        (true, false) => (3, 3),
    };
    let n = pioneers + aibos;
    let half = width / 2.0;
    let scale = round2(((width - CLEARANCE_M - PIONEER_R) / 2.0).min(1.5));
    let mut gap = || round2(rng.random_range(1.2..=1.8));
    let first_x = START_X + 10.0;
    let mut obstacles = String::new();
    let mut plate = |x: f64, from: f64, to: f64| {
        let _ = writeln!(
            obstacles,
            "\n[[obstacles]]\nwall = {{ from = [{x:.2}, {from:.2}], to = [{x:.2}, {to:.2}] }}"
        );
    };
    // An obstacle against one wall: a plate across the corridor from that wall, leaving the
    // gap `g` on the other side.
    let against = |g: f64, south: bool| {
        if south {
            (-half, half - g)
        } else {
            (half, -half + g)
        }
    };
    let (gaps, end_x, dead_end_x) = match kind {
        "north" | "south" => {
            let g = gap();
            let (from, to) = against(g, kind == "north");
            plate(first_x, from, to);
            (vec![g], first_x + 10.0, None)
        }
        "middle" => {
            let (g1, g2) = (gap(), gap());
            plate(first_x, -half + g1, half - g2);
            (vec![g1, g2], first_x + 10.0, None)
        }
        "slalom" => {
            let (g1, g2) = (gap(), gap());
            // The second far enough on for the single file to be through the first and the
            // formation restored: the file's length, the passage's margin and a look-ahead.
            let spacing = (n - 1) as f64 + 1.0 + LOOKAHEAD_M + rng.random_range(0.0..=2.0);
            let x2 = round2(first_x + spacing);
            let (from, to) = against(g1, true);
            plate(first_x, from, to);
            let (from, to) = against(g2, false);
            plate(x2, from, to);
            (vec![g1, g2], x2 + 10.0, None)
        }
        _ => {
            // A wall across, its slit off the middle, on either side.
            let slit = round2(rng.random_range(0.1..=0.4));
            let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let at = side * round2(rng.random_range(0.25..=0.75) * (half - slit));
            plate(first_x, -half, at - slit / 2.0);
            plate(first_x, at + slit / 2.0, half);
            (vec![slit], first_x + 10.0, Some(first_x))
        }
    };
    let end_x = end_x.ceil();
    let goal_x = end_x - 3.0;
    let route_len = goal_x - START_X;
    let duration = (5.0 * route_len / ROUTE_SPEED).ceil();
    let name = format!("{kind}-{k:02}");

    let mut t = String::new();
    let _ = writeln!(t, "name = \"{name}\"");
    let _ = writeln!(
        t,
        "description = \"generated by host-sim corridors (seed {seed}, scene {k}): {kind}, {width} m wide, {n} robots\""
    );
    let _ = writeln!(
        t,
        "seed = {}\nduration_s = {duration}\ncontrol_hz = 20",
        k + 1
    );
    let _ = writeln!(t, "\n[protocol]\nepsilon = 0.4\nslot_s = 0.5");
    // The team in pairs behind the route's start, Pioneers in front, facing along it.
    let lateral = (scale / 2.0).min(0.6);
    for i in 0..n {
        let (name, role, body, extra) = if i < pioneers {
            (
                format!("R{}", i + 1),
                "independent",
                "pioneer",
                format!("laser = {{}}\nroute_speed = {ROUTE_SPEED}\n"),
            )
        } else {
            (
                format!("A{}", i - pioneers + 1),
                "dependent",
                "aibo",
                "body_overrides = { max_speed = 0.3 }\n".to_owned(),
            )
        };
        let row = (i / 2) as f64;
        let y = if i % 2 == 0 { lateral } else { -lateral };
        let alpha = if role == "independent" { 0.03 } else { -0.05 };
        let _ = writeln!(
            t,
            "\n[[robots]]\nname = \"{name}\"\nrole = \"{role}\"\nbody = \"{body}\"\nstart = {{ x = {:.2}, y = {y:.2}, theta_deg = 0 }}\nalpha = {alpha}\n{extra}",
            START_X - 1.2 * row
        );
    }
    let _ = writeln!(
        t,
        "\n[[obstacles]]\nwall = {{ from = [0.0, {half:.2}], to = [{end_x:.1}, {half:.2}] }}\n\n[[obstacles]]\nwall = {{ from = [0.0, {:.2}], to = [{end_x:.1}, {:.2}] }}",
        -half, -half
    );
    t.push_str(&obstacles);
    // Landmarks on the walls every 3 m, alternating sides.
    let mut x = 1.0;
    let mut id = 0;
    while x < end_x {
        let y = if id % 2 == 0 {
            half - 0.05
        } else {
            -half + 0.05
        };
        let _ = writeln!(t, "\n[[landmarks]]\nid = {id}\nx = {x:.1}\ny = {y:.2}");
        x += 3.0;
        id += 1;
    }
    let _ = writeln!(
        t,
        "\n[[waypoints]]\nx = {START_X:.1}\ny = 0.0\n[[waypoints]]\nx = {goal_x:.1}\ny = 0.0"
    );
    let _ = writeln!(
        t,
        "\n[[formations]]\nshape = \"diamond\"\nscale = {scale}\n\n[[formations]]\nshape = \"column\"\nscale = 1.0\ntrigger = \"narrow_passage\"\n\n[[formations]]\nshape = \"diamond\"\nscale = {scale}\ntrigger = \"passage_cleared\""
    );
    let _ = writeln!(t, "\n[stop]\non_goal = true\nconverged_m = 0.2");
    Scenario::parse(&t).with_context(|| format!("generated scene {name} does not parse\n{t}"))?;
    Ok(Scene {
        name,
        kind: kind.into(),
        width_m: width,
        robots: n,
        aibos,
        gaps_m: gaps,
        passable: dead_end_x.is_none(),
        dead_end_x,
        toml: t,
    })
}

fn round2(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

/// What one run of a scene gave.
#[derive(Debug, Clone, Serialize)]
pub struct Run {
    /// The run's seed.
    pub seed: u64,
    /// The team's centre reached F.
    pub reached: bool,
    /// Simulated time at the end (at F, or the duration), seconds.
    pub time_s: f64,
    /// Collision events.
    pub collisions: u64,
    /// When a dead end was first reported, seconds.
    pub dead_end_at_s: Option<f64>,
    /// When the first robot came within the look-ahead of the dead end's wall, seconds.
    pub arrived_at_s: Option<f64>,
}

/// Runs `scene` with `seed`.
///
/// # Errors
/// The scene cannot be set up.
pub fn run_scene(scene: &Scene, seed: u64) -> anyhow::Result<Run> {
    let scenario = Scenario::parse(&scene.toml)?;
    let mut sim = Simulation::new(scenario, seed)?;
    let mut arrived_at_s = None;
    let wall = scene.dead_end_x;
    sim.run_until(
        |_| {},
        |s| {
            if let (Some(x), None) = (wall, arrived_at_s) {
                let near = s
                    .world
                    .bodies
                    .iter()
                    .any(|b| b.alive && b.position.x >= x - LOOKAHEAD_M);
                if near {
                    arrived_at_s = Some(s.time());
                }
            }
            false
        },
    );
    let m = &sim.metrics;
    let dead_end_at_s = m
        .events
        .iter()
        .find(|e| e.2.starts_with("dead end"))
        .map(|e| e.0);
    Ok(Run {
        seed,
        reached: m.series.last().is_some_and(|s| s.at_goal),
        time_s: m.duration_s,
        collisions: m.collisions,
        dead_end_at_s,
        arrived_at_s,
    })
}

/// A scene's runs, and whether they met the targets: every run with a way through reaches F
/// with no collision; a dead end is reported within 30 s of the team's arrival, and F is not
/// reached.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The scene.
    #[serde(flatten)]
    pub scene: Scene,
    /// Its runs, by seed.
    pub runs: Vec<Run>,
    /// Whether every run met the targets.
    pub met: bool,
}

/// The longest a dead end may go unreported after the team's arrival, seconds (issue 21).
pub const DEAD_END_REPORT_S: f64 = 30.0;

/// Whether a run met its scene's targets.
pub fn met(scene: &Scene, run: &Run) -> bool {
    if scene.passable {
        run.reached && run.collisions == 0
    } else {
        // Reported before the team came within its look-ahead of the wall is on time.
        !run.reached
            && run.collisions == 0
            && run
                .dead_end_at_s
                .is_some_and(|d| run.arrived_at_s.is_none_or(|a| d - a <= DEAD_END_REPORT_S))
    }
}

/// The family's scenes: the original corridor, then `count` generated.
///
/// # Errors
/// A scene that cannot be generated.
pub fn family(seed: u64, count: usize) -> anyhow::Result<Vec<Scene>> {
    let mut scenes = vec![original()?];
    for k in 0..count {
        scenes.push(scene(seed, k)?);
    }
    Ok(scenes)
}

/// Runs every scene over `seeds`, in parallel.
///
/// # Errors
/// A scene that cannot be set up.
pub fn run_family(scenes: &[Scene], seeds: &[u64]) -> anyhow::Result<Vec<Row>> {
    let jobs: Vec<(usize, u64)> = (0..scenes.len())
        .flat_map(|i| seeds.iter().map(move |&s| (i, s)))
        .collect();
    let runs = jobs
        .par_iter()
        .map(|&(i, s)| run_scene(&scenes[i], s).map(|r| (i, r)))
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(scenes
        .iter()
        .enumerate()
        .map(|(i, scene)| {
            let runs: Vec<Run> = runs
                .iter()
                .filter(|(j, _)| *j == i)
                .map(|(_, r)| r.clone())
                .collect();
            let met = runs.iter().all(|r| met(scene, r));
            Row {
                scene: scene.clone(),
                runs,
                met,
            }
        })
        .collect())
}

/// The table: one line a scene.
pub fn table(rows: &[Row]) -> String {
    let mut t = String::from(
        "scene        kind      width  robots aibos gaps (m)     reached  time (s) median/max  collisions  dead end after arrival (s)  met\n",
    );
    for r in rows {
        let s = &r.scene;
        let reached = r.runs.iter().filter(|x| x.reached).count();
        let mut times: Vec<f64> = r.runs.iter().map(|x| x.time_s).collect();
        times.sort_by(f64::total_cmp);
        let median = times.get(times.len() / 2).copied().unwrap_or(0.0);
        let max = times.last().copied().unwrap_or(0.0);
        let collisions: u64 = r.runs.iter().map(|x| x.collisions).sum();
        let late = r
            .runs
            .iter()
            .filter_map(|x| Some(x.dead_end_at_s? - x.arrived_at_s?))
            .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.max(d))));
        let reported = r.runs.iter().filter(|x| x.dead_end_at_s.is_some()).count();
        let gaps: Vec<String> = s.gaps_m.iter().map(|g| format!("{g:.2}")).collect();
        let dead = if s.passable {
            if reported > 0 {
                format!("{reported} false")
            } else {
                "-".into()
            }
        } else {
            match late {
                Some(l) => format!("{reported}/{} reported, worst {l:.1}", r.runs.len()),
                None => format!("{reported}/{} reported", r.runs.len()),
            }
        };
        let _ = writeln!(
            t,
            "{:<12} {:<9} {:>5.2} {:>6} {:>5} {:<12} {:>3}/{:<3}  {:>7.1}/{:<7.1}  {:>10}  {:<26}  {}",
            s.name,
            s.kind,
            s.width_m,
            s.robots,
            s.aibos,
            gaps.join(", "),
            reached,
            r.runs.len(),
            median,
            max,
            collisions,
            dead,
            if r.met { "yes" } else { "NO" }
        );
    }
    t
}

/// Parses `A..B` (both included) or one seed.
///
/// # Errors
/// Not a range of seeds.
pub fn parse_seeds(text: &str) -> anyhow::Result<Vec<u64>> {
    let (a, b) = match text.split_once("..") {
        Some((a, b)) => (a.trim().parse::<u64>()?, b.trim().parse::<u64>()?),
        None => {
            let s = text.trim().parse::<u64>()?;
            (s, s)
        }
    };
    anyhow::ensure!(
        a <= b && b - a < 10_000,
        "--seeds {text}: not A..B with A ≤ B"
    );
    Ok((a..=b).collect())
}

/// `host-sim corridors`.
///
/// # Errors
/// A scene that cannot be generated or set up, or outputs that cannot be written.
pub fn run(args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.count <= 1000, "--count at most 1000");
    let seeds = parse_seeds(&args.seeds)?;
    let scenes = family(args.seed, args.count)?;
    let dir = args.out.join("scenes");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    for s in &scenes {
        std::fs::write(dir.join(format!("{}.toml", s.name)), &s.toml)?;
    }
    if args.scenes_only {
        println!("{} scenes → {}", scenes.len(), dir.display());
        return Ok(());
    }
    let rows = run_family(&scenes, &seeds)?;
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "seed": args.seed,
        "seeds": seeds,
        "rows": rows,
    }))? + "\n";
    std::fs::write(args.out.join("corridors.json"), &json)?;
    if let Some(path) = &args.figures {
        std::fs::write(path, &json).with_context(|| format!("cannot write {}", path.display()))?;
    }
    print!("{}", table(&rows));
    let met = rows.iter().filter(|r| r.met).count();
    println!(
        "corridors (seed {}, run seeds {}): {met}/{} scenes met the targets → {}",
        args.seed,
        args.seeds,
        rows.len(),
        args.out.display()
    );
    Ok(())
}
