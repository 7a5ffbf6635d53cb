//! Entering a slot between parked teammates: the last robot of a crowd drives to its place in a
//! row of teammates that have already arrived and hold still there (the Circle scene's end game,
//! where each robot's goal lies between two parked neighbours).
//!
//! Seeded families (xoshiro128++ from the firmware's own `rng`): an arc of parked robots on a
//! circle of radius 1.5-4 m, 2-5 on each side of the empty slot, spaced (centre to centre) from
//! just over two radii plus the margin to 1.4 radii more (RVO2's Circle spacing, 3.35 radii, lies
//! inside); robot radii 0.15-0.3 m; the last robot starts inside the arc or outside it, anywhere
//! clear, facing anywhere. The slot is reachable in every case (it lies outside every parked
//! robot's safety circle); the robot must get there, without touching a parked robot, within a
//! generous time.
//!
//! Printed with `-- --nocapture`: arrivals, the least gap to a parked robot, and the slowest
//! arrival.

mod avoidance_world;

use avoidance_world::*;
use firmware_core::avoidance::AvoiderParams;
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::motion::{BodyLimits, WheeledLimits, WheeledSpec};
use firmware_core::rng::Rng;
use std::f32::consts::PI;

/// One scene: the parked robots' places, the last robot's start and its slot, its radius.
struct Scene {
    parked: Vec<Vec2>,
    start: Pose,
    slot: Vec2,
    params: AvoiderParams,
}

fn scene(seed: u64, outside: bool) -> Scene {
    let mut rng = Rng::new(0x510_7000 ^ seed ^ (u64::from(outside) << 32));
    let params = AvoiderParams {
        robot_radius: rng.uniform_in(0.15, 0.3),
        ..AvoiderParams::default()
    };
    let r = params.robot_radius;
    let spacing = 2.0 * r + params.safety_margin + 0.05 + rng.uniform_in(0.0, 1.4 * r);
    let ring = rng.uniform_in(1.5, 4.0);
    // The angle between neighbours for a chord of `spacing`.
    let step = 2.0 * (0.5 * spacing / ring).asin();
    let at = |phi: f32| Vec2::new(ring * phi.cos(), ring * phi.sin());
    let phi0 = rng.uniform_in(-PI, PI);
    // At most half the circle on each side, so the two ends never meet.
    let most = ((PI - step) / step).floor().max(1.0) as u32;
    let mut parked = Vec::new();
    for side in [-1.0f32, 1.0] {
        let n = (2 + rng.below(4)).min(most);
        for k in 1..=n {
            parked.push(at(phi0 + side * k as f32 * step));
        }
    }
    let slot = at(phi0);
    let keep = 2.0 * r + params.safety_margin + 0.1;
    let start = loop {
        let a = rng.uniform_in(-PI, PI);
        let rho = if outside {
            ring + rng.uniform_in(1.0, 2.5)
        } else {
            rng.uniform_in(0.0, 0.5 * ring)
        };
        let p = Vec2::new(rho * a.cos(), rho * a.sin());
        if parked.iter().all(|q| (q - p).norm() > keep) {
            break Pose::new(p.x, p.y, rng.uniform_in(-PI, PI));
        }
    };
    Scene {
        parked,
        start,
        slot,
        params,
    }
}

/// Runs one scene: (arrived, least gap to a parked robot's surface, seconds taken).
fn run(s: &Scene) -> (Option<Outcome>, f32, f32) {
    let limits = || BodyLimits::Wheeled(WheeledLimits::new_checked(WheeledSpec::PIONEER).unwrap());
    let mut w = World::new(Vec::new());
    // The parked robots: each at its goal from the start, so it holds still there.
    for &q in &s.parked {
        w.robots
            .push(Robot::new(Pose::new(q.x, q.y, 0.0), q, s.params, limits()));
    }
    w.robots
        .push(Robot::new(s.start, s.slot, s.params, limits()));
    let last = w.robots.len() - 1;
    while w.now.secs_f32() < 120.0 && !w.robots[last].done() {
        w.step();
    }
    let r = &w.robots[last];
    (r.outcome, r.min_robot_gap, w.now.secs_f32())
}

fn family(outside: bool) {
    let runs = 60;
    let (mut arrived, mut slowest, mut least_gap) = (0, 0.0f32, f32::INFINITY);
    let mut failed = Vec::new();
    for seed in 0..runs {
        let s = scene(seed, outside);
        let (outcome, gap, t) = run(&s);
        let outcome = outcome.unwrap_or(Outcome::Timeout);
        least_gap = least_gap.min(gap);
        if outcome == Outcome::Arrived {
            arrived += 1;
            slowest = slowest.max(t);
        } else {
            failed.push(format!(
                "seed {seed}: {outcome:?} (radius {:.3}, spacing {:.3}, start {:?}, slot {:?})",
                s.params.robot_radius,
                (s.parked[0] - s.slot).norm(),
                s.start,
                s.slot
            ));
        }
    }
    let side = if outside { "outside" } else { "inside" };
    println!(
        "slots, starting {side} the arc: {arrived} of {runs} arrived, slowest {slowest:.1} s, \
         least gap to a parked robot {least_gap:.3} m"
    );
    for f in &failed {
        println!("  {f}");
    }
    assert!(least_gap > 0.0, "touched a parked robot: gap {least_gap}");
    assert!(
        failed.is_empty(),
        "{} of {runs} never arrived",
        failed.len()
    );
}

#[test]
fn enters_a_slot_between_parked_teammates_from_inside_the_row() {
    family(false);
}

#[test]
fn enters_a_slot_between_parked_teammates_from_outside_the_row() {
    family(true);
}
