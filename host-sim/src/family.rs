//! `host-sim family`: a family of random formation scenes, generated from one seed, each run to
//! its end, with a table of what happened (issue 20's generalization check).
//!
//! Scene k of a family is drawn from ChaCha8 seeded by the family's seed, stream k, so a scene is reproducible alone:
//! - a team of 4-30 robots, 20-70 % of them dependent, and r legged robots (Aibos) per wheeled
//!   one (Pioneers with lasers), r uniform in [0, 2]; independents are Pioneers;
//! - 3-15 landmarks uniform in a square three times the start area's side, so some are far from
//!   the team;
//! - radio loss 0-30 %, with bursts (Gilbert-Elliott enter and leave rates drawn too);
//! - 0-3 pillars in a ring round the start area, which the formations grow into;
//! - a sequence of 2-3 shapes, each switched to when the previous one converged.
//!
//! Its duration is what its size calls for, by a stated rule: for each shape, the time the
//! slowest body takes to cross the start area's diagonal, plus ⌈ln(d/c)/ε⌉ broadcast periods of
//! n slots (eq. 10's error shrinks by about 1 - ε a period, from the diagonal d to the
//! convergence threshold c).
//!
//! Writes each scene's TOML (`scenes/`), `family.csv` and `family.json`: per scene whether the
//! last shape converged and when, collisions, lost events, stalls, and, if it did not converge,
//! the reasons the run itself gives ([`crate::sim::diagnosis`]).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::scenario::{BodyOverrides, Scenario, Shape};
use crate::sim::Simulation;

/// Arguments of `host-sim family`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// How many scenes.
    #[arg(long, default_value_t = 50)]
    pub count: usize,
    /// The family's seed: scene k is drawn from (seed, k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, default_value = "out/family")]
    pub out: PathBuf,
    /// Also write `family.json` here (the pinned figures: `host-sim/expected/family.json`).
    #[arg(long, value_name = "FILE")]
    pub figures: Option<PathBuf>,
    /// Only write the scenes, do not run them.
    #[arg(long)]
    pub scenes_only: bool,
    /// No progress line.
    #[arg(long)]
    pub quiet: bool,
}

/// The name of a shape in a scenario file (the snake-case name its serde derive gives).
fn shape_name(shape: Shape) -> String {
    serde_json::to_value(shape)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}
/// Eq. 10's gain for every scene.
const EPSILON: f64 = 0.25;
/// The slot, seconds.
const SLOT_S: f64 = 0.5;
/// The formation error under which a shape counts as formed, metres.
const CONVERGED_M: f64 = 0.3;
/// The spacing of every shape, metres: wide enough for two Pioneers and their margins.
const SCALE_M: f64 = 1.5;

/// One generated scene: its TOML and what it was drawn with.
#[derive(Debug, Clone, Serialize)]
pub struct Scene {
    /// `family-<seed>-<k>`.
    pub name: String,
    /// Robots in the team.
    pub robots: usize,
    /// Dependent robots (wheeled and legged).
    pub dependents: usize,
    /// Legged robots.
    pub legged: usize,
    /// Landmarks.
    pub landmarks: usize,
    /// Radio loss outside bursts.
    pub loss: f64,
    /// Pillars.
    pub pillars: usize,
    /// The shape sequence.
    pub shapes: Vec<String>,
    /// The duration the rule gives, seconds.
    pub duration_s: f64,
    /// The scenario file's text.
    #[serde(skip)]
    pub toml: String,
}

