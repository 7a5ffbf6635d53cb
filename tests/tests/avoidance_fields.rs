//! Random obstacle fields: a robot either reaches its goal or says it is stuck, never fails
//! silently, and never comes closer to an obstacle than its safety margin.
//!
//! Seeded fields (xoshiro128++ from the firmware's own `rng`, so the sets are the same on every
//! machine): a robot crosses a 10 m × 6 m area among posts of radius 0.15-0.6 m (overlapping ones
//! allowed) and walls 1-3 m long at random angles. Sparse: 5-12 posts and, in a third of the
//! fields, a wall (120 fields for a wheeled robot, 40 for a legged one). Dense: 10-14 posts and two
//! walls (120 fields, wheeled). Posts whose safety circle would cover the start or the goal are
//! redrawn.
//!
//! Printed with `-- --nocapture`: the least clearance (distance to an obstacle's surface minus the
//! robot's radius, least over every step's chord of every run), the path-length ratio (path over
//! straight-line distance, over the runs that arrived: mean, median, max), the share that arrived,
//! how many reported stuck and why, and how many failed silently (timed out without saying so).
//! For the stuck runs, a grid search in the robot's configuration space (obstacles inflated by
//! robot radius + margin) says whether a path existed at all. A fourth set puts three robots in
//! each of 40 fields at once, crossing each other's ways.
//!
//! What is promised is asserted exactly: no silent failure, the margin kept on every step. The
//! performance figures (share arrived, median path ratio) are asserted a little below where they
//! stand, to catch regressions; the report gives the numbers. `debug_one_field` (ignored) prints a
//! run step by step (`SEED=n`, `DENSE=1`) for plotting.

mod avoidance_world;

use avoidance_world::*;
use firmware_core::avoidance::{AvoiderParams, Obstacle, StuckReason};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::rng::Rng;
use firmware_core::time::Duration;
use std::collections::VecDeque;

/// How a set of fields is drawn.
#[derive(Debug, Clone, Copy)]
struct Spec {
    name: &'static str,
    /// Least and most posts.
    posts: (u32, u32),
    /// Walls: none, one in a third of the fields (`0`), or this many in every field.
    walls: u32,
}

const SPARSE: Spec = Spec {
    name: "sparse",
    posts: (5, 12),
    walls: 0,
};

const DENSE: Spec = Spec {
    name: "dense",
    posts: (10, 14),
    walls: 2,
};

struct Field {
    obstacles: Vec<Obstacle>,
    start: Vec2,
    goal: Vec2,
}

fn field(spec: Spec, seed: u64) -> Field {
    let mut rng = Rng::new(0xF1E1D ^ seed ^ ((spec.walls as u64) << 40));
    let start = Vec2::new(0.0, rng.uniform_in(-1.0, 1.0));
    let goal = Vec2::new(10.0, rng.uniform_in(-1.0, 1.0));
    let p = AvoiderParams::default();
    let keep_off = p.robot_radius + p.safety_margin + 0.05;
    let mut obstacles = Vec::new();
    let mut id = 0u16;
    let walls = if spec.walls == 0 {
        u32::from(rng.below(3) == 0)
    } else {
        spec.walls
    };
    for _ in 0..walls {
        let c = Vec2::new(rng.uniform_in(3.0, 7.0), rng.uniform_in(-1.5, 1.5));
        let a = rng.uniform_in(0.0, std::f32::consts::PI);
        let half = 0.5 * rng.uniform_in(1.0, 3.0);
        let d = Vec2::new(a.cos(), a.sin()) * half;
        obstacles.push(wall(
            id,
            (c.x - d.x, c.y - d.y),
            (c.x + d.x, c.y + d.y),
            0.05,
        ));
        id += 1;
    }
    let n = obstacles.len() + (spec.posts.0 + rng.below(spec.posts.1 - spec.posts.0 + 1)) as usize;
    let mut tries = 0;
    while obstacles.len() < n && tries < 1000 {
        tries += 1;
        let r = rng.uniform_in(0.15, 0.6);
        let c = Vec2::new(rng.uniform_in(1.5, 8.5), rng.uniform_in(-2.5, 2.5));
        if (c - start).norm() < r + keep_off || (c - goal).norm() < r + keep_off {
            continue;
        }
        obstacles.push(post(id, c.x, c.y, r));
        id += 1;
    }
    Field {
        obstacles,
        start,
        goal,
    }
}

