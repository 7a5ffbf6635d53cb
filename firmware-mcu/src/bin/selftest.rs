//! The on-target closed-loop self-test: four Controllers in lockstep on the chip's minimal world.
//!
//! Two independent robots (camera on the arena's landmarks, a laser) and two dependent ones
//! (camera on the independents' markers, no laser: they localize from odometry and their
//! teammates' broadcasts, eq. 4) start scattered with headings all round and fly the 1.5 m
//! square of `team`. Every 50 ms each robot's sensors are rendered from the true poses, its
//! Runner polls, its body moves as commanded, and the radio delivers every frame sent to every
//! other robot. After 40 s of simulated time the test asserts that
//!
//! - the formation converged: every robot within 0.2 m of its place (the places of the
//!   square, translated to where the team put its centre), from at least 1.5 m at the start;
//! - the filters track: every robot's estimate within 0.15 m (independent) or 0.3 m (dependent)
//!   of its true position through the last 5 s;
//! - no two bodies ever touched (centres at least two body radii apart);
//! - every robot has the same formation in force, still the square (the independents' lasers
//!   and passage detection are on: teammates seen by a laser must not read as a narrow
//!   passage), and puts every robot on the same place;
//!
//! and prints one JSON line with `"pass"` and the figures; the exit status says pass or fail.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use firmware_core::formation::Rotation;
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::time::Instant;
use firmware_mcu::board::PortRunner;
use firmware_mcu::chip;
use firmware_mcu::report::{Json, exit};
use firmware_mcu::team::{self, PARTICLES, SHAPE, STEP, TEAM};
use firmware_mcu::world::{self, BODY_RADIUS, Eyes, World};
#[cfg(not(feature = "stm32f405"))]
use panic_semihosting as _;
use protocol::{RobotId, Role, Shape};

/// Simulated seconds.
const RUN_S: i64 = 40;
/// The tracking window at the end, seconds.
const LATE_S: i64 = 5;
/// A laser scan every this many steps (5 Hz).
const SCAN_EVERY: i64 = 4;

const ROLES: [Role; TEAM] = [
    Role::Independent,
    Role::Independent,
    Role::Dependent,
    Role::Dependent,
];

/// Where they start: scattered round the arena's centre, facing every way.
const STARTS: [Pose; TEAM] = [
    Pose::new(-1.2, 1.6, -1.0),
    Pose::new(2.4, -0.6, 2.6),
    Pose::new(-0.9, -1.5, 0.9),
    Pose::new(1.9, 1.9, -2.2),
];

/// Bounds the test asserts.
const FORMATION_BOUND_M: f32 = 0.2;
const START_SPREAD_M: f32 = 1.5;
const TRACK_INDEPENDENT_M: f32 = 0.15;
const TRACK_DEPENDENT_M: f32 = 0.3;

