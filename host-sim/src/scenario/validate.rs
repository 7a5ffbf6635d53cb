//! The rules of a scenario: the range of every number and how the parts must agree (names that
//! exist, teams that fit the firmware, formations the team can take, triggers that can fire).
//! Each rule states where its bound comes from; the ranges are [`Quantity`]s, checked by the
//! one [`Checker`].

use std::collections::{HashMap, HashSet};

use firmware_core::config::{
    MAX_LANDMARKS, MAX_OBSTACLES, MAX_ROBOTS, MAX_SCAN_BEAMS, MAX_WAYPOINTS,
};
use firmware_core::formation::Formation;
use firmware_core::formation::shape::{MAX_SCALE, MIN_SCALE};
use firmware_core::geometry::Vec2;

use super::check::{Checker, End, Quantity, num};
use super::placement::RandomArea;
use super::{
    BodyOverrides, FaultKind, FieldError, FormationStep, Goals, LocalizationSpec, Mode,
    ObstacleSpec, Placement, Range, RobotSpec, RoleSpec, Scenario, Shape, Trigger,
};
use crate::world::body::BodyKind;
use crate::world::radio::RadioSpec;
use crate::world::sensors::{CameraSpec, LaserSpec, OdometrySpec};

/// Errors shown at most (the rest are counted).
pub const MAX_REPORTED: usize = 12;

/// The largest coordinate, metres: what a pose broadcast can carry.
pub const COORD_MAX_M: f64 = protocol::units::COORD_MAX_MM as f64 / 1000.0;
/// A coordinate, metres.
const COORD: Quantity = Quantity::closed(-COORD_MAX_M, COORD_MAX_M, "metres")
    .because("the radio's coordinate range, protocol::COORD_MAX_MM");
/// A length inside the world, metres.
const LENGTH: Quantity =
    Quantity::positive(2.0 * COORD_MAX_M, "metres").because("the coordinate range's width");
/// A length that may be zero, metres.
const LENGTH0: Quantity = LENGTH.from(End::Closed(0.0));
/// A displacement (an offset), metres.
const SHIFT: Quantity = Quantity::closed(-2.0 * COORD_MAX_M, 2.0 * COORD_MAX_M, "metres")
    .because("the coordinate range's width");
/// An angle, degrees.
const DEGREES: Quantity = Quantity::closed(-360.0, 360.0, "degrees");
/// A field of view, degrees.
const FOV: Quantity = Quantity::positive(360.0, "degrees");
/// A probability.
const PROBABILITY: Quantity = Quantity::closed(0.0, 1.0, "");
/// A multiplicative bias: the measured value is (1 + bias) times the truth, so above -1.
const BIAS: Quantity = Quantity::open(-1.0, 1.0, "");
/// A relative standard deviation.
const RELATIVE_SIGMA: Quantity = Quantity::closed(0.0, 1.0, "");
/// The longest time the firmware's clock (microseconds in an i64) counts, seconds.
pub const MAX_TIME_S: f64 = i64::MAX as f64 / 1e6;
/// The firmware's clock counts microseconds: no step can be shorter.
const MIN_STEP_S: f64 = 1e-6;
/// A body's radius: the firmware takes up to 5 m (`ControllerConfig::validate`).
const RADIUS: Quantity =
    Quantity::positive(5.0, "metres").because("the firmware's largest body radius");
/// A speed: what a heartbeat can carry (protocol::SPEED_MAX_MM_S).
const SPEED: Quantity = Quantity::positive(protocol::units::SPEED_MAX_MM_S as f64 / 1000.0, "m/s")
    .because("the radio's speed range, protocol::SPEED_MAX_MM_S");
/// A turn rate, rad/s: ten turns a second is past any robot body.
const TURN_RATE: Quantity = Quantity::positive(20.0 * std::f64::consts::PI, "rad/s");
/// α of Definition 2.
const ALPHA: Quantity = Quantity::open(-1.0, 1.0, "").because("Definition 2");
/// q of Definition 1.
const VALIDITY: Quantity = Quantity::open(0.0, 1.0, "").because("Definition 1");

