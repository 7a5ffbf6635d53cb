//! The Controller's configuration: one struct of everything a robot is, built with `with_*`
//! methods from [`ControllerConfig::new`] and checked as a whole by [`ControllerConfig::validate`].

use core::fmt;

use crate::avoidance::perception::ExtractParams;
use crate::avoidance::{AvoiderParams, Obstacle, TrackerParams};
use crate::config::MAX_OBSTACLES;
use crate::formation::{ConfigError as ProtocolConfigError, ProtocolConfig};
use crate::geometry::Pose;
use crate::localization::{ConfigError as FilterConfigError, FilterConfig, LandmarkMap};
use crate::motion::{
    BodyController, BodyLimits, Gains, LeggedLimits, LeggedSpec, WheeledLimits, WheeledSpec,
};

/// A body as specified; [`BodySpec::limits`] validates it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BodySpec {
    /// A differential drive.
    Wheeled(WheeledSpec),
    /// A legged body.
    Legged(LeggedSpec),
}

impl BodySpec {
    /// The validated limits.
    ///
    /// # Errors
    /// [`ConfigError::Body`] naming the offending field.
    pub fn limits(&self) -> Result<BodyLimits, ConfigError> {
        match self {
            BodySpec::Wheeled(s) => WheeledLimits::new_checked(*s).map(BodyLimits::Wheeled),
            BodySpec::Legged(s) => LeggedLimits::new_checked(*s).map(BodyLimits::Legged),
        }
        .map_err(|e| ConfigError::Body(e.field))
    }

    /// The top speed over ground, m/s: what teammates may assume it moves at most.
    pub fn top_speed(&self) -> f32 {
        match self {
            BodySpec::Wheeled(s) => s.max_speed,
            BodySpec::Legged(s) => crate::fastmath::sqrt(s.max_vx * s.max_vx + s.max_vy * s.max_vy),
        }
    }

    /// The protocol's name for it.
    pub fn kind(&self) -> Body {
        match self {
            BodySpec::Wheeled(_) => Body::Wheeled,
            BodySpec::Legged(_) => Body::Legged,
        }
    }
}
use crate::time::Duration;
use protocol::{Body, RobotId, Role, Shape, TeamKey};

/// Where a robot's pose estimate comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Localization {
    /// The particle filter of Section 2.2, started from a known pose (with this spread: position
    /// σ metres, heading σ radians) or, with `None`, anywhere in the filter's bounds.
    Filter {
        /// Known start pose and its spread, or unknown.
        start: Option<(Pose, f32, f32)>,
    },
    /// An external tracker (motion capture, UWB) hands the pose in every step
    /// ([`crate::controller::Inputs::external_pose`]); the filter does not run. The paper's
    /// formation simulations assume exactly this.
    External,
}

/// Which sightings the robot uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sees {
    /// Static landmarks of the map (independent robots).
    pub landmarks: bool,
    /// Sequenced-colour markers on teammates (range only, far).
    pub sequenced_colour: bool,
    /// Single-colour markers on teammates (range and bearing, near).
    pub single_colour: bool,
    /// Localize on dependent teammates' markers too, not only on independent ones' (`false`:
    /// the paper's dependent robots). Eq. 4 takes a teammate's marker as a landmark at its
    /// broadcast belief, weighed by the belief's covariance, so a teammate counts as much as it
    /// is sure, whatever its role. Either way the robot avoids every teammate it sees.
    pub dependent_markers: bool,
}

impl Sees {
    /// What an independent robot uses: the map's landmarks.
    pub const INDEPENDENT: Self = Self {
        landmarks: true,
        sequenced_colour: false,
        single_colour: false,
        dependent_markers: false,
    };
    /// What a dependent robot uses: its teammates' markers, both kinds, every teammate's.
    pub const DEPENDENT: Self = Self {
        landmarks: false,
        sequenced_colour: true,
        single_colour: true,
        dependent_markers: true,
    };
}