/// Scene `k` of the family of `seed`.
///
/// # Errors
/// The generated text does not parse (a bug of the generator).
pub fn scene(seed: u64, k: usize) -> anyhow::Result<Scene> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(k as u64);
    let n: usize = rng.random_range(4..=30);
    let dependent_share: f64 = rng.random_range(0.2..=0.7);
    let dependents = ((n as f64 * dependent_share).round() as usize).clamp(1, n - 1);
    let independents = n - dependents;
    let legged_per_wheeled: f64 = rng.random_range(0.0..=2.0);
    let legged_want = (n as f64 * legged_per_wheeled / (1.0 + legged_per_wheeled)).round() as usize;
    let legged = legged_want.min(dependents);
    let wheeled_dependents = dependents - legged;
    let landmarks: usize = rng.random_range(3..=15);
    let loss: f64 = rng.random_range(0.0..=0.3);
    let burst_enter: f64 = rng.random_range(0.0..=0.03);
    let burst_leave: f64 = rng.random_range(0.1..=0.5);
    let pillars: usize = rng.random_range(0..=3);
    let shape_count: usize = rng.random_range(2..=3);
    let mut shapes: Vec<String> = Vec::new();
    while shapes.len() < shape_count {
        // A sequence draws from every named shape (`Shape::NAMED`).
        let s = shape_name(Shape::NAMED[rng.random_range(0..Shape::NAMED.len())]);
        if shapes.last().is_none_or(|l| *l != s) {
            shapes.push(s);
        }
    }
    // The start area holds the team at about one spacing a robot.
    let half = 0.5 * SCALE_M * (n as f64).sqrt() * 1.6 + 1.0;

    let name = format!("family-{seed}-{k:03}");
    let mut t = String::new();
    let _ = writeln!(t, "name = \"{name}\"");
    let _ = writeln!(
        t,
        "description = \"generated by host-sim family (seed {seed}, scene {k})\""
    );
    let _ = writeln!(t, "seed = {}", k + 1);
    let _ = writeln!(t, "duration_s = DURATION");
    let _ = writeln!(t, "\n[protocol]\nepsilon = {EPSILON}\nslot_s = {SLOT_S}");
    let _ = writeln!(
        t,
        "\n[radio]\nloss = {loss:.3}\nburst_enter = {burst_enter:.3}\nburst_leave = {burst_leave:.3}"
    );
    let region = format!(
        "{{ x = [{:.2}, {:.2}], y = [{:.2}, {:.2}] }}",
        -half, half, -half, half
    );
    let mut group = |name: &str, count: usize, role: &str, body: &str, laser: bool| {
        if count == 0 {
            return;
        }
        let _ = writeln!(
            t,
            "\n[[robots]]\nname = \"{name}\"\ncount = {count}\nrole = \"{role}\"\nbody = \"{body}\"\nregion = {region}\nalpha = [-0.1, 0.1]"
        );
        if laser {
            let _ = writeln!(t, "laser = {{}}");
        }
    };
    group("P", independents, "independent", "pioneer", true);
    group("W", wheeled_dependents, "dependent", "pioneer", true);
    group("A", legged, "dependent", "aibo", false);
    for _ in 0..pillars {
        let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let dist: f64 = half + rng.random_range(1.0..=3.0);
        let r: f64 = rng.random_range(0.3..=0.5);
        let _ = writeln!(
            t,
            "\n[[obstacles]]\ncircle = {{ x = {:.2}, y = {:.2}, r = {r:.2} }}",
            dist * angle.cos(),
            dist * angle.sin()
        );
    }
    for id in 0..landmarks {
        let x: f64 = rng.random_range(-3.0 * half..=3.0 * half);
        let y: f64 = rng.random_range(-3.0 * half..=3.0 * half);
        let _ = writeln!(t, "\n[[landmarks]]\nid = {id}\nx = {x:.2}\ny = {y:.2}");
    }
    for (i, s) in shapes.iter().enumerate() {
        let _ = writeln!(t, "\n[[formations]]\nshape = \"{s}\"\nscale = {SCALE_M}");
        if i > 0 {
            let _ = writeln!(t, "trigger = \"converged\"");
        }
    }
    let _ = writeln!(
        t,
        "\n[stop]\non_converged = true\nconverged_m = {CONVERGED_M}"
    );

    // The duration rule of the module doc, from the parsed bodies' top speeds.
    let draft = Scenario::parse(&t.replace("DURATION", "1"))
        .with_context(|| format!("generated scene {name} does not parse"))?;
    let slowest = draft
        .robots
        .iter()
        .map(|r| r.body.spec(&BodyOverrides::default()).max_speed)
        .fold(f64::INFINITY, f64::min);
    let diagonal = 2.0 * half * std::f64::consts::SQRT_2;
    let periods = ((diagonal / CONVERGED_M).ln() / EPSILON).ceil();
    let per_shape = diagonal / slowest + periods * n as f64 * SLOT_S;
    let duration_s = (shapes.len() as f64 * per_shape).ceil();
    let toml = t.replace("DURATION", &format!("{duration_s}"));
    Ok(Scene {
        name,
        robots: n,
        dependents,
        legged,
        landmarks,
        loss,
        pillars,
        shapes,
        duration_s,
        toml,
    })
}

