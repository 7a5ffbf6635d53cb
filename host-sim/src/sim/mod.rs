//! The simulation: the world, one real firmware per robot, the radio between them, the
//! scenario's formation sequence, faults and metrics. Every robot runs `firmware_core`'s
//! Controller through `hal_mock`'s world ports: the simulator never shortcuts the firmware.
//!
//! One physics step moves every body by its last drive command (within its physical limits) and
//! feeds each odometer its noisy share; every `control_every` physics steps the world renders
//! each robot's camera frame and laser scan, every robot's firmware steps (in parallel: robots
//! share nothing during a step), and the radio carries the frames they sent. Randomness comes
//! from one seeded stream per robot and purpose, so a run is the same bytes whatever the number
//! of threads.

pub mod diagnosis;
pub mod firmware;
pub mod metrics;
pub mod recording;
pub mod robot;

use anyhow::Context;
use firmware_core::formation::{Factor, Formation};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::time::Instant;
use protocol::{Alpha, RobotId, Role, Shape, Validity};
use rayon::prelude::*;

use crate::scenario::{
    FaultKind, LocalizationSpec, Mode, ObstacleSpec, Placer, RoleSpec, Scenario, Trigger,
};
use crate::world::World;
use crate::world::body::Body;
use crate::world::geometry::{Obstacle, P2};
use crate::world::noise::Noise;
use crate::world::radio::{RadioSpec, Receiver};
use crate::world::sensors::{CameraSpec, measure_odometry};
use firmware_core::localization::ParticleCount;
use metrics::{Metrics, Sample};
use robot::{RobotSetup, Senses, SimRobot, TeamSetup, controller_config};

/// The operator factor k = 1 + α e^(-q) of Definition 2, from the wire's quantised α and q, as
/// the robots themselves compute it.
pub fn factor(alpha: f64, q: f64) -> f64 {
    let a = Alpha::from_alpha(alpha as f32).unwrap_or(Alpha::ZERO);
    let q = Validity::from_code((q * 256.0).floor().clamp(0.0, 255.0) as u8);
    Factor::from_wire(a, q).value() as f64
}

/// Bumper segments round a body: a touch reads as the bearing of the middle of the segment
/// pressed (a Pioneer's two bumper rings have ten; eight cover the whole round).
pub(crate) const BUMPER_SEGMENTS: f64 = 8.0;

/// What a body's bumpers report for a touch in world direction `toward` (unit), heading `theta`.
fn bumper_reading(toward: P2, theta: f64) -> firmware_core::sensors::Contact {
    let bearing = crate::world::geometry::wrap(toward.y.atan2(toward.x) - theta);
    let segment = std::f64::consts::TAU / BUMPER_SEGMENTS;
    firmware_core::sensors::Contact {
        bearing_rad: ((bearing / segment).round() * segment) as f32,
    }
}

/// A pending or running step of the formation sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Robots approach on their own; no formation yet.
    Approach,
    /// Step `k` of the sequence is in force (or was commanded).
    Step(usize),
}

/// A whole run.
pub struct Simulation {
    /// The scenario.
    pub scenario: Scenario,
    /// Ground truth.
    pub world: World,
    /// The robots, by world index.
    pub robots: Vec<SimRobot>,
    receivers: Vec<Receiver>,
    teams: Vec<usize>,
    radio: RadioSpec,
    loss_until: Option<(f64, RadioSpec)>,
    physics_step: u64,
    control_every: u64,
    phase: Phase,
    converged_since: Option<f64>,
    /// What was measured.
    pub metrics: Metrics,
    faults_done: Vec<bool>,
    waypoints: Vec<Vec2>,
    goals: Vec<Option<P2>>,
    /// Record trajectories and per-step series (off for benchmarks).
    pub record: bool,
    /// What replays need, while `record` is on.
    pub recording: recording::Recording,
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("scenario", &self.scenario.name)
            .field("robots", &self.robots.len())
            .finish()
    }
}

fn obstacles_of(s: &Scenario) -> Vec<Obstacle> {
    s.obstacles
        .iter()
        .map(|o| match *o {
            ObstacleSpec::Circle { x, y, r } => Obstacle::Circle {
                centre: P2::new(x, y),
                radius: r,
            },
            ObstacleSpec::Wall { from, to } => Obstacle::Wall {
                a: P2::new(from[0], from[1]),
                b: P2::new(to[0], to[1]),
            },
        })
        .collect()
}

