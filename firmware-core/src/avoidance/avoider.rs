//! The avoider: from (pose, velocity, goal, obstacles) to a desired velocity, once per control step.
//!
//! # The rules, in the order a step applies them
//!
//! 1. **Radii.** Each obstacle gets its time-variable cycle radius
//!    r = R_obstacle + R_robot + d_margin + τ·min(|v̄|, cap) ([`time_variable_radius`]), with v̄
//!    the larger of the actual relative velocity (robot's minus obstacle's) and the intended one
//!    (the free velocity toward the goal minus the obstacle's): a robot slowing down to turn must
//!    not shrink the cycle under itself, which would chatter. If the goal lies inside a cycle but
//!    outside the safety circle (R_obstacle + R_robot + d_margin) the cycle shrinks to pass
//!    through the goal, never below the safety circle; a goal inside the safety circle of a
//!    static obstacle is reported as [`StuckReason::GoalBlocked`] (a teammate or a moving
//!    obstacle on the goal will move on). Obstacles more than `lookahead` beyond their cycle are
//!    out of range: they count only for clusters (rule 4).
//! 2. **Engaging (Kim et al.).** An obstacle is engaged when the straight relative path to the goal
//!    (the free velocity minus the obstacle's velocity, followed until the goal is reached) comes
//!    closer to its core (centre or wall line) than its radius r, and actually approaches it. A
//!    second pass checks the velocity the fields produced the same way over the look-ahead
//!    distance, so that following one cycle does not run into another obstacle's; no longer,
//!    though, than the robot needs to reach the goal at the free speed: what lies beyond the goal
//!    is not on its way (in a column the teammate ahead always is, a formation's spacing away).
//! 3. **Leaving.** An engaged obstacle is left once the straight path to the goal clears it:
//!    either it passes it at r·(1 + h) or more, or it leads away from it by more than the angle δ
//!    (the robot is past the tangent point). Distance along a straight line to a convex set is
//!    convex, so once the path recedes it never comes back: leaving does not chatter back into
//!    engaging.
//! 4. **Direction.** Obstacles the robot cannot pass between (the gap between their safety
//!    circles narrower than `passage_slack`) form a cluster, which shares one sense of rotation and
//!    is rounded as one body: no local minimum between overlapping obstacles. (Hysteresis: a robot
//!    already passing between two obstacles, which it remembers with opposite senses, keeps the
//!    passage until the safety circles themselves overlap.) A new cluster's sense is the side
//!    needing the smaller turn: from the robot, the cluster's inflated members subtend an angular
//!    interval [lo, hi] about the direction of relative motion toward the goal; passing right costs
//!    −lo, passing left costs hi; within `tie_band` the robot keeps right (counter-clockwise,
//!    obstacle on its left). The chosen sense is remembered per obstacle (by map index, teammate id,
//!    or for scan obstacles by position) and kept while it is engaged and for `sense_memory` after;
//!    within a cluster the sense of the obstacle that governed last wins: the robot never chatters
//!    between the two senses. The road rule overrides all this: a cluster with a teammate in it is
//!    always rounded counter-clockwise. Teammates avoid each other at the same time; in opposite
//!    senses their fields would carry both the same way side by side without end, in the same
//!    sense they revolve about each other and part. Except where the cluster holds a wall (a
//!    segment): a wall need not have a way round on both sides (a corridor's ends are out of
//!    reach), and counter-clockwise round a wall on the robot's right runs backward along it,
//!    without end; such a cluster (a teammate close to a wall) gets the side the geometry gives,
//!    the free one. A robot whose teammate leaves the wall's cluster may change its sense once,
//!    to the road rule's (meeting head-on by a wall, both first turn to the free side; then one
//!    of them passes on the wall's side).
//! 5. **Combining.** Among the engaged obstacles the one whose cycle the robot is deepest in, the
//!    least s = d − r, governs. Others within `blend_band` of it are blended in linearly, so the
//!    command does not jump where two cycles meet. Each engaged obstacle contributes its velocity
//!    plus the direction of its field (eq. 5 or 8) at the robot's relative position: the cycle
//!    lives in the obstacle's moving frame, so with ṗ = v_obstacle + λ f(p − c), λ > 0, the relative
//!    V̇ is λ · 2ργ(r² − V)V and the Lyapunov argument of eqs. 6-7 holds for moving obstacles and for
//!    walls (a wall's "moving virtual circle" is centred on its nearest point, which slides along
//!    the wall perpendicular to p − c, so V̇ keeps the same form). A teammate, which avoids us as we
//!    avoid it, contributes `teammate_share` (half) of its velocity, as in reciprocal velocity
//!    obstacles.
//! 6. **Speed.** The relative speed is the field's |f| (so a small ρ makes the robot pass slowly,
//!    the paper's character factor), floored at `min_speed`, capped at the free speed
//!    min(cruise, √(2·a·distance to goal)); the world speed is capped at the cruise speed keeping
//!    the relative direction where the obstacle is slower than the cruise speed.
//! 7. **Braking barrier.** Last, the desired velocity is scaled down (direction kept) so that the
//!    robot closes on no obstacle's safety circle faster than it could stop before it at
//!    `arrive_decel`: closing speed ≤ √(2·a·gap) and ≤ gap per control period, gap counted from
//!    `brake_buffer` outside the safety circle; for the velocity itself (what a legged body does)
//!    and for its part along the current heading (what a wheeled body does while it turns). Where
//!    the blend must brake, an engaged obstacle's own field is taken instead if it goes faster
//!    within the barrier (at a concave corner between cycles, the next one round leads on). A
//!    direction the barrier allows but the heading does not is handed on at 1 mm/s, so a wheeled
//!    body turns onto it in place. The limit cycles keep the robot on its cycles; the barrier
//!    keeps the margin where the body lags the field, and makes the robot stop rather than press
//!    on where fields disagree. It is a safety filter on top of the paper's method, not part of
//!    it.
//! 8. **Stuck.** The avoider tracks the best distance to the goal; no improvement by
//!    `progress_min` within `stuck_window` latches [`StuckReason::NoProgress`] until the goal moves
//!    (by more than `goal_change`) or [`Avoider::reset`]. So a robot either arrives or says it is
//!    stuck: there is no silent local minimum.