#[entry]
fn main() -> ! {
    let chip = chip::init();
    let mut runners: heapless::Vec<PortRunner<PARTICLES>, TEAM> = heapless::Vec::new();
    for (i, (&role, &start)) in ROLES.iter().zip(STARTS.iter()).enumerate() {
        let Some(r) = team::runner(i as u8, role, start) else {
            exit(false)
        };
        if runners.push(r).is_err() {
            exit(false)
        }
    }
    let eyes = ROLES.map(|r| match r {
        Role::Independent => Eyes::Landmarks,
        Role::Dependent => Eyes::Markers,
    });
    let mut world = World::<TEAM>::new(STARTS, eyes, 42);

    let initial = formation_error(&world.truth, &runners);
    let dt = STEP.secs_f32();
    let steps = RUN_S * 1_000_000 / STEP.micros();
    let late = steps - LATE_S * 1_000_000 / STEP.micros();
    let mut track = [0.0f32; TEAM];
    let mut closest = f32::INFINITY;
    for k in 0..steps {
        let now = Instant::from_micros(k * STEP.micros());
        for (i, r) in runners.iter_mut().enumerate() {
            let scan = ROLES[i] == Role::Independent && k % SCAN_EVERY == 0;
            world.sense(i, r, scan);
            let out = r.poll(now);
            if k >= late {
                let e = (out.estimate.position() - world.truth[i].position()).norm();
                track[i] = track[i].max(e);
            }
        }
        for (i, r) in runners.iter_mut().enumerate() {
            world.act(i, r, dt);
        }
        world::exchange(&mut runners);
        for i in 0..TEAM {
            for j in i + 1..TEAM {
                let d = (world.truth[i].position() - world.truth[j].position()).norm();
                closest = closest.min(d);
            }
        }
    }
    let fin = formation_error(&world.truth, &runners);
    let converged = initial.max >= START_SPREAD_M && fin.max < FORMATION_BOUND_M;
    let tracked = (0..TEAM).all(|i| {
        track[i]
            < match ROLES[i] {
                Role::Independent => TRACK_INDEPENDENT_M,
                Role::Dependent => TRACK_DEPENDENT_M,
            }
    });
    let apart = closest >= 2.0 * BODY_RADIUS;
    // Still the square the team started in (no switch happened on the way).
    let agreed = fin.places_agree && fin.shape == Some(SHAPE);
    let pass = converged && tracked && apart && agreed;

    let mut j = Json::new();
    j.boolean("pass", pass)
        .chip(&chip)
        .boolean("selftest_converged", converged)
        .boolean("selftest_tracked", tracked)
        .boolean("selftest_apart", apart)
        .boolean("selftest_places_agree", agreed)
        .uint("selftest_robots", TEAM as u64)
        .uint("selftest_steps", steps as u64)
        .num("selftest_formation_error_start_m", initial.max)
        .num("selftest_formation_error_end_m", fin.max)
        .num("selftest_closest_approach_m", closest);
    const TRACK_KEYS: [&str; TEAM] = [
        "selftest_track_error_r0_m",
        "selftest_track_error_r1_m",
        "selftest_track_error_r2_m",
        "selftest_track_error_r3_m",
    ];
    for (key, e) in TRACK_KEYS.iter().zip(track) {
        j.num(key, e);
    }
    let frames: u64 = runners
        .iter()
        .map(|r| r.controller.rx_stats().accepted as u64)
        .sum();
    let updates: u64 = runners
        .iter()
        .map(|r| r.controller.protocol().stats().updates as u64)
        .sum();
    j.uint("selftest_frames_accepted", frames)
        .uint("selftest_formation_updates", updates)
        .print();
    exit(pass)
}

struct FormationError {
    /// The largest distance of a robot from its place, metres.
    max: f32,
    /// Every robot has the same formation and puts every robot on the same place.
    places_agree: bool,
    /// The formation in force.
    shape: Option<Shape>,
}

/// How far each robot is from its place in the formation in force (robot 0's, checked to be
/// every robot's, places included): its world offsets, translated by the mean of
/// (position - offset).
fn formation_error(truth: &[Pose; TEAM], runners: &[PortRunner<PARTICLES>]) -> FormationError {
    let protocol = runners[0].controller.protocol();
    let Some((formation, heading)) = protocol.formation() else {
        return FormationError {
            max: f32::INFINITY,
            places_agree: false,
            shape: None,
        };
    };
    let rotation = Rotation::new(heading);
    let mut offsets = [Vec2::zeros(); TEAM];
    let mut places_agree = true;
    for (i, f) in offsets.iter_mut().enumerate() {
        let id = RobotId(i as u8);
        let place = protocol.place_of(id);
        places_agree &= place.is_some()
            && runners.iter().all(|r| {
                r.controller.protocol().place_of(id) == place
                    && r.controller.protocol().formation().map(|(f, _)| f.shape())
                        == Some(formation.shape())
            });
        *f = place
            .and_then(|p| formation.world_offset(p, &rotation))
            .unwrap_or_default();
    }
    let centre =
        (0..TEAM).fold(Vec2::zeros(), |c, i| c + truth[i].position() - offsets[i]) / TEAM as f32;
    let max = (0..TEAM)
        .map(|i| (truth[i].position() - centre - offsets[i]).norm())
        .fold(0.0f32, f32::max);
    FormationError {
        max,
        places_agree,
        shape: Some(formation.shape()),
    }
}
