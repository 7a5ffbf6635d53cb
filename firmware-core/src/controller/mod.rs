//! The Controller: one robot's firmware, sans-IO. `step(now, &inputs) -> outputs`, and when to be
//! called next (smoltcp's `poll`/`poll_at`).
//!
//! One step, in order:
//!
//! 1. **Predict** the particle filter from the step's odometry (eq. 2).
//! 2. **Receive**: every radio payload is split into frames at the COBS delimiters, verified by
//!    the [`protocol::Link`] (CRC, MAC, replay window) and dispatched: pose broadcasts become the
//!    sender's [`TeammateBelief`] (eq. 4) and go to the formation protocol, heartbeats make the
//!    sender a moving obstacle, team events drive the corridor behaviour ([`mission`]), and a
//!    teammate's placement of this robot (where its laser saw it) is a position fix for the
//!    filter (the `placement` module).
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
mod contact;
mod drive;
mod io;
mod lost;
pub mod mission;
mod obstacles;
mod placement;
mod search;

use crate::avoidance::perception::BeamMask;
use crate::avoidance::{Avoider, Obstacles, Tracker};
use crate::config::{MAX_FRAMES_PER_STEP, MAX_ROBOTS};
use crate::formation::{Formation, Observation, Protocol, Route};
use crate::geometry::{Pose, Vec2};
use crate::inplace::init_fields;
use crate::localization::{ParticleFilter, TeammateBelief};
use crate::motion::{BodyController, Demand};
use crate::rng::Rng;
use crate::sensors::MarkerKind;
use crate::time::{Duration, Instant};
use core::mem::MaybeUninit;
use protocol::{
    Frame, FrameAccumulator, Heartbeat, Link, MAX_FRAME_LEN, Message, PoseUncertainty, RobotId,
    Role, RxStats, Shape, Slot,
};

pub use config::{
    BodySpec, ConfigError, ContactPolicy, ControllerConfig, Localization, PassagePolicy, Sees,
    TeammateAvoidance,
};
pub use io::{ControllerStats, Inputs, Outputs, RadioPayload, StepEvents};
use mission::Mission;

/// Frames one step may send: the protocol's, the mission's and a placement.
pub const MAX_TX_PER_STEP: usize = crate::formation::MAX_SEND + 3;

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

