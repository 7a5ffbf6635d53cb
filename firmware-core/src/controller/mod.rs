//! The Controller: one robot's firmware, sans-IO. `step(now, &inputs) -> outputs`, and when to be
//! called next (smoltcp's `poll`/`poll_at`).
//!
//! One step, in order:
//!
//! 1. **Predict** the particle filter from the step's odometry (eq. 2).
//! 2. **Receive**: every radio payload is split into frames at the COBS delimiters, verified by
//!    the [`protocol::Link`] (CRC, MAC, replay window) and dispatched: pose broadcasts become the
//!    sender's [`TeammateBelief`] (eq. 4) and go to the formation protocol, heartbeats make the
//!    sender a moving obstacle, team events drive the corridor behaviour ([`mission`]).
//! 3. **Update** the filter on each sighting this robot uses (eq. 3, eq. 4), resample if the
//!    effective sample size is low, and read the estimate and the validity q (Definition 1).
//! 4. **Formation**: the [`Protocol`] says whose slot it is, whether to hold still, where to go
//!    (eq. 10 through the operator of Definition 2) and what to send.
//! 5. **Avoid**: the map's obstacles, the range scan's and the teammates' (from heartbeats) feed
//!    the limit-cycle [`Avoider`] (Section 2.3), which turns the target into a velocity.
//! 6. **Command** the body within its limits ([`BodyController`]), and **encode** the messages.
//!    A dependent legged robot faces its nearest independent teammate while it walks (its body
//!    steps along the velocity whichever way it faces), so that the markers it localizes on stay
//!    in its camera's view.
//!
//! Nothing here reads a clock, a device or a random source: the caller passes time and readings
//! in, and the core's PRNG is seeded from the configuration.

pub mod config;
pub mod mission;

use crate::avoidance::perception::{BeamMask, extract_obstacles_masked};
use crate::avoidance::{Avoider, Obstacle, Obstacles, Steer};
use crate::config::{MAX_FRAMES_PER_STEP, MAX_ROBOTS};
use crate::fastmath;
use crate::formation::{Formation, Observation, Protocol, Route};
use crate::geometry::{Pose, Vec2};
use crate::inplace::init_fields;
use crate::localization::{ParticleFilter, TeammateBelief, quantize_covariance};
use crate::motion::{BodyCommand, BodyController, Demand};
use crate::rng::Rng;
use crate::sensors::{MarkerKind, OdometryDelta, RangeScan, Sighting};
use crate::time::{Duration, Instant};
use core::mem::MaybeUninit;
use protocol::{
    FrameAccumulator, Heartbeat, Link, MAX_FRAME_LEN, Message, PoseUncertainty, RADIO_PAYLOAD_LEN,
    RobotId, Role, RxStats, Shape,
};

pub use config::{BodySpec, ConfigError, ControllerConfig, Localization, PassagePolicy, Sees};
use mission::Mission;

/// Frames one step may send: the protocol's and the mission's.
pub const MAX_TX_PER_STEP: usize = crate::formation::MAX_SEND + 2;

/// At most this many frames per slot: a robot that reboots starts its sequence numbers at
/// `slot × SEQ_PER_SLOT` of the slot it first sends in, above any it used before.
pub const SEQ_PER_SLOT: u32 = 32;

/// How far beyond its safety circle a formation target is kept from a static obstacle, metres.
const STATIC_COMFORT_M: f32 = 0.2;

/// How fast a teammate may stray from its last heartbeat's velocity, m/s, and how much its disc
/// may grow from that, metres (see `build_obstacles`).
const TEAMMATE_STRAY_M_S: f32 = 0.2;
const TEAMMATE_STRAY_MAX_M: f32 = 0.3;

/// How far ahead of its heading a lost robot aims its turn, radians (it turns at its limit).
const LOOK_ROUND_RAD: f32 = 1.0;

/// One radio payload: up to 32 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RadioPayload {
    len: u8,
    bytes: [u8; RADIO_PAYLOAD_LEN],
}

impl RadioPayload {
    /// An empty payload.
    pub const EMPTY: Self = Self {
        len: 0,
        bytes: [0; RADIO_PAYLOAD_LEN],
    };

