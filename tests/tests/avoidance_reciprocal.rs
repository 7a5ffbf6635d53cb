//! Teammates avoiding each other, and robots that never freeze for good (issue 14, items 1 and 2),
//! in the kinematic world of `avoidance_world`:
//!
//! - two robots' senses of rotation round each other, chosen each on its own from its own view
//!   (positions and velocities a little off, posts around), always agree: no negotiation, and
//!   never both dodging the same way (a property test over random pairs of states);
//! - a robot in a dead end stalls, escapes by the ladder (the other way round, backing off), and
//!   either arrives or says it is stuck, within the ladder's bound on escapes;
//! - robots crossing a circle to its antipodes all arrive: none freezes.

mod avoidance_world;

use avoidance_world::*;
use firmware_core::avoidance::{
    Avoider, AvoiderParams, ESCAPE_RUNGS, Obstacle, ObstacleSource, Obstacles, Steer,
};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::time::{Duration, Instant};
use proptest::prelude::*;
use protocol::RobotId;

fn teammate(id: u8, p: Vec2, v: Vec2, r: f32) -> Obstacle {
    Obstacle::circle(ObstacleSource::Teammate(RobotId(id)), p, r)
        .unwrap()
        .with_velocity(v)
        .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// Two robots on their way, each seeing the other (a little off, as heartbeats are) and the
    /// same posts: whenever both go round each other, they do so in the same sense, so their
    /// fields part them instead of carrying them side by side. On their way: each moving at 0.2
    /// m/s or more, so that even with the heartbeat's error (up to 0.14 m/s) each sees the other
    /// moving; a teammate slower than half `min_speed` holds still, does not avoid, and is
    /// rounded by the geometry (rule 4), so senses need not agree with it.
    #[test]
    fn independent_senses_agree(
        ax in -1.0f32..1.0, ay in -1.0f32..1.0, heading in -3.2f32..3.2,
        sep in 0.8f32..3.0, bearing in -3.2f32..3.2,
        goal_a in -0.6f32..0.6, goal_b in -0.6f32..0.6,
        speed_a in 0.2f32..0.5, speed_b in 0.2f32..0.5,
        noise in proptest::collection::vec(-0.1f32..0.1, 8),
        posts in proptest::collection::vec((-3.0f32..3.0, -3.0f32..3.0, 0.1f32..0.4), 0..4),
        radius_b in 0.15f32..0.3,
    ) {
        let pa = Vec2::new(ax, ay);
        let pb = pa + Vec2::new(bearing.cos(), bearing.sin()) * sep;
        // Goals roughly through each other, each turned a little.
        let ga = pb + (pb - pa).normalize() * 2.0 + Vec2::new(-(pb - pa).y, (pb - pa).x).normalize() * goal_a;
        let gb = pa + (pa - pb).normalize() * 2.0 + Vec2::new(-(pa - pb).y, (pa - pb).x).normalize() * goal_b;
        let va = (ga - pa).normalize() * speed_a;
        let vb = (gb - pb).normalize() * speed_b;
        let ra = 0.25;
        let mut seen_by_a = Obstacles::new();
        let mut seen_by_b = Obstacles::new();
        seen_by_a.push(teammate(1, pb + Vec2::new(noise[0], noise[1]), vb + Vec2::new(noise[2], noise[3]), radius_b)).unwrap();
        seen_by_b.push(teammate(0, pa + Vec2::new(noise[4], noise[5]), va + Vec2::new(noise[6], noise[7]), ra)).unwrap();
        for (k, &(x, y, r)) in posts.iter().enumerate() {
            let c = Vec2::new(x, y);
            // Posts that leave both robots outside their safety circles.
            if (c - pa).norm() < r + ra + 0.2 || (c - pb).norm() < r + radius_b + 0.2 {
                continue;
            }
            let post = Obstacle::circle(ObstacleSource::Map(k as u16), c, r).unwrap();
            seen_by_a.push(post).unwrap();
            seen_by_b.push(post).unwrap();
        }
        let mut a = Avoider::new_checked(AvoiderParams { robot_radius: ra, ..AvoiderParams::default() }).unwrap();
        let mut b = Avoider::new_checked(AvoiderParams { robot_radius: radius_b, ..AvoiderParams::default() }).unwrap();
        a.set_id(RobotId(0));
        b.set_id(RobotId(1));
        let sa = a.steer(Instant::ZERO, Pose::new(pa.x, pa.y, heading), va, ga, &seen_by_a);
        let sb = b.steer(Instant::ZERO, Pose::new(pb.x, pb.y, heading + 1.0), vb, gb, &seen_by_b);
        prop_assert!(!matches!(sa, Steer::Invalid) && !matches!(sb, Steer::Invalid));
        let (Some(ra_), Some(rb_)) = (
            a.remembered_rotation(ObstacleSource::Teammate(RobotId(1))),
            b.remembered_rotation(ObstacleSource::Teammate(RobotId(0))),
        ) else {
            return Ok(());
        };
        prop_assert_eq!(ra_, rb_, "A {:?} B {:?}", sa, sb);
    }
}

