//! The avoidance promise, scenario by scenario, in a kinematic world (`avoidance_world`): each
//! robot runs the firmware's `Avoider` and `BodyController` at 20 Hz.
//!
//! - A robot heading to a goal behind an obstacle never comes closer than its safety distance
//!   (obstacle radius + robot radius + safety margin) and reaches the goal, for wheeled and
//!   legged bodies, whatever side the obstacle is offset to; it never changes its sense of rotation
//!   round an obstacle (no chattering).
//! - Two robots meeting head-on pass without touching, and both arrive; also beside a wall, and
//!   overtaking a teammate parked by it.
//! - Walls: a corridor with an obstacle, a wall across the way.
//! - A goal it cannot reach is reported, never silently circled: once its escapes are exhausted.

mod avoidance_world;

use avoidance_world::*;
use firmware_core::avoidance::{
    AvoiderParams, ESCAPE_RUNGS, ObstacleSource, Rotation, StuckReason,
};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::time::Duration;

const MARGIN: f32 = 0.10; // AvoiderParams::default().safety_margin

fn secs(s: i64) -> Duration {
    Duration::from_secs(s)
}

#[test]
fn default_margin_is_what_these_tests_assume() {
    assert_eq!(AvoiderParams::default().safety_margin, MARGIN);
}

#[test]
fn goal_behind_an_obstacle_wheeled() {
    for offset in [-0.3f32, -0.1, 0.0, 0.05, 0.2, 0.4] {
        let mut w = World::new(vec![post(0, 3.0, offset, 0.4)]);
        w.robots.push(Robot::wheeled(
            Pose::new(0.0, 0.0, 0.0),
            Vec2::new(6.0, 0.0),
        ));
        w.run(secs(60));
        let r = &w.robots[0];
        assert_eq!(r.outcome, Some(Outcome::Arrived), "offset {offset}");
        assert!(
            r.min_clearance >= MARGIN,
            "offset {offset}: clearance {} below the margin",
            r.min_clearance
        );
        assert!(r.avoiding_steps > 0, "offset {offset}: never avoided");
        assert_eq!(r.sense_flips(), 0, "offset {offset}: sense changed");
        // The side: an obstacle left of the line (offset > 0) is passed on the right,
        // counter-clockwise; a tie keeps right too.
        let sense = r.senses[&ObstacleSource::Map(0)][0];
        let expected = if offset >= -0.05 {
            Rotation::CounterClockwise
        } else {
            Rotation::Clockwise
        };
        assert_eq!(sense, expected, "offset {offset}");
        let ratio = r.path_length / 6.0;
        assert!(ratio < 1.25, "offset {offset}: path ratio {ratio}");
        println!(
            "offset {offset:+.2}: clearance {:.3} m, path ratio {ratio:.3}, {:.1} s",
            r.min_clearance,
            r.steps as f32 * 0.05
        );
    }
}

#[test]
fn goal_behind_an_obstacle_legged() {
    for offset in [-0.2f32, 0.0, 0.15] {
        let mut w = World::new(vec![post(0, 2.0, offset, 0.3)]);
        w.robots
            .push(Robot::legged(Pose::new(0.0, 0.0, 0.0), Vec2::new(4.0, 0.0)));
        w.run(secs(90));
        let r = &w.robots[0];
        assert_eq!(r.outcome, Some(Outcome::Arrived), "offset {offset}");
        assert!(r.min_clearance >= MARGIN, "clearance {}", r.min_clearance);
        assert_eq!(r.sense_flips(), 0);
    }
}

#[test]
fn head_on_robots_pass_without_touching() {
    for (offset, legged) in [(0.0f32, false), (0.05, false), (-0.2, false), (0.0, true)] {
        let mut w = World::new(vec![]);
        let (a, b) = if legged {
            (
                Robot::legged(Pose::new(-3.0, 0.0, 0.0), Vec2::new(4.0, offset)),
                Robot::legged(
                    Pose::new(3.0, offset, std::f32::consts::PI),
                    Vec2::new(-4.0, 0.0),
                ),
            )
        } else {
            (
                Robot::wheeled(Pose::new(-4.0, 0.0, 0.0), Vec2::new(5.0, offset)),
                Robot::wheeled(
                    Pose::new(4.0, offset, std::f32::consts::PI),
                    Vec2::new(-5.0, 0.0),
                ),
            )
        };
        w.robots.push(a);
        w.robots.push(b);
        w.run(secs(120));
        for (i, r) in w.robots.iter().enumerate() {
            assert_eq!(
                r.outcome,
                Some(Outcome::Arrived),
                "robot {i}, offset {offset}"
            );
            assert!(
                r.min_robot_gap > 0.0,
                "robot {i}, offset {offset}: touched (gap {})",
                r.min_robot_gap
            );
            assert_eq!(r.sense_flips(), 0, "robot {i}: sense changed");
        }
        println!(
            "head-on offset {offset:+.2} legged {legged}: least gap between the robots {:.3} m",
            w.robots[0].min_robot_gap
        );
        // Each kept the other at its safety distance, give or take the reaction of both.
        assert!(
            w.robots[0].min_robot_gap >= MARGIN,
            "gap {}",
            w.robots[0].min_robot_gap
        );
    }
}