use super::geom::{
    MAX_COORD_M, MAX_SPEED_M_S, angle_between, norm, norm2, point_segment_distance2,
    segment_segment_distance2, vec_within,
};
use super::limit_cycle::{Rotation, time_variable_radius};
use super::obstacle::{Obstacle, ObstacleSource, Obstacles, Shape};
use crate::config::MAX_OBSTACLES;
use crate::fastmath::sin_cos;
use crate::geometry::{Pose, Vec2};
use crate::inplace::init_fields;
use crate::time::{Duration, Instant};
use core::f32::consts::FRAC_PI_2;
use core::fmt;
use core::mem::MaybeUninit;

/// The avoider's parameters, SI units. [`AvoiderParams::default`] suits a Pioneer-class robot
/// (0.25 m radius, 0.5 m/s); [`Avoider::new_checked`] validates them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AvoiderParams {
    /// The robot's radius, metres.
    pub robot_radius: f32,
    /// The clearance the robot promises to keep from every obstacle's surface, metres.
    pub safety_margin: f32,
    /// τ of the radius formula, seconds: age of obstacle estimates + a control period + the time
    /// the body needs to turn onto the field.
    pub reaction_time: f32,
    /// Largest relative speed the radius grows with, m/s.
    pub relative_speed_cap: f32,
    /// Speed when the way is free, m/s.
    pub cruise_speed: f32,
    /// Least speed while avoiding, m/s (the field vanishes at a cycle's centre).
    pub min_speed: f32,
    /// Deceleration of the approach to the goal, m/s²: the free speed is
    /// min(cruise, √(2·a·distance)).
    pub arrive_decel: f32,
    /// Distance to the goal that counts as arrived, metres.
    pub goal_tolerance: f32,
    /// How far beyond its cycle an obstacle is considered, metres.
    pub lookahead: f32,
    /// h: an engaged obstacle is left when the path to the goal passes it at r·(1 + h).
    pub leave_margin: f32,
    /// δ, radians: an engaged obstacle is left when the path to the goal leads away from it by
    /// more than 90° + δ.
    pub leave_angle: f32,
    /// Radians: when both ways round a new cluster differ by less, keep right.
    pub tie_band: f32,
    /// The share of a teammate's velocity added to the field of its cycle, in [0, 1]. A teammate
    /// avoids us as we avoid it; if both fed the other's whole velocity forward, two robots
    /// avoiding each other could carry each other off. Half each, as in reciprocal velocity
    /// obstacles.
    pub teammate_share: f32,
    /// Metres: two obstacles are one cluster (the robot does not try to pass between them) unless
    /// the gap between their safety circles is at least this wide.
    pub passage_slack: f32,
    /// Metres: engaged obstacles whose s is within this of the governing one's are blended in.
    pub blend_band: f32,
    /// No progress toward the goal for this long means stuck.
    pub stuck_window: Duration,
    /// Metres: the least improvement of the best distance to the goal that counts as progress.
    pub progress_min: f32,
    /// Metres: a goal moving this far restarts the progress watch.
    pub goal_change: f32,
    /// Metres: the braking barrier stops the robot this far outside the safety circles, room for
    /// the body's lag (a wheeled body that turns while braking closes in a little more than the
    /// command says; a few millimetres in the tests).
    pub brake_buffer: f32,
    /// How long the sense chosen for an obstacle is remembered after it was last engaged.
    pub sense_memory: Duration,
}

impl Default for AvoiderParams {
    fn default() -> Self {
        Self {
            robot_radius: 0.25,
            safety_margin: 0.10,
            reaction_time: 0.3,
            relative_speed_cap: 2.0,
            cruise_speed: 0.5,
            min_speed: 0.1,
            arrive_decel: 0.5,
            goal_tolerance: 0.05,
            lookahead: 1.0,
            leave_margin: 0.1,
            leave_angle: 0.1,
            tie_band: 0.1,
            passage_slack: 0.1,
            teammate_share: 0.5,
            blend_band: 0.15,
            stuck_window: Duration::from_secs(30),
            progress_min: 0.1,
            goal_change: 0.5,
            brake_buffer: 0.02,
            sense_memory: Duration::from_secs(5),
        }
    }
}

/// Why [`AvoiderParams`] were refused: the name of the first offending field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParamsError {
    /// The field.
    pub field: &'static str,
}

impl fmt::Display for ParamsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "avoider parameter `{}` out of range", self.field)
    }
}

impl core::error::Error for ParamsError {}

impl AvoiderParams {
    // Boot-time code, reached from two constructors: one copy, not one inlined into each.
    #[inline(never)]
    pub(crate) fn validate(&self) -> Result<(), ParamsError> {
        let positive = |v: f32, max: f32, field| within(v, true, max, field);
        let non_negative = |v: f32, max: f32, field| within(v, false, max, field);
        positive(self.robot_radius, 100.0, "robot_radius")?;
        non_negative(self.safety_margin, 100.0, "safety_margin")?;
        non_negative(self.reaction_time, 10.0, "reaction_time")?;
        non_negative(self.relative_speed_cap, MAX_SPEED_M_S, "relative_speed_cap")?;
        positive(self.cruise_speed, MAX_SPEED_M_S, "cruise_speed")?;
        positive(self.min_speed, self.cruise_speed, "min_speed")?;
        positive(self.arrive_decel, 1.0e3, "arrive_decel")?;
        positive(self.goal_tolerance, 100.0, "goal_tolerance")?;
        positive(self.lookahead, 1.0e3, "lookahead")?;
        non_negative(self.leave_margin, 10.0, "leave_margin")?;
        non_negative(self.leave_angle, 1.0, "leave_angle")?;
        non_negative(self.tie_band, 1.0, "tie_band")?;
        non_negative(self.passage_slack, 100.0, "passage_slack")?;
        non_negative(self.teammate_share, 1.0, "teammate_share")?;
        non_negative(self.blend_band, 100.0, "blend_band")?;
        if self.stuck_window.micros() <= 0 {
            return Err(ParamsError {
                field: "stuck_window",
            });
        }
        positive(self.progress_min, 1.0e3, "progress_min")?;
        non_negative(self.goal_change, 1.0e3, "goal_change")?;
        non_negative(self.brake_buffer, 10.0, "brake_buffer")?;
        if self.sense_memory.micros() < 0 {
            return Err(ParamsError {
                field: "sense_memory",
            });
        }
        Ok(())
    }
}