/// What one scene's run gave.
#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    /// The scene.
    #[serde(flatten)]
    pub scene: Scene,
    /// When the last shape converged, seconds; `None`: it did not.
    pub converged_at_s: Option<f64>,
    /// Collision events.
    pub collisions: u64,
    /// Collision events by what touched: "laser – laser", "laser – no laser", "no laser – no
    /// laser" between robots, "laser – obstacle", "no laser – obstacle" (see [`touch_kinds`]).
    pub collisions_by_kind: BTreeMap<String, u64>,
    /// Collision events by body pair, as the run's summary names them ("legged – legged",
    /// "legged – wheeled+laser", "legged – obstacle", ...): pairs with none left out.
    pub collisions_by_body_pair: BTreeMap<String, u64>,
    /// Times a robot became lost.
    pub lost_events: usize,
    /// Robots stuck (no progress) at the end.
    pub stalls: usize,
    /// If it did not converge: why, as the run says.
    pub reasons: Vec<String>,
}

/// The run's collision events counted by what touched: each robot as "laser" or "no laser"
/// (whether it carries one: the robots the laser's teammate mask and scan tracker serve), the
/// other a robot likewise or an obstacle. Read from the events, one per contact.
pub fn touch_kinds(sim: &Simulation) -> BTreeMap<String, u64> {
    let kind = |name: &str| {
        sim.robots.iter().find(|r| r.name == name).map(|r| {
            if r.senses.laser.is_some() {
                "laser"
            } else {
                "no laser"
            }
        })
    };
    let mut counts = BTreeMap::new();
    for (_, robot, what) in &sim.metrics.events {
        let Some(other) = what.strip_prefix("collision with ") else {
            continue;
        };
        let Some(a) = kind(robot) else { continue };
        let key = match kind(other) {
            Some(b) => {
                let (x, y) = if a <= b { (a, b) } else { (b, a) };
                format!("{x} – {y}")
            }
            None => format!("{a} – obstacle"),
        };
        *counts.entry(key).or_insert(0) += 1;
    }
    counts
}

/// Runs one scene to its end.
///
/// # Errors
/// The scene cannot be set up.
pub fn run_scene(scene: Scene) -> anyhow::Result<Outcome> {
    let scenario = Scenario::parse(&scene.toml)?;
    let seed = scenario.seed;
    let mut sim = Simulation::new(scenario, seed)?;
    sim.run(|_| {});
    let m = &sim.metrics;
    let from = m.formations.last().map_or(0.0, |f| f.0);
    let converged_at_s = (m.formations.len() == scene.shapes.len())
        .then(|| m.converged_at(CONVERGED_M, from))
        .flatten();
    let lost_events = m.events.iter().filter(|e| e.2.starts_with("lost")).count();
    let stalls = sim
        .robots
        .iter()
        .filter(|r| r.last.as_ref().is_some_and(|o| o.events.stuck))
        .count();
    let mut reasons = crate::sim::diagnosis::unconverged_reasons(&sim);
    if converged_at_s.is_none() && reasons.is_empty() {
        reasons.push(format!(
            "reached {} of {} shapes",
            m.formations.len(),
            scene.shapes.len()
        ));
    }
    Ok(Outcome {
        collisions: m.collisions,
        collisions_by_kind: touch_kinds(&sim),
        collisions_by_body_pair: m
            .by_pair
            .iter()
            .filter(|p| p.collisions > 0)
            .map(|p| (p.pair.clone(), p.collisions))
            .collect(),
        scene,
        converged_at_s,
        lost_events,
        stalls,
        reasons,
    })
}

