//! What a run measures: the formation error in the paper's sense and physically, the paper's
//! performance function F, trajectories, events, collisions and the closest approach by body
//! pair, and freezes (robots whose Controller says they make no progress).

use serde::Serialize;

use super::{Simulation, factor};
use crate::scenario::Mode;
use crate::scenario::memory::TRAJECTORY_PERIOD_S;
use crate::world::body::BodyKind;
use firmware_core::geometry::Vec2;
use protocol::Shape;

/// One robot at one instant: true pose, estimate, target.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TrajectoryRow {
    /// Time, seconds.
    pub t: f64,
    /// World index.
    pub robot: usize,
    /// True x, y (m) and heading (rad).
    pub truth: (f64, f64, f64),
    /// Its estimate x, y.
    pub estimate: (f64, f64),
    /// Its physical target x, y, if it has one.
    pub target: Option<(f64, f64)>,
    /// It holds still (its own slot).
    pub holding: bool,
    /// Its landmark-recognition validity q.
    pub validity: f64,
}

/// One instant of a run.
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    /// Time, seconds.
    pub t: f64,
    /// The largest disagreement between two robots on the formation's centre in the paper's
    /// sense (x̄_i - f_i, from each robot's own estimate through its own factor), metres.
    pub error_bar: Option<f64>,
    /// The same from the robots' true positions (x_i - f_i): what an observer sees, metres.
    pub error_true: Option<f64>,
    /// The paper's performance function F for a four-robot diamond, degrees.
    pub f_deg: Option<f64>,
    /// How many robots of team 0 had a place in the formation (the errors are over them).
    #[serde(skip)]
    pub placed: usize,
    /// The team has reached its last waypoint (or every robot its goal).
    #[serde(skip)]
    pub at_goal: bool,
    /// Per robot, when trajectories are recorded.
    #[serde(skip)]
    pub poses: Vec<TrajectoryRow>,
}

/// Largest pairwise distance of a set of points (exact below 200 points, else twice the
/// largest distance to the centroid, an upper bound).
fn spread(points: &[Vec2]) -> f64 {
    if points.len() < 2 {
        return 0.0;
    }
    if points.len() <= 200 {
        let mut d: f64 = 0.0;
        for (i, a) in points.iter().enumerate() {
            for b in &points[i + 1..] {
                d = d.max((a - b).norm() as f64);
            }
        }
        d
    } else {
        let c = points.iter().fold(Vec2::zeros(), |s, p| s + p) / points.len() as f32;
        2.0 * points
            .iter()
            .map(|p| (p - c).norm() as f64)
            .fold(0.0, f64::max)
    }
}