/// `v` finite and in (0, max] (`positive`) or [0, max], else `field`'s error: one copy for every
/// field of [`AvoiderParams::validate`], a call each instead of the comparisons inlined.
#[inline(never)]
fn within(v: f32, positive: bool, max: f32, field: &'static str) -> Result<(), ParamsError> {
    let above_min = if positive { v > 0.0 } else { v >= 0.0 };
    if v.is_finite() && above_min && v <= max {
        Ok(())
    } else {
        Err(ParamsError { field })
    }
}

/// Why the avoider stopped trying.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StuckReason {
    /// The best distance to the goal did not improve by `progress_min` within `stuck_window`.
    NoProgress,
    /// The goal lies inside an obstacle's safety circle: it cannot be reached keeping the margin.
    GoalBlocked,
}

/// What the avoider asks of the body this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Steer {
    /// Nothing in the way: this velocity (world frame, m/s) heads straight for the goal.
    Free {
        /// Desired velocity, world frame, m/s.
        velocity: Vec2,
    },
    /// Following limit cycles.
    Avoiding {
        /// Desired velocity, world frame, m/s.
        velocity: Vec2,
        /// The obstacle whose cycle governs.
        governing: ObstacleSource,
        /// The sense in which the robot goes round it.
        rotation: Rotation,
    },
    /// Within `goal_tolerance` of the goal: hold still.
    Arrived,
    /// The avoider gives up until the goal changes or it is reset: hold still and tell someone.
    Stuck(StuckReason),
    /// The pose, velocity or goal was NaN, infinite or beyond ±10 km: hold still.
    Invalid,
}

impl Steer {
    /// The desired velocity: zero unless `Free` or `Avoiding`. Always finite.
    pub fn velocity(&self) -> Vec2 {
        match *self {
            Steer::Free { velocity } | Steer::Avoiding { velocity, .. } => velocity,
            _ => Vec2::zeros(),
        }
    }
}

/// What the avoider remembers of one obstacle between steps.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Record {
    source: ObstacleSource,
    /// The obstacle's core point when last seen (to recognise scan obstacles).
    anchor: Vec2,
    rotation: Rotation,
    engaged: bool,
    /// It governed the last step's command.
    governing: bool,
    last_engaged: Instant,
}

/// The speed, m/s, at which the braking barrier still hands on a direction it allows but the
/// heading does not: a wheeled body turns in place toward it (1 mm/s: 2 mm in the time a turn
/// takes).
const CREEP_SPEED: f32 = 1.0e-3;

/// Per-step working data of one obstacle.
#[derive(Debug, Clone, Copy)]
struct Work {
    /// Core point nearest the robot: the centre of the cycle.
    q: Vec2,
    /// Distance from the robot to `q`.
    d: f32,
    /// Cycle radius.
    r: f32,
    /// Safety radius: size + robot radius + margin.
    safety: f32,
    /// d − r.
    s: f32,
    in_range: bool,
    record: Option<usize>,
    cluster: usize,
    was_engaged: bool,
    engaged: bool,
    rotation: Option<Rotation>,
}

const EMPTY_WORK: Work = Work {
    q: Vec2::new(0.0, 0.0),
    d: 0.0,
    r: 0.0,
    safety: 0.0,
    s: 0.0,
    in_range: false,
    record: None,
    cluster: 0,
    was_engaged: false,
    engaged: false,
    rotation: None,
};

/// Time-variable limit-cycle obstacle avoidance (Section 2.3 of the paper), one robot.
///
/// Call [`Avoider::steer`] once per control step. It keeps only the senses of rotation it chose
/// and the progress watch between calls, in static memory.
///
/// ```
/// use firmware_core::avoidance::{Avoider, AvoiderParams, Obstacle, ObstacleSource, Obstacles, Steer};
/// use firmware_core::geometry::{Pose, Vec2};
/// use firmware_core::time::Instant;
///
/// let mut avoider = Avoider::new_checked(AvoiderParams::default()).unwrap();
/// let mut obstacles = Obstacles::new();
/// // A post of 0.3 m radius right between the robot and its goal.
/// let post = Obstacle::circle(ObstacleSource::Map(0), Vec2::new(1.5, 0.0), 0.3).unwrap();
/// obstacles.push(post).unwrap();
///
/// let pose = Pose::new(0.0, 0.0, 0.0);
/// let steer = avoider.steer(Instant::ZERO, pose, Vec2::zeros(), Vec2::new(4.0, 0.0), &obstacles);
/// let Steer::Avoiding { velocity, governing, .. } = steer else { panic!("{steer:?}") };
/// assert_eq!(governing, ObstacleSource::Map(0));
/// // A tie: the robot keeps right (counter-clockwise round the post), so it swerves to -y.
/// assert!(velocity.y < 0.0 && velocity.x > 0.0);
/// assert!(velocity.norm() <= AvoiderParams::default().cruise_speed * 1.0001);
/// ```
#[derive(Debug, Clone)]
pub struct Avoider {
    params: AvoiderParams,
    records: heapless::Vec<Record, MAX_OBSTACLES>,
    goal_ref: Option<Vec2>,
    best_distance: f32,
    best_at: Instant,
    stuck: bool,
    /// When `steer` was last called: the control period, for the braking barrier.
    last_call: Option<Instant>,
    /// sin(`leave_angle`), computed once.
    sin_leave: f32,
}

impl Avoider {
    /// An avoider with these parameters.
    ///
    /// # Errors
    /// [`ParamsError`] naming the first parameter that is not finite or out of its range
    /// (positive sizes and speeds, `min_speed` ≤ `cruise_speed`, a positive `stuck_window`).
    pub fn new_checked(params: AvoiderParams) -> Result<Self, ParamsError> {
        crate::inplace::build(|slot| Self::init_in(slot, params))
    }