/// Whether a path from start to goal exists keeping every obstacle's safety circle (breadth-first
/// search on a 5 cm grid over a generous box around the field).
fn path_exists(f: &Field, inflate: f32) -> bool {
    let (x0, y0, h) = (-3.0f32, -6.0f32, 0.05f32);
    let (nx, ny) = (320usize, 240usize);
    let free = |i: usize, j: usize| {
        let p = Vec2::new(x0 + i as f32 * h, y0 + j as f32 * h);
        f.obstacles.iter().all(|o| o.surface_distance(p) >= inflate)
    };
    let cell = |p: Vec2| {
        (
            ((p.x - x0) / h).round() as usize,
            ((p.y - y0) / h).round() as usize,
        )
    };
    let (s, g) = (cell(f.start), cell(f.goal));
    let mut seen = vec![false; nx * ny];
    let mut queue = VecDeque::from([s]);
    seen[s.1 * nx + s.0] = true;
    while let Some((i, j)) = queue.pop_front() {
        if (i, j) == g {
            return true;
        }
        for (di, dj) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
            let (a, b) = (i as i64 + di, j as i64 + dj);
            if a < 0 || b < 0 || a >= nx as i64 || b >= ny as i64 {
                continue;
            }
            let (a, b) = (a as usize, b as usize);
            if !seen[b * nx + a] && free(a, b) {
                seen[b * nx + a] = true;
                queue.push_back((a, b));
            }
        }
    }
    false
}

/// The figures of one set of runs.
struct Figures {
    runs: usize,
    arrived: usize,
    stuck_no_progress: usize,
    stuck_blocked: usize,
    stuck_with_path: usize,
    silent: usize,
    min_clearance: f32,
    ratios: Vec<f32>,
    flips: usize,
}

fn run_set(spec: Spec, runs: u64, legged: bool) -> Figures {
    let params = if legged {
        *Robot::legged(Pose::default(), Vec2::zeros())
            .avoider
            .params()
    } else {
        AvoiderParams::default()
    };
    let mut fig = Figures {
        runs: runs as usize,
        arrived: 0,
        stuck_no_progress: 0,
        stuck_blocked: 0,
        stuck_with_path: 0,
        silent: 0,
        min_clearance: f32::INFINITY,
        ratios: Vec::new(),
        flips: 0,
    };
    for seed in 0..runs {
        let f = field(spec, seed);
        let mut w = World::new(f.obstacles.clone());
        let heading = (f.goal - f.start).y.atan2((f.goal - f.start).x);
        let start = Pose::new(f.start.x, f.start.y, heading);
        w.robots.push(if legged {
            Robot::legged(start, f.goal)
        } else {
            Robot::wheeled(start, f.goal)
        });
        let limit = if legged { 400 } else { 150 };
        w.run(Duration::from_secs(limit));
        let r = &w.robots[0];
        fig.min_clearance = fig.min_clearance.min(r.min_clearance);
        fig.flips += r.sense_flips();
        let ratio = r.path_length / (f.goal - f.start).norm();
        if std::env::var_os("VERBOSE").is_some() {
            println!(
                "{} seed {seed}: {:?} clearance {:.3} ratio {ratio:.3} flips {}",
                spec.name,
                r.outcome,
                r.min_clearance,
                r.sense_flips()
            );
        }
        match r.outcome {
            Some(Outcome::Arrived) => {
                fig.arrived += 1;
                fig.ratios.push(ratio);
            }
            Some(Outcome::Stuck(why)) => {
                match why {
                    StuckReason::NoProgress => fig.stuck_no_progress += 1,
                    StuckReason::GoalBlocked => fig.stuck_blocked += 1,
                }
                let exists = path_exists(&f, params.robot_radius + params.safety_margin);
                if exists {
                    fig.stuck_with_path += 1;
                }
                println!(
                    "{} seed {seed}: stuck ({why:?}) at ({:.2}, {:.2}); a path existed: {exists}",
                    spec.name, r.pose.x, r.pose.y
                );
            }
            _ => {
                fig.silent += 1;
                println!("{} seed {seed}: SILENT FAILURE at {:?}", spec.name, r.pose);
            }
        }
    }
    fig.ratios.sort_by(f32::total_cmp);
    let ratios = &fig.ratios;
    let mean = ratios.iter().sum::<f32>() / ratios.len().max(1) as f32;
    let median = ratios.get(ratios.len() / 2).copied().unwrap_or(f32::NAN);
    let max = ratios.last().copied().unwrap_or(f32::NAN);
    println!(
        "{} fields, {} body: {runs} runs",
        spec.name,
        if legged { "legged" } else { "wheeled" }
    );
    println!(
        "  arrived {} ({:.1} %), stuck {} (no progress {}, goal blocked {}; a path existed for {}), \
         silent failures {}",
        fig.arrived,
        100.0 * fig.arrived as f32 / fig.runs as f32,
        fig.stuck_no_progress + fig.stuck_blocked,
        fig.stuck_no_progress,
        fig.stuck_blocked,
        fig.stuck_with_path,
        fig.silent
    );
    println!(
        "  least clearance {:.3} m (promised: {:.3} m)",
        fig.min_clearance, params.safety_margin
    );
    println!("  path ratio: mean {mean:.3}, median {median:.3}, max {max:.3}");
    println!("  sense changes round one obstacle: {}", fig.flips);
    fig
}

