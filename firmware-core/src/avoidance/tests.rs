//! The avoider's promises, checked step by step (the closed-loop ones are in
//! `tests/tests/avoidance_*.rs`):
//!
//! - NaN, infinite or absurd inputs never reach an output: `Invalid`, or a finite velocity no
//!   faster than the cruise speed; through the motion layer, a command within the body's limits;
//! - the braking barrier holds on every step: no closing speed on a safety circle beyond
//!   √(2·a·gap) (or the 1 mm/s creep);
//! - the output follows eq. 5 / eq. 8 in the obstacle's moving frame: for one moving obstacle, the
//!   relative velocity is parallel to f(p − c), so the relative V̇ has the sign of 2ργ(r² − V)V;
//!   for a wall, f is taken at the nearest point and keeps the same structure;
//! - the chosen sense is kept (hysteresis) and stuck is latched until the goal moves;
//! - what lies beyond the goal is not avoided, and a teammate clustered with a wall is passed on
//!   the free side (not backward along the wall).

use super::*;
use crate::geometry::{Pose, Vec2};
use crate::motion::{BodyController, BodyLimits, Demand, WheeledLimits, WheeledSpec};
use crate::time::{Duration, Instant};
use proptest::prelude::*;

fn avoider() -> Avoider {
    Avoider::new_checked(AvoiderParams::default()).unwrap()
}

fn post(id: u16, x: f32, y: f32, r: f32) -> Obstacle {
    Obstacle::circle(ObstacleSource::Map(id), Vec2::new(x, y), r).unwrap()
}

fn store(list: &[Obstacle]) -> Obstacles {
    let mut o = Obstacles::new();
    for &x in list {
        o.push(x).unwrap();
    }
    o
}

/// Any f32, the awkward ones often.
fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -12.0f32..12.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => any::<f32>(),
    ]
}

fn any_obstacle() -> impl Strategy<Value = Option<Obstacle>> {
    (
        any::<bool>(),
        any_f32(),
        any_f32(),
        any_f32(),
        any_f32(),
        0.0f32..1.0,
        any_f32(),
        any_f32(),
    )
        .prop_map(|(circle, a, b, c, d, size, vx, vy)| {
            let o = if circle {
                Obstacle::circle(ObstacleSource::Scan, Vec2::new(a, b), size + 0.05)
            } else {
                Obstacle::segment(ObstacleSource::Scan, Vec2::new(a, b), Vec2::new(c, d), size)
            };
            o.ok()?.with_velocity(Vec2::new(vx, vy)).ok()
        })
}

