//! The round-robin protocol (eq. 10 on receipt, the schedule r(t) of eq. 17) as a sans-IO state
//! machine: one [`Protocol`] per robot,
//! told the time, its own estimate and what it received, answering what to do and what to send.
//! See the [module doc](crate::formation) for timing, travel, failures and switching.

use core::fmt;
use core::mem::MaybeUninit;

use crate::config::MAX_ROBOTS;
use crate::fastmath;
use crate::formation::assign::Hungarian;
use crate::formation::operator::{Factor, Operator};
use crate::formation::route::Route;
use crate::formation::shape::{Formation, Rotation};
use crate::geometry::{Pose, Vec2};
use crate::inplace::{init_array, init_fields};
use crate::time::{Duration, Instant};
use protocol::{
    Alpha, Angle, Body, Coord, FormationCommand, FormationOffsets, Frame, Gain, Heartbeat, Length,
    Message, OFFSETS_PER_MESSAGE, Offset, Period, PoseBroadcast, PoseUncertainty, Radius, RobotId,
    Role, Shape, Slot, SlotClaim, Speed, TopSpeed, Validity,
};

mod clock;
mod config;
mod feedback;
mod membership;
mod send;
mod switching;
mod travel;

pub use config::{CommandError, ConfigError, ProtocolConfig};

/// Most messages one [`Protocol::poll`] asks to send.
pub const MAX_SEND: usize = 6;

const NO_PLACE: u8 = u8::MAX;

/// What the robot knows of itself this step (from localization and motion).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// The current pose estimate x_i (physical, not yet through the operator).
    pub estimate: Pose,
    /// Landmark-recognition validity q in (0, 1) (Definition 1); values outside are clamped
    /// into the wire's range [1/512, 511/512], NaN counts as the lowest.
    pub validity: f32,
    /// Current velocity (sent in heartbeats), m/s.
    pub velocity: Vec2,
    /// Position uncertainty (sent in the pose broadcast).
    pub uncertainty: PoseUncertainty,
}

impl Observation {
    /// An observation with zero velocity and unknown uncertainty.
    pub const fn at(estimate: Pose, validity: f32) -> Self {
        Self {
            estimate,
            validity,
            velocity: Vec2::new(0.0, 0.0),
            uncertainty: PoseUncertainty::UNKNOWN,
        }
    }
}

/// What the protocol asks of the robot this step.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// The id to send as ([`RobotId::UNASSIGNED`] until a claim succeeds).
    pub id: RobotId,
    /// The team slot now.
    pub slot: Slot,
    /// The period now (slot / period_slots).
    pub period: Period,
    /// Whose slot it is, by this robot's schedule (`None`: an idle slot or no formation).
    pub owner: Option<RobotId>,
    /// Stand still now (this robot's own slot, or a team halt).
    pub hold_still: bool,
    /// Where to drive, in the robot's own estimate frame: the inverse operator applied to the
    /// protocol's target x̄ (`None`: no formation place yet, stay where you are).
    pub target: Option<Pose>,
    /// Messages to send now, in order.
    pub send: heapless::Vec<Message, MAX_SEND>,
    /// A formation switch took effect in this step.
    pub switched: bool,
    /// When to poll again at the latest (the next slot boundary or broadcast time).
    pub poll_at: Instant,
}

/// Counters, for logs and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ProtocolStats {
    /// Position-feedback updates applied (eq. 10).
    pub updates: u32,
    /// Pose broadcasts sent.
    pub broadcasts: u32,
    /// Pose broadcasts received and dropped, by reason.
    pub poses_dropped: PoseDrops,
    /// Broadcast positions that had moved farther than the sender's body can since its last
    /// broadcast: used as far as the body could have gone.
    pub moves_clamped: u32,
    /// Slot clock resynchronisations within the window.
    pub resyncs: u32,
    /// Slot clock jumps beyond the window, which two teammates agreed on.
    pub clock_jumps: u32,
    /// Formation switches applied.
    pub switches: u32,
    /// Teammates dropped from the schedule after K silent slots.
    pub drops: u32,
    /// Commands refused on receipt (shape does not build, older than the one in force).
    pub commands_refused: u32,
}