    /// A payload holding `bytes`, or `None` if they do not fit 32 bytes.
    pub fn new(bytes: &[u8]) -> Option<Self> {
        let mut p = Self::EMPTY;
        p.bytes.get_mut(..bytes.len())?.copy_from_slice(bytes);
        p.len = bytes.len() as u8;
        Some(p)
    }

    /// The bytes.
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes.get(..self.len as usize).unwrap_or(&[])
    }
}

/// What the devices delivered since the previous step. `None` means "no reading": the device
/// failed or had nothing new; the Controller carries on without it.
#[derive(Debug, Clone, Copy, Default)]
pub struct Inputs<'a> {
    /// Motion since the previous step.
    pub odometry: Option<OdometryDelta>,
    /// A new camera frame's sightings (possibly none seen).
    pub sightings: Option<&'a [Sighting]>,
    /// A new range scan.
    pub scan: Option<&'a RangeScan>,
    /// Radio payloads received.
    pub frames: &'a [RadioPayload],
    /// With [`Localization::External`]: the tracker's pose.
    pub external_pose: Option<Pose>,
}

/// What happened in a step that the application may want to know.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepEvents {
    /// A formation switch took effect.
    pub switched: bool,
    /// This robot saw a narrow passage ahead and told the team.
    pub passage_ahead: bool,
    /// This robot was the last through the passage and told the team.
    pub passage_cleared: bool,
    /// The avoider cannot make progress toward the target.
    pub stuck: bool,
    /// An obstacle's limit cycle governs the motion (Section 2.3).
    pub avoiding: bool,
    /// The filter's validity q has fallen below [`ControllerConfig::lost_validity`]: the robot
    /// stops, turns in place to look for landmarks and teammates, and broadcasts no pose, until
    /// q is back above [`ControllerConfig::found_validity`].
    pub lost: bool,
}

/// What the step asks of the devices.
#[derive(Debug, Clone)]
pub struct Outputs {
    /// The body command, within the body's limits.
    pub command: BodyCommand,
    /// Frames to transmit, in order.
    pub transmit: heapless::Vec<RadioPayload, MAX_TX_PER_STEP>,
    /// This robot's own slot: it holds still.
    pub hold_still: bool,
    /// The physical target it drives to, if it has one.
    pub target: Option<Pose>,
    /// Its pose estimate.
    pub estimate: Pose,
    /// Its landmark-recognition validity q.
    pub validity: f32,
    /// Its id on the radio (changes once a dependent robot's claim succeeds).
    pub id: RobotId,
    /// Events of this step.
    pub events: StepEvents,
    /// Call `step` again at the latest at this time.
    pub next_step_at: Instant,
}

/// The Controller's own counters; the link's receive counters are in [`Controller::rx_stats`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ControllerStats {
    /// Steps taken.
    pub steps: u32,
    /// Steps without odometry.
    pub odometry_missing: u32,
    /// Odometry readings the filter refused (non-finite or implausible).
    pub odometry_refused: u32,
    /// Sightings used by the filter.
    pub sightings_used: u32,
    /// Sightings refused (unknown teammate, out of range, misread).
    pub sightings_refused: u32,
    /// Frames sent.
    pub frames_sent: u32,
    /// Messages that could not be encoded (a value out of the wire's range).
    pub encode_errors: u32,
    /// Steps in which the avoider reported stuck.
    pub stuck_steps: u32,
}

#[derive(Debug, Clone, Copy)]
struct Teammate {
    belief: Option<TeammateBelief>,
    heartbeat: Option<(Heartbeat, Instant)>,
}

impl Teammate {
    const UNKNOWN: Self = Self {
        belief: None,
        heartbeat: None,
    };
}

/// What the robot does with itself when it is not in a formation.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Task {
    /// Follow the formation protocol.
    Formation,
    /// Drive to this goal (no formation).
    Goal(Vec2),
}