/// Every failed rule of `s`.
pub fn check(s: &Scenario) -> Vec<FieldError> {
    let mut c = Checker::default();
    top(&mut c, s);
    let teams = robots(&mut c, s);
    formations(&mut c, s, &teams);
    world(&mut c, s, &teams);
    faults(&mut c, s);
    c.errors
}

fn top(c: &mut Checker, s: &Scenario) {
    if s.name.trim().is_empty() {
        c.fail("name", "must not be empty");
    } else if !s
        .name
        .chars()
        .all(|ch| ch.is_alphanumeric() || "_-. ".contains(ch))
        || s.name.starts_with('.')
    {
        c.fail(
            "name",
            format!(
                "{:?} names the output folder: use letters, digits, `_`, `-`, `.` and spaces \
                 (not starting with `.`)",
                s.name
            ),
        );
    }
    let dur = c.num(
        "duration_s",
        s.duration_s,
        Quantity::positive(MAX_TIME_S, "seconds").because("the firmware's clock"),
    );
    let dt = c.num(
        "dt_s",
        s.dt_s,
        Quantity::closed(MIN_STEP_S, 1.0, "seconds").because("the firmware's clock counts µs"),
    );
    let hz = c.num(
        "control_hz",
        s.control_hz,
        Quantity::positive(1.0 / MIN_STEP_S, "Hz").because("the firmware's clock counts µs"),
    );
    if dt && hz {
        let per = 1.0 / (s.control_hz * s.dt_s);
        if (per - per.round()).abs() > 1e-6 || per.round() < 1.0 {
            c.fail(
                "control_hz",
                format!(
                    "must divide the physics rate 1/dt_s = {} Hz (a whole number of physics \
                     steps a control step), not {}",
                    num(1.0 / s.dt_s),
                    num(s.control_hz)
                ),
            );
        }
    }
    if dur && dt && s.duration_s / s.dt_s < 1.0 {
        c.fail(
            "duration_s",
            format!("must be at least one physics step (dt_s = {})", num(s.dt_s)),
        );
    }
    c.at("protocol", |c| {
        c.num(
            "epsilon",
            s.protocol.epsilon,
            Quantity::open(0.0, 2.0, "").because("Theorem 1"),
        );
        if hz {
            // The owner of a slot must stop and broadcast inside it (sim::robot's settle time).
            let settle = (2.0 / s.control_hz).max(0.1);
            c.num(
                "slot_s",
                s.protocol.slot_s,
                Quantity::closed(settle, MAX_TIME_S, "seconds")
                    .from(End::Open(settle))
                    .because(
                        "longer than the slot holder's settle time, two control steps or 0.1 s",
                    ),
            );
        }
        c.int(
            "silence_slots",
            s.protocol.silence_slots.into(),
            1,
            u32::MAX.into(),
            "",
        );
    });
    c.at("radio", |c| radio(c, &s.radio, s));
    c.at("stop", |c| {
        let st = &s.stop;
        c.num("converged_m", st.converged_m, LENGTH);
        c.num("goal_m", st.goal_m, LENGTH);
        c.num("route_end_m", st.route_end_m, LENGTH);
        match s.mode {
            Mode::Goals if st.on_converged => c.fail(
                "on_converged",
                "mode = \"goals\" forms no formation: nothing converges",
            ),
            Mode::Formation if st.on_goal && s.waypoints.is_empty() => c.fail(
                "on_goal",
                "in mode = \"formation\" the goal is the last of the `waypoints`: give some",
            ),
            _ => {}
        }
    });
}

