//! Random obstacle fields: a robot either reaches its goal or says it is stuck, never fails
//! silently, and never comes closer to an obstacle than its safety margin.
//!
//! 120 seeded fields (xoshiro128++ from the firmware's own `rng`, so the set is the same on every
//! machine): a wheeled robot crosses a 10 m × 6 m area among 5-12 posts (radius 0.15-0.6 m,
//! overlapping ones allowed) and, in about a third of the fields, a wall 1-3 m long at a random
//! angle. Posts whose safety circle would cover the start or the goal are redrawn.
//!
//! Printed with `-- --nocapture`: the least clearance (distance to an obstacle's surface minus the
//! robot's radius, least over every step's chord of every run), the path-length ratio (path over
//! straight-line distance, over the runs that arrived: mean, median, max), the share that arrived,
//! how many reported stuck and why, and how many failed silently (timed out without saying so).
//! For the stuck runs, a grid search in the robot's configuration space (obstacles inflated by
//! robot radius + margin) says whether a path existed at all.

mod avoidance_world;

use avoidance_world::*;
use firmware_core::avoidance::{AvoiderParams, Obstacle, StuckReason};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::rng::Rng;
use firmware_core::time::Duration;
use std::collections::VecDeque;

const RUNS: u64 = 120;

struct Field {
    obstacles: Vec<Obstacle>,
    start: Vec2,
    goal: Vec2,
}

fn field(seed: u64) -> Field {
    let mut rng = Rng::new(0xF1E1D ^ seed);
    let start = Vec2::new(0.0, rng.uniform_in(-1.0, 1.0));
    let goal = Vec2::new(10.0, rng.uniform_in(-1.0, 1.0));
    let p = AvoiderParams::default();
    let keep_off = p.robot_radius + p.safety_margin + 0.05;
    let mut obstacles = Vec::new();
    let mut id = 0u16;
    if rng.below(3) == 0 {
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
    let n = obstacles.len() + 5 + rng.below(8) as usize;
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

#[test]
fn random_fields_arrive_or_report_stuck() {
    let params = AvoiderParams::default();
    let mut arrived = 0usize;
    let mut stuck_no_progress = 0usize;
    let mut stuck_blocked = 0usize;
    let mut stuck_with_path = 0usize;
    let mut silent = 0usize;
    let mut min_clearance = f32::INFINITY;
    let mut ratios = Vec::new();
    let mut flips = 0usize;
    for seed in 0..RUNS {
        let f = field(seed);
        let mut w = World::new(f.obstacles.clone());
        let heading = (f.goal - f.start).y.atan2((f.goal - f.start).x);
        w.robots.push(Robot::wheeled(
            Pose::new(f.start.x, f.start.y, heading),
            f.goal,
        ));
        w.run(Duration::from_secs(150));
        let r = &w.robots[0];
        min_clearance = min_clearance.min(r.min_clearance);
        flips += r.sense_flips();
        if std::env::var_os("VERBOSE").is_some() {
            println!(
                "seed {seed}: {:?} clearance {:.3} ratio {:.3} flips {}",
                r.outcome,
                r.min_clearance,
                r.path_length / (f.goal - f.start).norm(),
                r.sense_flips()
            );
        }
        match r.outcome {
            Some(Outcome::Arrived) => {
                arrived += 1;
                ratios.push(r.path_length / (f.goal - f.start).norm());
            }
            Some(Outcome::Stuck(why)) => {
                match why {
                    StuckReason::NoProgress => stuck_no_progress += 1,
                    StuckReason::GoalBlocked => stuck_blocked += 1,
                }
                let exists = path_exists(&f, params.robot_radius + params.safety_margin);
                if exists {
                    stuck_with_path += 1;
                }
                println!(
                    "seed {seed}: stuck ({why:?}) at ({:.2}, {:.2}); a path existed: {exists}",
                    r.pose.x, r.pose.y
                );
            }
            _ => {
                silent += 1;
                println!("seed {seed}: SILENT FAILURE at {:?}", r.pose);
            }
        }
    }
    ratios.sort_by(f32::total_cmp);
    let mean = ratios.iter().sum::<f32>() / ratios.len().max(1) as f32;
    let median = ratios.get(ratios.len() / 2).copied().unwrap_or(f32::NAN);
    let max = ratios.last().copied().unwrap_or(f32::NAN);
    let share = arrived as f32 / RUNS as f32;
    println!("random fields: {RUNS} runs");
    println!(
        "  arrived {arrived} ({:.1} %), stuck {} (no progress {stuck_no_progress}, goal blocked {stuck_blocked}; \
         a path existed for {stuck_with_path}), silent failures {silent}",
        100.0 * share,
        stuck_no_progress + stuck_blocked
    );
    println!(
        "  least clearance {min_clearance:.3} m (promised: {:.3} m)",
        params.safety_margin
    );
    println!("  path ratio: mean {mean:.3}, median {median:.3}, max {max:.3}");
    println!("  sense changes round one obstacle: {flips}");

    // The promise.
    assert_eq!(silent, 0, "silent failures");
    assert!(
        min_clearance >= params.safety_margin,
        "clearance {min_clearance} below the margin"
    );
    // The measured performance, asserted where it stands (see the report for the numbers).
    assert!(share >= 0.90, "only {:.1} % arrived", 100.0 * share);
    assert!(median < 1.15, "median path ratio {median}");
}

#[test]
#[ignore]
fn debug_one_field() {
    use firmware_core::avoidance::Obstacles;
    let seed: u64 = std::env::var("SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let f = field(seed);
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