    /// [`Avoider::new_checked`] built in `slot` (the Controller's in-place construction);
    /// returns the avoider in the slot.
    ///
    /// # Errors
    /// As [`Avoider::new_checked`]; the slot is left uninitialised.
    pub fn init_in(
        slot: &mut MaybeUninit<Self>,
        params: AvoiderParams,
    ) -> Result<&mut Self, ParamsError> {
        params.validate()?;
        Ok(init_fields!(slot; Self {
            params = params;
            records = heapless::Vec::new();
            goal_ref = None;
            best_distance = f32::INFINITY;
            best_at = Instant::ZERO;
            stuck = false;
            last_call = None;
            sin_leave = sin_cos(params.leave_angle).0;
        }))
    }

    /// The parameters.
    pub fn params(&self) -> &AvoiderParams {
        &self.params
    }

    /// Forgets the chosen senses and restarts the progress watch (clears a latched `Stuck`).
    pub fn reset(&mut self) {
        self.records.clear();
        self.goal_ref = None;
        self.best_distance = f32::INFINITY;
        self.stuck = false;
        self.last_call = None;
    }

    /// The sense of rotation currently remembered for an obstacle with a stable identity.
    pub fn remembered_rotation(&self, source: ObstacleSource) -> Option<Rotation> {
        if source == ObstacleSource::Scan {
            return None;
        }
        self.records
            .iter()
            .find(|r| r.source == source)
            .map(|r| r.rotation)
    }

    /// One control step: the desired velocity for a robot at `pose` moving at `velocity` (world
    /// frame, m/s) toward `goal` among `obstacles`, at time `now`.
    ///
    /// Costs O(n²) in the obstacles in range (for the clusters), a few `sqrtf` per obstacle and
    /// three `atan2f` per member of a newly engaged cluster.
    ///
    /// Returns [`Steer::Invalid`] (and changes nothing) if the pose, velocity or goal is not
    /// finite or beyond ±10 km (±100 m/s). The velocity of the result is always finite and no
    /// faster than the cruise speed (where obstacles are slower than it).
    ///
    /// Call it only while the robot is meant to make for `goal`: the progress watch counts the
    /// time between calls, so after the robot held still on purpose (its own slot of the
    /// formation protocol, say) call [`Avoider::reset`] before steering again.
    pub fn steer(
        &mut self,
        now: Instant,
        pose: Pose,
        velocity: Vec2,
        goal: Vec2,
        obstacles: &Obstacles,
    ) -> Steer {
        let p = pose.position();
        if !(pose.is_finite()
            && vec_within(p, MAX_COORD_M)
            && vec_within(velocity, MAX_SPEED_M_S)
            && vec_within(goal, MAX_COORD_M))
        {
            return Steer::Invalid;
        }
        let prm = self.params;
        // The control period (bounded: a long pause says nothing about the next one).
        let period = self
            .last_call
            .map_or(0.0, |t| (now - t).secs_f32().clamp(0.0, 0.2));
        self.last_call = Some(now);
        let to_goal = goal - p;
        let dist = norm(to_goal);

        // Progress watch (rule 8).
        if self
            .goal_ref
            .is_none_or(|g| norm(g - goal) > prm.goal_change)
        {
            self.goal_ref = Some(goal);
            self.best_distance = dist;
            self.best_at = now;
            self.stuck = false;
        }
        if dist < self.best_distance - prm.progress_min {
            self.best_distance = dist;
            self.best_at = now;
        }
        if dist <= prm.goal_tolerance {
            self.best_distance = dist;
            self.best_at = now;
            self.release_all();
            return Steer::Arrived;
        }
        if now - self.best_at > prm.stuck_window {
            self.stuck = true;
        }
        if self.stuck {
            return Steer::Stuck(StuckReason::NoProgress);
        }

        let goal_dir = to_goal / dist;
        let free_speed = prm
            .cruise_speed
            .min(crate::fastmath::sqrt(2.0 * prm.arrive_decel * dist));
        let free_velocity = goal_dir * free_speed;

        // Rule 1: radii, range, goal inside a cycle.
        let obs = obstacles.as_slice();
        let mut work = [EMPTY_WORK; MAX_OBSTACLES];
        let mut blocked = false;
        let robot_speed = norm(velocity);
        for (w, o) in work.iter_mut().zip(obs) {
            let q = o.core_point(p);
            let d = norm(p - q);
            let safety = o.size() + prm.robot_radius + prm.safety_margin;
            let still = o.velocity() == Vec2::zeros();
            // The larger of the actual and the intended relative speed: slowing down to turn
            // must not shrink the cycle under the robot (that would chatter).
            let rel_speed = if still {
                robot_speed.max(free_speed)
            } else {
                norm(velocity - o.velocity()).max(norm(free_velocity - o.velocity()))
            };
            let mut r =
                time_variable_radius(safety, rel_speed, prm.reaction_time, prm.relative_speed_cap);
            let goal_gap2 = norm2(goal - o.core_point(goal));
            if goal_gap2 < r * r {
                let goal_gap = crate::fastmath::sqrt(goal_gap2);
                // Only a static obstacle blocks a goal: a teammate or a mover on it will move on
                // (and one that parks there is caught by the progress watch).
                let moves = !still || matches!(o.source(), ObstacleSource::Teammate(_));
                if goal_gap < safety && !moves {
                    blocked = true;
                } else {
                    r = r.min(safety.max(goal_gap - 0.5 * prm.goal_tolerance));
                }
            }
            *w = Work {
                q,
                d,
                r,
                safety,
                s: d - r,
                in_range: d - r <= prm.lookahead,
                ..EMPTY_WORK
            };
        }
        let work = &mut work[..obs.len()];
        if blocked {
            self.release_all();
            return Steer::Stuck(StuckReason::GoalBlocked);
        }

        // Association with what was remembered.
        self.records
            .retain(|r| r.engaged || now - r.last_engaged <= prm.sense_memory);
        let mut matched = [false; MAX_OBSTACLES];
        for (w, o) in work.iter_mut().zip(obs) {
            if !w.in_range {
                continue;
            }
            w.record = self.find_record(o, &matched);
            if let Some(k) = w.record {
                if let Some(m) = matched.get_mut(k) {
                    *m = true;
                }
                if let Some(rec) = self.records.get(k) {
                    w.was_engaged = rec.engaged;
                }
            }
        }

        // Rule 4: clusters of obstacles too close to pass between (union-find over all of them:
        // a cluster's far members matter for the side to round it by).
        let mut parent = [0usize; MAX_OBSTACLES];
        for (i, slot) in parent.iter_mut().enumerate() {
            *slot = i;
        }
        for i in 0..work.len() {
            for j in (i + 1)..work.len() {
                let (Some(wi), Some(wj), Some(oi), Some(oj)) =
                    (work.get(i), work.get(j), obs.get(i), obs.get(j))
                else {
                    continue;
                };
                // Hysteresis: a robot already passing between two obstacles (it remembers
                // opposite senses for them) keeps the passage until it is narrower than the two
                // safety circles themselves, not merely narrower than the slack.
                let sense = |w: &Work| {
                    w.record
                        .and_then(|k| self.records.get(k))
                        .map(|r| r.rotation)
                };
                let passing = matches!((sense(wi), sense(wj)), (Some(a), Some(b)) if a != b);
                let slack = if passing { 0.0 } else { prm.passage_slack };
                let reach = wi.safety + wj.safety + slack;
                if core_distance2(oi, oj) < reach * reach {
                    union(&mut parent, i, j);
                }
            }
        }
        for (i, w) in work.iter_mut().enumerate() {
            w.cluster = find(&parent, i);
        }

        // Rules 2 and 3 against the straight path to the goal.
        for (w, o) in work.iter_mut().zip(obs) {
            if !w.in_range {
                continue;
            }
            let rel = free_velocity - o.velocity();
            let rel_speed = if o.velocity() == Vec2::zeros() {
                free_speed
            } else {
                norm(rel)
            };
            let horizon = if free_speed > 0.0 {
                dist / free_speed
            } else {
                0.0
            };
            let path = PathTest::new(p, rel, rel_speed, horizon, w, o);
            w.engaged = if w.was_engaged {
                !path.clears(w.r, prm.leave_margin, self.sin_leave)
            } else {
                path.enters(w.r, w.d)
            };
        }
        self.assign_rotations(work, obs, p, free_velocity);
        let (mut desired, mut gov) = self.field(work, obs, p, goal_dir, free_speed, free_velocity);

        // Rule 2, second pass: does following the field run into another cycle?
        let to_goal_time = if free_speed > 0.0 {
            dist / free_speed
        } else {
            0.0
        };
        for _ in 0..2 {
            let mut added = false;
            for (w, o) in work.iter_mut().zip(obs) {
                if !w.in_range || w.engaged {
                    continue;
                }
                let rel = desired.velocity() - o.velocity();
                let speed = norm(rel);
                if speed <= 1e-6 {
                    continue;
                }
                // No farther than the look-ahead, nor for longer than the robot needs to reach
                // the goal: what lies beyond the goal is not on the way.
                let horizon = (prm.lookahead / speed).min(to_goal_time);
                let path = PathTest::new(p, rel, speed, horizon, w, o);
                if path.enters(w.r, w.d) {
                    w.engaged = true;
                    added = true;
                }
            }
            if !added {
                break;
            }
            self.assign_rotations(work, obs, p, free_velocity);
            (desired, gov) = self.field(work, obs, p, goal_dir, free_speed, free_velocity);
        }

        self.remember(work, obs, now, gov);
        let desired = self.brake(
            desired, work, obs, p, pose.theta, period, goal_dir, free_speed,
        );
        if !vec_within(desired.velocity(), MAX_SPEED_M_S) {
            return Steer::Invalid; // unreachable with validated inputs; never hand on a NaN
        }
        desired
    }