fn radio(c: &mut Checker, r: &RadioSpec, s: &Scenario) {
    c.num("range", r.range, LENGTH);
    c.num("loss", r.loss, PROBABILITY);
    c.num("burst_enter", r.burst_enter, PROBABILITY);
    c.num("burst_leave", r.burst_leave, PROBABILITY);
    if Quantity::positive(MAX_TIME_S, "").admits(s.duration_s) && s.dt_s > 0.0 {
        let steps = (s.duration_s / s.dt_s).min(u32::MAX as f64) as u64;
        c.int(
            "latency_steps",
            r.latency_steps.into(),
            0,
            steps.saturating_sub(1),
            "shorter than the run, or no frame ever arrives",
        );
    }
}

/// One team: its robots' count, and whether one is an independent robot with a laser.
#[derive(Debug, Default, Clone, Copy)]
pub struct Team {
    /// Robots.
    pub members: usize,
    /// An independent robot carries a laser (it can see narrow passages).
    pub laser: bool,
}

/// The robots; returns the teams (by id) when their ids and sizes hold.
fn robots(c: &mut Checker, s: &Scenario) -> Vec<Team> {
    if s.robots.is_empty() {
        c.fail(
            "robots",
            "a scenario needs at least one robot (a [[robots]] entry)",
        );
        return Vec::new();
    }
    let entries = s.robots.len();
    let mut teams: Vec<Team> = Vec::new();
    let mut team_ok = true;
    let mut names: HashMap<String, usize> = HashMap::new();
    c.at("robots", |c| {
        for (i, r) in s.robots.iter().enumerate() {
            c.at(format!("[{i}]"), |c| {
                robot(c, s, r);
                let count_ok = c.int(
                    "count",
                    r.count as u64,
                    1,
                    MAX_ROBOTS as u64,
                    "a team holds at most MAX_ROBOTS, set at build time by HETFORM_MAX_ROBOTS",
                );
                if !c.int(
                    "team",
                    r.team as u64,
                    0,
                    entries as u64 - 1,
                    "team ids count from 0, one entry at least each",
                ) {
                    team_ok = false;
                } else if count_ok {
                    if teams.len() <= r.team {
                        teams.resize(r.team + 1, Team::default());
                    }
                    let t = &mut teams[r.team];
                    let before = t.members;
                    t.members = before.saturating_add(r.count);
                    t.laser |= r.role == RoleSpec::Independent && r.laser.is_some();
                    if before <= MAX_ROBOTS && t.members > MAX_ROBOTS {
                        c.fail(
                            "count",
                            format!(
                                "team {} would have {} robots, more than this build's team \
                                 capacity MAX_ROBOTS = {MAX_ROBOTS} (set at build time by the \
                                 environment variable HETFORM_MAX_ROBOTS, 1 to 254)",
                                r.team, t.members
                            ),
                        );
                        team_ok = false;
                    }
                } else {
                    team_ok = false;
                }
                // Names, exactly as the robots will carry them.
                if count_ok {
                    for k in 0..r.count {
                        let name = if r.count > 1 {
                            format!("{}{}", r.name, k + 1)
                        } else {
                            r.name.clone()
                        };
                        if let Some(&j) = names.get(&name) {
                            c.fail(
                                "name",
                                format!(
                                    "robot {name:?} is named twice (also by robots[{j}]): \
                                     robot k of an entry with count > 1 is <name><k>"
                                ),
                            );
                            break;
                        }
                        names.insert(name, i);
                    }
                }
            });
        }
    });
    if team_ok && let Some(t) = teams.iter().position(|t| t.members == 0) {
        c.fail(
            "robots",
            format!(
                "no robot is in team {t}, but {} is: team ids count from 0 with none skipped",
                teams.len() - 1
            ),
        );
        team_ok = false;
    }
    if team_ok { teams } else { Vec::new() }
}

