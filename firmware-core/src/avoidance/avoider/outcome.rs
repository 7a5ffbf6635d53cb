//! What one step of the avoider asks of the body ([`Steer`]), and why it gave up ([`StuckReason`]).

use crate::avoidance::limit_cycle::Rotation;
use crate::avoidance::obstacle::ObstacleSource;
use crate::geometry::Vec2;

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