#[test]
fn crossing_robots_do_not_touch() {
    let mut w = World::new(vec![]);
    w.robots.push(Robot::wheeled(
        Pose::new(-3.0, 0.0, 0.0),
        Vec2::new(3.0, 0.0),
    ));
    w.robots.push(Robot::wheeled(
        Pose::new(0.0, -3.0, std::f32::consts::FRAC_PI_2),
        Vec2::new(0.0, 3.0),
    ));
    w.run(secs(60));
    for r in &w.robots {
        assert_eq!(r.outcome, Some(Outcome::Arrived));
        assert!(r.min_robot_gap > 0.0, "gap {}", r.min_robot_gap);
    }
    println!("crossing: least gap {:.3} m", w.robots[0].min_robot_gap);
}

/// Two teammates 0.75 m from a corridor wall, each within one cluster with it (the robot cannot
/// pass between a teammate and the wall), meeting head-on or one overtaking the other parked on
/// its way, by either wall, wheeled and legged: both arrive without touching, each keeping its
/// margin from the walls and the other. The road rule (teammates rounded counter-clockwise) does
/// not hold for a cluster with a wall in it: by the lower wall counter-clockwise is backward along
/// the wall, which carried the robot to and fro until it reported stuck. A robot may change its
/// sense once, when the teammate it rounds leaves the wall's cluster and the road rule takes over
/// (head-on, both first turn to the free side).
#[test]
fn teammates_by_a_wall_pass_each_other() {
    for legged in [false, true] {
        for side in [-1.0f32, 1.0] {
            for overtaking in [false, true] {
                let walls = vec![
                    wall(0, (-10.0, 1.75), (10.0, 1.75), 0.01),
                    wall(1, (-10.0, -1.75), (10.0, -1.75), 0.01),
                ];
                let mut w = World::new(walls);
                let y = side * 1.0;
                let make = |pose: Pose, goal: Vec2| {
                    if legged {
                        Robot::legged(pose, goal)
                    } else {
                        Robot::wheeled(pose, goal)
                    }
                };
                w.robots
                    .push(make(Pose::new(-4.0, y, 0.0), Vec2::new(5.0, y)));
                w.robots.push(if overtaking {
                    // Parks 1.5 m ahead, on the other's way.
                    make(Pose::new(-2.5, y, 0.0), Vec2::new(2.0, y))
                } else {
                    make(Pose::new(4.0, y, std::f32::consts::PI), Vec2::new(-5.0, y))
                });
                w.run(secs(120));
                let case = format!("legged {legged}, wall side {side}, overtaking {overtaking}");
                for (i, r) in w.robots.iter().enumerate() {
                    assert_eq!(r.outcome, Some(Outcome::Arrived), "{case}: robot {i}");
                    assert!(
                        r.min_clearance >= MARGIN,
                        "{case}: robot {i}, wall clearance {}",
                        r.min_clearance
                    );
                    assert!(r.sense_flips() <= 1, "{case}: robot {i}: {:?}", r.senses);
                    // No detour: a robot carried along a wall the wrong way travels far more.
                    let straight = (r.goal - r.start).norm();
                    assert!(
                        r.path_length < 1.15 * straight,
                        "{case}: robot {i} travelled {:.2} m for {straight:.2} m",
                        r.path_length
                    );
                }
                assert!(
                    w.robots[0].min_robot_gap >= MARGIN,
                    "{case}: gap {}",
                    w.robots[0].min_robot_gap
                );
                println!(
                    "{case}: least gap {:.3} m, wall clearance {:.3} m, path ratios {:.3} {:.3}",
                    w.robots[0].min_robot_gap,
                    w.robots[0].min_clearance.min(w.robots[1].min_clearance),
                    w.robots[0].path_length / (w.robots[0].goal - w.robots[0].start).norm(),
                    w.robots[1].path_length / (w.robots[1].goal - w.robots[1].start).norm(),
                );
            }
        }
    }
}