/// One robot's firmware, with `N` particles.
#[derive(Debug)]
pub struct Controller<const N: usize> {
    config: ControllerConfig,
    link: Link<MAX_ROBOTS>,
    protocol: Protocol,
    filter: ParticleFilter<N>,
    avoider: Avoider,
    body: BodyController,
    teammates: [Teammate; MAX_ROBOTS],
    scan_obstacles: Obstacles,
    obstacles: Obstacles,
    mission: Mission,
    task: Task,
    last_step: Option<Instant>,
    velocity: Vec2,
    external: Pose,
    holding: bool,
    lost: bool,
    route_speed: f32,
    /// The beams of the step's scan that are teammates (see `mask_teammates`).
    scan_mask: BeamMask,
    stats: ControllerStats,
}

impl<const N: usize> Controller<N> {
    /// A robot configured by `config`, validated as a whole.
    ///
    /// Built by value, for hosts: on a microcontroller build it in place with
    /// [`Controller::init_in`] (or [`crate::hal::Runner::init_in`]).
    ///
    /// # Errors
    /// [`ConfigError`] for the first part that does not validate.
    pub fn new(config: ControllerConfig) -> Result<Self, ConfigError> {
        crate::inplace::build(|slot| Self::init_in(slot, config))
    }

    /// [`Controller::new`] built in `slot`, typically a `static` (`static_cell`, or
    /// `cortex_m::singleton!` of a `MaybeUninit`): no copy of the Controller (10 KB with 128
    /// particles and 8 robots) is ever on the stack. Returns the Controller in the slot.
    ///
    /// # Errors
    /// [`ConfigError`] for the first part that does not validate; the slot is left
    /// uninitialised.
    #[inline(never)] // Its temporaries leave the stack before the caller goes on.
    pub fn init_in(
        slot: &mut MaybeUninit<Self>,
        config: ControllerConfig,
    ) -> Result<&mut Self, ConfigError> {
        config.validate()?;
        let limits = config.body.limits()?;
        let mut rng = Rng::new(config.seed);
        let nonce = rng.next_u32();
        let protocol_config = config.protocol.with_nonce(nonce);
        let start = match config.localization {
            Localization::Filter { start } => start,
            Localization::External => None,
        };
        let mut params = config.avoider;
        params.robot_radius = config.radius_m;
        Ok(init_fields!(slot; Self {
            protocol => |place| {
                Protocol::init_in(place, protocol_config).map_err(ConfigError::Protocol)?
            };
            filter => |place| {
                let filter =
                    ParticleFilter::<N>::init_in(place, config.filter, config.seed ^ 0x5eed_f11e)
                        .map_err(ConfigError::Filter)?;
                match config.localization {
                    Localization::Filter {
                        start: Some((pose, sxy, st)),
                    } => filter
                        .init_pose(pose, sxy, st)
                        .map_err(|_| ConfigError::Field("localization start"))?,
                    Localization::Filter { start: None } => filter.init_uniform(),
                    Localization::External => {}
                }
                filter
            };
            avoider => |place| {
                Avoider::init_in(place, params).map_err(|e| ConfigError::Avoider(e.field))?
            };
            link = Link::new(&config.key, protocol_config.id, 0);
            body = BodyController::new(limits)
                .with_gains(config.motion)
                .map_err(|e| ConfigError::Field(e.field))?;
            teammates = [Teammate::UNKNOWN; MAX_ROBOTS];
            scan_obstacles = Obstacles::new();
            obstacles = Obstacles::new();
            mission = Mission::new();
            task = Task::Formation;
            last_step = None;
            velocity = Vec2::zeros();
            external = start.map_or(Pose::default(), |(pose, _, _)| pose);
            holding = false;
            lost = false;
            route_speed = 0.0;
            scan_mask = BeamMask::NONE;
            stats = ControllerStats::default();
            config = config;
        }))
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// Counters of the Controller.
    pub fn stats(&self) -> &ControllerStats {
        &self.stats
    }

    /// Counters of received frames: accepted, corrupted, forged, replayed, malformed.
    pub fn rx_stats(&self) -> &RxStats {
        self.link.stats()
    }

    /// The formation protocol (for its counters and queries).
    pub fn protocol(&self) -> &Protocol {
        &self.protocol
    }

    /// The particle filter.
    pub fn filter(&self) -> &ParticleFilter<N> {
        &self.filter
    }

    /// The obstacles the last step avoided: the map's, the scan's and the teammates'.
    pub fn obstacles(&self) -> &Obstacles {
        &self.obstacles
    }

    /// The radio id this robot sends as.
    pub fn id(&self) -> RobotId {
        self.link.sender()
    }

    /// Starts the team in `shape` (every robot at boot, so no command needs to travel).
    ///
    /// # Errors
    /// The shape does not build for `members` robots, or ε is outside (0, 2).
    pub fn start_formation(
        &mut self,
        shape: Shape,
        members: usize,
        scale: f32,
        heading: f32,
        epsilon: f32,
    ) -> Result<(), ConfigError> {
        let formation =
            Formation::new(shape, members, scale).map_err(|_| ConfigError::Field("formation"))?;
        self.protocol
            .start_in(&formation, heading, epsilon)
            .map_err(|_| ConfigError::Field("formation"))?;
        self.task = Task::Formation;
        Ok(())
    }

    /// Switches the team to `formation` (this robot issues the command; the protocol repeats it
    /// until it takes effect).
    ///
    /// # Errors
    /// This robot has no id yet, or the formation cannot be sent.
    pub fn command_formation(
        &mut self,
        now: Instant,
        formation: &Formation,
        heading: f32,
        epsilon: f32,
    ) -> Result<(), ConfigError> {
        self.protocol
            .command(now, formation, heading, epsilon)
            .map(|_| ())
            .map_err(|_| ConfigError::Field("formation command"))
    }

    /// Travels along `waypoints` (the formation's centre path) at `speed` m/s. Only independent
    /// robots carry the route; dependent robots follow through the protocol.
    ///
    /// # Errors
    /// No, too many or non-finite waypoints.
    pub fn start_route(&mut self, waypoints: &[Vec2], speed: f32) -> Result<(), ConfigError> {
        let route = Route::new(waypoints).map_err(|_| ConfigError::Field("route"))?;
        self.mission.set_route(route.clone());
        self.route_speed = speed;
        if self.config.protocol.role == Role::Independent {
            self.protocol.start_route(route, speed);
        }
        Ok(())
    }

    /// Drives to `goal` on its own (no formation), avoiding obstacles and teammates.
    pub fn set_goal(&mut self, goal: Vec2) {
        self.task = Task::Goal(goal);
    }

    /// Back to the formation protocol after [`Controller::set_goal`].
    pub fn clear_goal(&mut self) {
        self.task = Task::Formation;
    }

    /// One control step.
    pub fn step(&mut self, now: Instant, inputs: &Inputs<'_>) -> Outputs {
        self.stats.steps = self.stats.steps.saturating_add(1);
        let dt = self
            .last_step
            .map_or(self.config.control_period, |t| now - t)
            .clamp(Duration::ZERO, Duration::from_secs(1));
        self.last_step = Some(now);

        self.predict(inputs, dt);
        let mut inbox: heapless::Vec<(RobotId, Message), MAX_FRAMES_PER_STEP> =
            heapless::Vec::new();
        self.receive(now, inputs.frames, &mut inbox);
        let (estimate, validity, uncertainty) = self.localize(now, inputs);

        let observation = Observation {
            estimate,
            validity,
            velocity: self.velocity,
            uncertainty,
        };
        let mut mission_out = mission::MissionOutput::default();
        let live = self.live_teammates();
        let scan = match inputs.scan {
            Some(scan) => {
                self.mask_teammates(scan, estimate, &live);
                self.scan_obstacles.clear();
                let _ = extract_obstacles_masked(
                    scan,
                    &self.scan_mask,
                    estimate,
                    &self.config.extract,
                    &mut self.scan_obstacles,
                );
                Some((scan, &self.scan_mask))
            }
            None => None,
        };
        if self.config.protocol.role == Role::Independent && self.route_speed > 0.0 {
            // The mean of the team's centre estimates moves only by the route steps, which the
            // independent robots alone take (updates toward each broadcaster cancel over a
            // period): each carries members / independents of the route speed, so the team
            // travels at the route speed.
            let independents = 1 + live.iter().filter(|t| t.2 == Role::Independent).count();
            let members = 1 + live.len();
            let share = (members as f32 / independents as f32).min(4.0);
            self.protocol.set_route_speed(self.route_speed * share);
        }
        self.mission.step(
            now,
            estimate,
            &inbox,
            scan,
            &self.config,
            &mut self.protocol,
            &live,
            &mut mission_out,
        );
        let out = self.protocol.step(now, &observation, &inbox);
        if out.id != self.link.sender() {
            self.link.set_sender(out.id);
        }
        // A robot that rebooted must not reuse sequence numbers its teammates have seen.
        self.link.raise_seq(out.slot.0.saturating_mul(SEQ_PER_SLOT));

        let (target, hold_still) = match self.task {
            Task::Formation => (out.target, out.hold_still),
            Task::Goal(g) => (Some(Pose::new(g.x, g.y, estimate.theta)), false),
        };
        let mut events = StepEvents {
            switched: out.switched,
            passage_ahead: mission_out.passage_ahead,
            passage_cleared: mission_out.passage_cleared,
            stuck: false,
            avoiding: false,
            lost: false,
        };
        events.lost = self.update_lost(validity);
        let demand = if events.lost {
            // Lost: stop and look round (turning in place brings landmarks and teammates into
            // the camera's view, so the filter can find itself again), and say nothing of where
            // it is: a wrong pose broadcast would pull the whole team after it.
            self.holding = true;
            Demand::Pose(Pose::new(
                estimate.x,
                estimate.y,
                estimate.theta + LOOK_ROUND_RAD,
            ))
        } else {
            let look = self.look_heading(estimate, &live);
            self.demand(
                now,
                estimate,
                target,
                hold_still,
                out.owner,
                look,
                &mut events,
            )
        };
        let command = self.body.command(estimate, demand, dt);

        let mut transmit = heapless::Vec::new();
        let lost = events.lost;
        let said = out
            .send
            .iter()
            .filter(|m| !(lost && matches!(m, Message::Pose(_))));
        for message in said.chain(mission_out.send.iter()) {
            let mut wire = [0u8; MAX_FRAME_LEN];
            match self.link.encode(message, &mut wire) {
                Ok(frame) => {
                    if let Some(p) = RadioPayload::new(frame)
                        && transmit.push(p).is_ok()
                    {
                        self.stats.frames_sent = self.stats.frames_sent.saturating_add(1);
                    }
                }
                Err(_) => self.stats.encode_errors = self.stats.encode_errors.saturating_add(1),
            }
        }
        let next = now + self.config.control_period;
        Outputs {
            command,
            transmit,
            hold_still,
            target,
            estimate,
            validity,
            id: out.id,
            events,
            next_step_at: if out.poll_at < next && out.poll_at > now {
                out.poll_at
            } else {
                next
            },
        }
    }

    fn predict(&mut self, inputs: &Inputs<'_>, dt: Duration) {
        let Some(odometry) = inputs.odometry else {
            self.stats.odometry_missing = self.stats.odometry_missing.saturating_add(1);
            return;
        };
        if !odometry.is_finite() {
            self.stats.odometry_refused = self.stats.odometry_refused.saturating_add(1);
            return;
        }
        let theta = match self.config.localization {
            Localization::External => self.external.theta,
            Localization::Filter { .. } => {
                if self.filter.predict(&odometry).is_err() {
                    self.stats.odometry_refused = self.stats.odometry_refused.saturating_add(1);
                }
                self.filter.mean_heading()
            }
        };
        let secs = dt.secs_f32();
        if secs > 0.0 {
            let (s, c) = crate::avoidance::sin_cos(theta);
            let v = Vec2::new(
                c * odometry.dx - s * odometry.dy,
                s * odometry.dx + c * odometry.dy,
            ) / secs;
            if v.x.is_finite() && v.y.is_finite() {
                self.velocity = v;
            }
        }
    }

    fn receive(
        &mut self,
        now: Instant,
        payloads: &[RadioPayload],
        inbox: &mut heapless::Vec<(RobotId, Message), MAX_FRAMES_PER_STEP>,
    ) {
        let mut accumulator = FrameAccumulator::<MAX_FRAME_LEN>::new();
        for payload in payloads {
            // A payload may hold several frames and is padded with delimiters (0x00).
            let mut rest = payload.as_bytes();
            accumulator.reset();
            loop {
                let (frame, remaining) = match accumulator.feed(rest) {
                    protocol::Feed::Consumed => break,
                    protocol::Feed::Overflow { remaining } => (None, remaining),
                    protocol::Feed::Frame { frame, remaining } => {
                        (Some(self.link.accept(frame)), remaining)
                    }
                };
                rest = remaining;
                let Some(Ok(frame)) = frame else { continue };
                self.absorb(now, frame.sender, &frame.message);
                let _ = inbox.push((frame.sender, frame.message));
            }
            // A payload without a final delimiter still ends its frame.
            if let protocol::Feed::Frame { frame, .. } = accumulator.feed(&[0])
                && let Ok(frame) = self.link.accept(frame)
            {
                self.absorb(now, frame.sender, &frame.message);
                let _ = inbox.push((frame.sender, frame.message));
            }
        }
    }

    fn absorb(&mut self, now: Instant, sender: RobotId, message: &Message) {
        let Some(mate) = self.teammates.get_mut(sender.index()) else {
            return;
        };
        match message {
            Message::Pose(pose) => {
                mate.belief = Some(TeammateBelief::from_broadcast(pose, now));
                // The owner of a slot broadcasts holding still: as good as a heartbeat, fresher
                // than the last one (its kind comes from the heartbeats).
                if let Some((hb, _)) = mate.heartbeat {
                    let still = Heartbeat {
                        slot: pose.slot,
                        x: pose.x,
                        y: pose.y,
                        vx: protocol::Speed::ZERO,
                        vy: protocol::Speed::ZERO,
                        ..hb
                    };
                    mate.heartbeat = Some((still, now));
                }
            }
            Message::Heartbeat(hb) => mate.heartbeat = Some((*hb, now)),
            _ => {}
        }
    }

    fn localize(&mut self, now: Instant, inputs: &Inputs<'_>) -> (Pose, f32, PoseUncertainty) {
        let fixed = self.config.fixed_validity;
        if self.config.localization == Localization::External {
            if let Some(p) = inputs.external_pose.filter(Pose::is_finite) {
                self.external = p;
            }
            // A tracker's fix is as good as the paper's simulations assume.
            let u = PoseUncertainty::from_covariance(1e-4, 0.0, 1e-4)
                .unwrap_or(PoseUncertainty::UNKNOWN);
            return (self.external, fixed.unwrap_or(0.9), u);
        }
        if let Some(sightings) = inputs.sightings {
            let sees = self.config.sees;
            for s in sightings {
                let wanted = match s.kind {
                    MarkerKind::Landmark => sees.landmarks,
                    MarkerKind::SequencedColour => sees.sequenced_colour,
                    MarkerKind::SingleColour => sees.single_colour,
                };
                if !wanted {
                    continue;
                }
                let teammates = &self.teammates;
                let belief = |id: RobotId| teammates.get(id.index()).and_then(|t| t.belief);
                match self.filter.update(s, &self.config.map, belief, now) {
                    Ok(_) => {
                        self.stats.sightings_used = self.stats.sightings_used.saturating_add(1)
                    }
                    Err(_) => {
                        self.stats.sightings_refused =
                            self.stats.sightings_refused.saturating_add(1)
                    }
                }
            }
            self.filter.resample_if_needed();
        }
        let summary = self.filter.summary(now);
        let q = fixed.unwrap_or(summary.validity.q());
        (summary.pose, q, quantize_covariance(&summary.covariance))
    }

    /// Whether the robot is lost, with hysteresis: below `lost_validity` it is, above
    /// `found_validity` it is not. Only an independent robot whose q comes from its own filter
    /// can be lost: it has landmarks to find itself on. A dependent robot's q is low whenever no
    /// teammate is in view, which is often in formation, and stopping it would stall the team;
    /// it keeps following the formation on odometry.
    fn update_lost(&mut self, q: f32) -> bool {
        // A robot started at a known pose is not lost before its first sighting (q is at its
        // floor then by definition); one started anywhere is, until it has found itself.
        let known_start = matches!(
            self.config.localization,
            Localization::Filter { start: Some(_) }
        );
        let own_q = self.config.fixed_validity.is_none()
            && self.config.protocol.role == Role::Independent
            && matches!(self.config.localization, Localization::Filter { .. })
            && (self.filter.last_sighting().is_some() || !known_start);
        self.lost = own_q
            && if self.lost {
                q < self.config.found_validity
            } else {
                q < self.config.lost_validity
            };
        self.lost
    }

    /// The live teammates: id, role, and position from heartbeats not older than the limit,
    /// moved on by the heartbeat's velocity for its age.
    pub fn live_teammates(&self) -> heapless::Vec<mission::LiveTeammate, MAX_ROBOTS> {
        let mut out = heapless::Vec::new();
        let now = self.last_step.unwrap_or(Instant::ZERO);
        for (i, t) in self.teammates.iter().enumerate() {
            if let Some((hb, at)) = t.heartbeat
                && now - at <= self.config.heartbeat_max_age
                && i != self.link.sender().index()
            {
                let age = (now - at).secs_f32();
                let p = Vec2::new(hb.x.m(), hb.y.m()) + Vec2::new(hb.vx.m_s(), hb.vy.m_s()) * age;
                let _ = out.push((RobotId(i as u8), p, hb.role));
            }
        }
        out
    }

    /// Where a dependent legged robot faces: toward its nearest independent teammate, whose
    /// markers are what it localizes on (eq. 4). A legged body steps along its velocity
    /// whichever way it faces, so it keeps that teammate in its camera's view instead of
    /// facing the way it walks, as the robots beside or ahead of the independent ones in a
    /// formation would, and losing sight of the team: it has nothing else to localize on (in
    /// the corridor run that loss drove dependent robots into the walls). The price is speed,
    /// since a legged body walks sideways slower than forward. `None` (face the way of travel)
    /// for every other robot, and when no independent teammate is live.
    fn look_heading(&self, estimate: Pose, live: &[mission::LiveTeammate]) -> Option<f32> {
        let sees = self.config.sees;
        let looks = self.config.protocol.role == Role::Dependent
            && matches!(self.config.body, BodySpec::Legged(_))
            && matches!(self.config.localization, Localization::Filter { .. })
            && (sees.single_colour || sees.sequenced_colour);
        if !looks {
            return None;
        }
        let me = estimate.position();
        live.iter()
            .filter(|t| t.2 == Role::Independent)
            .map(|t| t.1 - me)
            .filter(|d| d.norm_squared() > 1e-6)
            .min_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))
            .map(|d| fastmath::atan2(d.y, d.x))
    }

    #[allow(clippy::too_many_arguments)]
    fn demand(
        &mut self,
        now: Instant,
        estimate: Pose,
        target: Option<Pose>,
        hold_still: bool,
        owner: Option<RobotId>,
        look: Option<f32>,
        events: &mut StepEvents,
    ) -> Demand {
        let Some(target) = target.filter(|t| t.is_finite() && !hold_still) else {
            self.holding = true;
            return Demand::HoldStill;
        };
        if self.holding {
            // The time held still in the own slot is not a lack of progress.
            self.avoider.reset();
            self.holding = false;
        }
        self.build_obstacles(now, estimate.position(), owner);
        let target = self.make_way(estimate.position(), target);
        match self.avoider.steer(
            now,
            estimate,
            self.velocity,
            target.position(),
            &self.obstacles,
        ) {
            Steer::Arrived => Demand::Pose(match look {
                Some(theta) => Pose::new(target.x, target.y, theta),
                None => target,
            }),
            Steer::Stuck(_) => {
                events.stuck = true;
                self.stats.stuck_steps = self.stats.stuck_steps.saturating_add(1);
                Demand::HoldStill
            }
            Steer::Invalid => Demand::HoldStill,
            steer => {
                events.avoiding = matches!(steer, Steer::Avoiding { .. });
                Demand::Velocity {
                    velocity: steer.velocity(),
                    heading: look,
                }
            }
        }
    }

    /// A target inside an obstacle's safety circle cannot be reached: the limit cycle would carry
    /// the robot round a teammate without end, ever farther from the formation, and a static
    /// obstacle would stop it for good. Before a formation has converged, or where it passes
    /// obstacles, targets do fall there; so the target is moved to the nearest point outside the
    /// safety circle (two passes, for targets between two obstacles): the robot goes as close as
    /// it can, and position feedback (eq. 10 from its current estimate) takes it from there.
    fn make_way(&self, me: Vec2, target: Pose) -> Pose {
        let mut goal = target.position();
        for _ in 0..2 {
            for o in self.obstacles.as_slice() {
                let core = o.core_point(goal);
                // Static obstacles get a comfort band as well: a target just outside the safety
                // circle draws the straight path into the obstacle's cycle, and a robot carried
                // round a wall's cycle would carry the formation with it (position feedback).
                let comfort = match o.source() {
                    crate::avoidance::ObstacleSource::Teammate(_) => 0.0,
                    _ => STATIC_COMFORT_M,
                };
                let safety =
                    o.size() + self.config.radius_m + self.config.avoider.safety_margin + comfort;
                let away = goal - core;
                let d = away.norm();
                if d < safety {
                    let dir = if d > 1e-3 {
                        away / d
                    } else {
                        (me - core) / (me - core).norm().max(1e-3)
                    };
                    goal = core + dir * (safety + 0.01);
                }
            }
        }
        Pose::new(goal.x, goal.y, target.theta)
    }

    /// Masks the scan's returns that are teammates (by their heartbeats): a teammate is avoided
    /// as a moving obstacle by its broadcast velocity, and must not narrow a passage.
    fn mask_teammates(&mut self, scan: &RangeScan, pose: Pose, live: &[mission::LiveTeammate]) {
        self.scan_mask.clear();
        if live.is_empty() {
            return;
        }
        let max = scan.max_range;
        // A teammate's position is a fraction of a second old: allow for that.
        let reach = self.config.teammate_radius_m[0].max(self.config.teammate_radius_m[1]) + 0.3;
        let (mut s, mut c) = crate::avoidance::sin_cos(pose.theta + scan.angle_min);
        let (ds, dc) = crate::avoidance::sin_cos(scan.angle_increment);
        for (k, &r) in scan.ranges.iter().enumerate() {
            if r.is_finite() && r < max {
                let hit = pose.position() + Vec2::new(c, s) * r;
                if live
                    .iter()
                    .any(|t| (t.1 - hit).norm_squared() < reach * reach)
                {
                    self.scan_mask.insert(k);
                }
            }
            // Rotate (c, s) by one beam.
            (c, s) = (c * dc - s * ds, s * dc + c * ds);
        }
    }

    /// The obstacles of this step: the map's, the scan's, and every live teammate from its
    /// latest heartbeat. The owner of the slot holds still (every robot knows the schedule), so
    /// its heartbeat's velocity is not carried forward: it has stopped where it was.
    fn build_obstacles(&mut self, now: Instant, me: Vec2, owner: Option<RobotId>) {
        self.obstacles.clear();
        for o in self
            .config
            .map_obstacles
            .iter()
            .chain(self.scan_obstacles.as_slice())
        {
            let _ = self.obstacles.push_nearest(*o, me);
        }
        let own = self.link.sender();
        for (i, t) in self.teammates.iter().enumerate() {
            let Some((hb, at)) = t.heartbeat else {
                continue;
            };
            let age = now - at;
            if i == own.index() || age > self.config.heartbeat_max_age {
                continue;
            }
            // A heartbeat overdue (heartbeats come every slot; frames were lost) says less and
            // less where the teammate is: its disc grows with the delay, by how far it could
            // have strayed from its broadcast velocity.
            let overdue = (age.secs_f32() - self.config.protocol.slot_length.secs_f32()).max(0.0);
            let stray = (overdue * TEAMMATE_STRAY_M_S).min(TEAMMATE_STRAY_MAX_M);
            let radius = self.config.teammate_radius_m[hb.body as usize] + stray;
            let id = RobotId(i as u8);
            let hb = if owner == Some(id) {
                Heartbeat {
                    vx: protocol::Speed::ZERO,
                    vy: protocol::Speed::ZERO,
                    ..hb
                }
            } else {
                hb
            };
            if let Ok(o) = Obstacle::from_heartbeat(id, &hb, radius, age) {
                let _ = self.obstacles.push_nearest(o, me);
            }
        }
    }
}
