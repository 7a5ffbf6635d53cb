//! The avoider's parameters, their defaults and their validation.

use crate::avoidance::bounds::MAX_SPEED_M_S;
use crate::avoidance::obstacle::Characters;
use crate::time::Duration;
use core::fmt;

/// The avoider's parameters, SI units. [`AvoiderParams::default`] suits a Pioneer-class robot
/// (0.25 m radius, 0.5 m/s); [`Avoider::new_checked`](super::Avoider::new_checked) validates them.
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
    /// How long an escape's yielding or backing off lasts (rule 8).
    pub escape_time: Duration,
    /// Eq. 5's ρ and γ for each kind of obstacle.
    pub characters: Characters,
    /// The body steps along any velocity, whichever way it faces (a legged body): the braking
    /// barrier checks the velocity alone, not also its part along the heading, which only a
    /// body that drives along its heading while it turns (a wheeled one) follows. The
    /// Controller sets it from its body.
    pub holonomic: bool,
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
            escape_time: Duration::from_secs(3),
            characters: Characters::DEFAULT,
            holonomic: false,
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
        if self.escape_time.micros() < 0 || self.escape_time > self.stuck_window {
            return Err(ParamsError {
                field: "escape_time",
            });
        }
        if self.sense_memory.micros() < 0 {
            return Err(ParamsError {
                field: "sense_memory",
            });
        }
        if !self.characters.is_valid() {
            return Err(ParamsError {
                field: "characters",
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