/// Why received pose broadcasts were not applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PoseDrops {
    /// The slot was beyond the resync window, and no second teammate agreed.
    pub out_of_window: u32,
    /// A second broadcast from the same robot in one period, or an older slot than one applied.
    pub repeated: u32,
    /// The sender or this robot holds no place in the formation in force.
    pub unplaced: u32,
    /// This robot's own estimate was not finite.
    pub no_estimate: u32,
}

/// A slot number, or never: an `Option<u32>` in four bytes instead of eight, since a member is
/// kept for every robot of the team within the robot's RAM budget (firmware-mcu's
/// `expected/budget.json`). Slot `u32::MAX`, the counter's last, reads as never.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct SlotMark(u32);

impl SlotMark {
    const NEVER: Self = Self(u32::MAX);

    fn at(slot: u32) -> Self {
        Self(slot)
    }

    fn get(self) -> Option<u32> {
        (self.0 != u32::MAX).then_some(self.0)
    }
}

#[derive(Debug, Clone, Copy)]
struct Member {
    /// Slot of the last frame heard.
    heard: SlotMark,
    /// Slot of the last broadcast applied.
    applied: SlotMark,
    /// Its x̄ as last broadcast.
    x_bar: Option<Vec2>,
    /// Its physical position as last used (after the speed bound), and that broadcast's slot
    /// (never: no position yet).
    seen: (Vec2, SlotMark),
    /// Its body's top speed, from its heartbeats.
    top_speed: Option<TopSpeed>,
    /// Its place in the formation in force, or NO_PLACE.
    place: u8,
    /// Whether it is dependent, as the team's configuration says ([`Protocol::set_team_roles`];
    /// independent, the paper's default, if it says nothing).
    dependent: bool,
}

impl Member {
    const NEW: Self = Self {
        heard: SlotMark::NEVER,
        applied: SlotMark::NEVER,
        x_bar: None,
        seen: (Vec2::new(0.0, 0.0), SlotMark::NEVER),
        top_speed: None,
        place: NO_PLACE,
        dependent: false,
    };
}

#[derive(Debug, Clone)]
struct Active {
    command: FormationCommand,
    formation: Formation,
    rotation: Rotation,
    epsilon: f32,
}

#[derive(Debug, Clone)]
struct Pending {
    command: FormationCommand,
    /// The named shape, or the custom offsets as they arrive.
    offsets: heapless::Vec<Option<Vec2>, MAX_ROBOTS>,
    /// This robot issued it: it repeats it every slot.
    issuer: bool,
}