    /// Rule 7, the braking barrier: scales the desired velocity down so that the robot closes on
    /// no obstacle's safety circle faster than it could stop before it, at `arrive_decel`:
    /// closing speed ≤ √(2·a·(d − safety)). Checked both for the velocity itself (a legged body
    /// steps along it) and for its part along the current heading (a wheeled body drives along its
    /// heading while it turns onto the velocity). Nor more than the gap in one control period.
    /// The gap is counted from `brake_buffer` outside the safety circle. Scaling keeps the
    /// direction, so the body still turns onto the field while it slows.
    #[allow(clippy::too_many_arguments)]
    fn brake(
        &self,
        steer: Steer,
        work: &[Work],
        obs: &[Obstacle],
        p: Vec2,
        theta: f32,
        period: f32,
        goal_dir: Vec2,
        free_speed: f32,
    ) -> Steer {
        let v = steer.velocity();
        if norm(v) <= 0.0 {
            return steer;
        }
        let (sin, cos) = sin_cos(theta);
        let h = Vec2::new(cos, sin);
        let (mut velocity, (mut lambda_v, mut lambda_h)) =
            (v, self.barrier(v, h, work, obs, p, period));
        // Where the blend of several fields must brake (a concave corner between cycles), an
        // engaged obstacle's own field may lead on: take whichever goes fastest within the
        // barrier. The blend wins ties.
        if lambda_v < 1.0 && matches!(steer, Steer::Avoiding { .. }) {
            let speed_cap = free_speed.max(self.params.min_speed);
            let mut best = lambda_v * norm(v);
            for (w, o) in work.iter().zip(obs) {
                if !w.engaged {
                    continue;
                }
                let candidate = cycle_velocity(
                    p - w.q,
                    w.r,
                    o,
                    w.rotation.unwrap_or(Rotation::CounterClockwise),
                    goal_dir,
                    speed_cap,
                    self.params.min_speed,
                    self.params.cruise_speed,
                    self.feed_forward(o),
                );
                let (lv, lh) = self.barrier(candidate, h, work, obs, p, period);
                if lv * norm(candidate) > best * 1.01 {
                    best = lv * norm(candidate);
                    (velocity, lambda_v, lambda_h) = (candidate, lv, lh);
                }
            }
        }
        let speed = norm(velocity);
        let mut lambda = lambda_v.min(lambda_h).clamp(0.0, 1.0);
        if lambda_v > 0.0 && lambda * speed < CREEP_SPEED && speed > 0.0 {
            // The direction is safe but the heading is not: keep the direction, at a creep, so a
            // wheeled body turns onto it in place instead of freezing.
            lambda = (CREEP_SPEED / speed).min(1.0);
        }
        let velocity = velocity * lambda;
        match steer {
            Steer::Free { .. } => Steer::Free { velocity },
            Steer::Avoiding {
                governing,
                rotation,
                ..
            } => Steer::Avoiding {
                velocity,
                governing,
                rotation,
            },
            other => other,
        }
    }

