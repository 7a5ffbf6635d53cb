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
//!    static obstacle is reported as [`StuckReason::GoalBlocked`] (a teammate, a moving obstacle
//!    or a scan circle, which may be a body at rest, on the goal will move on). Obstacles more than `lookahead` beyond their cycle are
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
//!    engaging. Where the goal is nearer the core than r·(1 + h), the margin stops half-way from the
//!    cycle to the goal: a path that ends at the goal passes the core no farther than the goal
//!    does, so the full margin could never be cleared, and a robot bound for a slot between two
//!    parked teammates would stay on one's cycle for good.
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
//!    between the two senses. The road rule overrides all this: a cluster in which an engaged
//!    member is a moving teammate is always rounded counter-clockwise. Teammates avoid each other
//!    at the same time; in opposite senses their fields would carry both the same way side by side
//!    without end, in the same sense they revolve about each other and part. A teammate moving
//!    slower than half `min_speed` is not avoiding (rule 6 keeps an avoiding robot at `min_speed`
//!    or more unless the barrier brakes it): it holds still, parked at its goal or waiting, and
//!    is rounded as any static obstacle, by the side the geometry gives; so a robot bound for a
//!    slot between parked teammates is not sent the long way round their whole row. Nor does a
//!    moving teammate that is only in the cluster, not on the robot's way, set its sense. Except
//!    where the cluster holds a wall (a segment): a wall need not have a way round on both sides
//!    (a corridor's ends are out of reach), and counter-clockwise round a wall on the robot's
//!    right runs backward along it, without end; such a cluster (a teammate close to a wall) gets
//!    the side the geometry gives, the free one. A robot whose teammate leaves the wall's cluster
//!    may change its sense once, to the road rule's (meeting head-on by a wall, both first turn
//!    to the free side; then one of them passes on the wall's side). Last, where the road rule
//!    does not apply, a still disc whose cycle holds the goal (rule 1 shrank it to pass through
//!    the goal: a neighbour of the robot's slot) is rounded the shorter way to the goal along
//!    that cycle, whatever its cluster's sense (within `tie_band` of half a turn, the
//!    cluster's): the robot is entering the cluster there, not rounding it, and the two
//!    neighbours of a slot lead it in from either side, their cycles meeting at the goal.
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
//!    `brake_buffer` outside the safety circle, counting the obstacle's own motion, but inside the
//!    safety circle not its motion away (it may have stopped since it was last seen or heard: a
//!    robot already within the margin must not close in on the strength of a stale velocity);
//!    for the velocity itself (what a legged body does)
//!    and for its part along the current heading (what a wheeled body does while it turns). Where
//!    the blend must brake, an engaged obstacle's own field is taken instead if it goes faster
//!    within the barrier (at a concave corner between cycles, the next one round leads on). A
//!    direction the barrier allows but the heading does not is handed on at 1 mm/s, so a wheeled
//!    body turns onto it in place. The limit cycles keep the robot on its cycles; the barrier
//!    keeps the margin where the body lags the field, and makes the robot stop rather than press
//!    on where fields disagree. It is a safety filter on top of the paper's method, not part of
//!    it.
//! 8. **Stalls and escapes.** The avoider tracks the best distance to the goal. No improvement
//!    by `progress_min` within `stuck_window` is a *stall* ([`Avoider::stalls`] counts them; the
//!    Controller reports each). The robot then escapes by the next rung of a fixed ladder, and
//!    the watch starts again:
//!    1. it reverses its sense of rotation round every cluster the road rule does not fix (the
//!       other way round), and *yields* for `escape_time` to any engaged teammate with priority (a lower
//!       radio id: [`Avoider::set_id`]): it holds still while that one passes;
//!    2. it backs off, for `escape_time`, straight away from the obstacle it is deepest in (through
//!       the braking barrier), then goes on in fresh senses: it forgets the remembered ones and
//!       chooses again (a sense kept from an earlier encounter may be what holds it: between two
//!       obstacles rounded the same way the fields oppose, reversed or not);
//!    3. both: backs off, then goes on in the reversed fresh senses.
//!
//!    A stall beyond the last rung latches [`StuckReason::NoProgress`] until the goal moves (by
//!    more than `goal_change`) or [`Avoider::reset`]; a goal inside a static obstacle's safety
//!    circle is [`StuckReason::GoalBlocked`] at once. Neither is retried until the goal moves.
//!
//!    **Why this cannot cycle forever.** For one goal, the best distance b only falls, and each
//!    fall that resets the ladder is by at least `progress_min`, so there are at most
//!    ⌈b₀ / progress_min⌉ of them; between two, at most [`ESCAPE_RUNGS`] stalls, each of which
//!    moves the ladder up one rung. So a robot makes at most (⌈b₀ / progress_min⌉ + 1) ·
//!    [`ESCAPE_RUNGS`] escapes toward one goal before it arrives or says it is stuck. Between
//!    teammates, yielding follows a strict total order (the radio ids): a robot yields only to a
//!    lower id, so among robots blocking each other the one with the lowest id never waits for
//!    any of them (no cycle of waiting, as with ordered locks), and the road rule of rule 4 keeps
//!    their senses compatible whatever each chose (both round each other counter-clockwise).