fn robot(c: &mut Checker, s: &Scenario, r: &RobotSpec) {
    if r.name.trim().is_empty() {
        c.fail("name", "must not be empty");
    } else if !r
        .name
        .chars()
        .all(|ch| ch.is_alphanumeric() || "_-.".contains(ch))
    {
        c.fail(
            "name",
            format!(
                "{:?}: a robot's name appears in CSV columns and events: use letters, digits, \
                 `_`, `-` and `.`",
                r.name
            ),
        );
    }
    let body = r.body.spec(&BodyOverrides::default());
    c.at("body_overrides", |c| {
        overrides(c, &r.body_overrides, body.kind)
    });
    let spec = r.body.spec(&r.body_overrides);
    // Where it starts.
    let given = [r.start.is_some(), r.region.is_some(), r.placement.is_some()];
    match given.iter().filter(|&&g| g).count() {
        0 => c.fail(
            "name",
            "give the robot a `start`, a `region` or a `placement`",
        ),
        1 => {}
        _ => c.fail(
            if r.placement.is_some() {
                "placement"
            } else {
                "region"
            },
            "give one of `start`, `region` and `placement`, not several",
        ),
    }
    if let Some(st) = r.start {
        c.at("start", |c| {
            c.num("x", st.x, COORD);
            c.num("y", st.y, COORD);
            c.num("theta_deg", st.theta_deg, DEGREES);
        });
        if r.count > 1 {
            c.fail(
                "start",
                format!(
                    "{} robots cannot share one `start`: give a `region` or a `placement`",
                    r.count
                ),
            );
        }
    }
    if let Some(region) = r.region {
        c.at("region", |c| {
            let area = RandomArea {
                x: region.x,
                y: region.y,
                min_spacing: 0.0,
            };
            area_ok(c, &area, r.count, "robots", false);
        });
    }
    if let Some(p) = r.placement {
        c.at("placement", |c| placement(c, &p, r.count));
    }
    // Where it goes.
    if let Some(g) = r.goal {
        c.at("goal", |c| {
            c.num("x", g.x, COORD);
            c.num("y", g.y, COORD);
        });
        if r.count > 1 {
            c.fail(
                "goal",
                format!("{} robots cannot share one `goal`: give `goals`", r.count),
            );
        }
        if r.goals.is_some() {
            c.fail("goals", "give a `goal` or `goals`, not both");
        }
    }
    if let Some(g) = r.goals {
        c.at("goals", |c| match g {
            Goals::Antipodal if r.placement.is_none() => c.fail(
                "",
                "antipodal goals reflect the starts through the `placement`'s centre: give a \
                 `placement`",
            ),
            Goals::Antipodal => {}
            Goals::Offset(o) => {
                c.pair("offset", o, SHIFT);
            }
            Goals::Random(a) => c.at("random", |c| area_ok(c, &a, r.count, "goals", true)),
        });
    }
    match s.mode {
        Mode::Formation if r.goal.is_some() || r.goals.is_some() => c.fail(
            if r.goal.is_some() { "goal" } else { "goals" },
            "goals are for mode = \"goals\"; this scenario forms a formation",
        ),
        Mode::Goals if r.goal.is_none() && r.goals.is_none() => c.fail(
            "name",
            "mode = \"goals\" needs a `goal` (or `goals`) for every robot",
        ),
        _ => {}
    }
    range(c, "alpha", r.alpha, ALPHA);
    if let Some(q) = r.fixed_q {
        range(c, "fixed_q", q, VALIDITY);
    }
    c.at("odometry", |c| odometry(c, &r.odometry));
    if let Some(cam) = &r.camera {
        c.at("camera", |c| camera(c, cam));
    }
    if let Some(l) = &r.laser {
        c.at("laser", |c| laser(c, l));
    }
    if let Err(e) = firmware_core::localization::ParticleCount::new(r.particles) {
        c.fail("particles", e.to_string());
    }
    c.num("start_sigma_m", r.start_sigma_m, LENGTH0);
    if let LocalizationSpec::Tracker { noise_m, bias } = r.localization {
        c.at("localization", |c| {
            c.at("tracker", |c| {
                c.num("noise_m", noise_m, LENGTH0);
                c.num("bias", bias, BIAS);
            })
        });
    }
    c.at("approach", |c| {
        for (k, p) in r.approach.iter().enumerate() {
            c.at(format!("[{k}]"), |c| {
                c.num("x", p.x, COORD);
                c.num("y", p.y, COORD);
            });
        }
    });
    if SPEED.admits(spec.max_speed) {
        c.num(
            "route_speed",
            r.route_speed,
            Quantity::positive(spec.max_speed, "m/s").because("the body's top speed"),
        );
    }
}

