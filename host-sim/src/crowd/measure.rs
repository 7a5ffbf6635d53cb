//! What the crowd benchmark measures, one rule for both runners: a [`Recorder`] watches the
//! bodies of a [`World`] once per control step, whichever runner moved them.
//!
//! - **Arrived**: the body's centre is within its own radius of its goal (RVO2's `reachedGoal`);
//!   a robot's arrival time is when it last came within it (it may be pushed out and come back).
//! - **Path ratio**: the distance the body travelled, summed over control steps, over the
//!   straight line from its start to its goal; over the robots that arrived.
//! - **Separation**: the smallest gap between two bodies' surfaces (negative: they overlap), and
//!   between a body and an obstacle, at every control step ([`World::close_gaps`]).
//! - **Overlaps**: pairs whose surfaces interpenetrate, each counted once as it begins, with the
//!   world's collision hysteresis ([`CONTACT_HYSTERESIS_S`]).
//! - **Stalls**: the firmware avoider's own progress rule applied from outside: the best distance
//!   to the goal does not improve by `progress_min` within `stuck_window`
//!   ([`AvoiderParams::default`]); it ends when the robot improves again or arrives. For ORCA,
//!   which reports nothing, this is its freeze count; for hetform the freezes are the
//!   Controller's own events, and the stalls a check on them.

use std::collections::HashMap;

use firmware_core::avoidance::AvoiderParams;
use serde::{Deserialize, Serialize};

use crate::world::geometry::{Obstacle, P2};
use crate::world::{CONTACT_HYSTERESIS_S, OBSTACLE, World};

/// Trails for the plots are sampled this often, seconds.
pub const TRAIL_EVERY_S: f64 = 0.2;

/// The geometry both runners share: where each robot starts and is bound, its body, the
/// obstacles.
#[derive(Debug, Clone)]
pub struct Course {
    /// Start positions.
    pub start: Vec<P2>,
    /// Goals.
    pub goal: Vec<P2>,
    /// Body radii, metres.
    pub radius: Vec<f64>,
    /// Top speeds, m/s.
    pub max_speed: Vec<f64>,
    /// Static obstacles.
    pub obstacles: Vec<Obstacle>,
}

impl Course {
    /// Robots.
    pub fn len(&self) -> usize {
        self.start.len()
    }

    /// No robots.
    pub fn is_empty(&self) -> bool {
        self.start.is_empty()
    }
}

/// The host's progress watch of one robot (the avoider's rule 8, from outside).
#[derive(Debug, Clone, Copy)]
struct Watch {
    best: f64,
    best_at: f64,
    stalled: bool,
}

/// Watches one run.
#[derive(Debug, Clone)]
pub struct Recorder {
    course: Course,
    last: Vec<P2>,
    path: Vec<f64>,
    inside_since: Vec<Option<f64>>,
    min_gap: Option<f64>,
    min_obstacle: Option<f64>,
    /// Pairs overlapping, with the time they last did.
    touching: HashMap<(usize, usize), f64>,
    overlaps: u64,
    watch: Vec<Watch>,
    stalls: usize,
    stuck_window_s: f64,
    progress_min_m: f64,
    trails: Vec<Vec<(f64, f64)>>,
    next_trail_t: f64,
    t: f64,
}

impl Recorder {
    /// A recorder for `course`, its bodies at their starts at time 0.
    pub fn new(course: Course) -> Self {
        let n = course.len();
        let avoider = AvoiderParams::default();
        let watch = course
            .start
            .iter()
            .zip(&course.goal)
            .map(|(s, g)| Watch {
                best: s.dist(*g),
                best_at: 0.0,
                stalled: false,
            })
            .collect();
        Self {
            last: course.start.clone(),
            path: vec![0.0; n],
            inside_since: vec![None; n],
            min_gap: None,
            min_obstacle: None,
            touching: HashMap::new(),
            overlaps: 0,
            watch,
            stalls: 0,
            stuck_window_s: avoider.stuck_window.secs_f32() as f64,
            progress_min_m: avoider.progress_min as f64,
            trails: course.start.iter().map(|p| vec![(p.x, p.y)]).collect(),
            next_trail_t: TRAIL_EVERY_S,
            t: 0.0,
            course,
        }
    }

    /// The course.
    pub fn course(&self) -> &Course {
        &self.course
    }

