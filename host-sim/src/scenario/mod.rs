//! Scenario files (TOML, in `scenarios/`): who is in the team, where they start, which
//! formations they take and what triggers each switch, where they travel, what stands in the
//! way, the radio, the faults, and when to stop.
//!
//! Unknown keys are errors, and every error names the file, line and field: a scenario that
//! says something the simulator does not understand must not run silently without it.

mod placement;

use std::path::Path;

use anyhow::{Context, bail};
pub use placement::{Goals, Placed, Placement, Placer, RandomArea};
pub use protocol::Shape;
use serde::{Deserialize, Serialize};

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
}

impl Default for ProtocolSpec {
    fn default() -> Self {
        Self {
            epsilon: 0.25,
            slot_s: 0.5,
            silence_slots: 8,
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
    /// Localizes from odometry and the independent robots' markers.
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

/// A scenario value that is wrong, by its path in the file (`robots[2].placement`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// Where: the field's path, as in the file.
    pub path: String,
    /// What is wrong with it.
    pub message: String,
}

impl FieldError {
    /// The error `message` about the field at `path`.
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            message: message.into(),
        }
    }
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path, self.message)
    }
}

impl std::error::Error for FieldError {}

fn default_scale_check(s: &Scenario) -> anyhow::Result<()> {
    for (i, f) in s.formations.iter().enumerate() {
        if !(f.scale > 0.0 && f.scale.is_finite()) {
            bail!(
                "formations[{i}].scale must be a positive number of metres, not {}",
                f.scale
            );
        }
        if f.shape == Shape::Custom && f.offsets.is_empty() {
            bail!("formations[{i}]: a custom formation needs `offsets`");
        }
    }
    Ok(())
}