mod brake;
mod field;
mod outcome;
mod params;
mod path;
mod senses;

pub use outcome::{Steer, StuckReason};
pub use params::{AvoiderParams, ParamsError};

use super::limit_cycle::{Rotation, time_variable_radius};
use super::obstacle::{ObstacleSource, Obstacles, Shape};
use crate::avoidance::bounds::{MAX_COORD_M, MAX_SPEED_M_S, vec_within};
use crate::config::MAX_OBSTACLES;
use crate::fastmath::sin_cos;
use crate::geometry::{Pose, Vec2};
use crate::geometry::{norm, norm2};
use crate::inplace::init_fields;
use crate::time::Instant;
use core::mem::MaybeUninit;
use protocol::RobotId;

/// Rungs of the escape ladder (rule 8): reverse and yield, back off, both.
pub const ESCAPE_RUNGS: u8 = 3;
use path::PathTest;
use senses::{core_distance2, find, union};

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
    /// The distance the straight path must pass the core at to leave the cycle (rule 3).
    leave: f32,
    /// Safety radius: size + robot radius + margin.
    safety: f32,
    /// d − r.
    s: f32,
    /// The goal lies inside the cycle (before rule 1 shrank it to pass through the goal).
    holds_goal: bool,
    in_range: bool,
    /// Index into the records (u8: `Work` is one of [`MAX_OBSTACLES`] on the step's stack).
    record: Option<u8>,
    /// The cluster's root index.
    cluster: u8,
    was_engaged: bool,
    engaged: bool,
    rotation: Option<Rotation>,
}