fn overrides(c: &mut Checker, o: &BodyOverrides, kind: BodyKind) {
    if let Some(v) = o.radius {
        c.num("radius", v, RADIUS);
    }
    if let Some(v) = o.max_speed {
        c.num("max_speed", v, SPEED);
    }
    if let Some(v) = o.max_turn_rate {
        c.num("max_turn_rate", v, TURN_RATE);
    }
    if let Some(v) = o.max_lateral {
        if kind == BodyKind::Legged {
            c.num("max_lateral", v, SPEED);
        } else {
            c.fail(
                "max_lateral",
                "a wheeled body cannot step sideways: max_lateral is for legged bodies (aibo)",
            );
        }
    }
}

fn range(c: &mut Checker, field: &str, r: Range, q: Quantity) {
    match r {
        Range::Fixed(v) => {
            c.num(field, v, q);
        }
        Range::Uniform([lo, hi]) => {
            let ok = c.pair(field, [lo, hi], q);
            if ok && lo > hi {
                c.fail(
                    field,
                    format!("[lo, hi] needs lo <= hi, not [{}, {}]", num(lo), num(hi)),
                );
            }
        }
    }
}

fn odometry(c: &mut Checker, o: &OdometrySpec) {
    c.num("translation_noise", o.translation_noise, RELATIVE_SIGMA);
    c.num("rotation_noise", o.rotation_noise, RELATIVE_SIGMA);
    c.num("bias", o.bias, BIAS);
    c.num("slip", o.slip, PROBABILITY);
}

fn camera(c: &mut Checker, k: &CameraSpec) {
    c.num("fov_deg", k.fov_deg, FOV);
    c.num("landmark_range", k.landmark_range, LENGTH0);
    c.num("sequenced_range", k.sequenced_range, LENGTH0);
    c.num("single_range", k.single_range, LENGTH0);
    c.num("range_noise", k.range_noise, RELATIVE_SIGMA);
    c.num(
        "bearing_noise",
        k.bearing_noise,
        Quantity::closed(0.0, std::f64::consts::PI, "radians"),
    );
    c.num("range_bias", k.range_bias, BIAS);
}

fn laser(c: &mut Checker, l: &LaserSpec) {
    c.int(
        "beams",
        l.beams as u64,
        1,
        MAX_SCAN_BEAMS as u64,
        "the firmware's scan holds MAX_SCAN_BEAMS",
    );
    c.num("fov_deg", l.fov_deg, FOV);
    c.num("max_range", l.max_range, LENGTH);
    c.num("noise", l.noise, LENGTH0);
}

/// A rectangle to draw `count` points in, `what` (robots or goals) at least `min_spacing` apart.
fn area_ok(c: &mut Checker, a: &RandomArea, count: usize, what: &str, spaced: bool) {
    let x = c.pair("x", a.x, COORD);
    let y = c.pair("y", a.y, COORD);
    let s = !spaced || c.num("min_spacing", a.min_spacing, LENGTH0);
    if x && a.x[0] >= a.x[1] {
        c.fail(
            "x",
            format!(
                "[lo, hi] needs lo < hi, not [{}, {}]",
                num(a.x[0]),
                num(a.x[1])
            ),
        );
    }
    if y && a.y[0] >= a.y[1] {
        c.fail(
            "y",
            format!(
                "[lo, hi] needs lo < hi, not [{}, {}]",
                num(a.y[0]),
                num(a.y[1])
            ),
        );
    }
    if x && y
        && s
        && let Some(cap) = a.capacity(a.min_spacing)
        && count as f64 > cap
    {
        c.fail(
            "min_spacing",
            format!(
                "{count} {what} at least {} m apart cannot fit in {} m × {} m (at most {} \
                 would, packed hexagonally)",
                num(a.min_spacing),
                num(a.x[1] - a.x[0]),
                num(a.y[1] - a.y[0]),
                cap.floor()
            ),
        );
    }
}