fn firmware_obstacles(obstacles: &[Obstacle]) -> Vec<firmware_core::avoidance::Obstacle> {
    use firmware_core::avoidance::{Obstacle as FwObstacle, ObstacleSource};
    obstacles
        .iter()
        .enumerate()
        .filter_map(|(k, o)| {
            let src = ObstacleSource::Map(k as u16);
            match *o {
                Obstacle::Circle { centre, radius } => FwObstacle::circle(
                    src,
                    Vec2::new(centre.x as f32, centre.y as f32),
                    radius as f32,
                )
                .ok(),
                Obstacle::Wall { a, b } => FwObstacle::segment(
                    src,
                    Vec2::new(a.x as f32, a.y as f32),
                    Vec2::new(b.x as f32, b.y as f32),
                    0.01,
                )
                .ok(),
            }
        })
        .collect()
}

fn draw(noise: &mut Noise, r: crate::scenario::Range) -> f64 {
    let (lo, hi) = r.bounds();
    if hi > lo { noise.range(lo, hi) } else { lo }
}

impl Simulation {
    /// Builds the world and every robot's firmware for `scenario` with `seed`.
    ///
    /// # Errors
    /// A robot cannot be placed in its region, or the firmware refuses its configuration.
    pub fn new(scenario: Scenario, seed: u64) -> anyhow::Result<Self> {
        let obstacles = obstacles_of(&scenario);
        let landmarks: Vec<(u8, P2)> = scenario
            .landmarks
            .iter()
            .map(|l| (l.id, P2::new(l.x, l.y)))
            .collect();
        let map_of = |team: usize| -> Vec<(u8, P2)> {
            scenario
                .landmarks
                .iter()
                .filter(|l| l.team.is_none_or(|t| t == team))
                .map(|l| (l.id, P2::new(l.x, l.y)))
                .collect()
        };
        let mut place_noise = Noise::new(seed, usize::MAX >> 8, 7);
        let mut bodies: Vec<Body> = Vec::new();
        let mut setups: Vec<RobotSetup> = Vec::new();
        let mut goals: Vec<Option<P2>> = Vec::new();
        let mut next_id: std::collections::HashMap<usize, usize> = std::collections::HashMap::new();
        let largest_radius = scenario
            .robots
            .iter()
            .map(|r| r.body.spec(&r.body_overrides).radius)
            .fold(0.0, f64::max);
        let mut placer = Placer::new(&obstacles, largest_radius, seed);
        for (entry, spec) in scenario.robots.iter().enumerate() {
            for k in 0..spec.count {
                let index = setups.len();
                let body_spec = spec.body.spec(&spec.body_overrides);
                let name = if spec.count > 1 {
                    format!("{}{}", spec.name, k + 1)
                } else {
                    spec.name.clone()
                };
                let placed = placer
                    .place(entry, spec, k, &name, body_spec.radius, &mut place_noise)
                    .map_err(|e| scenario.error(e))?;
                let (position, theta) = (placed.position, placed.theta);
                goals.push(placed.goal);
                bodies.push(Body::new(body_spec, position, theta));
                let team = spec.team;
                let id_in_team = *next_id.entry(team).and_modify(|n| *n += 1).or_insert(0);
                setups.push(RobotSetup {
                    name,
                    index,
                    team,
                    id: RobotId(id_in_team.min(254) as u8),
                    role: spec.role,
                    body: body_spec,
                    alpha: draw(&mut place_noise, spec.alpha),
                    fixed_q: spec.fixed_q.map(|q| draw(&mut place_noise, q)),
                    start: Pose::new(position.x as f32, position.y as f32, theta as f32),
                    start_sigma_m: spec.start_sigma_m,
                    particles: spec.particles,
                    localization: spec.localization,
                    odometry: spec.odometry,
                    camera: spec.camera.unwrap_or(match spec.role {
                        RoleSpec::Independent => CameraSpec {
                            landmark_range: 8.0,
                            ..CameraSpec::default()
                        },
                        RoleSpec::Dependent => CameraSpec::default(),
                    }),
                    laser: spec.laser,
                    approach: spec.approach.iter().map(|p| P2::new(p.x, p.y)).collect(),
                    route_speed: spec.route_speed,
                });
            }
        }
        let world = World::new(bodies, obstacles.clone(), landmarks.clone());
        let (mut lo, mut hi) = (
            P2::new(f64::INFINITY, f64::INFINITY),
            P2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        for p in world
            .bodies
            .iter()
            .map(|b| b.position)
            .chain(landmarks.iter().map(|l| l.1))
            .chain(scenario.waypoints.iter().map(|w| P2::new(w.x, w.y)))
        {
            lo = P2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = P2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        let margin = 5.0;
        let bounds = (
            P2::new(lo.x - margin, lo.y - margin),
            P2::new(hi.x + margin, hi.y + margin),
        );
        let passage = scenario
            .formations
            .iter()
            .find(|f| f.trigger == Trigger::NarrowPassage)
            .map(|f| firmware_core::controller::PassagePolicy {
                shape: f.shape,
                scale_m: f.scale as f32,
                ..firmware_core::controller::PassagePolicy::DEFAULT
            });
        let fw_obstacles = firmware_obstacles(&obstacles);
        let mut robots = Vec::with_capacity(setups.len());
        let teams: Vec<usize> = setups.iter().map(|s| s.team).collect();
        for setup in &setups {
            let members = teams.iter().filter(|&&t| t == setup.team).count();
            let team = TeamSetup {
                members,
                epsilon: scenario.protocol.epsilon,
                slot_s: scenario.protocol.slot_s,
                silence_slots: scenario.protocol.silence_slots,
                control_s: 1.0 / scenario.control_hz,
                landmarks: map_of(setup.team),
                obstacles: fw_obstacles.clone(),
                bounds,
                passage,
                seed,
            };
            let config = controller_config(setup, &team);
            let firmware = ParticleCount::new(setup.particles)
                .map_err(anyhow::Error::from)
                .and_then(|n| firmware::build(n, config))
                .with_context(|| format!("robot {}", setup.name))?;
            // Every robot carries markers, a dependent one as an independent one: a robot sees
            // every teammate in view, and its firmware chooses which it localizes on (`Sees`).
            let markers_of = setups
                .iter()
                .map(|o| (o.team == setup.team && o.index != setup.index).then_some(o.id))
                .collect();
            let tracker = match setup.localization {
                LocalizationSpec::Tracker { noise_m, bias } => Some((noise_m, bias)),
                LocalizationSpec::Filter => None,
            };
            robots.push(SimRobot {
                name: setup.name.clone(),
                index: setup.index,
                team: setup.team,
                role: if setup.role == RoleSpec::Independent {
                    Role::Independent
                } else {
                    Role::Dependent
                },
                id: setup.id,
                alpha: setup.alpha,
                firmware,
                senses: Senses {
                    odometry: setup.odometry,
                    camera: setup.camera,
                    laser: setup.laser,
                    tracker,
                    markers_of,
                },
                approach: setup.approach.clone(),
                route_speed: setup.route_speed,
                last: None,
                was_lost: false,
                noise: [
                    Noise::new(seed, setup.index, 0),
                    Noise::new(seed, setup.index, 1),
                    Noise::new(seed, setup.index, 2),
                    Noise::new(seed, setup.index, 4),
                ],
                recorded_scan: None,
            });
        }
        let receivers = (0..robots.len()).map(|i| Receiver::new(seed, i)).collect();
        let per = (1.0 / (scenario.control_hz * scenario.dt_s))
            .round()
            .max(1.0) as u64;
        let waypoints = scenario
            .waypoints
            .iter()
            .map(|w| Vec2::new(w.x as f32, w.y as f32))
            .collect();
        let faults_done = vec![false; scenario.faults.len()];
        // The first formation starts when its trigger fires (at once, by default).
        let phase = Phase::Approach;
        Ok(Self {
            radio: scenario.radio,
            scenario,
            world,
            robots,
            receivers,
            teams,
            loss_until: None,
            physics_step: 0,
            control_every: per,
            phase,
            converged_since: None,
            metrics: Metrics::default(),
            faults_done,
            waypoints,
            goals,
            record: true,
            recording: recording::Recording::default(),
        })
    }

    /// Simulated time, seconds.
    pub fn time(&self) -> f64 {
        self.physics_step as f64 * self.scenario.dt_s
    }

    fn now(&self) -> Instant {
        Instant::from_micros((self.time() * 1e6).round() as i64)
    }

    /// Steps until the duration is over or a stop condition holds; `progress` is told the
    /// fraction done now and then.
    pub fn run(&mut self, progress: impl FnMut(f64)) {
        self.run_until(progress, |_| false);
    }

    /// As [`Simulation::run`], and stops as well after the first step at which `done` holds.
    pub fn run_until(
        &mut self,
        mut progress: impl FnMut(f64),
        mut done: impl FnMut(&Self) -> bool,
    ) {
        let total = (self.scenario.duration_s / self.scenario.dt_s).round() as u64;
        let mut last_report = 0;
        while self.physics_step < total {
            if self.step() || done(self) {
                break;
            }
            if self.physics_step - last_report > total / 200 {
                last_report = self.physics_step;
                progress(self.physics_step as f64 / total as f64);
            }
        }
        progress(1.0);
        self.metrics.duration_s = self.time();
        self.metrics.collisions = self.world.collisions;
    }

    /// One physics step (and a control step when due). Returns whether a stop condition holds.
    pub fn step(&mut self) -> bool {
        let dt = self.scenario.dt_s;
        let actuations: Vec<_> = self.robots.iter().map(SimRobot::actuation).collect();
        let increments = self.world.step(&actuations, dt);
        for &(a, b) in &self.world.new_contacts {
            let other = if b >= crate::world::OBSTACLE {
                format!("obstacle {}", b - crate::world::OBSTACLE)
            } else {
                self.robots[b].name.clone()
            };
            let t = self.time();
            self.metrics
                .event(t, &self.robots[a].name, &format!("collision with {other}"));
            let (ca, cb) = (self.class_of(a), self.class_of(b));
            self.metrics.collision(ca, cb);
        }
        for (robot, inc) in self.robots.iter_mut().zip(&increments) {
            if !self.world.bodies[robot.index].alive {
                continue;
            }
            if let Some(toward) = self.world.pressed.get(robot.index).copied().flatten() {
                let b = &self.world.bodies[robot.index];
                let contact = bumper_reading(toward, b.theta);
                robot.firmware.ports().drive.contact = Some(contact);
            }
            let measured = measure_odometry(&robot.senses.odometry, *inc, &mut robot.noise[0]);
            robot.firmware.ports().odometer.accumulate(measured);
        }
        self.physics_step += 1;
        if !self.physics_step.is_multiple_of(self.control_every) {
            return false;
        }
        self.control_step()
    }

    fn control_step(&mut self) -> bool {
        let t = self.time();
        let now = self.now();
        self.apply_faults(t);
        let control_index = self.physics_step / self.control_every;
        // Cameras at 10 Hz, lasers at 5 Hz (or every step when the control rate is lower).
        let camera_every = ((self.scenario.control_hz / 10.0).round() as u64).max(1);
        let laser_every = ((self.scenario.control_hz / 5.0).round() as u64).max(1);
        let world = &self.world;
        let record = self.record;
        self.robots.par_iter_mut().for_each(|robot| {
            let i = robot.index;
            if !world.bodies[i].alive {
                return;
            }
            if control_index.is_multiple_of(camera_every) {
                let markers = |j: usize| robot.senses.markers_of.get(j).copied().flatten();
                let frame =
                    world.camera_frame(i, &robot.senses.camera, &markers, &mut robot.noise[1]);
                robot.firmware.ports().camera.frame = Some(frame);
            }
            if let (0, Some(laser)) = (control_index % laser_every, robot.senses.laser) {
                let scan = world.laser_scan(i, &laser, &mut robot.noise[2]);
                if record {
                    robot.recorded_scan = Some(scan.clone());
                }
                robot.firmware.ports().range.scan = Some(scan);
            }
            let tracker = robot.senses.tracker.map(|(sigma, bias)| {
                let b = &world.bodies[i];
                let p = b.position.scale(1.0 + bias);
                let noise = &mut robot.noise[3];
                Pose::new(
                    (p.x + noise.gauss(sigma)) as f32,
                    (p.y + noise.gauss(sigma)) as f32,
                    b.theta as f32,
                )
            });
            robot.poll(now, tracker);
        });
        // The radio.
        let mut sent = Vec::new();
        for robot in &mut self.robots {
            for frame in robot.take_sent() {
                sent.push((robot.index, frame));
            }
        }
        if self.record {
            for robot in &mut self.robots {
                if let Some(scan) = robot.recorded_scan.take() {
                    self.recording.scan(robot.index, &scan);
                }
            }
            self.recording.sent(control_index, &sent);
        }
        let due = self
            .world
            .carry_frames(sent, &mut self.receivers, &self.teams, &self.radio);
        if self.record {
            let latency = self.radio.latency_steps as u64;
            self.recording.delivered(control_index, latency, &due);
        }
        for (j, frame) in due {
            self.robots[j].deliver(frame);
        }
        for robot in &mut self.robots {
            let Some(out) = robot.last.as_ref() else {
                continue;
            };
            let e = out.events;
            let (x, y) = (out.estimate.x, out.estimate.y);
            if self.record {
                self.recording.stuck(t, robot.index, e.stuck);
            }
            let (lost, found) = (e.lost && !robot.was_lost, !e.lost && robot.was_lost);
            robot.was_lost = e.lost;
            let freeze = match self.metrics.stuck(
                t,
                robot.index,
                &robot.name,
                (e.stuck, e.stalled),
                (x as f64, y as f64),
            ) {
                Some(true) => Some("frozen: the Controller gives up on its target"),
                Some(false) => Some("moving on after a freeze"),
                None => None,
            };
            if let Some(what) = freeze {
                self.metrics
                    .event(t, &robot.name, &format!("{what} (at {x:.1}, {y:.1})"));
            }
            for (happened, what) in [
                (e.switched, "formation switch took effect"),
                (e.passage_ahead, "saw a narrow passage ahead"),
                (e.passage_cleared, "last through the passage"),
                (
                    e.dead_end,
                    "dead end: no way ahead wide enough, the team stops",
                ),
                (lost, "lost: goes looking"),
                (found, "found itself again"),
                (e.stalled, "stalled: no progress, escaping"),
                (
                    e.unreachable && e.goal_blocked,
                    "target inside an obstacle: holds still until it moves",
                ),
                (
                    e.unreachable && !e.goal_blocked,
                    "target unreachable (escapes ran out): holds still until it moves",
                ),
                (e.repeated_contact, "touched the same body again"),
                (e.pinned, "pinned: stops pushing"),
                (e.blind, "blind (no laser, no radio): stops"),
            ] {
                if happened {
                    self.metrics
                        .event(t, &robot.name, &format!("{what} (at {x:.1}, {y:.1})"));
                }
            }
        }
        self.observe_gaps();
        self.operate(t, now);
        self.observe(t)
    }

    /// What body `i` is (or obstacle `OBSTACLE + k`), for the metrics by body pair.
    fn class_of(&self, i: usize) -> &'static str {
        match (self.world.bodies.get(i), self.robots.get(i)) {
            (Some(b), Some(r)) => metrics::body_class(b.spec.kind, r.senses.laser.is_some()),
            _ => metrics::OBSTACLE_CLASS,
        }
    }

    /// The gaps between bodies, and between bodies and obstacles, now.
    fn observe_gaps(&mut self) {
        let mut gaps = Vec::new();
        self.world
            .close_gaps(metrics::GAP_REACH_M, |i, j, gap| gaps.push((i, j, gap)));
        for (i, j, gap) in gaps {
            let (a, b) = (self.class_of(i), self.class_of(j));
            self.metrics.gap(a, b, gap);
        }
    }

    fn apply_faults(&mut self, t: f64) {
        if let Some((until, normal)) = self.loss_until
            && t >= until
        {
            self.radio = normal;
            self.loss_until = None;
        }
        for (k, fault) in self.scenario.faults.iter().enumerate() {
            if self.faults_done[k] || t < fault.at_s {
                continue;
            }
            self.faults_done[k] = true;
            let target = fault
                .robot
                .as_ref()
                .and_then(|name| self.robots.iter().position(|r| &r.name == name));
            match (fault.kind, target) {
                (FaultKind::Die, Some(i)) => {
                    self.world.bodies[i].alive = false;
                    self.metrics.event(t, &self.robots[i].name, "died");
                }
                (FaultKind::CameraDark, Some(i)) => {
                    self.robots[i].firmware.ports().camera.failed = true;
                    self.metrics
                        .event(t, &self.robots[i].name, "camera went dark");
                }
                (FaultKind::Kidnap { x, y }, Some(i)) => {
                    self.world.bodies[i].position = P2::new(x, y);
                    self.world.reindex();
                    self.metrics.event(t, &self.robots[i].name, "kidnapped");
                }
                (FaultKind::LossBurst { loss, duration_s }, _) => {
                    self.loss_until = Some((t + duration_s, self.radio));
                    self.radio.loss = loss;
                    self.metrics.event(t, "team", "loss burst");
                }
                _ => {}
            }
        }
    }

    fn alive(&self, i: usize) -> bool {
        self.world.bodies[i].alive
    }

    /// The robot that issues the team's formation commands: the lowest-id live independent
    /// robot (the firmware's mission leader), else the lowest-id live robot.
    fn leader(&self) -> Option<usize> {
        self.leader_of(0)
    }

    /// The mission leader of `team`.
    fn leader_of(&self, team: usize) -> Option<usize> {
        let live = |r: &&SimRobot| self.alive(r.index) && r.team == team;
        self.robots
            .iter()
            .filter(live)
            .filter(|r| r.role == Role::Independent)
            .min_by_key(|r| r.id)
            .or_else(|| self.robots.iter().filter(live).min_by_key(|r| r.id))
            .map(|r| r.index)
    }

    /// The operator's part: approach waypoints, and the formation sequence's triggers.
    fn operate(&mut self, t: f64, now: Instant) {
        let mut assembled = true;
        for i in 0..self.robots.len() {
            let p = self.world.bodies[i].position;
            let robot = &mut self.robots[i];
            if let Some(&wp) = robot.approach.first() {
                assembled = false;
                if p.dist(wp) < 0.3 {
                    robot.approach.remove(0);
                }
                match robot.approach.first() {
                    Some(&next) => robot
                        .firmware
                        .set_goal(Vec2::new(next.x as f32, next.y as f32)),
                    None => robot.firmware.clear_goal(),
                }
            }
        }
        if self.scenario.mode == Mode::Goals {
            if self.physics_step == self.control_every {
                for (robot, goal) in self.robots.iter_mut().zip(&self.goals) {
                    if let Some(g) = *goal {
                        robot.firmware.set_goal(Vec2::new(g.x as f32, g.y as f32));
                    }
                }
            }
            return;
        }
        let next = match self.phase {
            Phase::Approach => 0,
            Phase::Step(k) => k + 1,
        };
        let Some(step) = self.scenario.formations.get(next).cloned() else {
            return;
        };
        let fire = match step.trigger {
            Trigger::AtS(at) => t >= at,
            Trigger::Converged => self.converged_since.is_some_and(|since| t - since >= 2.0),
            Trigger::Assembled => assembled,
            // The firmware's mission behaviour switches by itself: follow it.
            Trigger::NarrowPassage | Trigger::PassageCleared => {
                let leader = self.leader();
                let in_force = leader.and_then(|l| {
                    self.robots[l]
                        .firmware
                        .protocol()
                        .formation()
                        .map(|(f, _)| f.shape())
                });
                let fired = match step.trigger {
                    Trigger::NarrowPassage => in_force == Some(step.shape),
                    _ => in_force.is_some_and(|s| s != self.scenario.formations[next - 1].shape),
                };
                if fired {
                    self.phase = Phase::Step(next);
                    self.converged_since = None;
                    self.metrics.formation(t, step.shape);
                }
                return;
            }
        };
        if !fire {
            return;
        }
        let heading = step.heading_deg.to_radians() as f32;
        let eps = self.scenario.protocol.epsilon as f32;
        let shape = step.shape;
        let members_of = |team: usize| self.teams.iter().filter(|&&t| t == team).count();
        let team_count = self.teams.iter().copied().max().map_or(0, |m| m + 1);
        let formation_for = |members: usize| {
            if shape == Shape::Custom {
                let offsets: Vec<Vec2> = step
                    .offsets
                    .iter()
                    .map(|o| Vec2::new(o[0] as f32, o[1] as f32))
                    .collect();
                Formation::custom(&offsets)
            } else {
                Formation::new(shape, members, step.scale as f32)
            }
        };
        // Scenario validation makes sure every team can take every formation of the sequence;
        // should the firmware still refuse, the refusal is an event of the run, not a silence.
        let mut refused = Vec::new();
        if next == 0 {
            // Every robot starts in the first formation at boot, custom offsets included.
            let formations: Vec<_> = (0..team_count)
                .map(|t| formation_for(members_of(t)))
                .collect();
            // The roles by radio id of each team, as its configuration gives them to every
            // robot at boot (robots that claim an id later are not in it); none for places by id.
            let mut team_roles = vec![Vec::new(); team_count];
            let spread = self.scenario.protocol.places == crate::scenario::Places::Spread;
            for r in self
                .robots
                .iter()
                .filter(|r| spread && r.id != RobotId::UNASSIGNED)
            {
                let roles = &mut team_roles[r.team];
                if roles.len() <= r.id.index() {
                    roles.resize(r.id.index() + 1, Role::Independent);
                }
                roles[r.id.index()] = r.role;
            }
            for robot in &mut self.robots {
                robot.firmware.set_team_roles(&team_roles[robot.team]);
                let alive = self.world.bodies[robot.index].alive;
                let speed = robot.route_speed as f32;
                let waypoints = &self.waypoints;
                let started = match &formations[robot.team] {
                    Ok(f) if alive => {
                        let started = robot.firmware.start_in(f, heading, eps);
                        if started.is_ok() && !waypoints.is_empty() {
                            robot.firmware.start_route(waypoints, speed)
                        } else {
                            started
                        }
                    }
                    .map_err(|e| e.to_string()),
                    Ok(_) => Ok(()),
                    Err(e) => Err(e.to_string()),
                };
                if let Err(e) = started {
                    refused.push((robot.name.clone(), e));
                }
            }
        } else {
            for team in 0..team_count {
                let Some(l) = self.leader_of(team) else {
                    continue;
                };
                let commanded = formation_for(members_of(team))
                    .map_err(|e| e.to_string())
                    .and_then(|f| {
                        self.robots[l]
                            .firmware
                            .command_formation(now, &f, heading, eps)
                            .map_err(|e| e.to_string())
                    });
                if let Err(e) = commanded {
                    refused.push((self.robots[l].name.clone(), e));
                }
            }
        }
        for (who, e) in refused {
            self.metrics
                .event(t, &who, &format!("the firmware refused {shape:?}: {e}"));
        }
        self.phase = Phase::Step(next);
        self.converged_since = None;
        self.metrics.formation(t, step.shape);
    }

    /// Measures the step; returns whether a stop condition holds.
    /// Whether the formation step in force by the schedule is also in force on the leader (a
    /// commanded switch takes effect some periods later).
    fn step_in_force(&self) -> bool {
        let Phase::Step(k) = self.phase else {
            return false;
        };
        let Some(step) = self.scenario.formations.get(k) else {
            return false;
        };
        let in_force = self.leader().and_then(|l| {
            self.robots[l]
                .firmware
                .protocol()
                .formation()
                .map(|(f, _)| (f.shape(), f.scale()))
        });
        in_force.is_some_and(|(shape, scale)| {
            shape == step.shape
                && (shape == Shape::Custom || (scale as f64 - step.scale).abs() < 1e-3)
        })
    }

    fn observe(&mut self, t: f64) -> bool {
        let sample = Sample::take(self, t);
        let threshold = self.scenario.stop.converged_m;
        let converged = self.step_in_force() && sample.error_bar.is_some_and(|e| e <= threshold);
        if converged {
            self.converged_since.get_or_insert(t);
        } else {
            self.converged_since = None;
        }
        let last_step = self.scenario.formations.len().saturating_sub(1);
        let at_goal = sample.at_goal;
        let record = self.record;
        let rows = self.metrics.trajectories.len();
        self.metrics.push(sample, record);
        if self.metrics.trajectories.len() > rows {
            let mut recording = std::mem::take(&mut self.recording);
            recording.capture(self, t);
            self.recording = recording;
        }
        let stop = &self.scenario.stop;
        (stop.on_converged
            && self.phase == Phase::Step(last_step)
            && self.converged_since.is_some_and(|s| t - s >= 2.0))
            || (stop.on_goal && at_goal)
    }

    /// The robots' team indices.
    pub fn teams(&self) -> &[usize] {
        &self.teams
    }

    /// The formation's waypoints.
    pub fn waypoints(&self) -> &[Vec2] {
        &self.waypoints
    }

    /// Each robot's goal in `mode = "goals"`, by world index.
    pub fn goals(&self) -> &[Option<P2>] {
        &self.goals
    }
}
