//! A small kinematic world for the avoidance tests: robots are discs that follow their body
//! command exactly (unicycle or holonomic legged kinematics), obstacles are discs and wall
//! segments. Each robot runs the firmware's `avoidance::Avoider` and `motion::BodyController` at
//! the control rate; teammates appear to each other as moving obstacles with the velocity of their
//! last command (what their heartbeats would say), and optionally through a simulated laser.
//!
//! Clearance is measured along every step's chord, not only at the sampled poses, so a robot
//! cannot tunnel through a margin between two samples unnoticed.

#![allow(dead_code)]

use firmware_core::avoidance::{
    Avoider, AvoiderParams, Obstacle, ObstacleSource, Obstacles, Rotation, Shape, Steer,
    StuckReason, perception,
};
use firmware_core::fastmath;
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::motion::{
    BodyCommand, BodyController, BodyLimits, Demand, LeggedLimits, LeggedSpec, WheeledLimits,
    WheeledSpec,
};
use firmware_core::sensors::RangeScan;
use firmware_core::time::{Duration, Instant};
use protocol::RobotId;
use std::collections::HashMap;

/// The control period of the tests: 20 Hz.
pub const DT_MS: i64 = 50;

/// How a robot perceives obstacles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Perception {
    /// The static map and the teammates' broadcasts.
    Map,
    /// Its own laser only (an independent robot without a map), teammates still by broadcast.
    Laser,
}

/// What became of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// Reported `Arrived`.
    Arrived,
    /// Reported `Stuck`.
    Stuck(StuckReason),
    /// Still going when time ran out, without having said it was stuck: a silent failure.
    Timeout,
}

/// One robot of the world.
pub struct Robot {
    pub pose: Pose,
    pub radius: f32,
    pub goal: Vec2,
    pub avoider: Avoider,
    pub ctl: BodyController,
    pub perception: Perception,
    pub outcome: Option<Outcome>,
    pub path_length: f32,
    pub start: Vec2,
    /// Least distance to any obstacle's surface minus own radius, over the run.
    pub min_clearance: f32,
    /// Least distance to any teammate's surface minus own radius.
    pub min_robot_gap: f32,
    /// The senses of rotation reported for each governing obstacle with a stable identity.
    pub senses: HashMap<ObstacleSource, Vec<Rotation>>,
    /// How many steps reported `Avoiding`.
    pub avoiding_steps: usize,
    pub steps: usize,
}

impl Robot {
    pub fn wheeled(start: Pose, goal: Vec2) -> Self {
        let params = AvoiderParams::default();
        let limits = BodyLimits::Wheeled(WheeledLimits::new_checked(WheeledSpec::PIONEER).unwrap());
        Self::new(start, goal, params, limits)
    }

    pub fn legged(start: Pose, goal: Vec2) -> Self {
        let params = AvoiderParams {
            robot_radius: 0.15,
            cruise_speed: 0.2,
            min_speed: 0.05,
            ..AvoiderParams::default()
        };
        let limits = BodyLimits::Legged(LeggedLimits::new_checked(LeggedSpec::AIBO).unwrap());
        Self::new(start, goal, params, limits)
    }

    pub fn new(start: Pose, goal: Vec2, params: AvoiderParams, limits: BodyLimits) -> Self {
        Self {
            pose: start,
            radius: params.robot_radius,
            goal,
            avoider: Avoider::new_checked(params).unwrap(),
            ctl: BodyController::new(limits),
            perception: Perception::Map,
            outcome: None,
            path_length: 0.0,
            start: start.position(),
            min_clearance: f32::INFINITY,
            min_robot_gap: f32::INFINITY,
            senses: HashMap::new(),
            avoiding_steps: 0,
            steps: 0,
        }
    }

    /// World-frame velocity of the last command.
    pub fn velocity(&self) -> Vec2 {
        let (vx, vy, _) = self.ctl.last().body_velocity();
        let (s, c) = (self.pose.theta.sin(), self.pose.theta.cos());
        Vec2::new(c * vx - s * vy, s * vx + c * vy)
    }

    pub fn done(&self) -> bool {
        self.outcome.is_some()
    }

    /// Whether the sense reported for any one obstacle ever changed.
    pub fn sense_flips(&self) -> usize {
        self.senses
            .values()
            .map(|v| v.windows(2).filter(|w| w[0] != w[1]).count())
            .sum()
    }
}

/// The world.
pub struct World {
    pub robots: Vec<Robot>,
    pub obstacles: Vec<Obstacle>,
    pub now: Instant,
    /// Laser: beams over ±90°, 1° apart, 4 m range.
    pub laser_range: f32,
    /// Print every step of every robot (`P t x y θ steer`) and the obstacles (`OBS shape`), for
    /// plotting while debugging; on when the environment variable `AVOIDANCE_TRACE` is set.
    pub trace: bool,
}