    /// The braking barrier's factors for velocity `v`: (λ for `v` itself, λ for its part along
    /// the heading `h`), each the largest in [0, 1] that keeps every closing speed within
    /// min(√(2·a·gap), gap / period), gap counted from `brake_buffer` outside the safety circle.
    fn barrier(
        &self,
        v: Vec2,
        h: Vec2,
        work: &[Work],
        obs: &[Obstacle],
        p: Vec2,
        period: f32,
    ) -> (f32, f32) {
        let along = h * h.dot(&v);
        let (mut lambda_v, mut lambda_h) = (1.0f32, 1.0f32);
        for (w, o) in work.iter().zip(obs) {
            if !w.in_range || w.d <= 1e-6 {
                continue;
            }
            let n = (p - w.q) / w.d; // outward
            let carried = o.velocity().dot(&n); // the obstacle's own motion: + toward the robot
            let (cv, ca) = (v.dot(&n), along.dot(&n)); // negative when closing in
            if cv >= 0.0 && ca >= 0.0 {
                continue;
            }
            let gap = (w.d - w.safety - self.params.brake_buffer).max(0.0);
            let braking2 = 2.0 * self.params.arrive_decel * gap;
            // Far enough that even the full closing speed could be stopped: no square root.
            if carried <= 0.0
                && cv.min(ca) * cv.min(ca) <= braking2
                && (period <= 0.0 || -cv.min(ca) * period <= gap)
            {
                continue;
            }
            let mut allowed = crate::fastmath::sqrt(braking2);
            if period > 0.0 {
                // The square root alone would let the last step cross by up to a·period².
                allowed = allowed.min(gap / period);
            }
            for (closing, lambda) in [(cv, &mut lambda_v), (ca, &mut lambda_h)] {
                if closing < 0.0 {
                    // λ·closing − carried ≥ −allowed
                    let bound = (allowed - carried) / -closing;
                    *lambda = lambda.min(bound.max(0.0));
                }
            }
        }
        (lambda_v.clamp(0.0, 1.0), lambda_h.clamp(0.0, 1.0))
    }

    /// The share of an obstacle's velocity fed forward (rule 5): all of it for an obstacle that
    /// does not avoid us, `teammate_share` of it for a teammate, which avoids us too.
    fn feed_forward(&self, o: &Obstacle) -> f32 {
        match o.source() {
            ObstacleSource::Teammate(_) => self.params.teammate_share,
            _ => 1.0,
        }
    }

    /// Marks every remembered obstacle as no longer engaged.
    fn release_all(&mut self) {
        for r in self.records.iter_mut() {
            r.engaged = false;
            r.governing = false;
        }
    }

    /// The record remembering obstacle `o`, not already matched this step.
    fn find_record(&self, o: &Obstacle, matched: &[bool; MAX_OBSTACLES]) -> Option<usize> {
        let free = |k: usize| !matched.get(k).copied().unwrap_or(true);
        match o.source() {
            ObstacleSource::Scan => {
                // Nearest remembered scan obstacle within a gate of its size + 0.25 m.
                let gate = o.size() + 0.25;
                let mut best: Option<(usize, f32)> = None;
                for (k, rec) in self.records.iter().enumerate() {
                    if rec.source != ObstacleSource::Scan || !free(k) {
                        continue;
                    }
                    let gap = norm(rec.anchor - o.core_point(rec.anchor));
                    if gap <= gate && best.is_none_or(|(_, g)| gap < g) {
                        best = Some((k, gap));
                    }
                }
                best.map(|(k, _)| k)
            }
            source => self
                .records
                .iter()
                .enumerate()
                .find(|(k, rec)| rec.source == source && free(*k))
                .map(|(k, _)| k),
        }
    }

    /// Rule 4: one sense per cluster with an engaged member, remembered or chosen.
    fn assign_rotations(&self, work: &mut [Work], obs: &[Obstacle], p: Vec2, motion: Vec2) {
        for i in 0..work.len() {
            let Some(wi) = work.get(i).copied() else {
                continue;
            };
            // Handle each cluster once, from its first engaged member.
            if !wi.engaged
                || work
                    .iter()
                    .take(i)
                    .any(|w| w.engaged && w.cluster == wi.cluster)
            {
                continue;
            }
            let cluster = wi.cluster;
            // A sense already given this step, else the best remembered one (that of the obstacle
            // which governed last step, else of one engaged last step, else of the one nearest
            // its cycle), else a fresh choice.
            let mut given = work
                .iter()
                .find(|w| w.cluster == cluster && w.rotation.is_some())
                .and_then(|w| w.rotation);
            if given.is_none() {
                let mut best: Option<((bool, bool), f32, Rotation)> = None;
                for w in work.iter().filter(|w| w.cluster == cluster) {
                    let Some(rec) = w.record.and_then(|k| self.records.get(k)) else {
                        continue;
                    };
                    let key = (rec.governing, rec.engaged);
                    let better = match best {
                        None => true,
                        Some((k, s, _)) => key > k || (key == k && w.s < s),
                    };
                    if better {
                        best = Some((key, w.s, rec.rotation));
                    }
                }
                given = best.map(|(_, _, r)| r);
            }
            // The road rule: a cluster with a teammate in it is rounded counter-clockwise, by
            // every robot. Two robots avoiding each other in opposite senses would have fields
            // that carry both the same way, side by side, forever; in the same sense they
            // revolve about each other and part. Not a cluster with a wall in it: a wall may have
            // no way round on one side (counter-clockwise round a wall on the right runs backward
            // along it), so there the geometry decides.
            let members = || work.iter().zip(obs).filter(|(w, _)| w.cluster == cluster);
            let road_rule = members()
                .any(|(_, o)| matches!(o.source(), ObstacleSource::Teammate(_)))
                && !members().any(|(_, o)| matches!(o.shape(), Shape::Segment { .. }));
            let rotation = match given {
                _ if road_rule => Rotation::CounterClockwise,
                Some(r) => r,
                None => self.choose_rotation(work, obs, p, motion, cluster),
            };
            for w in work.iter_mut().filter(|w| w.cluster == cluster) {
                w.rotation = Some(rotation);
            }
        }
    }