impl Sample {
    /// Measures `sim` now.
    pub fn take(sim: &Simulation, t: f64) -> Self {
        let leader = sim.leader();
        let formation = leader.and_then(|l| {
            sim.robots[l]
                .firmware
                .protocol()
                .formation()
                .map(|(f, h)| (f.clone(), h))
        });
        let mut z_bar = Vec::new();
        let mut z_true = Vec::new();
        let mut by_place: Vec<Option<Vec2>> = Vec::new();
        if let Some((f, heading)) = &formation {
            let mut offsets = vec![Vec2::zeros(); f.len()];
            f.world_offsets(*heading, &mut offsets);
            by_place = vec![None; f.len()];
            for robot in sim
                .robots
                .iter()
                .filter(|r| r.team == 0 && sim.alive(r.index))
            {
                let (id, place) = {
                    let id = robot.firmware.id();
                    (id, robot.firmware.protocol().place_of(id))
                };
                let (Some(place), Some(out), false) = (
                    place,
                    robot.last.as_ref(),
                    id == protocol::RobotId::UNASSIGNED,
                ) else {
                    continue;
                };
                let Some(&offset) = offsets.get(place) else {
                    continue;
                };
                let body = &sim.world.bodies[robot.index];
                let x = Vec2::new(body.position.x as f32, body.position.y as f32);
                let k = factor(robot.alpha, out.validity as f64) as f32;
                z_bar.push(out.estimate.position() * k - offset);
                z_true.push(x - offset);
                by_place[place] = Some(x);
            }
        }
        let diamond = formation
            .as_ref()
            .is_some_and(|(f, _)| f.shape() == Shape::Diamond && f.len() == 4);
        let f_deg = match (diamond, by_place.as_slice()) {
            (true, [Some(r1), Some(r2), Some(r3), Some(r4)]) => {
                let slope = |a: &Vec2, b: &Vec2| ((b.y - a.y) as f64).atan2((b.x - a.x) as f64);
                // The paper's F = arctan(dy14/dx14) + arctan(dy23/dx23), with each diagonal's angle
                // folded into [0°, 90°] so that neither the numbering direction nor the sign of a
                // vertical diagonal matters: F = 90° exactly when the diagonals are perpendicular.
                let fold = |a: f64| {
                    let a = a.to_degrees().rem_euclid(180.0);
                    if a > 90.0 { 180.0 - a } else { a }
                };
                Some(fold(slope(r1, r4)) + fold(slope(r2, r3)))
            }
            _ => None,
        };
        let at_goal = match sim.scenario.mode {
            Mode::Formation => match sim.waypoints().last() {
                Some(goal) if !z_true.is_empty() => {
                    let live: Vec<_> = sim
                        .robots
                        .iter()
                        .filter(|r| r.team == 0 && sim.alive(r.index))
                        .collect();
                    let c = live.iter().fold((0.0, 0.0), |s, r| {
                        let p = sim.world.bodies[r.index].position;
                        (s.0 + p.x, s.1 + p.y)
                    });
                    let n = live.len().max(1) as f64;
                    ((c.0 / n - goal.x as f64).hypot(c.1 / n - goal.y as f64))
                        < sim.scenario.stop.route_end_m
                }
                _ => false,
            },
            Mode::Goals => sim.robots.iter().zip(sim.goals()).all(|(r, goal)| {
                let p = sim.world.bodies[r.index].position;
                !sim.alive(r.index)
                    || goal.is_none_or(|g| (p.x - g.x).hypot(p.y - g.y) < sim.scenario.stop.goal_m)
            }),
        };
        let poses = if sim.record {
            sim.robots
                .iter()
                .filter_map(|r| {
                    let b = &sim.world.bodies[r.index];
                    let out = r.last.as_ref()?;
                    Some(TrajectoryRow {
                        t,
                        robot: r.index,
                        truth: (b.position.x, b.position.y, b.theta),
                        estimate: (out.estimate.x as f64, out.estimate.y as f64),
                        target: out.target.map(|p| (p.x as f64, p.y as f64)),
                        holding: out.hold_still,
                        validity: out.validity as f64,
                    })
                })
                .collect()
        } else {
            Vec::new()
        };
        Self {
            t,
            error_bar: formation.as_ref().map(|_| spread(&z_bar)),
            error_true: formation.as_ref().map(|_| spread(&z_true)),
            f_deg,
            placed: z_bar.len(),
            at_goal,
            poses,
        }
    }
}

/// A freeze: a robot's Controller reported that it makes no progress toward its target. Either
/// a stall, which the avoider escapes at once (a new sense, backing off, yielding: `to_s` is
/// `from_s`), or being stuck, which the robot holds still in until its target moves (from the
/// step it first reported it to the step it stopped).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Freeze {
    /// World index.
    pub robot: usize,
    /// Its name.
    pub name: String,
    /// When the Controller first reported it, seconds.
    pub from_s: f64,
    /// When it stopped reporting it; `None`: frozen at the end of the run.
    pub to_s: Option<f64>,
    /// Where the robot believed it was, metres.
    pub at: (f64, f64),
}