/// A cup of posts open toward the robot, the goal behind its bottom: the way the geometry
/// suggests leads into the cup. The robot stalls, escapes, and arrives or reports stuck, with no
/// more stalls than the ladder's bound (rule 8 of the avoider).
#[test]
fn a_dead_end_is_escaped_within_the_ladders_bound() {
    let params = AvoiderParams::default();
    for (k, depth) in [0.8f32, 1.2, 1.6].into_iter().enumerate() {
        for offset in [-0.2f32, 0.0, 0.2] {
            // The cup: a bottom wall at x = 3 and two side walls reaching back toward the robot.
            let half = 1.0;
            let walls = vec![
                wall(0, (3.0, -half + offset), (3.0, half + offset), 0.05),
                wall(1, (3.0 - depth, half + offset), (3.0, half + offset), 0.05),
                wall(
                    2,
                    (3.0 - depth, -half + offset),
                    (3.0, -half + offset),
                    0.05,
                ),
            ];
            let mut w = World::new(walls);
            let goal = Vec2::new(5.0, 0.0);
            w.robots
                .push(Robot::wheeled(Pose::new(2.6 - depth * 0.5, 0.0, 0.0), goal));
            w.run(Duration::from_secs(400));
            let r = &w.robots[0];
            let d0 = (goal - r.start).norm();
            let bound = ((d0 / params.progress_min).ceil() as u32 + 1) * ESCAPE_RUNGS as u32;
            println!(
                "cup {k} offset {offset:+.1}: {:?} after {} stalls (bound {bound}), clearance {:.3}",
                r.outcome,
                r.avoider.stalls(),
                r.min_clearance
            );
            assert!(matches!(
                r.outcome,
                Some(Outcome::Arrived) | Some(Outcome::Stuck(_))
            ));
            assert!(r.avoider.stalls() <= bound);
            assert!(r.min_clearance >= 0.0, "touched a wall");
        }
    }
}

/// Robots evenly on a circle drive to the antipodal points through each other (RVO2's Circle
/// scene, small): all arrive, none freezes, none touches another.
#[test]
fn a_small_circle_crosses_without_freezing() {
    for n in [4usize, 6, 8] {
        let radius = 0.4 * n as f32;
        let mut w = World::new(Vec::new());
        for i in 0..n {
            let a = std::f32::consts::TAU * i as f32 / n as f32;
            let p = Vec2::new(a.cos(), a.sin()) * radius;
            let mut r = Robot::wheeled(Pose::new(p.x, p.y, a + std::f32::consts::PI), -p);
            r.avoider.set_id(RobotId(i as u8));
            w.robots.push(r);
        }
        w.run(Duration::from_secs(200));
        let arrived = w
            .robots
            .iter()
            .filter(|r| r.outcome == Some(Outcome::Arrived))
            .count();
        let gap = w
            .robots
            .iter()
            .map(|r| r.min_robot_gap)
            .fold(f32::INFINITY, f32::min);
        let stalls: u32 = w.robots.iter().map(|r| r.avoider.stalls()).sum();
        println!("circle of {n}: {arrived} arrived, least gap {gap:.3} m, {stalls} stalls");
        assert_eq!(arrived, n, "robots froze");
        assert!(gap > 0.0, "robots touched");
    }
}
