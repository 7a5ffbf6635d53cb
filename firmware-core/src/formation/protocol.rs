//! The round-robin protocol (eqs. 10-17) as a sans-IO state machine: one [`Protocol`] per robot,
//! told the time, its own estimate and what it received, answering what to do and what to send.
//! See the [module doc](crate::formation) for timing, travel, failures and switching.

use core::fmt;
use core::mem::MaybeUninit;

use crate::config::MAX_ROBOTS;
use crate::formation::assign::Hungarian;
use crate::formation::operator::{Factor, Operator};
use crate::formation::route::Route;
use crate::formation::shape::{Formation, Rotation};
use crate::geometry::{Pose, Vec2, wrap_angle};
use crate::inplace::{init_array, init_fields};
use crate::time::{Duration, Instant};
use protocol::{
    Alpha, Angle, Body, Coord, EventKind, FormationCommand, FormationOffsets, Gain, Heartbeat,
    Length, Message, OFFSETS_PER_MESSAGE, Offset, Period, PoseBroadcast, PoseUncertainty, RobotId,
    Role, Shape, Slot, SlotClaim, Speed, Validity,
};

/// Most messages one [`Protocol::poll`] asks to send.
pub const MAX_SEND: usize = 6;

const NO_PLACE: u8 = u8::MAX;

/// Why a [`ProtocolConfig`] is invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigError {
    /// ε outside (0, 2) (Theorem 1).
    BadGain,
    /// α outside (-1, 1) (Definition 2).
    BadAlpha,
    /// The slot is not longer than the settle time, or not positive.
    BadSlot,
    /// `period_slots` is 0 or more than [`MAX_ROBOTS`].
    BadPeriod,
    /// The silence limit K is 0.
    BadSilenceLimit,
    /// A fixed id at or above [`MAX_ROBOTS`] (only `UNASSIGNED` may be, and claims a slot).
    BadId,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::BadGain => "feedback gain ε must be in (0, 2)",
            Self::BadAlpha => "heterogeneous factor α must be in (-1, 1)",
            Self::BadSlot => "slot length must be positive and longer than the settle time",
            Self::BadPeriod => "period_slots must be in 1..=MAX_ROBOTS",
            Self::BadSilenceLimit => "silence limit K must be at least one slot",
            Self::BadId => "robot id must be below MAX_ROBOTS or UNASSIGNED",
        })
    }
}

impl core::error::Error for ConfigError {}

/// Why [`Protocol::command`] refused a formation switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandError {
    /// ε outside (0, 2).
    BadGain,
    /// The heading is NaN or infinite.
    BadHeading,
    /// The formation's scale or offsets do not fit the wire format.
    NotEncodable,
    /// This robot has no id yet: a dependent robot must claim a slot first.
    Unassigned,
}

impl fmt::Display for CommandError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::BadGain => "feedback gain ε must be in (0, 2)",
            Self::BadHeading => "formation heading must be finite",
            Self::NotEncodable => "formation does not fit the wire format",
            Self::Unassigned => "an unassigned robot cannot issue commands",
        })
    }
}

impl core::error::Error for CommandError {}

/// The protocol's configuration. The timing fields (`slot_length`, `settle`, `period_slots`,
/// `epoch`) must be the same on every robot of a team.
///
/// Build with [`ProtocolConfig::new`] and the `with_*` methods (all `const`), check with
/// [`ProtocolConfig::validate`] ([`Protocol::new`] does).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProtocolConfig {
    /// This robot's id, or [`RobotId::UNASSIGNED`] for a dependent robot that claims one.
    pub id: RobotId,
    /// Independent (navigates, carries the route) or dependent.
    pub role: Role,
    /// The body (sent in heartbeats and claims).
    pub body: Body,
    /// Heterogeneous factor α of Definition 2.
    pub alpha: f32,
    /// Feedback gain ε until a formation command sets another.
    pub epsilon: f32,
    /// Length of one slot.
    pub slot_length: Duration,
    /// How long after its slot starts the owner broadcasts: the time to come to a stop.
    pub settle: Duration,
    /// Slots per period (Definition 4): the team's schedule length, normally its size N.
    pub period_slots: u8,
    /// K: a robot not heard for more than K slots is dropped from the schedule.
    pub silence_limit: u32,
    /// A heartbeat every this many slots (0: none).
    pub heartbeat_every: u32,
    /// Periods between issuing a formation command and its effect.
    pub switch_lead: u32,
    /// A robot in formation re-sends the command in force every this many periods, in its own
    /// slot, for robots that missed it or joined later (0: never).
    pub refresh_periods: u32,
    /// A synchronised robot accepts a resync only within this many slots of its own clock.
    pub resync_window: u32,
    /// An unassigned robot listens this many slots before claiming an id.
    pub listen_slots: u32,
    /// A claimant repeats its claim for this many slots before it takes the id.
    pub claim_slots: u32,
    /// A random number drawn once at boot (the core's `rng`): breaks claim ties.
    pub nonce: u32,
    /// When slot 0 starts on this robot's clock (the first broadcast heard resynchronises).
    pub epoch: Instant,
}