/// The corridor behaviour of the paper's Section 4.2: switch to single file at a narrow passage,
/// and back once the last robot is through.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassagePolicy {
    /// Look for narrow passages in the range scan (independent robots with a laser). Needs the
    /// `corridor` feature: without it [`ControllerConfig::validate`] refuses `true`
    /// ([`ConfigError::NotBuilt`]), and [`PassagePolicy::DEFAULT`] has it off.
    pub detect: bool,
    /// How far ahead to look, metres.
    pub lookahead_m: f32,
    /// A passage is narrow when its free width is below the formation's width across the
    /// direction of travel plus this, metres (room for the robots' bodies and margins).
    pub clearance_m: f32,
    /// The formation to pass it in (the paper's "line": single file, our [`Shape::Column`]).
    pub shape: Shape,
    /// Its spacing, metres.
    pub scale_m: f32,
    /// A robot is through when it is this far past the passage's centre along the route, metres.
    pub past_m: f32,
}

impl PassagePolicy {
    /// Detection on (off when the `corridor` feature is not built), 4 m look-ahead, single file
    /// at 1 m spacing.
    pub const DEFAULT: Self = Self {
        detect: cfg!(feature = "corridor"),
        lookahead_m: 4.0,
        clearance_m: 0.8,
        shape: Shape::Column,
        scale_m: 1.0,
        past_m: 1.0,
    };
}

/// How teammates are placed among the obstacles (see the `obstacles` module of the Controller):
/// by what this robot senses of them first, by their heartbeats only where it senses nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeammateAvoidance {
    /// k of the inflation of a heartbeat-only teammate's disc, k·√(σ_me² + σ_them²), and of the
    /// association gate: the error of the believed gap between two robots along the line that
    /// joins them is the difference of two independent position errors, a normal variable of that
    /// σ (each worst-axis σ bounds its projection); k = 2 covers 97.7 % of it on the side that
    /// matters.
    pub sigma_k: f32,
    /// The most that inflation adds, metres: the safety margin's own size, so that a teammate's
    /// clearance at most doubles. A teammate whose σ is larger (or unknown) is placed no better
    /// by its heartbeat, and a disc grown further pushes the formation's neighbouring targets
    /// away (the team no longer converges); this robot's laser, camera and bumpers take over.
    pub inflation_cap_m: f32,
    /// Slack of the association gate beyond k·σ, metres: a fitted centre's error plus a
    /// heartbeat's extrapolation error over its age.
    pub association_slack_m: f32,
    /// How far a scan cluster's radius may differ from a teammate's body and still be that
    /// teammate, metres, beyond the beam spacing at the cluster's range.
    pub size_tolerance_m: f32,
    /// How long a teammate is placed where it was last seen (laser cluster, camera marker,
    /// touch) before its heartbeat places it again.
    pub seen_memory: Duration,
}

impl TeammateAvoidance {
    /// k = 2, inflation at most 0.1 m (the default safety margin), a 0.15 m association slack, 6 cm of size tolerance, and
    /// half a second of memory (two laser scans at 5 Hz, five camera frames).
    pub const DEFAULT: Self = Self {
        sigma_k: 2.0,
        inflation_cap_m: 0.1,
        association_slack_m: 0.15,
        size_tolerance_m: 0.06,
        seen_memory: Duration::from_millis(500),
    };
}

/// What the robot does after a touch (see the `contact` module of the Controller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPolicy {
    /// How far it backs off along the contact normal before it goes on, metres.
    pub backoff_m: f32,
    /// At what speed, m/s.
    pub backoff_speed: f32,
    /// A second contact with the same body within this long is reported.
    pub repeat_window: Duration,
    /// This many contacts with one body within the window, or a contact that backing off does
    /// not clear, make the robot pinned: it reports it and stops pushing.
    pub pinned_after: u8,
    /// How long the place of a touch is avoided as measured (times the contacts with it in the
    /// repeat window). A touched teammate's correction is kept until the next touch of it.
    pub memory: Duration,
    /// How far a bumper reading's bearing may be from the touch's, radians: half a segment of
    /// the bumper ring (a reading names the middle of the segment pressed). A touched teammate's
    /// corrected disc grows by what that error makes of its place, (R_me + R_them)·sin of it.
    pub bearing_error_rad: f32,
}