impl Pending {
    fn complete(&self) -> Option<Formation> {
        match self.command.shape {
            Shape::Custom => {
                let mut f: heapless::Vec<Vec2, MAX_ROBOTS> = heapless::Vec::new();
                for o in self.offsets.iter() {
                    f.push((*o)?).ok()?;
                }
                Formation::custom(&f).ok()
            }
            shape => {
                Formation::new(shape, self.command.members as usize, self.command.scale.m()).ok()
            }
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Claim {
    /// Listening until this slot.
    Listening { until: u32 },
    /// Claiming `wanted` until this slot.
    Claiming { wanted: u8, until: u32 },
}

#[derive(Debug, Clone)]
struct Travel {
    route: Route,
    /// Most route displacement per slot, d = v_r T_s.
    step: f32,
    /// Arc length reached so far (never decreases).
    progress: f32,
    /// The slot whose route step has been taken.
    applied: Option<u32>,
    /// The route's shift ([`Protocol::set_route_offset`]).
    offset: Vec2,
}

/// One robot's end of the formation protocol. See the [module doc](crate::formation).
#[derive(Debug, Clone)]
pub struct Protocol {
    cfg: ProtocolConfig,
    id: RobotId,
    claim: Option<Claim>,
    clock: clock::SlotClock,
    members: [Member; MAX_ROBOTS],
    active: Option<Active>,
    pending: Option<Pending>,
    /// Target in x̄ space.
    base: Option<Vec2>,
    travel: Option<Travel>,
    halted: bool,
    last_poll_slot: Option<u32>,
    broadcast_slot: Option<u32>,
    last_pose_heard: Option<u32>,
    offsets_cursor: u8,
    hungarian: Hungarian,
    stats: ProtocolStats,
}

fn validity_code(q: f32) -> Validity {
    // Clamp into the wire's range so that this robot's own factor equals the receivers'.
    let q = if q.is_nan() { 0.0 } else { q };
    Validity::from_code(libm::floorf(q * 256.0).clamp(0.0, 255.0) as u8)
}

fn alpha_code(alpha: f32) -> Alpha {
    Alpha::from_alpha(alpha).unwrap_or(Alpha::ZERO)
}

impl Protocol {
    /// A protocol for one robot; no formation yet.
    ///
    /// # Errors
    /// [`ConfigError`] from [`ProtocolConfig::validate`].
    pub fn new(cfg: ProtocolConfig) -> Result<Self, ConfigError> {
        crate::inplace::build(|slot| Self::init_in(slot, cfg))
    }

    /// [`Protocol::new`] built in `slot` (the Controller's in-place construction); returns the
    /// protocol in the slot.
    ///
    /// # Errors
    /// As [`Protocol::new`]; the slot is left uninitialised.
    pub fn init_in(
        slot: &mut MaybeUninit<Self>,
        cfg: ProtocolConfig,
    ) -> Result<&mut Self, ConfigError> {
        cfg.validate()?;
        Operator::new_checked(cfg.alpha).map_err(|_| ConfigError::BadAlpha)?;
        let claim = (cfg.id == RobotId::UNASSIGNED).then_some(Claim::Listening {
            until: cfg.listen_slots,
        });
        Ok(init_fields!(slot; Self {
            cfg = cfg;
            id = cfg.id;
            claim = claim;
            clock = clock::SlotClock::new(&cfg);
            members => |place| init_array(place, |_| Member::NEW);
            active = None;
            pending = None;
            base = None;
            travel = None;
            halted = false;
            last_poll_slot = None;
            broadcast_slot = None;
            last_pose_heard = None;
            offsets_cursor = 0;
            hungarian = Hungarian::new();
            stats = ProtocolStats::default();
        }))
    }

    /// The configuration.
    pub fn config(&self) -> &ProtocolConfig {
        &self.cfg
    }

    /// The id this robot sends as.
    pub fn id(&self) -> RobotId {
        self.id
    }

    /// Counters.
    pub fn stats(&self) -> &ProtocolStats {
        &self.stats
    }

    /// The formation in force and its heading, if any.
    pub fn formation(&self) -> Option<(&Formation, f32)> {
        self.active
            .as_ref()
            .map(|a| (&a.formation, a.command.heading.rad()))
    }

    /// The command in force.
    pub fn command_in_force(&self) -> Option<&FormationCommand> {
        self.active.as_ref().map(|a| &a.command)
    }

    /// Holds this robot still (a teammate's [`protocol::EventKind::Halt`]) or lets it go on
    /// ([`protocol::EventKind::Resume`]).
    pub fn set_halted(&mut self, halted: bool) {
        self.halted = halted;
    }

    /// Whether a teammate's halt holds this robot still.
    pub fn halted(&self) -> bool {
        self.halted
    }

    /// The feedback gain ε in force.
    pub fn epsilon(&self) -> f32 {
        self.active.as_ref().map_or(self.cfg.epsilon, |a| a.epsilon)
    }

    /// The formation place of robot `id` in the formation in force.
    pub fn place_of(&self, id: RobotId) -> Option<usize> {
        let m = self.members.get(id.index())?;
        (m.place != NO_PLACE).then_some(m.place as usize)
    }

    /// The target in x̄ space (before the inverse operator), if any.
    pub fn target_bar(&self) -> Option<Vec2> {
        self.base
    }

    /// Handles, then polls: the whole step for a list of received messages.
    pub fn step(&mut self, now: Instant, obs: &Observation, inbox: &[Frame]) -> Output {
        for frame in inbox {
            self.handle(now, obs, frame);
        }
        self.poll(now, obs)
    }

    /// Handles one received (authenticated, decoded) frame: its sender, the slot it was sent in,
    /// and its message.
    pub fn handle(&mut self, now: Instant, obs: &Observation, frame: &Frame) {
        let (sender, theirs, message) = (frame.sender, frame.stamp.slot.0, &frame.message);
        if let Message::SlotClaim(claim) = message {
            self.handle_claim(now, theirs, claim);
            return;
        }
        let Some(idx) =
            (sender.index() < MAX_ROBOTS && sender != self.id).then_some(sender.index())
        else {
            return;
        };
        match message {
            Message::Pose(p) => self.handle_pose(now, obs, idx, theirs, p),
            Message::Heartbeat(h) => {
                let slot = self.slot_at(now);
                if self.plausible(theirs, slot) {
                    self.hear(idx, slot);
                    if let Some(m) = self.members.get_mut(idx) {
                        m.top_speed = Some(h.top_speed);
                    }
                }
            }
            Message::Formation(c) => {
                let slot = self.slot_at(now);
                self.hear(idx, slot);
                self.handle_command(c);
            }
            Message::FormationOffsets(o) => self.handle_offsets(o),
            // Team events are the mission's (`controller::mission`), which sets what they mean
            // for the protocol through `set_halted` and `stop_route`.
            Message::Event(_) => {}
            Message::SlotClaim(_) => {}
            // A placement is a position fix for the robot it names (`controller::placement`).
            Message::Placement(_) => {}
        }
        // A claimant that hears its wanted id in use backs off.
        if let Some(Claim::Claiming { wanted, .. }) = self.claim
            && wanted as usize == idx
        {
            self.restart_claim(self.slot_at(now));
        }
    }

    /// Advances the state machine to `now` and says what to do.
    pub fn poll(&mut self, now: Instant, obs: &Observation) -> Output {
        let slot = self.slot_at(now);
        let new_slot = self.last_poll_slot != Some(slot);
        let switched = self.switch_if_due(slot);
        let mut send: heapless::Vec<Message, MAX_SEND> = heapless::Vec::new();
        if new_slot {
            self.count_drops(slot);
            self.run_claim(slot, &mut send);
        }
        let owner = self.owner_of(slot);
        let mine = owner == Some(self.id) && self.id != RobotId::UNASSIGNED;
        let broadcast_at = self.slot_start(slot) + self.cfg.settle;
        let k = self.own_factor(obs);
        let assigned = self.id != RobotId::UNASSIGNED;
        if assigned && new_slot {
            self.heartbeat(slot, obs, &mut send);
        }
        if mine && now >= broadcast_at && self.broadcast_slot != Some(slot) {
            if let Some(pose) = self.pose_message(obs) {
                let _ = send.push(Message::Pose(pose));
                self.stats.broadcasts = self.stats.broadcasts.saturating_add(1);
            }
            self.broadcast_slot = Some(slot);
            self.relay(slot, &mut send);
        }
        if assigned && new_slot && self.pending.as_ref().is_some_and(|p| p.issuer) {
            self.repeat_pending(&mut send);
        }
        if new_slot {
            self.last_poll_slot = Some(slot);
        }
        // Without a place there is nothing to drive to; with one, start from where we are.
        let placed = self.place_of(self.id).is_some();
        if placed && self.base.is_none() && obs.estimate.is_finite() {
            self.base = Some(k.apply_point(obs.estimate.position()));
        }
        // A slot without an update (idle, lost, or nobody's) still carries the route, from
        // where the robot is, half-way through the slot; never in its own slot (it holds still).
        let half = self.slot_start(slot) + Duration::from_micros(self.cfg.slot_length.micros() / 2);
        if placed && !mine && now >= half && obs.estimate.is_finite() {
            let f_i = self.active.as_ref().and_then(|a| {
                self.place_of(self.id)
                    .and_then(|p| a.formation.world_offset(p, &a.rotation))
            });
            if let Some(f_i) = f_i {
                let x_bar = k.apply_point(obs.estimate.position());
                let d = self.route_step(x_bar - f_i, slot);
                if d != Vec2::zeros() {
                    self.base = Some(x_bar + d);
                }
            }
        }
        let heading = self
            .active
            .as_ref()
            .map_or(obs.estimate.theta, |a| a.command.heading.rad());
        let target = if placed {
            self.target_bar().map(|t| {
                let p = k.invert_point(t);
                Pose::new(p.x, p.y, fastmath::wrap(heading / k.value()))
            })
        } else {
            None
        };
        let next_slot = self.slot_start(slot.saturating_add(1));
        let poll_at = if mine && now < broadcast_at {
            broadcast_at
        } else {
            next_slot
        };
        Output {
            id: self.id,
            slot: Slot(slot),
            period: Period(self.period_of(slot)),
            owner,
            hold_still: mine || self.halted,
            target,
            send,
            switched,
            poll_at,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: ProtocolConfig = ProtocolConfig::new(RobotId(0), Role::Independent, Body::Wheeled);
    const VALID: Result<(), ConfigError> = BASE.validate();

    #[test]
    fn config_validates_every_field() {
        assert_eq!(VALID, Ok(()));
        let cases = [
            (BASE.with_epsilon(0.0), ConfigError::BadGain),
            (BASE.with_epsilon(2.0), ConfigError::BadGain),
            (BASE.with_epsilon(f32::NAN), ConfigError::BadGain),
            (BASE.with_alpha(1.0), ConfigError::BadAlpha),
            (
                BASE.with_slot(Duration::from_millis(100), Duration::from_millis(100)),
                ConfigError::BadSlot,
            ),
            (BASE.with_period_slots(0), ConfigError::BadPeriod),
            (BASE.with_silence_limit(0), ConfigError::BadSilenceLimit),
            (
                ProtocolConfig::new(RobotId(64), Role::Independent, Body::Wheeled),
                ConfigError::BadId,
            ),
        ];
        for (cfg, err) in cases {
            assert_eq!(cfg.validate(), Err(err));
            assert_eq!(Protocol::new(cfg).err(), Some(err));
        }
    }

    #[test]
    fn hostile_values_never_reach_the_target() {
        let mut p = Protocol::new(BASE).unwrap();
        let f = Formation::new(Shape::Line, 3, 1.0).unwrap();
        p.start_in(&f, 0.0, 0.5).unwrap();
        let bad = Observation::at(Pose::new(f32::NAN, f32::INFINITY, 0.0), f32::NAN);
        let out = p.poll(Instant::ZERO, &bad);
        assert!(out.target.is_none_or(|t| t.is_finite()));
        let good = Observation::at(Pose::new(1.0, 2.0, 0.0), 2.0);
        let out = p.poll(Instant::from_millis(10), &good);
        assert!(out.target.is_some_and(|t| t.is_finite()));
        assert_eq!(
            p.command(Instant::ZERO, &f, f32::NAN, 0.5),
            Err(CommandError::BadHeading)
        );
        assert_eq!(
            p.command(Instant::ZERO, &f, 0.0, 2.5),
            Err(CommandError::BadGain)
        );
    }
}