/// "Not yet" for a time the Controller keeps: an `Instant` rather than an `Option`, 8 bytes
/// each fewer of its static state.
const NOT_YET: Instant = Instant::from_micros(i64::MIN);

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
    /// Sightings used since the start, for the lost rule's warm-up (see `lost`).
    sightings_since_start: u32,
    /// Where the marker of the last sighting used is (see `lost`).
    last_seen: Option<Vec2>,
    /// The search of a lost robot with nowhere to go (see `search`).
    search: Option<search::Search>,
    /// The beams of the step's scan that are teammates (see `perceive_scan`).
    scan_mask: BeamMask,
    stats: ControllerStats,
    // Avoidance state (the `obstacles`, `contact` and `drive` modules).
    tracker: Tracker,
    contact: contact::ContactState,
    /// This robot's worst-axis position σ, metres, from its last estimate; infinite when its
    /// code says "unknown" (the code's largest value is no measurement).
    sigma_me: f32,
    /// When the last laser scan came, or [`NOT_YET`].
    last_scan_at: Instant,
    /// Since when the robot has had neither scan nor teammate, or [`NOT_YET`].
    blind_since: Instant,
    /// Blind for `blind_after` (reported).
    blind: bool,
    /// The placement of a teammate to send with the next heartbeat (the `placement` module).
    placement: Option<placement::Seen>,
    stalls_seen: u32,
    unreachable_told: bool,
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
        let protocol_config = config
            .protocol
            .with_nonce(nonce)
            .with_footprint(config.radius_m, config.body.top_speed());
        let start = match config.localization {
            Localization::Filter { start } => start,
            Localization::External => None,
        };
        let mut params = config.avoider;
        params.robot_radius = config.radius_m;
        params.holonomic = matches!(config.body, BodySpec::Legged(_));
        Ok(init_fields!(slot; Self {
            protocol => |place| {
                Protocol::init_in(place, protocol_config).map_err(ConfigError::Protocol)?
            };
            filter => |place| {
                let filter =
                    ParticleFilter::<N>::init_in(place, &config.filter, config.seed ^ 0x5eed_f11e)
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
            link = Link::new(&config.key, protocol_config.id);
            body = BodyController::new(limits)
                .with_gains(config.motion)
                .map_err(|e| ConfigError::Field(e.field))?;
            // Element by element: a whole array built first would be a copy on the boot stack.
            teammates => |place| crate::inplace::init_array(place, |_| Teammate::UNKNOWN);
            scan_obstacles = Obstacles::new();
            obstacles = Obstacles::new();
            mission = Mission::new();
            task = Task::Formation;
            last_step = None;
            velocity = Vec2::zeros();
            external = start.map_or(Pose::default(), |(pose, _, _)| pose);
            holding = false;
            lost = false;
            sightings_since_start = 0;
            last_seen = None;
            search = None;
            scan_mask = BeamMask::NONE;
            stats = ControllerStats::default();
            tracker = Tracker::new();
            contact = contact::ContactState::new();
            sigma_me = 0.0;
            last_scan_at = NOT_YET;
            blind_since = NOT_YET;
            blind = false;
            placement = None;
            stalls_seen = 0;
            unreachable_told = false;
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
        self.start_in(&formation, heading, epsilon)
    }

    /// Tells the formation protocol the roles of the team's robots by id, as the team's
    /// configuration gives every robot at boot: the first formation ([`Self::start_in`]) then
    /// puts each dependent robot between independent ones where the roles allow
    /// ([`crate::formation::places`]). Call it before `start_in`; without it, robot k takes
    /// place k.
    pub fn set_team_roles(&mut self, roles: &[Role]) {
        self.protocol.set_team_roles(roles);
    }

    /// Starts the team in `formation`, any shape, [`Shape::Custom`] offsets included (every
    /// robot at boot, so no command needs to travel).
    ///
    /// # Errors
    /// ε is outside (0, 2), or the formation cannot be taken.
    pub fn start_in(
        &mut self,
        formation: &Formation,
        heading: f32,
        epsilon: f32,
    ) -> Result<(), ConfigError> {
        self.protocol
            .start_in(formation, heading, epsilon)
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
        self.mission.set_route(route.clone(), speed);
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
        // Only a robot that has heard its team knows the team's clock: until then its link
        // verifies frames of any key epoch.
        let clock = self
            .protocol
            .is_synced()
            .then(|| Slot(self.protocol.slot_at(now)));
        self.link.set_clock(clock);
        let mut inbox: heapless::Vec<Frame, MAX_FRAMES_PER_STEP> = heapless::Vec::new();
        self.receive(now, inputs.frames, &mut inbox);
        let (estimate, validity, uncertainty) = self.localize(now, inputs);
        // Avoidance: this robot's σ, and the teammates its camera sees.
        self.sigma_me = obstacles::worst_sigma_m(&uncertainty);
        if let Some(sightings) = inputs.sightings {
            self.see_teammates(now, estimate, sightings);
        }

        let observation = Observation {
            estimate,
            validity,
            velocity: self.velocity,
            uncertainty,
        };
        let mut mission_out = mission::MissionOutput::default();
        let live = self.live_teammates();
        let scan = match inputs.scan {
            Some(scan) if cfg!(feature = "laser") => {
                self.perceive_scan(now, scan, estimate, &live);
                Some((scan, &self.scan_mask))
            }
            Some(_) => {
                // Built without laser perception: nothing here reads a scan.
                self.stats.scans_refused = self.stats.scans_refused.saturating_add(1);
                None
            }
            None => None,
        };
        let input = mission::MissionInput {
            estimate,
            inbox: &inbox,
            scan,
            live: &live,
        };
        self.mission
            .step(&input, &self.config, &self.protocol, &mut mission_out);
        self.apply_mission(now, &mission_out);
        let out = self.protocol.step(now, &observation, &inbox);
        if out.id != self.link.sender() {
            self.link.set_sender(out.id);
        }

        let (target, hold_still) = match self.task {
            Task::Formation => (out.target, out.hold_still),
            Task::Goal(g) => (Some(Pose::new(g.x, g.y, estimate.theta)), false),
        };
        let mut events = StepEvents {
            switched: out.switched,
            passage_ahead: mission_out.passage_ahead,
            passage_cleared: mission_out.passage_cleared,
            dead_end: mission_out.dead_end,
            ..StepEvents::default()
        };
        events.lost = self.update_lost(&uncertainty);
        let blind = self.update_blind(now, &live, &mut events);
        let demand = if events.lost {
            match self.lost_goal(now, estimate, inputs.odometry.as_ref()) {
                lost::LostGoal::LookRound(pose) => {
                    self.holding = true;
                    Demand::Pose(pose)
                }
                lost::LostGoal::GoTo(place) => self.demand(
                    now,
                    estimate,
                    Some(place),
                    false,
                    None,
                    None,
                    inputs.contact,
                    blind,
                    &mut events,
                ),
            }
        } else {
            let look = self.look_heading(estimate, &live);
            self.demand(
                now,
                estimate,
                target,
                hold_still,
                out.owner,
                look,
                inputs.contact,
                blind,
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
        let heartbeat = out.send.iter().any(|m| matches!(m, Message::Heartbeat(_)));
        // Only a laser places teammates (`perceive_scan`).
        let placement = (heartbeat && cfg!(feature = "laser"))
            .then(|| self.take_placement(now))
            .flatten();
        if placement.is_some() {
            self.stats.placements_sent = self.stats.placements_sent.saturating_add(1);
        }
        for message in said.chain(mission_out.send.iter()).chain(placement.iter()) {
            let mut wire = [0u8; MAX_FRAME_LEN];
            match self.link.encode(out.slot, message, &mut wire) {
                Ok(frame) => {
                    if let Some(p) = RadioPayload::new(frame)
                        && transmit.push(p).is_ok()
                    {
                        self.stats.frames_sent = self.stats.frames_sent.saturating_add(1);
                    }
                }
                Err(e) => self.stats.count_unsent(e),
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

    /// Applies what the mission asked for: the team events' effect on the protocol, this
    /// robot's route-speed share, and the formation commands, in order, until one fails.
    fn apply_mission(&mut self, now: Instant, out: &mission::MissionOutput) {
        if let Some(halted) = out.halt {
            self.protocol.set_halted(halted);
        }
        if out.goal_reached || out.dead_end {
            self.protocol.stop_route();
        }
        self.protocol.set_route_offset(self.mission.route_offset());
        if let Some(speed) = out.route_speed {
            self.protocol.set_route_speed(speed);
        }
        for request in &out.commands {
            let eps = self.protocol.epsilon();
            let commanded =
                Formation::new(request.shape, usize::from(request.members), request.scale)
                    .is_ok_and(|f| self.protocol.command(now, &f, request.heading, eps).is_ok());
            if !commanded {
                self.mission.command_failed(request);
                break;
            }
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
        inbox: &mut heapless::Vec<Frame, MAX_FRAMES_PER_STEP>,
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
                if let Some(Ok(frame)) = frame {
                    self.take(now, frame, inbox);
                }
            }
            // A payload without a final delimiter still ends its frame.
            if let protocol::Feed::Frame { frame, .. } = accumulator.feed(&[0])
                && let Ok(frame) = self.link.accept(frame)
            {
                self.take(now, frame, inbox);
            }
        }
    }

    /// An accepted frame: what it says of its sender, then into the step's inbox, or counted if
    /// the inbox is full.
    fn take(
        &mut self,
        now: Instant,
        frame: Frame,
        inbox: &mut heapless::Vec<Frame, MAX_FRAMES_PER_STEP>,
    ) {
        self.absorb(now, &frame);
        if inbox.push(frame).is_err() {
            self.stats.inbox_full = self.stats.inbox_full.saturating_add(1);
        }
    }

    fn absorb(&mut self, now: Instant, frame: &Frame) {
        if let Message::Placement(ref p) = frame.message {
            self.take_placement_of_me(now, frame.sender, p);
            return;
        }
        let Some(mate) = self.teammates.get_mut(frame.sender.index()) else {
            return;
        };
        match frame.message {
            Message::Pose(ref pose) => {
                mate.belief = Some(TeammateBelief::from_broadcast(pose, now));
                // The owner of a slot broadcasts holding still: as good as a heartbeat, fresher
                // than the last one (its kind comes from the heartbeats).
                if let Some((hb, _)) = mate.heartbeat {
                    let still = Heartbeat {
                        x: pose.x,
                        y: pose.y,
                        vx: protocol::Speed::ZERO,
                        vy: protocol::Speed::ZERO,
                        ..hb
                    };
                    mate.heartbeat = Some((still, now));
                }
            }
            Message::Heartbeat(hb) => mate.heartbeat = Some((hb, now)),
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
                let belief = |id: RobotId| {
                    teammates
                        .get(id.index())
                        .filter(|t| {
                            // The role a teammate's heartbeats give; one not yet heard from
                            // is not localized on.
                            sees.dependent_markers
                                || t.heartbeat
                                    .is_some_and(|(hb, _)| hb.role == Role::Independent)
                        })
                        .and_then(|t| t.belief)
                };
                match self.filter.update(s, &self.config.map, belief, now) {
                    Ok(_) => {
                        self.stats.sightings_used = self.stats.sightings_used.saturating_add(1);
                        self.remember_seen(s);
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
        // The summary has quantized its covariance already.
        (summary.pose, q, summary.uncertainty)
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::RangeScan;
    use protocol::{Body, TeamKey};

    #[test]
    fn a_scan_is_perceived_with_the_laser_and_refused_and_counted_without_it() {
        let config = ControllerConfig::new(
            RobotId(0),
            Role::Independent,
            Body::Wheeled,
            TeamKey([7; 16]),
        );
        let mut c = Controller::<64>::new(config).unwrap();
        let mut scan = RangeScan::new(-1.0, 0.01, 8.0);
        for _ in 0..181 {
            let _ = scan.ranges.push(2.0);
        }
        let inputs = Inputs {
            scan: Some(&scan),
            ..Inputs::default()
        };
        c.step(Instant::ZERO, &inputs);
        let refused = if cfg!(feature = "laser") { 0 } else { 1 };
        assert_eq!(c.stats().scans_refused, refused);
        assert_eq!(c.last_scan_at != NOT_YET, cfg!(feature = "laser"));
    }

    /// A dependent robot localizes on an independent teammate's marker, and on a dependent
    /// one's only when `Sees::dependent_markers` says so (it still avoids both).
    #[test]
    fn dependent_teammates_markers_are_used_only_when_asked() {
        use crate::localization::{Covariance2, TeammateBelief};
        use crate::sensors::{MarkerKind, Sighting, SightingTarget};
        use protocol::{Coord, Heartbeat, Radius, Sigma, Speed, TopSpeed};
        let used = |mate_role: Role, dependent_markers: bool| {
            let mut config =
                ControllerConfig::new(RobotId(0), Role::Dependent, Body::Legged, TeamKey([7; 16]));
            config.localization = Localization::Filter {
                start: Some((Pose::new(0.0, 0.0, 0.0), 0.1, 0.05)),
            };
            config.sees.dependent_markers = dependent_markers;
            let mut c = Controller::<64>::new(config).unwrap();
            let mate = &mut c.teammates[1];
            mate.belief = Some(
                TeammateBelief::new_checked(
                    Vec2::new(1.0, 0.0),
                    Covariance2::isotropic(0.01),
                    0.9,
                    Instant::ZERO,
                )
                .unwrap(),
            );
            let hb = Heartbeat {
                x: Coord::from_m(1.0).unwrap(),
                y: Coord::ZERO,
                vx: Speed::ZERO,
                vy: Speed::ZERO,
                role: mate_role,
                body: Body::Wheeled,
                radius: Radius::from_m(0.25).unwrap(),
                top_speed: TopSpeed::from_m_s(0.7).unwrap(),
                sigma: Sigma::from_m(0.1).unwrap(),
            };
            mate.heartbeat = Some((hb, Instant::ZERO));
            let seen = [Sighting {
                target: SightingTarget::Robot(RobotId(1)),
                kind: MarkerKind::SingleColour,
                range_m: 1.0,
                bearing_rad: Some(0.0),
            }];
            let inputs = Inputs {
                sightings: Some(&seen),
                ..Inputs::default()
            };
            c.step(Instant::ZERO, &inputs);
            c.stats().sightings_used
        };
        let default =
            ControllerConfig::new(RobotId(0), Role::Dependent, Body::Legged, TeamKey([7; 16]));
        assert!(
            default.sees.dependent_markers,
            "every teammate's by default"
        );
        assert_eq!(used(Role::Independent, false), 1);
        assert_eq!(used(Role::Dependent, false), 0);
        assert_eq!(used(Role::Dependent, true), 1);
    }
}