fn placement(c: &mut Checker, p: &Placement, count: usize) {
    match *p {
        Placement::Circle {
            centre,
            radius,
            phase_deg,
        } => c.at("circle", |c| {
            c.pair("centre", centre, COORD);
            c.num("radius", radius, LENGTH);
            c.num("phase_deg", phase_deg, DEGREES);
        }),
        Placement::Grid {
            origin,
            columns,
            spacing,
            theta_deg,
        } => c.at("grid", |c| {
            c.pair("origin", origin, COORD);
            c.int("columns", columns as u64, 1, MAX_ROBOTS as u64, "");
            c.num("spacing", spacing, LENGTH);
            c.num("theta_deg", theta_deg, DEGREES);
        }),
        Placement::Line {
            from,
            to,
            theta_deg,
        } => c.at("line", |c| {
            let ends = c.pair("from", from, COORD) & c.pair("to", to, COORD);
            c.num("theta_deg", theta_deg, DEGREES);
            if ends && count > 1 && from == to {
                c.fail(
                    "to",
                    format!("{count} robots cannot stand on a line of zero length"),
                );
            }
        }),
        Placement::Random(a) => c.at("random", |c| area_ok(c, &a, count, "robots", true)),
    }
}

fn formations(c: &mut Checker, s: &Scenario, teams: &[Team]) {
    match s.mode {
        Mode::Formation if s.formations.is_empty() => c.fail(
            "formations",
            "mode = \"formation\" needs at least one [[formations]] entry",
        ),
        Mode::Goals if !s.formations.is_empty() => c.fail(
            "formations",
            "mode = \"goals\" forms no formation: leave [[formations]] out, or use mode = \
             \"formation\"",
        ),
        _ => {}
    }
    let duration = Quantity::positive(MAX_TIME_S, "").admits(s.duration_s);
    c.at("formations", |c| {
        for (i, f) in s.formations.iter().enumerate() {
            c.at(format!("[{i}]"), |c| {
                formation(c, s, f, i, teams, duration);
            });
        }
    });
}