proptest! {
    /// Whatever the pose, velocity, goal and obstacles, the avoider's velocity is finite, and
    /// the command the motion layer makes of it respects the wheeled body's limits.
    #[test]
    fn nothing_non_finite_reaches_a_command(
        steps in proptest::collection::vec(
            (any_f32(), any_f32(), any_f32(), any_f32(), any_f32(), any_f32(), any_f32()), 1..12),
        obstacles in proptest::collection::vec(any_obstacle(), 0..10),
    ) {
        let mut av = avoider();
        let limits = WheeledLimits::new_checked(WheeledSpec::PIONEER).unwrap();
        let mut ctl = BodyController::new(BodyLimits::Wheeled(limits));
        let obs = store(&obstacles.into_iter().flatten().collect::<Vec<_>>());
        let mut now = Instant::ZERO;
        for (x, y, th, vx, vy, gx, gy) in steps {
            now += Duration::from_millis(50);
            let pose = Pose::new(x, y, th);
            let steer = av.steer(now, pose, Vec2::new(vx, vy), Vec2::new(gx, gy), &obs);
            let v = steer.velocity();
            prop_assert!(v.x.is_finite() && v.y.is_finite(), "{steer:?}");
            let inputs_ok = pose.is_finite() && vx.is_finite() && vy.is_finite()
                && gx.is_finite() && gy.is_finite()
                && [x, y, gx, gy].iter().all(|c| c.abs() <= MAX_COORD_M)
                && [vx, vy].iter().all(|c| c.abs() <= MAX_SPEED_M_S);
            if !inputs_ok {
                prop_assert_eq!(steer, Steer::Invalid);
            }
            let prev = ctl.last().body_velocity();
            let demand = Demand::Velocity { velocity: v, heading: None };
            let cmd = ctl.command(pose, demand, Duration::from_millis(50));
            let (a, _, w) = cmd.body_velocity();
            prop_assert!(limits.admits((prev.0, prev.2), (a, w), 0.05), "{cmd:?}");
        }
    }

    /// With valid inputs among static obstacles: never faster than the cruise speed, and never
    /// closing on a safety circle faster than the braking barrier allows.
    #[test]
    fn the_braking_barrier_holds_on_every_step(
        x in -3.0f32..3.0, y in -3.0f32..3.0, th in -3.2f32..3.2,
        vx in -0.5f32..0.5, vy in -0.5f32..0.5,
        gx in -6.0f32..6.0, gy in -6.0f32..6.0,
        posts in proptest::collection::vec((-4.0f32..4.0, -4.0f32..4.0, 0.1f32..0.6), 0..8),
    ) {
        let prm = AvoiderParams::default();
        let list: Vec<_> = posts.iter().enumerate()
            .map(|(i, &(a, b, r))| post(i as u16, a, b, r)).collect();
        let obs = store(&list);
        let p = Vec2::new(x, y);
        let mut av = avoider();
        let steer = av.steer(Instant::ZERO, Pose::new(x, y, th), Vec2::new(vx, vy), Vec2::new(gx, gy), &obs);
        let v = steer.velocity();
        prop_assert!(v.norm() <= prm.cruise_speed * 1.0001, "{steer:?}");
        for o in &list {
            let q = o.core_point(p);
            let d = (p - q).norm();
            let safety = o.size() + prm.robot_radius + prm.safety_margin;
            // Where the robot is, and its cycle's look-ahead reaches.
            if d <= 1e-3 || d - safety > 3.0 { continue; }
            let n = (p - q) / d;
            let gap = (d - safety - prm.brake_buffer).max(0.0);
            let allowed = (2.0 * prm.arrive_decel * gap).sqrt();
            let closing = -v.dot(&n);
            prop_assert!(closing <= allowed + 1.001e-3 + 1e-5, "closing {closing} allowed {allowed} for {o:?}: {steer:?}");
        }
    }

    /// One moving obstacle, the robot off its safety circle: the relative velocity the avoider
    /// asks for is parallel to the field f(p − c) of eq. 5 or 8, so d/dt |p − c|² has the sign of
    /// 2ργ(r² − V)V: the Lyapunov argument of eqs. 6-7 in the obstacle's moving frame.
    #[test]
    fn moving_obstacle_field_lives_in_its_frame(
        angle in -3.1f32..3.1, dist in 0.8f32..1.8, ovx in -0.2f32..0.2, ovy in -0.2f32..0.2,
    ) {
        let prm = AvoiderParams::default();
        let c = Vec2::new(2.0, 0.0);
        let o = Obstacle::circle(ObstacleSource::Scan, c, 0.25).unwrap()
            .with_velocity(Vec2::new(ovx, ovy)).unwrap();
        let obs = store(&[o]);
        let p = c + Vec2::new(angle.cos(), angle.sin()) * dist;
        let goal = c + (c - p) * 2.0; // behind the obstacle
        // Heading along the output, so that the braking barrier's heading check does not bind
        // (the barrier scales the world velocity, which would tilt the relative one).
        let first = avoider().steer(Instant::ZERO, Pose::new(p.x, p.y, 0.0), Vec2::zeros(), goal, &obs);
        let heading = first.velocity().y.atan2(first.velocity().x);
        let steer = avoider().steer(Instant::ZERO, Pose::new(p.x, p.y, heading), Vec2::zeros(), goal, &obs);
        // (A fast enough obstacle can move out of the relative path: then the way is free.)
        let Steer::Avoiding { velocity, rotation, .. } = steer else {
            prop_assume!(false);
            unreachable!()
        };
        let rel = velocity - o.velocity();
        // The cycle's radius as the avoider computes it: the larger of the actual (here the robot
        // is at rest) and the intended relative speed.
        let safety = 0.25 + prm.robot_radius + prm.safety_margin;
        let free = (goal - p).normalize() * prm.cruise_speed;
        let rel_speed = o.velocity().norm().max((free - o.velocity()).norm());
        let r = time_variable_radius(safety, rel_speed, prm.reaction_time, prm.relative_speed_cap);
        let lc = LimitCycle::new_checked(c, r, DEFAULT_RHO, DEFAULT_GAMMA, rotation).unwrap();
        let f = lc.velocity(p);
        let gap = dist - safety - prm.brake_buffer;
        prop_assume!(gap > 0.2); // the barrier only scales, but keep clear of the creep floor
        let cross = rel.x * f.y - rel.y * f.x;
        prop_assert!(cross.abs() <= 1e-3 * rel.norm() * f.norm() + 1e-6, "rel {rel:?} f {f:?}");
        prop_assert!(rel.dot(&f) >= 0.0);
        let vdot = 2.0 * (p - c).dot(&rel);
        let closed = lc.lyapunov_rate(p);
        prop_assert!(vdot * closed >= 0.0 || closed.abs() < 1e-4, "V̇ {vdot} vs {closed}");
    }
}