impl Figures {
    fn share(&self) -> f32 {
        self.arrived as f32 / self.runs as f32
    }

    fn median_ratio(&self) -> f32 {
        self.ratios
            .get(self.ratios.len() / 2)
            .copied()
            .unwrap_or(f32::NAN)
    }

    /// What is promised whatever the field: no silent failure, the margin kept.
    fn assert_promise(&self, margin: f32) {
        assert_eq!(self.silent, 0, "silent failures");
        assert!(
            self.min_clearance >= margin,
            "clearance {} below the margin {margin}",
            self.min_clearance
        );
    }
}

#[test]
fn sparse_fields_wheeled() {
    let fig = run_set(SPARSE, 120, false);
    fig.assert_promise(AvoiderParams::default().safety_margin);
    // Measured performance, asserted where it stands (the report gives the numbers).
    assert!(
        fig.share() >= 0.95,
        "only {:.1} % arrived",
        100.0 * fig.share()
    );
    assert!(
        fig.median_ratio() < 1.10,
        "median path ratio {}",
        fig.median_ratio()
    );
    assert_eq!(fig.flips, 0);
}

#[test]
fn dense_fields_wheeled() {
    let fig = run_set(DENSE, 120, false);
    fig.assert_promise(AvoiderParams::default().safety_margin);
    assert!(
        fig.share() >= 0.85,
        "only {:.1} % arrived",
        100.0 * fig.share()
    );
}

#[test]
fn sparse_fields_legged() {
    let fig = run_set(SPARSE, 40, true);
    fig.assert_promise(AvoiderParams::default().safety_margin);
    assert!(
        fig.share() >= 0.95,
        "only {:.1} % arrived",
        100.0 * fig.share()
    );
}