    /// Rule 4, a fresh choice: the side of the cluster needing the smaller turn from the
    /// direction of relative motion, keeping right within the tie band.
    fn choose_rotation(
        &self,
        work: &[Work],
        obs: &[Obstacle],
        p: Vec2,
        motion: Vec2,
        cluster: usize,
    ) -> Rotation {
        // The reference direction: relative motion with respect to the engaged member nearest
        // its cycle (the goal direction for static obstacles).
        let mut reference = motion;
        let mut best_s = f32::INFINITY;
        for (w, o) in work.iter().zip(obs) {
            if w.engaged && w.cluster == cluster && w.s < best_s {
                best_s = w.s;
                reference = motion - o.velocity();
            }
        }
        if norm(reference) <= 1e-6 {
            return Rotation::CounterClockwise;
        }
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for (w, o) in work.iter().zip(obs) {
            if w.cluster != cluster {
                continue;
            }
            let phi_q = angle_between(reference, w.q - p);
            let mut widen = |phi: f32, dist: f32| {
                let half = half_angle(w.r, dist);
                lo = lo.min(phi - half);
                hi = hi.max(phi + half);
            };
            widen(phi_q, w.d);
            if let Shape::Segment { a, b, .. } = o.shape() {
                for end in [a, b] {
                    let phi = phi_q
                        + crate::geometry::wrap_angle(angle_between(reference, end - p) - phi_q);
                    widen(phi, norm(end - p));
                }
            }
        }
        let right_cost = (-lo).max(0.0);
        let left_cost = hi.max(0.0);
        if right_cost <= left_cost + self.params.tie_band {
            Rotation::CounterClockwise
        } else {
            Rotation::Clockwise
        }
    }

    /// Rules 5 and 6: the blended field of the engaged obstacles, or the free velocity.
    fn field(
        &self,
        work: &[Work],
        obs: &[Obstacle],
        p: Vec2,
        goal_dir: Vec2,
        free_speed: f32,
        free_velocity: Vec2,
    ) -> (Steer, Option<usize>) {
        let prm = &self.params;
        let mut gov: Option<usize> = None;
        for (i, w) in work.iter().enumerate() {
            if w.engaged && gov.and_then(|g| work.get(g)).is_none_or(|g| w.s < g.s) {
                gov = Some(i);
            }
        }
        let (Some(g), Some(gw)) = (gov, gov.and_then(|g| work.get(g))) else {
            let free = Steer::Free {
                velocity: free_velocity,
            };
            return (free, None);
        };
        let speed_cap = free_speed.max(prm.min_speed);
        let mut sum = Vec2::zeros();
        let mut weight_sum = 0.0f32;
        let mut governing_velocity = Vec2::zeros();
        for (i, (w, o)) in work.iter().zip(obs).enumerate() {
            if !w.engaged {
                continue;
            }
            let weight = if i == g {
                1.0
            } else if prm.blend_band > 0.0 {
                1.0 - (w.s - gw.s) / prm.blend_band
            } else {
                0.0
            };
            if weight <= 0.0 {
                continue;
            }
            let rotation = w.rotation.unwrap_or(Rotation::CounterClockwise);
            let v = cycle_velocity(
                p - w.q,
                w.r,
                o,
                rotation,
                goal_dir,
                speed_cap,
                prm.min_speed,
                prm.cruise_speed,
                self.feed_forward(o),
            );
            if i == g {
                governing_velocity = v;
            }
            sum += v * weight;
            weight_sum += weight;
        }
        let blended = if weight_sum > 0.0 {
            sum / weight_sum
        } else {
            governing_velocity
        };
        // Opposed fields can cancel where cycles meet: then the governing one alone.
        let velocity = if norm(blended) >= 0.5 * prm.min_speed {
            blended
        } else {
            governing_velocity
        };
        let (governing, rotation) = match (obs.get(g), gw.rotation) {
            (Some(o), Some(r)) => (o.source(), r),
            (Some(o), None) => (o.source(), Rotation::CounterClockwise),
            (None, _) => (ObstacleSource::Scan, Rotation::CounterClockwise),
        };
        let steer = Steer::Avoiding {
            velocity,
            governing,
            rotation,
        };
        (steer, Some(g))
    }

    /// Writes this step's engagements and senses back to the records.
    fn remember(&mut self, work: &[Work], obs: &[Obstacle], now: Instant, gov: Option<usize>) {
        // Records of obstacles not engaged this step are kept for `sense_memory`.
        for r in self.records.iter_mut() {
            r.engaged = false;
            r.governing = false;
        }
        for (i, (w, o)) in work.iter().zip(obs).enumerate() {
            let governing = gov == Some(i);
            let Some(rotation) = w.rotation else { continue };
            if !w.in_range {
                continue;
            }
            if let Some(rec) = w.record.and_then(|k| self.records.get_mut(k)) {
                rec.rotation = rotation;
                rec.anchor = w.q;
                rec.governing = governing;
                if w.engaged {
                    rec.engaged = true;
                    rec.last_engaged = now;
                }
            } else if w.engaged {
                let rec = Record {
                    source: o.source(),
                    anchor: w.q,
                    rotation,
                    engaged: true,
                    governing,
                    last_engaged: now,
                };
                if self.records.push(rec).is_err() {
                    // Full: replace the stalest disengaged record, if any.
                    if let Some(stale) = self
                        .records
                        .iter_mut()
                        .filter(|r| !r.engaged)
                        .min_by_key(|r| r.last_engaged)
                    {
                        *stale = rec;
                    }
                }
            }
        }
    }
}