#[test]
fn wall_field_is_the_cycle_of_the_nearest_point() {
    // A wall along y = 1 from x = 0 to 10; the goal beyond it. The robot at (3, 0.2) is 0.8 m
    // from its nearest point (3, 1): the field is eq. 5/8 around that point.
    let wall = Obstacle::segment(
        ObstacleSource::Map(7),
        Vec2::new(0.0, 1.0),
        Vec2::new(10.0, 1.0),
        0.0,
    )
    .unwrap();
    let obs = store(&[wall]);
    let mut av = avoider();
    let p = Vec2::new(3.0, 0.2);
    let steer = av.steer(
        Instant::ZERO,
        Pose::new(p.x, p.y, 1.2),
        Vec2::zeros(),
        Vec2::new(4.0, 3.0),
        &obs,
    );
    let Steer::Avoiding {
        velocity, rotation, ..
    } = steer
    else {
        panic!("{steer:?}")
    };
    // The goal is to the right along the wall: pass with the wall on the left, counter-clockwise.
    assert_eq!(rotation, Rotation::CounterClockwise);
    let prm = AvoiderParams::default();
    let r = prm.robot_radius + prm.safety_margin + prm.reaction_time * prm.cruise_speed;
    let lc = LimitCycle::new_checked(Vec2::new(3.0, 1.0), r, DEFAULT_RHO, DEFAULT_GAMMA, rotation)
        .unwrap();
    let f = lc.velocity(p);
    let cross = velocity.x * f.y - velocity.y * f.x;
    assert!(
        cross.abs() < 1e-4 && velocity.dot(&f) > 0.0,
        "{velocity:?} vs {f:?}"
    );
    // Along the wall toward the goal, and since the robot is outside its cycle, toward the wall.
    assert!(velocity.x > 0.0 && velocity.y > 0.0);
}

#[test]
fn the_sense_is_kept_while_engaged() {
    // A post just right of the line to the goal: the robot passes it on the left (clockwise).
    let obs = store(&[post(0, 2.0, -0.1, 0.3)]);
    let mut av = avoider();
    let mut now = Instant::ZERO;
    let pose = Pose::new(0.5, 0.0, 0.0);
    let first = av.steer(now, pose, Vec2::zeros(), Vec2::new(5.0, 0.0), &obs);
    assert!(matches!(
        first,
        Steer::Avoiding {
            rotation: Rotation::Clockwise,
            ..
        }
    ));
    // The goal moves so that the post is now left of the line: a fresh choice would be
    // counter-clockwise, but the engaged obstacle keeps its sense.
    for k in 0..20 {
        now += Duration::from_millis(50);
        let goal = Vec2::new(5.0, -0.3 - 0.01 * k as f32);
        let s = av.steer(now, pose, Vec2::zeros(), goal, &obs);
        assert!(
            matches!(
                s,
                Steer::Avoiding {
                    rotation: Rotation::Clockwise,
                    ..
                }
            ),
            "{s:?}"
        );
    }
    assert_eq!(
        av.remembered_rotation(ObstacleSource::Map(0)),
        Some(Rotation::Clockwise)
    );
    // Forgotten after a reset: now the choice follows the goal.
    av.reset();
    let s = av.steer(now, pose, Vec2::zeros(), Vec2::new(5.0, -0.5), &obs);
    assert!(matches!(
        s,
        Steer::Avoiding {
            rotation: Rotation::CounterClockwise,
            ..
        }
    ));
}

