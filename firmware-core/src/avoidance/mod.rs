//! Real-time obstacle avoidance with time-variable limit cycles (Section 2.3 of the paper,
//! eq. 5 to eq. 9, after Kim et al. 2003, "A real-time limit-cycle navigation method for fast
//! mobile robots").
//!
//! - [`LimitCycle`]: one obstacle's field, eq. 5 (clockwise) or eq. 8 (counter-clockwise), the
//!   transformation of eq. 9, the unicycle's heading and speed, the Lyapunov function of eq. 6,
//!   and the time-variable radius ([`time_variable_radius`]).
//! - [`Obstacle`], [`Obstacles`]: circles and wall segments, static or moving (teammates from
//!   their heartbeats), validated on entry, in static storage.
//! - [`Avoider`]: the per-step entry point, [`Avoider::steer`] → [`Steer`]: engaging and leaving
//!   cycles, the sense of rotation with hysteresis, clusters of obstacles too close to pass
//!   between, blending, a braking barrier, stalls and the escape ladder that provably ends. Its
//!   module documentation states every rule.
//! - [`perception`]: a laser scan into obstacles, and the narrow-passage detector.
//! - [`Tracker`]: the scan's small objects followed from scan to scan, with their velocities for
//!   eq. 5's radius (robots that are not heard: the radio is down, or they are of another team),
//!   and the teammate each was attributed to. How the Controller places teammates (sensed
//!   first, believed last) and why other teams' robots are avoided through the tracker is in the
//!   Controller's `obstacles` module.
//!
//! Motion control (turning the desired velocity into a body command within limits) is the
//! sibling module [`crate::motion`].
//!
//! # One control step
//! ```text
//! obstacles.clear();
//! map obstacles in range        -> obstacles.push_nearest(o, position)
//! extract_obstacles(scan, ...)  -> appends scan obstacles (independent robots; at scan rate)
//! tracker.update(now, &mut scan_obstacles) -> gives the scan's circles their velocities
//! Obstacle::from_heartbeat(...) -> one per teammate not sensed, moved on by its velocity
//! avoider.steer(now, pose, velocity, goal, &obstacles)        -> Steer
//! body.command(pose, Demand::Velocity { velocity: steer.velocity(), heading: None }, dt)
//!     (Demand::HoldStill for Arrived, Stuck, Invalid; Stuck is also an event to report)
//! ```
//!
//! # Cost on target
//! `firmware-mcu/check.py` counts the instructions of [`Avoider::steer`] with 1 and 8 obstacles,
//! of [`perception::extract_obstacles`], [`perception::detect_narrow_passage`] and the scan
//! tracker on a Cortex-M4F under QEMU, and pins them in `firmware-mcu/expected/budget.json`
//! (the README there renders them). Rule 4's clusters are O(n²) in the obstacles. The two scan
//! passes run at the scan rate, not every control step. The hot paths use [`crate::fastmath`]
//! instead of libm (see there why) and compare squared distances where they can.
//!
//! # Not supported
//! Obstacles are circles and segments: other shapes are unions of them (obstacles too close to
//! pass between are rounded as one cluster). Only the scan's circles are tracked (walls stay
//! static), and only while seen: a laser with a 180° field of view forgets what is behind it. The
//! avoider is reactive: it does not plan, so a goal beyond a dead end, or in a pocket it cannot
//! leave by the escape ladder (the other way round, backing off), is reported as stuck rather
//! than found.

mod avoider;
mod bounds;
mod limit_cycle;
mod obstacle;
pub mod perception;
mod tracker;

pub use crate::fastmath::sin_cos;
pub use avoider::{Avoider, AvoiderParams, ESCAPE_RUNGS, ParamsError, Steer, StuckReason};
pub use bounds::{MAX_COORD_M, MAX_SIZE_M, MAX_SPEED_M_S};
pub use limit_cycle::{LimitCycle, LimitCycleError, Rotation, time_variable_radius};
pub use obstacle::{
    Characters, CycleFactors, DEFAULT_GAMMA, DEFAULT_RHO, MAX_EXTRAPOLATION_S, Obstacle,
    ObstacleError, ObstacleSource, Obstacles, Shape,
};
pub use tracker::{Track, Tracker, TrackerParams};

#[cfg(test)]
mod tests;