fn formation(
    c: &mut Checker,
    s: &Scenario,
    f: &FormationStep,
    i: usize,
    teams: &[Team],
    duration: bool,
) {
    let scale = c.num(
        "scale",
        f.scale,
        Quantity::closed(MIN_SCALE as f64, MAX_SCALE as f64, "metres")
            .because("the firmware's formation scales"),
    );
    c.num("heading_deg", f.heading_deg, DEGREES);
    let mut offsets_ok = true;
    c.at("offsets", |c| {
        for (k, o) in f.offsets.iter().enumerate() {
            offsets_ok &= c.pair(&format!("[{k}]"), *o, COORD);
        }
    });
    if f.shape == Shape::Custom {
        if f.offsets.is_empty() {
            c.fail("offsets", "a custom formation needs `offsets`, one a robot");
        } else if offsets_ok {
            let offsets: Vec<Vec2> = f
                .offsets
                .iter()
                .map(|o| Vec2::new(o[0] as f32, o[1] as f32))
                .collect();
            if let Err(e) = Formation::custom(&offsets) {
                c.fail("offsets", format!("the firmware refuses them: {e}"));
            }
            for (t, team) in teams.iter().enumerate() {
                if team.members != f.offsets.len() {
                    c.fail(
                        "offsets",
                        format!(
                            "{} offsets for team {t} of {} robots: a custom formation needs one \
                             offset a robot",
                            f.offsets.len(),
                            team.members
                        ),
                    );
                }
            }
        }
    } else {
        if !f.offsets.is_empty() {
            c.fail(
                "offsets",
                format!(
                    "only a custom formation takes offsets; a {:?} is generated from its scale",
                    f.shape
                ),
            );
        }
        if scale {
            for (t, team) in teams.iter().enumerate() {
                if let Err(e) = Formation::new(f.shape, team.members, f.scale as f32) {
                    c.fail(
                        "scale",
                        format!("the firmware cannot build it for team {t}: {e}"),
                    );
                }
            }
        }
    }
    match f.trigger {
        Trigger::AtS(at) if duration => {
            c.at("trigger", |c| {
                c.num(
                    "at_s",
                    at,
                    Quantity::closed(0.0, s.duration_s, "seconds")
                        .to(End::Open(s.duration_s))
                        .because("within the run"),
                );
            });
        }
        Trigger::Converged if i == 0 => c.fail(
            "trigger",
            "the first formation cannot wait for a previous one to converge",
        ),
        Trigger::NarrowPassage | Trigger::PassageCleared if i == 0 => c.fail(
            "trigger",
            "the first formation cannot wait for a passage: a passage is seen by a formation \
             travelling",
        ),
        Trigger::NarrowPassage if !teams.is_empty() && !teams.iter().all(|t| t.laser) => c.fail(
            "trigger",
            "a narrow passage is seen by an independent robot's laser: every team needs one \
             (laser = {})",
        ),
        Trigger::NarrowPassage if s.waypoints.is_empty() => c.fail(
            "trigger",
            "a narrow passage is met travelling: give the formation `waypoints`",
        ),
        Trigger::PassageCleared if s.formations[i - 1].trigger != Trigger::NarrowPassage => c.fail(
            "trigger",
            "\"passage_cleared\" ends the formation a \"narrow_passage\" started: it must \
                 come right after one",
        ),
        _ => {}
    }
    if f.trigger == Trigger::NarrowPassage
        && s.formations[..i]
            .iter()
            .any(|g| g.trigger == Trigger::NarrowPassage)
    {
        c.fail(
            "trigger",
            "only one formation of the sequence can be the narrow-passage formation",
        );
    }
}