#[test]
fn leaves_the_cycle_once_the_way_is_clear() {
    let obs = store(&[post(0, 2.0, 0.0, 0.3)]);
    let mut av = avoider();
    // Beside the post, the goal straight ahead and clear of it: free.
    let s = av.steer(
        Instant::ZERO,
        Pose::new(2.0, -1.0, 0.0),
        Vec2::new(0.5, 0.0),
        Vec2::new(6.0, -1.0),
        &obs,
    );
    assert!(matches!(s, Steer::Free { .. }), "{s:?}");
    // Past it, the goal leading away: free, at cruise speed.
    let s = av.steer(
        Instant::from_millis(50),
        Pose::new(2.9, -0.5, 0.0),
        Vec2::new(0.5, 0.0),
        Vec2::new(6.0, 0.5),
        &obs,
    );
    let Steer::Free { velocity } = s else {
        panic!("{s:?}")
    };
    assert!((velocity.norm() - AvoiderParams::default().cruise_speed).abs() < 1e-5);
}

/// An avoider with a 2 s stuck window and 1 s escapes, nothing round it, and a goal 3 m ahead of a
/// robot whose drive is blocked (it is steered from the same pose every time).
fn short_watch_blocked_robot() -> (AvoiderParams, Avoider, Obstacles, Pose, Vec2) {
    let prm = AvoiderParams {
        stuck_window: Duration::from_secs(2),
        escape_time: Duration::from_secs(1),
        ..AvoiderParams::default()
    };
    let av = Avoider::new_checked(prm).unwrap();
    (
        prm,
        av,
        Obstacles::new(),
        Pose::new(0.0, 0.0, 0.0),
        Vec2::new(3.0, 0.0),
    )
}

#[test]
fn stalls_climb_the_ladder_then_stuck_is_latched_until_the_goal_moves() {
    let (_, mut av, obs, pose, goal) = short_watch_blocked_robot();
    let mut now = Instant::ZERO;
    // The robot does not move (its drive is blocked, say).
    let mut stalls_at = Vec::new();
    let mut first_stuck = None;
    for k in 0..240 {
        now += Duration::from_millis(50);
        let before = av.stalls();
        let s = av.steer(now, pose, Vec2::zeros(), goal, &obs);
        if av.stalls() != before {
            stalls_at.push(k);
        }
        if s == Steer::Stuck(StuckReason::NoProgress) {
            first_stuck.get_or_insert(k);
        } else {
            assert!(first_stuck.is_none(), "stuck must latch");
        }
    }
    // The watch starts at the first call (k = 0, t = 50 ms); more than 2 s later without 0.1 m of
    // progress is k = 41 (t = 2.1 s), not before; each escape restarts the watch; the stall after
    // the last rung latches stuck.
    assert_eq!(stalls_at, vec![41, 82, 123, 164]);
    assert_eq!(first_stuck, Some(164));
    assert_eq!(av.stalls(), u32::from(ESCAPE_RUNGS) + 1);
    // A new goal restarts the watch and the ladder; the count of stalls is kept.
    let s = av.steer(now, pose, Vec2::zeros(), Vec2::new(0.0, 3.0), &obs);
    assert!(matches!(s, Steer::Free { .. }), "{s:?}");
    assert_eq!(av.escape_rung(), 0);
    assert_eq!(av.stalls(), u32::from(ESCAPE_RUNGS) + 1);
}

#[test]
fn holding_still_once_a_period_pauses_the_progress_watch_and_does_not_restart_it() {
    // A robot of a formation holds still in its own slot once a period, more often than the
    // stuck window; its drive is blocked. Counting only the time it steers, it still stalls
    // after `stuck_window`; the held time counts neither way.
    let (prm, mut av, obs, pose, goal) = short_watch_blocked_robot();
    let mut now = Instant::ZERO;
    let mut steered_ms = 0i64;
    let mut first_stall = None;
    for k in 0..200 {
        // Every 1.5 s of steering (less than the window), 1 s held still.
        if k > 0 && k % 30 == 0 {
            now += Duration::from_secs(1);
            av.resume(now);
        }
        now += Duration::from_millis(50);
        av.steer(now, pose, Vec2::zeros(), goal, &obs);
        if k > 0 {
            steered_ms += 50;
        }
        if av.stalls() > 0 {
            first_stall.get_or_insert(steered_ms);
        }
    }
    let at = first_stall.expect("a robot held still once a period must still stall");
    let window_ms = prm.stuck_window.micros() / 1000;
    assert!(
        at > window_ms && at <= window_ms + 100,
        "stalled after {at} ms of steering"
    );
}