impl Scenario {
    /// Reads and checks a scenario file.
    ///
    /// # Errors
    /// The file cannot be read, is not valid TOML, has an unknown or missing field (with its
    /// line), or fails a check of [`Scenario::validate`].
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read scenario {}", path.display()))?;
        Self::parse(&text).with_context(|| format!("in scenario {}", path.display()))
    }

    /// Parses and checks scenario text.
    ///
    /// # Errors
    /// As [`Scenario::load`].
    pub fn parse(text: &str) -> anyhow::Result<Self> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| anyhow::anyhow!("{e}"))?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// The checks serde cannot make: ranges, counts, consistency.
    ///
    /// # Errors
    /// The first check that fails, naming the field.
    pub fn validate(&self) -> anyhow::Result<()> {
        let positive = |name: &str, v: f64| -> anyhow::Result<()> {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                bail!("{name} must be positive, not {v}")
            }
        };
        positive("duration_s", self.duration_s)?;
        positive("dt_s", self.dt_s)?;
        positive("control_hz", self.control_hz)?;
        let per = 1.0 / (self.control_hz * self.dt_s);
        if (per - per.round()).abs() > 1e-6 || per.round() < 1.0 {
            bail!(
                "control_hz ({}) must divide the physics rate 1/dt_s ({})",
                self.control_hz,
                1.0 / self.dt_s
            );
        }
        let eps = self.protocol.epsilon;
        if !(eps > 0.0 && eps < 2.0) {
            bail!("protocol.epsilon must be in (0, 2) (Theorem 1), not {eps}");
        }
        positive("protocol.slot_s", self.protocol.slot_s)?;
        if self.robots.is_empty() {
            bail!("robots: a scenario needs at least one robot");
        }
        let total: usize = self.robots.iter().map(|r| r.count).sum();
        if total > 100_000 {
            bail!("robots: {total} robots is more than this simulator takes (100,000)");
        }
        for (i, r) in self.robots.iter().enumerate() {
            let at = format!("robots[{i}] ({})", r.name);
            if r.count == 0 {
                bail!("{at}.count must be at least 1");
            }
            let given = [r.start.is_some(), r.region.is_some(), r.placement.is_some()];
            match given.iter().filter(|&&g| g).count() {
                0 => bail!("{at}: give a `start`, a `region` or a `placement`"),
                1 => {}
                _ => bail!("{at}: give one of `start`, `region` and `placement`, not several"),
            }
            if r.start.is_some() && r.count > 1 {
                bail!(
                    "{at}: {} robots cannot share one `start`; give a `region` or a `placement`",
                    r.count
                );
            }
            if let Some(p) = &r.placement {
                placement::check(p, r.count).map_err(|e| anyhow::anyhow!("{at}.placement{e}"))?;
            }
            match (r.goal.is_some(), &r.goals) {
                (true, Some(_)) => bail!("{at}: give a `goal` or `goals`, not both"),
                (true, None) if r.count > 1 => bail!(
                    "{at}: {} robots cannot share one `goal`; give `goals`",
                    r.count
                ),
                (false, Some(g)) => {
                    placement::check_goals(g, r.placement.is_some(), r.count)
                        .map_err(|e| anyhow::anyhow!("{at}.goals{e}"))?;
                }
                _ => {}
            }
            if self.mode == Mode::Formation && (r.goal.is_some() || r.goals.is_some()) {
                bail!("{at}: `goal` and `goals` are for mode = \"goals\"; this scenario forms");
            }
            let (lo, hi) = r.alpha.bounds();
            if !(lo > -1.0 && hi < 1.0 && lo <= hi) {
                bail!("{at}.alpha must lie in (-1, 1) (Definition 2), not {lo}..{hi}");
            }
            if let Some(q) = r.fixed_q {
                let (lo, hi) = q.bounds();
                if !(lo > 0.0 && hi < 1.0 && lo <= hi) {
                    bail!("{at}.fixed_q must lie in (0, 1) (Definition 1), not {lo}..{hi}");
                }
            }
            if !(64..=512).contains(&r.particles) || !r.particles.is_power_of_two() {
                bail!(
                    "{at}.particles must be 64, 128, 256 or 512, not {}",
                    r.particles
                );
            }
            if self.mode == Mode::Goals && r.goal.is_none() && r.goals.is_none() {
                bail!("{at}: mode = \"goals\" needs a `goal` or `goals` for every robot");
            }
        }
        if self.mode == Mode::Formation && self.formations.is_empty() {
            bail!("formations: mode = \"formation\" needs at least one formation");
        }
        default_scale_check(self)?;
        let names: Vec<&str> = self.robots.iter().map(|r| r.name.as_str()).collect();
        for (i, f) in self.faults.iter().enumerate() {
            match (&f.robot, f.kind) {
                (None, FaultKind::LossBurst { .. }) => {}
                (None, _) => bail!("faults[{i}]: this fault needs a `robot`"),
                (Some(name), _) => {
                    let known = names.iter().any(|n| {
                        n == name
                            || name
                                .strip_prefix(n)
                                .is_some_and(|s| s.parse::<usize>().is_ok())
                    });
                    if !known {
                        bail!("faults[{i}].robot: no robot is named {name:?}");
                    }
                }
            }
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
name = "two"
duration_s = 10
[[robots]]
name = "R1"
role = "independent"
body = "pioneer"
start = { x = 0, y = 0 }
[[robots]]
name = "A"
count = 3
role = "dependent"
body = "aibo"
region = { x = [0, 5], y = [0, 5] }
alpha = [-0.35, -0.25]
[[formations]]
shape = "diamond"
scale = 1.5
"#;

    #[test]
    fn a_minimal_scenario_parses() {
        let s = Scenario::parse(MINIMAL).unwrap();
        assert_eq!(s.robots[1].count, 3);
        assert_eq!(s.robots[1].alpha, Range::Uniform([-0.35, -0.25]));
        assert_eq!(s.protocol.epsilon, 0.25);
    }

    #[test]
    fn errors_name_the_field_and_line() {
        let bad = MINIMAL.replace("scale = 1.5", "scale = 1.5\nscael = 2");
        let e = Scenario::parse(&bad).unwrap_err().to_string();
        assert!(e.contains("scael") && e.contains("line 19"), "{e}");
        let bad = MINIMAL.replace("alpha = [-0.35, -0.25]", "alpha = [-0.35, 1.25]");
        let e = Scenario::parse(&bad).unwrap_err().to_string();
        assert!(e.contains("robots[1] (A).alpha"), "{e}");
        let bad = MINIMAL.replace("body = \"aibo\"", "body = \"tank\"");
        let e = Scenario::parse(&bad).unwrap_err().to_string();
        assert!(e.contains("tank") && e.contains("line 13"), "{e}");
        let bad = MINIMAL.replace("duration_s = 10", "duration_s = -1");
        assert!(
            Scenario::parse(&bad)
                .unwrap_err()
                .to_string()
                .contains("duration_s")
        );
    }
}