impl ProtocolConfig {
    /// Defaults for a team of four with 0.5 s slots: ε = 0.2, α = 0, settle 100 ms, K = 8,
    /// a heartbeat every slot, switches two periods ahead, refresh every 4 periods.
    pub const fn new(id: RobotId, role: Role, body: Body) -> Self {
        Self {
            id,
            role,
            body,
            alpha: 0.0,
            epsilon: 0.2,
            slot_length: Duration::from_millis(500),
            settle: Duration::from_millis(100),
            period_slots: 4,
            silence_limit: 8,
            heartbeat_every: 1,
            switch_lead: 2,
            refresh_periods: 4,
            resync_window: 4,
            listen_slots: 8,
            claim_slots: 4,
            nonce: 0,
            epoch: Instant::ZERO,
        }
    }

    /// With heterogeneous factor α.
    pub const fn with_alpha(mut self, alpha: f32) -> Self {
        self.alpha = alpha;
        self
    }

    /// With feedback gain ε.
    pub const fn with_epsilon(mut self, epsilon: f32) -> Self {
        self.epsilon = epsilon;
        self
    }

    /// With a slot length and settle time.
    pub const fn with_slot(mut self, slot_length: Duration, settle: Duration) -> Self {
        self.slot_length = slot_length;
        self.settle = settle;
        self
    }

    /// With this many slots per period.
    pub const fn with_period_slots(mut self, n: u8) -> Self {
        self.period_slots = n;
        self
    }

    /// With silence limit K (slots).
    pub const fn with_silence_limit(mut self, k: u32) -> Self {
        self.silence_limit = k;
        self
    }

    /// With a heartbeat every `slots` slots (0: none).
    pub const fn with_heartbeat_every(mut self, slots: u32) -> Self {
        self.heartbeat_every = slots;
        self
    }

    /// With the switch lead in periods.
    pub const fn with_switch_lead(mut self, periods: u32) -> Self {
        self.switch_lead = periods;
        self
    }

    /// With the claim nonce.
    pub const fn with_nonce(mut self, nonce: u32) -> Self {
        self.nonce = nonce;
        self
    }

    /// With the slot clock's epoch.
    pub const fn with_epoch(mut self, epoch: Instant) -> Self {
        self.epoch = epoch;
        self
    }

    /// Checks every field.
    ///
    /// # Errors
    /// The first [`ConfigError`] found.
    pub const fn validate(&self) -> Result<(), ConfigError> {
        if !(self.epsilon > 0.0 && self.epsilon < 2.0) {
            return Err(ConfigError::BadGain);
        }
        if !(self.alpha > -1.0 && self.alpha < 1.0) {
            return Err(ConfigError::BadAlpha);
        }
        if self.settle.micros() < 0 || self.slot_length.micros() <= self.settle.micros() {
            return Err(ConfigError::BadSlot);
        }
        if self.period_slots == 0 || self.period_slots as usize > MAX_ROBOTS {
            return Err(ConfigError::BadPeriod);
        }
        if self.silence_limit == 0 {
            return Err(ConfigError::BadSilenceLimit);
        }
        if self.id.0 != RobotId::UNASSIGNED.0 && self.id.index() >= MAX_ROBOTS {
            return Err(ConfigError::BadId);
        }
        Ok(())
    }
}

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
    /// Broadcasts ignored: duplicates, stale, unknown place, bad values.
    pub ignored: u32,
    /// Slot clock resynchronisations.
    pub resyncs: u32,
    /// Formation switches applied.
    pub switches: u32,
    /// Teammates dropped from the schedule after K silent slots.
    pub drops: u32,
    /// Commands refused on receipt (shape does not build, older than the one in force).
    pub commands_refused: u32,
}

#[derive(Debug, Clone, Copy)]
struct Member {
    /// Slot of the last frame heard.
    heard: Option<u32>,
    /// Slot of the last broadcast applied.
    applied: Option<u32>,
    /// Its x̄ as last broadcast.
    x_bar: Option<Vec2>,
    /// Its place in the formation in force, or NO_PLACE.
    place: u8,
}