const EMPTY_WORK: Work = Work {
    q: Vec2::new(0.0, 0.0),
    d: 0.0,
    r: 0.0,
    leave: 0.0,
    safety: 0.0,
    s: 0.0,
    holds_goal: false,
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
    /// Stalls so far (rule 8), never reset.
    stalls: u32,
    /// The rung of the escape ladder in force (0: none), and since when.
    rung: u8,
    rung_since: Instant,
    /// This robot's radio id: teammates with a lower one have priority (rule 8).
    id: RobotId,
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
            stalls = 0;
            rung = 0;
            rung_since = Instant::ZERO;
            id = RobotId::UNASSIGNED;
            last_call = None;
            sin_leave = sin_cos(params.leave_angle).0;
        }))
    }

    /// The parameters.
    pub fn params(&self) -> &AvoiderParams {
        &self.params
    }

    /// After the robot held still on purpose (its own slot of the formation protocol, a back-off):
    /// forgets the chosen senses, and pauses the progress watch for the time since the last
    /// [`Avoider::steer`], which was not spent making for the goal. Unlike [`Avoider::reset`] the
    /// watch goes on: a robot that holds still once a period, a shorter time than
    /// `stuck_window`, is still found making no progress (rule 8).
    pub fn resume(&mut self, now: Instant) {
        self.records.clear();
        if let Some(last) = self.last_call.filter(|&t| now > t) {
            let held = now - last;
            self.best_at += held;
            self.rung_since += held;
        }
        self.last_call = None;
    }

    /// Forgets the chosen senses and restarts the progress watch (clears a latched `Stuck`).
    pub fn reset(&mut self) {
        self.records.clear();
        self.goal_ref = None;
        self.best_distance = f32::INFINITY;
        self.stuck = false;
        self.rung = 0;
        self.last_call = None;
    }

    /// Rule 8, while an escape's `escape_time` runs: on rung 1 the robot yields (holds still) to
    /// an engaged teammate of higher priority, if any; on rungs 2 and 3 it backs off straight away
    /// from the obstacle it is deepest in. `None`: no escape behaviour applies.
    fn escape(&self, work: &[Work], obs: &[super::Obstacle], p: Vec2) -> Option<Steer> {
        let prm = &self.params;
        if self.rung == 1 {
            let (w, o) = work.iter().zip(obs).find(|(w, o)| {
                w.engaged && matches!(o.source(), ObstacleSource::Teammate(t) if t.0 < self.id.0)
            })?;
            return Some(Steer::Avoiding {
                velocity: Vec2::zeros(),
                governing: o.source(),
                rotation: w.rotation.unwrap_or(Rotation::CounterClockwise),
            });
        }
        let (w, o) = work
            .iter()
            .zip(obs)
            .filter(|(w, _)| w.in_range && w.d > 1e-6)
            .min_by(|a, b| (a.0.d - a.0.safety).total_cmp(&(b.0.d - b.0.safety)))?;
        let away = (p - w.q) / w.d;
        Some(Steer::Avoiding {
            velocity: away * prm.min_speed.max(0.5 * prm.cruise_speed),
            governing: o.source(),
            rotation: w.rotation.unwrap_or(Rotation::CounterClockwise),
        })
    }

    /// Stalls so far (rule 8): no progress for `stuck_window`, each followed by an escape. Never
    /// reset, so a caller reports each once by comparing.
    pub fn stalls(&self) -> u32 {
        self.stalls
    }

    /// The rung of the escape ladder in force (0: none; see rule 8).
    pub fn escape_rung(&self) -> u8 {
        self.rung
    }

    /// This robot's radio id, for the priority among teammates (rule 8): it yields only to lower
    /// ids. [`RobotId::UNASSIGNED`] (the default) yields to every teammate.
    pub fn set_id(&mut self, id: RobotId) {
        self.id = id;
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
    /// formation protocol, say) call [`Avoider::resume`] before steering again.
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
            self.rung = 0;
        }
        if dist < self.best_distance - prm.progress_min {
            self.best_distance = dist;
            self.best_at = now;
            self.rung = 0;
        }
        if dist <= prm.goal_tolerance {
            self.best_distance = dist;
            self.best_at = now;
            self.rung = 0;
            self.release_all();
            return Steer::Arrived;
        }
        if !self.stuck && now - self.best_at > prm.stuck_window {
            self.stalls = self.stalls.saturating_add(1);
            self.best_at = now;
            if self.rung >= ESCAPE_RUNGS {
                self.stuck = true;
            } else {
                self.rung += 1;
                self.rung_since = now;
                // Every rung changes the senses: the remembered ones reversed on rung 1, fresh
                // choices on rung 2 and reversed fresh choices on rung 3 (rule 4 reverses fresh
                // choices on odd rungs). A sense remembered from an earlier encounter may be what
                // holds the robot (two obstacles it is between, rounded the same way: their
                // fields oppose, and reversing both keeps them opposed).
                if self.rung == 1 {
                    self.reverse_senses();
                } else {
                    self.records.clear();
                }
            }
        }
        if self.stuck {
            return Steer::Stuck(StuckReason::NoProgress);
        }
        let escaping = self.rung > 0 && now - self.rung_since <= prm.escape_time;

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
            let mut leave = r * (1.0 + prm.leave_margin);
            let holds_goal = goal_gap2 < r * r;
            if holds_goal {
                let goal_gap = crate::fastmath::sqrt(goal_gap2);
                // Only a static obstacle blocks a goal: a teammate or a mover on it will move on
                // (and one that parks there is caught by the progress watch). A scan circle may
                // be a body standing still for now (a robot of another team, a teammate the
                // association did not recognise): it does not block either.
                let moves = !still
                    || matches!(o.source(), ObstacleSource::Teammate(_))
                    || (o.source() == ObstacleSource::Scan
                        && matches!(o.shape(), Shape::Circle { .. }));
                if goal_gap < safety && !moves {
                    blocked = true;
                } else {
                    r = r.min(safety.max(goal_gap - 0.5 * prm.goal_tolerance));
                }
            }
            if goal_gap2 < leave * leave {
                // Rule 3's margin stops half-way to the goal: a path that ends at the goal passes
                // no farther from the core than the goal does, so a margin beyond the goal's gap
                // would keep the robot on the cycle for good, however clear its way in.
                let goal_gap = crate::fastmath::sqrt(goal_gap2);
                leave = r.max(0.5 * (r + goal_gap)).min(leave);
            }
            *w = Work {
                q,
                d,
                r,
                leave,
                safety,
                s: d - r,
                holds_goal,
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
            w.record = self
                .find_record(o, &matched)
                .and_then(|k| u8::try_from(k).ok());
            if let Some(k) = w.record.map(usize::from) {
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
        let mut parent = [0u8; MAX_OBSTACLES];
        for (i, slot) in parent.iter_mut().enumerate() {
            *slot = u8::try_from(i).unwrap_or(u8::MAX);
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
                        .and_then(|k| self.records.get(usize::from(k)))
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
            w.cluster = u8::try_from(find(&parent, i)).unwrap_or(u8::MAX);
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
                !path.clears(w.leave, self.sin_leave)
            } else {
                path.enters(w.r, w.d)
            };
        }
        self.assign_rotations(work, obs, p, goal, free_velocity);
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
            self.assign_rotations(work, obs, p, goal, free_velocity);
            (desired, gov) = self.field(work, obs, p, goal_dir, free_speed, free_velocity);
        }

        if escaping && let Some(escape) = self.escape(work, obs, p) {
            desired = escape;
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
}