#[test]
fn corridor_with_an_obstacle() {
    // Walls at y = ±1.2, an obstacle near one wall: the way is between it and the other wall.
    let obstacles = vec![
        wall(0, (-1.0, 1.2), (10.0, 1.2), 0.05),
        wall(1, (-1.0, -1.2), (10.0, -1.2), 0.05),
        post(2, 4.0, -0.6, 0.35),
    ];
    let mut w = World::new(obstacles);
    w.robots.push(Robot::wheeled(
        Pose::new(0.0, 0.0, 0.0),
        Vec2::new(8.0, 0.0),
    ));
    w.run(secs(60));
    let r = &w.robots[0];
    assert_eq!(r.outcome, Some(Outcome::Arrived));
    assert!(r.min_clearance >= MARGIN, "clearance {}", r.min_clearance);
    assert_eq!(r.sense_flips(), 0);
    println!(
        "corridor: clearance {:.3}, path ratio {:.3}",
        r.min_clearance,
        r.path_length / 8.0
    );
}

#[test]
fn wall_across_the_way() {
    // A 3 m wall between start and goal, off-centre: the robot goes round its nearer end.
    let mut w = World::new(vec![wall(0, (2.5, -1.0), (2.5, 2.0), 0.05)]);
    w.robots.push(Robot::wheeled(
        Pose::new(0.0, 0.0, 0.0),
        Vec2::new(5.0, 0.0),
    ));
    w.run(secs(60));
    let r = &w.robots[0];
    assert_eq!(r.outcome, Some(Outcome::Arrived));
    assert!(r.min_clearance >= MARGIN, "clearance {}", r.min_clearance);
    assert_eq!(r.sense_flips(), 0);
    println!(
        "wall: clearance {:.3}, path ratio {:.3}",
        r.min_clearance,
        r.path_length / 5.0
    );
}

#[test]
fn overlapping_obstacles_are_rounded_as_one() {
    // Three posts too close to pass between, in a row across the way, the goal behind the middle.
    let obstacles = vec![
        post(0, 3.0, -0.7, 0.3),
        post(1, 3.0, 0.0, 0.3),
        post(2, 3.0, 0.7, 0.3),
    ];
    let mut w = World::new(obstacles);
    w.robots.push(Robot::wheeled(
        Pose::new(0.0, 0.1, 0.0),
        Vec2::new(6.0, 0.0),
    ));
    w.run(secs(60));
    let r = &w.robots[0];
    assert_eq!(r.outcome, Some(Outcome::Arrived));
    assert!(r.min_clearance >= MARGIN, "clearance {}", r.min_clearance);
    // One sense for the whole cluster.
    let senses: std::collections::HashSet<_> = r.senses.values().flatten().collect();
    assert_eq!(senses.len(), 1, "{:?}", r.senses);
}

#[test]
fn goal_inside_an_obstacle_is_reported() {
    let mut w = World::new(vec![post(0, 3.0, 0.0, 0.4)]);
    w.robots.push(Robot::wheeled(
        Pose::new(0.0, 0.0, 0.0),
        Vec2::new(3.2, 0.0),
    ));
    w.run(secs(30));
    let r = &w.robots[0];
    assert_eq!(r.outcome, Some(Outcome::Stuck(StuckReason::GoalBlocked)));
}

#[test]
fn goal_in_a_closed_pocket_is_reported_stuck() {
    // The goal sits inside a ring of overlapping posts: no way in.
    let mut obstacles = Vec::new();
    for k in 0..12 {
        let a = k as f32 * std::f32::consts::TAU / 12.0;
        obstacles.push(post(k, 4.0 + 1.5 * a.cos(), 1.5 * a.sin(), 0.35));
    }
    let mut w = World::new(obstacles);
    w.robots.push(Robot::wheeled(
        Pose::new(0.0, 0.0, 0.0),
        Vec2::new(4.0, 0.0),
    ));
    // Stuck once the escape ladder is exhausted: a stall on each rung and one beyond it.
    let window = AvoiderParams::default().stuck_window.secs_f32() as i64;
    w.run(secs(window * (i64::from(ESCAPE_RUNGS) + 1) + 30));
    let r = &w.robots[0];
    assert_eq!(r.outcome, Some(Outcome::Stuck(StuckReason::NoProgress)));
    assert_eq!(r.avoider.stalls(), u32::from(ESCAPE_RUNGS) + 1);
    assert!(r.min_clearance >= MARGIN, "clearance {}", r.min_clearance);
}