/// Teammates as moving obstacles: in 40 sparse fields, three wheeled robots cross at once (left to
/// right, right to left, bottom to top), each avoiding the others from their broadcast position
/// and velocity. No robot may touch another or come closer than its margin to a post, and none may
/// fail silently.
#[test]
fn teammates_crossing_random_fields() {
    let margin = AvoiderParams::default().safety_margin;
    let (mut arrived, mut stuck, mut silent, mut runs) = (0, 0, 0, 0);
    let mut min_gap = f32::INFINITY;
    let mut min_clearance = f32::INFINITY;
    let only: Option<u64> = std::env::var("SEED").ok().and_then(|s| s.parse().ok());
    for seed in 0..40 {
        if only.is_some_and(|o| o != seed) {
            continue;
        }
        let f = field(SPARSE, 1000 + seed);
        let keep = |p: Vec2| {
            f.obstacles
                .iter()
                .all(|o| o.surface_distance(p) > 0.25 + margin + 0.1)
        };
        let starts = [
            (f.start, f.goal),
            (f.goal + Vec2::new(0.0, 1.2), f.start + Vec2::new(0.0, 1.2)),
            (Vec2::new(5.0, -3.5), Vec2::new(5.0, 3.5)),
        ];
        let mut w = World::new(f.obstacles.clone());
        for (s, g) in starts {
            if !(keep(s) && keep(g)) {
                continue;
            }
            let d = g - s;
            w.robots
                .push(Robot::wheeled(Pose::new(s.x, s.y, d.y.atan2(d.x)), g));
        }
        w.run(Duration::from_secs(150));
        for r in &w.robots {
            runs += 1;
            min_gap = min_gap.min(r.min_robot_gap);
            min_clearance = min_clearance.min(r.min_clearance);
            match r.outcome {
                Some(Outcome::Arrived) => arrived += 1,
                Some(Outcome::Stuck(why)) => {
                    stuck += 1;
                    if std::env::var_os("VERBOSE").is_some() {
                        println!(
                            "seed {seed}: stuck {why:?} at {:?} goal {:?}",
                            r.pose, r.goal
                        );
                    }
                }
                _ => silent += 1,
            }
        }
    }
    println!(
        "teammates in sparse fields: {runs} robot runs, arrived {arrived}, stuck {stuck}, \
         silent {silent}; least gap between robots {min_gap:.3} m, least clearance to posts \
         {min_clearance:.3} m"
    );
    if only.is_some() {
        return;
    }
    assert_eq!(silent, 0);
    assert!(min_gap > 0.0, "robots touched: gap {min_gap}");
    assert!(min_clearance >= margin, "clearance {min_clearance}");
    assert!(
        arrived as f32 >= 0.9 * runs as f32,
        "{arrived} of {runs} arrived"
    );
}

#[test]
#[ignore]
fn debug_one_field() {
    use firmware_core::avoidance::Obstacles;
    let seed: u64 = std::env::var("SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let spec = if std::env::var_os("DENSE").is_some() {
        DENSE
    } else {
        SPARSE
    };
    let f = field(spec, seed);
    for o in &f.obstacles {
        println!("OBS {:?}", o.shape());
    }
    let mut w = World::new(f.obstacles.clone());
    let heading = (f.goal - f.start).y.atan2((f.goal - f.start).x);
    w.robots.push(Robot::wheeled(
        Pose::new(f.start.x, f.start.y, heading),
        f.goal,
    ));
    // A shadow avoider with the same inputs reports the mode of every step.
    let mut shadow =
        firmware_core::avoidance::Avoider::new_checked(AvoiderParams::default()).unwrap();
    while !w.robots[0].done() && w.now.secs_f32() < 150.0 {
        let r = &w.robots[0];
        let mut obs = Obstacles::new();
        for o in &f.obstacles {
            let _ = obs.push_nearest(*o, r.pose.position());
        }
        let steer = shadow.steer(w.now, r.pose, r.velocity(), r.goal, &obs);
        let clear = f
            .obstacles
            .iter()
            .map(|o| o.surface_distance(r.pose.position()))
            .fold(f32::INFINITY, f32::min)
            - r.radius;
        println!(
            "P {:.2} {:.3} {:.3} {:.3} {:?} clear {:.3}",
            w.now.secs_f32(),
            r.pose.x,
            r.pose.y,
            r.pose.theta,
            steer,
            clear
        );
        w.step();
    }
    let r = &w.robots[0];
    println!(
        "outcome {:?} steps {} path {:.2} clearance {:.3}",
        r.outcome, r.steps, r.path_length, r.min_clearance
    );
}