impl World {
    pub fn new(obstacles: Vec<Obstacle>) -> Self {
        Self {
            robots: Vec::new(),
            obstacles,
            now: Instant::ZERO,
            laser_range: 4.0,
            trace: std::env::var_os("AVOIDANCE_TRACE").is_some(),
        }
    }

    /// The obstacles robot `i` knows of this step.
    fn obstacles_for(&self, i: usize) -> Obstacles {
        let me = &self.robots[i];
        let p = me.pose.position();
        let mut out = Obstacles::new();
        match me.perception {
            Perception::Map => {
                for o in &self.obstacles {
                    let _ = out.push_nearest(*o, p);
                }
            }
            Perception::Laser => {
                let scan = self.scan(i);
                let _ = perception::extract_obstacles(
                    &scan,
                    me.pose,
                    &perception::ExtractParams::default(),
                    &mut out,
                );
            }
        }
        for (j, other) in self.robots.iter().enumerate() {
            if j == i {
                continue;
            }
            let o = Obstacle::circle(
                ObstacleSource::Teammate(RobotId(j as u8)),
                other.pose.position(),
                other.radius,
            )
            .unwrap()
            .with_velocity(other.velocity())
            .unwrap();
            let _ = out.push_nearest(o, p);
        }
        out
    }

    /// A laser scan of the static obstacles from robot `i` (teammates are known by broadcast).
    pub fn scan(&self, i: usize) -> RangeScan {
        let pose = self.robots[i].pose;
        let inc = 1f32.to_radians();
        let mut scan = RangeScan::new(-std::f32::consts::FRAC_PI_2, inc, self.laser_range);
        for k in 0..181 {
            let a = pose.theta - std::f32::consts::FRAC_PI_2 + k as f32 * inc;
            let dir = Vec2::new(a.cos(), a.sin());
            let mut best = self.laser_range;
            for o in &self.obstacles {
                if let Some(t) = ray_hit(pose.position(), dir, o) {
                    best = best.min(t);
                }
            }
            scan.ranges.push(best).unwrap();
        }
        scan
    }

    /// One control step of every robot still going, then `DT_MS` of motion.
    pub fn step(&mut self) {
        let dt = Duration::from_millis(DT_MS);
        let mut commands = Vec::with_capacity(self.robots.len());
        for i in 0..self.robots.len() {
            let obstacles = self.obstacles_for(i);
            let now = self.now;
            let r = &mut self.robots[i];
            let demand = if r.done() {
                Demand::HoldStill
            } else {
                let steer = r
                    .avoider
                    .steer(now, r.pose, r.velocity(), r.goal, &obstacles);
                if self.trace {
                    if r.steps == 0 && i == 0 {
                        for o in &self.obstacles {
                            println!("OBS {:?}", o.shape());
                        }
                    }
                    println!(
                        "P {:.2} {:.3} {:.3} {:.3} {:?} n={} robot={i}",
                        now.secs_f32(),
                        r.pose.x,
                        r.pose.y,
                        r.pose.theta,
                        steer,
                        obstacles.len()
                    );
                    if r.perception == Perception::Laser {
                        for o in obstacles.as_slice() {
                            println!("SEE {:?}", o.shape());
                        }
                    }
                }
                r.steps += 1;
                match steer {
                    Steer::Free { velocity } => Demand::Velocity {
                        velocity,
                        heading: None,
                    },
                    Steer::Avoiding {
                        velocity,
                        governing,
                        rotation,
                    } => {
                        r.avoiding_steps += 1;
                        if governing != ObstacleSource::Scan {
                            r.senses.entry(governing).or_default().push(rotation);
                        }
                        Demand::Velocity {
                            velocity,
                            heading: None,
                        }
                    }
                    Steer::Arrived => {
                        r.outcome = Some(Outcome::Arrived);
                        Demand::HoldStill
                    }
                    Steer::Stuck(why) => {
                        r.outcome = Some(Outcome::Stuck(why));
                        Demand::HoldStill
                    }
                    Steer::Invalid => panic!("valid inputs reported invalid"),
                }
            };
            let cmd = r.ctl.command(r.pose, demand, dt);
            commands.push(cmd);
        }
        let h = DT_MS as f32 * 1e-3;
        for (i, cmd) in commands.into_iter().enumerate() {
            let before = self.robots[i].pose;
            let after = integrate(before, cmd, h);
            let r = &mut self.robots[i];
            r.pose = after;
            r.path_length += (after.position() - before.position()).norm();
            let (a, b) = (before.position(), after.position());
            for o in &self.obstacles {
                let gap = chord_distance(a, b, o) - r.radius;
                r.min_clearance = r.min_clearance.min(gap);
            }
        }
        for i in 0..self.robots.len() {
            for j in 0..self.robots.len() {
                if i != j {
                    let gap = (self.robots[i].pose.position() - self.robots[j].pose.position())
                        .norm()
                        - self.robots[i].radius
                        - self.robots[j].radius;
                    let r = &mut self.robots[i];
                    r.min_robot_gap = r.min_robot_gap.min(gap);
                }
            }
        }
        self.now += dt;
    }

