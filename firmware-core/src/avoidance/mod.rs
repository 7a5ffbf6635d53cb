//! Real-time obstacle avoidance with time-variable limit cycles (Section 2.3 of the paper,
//! eqs. 5-9, after Kim et al. 2003, "A real-time limit-cycle navigation method for fast mobile
//! robots").
//!
//! - [`LimitCycle`]: one obstacle's field, eq. 5 (clockwise) or eq. 8 (counter-clockwise), the
//!   transformation of eq. 9, the unicycle's heading and speed, the Lyapunov function of eq. 6,
//!   and the time-variable radius ([`time_variable_radius`]).
//! - [`Obstacle`], [`Obstacles`]: circles and wall segments, static or moving (teammates from
//!   their heartbeats), validated on entry, in static storage.
//! - [`Avoider`]: the per-step entry point, [`Avoider::steer`] → [`Steer`]: engaging and leaving
//!   cycles, the sense of rotation with hysteresis, clusters of overlapping obstacles, blending,
//!   stuck detection. Its module documentation states every rule.
//! - [`perception`]: a laser scan into obstacles, and the narrow-passage detector.
//!
//! Motion control (turning the desired velocity into a body command within limits) is the
//! sibling module [`crate::motion`].
//!
//! # Not supported
//! Obstacles are circles and segments: concave shapes are unions of them (overlapping ones are
//! rounded as one cluster). Scan obstacles are taken as static (no tracking of their velocity).
//! The avoider is reactive: it does not plan, so a goal behind a long enough dead end is reported
//! as stuck rather than found.

mod avoider;
mod geom;
mod limit_cycle;
mod obstacle;
pub mod perception;

pub use avoider::{Avoider, AvoiderParams, ParamsError, Steer, StuckReason};
pub use geom::{MAX_COORD_M, MAX_SIZE_M, MAX_SPEED_M_S, sin_cos};
pub use limit_cycle::{LimitCycle, LimitCycleError, Rotation, time_variable_radius};
pub use obstacle::{
    DEFAULT_GAMMA, DEFAULT_RHO, MAX_EXTRAPOLATION_S, Obstacle, ObstacleError, ObstacleSource,
    Obstacles, Shape,
};

#[cfg(test)]
mod tests;