/// `host-sim family`.
///
/// # Errors
/// A scene that cannot be generated or set up, or outputs that cannot be written.
pub fn run(args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        (1..=10_000).contains(&args.count),
        "--count must be from 1 to 10000, not {}",
        args.count
    );
    let scenes_dir = args.out.join("scenes");
    std::fs::create_dir_all(&scenes_dir)
        .with_context(|| format!("cannot create {}", scenes_dir.display()))?;
    let scenes = (0..args.count)
        .map(|k| scene(args.seed, k))
        .collect::<anyhow::Result<Vec<_>>>()?;
    for s in &scenes {
        std::fs::write(scenes_dir.join(format!("{}.toml", s.name)), &s.toml)?;
    }
    if args.scenes_only {
        println!("{} scenes → {}", scenes.len(), scenes_dir.display());
        return Ok(());
    }
    let done = AtomicUsize::new(0);
    let total = scenes.len();
    let mut outcomes = scenes
        .into_par_iter()
        .map(|s| {
            let o = run_scene(s);
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            if !args.quiet {
                eprintln!("family: {d}/{total} scenes run");
            }
            o
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    outcomes.sort_by(|a, b| a.scene.name.cmp(&b.scene.name));
    let converged = outcomes
        .iter()
        .filter(|o| o.converged_at_s.is_some())
        .count();
    let collisions: u64 = outcomes.iter().map(|o| o.collisions).sum();
    let touching = outcomes.iter().filter(|o| o.collisions > 0).count();
    let lost: usize = outcomes.iter().map(|o| o.lost_events).sum();
    let total_by = |of: fn(&Outcome) -> &BTreeMap<String, u64>| {
        let mut all: BTreeMap<String, u64> = BTreeMap::new();
        for (k, n) in outcomes.iter().flat_map(of) {
            *all.entry(k.clone()).or_insert(0) += n;
        }
        all
    };
    let by_kind = total_by(|o| &o.collisions_by_kind);
    let by_pair = total_by(|o| &o.collisions_by_body_pair);
    let summary = serde_json::json!({
        "seed": args.seed,
        "scenes": total,
        "converged": converged,
        "converged_share": converged as f64 / total as f64,
        "scenes_with_collisions": touching,
        "collisions": collisions,
        "collisions_by_kind": by_kind,
        "collisions_by_body_pair": by_pair,
        "lost_events": lost,
        "outcomes": outcomes,
    });
    let json = serde_json::to_string_pretty(&summary)? + "\n";
    std::fs::write(args.out.join("family.json"), &json)?;
    if let Some(path) = &args.figures {
        std::fs::write(path, &json).with_context(|| format!("cannot write {}", path.display()))?;
    }
    let mut csv = String::from(
        "scene,robots,dependents,legged,landmarks,loss,pillars,shapes,duration_s,converged_at_s,collisions,lost_events,stalls,reasons\n",
    );
    for o in &outcomes {
        let s = &o.scene;
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{:.3},{},{},{},{},{},{},{},\"{}\"",
            s.name,
            s.robots,
            s.dependents,
            s.legged,
            s.landmarks,
            s.loss,
            s.pillars,
            s.shapes.join(" > "),
            s.duration_s,
            o.converged_at_s
                .map_or(String::new(), |t| format!("{t:.1}")),
            o.collisions,
            o.lost_events,
            o.stalls,
            o.reasons.join("; ").replace('"', "'"),
        );
    }
    std::fs::write(args.out.join("family.csv"), csv)?;
    println!(
        "family (seed {}): {converged}/{total} converged, {touching} scenes with collisions ({collisions} in all), {lost} lost events → {}",
        args.seed,
        args.out.display()
    );
    if !by_kind.is_empty() {
        let kinds: Vec<String> = by_kind.iter().map(|(k, n)| format!("{k}: {n}")).collect();
        println!("  collisions by what touched: {}", kinds.join(", "));
        let pairs: Vec<String> = by_pair.iter().map(|(k, n)| format!("{k}: {n}")).collect();
        println!("  collisions by body pair: {}", pairs.join(", "));
    }
    for o in outcomes.iter().filter(|o| o.converged_at_s.is_none()) {
        println!("  {}: {}", o.scene.name, o.reasons.join("; "));
    }
    Ok(())
}