    /// Runs until every robot is done or `limit` has passed; the unfinished time out.
    pub fn run(&mut self, limit: Duration) {
        let end = self.now + limit;
        while self.now < end && !self.robots.iter().all(Robot::done) {
            self.step();
        }
        for r in &mut self.robots {
            if r.outcome.is_none() {
                r.outcome = Some(Outcome::Timeout);
            }
        }
    }
}

/// Exact integration of a constant body velocity over `h` seconds.
pub fn integrate(pose: Pose, cmd: BodyCommand, h: f32) -> Pose {
    let (vx, vy, w) = cmd.body_velocity();
    let th = pose.theta;
    let dth = w * h;
    // Body displacement of a constant twist: (sin(dθ)/ω, (1−cos dθ)/ω) form.
    let (dx, dy) = if dth.abs() < 1e-6 {
        (vx * h, vy * h)
    } else {
        let s = dth.sin() / w;
        let c = (1.0 - dth.cos()) / w;
        (vx * s - vy * c, vx * c + vy * s)
    };
    let (st, ct) = (th.sin(), th.cos());
    Pose::new(
        pose.x + ct * dx - st * dy,
        pose.y + st * dx + ct * dy,
        fastmath::wrap(th + dth),
    )
}

/// Least distance from the chord [a, b] to the obstacle's surface.
pub fn chord_distance(a: Vec2, b: Vec2, o: &Obstacle) -> f32 {
    match o.shape() {
        Shape::Circle { centre, radius } => point_segment(centre, a, b) - radius,
        Shape::Segment {
            a: p,
            b: q,
            half_width,
        } => segment_segment(a, b, p, q) - half_width,
    }
}

pub fn point_segment(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

fn cross(a: Vec2, b: Vec2) -> f32 {
    a.x * b.y - a.y * b.x
}

pub fn segment_segment(p0: Vec2, p1: Vec2, q0: Vec2, q1: Vec2) -> f32 {
    let d1 = cross(p1 - p0, q0 - p0);
    let d2 = cross(p1 - p0, q1 - p0);
    let d3 = cross(q1 - q0, p0 - q0);
    let d4 = cross(q1 - q0, p1 - q0);
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return 0.0;
    }
    point_segment(p0, q0, q1)
        .min(point_segment(p1, q0, q1))
        .min(point_segment(q0, p0, p1))
        .min(point_segment(q1, p0, p1))
}

/// Distance along the unit ray from `p` to the obstacle's surface, if it hits.
pub fn ray_hit(p: Vec2, dir: Vec2, o: &Obstacle) -> Option<f32> {
    match o.shape() {
        Shape::Circle { centre, radius } => ray_circle(p, dir, centre, radius),
        Shape::Segment { a, b, half_width } => {
            // A thick segment: the rectangle's two long sides and the end caps.
            let along = b - a;
            let len = along.norm();
            let mut best: Option<f32> = None;
            let mut take = |t: Option<f32>| {
                if let Some(t) = t {
                    best = Some(best.map_or(t, |b: f32| b.min(t)));
                }
            };
            if len > 0.0 && half_width > 0.0 {
                let n = Vec2::new(-along.y, along.x) / len * half_width;
                take(ray_segment(p, dir, a + n, b + n));
                take(ray_segment(p, dir, a - n, b - n));
                take(ray_circle(p, dir, a, half_width));
                take(ray_circle(p, dir, b, half_width));
            } else {
                take(ray_segment(p, dir, a, b));
            }
            best
        }
    }
}

fn ray_circle(p: Vec2, dir: Vec2, c: Vec2, r: f32) -> Option<f32> {
    let m = p - c;
    let b = m.dot(&dir);
    let cc = m.norm_squared() - r * r;
    let disc = b * b - cc;
    if disc < 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    if t >= 0.0 {
        Some(t)
    } else if cc < 0.0 {
        Some(0.0)
    } else {
        None
    }
}

fn ray_segment(p: Vec2, dir: Vec2, a: Vec2, b: Vec2) -> Option<f32> {
    let e = b - a;
    let denom = cross(dir, e);
    if denom.abs() < 1e-9 {
        return None;
    }
    let ap = a - p;
    let t = cross(ap, e) / denom;
    let u = cross(ap, dir) / denom;
    (t >= 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
}

/// A circle obstacle from the map.
pub fn post(id: u16, x: f32, y: f32, r: f32) -> Obstacle {
    Obstacle::circle(ObstacleSource::Map(id), Vec2::new(x, y), r).unwrap()
}

/// A wall from the map.
pub fn wall(id: u16, a: (f32, f32), b: (f32, f32), half_width: f32) -> Obstacle {
    Obstacle::segment(
        ObstacleSource::Map(id),
        Vec2::new(a.0, a.1),
        Vec2::new(b.0, b.1),
        half_width,
    )
    .unwrap()
}