fn world(c: &mut Checker, s: &Scenario, teams: &[Team]) {
    if s.mode == Mode::Goals && !s.waypoints.is_empty() {
        c.fail(
            "waypoints",
            "waypoints are the formation's route; in mode = \"goals\" each robot has a goal",
        );
    }
    if s.waypoints.len() > MAX_WAYPOINTS {
        c.fail(
            "waypoints",
            format!(
                "{} waypoints, more than the firmware's route holds (MAX_WAYPOINTS = \
                 {MAX_WAYPOINTS})",
                s.waypoints.len()
            ),
        );
    }
    c.at("waypoints", |c| {
        for (k, p) in s.waypoints.iter().enumerate() {
            c.at(format!("[{k}]"), |c| {
                c.num("x", p.x, COORD);
                c.num("y", p.y, COORD);
            });
        }
    });
    if s.obstacles.len() > MAX_OBSTACLES {
        c.fail(
            "obstacles",
            format!(
                "{} obstacles, more than the firmware's map holds (MAX_OBSTACLES = \
                 {MAX_OBSTACLES})",
                s.obstacles.len()
            ),
        );
    }
    c.at("obstacles", |c| {
        for (k, o) in s.obstacles.iter().enumerate() {
            c.at(format!("[{k}]"), |c| match *o {
                ObstacleSpec::Circle { x, y, r } => c.at("circle", |c| {
                    c.num("x", x, COORD);
                    c.num("y", y, COORD);
                    c.num("r", r, LENGTH);
                }),
                ObstacleSpec::Wall { from, to } => c.at("wall", |c| {
                    if c.pair("from", from, COORD) & c.pair("to", to, COORD) && from == to {
                        c.fail(
                            "to",
                            "a wall needs two different ends (this one has no length)",
                        );
                    }
                }),
            });
        }
    });
    let mut maps: Vec<HashSet<u8>> = vec![HashSet::new(); teams.len().max(1)];
    c.at("landmarks", |c| {
        for (k, l) in s.landmarks.iter().enumerate() {
            c.at(format!("[{k}]"), |c| {
                c.num("x", l.x, COORD);
                c.num("y", l.y, COORD);
                let which: Vec<usize> = match l.team {
                    Some(t) if t < teams.len() => vec![t],
                    Some(t) => {
                        if !teams.is_empty() {
                            c.fail(
                                "team",
                                format!("no robot is in team {t} (teams 0 to {})", teams.len() - 1),
                            );
                        }
                        Vec::new()
                    }
                    None => (0..maps.len()).collect(),
                };
                for t in which {
                    if !maps[t].insert(l.id) {
                        c.fail(
                            "id",
                            format!("team {t}'s map already has a landmark with id {}", l.id),
                        );
                        break;
                    }
                    if maps[t].len() == MAX_LANDMARKS + 1 {
                        c.fail(
                            "id",
                            format!(
                                "team {t}'s map would hold more landmarks than the firmware's \
                                 (MAX_LANDMARKS = {MAX_LANDMARKS})"
                            ),
                        );
                    }
                }
            });
        }
    });
}

fn faults(c: &mut Checker, s: &Scenario) {
    let names: HashSet<String> = if s.robots.iter().all(|r| r.count <= MAX_ROBOTS) {
        s.robot_names().collect()
    } else {
        HashSet::new()
    };
    let duration = Quantity::positive(MAX_TIME_S, "").admits(s.duration_s);
    c.at("faults", |c| {
        for (k, f) in s.faults.iter().enumerate() {
            c.at(format!("[{k}]"), |c| {
                if duration {
                    c.num(
                        "at_s",
                        f.at_s,
                        Quantity::closed(0.0, s.duration_s, "seconds")
                            .to(End::Open(s.duration_s))
                            .because("within the run"),
                    );
                }
                match (&f.robot, f.kind) {
                    (Some(_), FaultKind::LossBurst { .. }) => c.fail(
                        "robot",
                        "a loss burst strikes every link: give it no `robot`",
                    ),
                    (None, FaultKind::LossBurst { .. }) => {}
                    (None, _) => c.fail("kind", "this fault needs the `robot` it strikes"),
                    (Some(name), _) if !names.is_empty() && !names.contains(name) => {
                        let mut known: Vec<&String> = names.iter().collect();
                        known.sort();
                        let shown: Vec<&str> = known.iter().take(8).map(|n| n.as_str()).collect();
                        c.fail(
                            "robot",
                            format!(
                                "no robot is named {name:?} (names match exactly; robots are \
                                 {}{})",
                                shown.join(", "),
                                if known.len() > 8 { ", ..." } else { "" }
                            ),
                        );
                    }
                    _ => {}
                }
                c.at("kind", |c| match f.kind {
                    FaultKind::Kidnap { x, y } => c.at("kidnap", |c| {
                        c.num("x", x, COORD);
                        c.num("y", y, COORD);
                    }),
                    FaultKind::LossBurst { loss, duration_s } => c.at("loss_burst", |c| {
                        c.num("loss", loss, PROBABILITY);
                        c.num(
                            "duration_s",
                            duration_s,
                            Quantity::positive(MAX_TIME_S, "seconds"),
                        );
                    }),
                    FaultKind::Die | FaultKind::CameraDark => {}
                });
            });
        }
    });
}
