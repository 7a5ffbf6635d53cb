//! The protocol's configuration and its errors.

use super::*;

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
    /// The body's radius (sent in heartbeats, for teammates to avoid it).
    pub radius: Radius,
    /// The body's top speed (sent in heartbeats: how far it can have moved since).
    pub top_speed: TopSpeed,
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
            radius: Radius::from_code(0),
            top_speed: TopSpeed::from_code(0),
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

    /// With the body's radius and top speed as the heartbeats send them (rounded up to the
    /// wire's codes, saturating at the largest: 2.55 m, 5.1 m/s).
    pub fn with_footprint(mut self, radius_m: f32, top_speed_m_s: f32) -> Self {
        self.radius = Radius::from_m(radius_m).unwrap_or(Radius::from_code(u8::MAX));
        self.top_speed = TopSpeed::from_m_s(top_speed_m_s).unwrap_or(TopSpeed::from_code(u8::MAX));
        self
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

    /// Checks every field; ε must be in (0, 2), the gains for which Theorem 1 proves convergence
    /// (proof in the module doc of [`crate::formation::math`]).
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