    /// Takes the bodies of `world` (the course's robots, by index) at time `t`.
    pub fn observe(&mut self, t: f64, world: &World) {
        self.t = t;
        for (i, body) in world.bodies.iter().enumerate().take(self.course.len()) {
            let p = body.position;
            self.path[i] += p.dist(self.last[i]);
            self.last[i] = p;
            let d = p.dist(self.course.goal[i]);
            let inside = d < self.course.radius[i];
            match (inside, self.inside_since[i]) {
                (true, None) => self.inside_since[i] = Some(t),
                (false, Some(_)) => self.inside_since[i] = None,
                _ => {}
            }
            let w = &mut self.watch[i];
            if inside || d < w.best - self.progress_min_m {
                w.best = d;
                w.best_at = t;
                w.stalled = false;
            } else if !w.stalled && t - w.best_at > self.stuck_window_s {
                w.stalled = true;
                self.stalls += 1;
            }
        }
        if t + 1e-9 >= self.next_trail_t {
            self.next_trail_t += TRAIL_EVERY_S;
            for (trail, p) in self.trails.iter_mut().zip(&self.last) {
                trail.push((p.x, p.y));
            }
        }
        let (mut min_gap, mut min_obstacle) = (self.min_gap, self.min_obstacle);
        let mut overlapping = Vec::new();
        let n = self.course.len();
        world.close_gaps(crate::sim::metrics::GAP_REACH_M, |i, j, gap| {
            if i >= n || (j < OBSTACLE && j >= n) {
                return;
            }
            let least = |m: &mut Option<f64>| *m = Some(m.map_or(gap, |m: f64| m.min(gap)));
            if j >= OBSTACLE {
                least(&mut min_obstacle);
            } else {
                least(&mut min_gap);
            }
            if gap < 0.0 {
                overlapping.push((i, j));
            }
        });
        (self.min_gap, self.min_obstacle) = (min_gap, min_obstacle);
        for pair in overlapping {
            let new = self
                .touching
                .get(&pair)
                .is_none_or(|&last| t - last > CONTACT_HYSTERESIS_S + 1e-9);
            if new {
                self.overlaps += 1;
            }
            self.touching.insert(pair, t);
        }
        self.touching
            .retain(|_, last| t - *last <= CONTACT_HYSTERESIS_S + 1e-9);
    }

    /// Every robot is within its radius of its goal now.
    pub fn all_arrived(&self) -> bool {
        self.inside_since.iter().all(Option::is_some)
    }

    /// The figures of the run so far. `freezes` are the runner's own freeze reports, `(all,
    /// still open at the end)`, if it makes any.
    pub fn figures(&self, freezes: Option<(usize, usize)>) -> Figures {
        let arrived: Vec<usize> = (0..self.course.len())
            .filter(|&i| self.inside_since[i].is_some())
            .collect();
        let ratios: Vec<f64> = arrived
            .iter()
            .filter_map(|&i| {
                let line = self.course.start[i].dist(self.course.goal[i]);
                (line > 1e-6).then(|| self.path[i] / line)
            })
            .collect();
        let mut arrival_s: Vec<f64> = arrived
            .iter()
            .filter_map(|&i| self.inside_since[i])
            .map(|t| round(t, 2))
            .collect();
        arrival_s.sort_by(f64::total_cmp);
        let all = self.all_arrived();
        Figures {
            robots: self.course.len(),
            arrived: arrived.len(),
            all_arrived_s: all.then(|| round(self.t, 2)),
            ended_s: round(self.t, 2),
            path_ratio_mean: (!ratios.is_empty())
                .then(|| round(ratios.iter().sum::<f64>() / ratios.len() as f64, 3)),
            path_ratio_max: ratios.iter().copied().reduce(f64::max).map(|r| round(r, 3)),
            min_separation_m: self.min_gap.map(|g| round(g, 3)),
            min_obstacle_clearance_m: self.min_obstacle.map(|g| round(g, 3)),
            overlaps: self.overlaps,
            collisions: None,
            by_pair: Vec::new(),
            freezes: freezes.map(|f| f.0),
            permanent_freezes: freezes.map(|f| f.1),
            stalls: self.stalls,
            permanent_stalls: self.watch.iter().filter(|w| w.stalled).count(),
            arrival_s,
        }
    }

    /// Each robot's path, sampled every [`TRAIL_EVERY_S`] and at the end.
    pub fn trails(&self) -> Vec<Vec<(f64, f64)>> {
        let mut trails = self.trails.clone();
        for (trail, p) in trails.iter_mut().zip(&self.last) {
            if trail.last() != Some(&(p.x, p.y)) {
                trail.push((p.x, p.y));
            }
        }
        trails
    }
}

/// `v` to `digits` decimals (figures files stay readable and diff cleanly).
pub fn round(v: f64, digits: i32) -> f64 {
    let k = 10f64.powi(digits);
    (v * k).round() / k
}

/// One body pair's figures, from the simulator's metrics (hetform only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairRow {
    /// The two body classes.
    pub pair: String,
    /// Closest approach, metres (`None`: never within reach).
    pub min_separation_m: Option<f64>,
    /// Collisions the world counted.
    pub collisions: u64,
}