#[test]
fn arrives_and_reports_a_blocked_goal() {
    let obs = store(&[post(0, 2.0, 0.0, 0.3)]);
    let mut av = avoider();
    let s = av.steer(
        Instant::ZERO,
        Pose::new(4.0, 0.02, 0.0),
        Vec2::zeros(),
        Vec2::new(4.0, 0.0),
        &obs,
    );
    assert_eq!(s, Steer::Arrived);
    let s = av.steer(
        Instant::ZERO,
        Pose::new(0.0, 0.0, 0.0),
        Vec2::zeros(),
        Vec2::new(2.4, 0.0),
        &obs,
    );
    assert_eq!(s, Steer::Stuck(StuckReason::GoalBlocked));
}

/// The corridor of the wall-travel regression (walls at y = ±1.75 from x = 0 to 28).
fn corridor_walls() -> [Obstacle; 2] {
    let wall = |id, y| {
        Obstacle::segment(
            ObstacleSource::Map(id),
            Vec2::new(0.0, y),
            Vec2::new(28.0, y),
            0.01,
        )
        .unwrap()
    };
    [wall(0, 1.75), wall(1, -1.75)]
}

fn teammate(id: u8, x: f32, y: f32, r: f32, v: Vec2) -> Obstacle {
    Obstacle::circle(
        ObstacleSource::Teammate(protocol::RobotId(id)),
        Vec2::new(x, y),
        r,
    )
    .unwrap()
    .with_velocity(v)
    .unwrap()
}

#[test]
fn a_legged_body_walks_out_of_a_teammates_margin_whichever_way_it_faces() {
    // Recorded from host-sim (a diamond of Aibos in a corridor): a legged robot 0.42 m from a
    // teammate, inside its safety circle, faces away from its goal (toward the teammate it
    // localizes on) and is asked to walk away from the teammate. Its velocity opens the gap,
    // but the velocity's part along its heading closes it a little: only a body that drives
    // along its heading (wheeled) follows that part, so only such a body creeps.
    let mate = teammate(3, 5.961, 0.987, 0.25, Vec2::new(-0.015, -0.012));
    let obs = store(&[mate]);
    let pose = Pose::new(6.218, 0.659, -1.343);
    let goal = Vec2::new(6.907, 0.828);
    let speed = |holonomic| {
        let prm = AvoiderParams {
            robot_radius: 0.15,
            cruise_speed: 0.18,
            holonomic,
            ..AvoiderParams::default()
        };
        let mut av = Avoider::new_checked(prm).unwrap();
        av.steer(Instant::ZERO, pose, Vec2::zeros(), goal, &obs)
            .velocity()
    };
    let (legged, wheeled) = (speed(true), speed(false));
    let away = (pose.position() - mate.core_point(pose.position())).normalize();
    assert!(legged.norm() > 0.1 && legged.dot(&away) > 0.0, "{legged:?}");
    assert!(wheeled.norm() <= 2e-3, "{wheeled:?}");
}

#[test]
fn a_teammate_beyond_the_goal_is_not_on_the_way() {
    // The state of a legged robot in a column travelling 0.75 m from a wall (recorded from
    // host-sim): its target 0.24 m ahead, the teammate ahead 1.36 m away drifting back at
    // 0.09 m/s. Looking a full look-ahead along its velocity, the relative path reached the
    // teammate's cycle 1 m ahead, past the goal; the teammate is one cluster with the wall, which
    // the road rule rounded counter-clockwise: backward along the wall at 0.27 m/s.
    let prm = AvoiderParams {
        robot_radius: 0.15,
        cruise_speed: 0.27,
        ..AvoiderParams::default()
    };
    let [upper, lower] = corridor_walls();
    let mate = teammate(2, 10.275, -1.101, 0.15, Vec2::new(-0.088, 0.023));
    let obs = store(&[upper, lower, mate]);
    let pose = Pose::new(8.916, -1.098, -0.08);
    let velocity = Vec2::new(0.005, 0.006);
    let goal = Vec2::new(9.151, -1.088);
    let mut av = Avoider::new_checked(prm).unwrap();
    let s = av.steer(Instant::ZERO, pose, velocity, goal, &obs);
    let Steer::Free { velocity: v } = s else {
        panic!("{s:?}")
    };
    let to_goal = (goal - pose.position()).normalize();
    assert!(v.dot(&to_goal) > 0.99 * v.norm() && v.norm() > 0.2, "{v:?}");

    // The same teammate between the robot and its goal is avoided, of course (in open space
    // here; by the wall, see `a_teammate_by_a_wall_is_passed_on_the_free_side`).
    let mut av = Avoider::new_checked(prm).unwrap();
    let s = av.steer(
        Instant::ZERO,
        pose,
        velocity,
        Vec2::new(12.0, -1.1),
        &store(&[mate]),
    );
    assert!(
        matches!(
            s,
            Steer::Avoiding {
                governing: ObstacleSource::Teammate(_),
                ..
            }
        ),
        "{s:?}"
    );
}