/// asin(min(1, r/d)) without `asinf`: the half angle a disc of radius r subtends at distance d.
fn half_angle(r: f32, d: f32) -> f32 {
    if d <= r {
        FRAC_PI_2
    } else {
        crate::fastmath::atan2(r, crate::fastmath::sqrt(d * d - r * r))
    }
}

/// The squared distance between two obstacles' cores (centres or wall lines).
fn core_distance2(a: &Obstacle, b: &Obstacle) -> f32 {
    match (a.shape(), b.shape()) {
        (Shape::Circle { centre: c1, .. }, Shape::Circle { centre: c2, .. }) => norm2(c1 - c2),
        (Shape::Circle { centre, .. }, Shape::Segment { a, b, .. })
        | (Shape::Segment { a, b, .. }, Shape::Circle { centre, .. }) => {
            point_segment_distance2(centre, a, b)
        }
        (Shape::Segment { a: a1, b: b1, .. }, Shape::Segment { a: a2, b: b2, .. }) => {
            segment_segment_distance2(a1, b1, a2, b2)
        }
    }
}

fn find(parent: &[usize; MAX_OBSTACLES], mut i: usize) -> usize {
    // Depth is bounded by the count; the loop bound makes that explicit.
    for _ in 0..MAX_OBSTACLES {
        match parent.get(i) {
            Some(&p) if p != i => i = p,
            _ => break,
        }
    }
    i
}

fn union(parent: &mut [usize; MAX_OBSTACLES], i: usize, j: usize) {
    let (ri, rj) = (find(parent, i), find(parent, j));
    if ri != rj {
        let (lo, hi) = if ri < rj { (ri, rj) } else { (rj, ri) };
        if let Some(slot) = parent.get_mut(hi) {
            *slot = lo;
        }
    }
}

/// The straight relative path p + rel·t, t ∈ [0, horizon], against one obstacle's core.
struct PathTest {
    /// Squared least distance from the path to the core.
    miss2: f32,
    /// rel · (q − p): positive when the path starts toward the core point.
    toward: f32,
    /// |rel| · d, to turn `toward` into a cosine without a division.
    scale: f32,
}

impl PathTest {
    /// `speed` is |rel|, which the caller often knows already.
    fn new(p: Vec2, rel: Vec2, speed: f32, horizon: f32, w: &Work, o: &Obstacle) -> Self {
        let end = p + rel * horizon.max(0.0);
        let miss2 = match o.shape() {
            Shape::Circle { centre, .. } => point_segment_distance2(centre, p, end),
            Shape::Segment { a, b, .. } => segment_segment_distance2(p, end, a, b),
        };
        Self {
            miss2,
            toward: rel.dot(&(w.q - p)),
            scale: speed * w.d,
        }
    }

    /// Whether the path enters the cycle and actually approaches the obstacle.
    fn enters(&self, r: f32, d: f32) -> bool {
        let closer = (d - 1e-4).max(0.0);
        self.miss2 < r * r && self.miss2 < closer * closer && self.toward > 0.0
    }

    /// Whether the path clears the cycle with margin (rule 3): it passes at r·(1 + margin) or
    /// more, or leads away from the core by more than 90° + δ (`sin_delta` = sin δ).
    fn clears(&self, r: f32, margin: f32, sin_delta: f32) -> bool {
        let reach = r * (1.0 + margin);
        self.miss2 >= reach * reach || self.toward <= -sin_delta * self.scale
    }
}

/// Rules 5 and 6 for one obstacle: its velocity plus the direction of its field at `rel_pos`,
/// at the field's speed within [min_speed, speed_cap], the world speed capped at `cruise`.
#[allow(clippy::too_many_arguments)]
fn cycle_velocity(
    rel_pos: Vec2,
    r: f32,
    o: &Obstacle,
    rotation: Rotation,
    goal_dir: Vec2,
    speed_cap: f32,
    min_speed: f32,
    cruise: f32,
    feed: f32,
) -> Vec2 {
    // Eq. 5 / eq. 8 in the obstacle's frame (θ0 = 0: a circular cycle's field does not depend
    // on it, see `LimitCycle`).
    let k = o.gamma() * (r * r - rel_pos.norm_squared());
    let sgn = rotation.sign();
    let f = Vec2::new(
        o.rho() * (-sgn * rel_pos.y + k * rel_pos.x),
        o.rho() * (sgn * rel_pos.x + k * rel_pos.y),
    );
    let fnorm = norm(f);
    let dir = if fnorm > 1e-6 && fnorm.is_finite() {
        f / fnorm
    } else {
        // On the core point itself the field vanishes: leave sideways, on the chosen side.
        let right = Vec2::new(goal_dir.y, -goal_dir.x);
        if rotation == Rotation::CounterClockwise {
            right
        } else {
            -right
        }
    };
    let speed = if fnorm.is_finite() {
        fnorm.clamp(min_speed, speed_cap.max(min_speed))
    } else {
        speed_cap
    };
    let vo = o.velocity() * feed;
    let world = vo + dir * speed;
    let world_speed = norm(world);
    if world_speed <= cruise {
        return world;
    }
    // Largest λ ≤ speed with |vo + λ dir| = cruise, keeping the relative direction.
    let b = vo.dot(&dir);
    let c = vo.norm_squared() - cruise * cruise;
    let disc = b * b - c;
    if c <= 0.0 && disc >= 0.0 {
        let lambda = (-b + crate::fastmath::sqrt(disc)).clamp(0.0, speed);
        let v = vo + dir * lambda;
        if norm(v) <= cruise * 1.0001 {
            return v;
        }
    }
    // The obstacle outruns the robot: the direction cannot be kept, only the speed limit.
    world * (cruise / world_speed)
}
