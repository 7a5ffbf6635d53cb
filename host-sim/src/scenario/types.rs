//! The scenario file's types, as serde reads them: every field, its unit and its default.

use serde::{Deserialize, Serialize};

use super::{Goals, Placement, Shape, Source};
use crate::world::body::{BodyKind, BodySpec};
use crate::world::radio::RadioSpec;
use crate::world::sensors::{CameraSpec, LaserSpec, OdometrySpec};

/// A whole scenario.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A name for reports.
    pub name: String,
    /// What the run shows.
    #[serde(default)]
    pub description: String,
    /// Seed of every random choice; `--seed` overrides it.
    #[serde(default)]
    pub seed: u64,
    /// Simulated time, seconds.
    pub duration_s: f64,
    /// Physics step, seconds.
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    /// Control rate of the firmware, Hz (a whole number of physics steps per control step).
    #[serde(default = "default_control_hz")]
    pub control_hz: f64,
    /// `formation` (the paper's protocol) or `goals` (each robot drives to its own goal).
    #[serde(default)]
    pub mode: Mode,
    /// The formation protocol's timing and gain.
    #[serde(default)]
    pub protocol: ProtocolSpec,
    /// The radio channel.
    #[serde(default)]
    pub radio: RadioSpec,
    /// The robots.
    pub robots: Vec<RobotSpec>,
    /// The formation sequence.
    #[serde(default)]
    pub formations: Vec<FormationStep>,
    /// Travel waypoints of the formation (its centre).
    #[serde(default)]
    pub waypoints: Vec<Point>,
    /// Static obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Static landmarks.
    #[serde(default)]
    pub landmarks: Vec<LandmarkSpec>,
    /// Faults to inject.
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    /// When to stop early.
    #[serde(default)]
    pub stop: StopSpec,
    /// The file it was read from, for errors that name a line (none for a scenario built in
    /// code).
    #[serde(skip)]
    pub source: Source,
}

fn default_dt() -> f64 {
    0.01
}
fn default_control_hz() -> f64 {
    20.0
}

/// What the team does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The formation protocol of Section 3.
    #[default]
    Formation,
    /// No formation: each robot drives to its own `goal`, avoiding the others.
    Goals,
}

/// The formation protocol's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProtocolSpec {
    /// Feedback gain ε, in (0, 2).
    pub epsilon: f64,
    /// Slot length, seconds.
    pub slot_s: f64,
    /// Slots of silence after which a robot is dropped from the schedule.
    pub silence_slots: u32,
    /// Which places the robots take in the first formation.
    pub places: Places,
}

/// Which places the robots take in the first formation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Places {
    /// Every dependent robot between independent ones where the roles allow
    /// (`firmware_core::formation::places`): the team's configuration gives every robot the
    /// team's roles at boot.
    #[default]
    Spread,
    /// Robot k at place k, the paper's fixed indices: for experiments that place given robots
    /// at given places (Section 4.2's diamond).
    ById,
}

impl Default for ProtocolSpec {
    fn default() -> Self {
        Self {
            epsilon: 0.25,
            slot_s: 0.5,
            silence_slots: 8,
            places: Places::Spread,
        }
    }
}

/// A point.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Point {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
}

/// Where a robot starts.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Start {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Heading, degrees.
    #[serde(default)]
    pub theta_deg: f64,
}

/// A rectangle robots are placed in at random (without overlapping).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// x range, metres.
    pub x: [f64; 2],
    /// y range, metres.
    pub y: [f64; 2],
}

/// The paper's roles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RoleSpec {
    /// Localizes on its own (landmarks), carries markers, may carry a laser.
    Independent,
    /// Localizes from odometry and its teammates' markers (eq. 4); carries markers, may carry a
    /// laser.
    Dependent,
}

/// Which body: a preset, or the preset's numbers overridden.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BodyPreset {
    /// [`BodySpec::PIONEER`].
    Pioneer,
    /// [`BodySpec::AIBO`].
    Aibo,
}