#[test]
fn a_teammate_by_a_wall_is_passed_on_the_free_side() {
    // A teammate parked 0.75 m from a wall, 1.3 m ahead on the robot's way: the robot cannot pass
    // between them (one cluster). Counter-clockwise round that cluster (the road rule for
    // teammates) is backward along the lower wall, so a cluster with a wall in it is passed on the
    // side the geometry gives: by the lower wall clockwise, by the upper one counter-clockwise,
    // both forward and away from the wall.
    let walls = corridor_walls();
    for (side, wall, expected) in [
        (-1.0f32, walls[1], Rotation::Clockwise),
        (1.0, walls[0], Rotation::CounterClockwise),
    ] {
        let y = side * 1.0;
        let mate = teammate(1, 1.3, y, 0.25, Vec2::zeros());
        let obs = store(&[wall, mate]);
        let mut av = avoider();
        let s = av.steer(
            Instant::ZERO,
            Pose::new(0.0, y, 0.0),
            Vec2::new(0.3, 0.0),
            Vec2::new(5.0, y),
            &obs,
        );
        let Steer::Avoiding {
            velocity, rotation, ..
        } = s
        else {
            panic!("{s:?}")
        };
        assert_eq!(rotation, expected, "wall side {side}: {s:?}");
        assert!(
            velocity.x > 0.0 && velocity.y * side < 0.0,
            "wall side {side}: {velocity:?}"
        );
        // Without the wall a teammate coming the other way is rounded by the road rule,
        // counter-clockwise, even where the smaller turn would be clockwise (the goal a little to
        // the left); the same teammate parked is not avoiding, and is passed by the smaller turn.
        for (v, expected) in [
            (Vec2::new(-0.3, 0.0), Rotation::CounterClockwise),
            (Vec2::zeros(), Rotation::Clockwise),
        ] {
            let obs = store(&[teammate(1, 1.3, y, 0.25, v)]);
            let mut av = avoider();
            let s = av.steer(
                Instant::ZERO,
                Pose::new(0.0, y, 0.0),
                Vec2::new(0.3, 0.0),
                Vec2::new(5.0, y + 0.5),
                &obs,
            );
            let Steer::Avoiding { rotation, .. } = s else {
                panic!("{s:?}")
            };
            assert_eq!(rotation, expected, "teammate at {v:?}: {s:?}");
        }
    }
}

#[test]
fn a_goal_inside_a_cycle_but_outside_the_safety_circle_shrinks_the_cycle() {
    // Safety 0.3 + 0.25 + 0.1 = 0.65 m; the cycle would be 0.8 m. A goal 0.7 m from the centre
    // is reachable: approaching from behind the post, the robot gets there.
    let obs = store(&[post(0, 2.0, 0.0, 0.3)]);
    let mut av = avoider();
    let goal = Vec2::new(2.7, 0.0);
    let mut pose = Pose::new(4.0, 0.0, core::f32::consts::PI);
    let mut now = Instant::ZERO;
    for _ in 0..400 {
        now += Duration::from_millis(50);
        let s = av.steer(now, pose, Vec2::zeros(), goal, &obs);
        if s == Steer::Arrived {
            return;
        }
        let v = s.velocity();
        pose.x += v.x * 0.05;
        pose.y += v.y * 0.05;
    }
    panic!("never arrived: {pose:?}");
}

#[test]
fn parameters_are_validated() {
    let bad = AvoiderParams {
        min_speed: 1.0,
        ..AvoiderParams::default()
    };
    assert_eq!(
        Avoider::new_checked(bad).unwrap_err(),
        ParamsError { field: "min_speed" }
    );
    let bad = AvoiderParams {
        robot_radius: f32::NAN,
        ..AvoiderParams::default()
    };
    assert!(Avoider::new_checked(bad).is_err());
}