/// What a body is, for counting collisions and gaps by pair: its kind, and whether it carries a
/// laser (a robot that can see what it hits), or a static obstacle.
pub fn body_class(kind: BodyKind, laser: bool) -> &'static str {
    match (kind, laser) {
        (BodyKind::Wheeled, false) => "wheeled",
        (BodyKind::Wheeled, true) => "wheeled+laser",
        (BodyKind::Legged, false) => "legged",
        (BodyKind::Legged, true) => "legged+laser",
    }
}

/// The class of a static obstacle in [`PairFigures::pair`].
pub const OBSTACLE_CLASS: &str = "obstacle";

/// Gaps closer than this beyond contact are measured, metres; a pair never that close leaves the
/// closest approach unknown (`None`), which is to say "more than this".
pub const GAP_REACH_M: f64 = 1.0;

/// Closest approach and collisions between bodies of two classes (see [`body_class`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairFigures {
    /// The two classes, in order, joined by " – ".
    pub pair: String,
    /// The smallest gap between two such bodies' surfaces over the run, metres (negative: they
    /// overlapped); `None` if never within [`GAP_REACH_M`].
    pub min_separation_m: Option<f64>,
    /// Collisions counted by the world between such bodies.
    pub collisions: u64,
    #[serde(skip)]
    key: (&'static str, &'static str),
}

/// Everything measured in a run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Metrics {
    /// Per control step (every 0.1 s for long runs): errors and F.
    pub series: Vec<Sample>,
    /// Every robot every 0.1 s.
    #[serde(skip)]
    pub trajectories: Vec<TrajectoryRow>,
    /// (t, who, what).
    pub events: Vec<(f64, String, String)>,
    /// (t, shape): when each formation of the sequence was commanded or taken.
    pub formations: Vec<(f64, Shape)>,
    /// Simulated time, seconds.
    pub duration_s: f64,
    /// Collisions counted by the world.
    pub collisions: u64,
    /// The smallest gap between two robots' surfaces over the run (every control step), metres;
    /// `None` if no two came within [`GAP_REACH_M`].
    pub min_separation_m: Option<f64>,
    /// The smallest gap between a robot and a static obstacle, metres, likewise.
    pub min_obstacle_clearance_m: Option<f64>,
    /// Closest approach and collisions by body pair.
    pub by_pair: Vec<PairFigures>,
    /// Every freeze, in the order they began.
    pub freezes: Vec<Freeze>,
    /// Record trajectory rows and series samples every this many seconds (None: rows every
    /// [`TRAJECTORY_PERIOD_S`], a sample every control step); the last sample is always the
    /// latest.
    #[serde(skip)]
    pub period_s: Option<f64>,
    last_trajectory_t: Option<f64>,
    #[serde(skip)]
    last_series_t: Option<f64>,
    /// The last sample of the series is the latest, not a due one.
    #[serde(skip)]
    tail_is_latest: bool,
}

impl Metrics {
    /// Notes an event.
    pub fn event(&mut self, t: f64, who: &str, what: &str) {
        self.events.push((t, who.to_string(), what.to_string()));
    }

    fn pair_mut(&mut self, a: &'static str, b: &'static str) -> &mut PairFigures {
        let key = if a <= b { (a, b) } else { (b, a) };
        let k = match self.by_pair.iter().position(|p| p.key == key) {
            Some(k) => k,
            None => {
                let at = self
                    .by_pair
                    .iter()
                    .position(|p| p.key > key)
                    .unwrap_or(self.by_pair.len());
                self.by_pair.insert(
                    at,
                    PairFigures {
                        pair: format!("{} – {}", key.0, key.1),
                        min_separation_m: None,
                        collisions: 0,
                        key,
                    },
                );
                at
            }
        };
        &mut self.by_pair[k]
    }

    /// Notes a collision between bodies of classes `a` and `b`.
    pub fn collision(&mut self, a: &'static str, b: &'static str) {
        self.pair_mut(a, b).collisions += 1;
    }

