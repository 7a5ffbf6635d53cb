//! Motion control for each body: from what the avoidance layer wants (a velocity, a heading, a
//! pose, or "hold still") to a command a wheeled differential-drive or a legged body can execute.
//!
//! - [`WheeledLimits`], [`LeggedLimits`] (validated by `new_checked` from a [`WheeledSpec`] or a
//!   [`LeggedSpec`]): speed, turn-rate, acceleration and (wheeled) wheel-speed limits.
//! - [`BodyController::command`]: [`Demand`] → [`BodyCommand`], given the time since the last
//!   command. **Every command respects the body's limits, whatever the inputs**: NaN or infinite
//!   inputs become a safe stop (decelerating within limits), and a time step beyond `max_dt`
//!   counts as `max_dt`.
//!
//! A wheeled body turns onto the demanded velocity, slowing down as cos(heading error) while it is
//! off heading and never reversing onto it; when the wheels cannot give both, turning comes first.
//! A legged body steps along the demanded velocity directly (forward and sideways, scaled as one
//! vector into its limits so the direction is kept) and turns to face the direction of travel or a
//! given heading.

mod controller;
mod limits;

pub use controller::{BodyCommand, BodyController, Demand, Gains, GainsError};
pub use limits::{
    ACCEL_TOLERANCE, BodyLimits, LeggedLimits, LeggedSpec, LimitsError, WheeledLimits, WheeledSpec,
};