/// What one runner did on one scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figures {
    /// Robots in the scene.
    pub robots: usize,
    /// Robots within their radius of their goal at the end.
    pub arrived: usize,
    /// When every robot was within its radius of its goal at once (the run stops then), seconds.
    pub all_arrived_s: Option<f64>,
    /// When the run ended, seconds.
    pub ended_s: f64,
    /// Mean path / straight line over the robots that arrived.
    pub path_ratio_mean: Option<f64>,
    /// The largest.
    pub path_ratio_max: Option<f64>,
    /// Smallest gap between two robots' surfaces, metres (negative: overlap); `None`: never
    /// within the measured reach.
    pub min_separation_m: Option<f64>,
    /// Smallest gap between a robot and an obstacle, metres.
    pub min_obstacle_clearance_m: Option<f64>,
    /// Overlaps of two bodies, or a body and an obstacle, each counted once as it began.
    pub overlaps: u64,
    /// Collisions the simulated world counted (it stops a body at contact, so hetform's bodies
    /// touch but never overlap); `None` for the peer, which moves its agents without physics.
    pub collisions: Option<u64>,
    /// The simulator's figures by body pair (hetform).
    pub by_pair: Vec<PairRow>,
    /// Freezes the runner reported itself (hetform's Controller); `None` for the peer.
    pub freezes: Option<usize>,
    /// Of these, still frozen at the end.
    pub permanent_freezes: Option<usize>,
    /// Stalls by the host's progress rule.
    pub stalls: usize,
    /// Of these, still stalled at the end.
    pub permanent_stalls: usize,
    /// Each arrived robot's arrival time, sorted, seconds.
    pub arrival_s: Vec<f64>,
}

impl Figures {
    /// Contacts: the world's collisions where it counts them (every overlap is one), else
    /// overlaps.
    pub fn contacts(&self) -> u64 {
        self.collisions.unwrap_or(self.overlaps)
    }

    /// Robots frozen at the end: the runner's own reports where it makes them, else stalls.
    pub fn frozen_at_end(&self) -> usize {
        self.permanent_freezes.unwrap_or(self.permanent_stalls)
    }

    /// Freeze events: the runner's own where it reports them, else stalls.
    pub fn freeze_events(&self) -> usize {
        self.freezes.unwrap_or(self.stalls)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::body::{Body, BodySpec};

    fn world(at: &[P2]) -> World {
        let bodies = at
            .iter()
            .map(|&p| Body::new(BodySpec::PIONEER, p, 0.0))
            .collect();
        World::new(bodies, Vec::new(), Vec::new())
    }

    fn course(start: &[P2], goal: &[P2]) -> Course {
        Course {
            start: start.to_vec(),
            goal: goal.to_vec(),
            radius: vec![BodySpec::PIONEER.radius; start.len()],
            max_speed: vec![BodySpec::PIONEER.max_speed; start.len()],
            obstacles: Vec::new(),
        }
    }

    #[test]
    fn arrival_path_overlaps_and_stalls_follow_their_rules() {
        let (a0, b0) = (P2::new(0.0, 0.0), P2::new(3.0, 0.0));
        let (ga, gb) = (P2::new(2.0, 0.0), P2::new(10.0, 0.0));
        let mut rec = Recorder::new(course(&[a0, b0], &[ga, gb]));
        // A drives 2 m to its goal in 20 steps; B waits, then A drives into B and they overlap
        // twice 0.5 s apart (one overlap: the hysteresis) and once more 2 s later (a second one).
        let mut t = 0.0;
        let mut step = |rec: &mut Recorder, a: P2, b: P2| {
            t += 0.1;
            rec.observe(t, &world(&[a, b]));
        };
        for k in 1..=20 {
            step(&mut rec, P2::new(0.1 * k as f64, 0.0), b0);
        }
        assert!(!rec.all_arrived());
        let f = rec.figures(None);
        assert_eq!(f.arrived, 1);
        assert_eq!(
            f.arrival_s,
            vec![1.8],
            "within the radius (0.25 m) at 1.8 m"
        );
        assert!((f.path_ratio_mean.unwrap() - 1.0).abs() < 1e-9);
        assert_eq!(f.min_separation_m, Some(0.5));
        let touch = P2::new(2.6, 0.0);
        step(&mut rec, touch, b0);
        step(&mut rec, ga, b0);
        step(&mut rec, touch, b0);
        assert_eq!(rec.figures(None).overlaps, 1);
        for _ in 0..20 {
            step(&mut rec, ga, b0);
        }
        step(&mut rec, touch, b0);
        let f = rec.figures(None);
        assert_eq!(f.overlaps, 2);
        assert_eq!(f.min_separation_m, Some(-0.1));
        assert_eq!(
            f.arrival_s,
            Vec::<f64>::new(),
            "A was pushed out of its goal"
        );
        // B never gains 0.1 m on its goal: a stall once the avoider's window has passed, one.
        let window = AvoiderParams::default().stuck_window.secs_f32() as f64;
        let steps = (window / 0.1) as usize + 5;
        for _ in 0..steps {
            step(&mut rec, ga, b0);
        }
        let f = rec.figures(None);
        assert_eq!((f.stalls, f.permanent_stalls), (1, 1));
        // B moves on: the stall ends, and the count stays.
        step(&mut rec, ga, P2::new(3.5, 0.0));
        let f = rec.figures(None);
        assert_eq!((f.stalls, f.permanent_stalls), (1, 0));
        assert_eq!(f.arrived, 1);
    }
}