    /// Notes a gap between two bodies of classes `a` and `b` (b is [`OBSTACLE_CLASS`] for a
    /// static obstacle), metres.
    pub fn gap(&mut self, a: &'static str, b: &'static str, gap: f64) {
        let least = |m: &mut Option<f64>| *m = Some(m.map_or(gap, |m: f64| m.min(gap)));
        if b == OBSTACLE_CLASS {
            least(&mut self.min_obstacle_clearance_m);
        } else {
            least(&mut self.min_separation_m);
        }
        least(&mut self.pair_mut(a, b).min_separation_m);
    }

    /// Notes what robot `robot`'s Controller reports this step: whether it is stuck (holding
    /// still, a level) and whether it stalled (an escape begins, a pulse). Being stuck opens a
    /// [`Freeze`] and its end closes it; a stall is a freeze closed at once. Returns `Some(true)`
    /// when a stuck freeze began and `Some(false)` when one ended.
    pub fn stuck(
        &mut self,
        t: f64,
        robot: usize,
        name: &str,
        (stuck, stalled): (bool, bool),
        at: (f64, f64),
    ) -> Option<bool> {
        let freeze = |to_s| Freeze {
            robot,
            name: name.to_string(),
            from_s: t,
            to_s,
            at,
        };
        if stalled && !stuck {
            self.freezes.push(freeze(Some(t)));
        }
        let open = self
            .freezes
            .iter_mut()
            .rev()
            .find(|f| f.robot == robot && f.to_s.is_none());
        match (open, stuck) {
            (None, true) => {
                self.freezes.push(freeze(None));
                Some(true)
            }
            (Some(f), false) => {
                f.to_s = Some(t);
                Some(false)
            }
            _ => None,
        }
    }

    /// The freezes still open: robots frozen when the run ended.
    pub fn permanent_freezes(&self) -> impl Iterator<Item = &Freeze> {
        self.freezes.iter().filter(|f| f.to_s.is_none())
    }

    /// Notes a formation of the sequence.
    pub fn formation(&mut self, t: f64, shape: Shape) {
        self.formations.push((t, shape));
    }

    /// Keeps a sample (its poses as trajectory rows every 0.1 s or every `period_s`, if
    /// recording).
    pub fn push(&mut self, mut sample: Sample, record: bool) {
        let rows_every = self.period_s.unwrap_or(TRAJECTORY_PERIOD_S);
        let due = self
            .last_trajectory_t
            .is_none_or(|last| sample.t - last >= rows_every - 1e-9);
        if record && due {
            self.last_trajectory_t = Some(sample.t);
            self.trajectories.extend_from_slice(&sample.poses);
        }
        // Dropped, not cleared: a kept sample must not hold a row buffer's capacity.
        sample.poses = Vec::new();
        match (record, self.period_s) {
            (true, None) => self.series.push(sample),
            (true, Some(every)) => {
                let due = self
                    .last_series_t
                    .is_none_or(|last| sample.t - last >= every - 1e-9);
                if self.tail_is_latest {
                    self.series.pop();
                }
                if due {
                    self.last_series_t = Some(sample.t);
                }
                self.tail_is_latest = !due;
                self.series.push(sample);
            }
            (false, _) if self.series.is_empty() => self.series.push(sample),
            (false, _) => {
                if let Some(last) = self.series.last_mut() {
                    *last = sample;
                }
            }
        }
    }

    /// The first time the paper-sense error fell to `threshold` and stayed there to the end.
    pub fn converged_at(&self, threshold: f64, from: f64) -> Option<f64> {
        let mut since = None;
        for s in self.series.iter().filter(|s| s.t >= from) {
            match s.error_bar {
                Some(e) if e <= threshold => {
                    since.get_or_insert(s.t);
                }
                _ => since = None,
            }
        }
        since
    }
}