impl Member {
    const NEW: Self = Self {
        heard: None,
        applied: None,
        x_bar: None,
        place: NO_PLACE,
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
}

/// One robot's end of the formation protocol. See the [module doc](crate::formation).
#[derive(Debug, Clone)]
pub struct Protocol {
    cfg: ProtocolConfig,
    id: RobotId,
    claim: Option<Claim>,
    clock_base: Instant,
    slot_base: u32,
    synced: bool,
    out_of_window: u8,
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

fn factor_of(alpha: Alpha, q: Validity) -> Factor {
    Operator::new_checked(alpha.alpha())
        .and_then(|op| op.factor(q.q()))
        .unwrap_or(Factor::ONE)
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
            clock_base = cfg.epoch;
            slot_base = 0;
            synced = false;
            out_of_window = 0;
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

    /// The team slot at `now` by this robot's clock.
    // Called from eight places a step, each inlining its 64-bit division: one copy saves ~1 KB of flash.
    #[inline(never)]
    pub fn slot_at(&self, now: Instant) -> u32 {
        let t = self.cfg.slot_length.micros().max(1);
        let n = (now.micros().saturating_sub(self.clock_base.micros())).div_euclid(t);
        (self.slot_base as i64)
            .saturating_add(n)
            .clamp(0, u32::MAX as i64) as u32
    }

    // As slot_at: a few calls a step, one copy.
    #[inline(never)]
    fn slot_start(&self, slot: u32) -> Instant {
        let t = self.cfg.slot_length.micros();
        let k = slot as i64 - self.slot_base as i64;
        Instant::from_micros(self.clock_base.micros().saturating_add(k.saturating_mul(t)))
    }

    fn period_of(&self, slot: u32) -> u32 {
        slot / self.cfg.period_slots as u32
    }

    fn live(&self, id: usize, slot: u32) -> bool {
        if id == self.id.index() {
            return true;
        }
        match self.members.get(id).and_then(|m| m.heard) {
            Some(h) => slot.saturating_sub(h) <= self.cfg.silence_limit,
            None => false,
        }
    }

    /// Whose slot `slot` is: the j-th live robot with a place (ascending id), j = slot mod
    /// period_slots; `None` for an idle slot or without a formation.
    pub fn owner_of(&self, slot: u32) -> Option<RobotId> {
        self.active.as_ref()?;
        let j = (slot % self.cfg.period_slots as u32) as usize;
        let mut rank = 0;
        for (id, m) in self.members.iter().enumerate() {
            if m.place != NO_PLACE && self.live(id, slot) {
                if rank == j {
                    return Some(RobotId(id as u8));
                }
                rank += 1;
            }
        }
        None
    }

    /// This robot's factor from the *quantised* q and α it broadcasts, so that its own x̄ is
    /// exactly the x̄ its teammates compute for it (an unquantised α would differ by up to
    /// 1/256 · |x|: 10 cm at 25 m from the origin).
    fn own_factor(&self, obs: &Observation) -> Factor {
        factor_of(alpha_code(self.cfg.alpha), validity_code(obs.validity))
    }

    /// The route's contribution in one slot for an independent robot whose centre estimate is
    /// `z` = x̄ - f: towards the route point d ahead of z's projection, at most d long, once per
    /// slot (zero for dependent robots, without a route, halted, or already taken this slot).
    fn route_step(&mut self, z: Vec2, slot: u32) -> Vec2 {
        if self.cfg.role != Role::Independent || self.halted {
            return Vec2::zeros();
        }
        let Some(t) = self.travel.as_mut() else {
            return Vec2::zeros();
        };
        if t.applied.is_some_and(|a| a >= slot) || !(z.x.is_finite() && z.y.is_finite()) {
            return Vec2::zeros();
        }
        t.applied = Some(slot);
        t.progress = t.progress.max(t.route.project(z)).min(t.route.length());
        let carrot = t.route.at(t.progress + t.step);
        let d = carrot - z;
        let n = d.norm();
        if n > t.step && n > 0.0 {
            d * (t.step / n)
        } else {
            d
        }
    }

    /// Starts carrying the formation along `route` at `speed` m/s (independent robots; a
    /// dependent robot ignores it). The route is the path of the formation's centre: once per
    /// slot the robot adds to its target a step of at most d = speed · slot_length towards the
    /// route point d ahead of where its own centre estimate x̄_i - f_i projects. At the route's
    /// end the step pulls to the last waypoint, so the team comes to rest there.
    /// Speed is clamped to [0, 8] m/s; NaN stops.
    pub fn start_route(&mut self, route: Route, speed: f32) {
        let speed = if speed.is_nan() {
            0.0
        } else {
            speed.clamp(0.0, 8.0)
        };
        self.travel = Some(Travel {
            route,
            step: speed * self.cfg.slot_length.secs_f32(),
            progress: 0.0,
            applied: None,
        });
    }

    /// Changes the route speed of a journey under way (the Controller scales it by the team's
    /// share of independent robots, which carry the route).
    pub fn set_route_speed(&mut self, speed: f32) {
        if let Some(t) = self.travel.as_mut() {
            let speed = if speed.is_nan() {
                0.0
            } else {
                speed.clamp(0.0, 8.0)
            };
            t.step = speed * self.cfg.slot_length.secs_f32();
        }
    }

    /// Stops travelling (the target stays where it is).
    pub fn stop_route(&mut self) {
        self.travel = None;
    }

    /// Arc length along the route reached by this robot's centre estimate (0 without a route).
    pub fn route_progress(&self) -> f32 {
        self.travel.as_ref().map_or(0.0, |t| t.progress)
    }

    /// Issues a formation switch: `formation` at `heading` with gain `epsilon`, effective
    /// `switch_lead` periods from now. The command is repeated every slot until then.
    ///
    /// # Errors
    /// [`CommandError`].
    pub fn command(
        &mut self,
        now: Instant,
        formation: &Formation,
        heading: f32,
        epsilon: f32,
    ) -> Result<FormationCommand, CommandError> {
        if self.id == RobotId::UNASSIGNED {
            return Err(CommandError::Unassigned);
        }
        let gain = Gain::from_epsilon(epsilon).map_err(|_| CommandError::BadGain)?;
        if !(epsilon > 0.0 && epsilon < 2.0) {
            return Err(CommandError::BadGain);
        }
        let heading = Angle::from_rad(heading).map_err(|_| CommandError::BadHeading)?;
        let scale = if formation.shape() == Shape::Custom {
            Length::from_m(0.0)
        } else {
            Length::from_m(formation.scale())
        }
        .map_err(|_| CommandError::NotEncodable)?;
        let mut offsets = heapless::Vec::new();
        for f in formation.offsets() {
            if Coord::from_m(f.x).is_err() || Coord::from_m(f.y).is_err() {
                return Err(CommandError::NotEncodable);
            }
            // Offsets travel at 1 mm: use the quantised value locally too, as receivers will.
            let q = Vec2::new(
                Coord::from_m(f.x).map_or(0.0, Coord::m),
                Coord::from_m(f.y).map_or(0.0, Coord::m),
            );
            offsets
                .push(Some(q))
                .map_err(|_| CommandError::NotEncodable)?;
        }
        let slot = self.slot_at(now);
        let newest = self
            .pending
            .as_ref()
            .map(|p| p.command)
            .or(self.active.as_ref().map(|a| a.command));
        let id = newest.map_or(0, |c| c.id.wrapping_add(1));
        let min_eff = newest.map_or(0, |c| c.effective_period.0.saturating_add(1));
        let effective = self
            .period_of(slot)
            .saturating_add(self.cfg.switch_lead.max(1))
            .max(min_eff);
        let command = FormationCommand {
            id,
            shape: formation.shape(),
            scale,
            heading,
            gain,
            effective_period: Period(effective),
            members: formation.len() as u8,
        };
        self.pending = Some(Pending {
            command,
            offsets,
            issuer: true,
        });
        Ok(command)
    }

    /// Starts in `formation` at once, without a command (every robot of a team configured
    /// alike at boot): places by id (robot i takes place i, the paper's fixed indices).
    ///
    /// # Errors
    /// [`CommandError`] as for [`Protocol::command`].
    pub fn start_in(
        &mut self,
        formation: &Formation,
        heading: f32,
        epsilon: f32,
    ) -> Result<(), CommandError> {
        let gain = Gain::from_epsilon(epsilon).map_err(|_| CommandError::BadGain)?;
        let heading = Angle::from_rad(heading).map_err(|_| CommandError::BadHeading)?;
        let scale = Length::from_m(formation.scale()).map_err(|_| CommandError::NotEncodable)?;
        let command = FormationCommand {
            id: 0,
            shape: formation.shape(),
            scale,
            heading,
            gain,
            effective_period: Period(0),
            members: formation.len() as u8,
        };
        for (i, m) in self.members.iter_mut().enumerate() {
            m.place = if i < formation.len() {
                i as u8
            } else {
                NO_PLACE
            };
        }
        self.active = Some(Active {
            command,
            formation: formation.clone(),
            rotation: Rotation::new(heading.rad()),
            epsilon: gain.epsilon(),
        });
        Ok(())
    }

    /// Handles, then polls: the whole step for a list of received messages.
    pub fn step(
        &mut self,
        now: Instant,
        obs: &Observation,
        inbox: &[(RobotId, Message)],
    ) -> Output {
        for (sender, message) in inbox {
            self.handle(now, obs, *sender, message);
        }
        self.poll(now, obs)
    }

    /// Handles one received (authenticated, decoded) message from `sender`.
    pub fn handle(&mut self, now: Instant, obs: &Observation, sender: RobotId, message: &Message) {
        if let Message::SlotClaim(claim) = message {
            self.handle_claim(now, claim);
            return;
        }
        let Some(idx) =
            (sender.index() < MAX_ROBOTS && sender != self.id).then_some(sender.index())
        else {
            return;
        };
        match message {
            Message::Pose(p) => self.handle_pose(now, obs, idx, p),
            Message::Heartbeat(h) => {
                let slot = self.slot_at(now);
                if self.plausible(h.slot.0, slot) {
                    self.hear(idx, slot);
                }
            }
            Message::Formation(c) => {
                let slot = self.slot_at(now);
                self.hear(idx, slot);
                self.handle_command(c);
            }
            Message::FormationOffsets(o) => self.handle_offsets(o),
            Message::Event(e) => match e.kind {
                EventKind::Halt => self.halted = true,
                EventKind::Resume => self.halted = false,
                EventKind::GoalReached => self.stop_route(),
                _ => {}
            },
            Message::SlotClaim(_) => {}
        }
        // A claimant that hears its wanted id in use backs off.
        if let Some(Claim::Claiming { wanted, .. }) = self.claim
            && wanted as usize == idx
        {
            self.restart_claim(self.slot_at(now));
        }
    }

    fn plausible(&self, theirs: u32, mine: u32) -> bool {
        !self.synced || theirs.abs_diff(mine) <= self.cfg.resync_window
    }

    fn hear(&mut self, idx: usize, slot: u32) {
        let joined = !self.live(idx, slot);
        if let Some(m) = self.members.get_mut(idx) {
            m.heard = Some(slot);
        }
        if joined {
            self.give_place(idx);
        }
    }

    /// A robot without a place that joins a formation takes the lowest free place.
    fn give_place(&mut self, idx: usize) {
        let Some(active) = self.active.as_ref() else {
            return;
        };
        if self.members.get(idx).is_none_or(|m| m.place != NO_PLACE) {
            return;
        }
        let n = active.formation.len();
        let free = (0..n).find(|&p| self.members.iter().all(|m| m.place as usize != p));
        if let (Some(p), Some(m)) = (free, self.members.get_mut(idx)) {
            m.place = p as u8;
        }
    }

    fn handle_pose(&mut self, now: Instant, obs: &Observation, idx: usize, p: &PoseBroadcast) {
        let mine = self.slot_at(now);
        let theirs = p.slot.0;
        if !self.plausible(theirs, mine) {
            // A robot whose own clock went wrong follows the team after three strikes.
            self.out_of_window = self.out_of_window.saturating_add(1);
            if self.out_of_window < 3 {
                self.stats.ignored = self.stats.ignored.saturating_add(1);
                return;
            }
        }
        self.out_of_window = 0;
        // Resynchronise: the sender broadcast `settle` after its slot began, so slot `theirs`
        // began at most at (now - settle); radio latency and both robots' control steps only
        // make a frame look late. So: a frame that shows the sender's clock *ahead* of ours
        // always moves ours forward; one that looks late by less than `settle` is latency and
        // changes nothing (else every slot would stretch by the latency, team-wide); one later
        // than that means our clock runs ahead, and we follow the sender.
        let observed = now - self.cfg.settle;
        let error = observed.micros() - self.slot_start(theirs).micros();
        if !self.synced || error < 0 || error > self.cfg.settle.micros() {
            self.clock_base = observed;
            self.slot_base = theirs;
            self.stats.resyncs = self.stats.resyncs.saturating_add(1);
        }
        self.synced = true;
        self.hear(idx, theirs);
        self.last_pose_heard = Some(theirs);
        let x_bar_r = factor_of(p.alpha, p.validity).apply_point(Vec2::new(p.x.m(), p.y.m()));
        let Some(m) = self.members.get_mut(idx) else {
            return;
        };
        m.x_bar = Some(x_bar_r);
        if m.applied.is_some_and(|a| a >= theirs) {
            self.stats.ignored = self.stats.ignored.saturating_add(1);
            return;
        }
        m.applied = Some(theirs);
        let place_r = m.place;
        let Some(active) = self.active.as_ref() else {
            return;
        };
        let (Some(f_r), Some(f_i)) = (
            active
                .formation
                .world_offset(place_r as usize, &active.rotation),
            self.place_of(self.id)
                .and_then(|p| active.formation.world_offset(p, &active.rotation)),
        ) else {
            self.stats.ignored = self.stats.ignored.saturating_add(1);
            return;
        };
        if !obs.estimate.is_finite() {
            self.stats.ignored = self.stats.ignored.saturating_add(1);
            return;
        }
        // Eq. 10 with position feedback: x̄_i from the current estimate.
        let x_bar_i = self.own_factor(obs).apply_point(obs.estimate.position());
        let new = x_bar_i + ((x_bar_r - f_r) - (x_bar_i - f_i)) * active.epsilon;
        let new = new + self.route_step(new - f_i, theirs);
        if new.x.is_finite() && new.y.is_finite() {
            self.base = Some(new);
            self.stats.updates = self.stats.updates.saturating_add(1);
        }
    }

    fn handle_command(&mut self, c: &FormationCommand) {
        if self.active.as_ref().is_some_and(|a| {
            a.command.id == c.id || a.command.effective_period.0 >= c.effective_period.0
        }) {
            return; // the one in force, or an older one relayed late
        }
        if self.pending.as_ref().is_some_and(|p| p.command.id == c.id) {
            return; // a repeat
        }
        if c.members == 0 || c.members as usize > MAX_ROBOTS {
            self.stats.commands_refused = self.stats.commands_refused.saturating_add(1);
            return;
        }
        let mut offsets = heapless::Vec::new();
        for _ in 0..c.members {
            let _ = offsets.push(None);
        }
        let pending = Pending {
            command: *c,
            offsets,
            issuer: false,
        };
        if c.shape != Shape::Custom && pending.complete().is_none() {
            self.stats.commands_refused = self.stats.commands_refused.saturating_add(1);
            return;
        }
        self.pending = Some(pending);
    }

    fn handle_offsets(&mut self, o: &FormationOffsets) {
        let Some(p) = self.pending.as_mut() else {
            return;
        };
        if p.command.id != o.id || p.command.shape != Shape::Custom {
            return;
        }
        for (k, off) in o.offsets.iter().enumerate() {
            if let Some(slot) = p.offsets.get_mut(o.first as usize + k) {
                *slot = Some(Vec2::new(off.x.m(), off.y.m()));
            }
        }
    }

    fn handle_claim(&mut self, now: Instant, claim: &SlotClaim) {
        let slot = self.slot_at(now);
        if slot.saturating_sub(claim.slot.0) > self.cfg.silence_limit {
            return; // stale
        }
        if let Some(Claim::Claiming { wanted, .. }) = self.claim
            && claim.wanted.0 == wanted
            && claim.nonce < self.cfg.nonce
        {
            self.restart_claim(slot);
        }
    }

    fn restart_claim(&mut self, slot: u32) {
        self.claim = Some(Claim::Listening {
            until: slot.saturating_add(1 + self.cfg.nonce % 4),
        });
    }

    /// Whether the switch to `pending` is due in `period`, and its formation when it is.
    fn switch_if_due(&mut self, slot: u32) -> bool {
        let period = self.period_of(slot);
        let Some(p) = self.pending.as_ref() else {
            return false;
        };
        if p.command.effective_period.0 > period {
            return false;
        }
        let Some(formation) = p.complete() else {
            return false; // custom offsets still missing: switch late, when they arrive
        };
        if self.active.is_none() && self.team_in_formation(slot) && !self.heard_everyone(slot) {
            return false; // a joiner infers the places: wait for a period of broadcasts
        }
        let command = p.command;
        let rotation = Rotation::new(command.heading.rad());
        self.assign(&formation, &rotation, slot);
        self.active = Some(Active {
            command,
            formation,
            rotation,
            epsilon: command.gain.epsilon(),
        });
        self.pending = None;
        self.stats.switches = self.stats.switches.saturating_add(1);
        true
    }

    /// Whether teammates have been broadcasting poses lately (they hold a formation).
    fn team_in_formation(&self, slot: u32) -> bool {
        self.last_pose_heard
            .is_some_and(|h| slot.saturating_sub(h) <= self.cfg.silence_limit)
    }

    /// Whether every live teammate's pose was heard within the last period.
    fn heard_everyone(&self, slot: u32) -> bool {
        let window = self.cfg.period_slots as u32 + 1;
        self.members.iter().enumerate().all(|(id, m)| {
            id == self.id.index()
                || !self.live(id, slot)
                || m.applied.is_some_and(|a| slot.saturating_sub(a) <= window)
        })
    }

    /// Places for a new formation. Shared information, the same on every robot that followed
    /// the team: the formation in force (offsets, heading), the places held in it (by id) and
    /// the new command. From that, the least-travel assignment (Hungarian, cost = distance
    /// between a robot's old place and a new place, both centred, in the world frame).
    fn assign(&mut self, new: &Formation, rotation: &Rotation, slot: u32) {
        let mut rows: heapless::Vec<u8, MAX_ROBOTS> = heapless::Vec::new();
        let mut out = [None; MAX_ROBOTS];
        if let Some(old) = self.active.as_ref() {
            for (id, m) in self.members.iter().enumerate() {
                if m.place != NO_PLACE {
                    let _ = rows.push(id as u8);
                }
            }
            let members = &self.members;
            let cost = |r: usize, c: usize| {
                let from = rows
                    .get(r)
                    .and_then(|&id| members.get(id as usize))
                    .and_then(|m| old.formation.world_offset(m.place as usize, &old.rotation))
                    .unwrap_or_else(Vec2::zeros);
                let to = new.world_offset(c, rotation).unwrap_or_else(Vec2::zeros);
                (from - to).norm()
            };
            if self
                .hungarian
                .solve(rows.len(), new.len(), cost, &mut out)
                .is_err()
            {
                out = [None; MAX_ROBOTS];
                for (r, o) in out.iter_mut().enumerate().take(rows.len().min(new.len())) {
                    *o = Some(r);
                }
            }
        } else if self.team_in_formation(slot) {
            // Joining a team already in formation: infer its places from where it is.
            self.infer(new, rotation, slot, &mut rows, &mut out);
        } else {
            // The first formation: the paper's fixed indices, the k-th live id at place k
            // (robot i at place i for ids 0..N).
            for id in 0..MAX_ROBOTS {
                if self.live(id, slot) && rows.len() < new.len() {
                    let k = rows.len();
                    let _ = rows.push(id as u8);
                    out[k] = Some(k);
                }
            }
        }
        for m in self.members.iter_mut() {
            m.place = NO_PLACE;
        }
        for (r, o) in out.iter().enumerate().take(rows.len()) {
            if let (Some(c), Some(&id)) = (o, rows.get(r))
                && let Some(m) = self.members.get_mut(id as usize)
            {
                m.place = *c as u8;
            }
        }
        // Live robots left without a place (joined since) take the free ones, by id.
        for id in 0..MAX_ROBOTS {
            if self.live(id, slot) && self.members[id].place == NO_PLACE {
                let free =
                    (0..new.len()).find(|&p| self.members.iter().all(|m| m.place as usize != p));
                if let Some(p) = free {
                    self.members[id].place = p as u8;
                }
            }
        }
    }

    /// Hungarian between the robots heard (their last broadcast x̄) and the places.
    fn infer(
        &mut self,
        new: &Formation,
        rotation: &Rotation,
        slot: u32,
        rows: &mut heapless::Vec<u8, MAX_ROBOTS>,
        out: &mut [Option<usize>; MAX_ROBOTS],
    ) {
        for (id, m) in self.members.iter().enumerate() {
            if m.x_bar.is_some() && id != self.id.index() && self.live(id, slot) {
                let _ = rows.push(id as u8);
            }
        }
        let Some(anchor) = rows
            .first()
            .and_then(|&id| self.members.get(id as usize))
            .and_then(|m| m.x_bar)
        else {
            return;
        };
        // The centre c is unknown (places may be empty): anchor the first robot heard on each
        // place in turn, c = x̄_0 - f_p, and keep the assignment of least total residual. For a
        // team in formation the right anchor leaves residuals of almost zero and any wrong one
        // at least a spacing. N Hungarians: O(N⁴), once, when a robot joins.
        let mut best = f32::INFINITY;
        let mut trial = [None; MAX_ROBOTS];
        for p in 0..new.len() {
            let centre = anchor - new.world_offset(p, rotation).unwrap_or_else(Vec2::zeros);
            let members = &self.members;
            let cost = |r: usize, c: usize| {
                let x = rows
                    .get(r)
                    .and_then(|&id| members.get(id as usize))
                    .and_then(|m| m.x_bar)
                    .unwrap_or(centre);
                let f = new.world_offset(c, rotation).unwrap_or_else(Vec2::zeros);
                (x - centre - f).norm()
            };
            match self
                .hungarian
                .solve(rows.len(), new.len(), cost, &mut trial)
            {
                Ok(total) if total < best => {
                    best = total;
                    *out = trial;
                }
                _ => {}
            }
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
            if let Some(pose) = self.pose_message(slot, obs) {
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
                Pose::new(p.x, p.y, wrap_angle(heading / k.value()))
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

    fn count_drops(&mut self, slot: u32) {
        let k = self.cfg.silence_limit;
        for m in self.members.iter() {
            if m.heard
                .is_some_and(|h| slot.saturating_sub(h) == k.saturating_add(1))
            {
                self.stats.drops = self.stats.drops.saturating_add(1);
            }
        }
    }

    fn run_claim(&mut self, slot: u32, send: &mut heapless::Vec<Message, MAX_SEND>) {
        match self.claim {
            None => {}
            Some(Claim::Listening { until }) if slot >= until => {
                let wanted =
                    (0..MAX_ROBOTS).find(|&id| !self.live(id, slot) || id == self.id.index());
                match wanted {
                    Some(w) if w < MAX_ROBOTS && self.id == RobotId::UNASSIGNED => {
                        self.claim = Some(Claim::Claiming {
                            wanted: w as u8,
                            until: slot.saturating_add(self.cfg.claim_slots),
                        });
                        self.send_claim(slot, w as u8, send);
                    }
                    _ => self.restart_claim(slot),
                }
            }
            Some(Claim::Listening { .. }) => {}
            Some(Claim::Claiming { wanted, until }) => {
                if slot >= until {
                    self.id = RobotId(wanted);
                    self.claim = None;
                    self.give_place(wanted as usize);
                } else {
                    self.send_claim(slot, wanted, send);
                }
            }
        }
    }

    fn send_claim(&self, slot: u32, wanted: u8, send: &mut heapless::Vec<Message, MAX_SEND>) {
        let _ = send.push(Message::SlotClaim(SlotClaim {
            nonce: self.cfg.nonce,
            slot: Slot(slot),
            wanted: RobotId(wanted),
            role: self.cfg.role,
            body: self.cfg.body,
        }));
    }

    fn heartbeat(&self, slot: u32, obs: &Observation, send: &mut heapless::Vec<Message, MAX_SEND>) {
        let every = self.cfg.heartbeat_every;
        if every == 0 || !slot.is_multiple_of(every) {
            return;
        }
        let (Ok(x), Ok(y), Ok(vx), Ok(vy)) = (
            Coord::from_m(obs.estimate.x),
            Coord::from_m(obs.estimate.y),
            Speed::from_m_s(obs.velocity.x),
            Speed::from_m_s(obs.velocity.y),
        ) else {
            return;
        };
        let _ = send.push(Message::Heartbeat(Heartbeat {
            slot: Slot(slot),
            x,
            y,
            vx,
            vy,
            role: self.cfg.role,
            body: self.cfg.body,
        }));
    }

    fn pose_message(&self, slot: u32, obs: &Observation) -> Option<PoseBroadcast> {
        Some(PoseBroadcast {
            slot: Slot(slot),
            x: Coord::from_m(obs.estimate.x).ok()?,
            y: Coord::from_m(obs.estimate.y).ok()?,
            theta: Angle::from_rad(obs.estimate.theta).ok()?,
            validity: validity_code(obs.validity),
            alpha: alpha_code(self.cfg.alpha),
            uncertainty: obs.uncertainty,
        })
    }

    /// In its own slot a robot relays the pending command once, and every `refresh_periods`
    /// periods the command in force.
    fn relay(&mut self, slot: u32, send: &mut heapless::Vec<Message, MAX_SEND>) {
        if self.pending.as_ref().is_some_and(|p| !p.issuer) {
            self.repeat_pending(send);
            return;
        }
        let every = self.cfg.refresh_periods;
        if every != 0
            && self.period_of(slot).is_multiple_of(every)
            && let Some(a) = self.active.as_ref()
            && self.pending.is_none()
        {
            let _ = send.push(Message::Formation(a.command));
            if a.command.shape == Shape::Custom {
                let offsets: heapless::Vec<Option<Vec2>, MAX_ROBOTS> =
                    a.formation.offsets().iter().map(|&f| Some(f)).collect();
                let id = a.command.id;
                self.push_offsets(id, &offsets, send);
            }
        }
    }

    fn repeat_pending(&mut self, send: &mut heapless::Vec<Message, MAX_SEND>) {
        let Some(p) = self.pending.as_ref() else {
            return;
        };
        let _ = send.push(Message::Formation(p.command));
        if p.command.shape == Shape::Custom {
            let offsets = p.offsets.clone();
            let id = p.command.id;
            self.push_offsets(id, &offsets, send);
        }
    }

    /// Custom offsets, two a frame, as many frames as fit this step, rotating through them.
    fn push_offsets(
        &mut self,
        id: u8,
        offsets: &[Option<Vec2>],
        send: &mut heapless::Vec<Message, MAX_SEND>,
    ) {
        let chunks = offsets.len().div_ceil(OFFSETS_PER_MESSAGE);
        if chunks == 0 {
            return;
        }
        for _ in 0..chunks {
            if send.is_full() {
                break;
            }
            let c = self.offsets_cursor as usize % chunks;
            self.offsets_cursor = ((c + 1) % chunks) as u8;
            let first = c * OFFSETS_PER_MESSAGE;
            let mut list = heapless::Vec::new();
            for f in offsets.iter().skip(first).take(OFFSETS_PER_MESSAGE) {
                let f = f.unwrap_or_else(Vec2::zeros);
                if let (Ok(x), Ok(y)) = (Coord::from_m(f.x), Coord::from_m(f.y)) {
                    let _ = list.push(Offset { x, y });
                }
            }
            let _ = send.push(Message::FormationOffsets(FormationOffsets {
                id,
                first: first as u8,
                offsets: list,
            }));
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