/// Overrides of a body preset.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BodyOverrides {
    /// Footprint radius, metres.
    pub radius: Option<f64>,
    /// Top speed, m/s.
    pub max_speed: Option<f64>,
    /// Top sideways speed, m/s (legged).
    pub max_lateral: Option<f64>,
    /// Top turn rate, rad/s.
    pub max_turn_rate: Option<f64>,
}

/// One robot, or `count` alike.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Name (suffixed with an index when `count` > 1).
    pub name: String,
    /// How many robots this entry stands for.
    #[serde(default = "one")]
    pub count: usize,
    /// The team (several teams can share a world: each has its own radio channel, formation and
    /// ids; metrics and plots follow team 0).
    #[serde(default)]
    pub team: usize,
    /// Independent or dependent.
    pub role: RoleSpec,
    /// Body preset.
    pub body: BodyPreset,
    /// Overrides of the preset.
    #[serde(default)]
    pub body_overrides: BodyOverrides,
    /// Heterogeneous factor α, in (-1, 1); a two-number list draws it uniformly per robot.
    #[serde(default)]
    pub alpha: Range,
    /// A fixed landmark-recognition validity q in (0, 1) instead of the filter's (the paper's
    /// simulations); a two-number list draws it uniformly per robot.
    #[serde(default)]
    pub fixed_q: Option<Range>,
    /// A fixed start (only with count = 1).
    pub start: Option<Start>,
    /// A random start in this region.
    pub region: Option<Region>,
    /// The starts of the entry's robots: circle, grid, line, or random with a spacing.
    pub placement: Option<Placement>,
    /// Goal, for `mode = "goals"` (only with count = 1).
    pub goal: Option<Point>,
    /// The goals of the entry's robots, for `mode = "goals"`: antipodal, offset, random.
    pub goals: Option<Goals>,
    /// Odometry errors.
    #[serde(default)]
    pub odometry: OdometrySpec,
    /// Camera (default: a camera suited to the role).
    pub camera: Option<CameraSpec>,
    /// A laser rangefinder (independent robots).
    pub laser: Option<LaserSpec>,
    /// Particles of the localization filter.
    #[serde(default = "default_particles")]
    pub particles: usize,
    /// The robot knows its start pose (to this standard deviation, metres) or not at all.
    #[serde(default = "default_start_sigma")]
    pub start_sigma_m: f64,
    /// Where the robot's pose estimate comes from.
    #[serde(default)]
    pub localization: LocalizationSpec,
    /// Waypoints the robot drives through alone before the formation starts (the corridor run's
    /// independent robots walking from A and B to D).
    #[serde(default)]
    pub approach: Vec<Point>,
    /// Travel speed along the formation's route (independent robots), m/s.
    #[serde(default = "default_route_speed")]
    pub route_speed: f64,
}

fn default_route_speed() -> f64 {
    0.15
}

/// Where a robot's pose estimate comes from.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum LocalizationSpec {
    /// The particle filter of Section 2.2, on the robot's own sensors.
    #[default]
    Filter,
    /// An external tracker (motion capture): the true pose with Gaussian noise and a
    /// multiplicative bias about the origin, a model of the paper's Aibo, whose estimates were
    /// "always bigger than real ones" (the distance from the origin only: an error of this form
    /// is what the operator of Definition 2 can correct). The paper's formation simulations
    /// assume a perfect tracker.
    Tracker {
        /// Position noise, metres.
        #[serde(default)]
        noise_m: f64,
        /// The estimate's distance from the origin is (1 + bias) times the truth.
        #[serde(default)]
        bias: f64,
    },
}

fn one() -> usize {
    1
}
fn default_particles() -> usize {
    128
}
fn default_start_sigma() -> f64 {
    0.1
}

/// A number, or a uniform range to draw it from.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum Range {
    /// Exactly this.
    Fixed(f64),
    /// Uniform in [lo, hi].
    Uniform([f64; 2]),
}

impl Default for Range {
    fn default() -> Self {
        Range::Fixed(0.0)
    }
}

impl Range {
    /// Lowest and highest values.
    pub fn bounds(&self) -> (f64, f64) {
        match *self {
            Range::Fixed(v) => (v, v),
            Range::Uniform([lo, hi]) => (lo, hi),
        }
    }
}