impl ContactPolicy {
    /// Back off 0.2 m at 0.15 m/s; repeats within 10 s are reported, three make a pinned robot;
    /// a touched place is remembered for 3 s; bumpers of eight segments round the body (π/8).
    pub const DEFAULT: Self = Self {
        backoff_m: 0.2,
        backoff_speed: 0.15,
        repeat_window: Duration::from_secs(10),
        pinned_after: 3,
        memory: Duration::from_secs(3),
        bearing_error_rad: core::f32::consts::FRAC_PI_8,
    };
}

/// Why a configuration was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConfigError {
    /// The formation protocol's part.
    Protocol(ProtocolConfigError),
    /// The particle filter's part.
    Filter(FilterConfigError),
    /// The avoider's part (the field it names).
    Avoider(&'static str),
    /// The body's limits (the field it names).
    Body(&'static str),
    /// A field of the Controller's own.
    Field(&'static str),
    /// The config asks for something this build leaves out: the cargo feature it names.
    NotBuilt(&'static str),
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::Protocol(e) => write!(f, "formation protocol: {e}"),
            ConfigError::Filter(e) => write!(f, "particle filter: {e}"),
            ConfigError::Avoider(field) => write!(f, "avoider: bad {field}"),
            ConfigError::Body(field) => write!(f, "body limits: bad {field}"),
            ConfigError::Field(field) => write!(f, "controller: bad {field}"),
            ConfigError::NotBuilt(feature) => {
                write!(
                    f,
                    "controller: built without firmware-core's `{feature}` feature"
                )
            }
        }
    }
}

impl core::error::Error for ConfigError {}

/// Everything one robot is.
#[derive(Debug, Clone)]
pub struct ControllerConfig {
    /// Slot timing, ε, α, id and role (the id is [`RobotId::UNASSIGNED`] for a dependent robot
    /// that claims one).
    pub protocol: ProtocolConfig,
    /// The body's limits.
    pub body: BodySpec,
    /// The body's footprint radius, metres.
    pub radius_m: f32,
    /// The team's key.
    pub key: TeamKey,
    /// Where the pose estimate comes from.
    pub localization: Localization,
    /// The particle filter's tunables.
    pub filter: FilterConfig,
    /// The static landmarks (for robots that see them).
    pub map: LandmarkMap,
    /// Which sightings to use.
    pub sees: Sees,
    /// A fixed landmark-recognition validity q instead of the filter's (the paper's simulations
    /// draw q per robot); `None`: the filter's (Definition 1).
    pub fixed_validity: Option<f32>,
    /// The avoider's parameters (its `robot_radius` is set from `radius_m`).
    pub avoider: AvoiderParams,
    /// The body controller's gains. Its position tolerance is the formation's deadband: a robot
    /// within it of its target does not move, so the team agrees to about tolerance / ε.
    pub motion: Gains,
    /// Range-scan obstacle extraction.
    pub extract: ExtractParams,
    /// The scan tracker: velocities of the scan's objects, for eq. 5's radius.
    pub tracker: TrackerParams,
    /// How teammates are placed among the obstacles.
    pub teammate_avoidance: TeammateAvoidance,
    /// What the robot does after a touch.
    pub contact: ContactPolicy,
    /// With no laser scan and no teammate heard for this long, the robot is blind: it stops.
    pub blind_after: Duration,
    /// Static obstacles the robot knows of in advance.
    pub map_obstacles: heapless::Vec<Obstacle, MAX_OBSTACLES>,
    /// The corridor behaviour.
    pub passage: PassagePolicy,
    /// The control period: how often `step` wants to be called.
    pub control_period: Duration,
    /// A heartbeat older than this is no longer an obstacle.
    pub heartbeat_max_age: Duration,
    /// Seed of the core's PRNG (particles, claim nonce).
    pub seed: u64,
}

impl ControllerConfig {
    /// A robot of `role` and `body` with id `id`: the defaults of each part, a Pioneer- or
    /// Aibo-like body, the markers its role uses, a 20 Hz control rate.
    pub fn new(id: RobotId, role: Role, body: Body, key: TeamKey) -> Self {
        Self {
            protocol: ProtocolConfig::new(id, role, body),
            body: match body {
                Body::Wheeled => BodySpec::Wheeled(WheeledSpec::PIONEER),
                Body::Legged => BodySpec::Legged(LeggedSpec::AIBO),
            },
            radius_m: if body == Body::Wheeled { 0.25 } else { 0.15 },
            key,
            localization: Localization::Filter { start: None },
            filter: FilterConfig::DEFAULT,
            map: LandmarkMap::new(),
            sees: if role == Role::Independent {
                Sees::INDEPENDENT
            } else {
                Sees::DEPENDENT
            },
            fixed_validity: None,
            avoider: AvoiderParams::default(),
            motion: Gains {
                position_tolerance: 0.01,
                ..Gains::default()
            },
            extract: ExtractParams::default(),
            tracker: TrackerParams::default(),
            teammate_avoidance: TeammateAvoidance::DEFAULT,
            contact: ContactPolicy::DEFAULT,
            blind_after: Duration::from_secs(2),
            map_obstacles: heapless::Vec::new(),
            passage: PassagePolicy::DEFAULT,
            control_period: Duration::from_millis(50),
            heartbeat_max_age: Duration::from_secs(2),
            seed: 1,
        }
    }

    /// With these protocol settings (keeps id, role and body consistent with the rest).
    pub fn with_protocol(mut self, protocol: ProtocolConfig) -> Self {
        self.protocol = protocol;
        self
    }

    /// With body limits and footprint radius.
    pub fn with_body(mut self, body: BodySpec, radius_m: f32) -> Self {
        self.body = body;
        self.protocol.body = body.kind();
        self.radius_m = radius_m;
        self
    }

    /// With a localization source.
    pub fn with_localization(mut self, localization: Localization) -> Self {
        self.localization = localization;
        self
    }

    /// With a landmark map.
    pub fn with_map(mut self, map: LandmarkMap) -> Self {
        self.map = map;
        self
    }

    /// With a fixed validity q.
    pub fn with_fixed_validity(mut self, q: f32) -> Self {
        self.fixed_validity = Some(q);
        self
    }

    /// With a PRNG seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// With a control period.
    pub fn with_control_period(mut self, period: Duration) -> Self {
        self.control_period = period;
        self
    }

    /// Checks every part.
    ///
    /// # Errors
    /// The first part or field that is out of range.
    #[inline(never)] // Cold, and its temporaries leave the stack before a Controller is built.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.protocol.validate().map_err(ConfigError::Protocol)?;
        let limits = self.body.limits()?;
        if self.body.kind() != self.protocol.body {
            return Err(ConfigError::Field("body (differs from the protocol's)"));
        }
        self.filter.validate().map_err(ConfigError::Filter)?;
        let mut avoider = self.avoider;
        avoider.robot_radius = self.radius_m;
        avoider
            .validate()
            .map_err(|e| ConfigError::Avoider(e.field))?;
        BodyController::new(limits)
            .with_gains(self.motion)
            .map_err(|e| ConfigError::Field(e.field))?;
        let positive = |v: f32| v.is_finite() && v > 0.0;
        if !positive(self.radius_m) || self.radius_m > 5.0 {
            return Err(ConfigError::Field("radius_m"));
        }
        if let Some(q) = self.fixed_validity
            && !(q > 0.0 && q < 1.0)
        {
            return Err(ConfigError::Field("fixed_validity"));
        }
        if self.control_period.micros() <= 0 || self.control_period > self.protocol.settle {
            // The owner must be able to stop and broadcast inside its settle time.
            return Err(ConfigError::Field(
                "control_period (must be positive and at most the slot's settle time)",
            ));
        }
        if self.heartbeat_max_age.micros() <= 0 {
            return Err(ConfigError::Field("heartbeat_max_age"));
        }
        if !self.tracker.is_valid() {
            return Err(ConfigError::Field("tracker"));
        }
        let t = &self.teammate_avoidance;
        let non_neg = |v: f32| v.is_finite() && (0.0..=10.0).contains(&v);
        if !(non_neg(t.sigma_k)
            && non_neg(t.inflation_cap_m)
            && non_neg(t.association_slack_m)
            && non_neg(t.size_tolerance_m)
            && t.seen_memory.micros() >= 0)
        {
            return Err(ConfigError::Field("teammate_avoidance"));
        }
        let c = &self.contact;
        if !(positive(c.backoff_m)
            && c.backoff_m <= 5.0
            && positive(c.backoff_speed)
            && c.backoff_speed <= 5.0
            && c.repeat_window.micros() >= 0
            && c.pinned_after >= 2
            && c.memory.micros() >= 0
            && non_neg(c.bearing_error_rad)
            && c.bearing_error_rad <= core::f32::consts::FRAC_PI_2)
        {
            return Err(ConfigError::Field("contact"));
        }
        if self.blind_after.micros() <= 0 {
            return Err(ConfigError::Field("blind_after"));
        }
        let p = &self.passage;
        if !(positive(p.lookahead_m)
            && p.clearance_m.is_finite()
            && p.clearance_m >= 0.0
            && positive(p.scale_m)
            && p.past_m.is_finite())
        {
            return Err(ConfigError::Field("passage"));
        }
        if p.detect && !cfg!(feature = "corridor") {
            // Passage detection is the corridor mission's, and reads the laser.
            return Err(ConfigError::NotBuilt("corridor"));
        }
        if let Localization::Filter {
            start: Some((pose, sxy, st)),
        } = self.localization
            && !(pose.is_finite() && sxy.is_finite() && sxy >= 0.0 && st.is_finite() && st >= 0.0)
        {
            return Err(ConfigError::Field("localization start"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn valid() -> ControllerConfig {
        ControllerConfig::new(
            RobotId(0),
            Role::Independent,
            Body::Wheeled,
            TeamKey([7; 16]),
        )
    }

    #[test]
    fn each_part_of_a_bad_config_is_named() {
        assert_eq!(valid().validate(), Ok(()));

        // The avoider's parameters are checked as the avoider would check them, by name.
        let mut c = valid();
        c.avoider.cruise_speed = f32::NAN;
        assert_eq!(c.validate(), Err(ConfigError::Avoider("cruise_speed")));
        let mut c = valid();
        c.avoider.min_speed = c.avoider.cruise_speed * 2.0;
        assert_eq!(c.validate(), Err(ConfigError::Avoider("min_speed")));
        let mut c = valid();
        c.avoider.teammate_share = -0.1;
        assert_eq!(c.validate(), Err(ConfigError::Avoider("teammate_share")));

        // Body limits, one field at a time (each goes through the same bound).
        let mut c = valid();
        if let BodySpec::Wheeled(s) = &mut c.body {
            s.max_accel = 0.0;
        }
        assert_eq!(c.validate(), Err(ConfigError::Body("max_accel")));
        let mut c = valid();
        if let BodySpec::Wheeled(s) = &mut c.body {
            s.max_wheel_speed = f32::INFINITY;
        }
        assert_eq!(c.validate(), Err(ConfigError::Body("max_wheel_speed")));

        let mut c = valid();
        c.radius_m = 6.0;
        assert_eq!(c.validate(), Err(ConfigError::Field("radius_m")));
    }

    #[test]
    fn passage_detection_is_refused_where_the_corridor_mission_is_not_built() {
        // The default asks for it exactly when it is built, so the default always validates.
        assert_eq!(PassagePolicy::DEFAULT.detect, cfg!(feature = "corridor"));
        let mut c = valid();
        c.passage.detect = true;
        if cfg!(feature = "corridor") {
            assert_eq!(c.validate(), Ok(()));
        } else {
            assert_eq!(c.validate(), Err(ConfigError::NotBuilt("corridor")));
        }
        c.passage.detect = false;
        assert_eq!(c.validate(), Ok(()));
    }
}