#[test]
fn laser_only_robot_avoids_what_it_sees() {
    // An independent robot without a map: obstacles from its own scan, re-extracted every step.
    for offset in [0.0f32, -0.15, 0.25] {
        let mut w = World::new(vec![
            post(0, 3.0, offset, 0.35),
            wall(1, (-1.0, -1.5), (8.0, -1.5), 0.05),
        ]);
        let mut r = Robot::wheeled(Pose::new(0.0, 0.0, 0.0), Vec2::new(6.0, 0.0));
        r.perception = Perception::Laser;
        w.robots.push(r);
        w.run(secs(60));
        let r = &w.robots[0];
        assert_eq!(r.outcome, Some(Outcome::Arrived), "offset {offset}");
        assert!(
            r.min_clearance >= MARGIN,
            "offset {offset}: clearance {}",
            r.min_clearance
        );
        println!(
            "laser, offset {offset:+.2}: clearance {:.3}, path ratio {:.3}",
            r.min_clearance,
            r.path_length / 6.0
        );
    }
}

#[test]
fn narrow_passage_is_seen_ahead_in_a_corridor() {
    // The paper's corridor (Fig. 10-11): 2.4 m wide; an obstacle at E leaves a 1.15 m way
    // between itself and one wall (and 0.35 m at the other). An independent robot walking down the corridor with its laser
    // raises "narrow passage ahead" (for a 1.5 m wide formation) before it gets there, and not
    // while the corridor is clear.
    use firmware_core::avoidance::perception::detect_narrow_passage;
    let obstacles = vec![
        wall(0, (-2.0, 1.2), (14.0, 1.2), 0.05),
        wall(1, (-2.0, -1.2), (14.0, -1.2), 0.05),
        post(2, 8.0, -0.4, 0.4),
    ];
    let mut w = World::new(obstacles);
    w.robots.push(Robot::wheeled(
        Pose::new(0.0, 0.0, 0.0),
        Vec2::new(12.0, 0.0),
    ));
    let mut first_seen: Option<f32> = None; // robot x
    let mut narrowest: Option<(f32, f32)> = None; // (width, centre y) before reaching it
    while w.robots[0].outcome.is_none() && w.now.secs_f32() < 60.0 {
        let scan = w.scan(0);
        let r = &w.robots[0];
        // The direction of travel is the team's (toward the goal), not the robot's heading of the
        // moment, which swings while it avoids.
        let travel = (r.goal - r.pose.position())
            .y
            .atan2((r.goal - r.pose.position()).x);
        let passage = detect_narrow_passage(&scan, r.pose, travel, 1.5, 3.0);
        if r.pose.x < 4.0 {
            assert_eq!(
                passage, None,
                "clear corridor read as narrow at x = {}",
                r.pose.x
            );
        }
        if let Some(p) = passage {
            if std::env::var_os("VERBOSE").is_some() {
                println!("at {:?}: {p:?}", r.pose);
            }
            first_seen.get_or_insert(r.pose.x);
            if r.pose.x < 7.0 && narrowest.is_none_or(|(w, _)| p.width < w) {
                narrowest = Some((p.width, p.centre.y));
            }
        }
        w.step();
    }
    let x = first_seen.expect("the narrow way was never seen");
    let (width, centre_y) = narrowest.expect("seen before reaching it");
    println!(
        "narrow passage first seen from x = {x:.2}; narrowest reading before it: width {width:.2} m, \
         centre y {centre_y:.2}"
    );
    // Seen at least 2 m before the obstacle's front (x = 7.6).
    assert!(x < 5.6, "seen late, from x = {x}");
    // The free way beside the obstacle: from its top (y = 0) to the wall's face (y = 1.15).
    assert!((width - 1.15).abs() < 0.15, "width {width}");
    assert!((centre_y - 0.575).abs() < 0.15, "centre {centre_y}");
    assert_eq!(w.robots[0].outcome, Some(Outcome::Arrived));
}