/// What starts a formation of the sequence.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Trigger {
    /// At this time, seconds.
    AtS(f64),
    /// When the previous formation has converged.
    Converged,
    /// When an independent robot reports a narrow passage ahead (the corridor run).
    NarrowPassage,
    /// When the last robot reports the passage cleared.
    PassageCleared,
    /// When every robot has finished its `approach` waypoints.
    Assembled,
}

/// One formation of the sequence.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FormationStep {
    /// The shape.
    pub shape: Shape,
    /// Spacing between neighbours, metres.
    #[serde(default = "default_scale")]
    pub scale: f64,
    /// Heading of the formation frame, degrees (ignored while travelling: it follows the route).
    #[serde(default)]
    pub heading_deg: f64,
    /// Offsets for `custom`, metres, in the formation frame.
    #[serde(default)]
    pub offsets: Vec<[f64; 2]>,
    /// What starts it (the first one starts at once).
    #[serde(default = "default_trigger")]
    pub trigger: Trigger,
}

fn default_scale() -> f64 {
    1.0
}
fn default_trigger() -> Trigger {
    Trigger::AtS(0.0)
}

/// A static obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ObstacleSpec {
    /// A disc: `{ circle = { x, y, r } }`.
    Circle {
        /// Centre x.
        x: f64,
        /// Centre y.
        y: f64,
        /// Radius.
        r: f64,
    },
    /// A wall: `{ wall = { from = [x, y], to = [x, y] } }`.
    Wall {
        /// One end.
        from: [f64; 2],
        /// The other end.
        to: [f64; 2],
    },
}

/// A static landmark.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LandmarkSpec {
    /// Map id.
    pub id: u8,
    /// Only this team's map holds it (default: every team's).
    #[serde(default)]
    pub team: Option<usize>,
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
}

/// A fault.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// When, seconds.
    pub at_s: f64,
    /// Which robot, by name (all robots for `loss_burst`).
    #[serde(default)]
    pub robot: Option<String>,
    /// What.
    pub kind: FaultKind,
}

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum FaultKind {
    /// The robot dies: it stops, its radio falls silent; its body stays as an obstacle.
    Die,
    /// The camera goes dark for good.
    CameraDark,
    /// The robot is carried elsewhere without its odometry noticing.
    Kidnap {
        /// To x.
        x: f64,
        /// To y.
        y: f64,
    },
    /// Every link loses this share of frames for a while.
    LossBurst {
        /// Loss probability during the burst.
        loss: f64,
        /// Duration, seconds.
        duration_s: f64,
    },
}

/// When a run may stop before its duration.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct StopSpec {
    /// Stop once the last formation of the sequence has converged.
    pub on_converged: bool,
    /// Stop once the team has reached the last waypoint (or every robot its goal).
    pub on_goal: bool,
    /// In `mode = "goals"`, a robot has reached its goal when its centre is within this of
    /// it, metres.
    pub goal_m: f64,
    /// The team has reached its route's last waypoint when the centroid of its live robots is
    /// within this of it, metres.
    pub route_end_m: f64,
    /// The formation counts as converged when every pair of robots agrees on the formation's
    /// centre (x̄_i - f_i, the paper's Definition 3) to within this, metres.
    pub converged_m: f64,
}

impl Default for StopSpec {
    fn default() -> Self {
        Self {
            on_converged: false,
            on_goal: false,
            goal_m: 0.3,
            route_end_m: 0.5,
            converged_m: 0.1,
        }
    }
}

impl BodyPreset {
    /// The body with the overrides applied.
    pub fn spec(self, o: &BodyOverrides) -> BodySpec {
        let base = match self {
            BodyPreset::Pioneer => BodySpec::PIONEER,
            BodyPreset::Aibo => BodySpec::AIBO,
        };
        let lateral = if base.kind == BodyKind::Legged {
            o.max_lateral.unwrap_or(base.max_lateral)
        } else {
            0.0
        };
        BodySpec {
            kind: base.kind,
            radius: o.radius.unwrap_or(base.radius),
            max_speed: o.max_speed.unwrap_or(base.max_speed),
            max_lateral: lateral,
            max_turn_rate: o.max_turn_rate.unwrap_or(base.max_turn_rate),
        }
    }
}
