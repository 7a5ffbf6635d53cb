//! The body controller: a demand (velocity, pose or hold still) to a command within limits.

use super::limits::{BodyLimits, LeggedLimits, WheeledLimits};
use crate::fastmath;
use crate::geometry::{Pose, Vec2, norm};
use crate::time::Duration;
use core::fmt;

/// What the layer above asks of the body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Demand {
    /// Move at this world-frame velocity (m/s), what [`crate::avoidance::Steer`] gives. A wheeled
    /// body turns onto it (slowing down while it is off heading); a legged body steps along it
    /// directly and turns to face `heading` (radians, world) if given, else the direction of
    /// travel.
    Velocity {
        /// Desired velocity, world frame, m/s.
        velocity: Vec2,
        /// Desired heading, radians, world frame; `None`: face the direction of travel.
        heading: Option<f32>,
    },
    /// Back away at this world-frame velocity (m/s) without turning round first: a wheeled body
    /// drives backward where the velocity points behind it (its tail leading), a legged body
    /// steps along it keeping its heading. What a robot does to leave a contact.
    Retreat {
        /// Desired velocity, world frame, m/s.
        velocity: Vec2,
    },
    /// Go to this pose and stop there.
    Pose(Pose),
    /// The formation protocol's own-slot behaviour: come to rest, decelerating within limits.
    HoldStill,
}

/// One command to the body. Every field is finite and within the body's limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BodyCommand {
    /// A differential-drive command.
    Wheeled {
        /// Forward speed, m/s.
        v: f32,
        /// Turn rate, rad/s, counter-clockwise.
        omega: f32,
        /// Left wheel rim speed, m/s: v − ω·track/2.
        left: f32,
        /// Right wheel rim speed, m/s: v + ω·track/2.
        right: f32,
    },
    /// A legged command, body frame.
    Legged {
        /// Forward speed, m/s.
        vx: f32,
        /// Leftward speed, m/s.
        vy: f32,
        /// Turn rate, rad/s, counter-clockwise.
        omega: f32,
    },
}

impl BodyCommand {
    /// The body-frame velocity (forward, left, turn rate) this command asks for.
    pub fn body_velocity(&self) -> (f32, f32, f32) {
        match *self {
            BodyCommand::Wheeled { v, omega, .. } => (v, 0.0, omega),
            BodyCommand::Legged { vx, vy, omega } => (vx, vy, omega),
        }
    }

    /// Whether the command is to stand still.
    pub fn is_still(&self) -> bool {
        self.body_velocity() == (0.0, 0.0, 0.0)
    }
}

/// The controller's gains and tolerances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Turn rate per radian of heading error, 1/s.
    pub heading: f32,
    /// Speed per metre of position error in a pose demand, 1/s.
    pub position: f32,
    /// A pose demand's position counts as reached within this, metres.
    pub position_tolerance: f32,
    /// Longest time step honoured, seconds: after a longer gap the controller acts as if only this
    /// much time had passed, so a stale command never licenses a jump.
    pub max_dt: f32,
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            heading: 3.0,
            position: 1.5,
            position_tolerance: 0.03,
            max_dt: 0.25,
        }
    }
}

/// Why gains were refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GainsError {
    /// The field.
    pub field: &'static str,
}

impl fmt::Display for GainsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "motion gain `{}` must be positive and finite",
            self.field
        )
    }
}

impl core::error::Error for GainsError {}

/// Turns demands into body commands that always respect the body's limits.
///
/// The controller remembers its last command (the body is assumed to follow it) and moves from it
/// by at most the acceleration limits times the time since; the speed, turn-rate and wheel-speed
/// limits hold for every command. A demand with a NaN or infinity, or a non-finite pose, is
/// treated as [`Demand::HoldStill`]: the safe stop, decelerating within limits.
///
/// ```
/// use firmware_core::motion::{BodyController, BodyCommand, BodyLimits, Demand, WheeledLimits, WheeledSpec};
/// use firmware_core::geometry::{Pose, Vec2};
/// use firmware_core::time::Duration;
///
/// let limits = WheeledLimits::new_checked(WheeledSpec::PIONEER).unwrap();
/// let mut ctl = BodyController::new(BodyLimits::Wheeled(limits));
/// let demand = Demand::Velocity { velocity: Vec2::new(0.5, 0.0), heading: None };
/// let cmd = ctl.command(Pose::new(0.0, 0.0, 0.0), demand, Duration::from_millis(50));
/// let BodyCommand::Wheeled { v, .. } = cmd else { unreachable!() };
/// // From rest, 0.8 m/s² for 50 ms: 0.04 m/s.
/// assert!((v - 0.04).abs() < 1e-6);
/// let nan = Demand::Velocity { velocity: Vec2::new(f32::NAN, 0.0), heading: None };
/// let cmd = ctl.command(Pose::new(0.0, 0.0, 0.0), nan, Duration::from_millis(50));
/// assert!(cmd.is_still());
/// ```
#[derive(Debug, Clone)]
pub struct BodyController {
    limits: BodyLimits,
    gains: Gains,
    last: BodyCommand,
}

impl BodyController {
    /// A controller for a body at rest, with default gains.
    pub fn new(limits: BodyLimits) -> Self {
        Self {
            limits,
            gains: Gains::default(),
            last: still(&limits),
        }
    }

    /// The same controller with other gains.
    ///
    /// # Errors
    /// [`GainsError`] naming the first gain that is not positive and finite (at most 1000).
    pub fn with_gains(self, gains: Gains) -> Result<Self, GainsError> {
        let check = |v: f32, field| {
            if v.is_finite() && v > 0.0 && v <= 1.0e3 {
                Ok(())
            } else {
                Err(GainsError { field })
            }
        };
        check(gains.heading, "heading")?;
        check(gains.position, "position")?;
        check(gains.position_tolerance, "position_tolerance")?;
        check(gains.max_dt, "max_dt")?;
        Ok(Self { gains, ..self })
    }

    /// The limits.
    pub fn limits(&self) -> &BodyLimits {
        &self.limits
    }

    /// The last command issued (the body at rest before the first).
    pub fn last(&self) -> BodyCommand {
        self.last
    }

    /// Declares the body at rest (after a drive watchdog stopped it, say): the next command
    /// accelerates from zero.
    pub fn reset(&mut self) {
        self.last = still(&self.limits);
    }

    /// The command for a body at `pose` given `demand`, `dt` after the previous command.
    /// `dt` ≤ 0 repeats the previous command; `dt` above `max_dt` counts as `max_dt`.
    pub fn command(&mut self, pose: Pose, demand: Demand, dt: Duration) -> BodyCommand {
        let dt_s = dt.secs_f32().clamp(0.0, self.gains.max_dt);
        let demand = if pose.is_finite() && demand_is_finite(&demand) {
            demand
        } else {
            Demand::HoldStill
        };
        let cmd = match self.limits {
            BodyLimits::Wheeled(lim) => self.wheeled(&lim, pose, demand, dt_s),
            BodyLimits::Legged(lim) => self.legged(&lim, pose, demand, dt_s),
        };
        self.last = cmd;
        cmd
    }

    fn wheeled(&self, lim: &WheeledLimits, pose: Pose, demand: Demand, dt: f32) -> BodyCommand {
        let s = lim.spec();
        let g = &self.gains;
        let (sin, cos) = fastmath::sin_cos(pose.theta);
        let h = Vec2::new(cos, sin);
        // The target (v*, ω*) before limits.
        let (v_t, w_t) = match demand {
            Demand::HoldStill => (0.0, 0.0),
            Demand::Velocity { velocity, heading } => {
                let speed = norm(velocity);
                if speed > 1e-4 {
                    let along = h.dot(&velocity);
                    let across = h.x * velocity.y - h.y * velocity.x;
                    let err = fastmath::atan2(across, along);
                    // Slow down while off heading, never reverse onto the field.
                    (along.max(0.0), g.heading * err)
                } else if let Some(theta) = heading {
                    (0.0, g.heading * fastmath::wrap(theta - pose.theta))
                } else {
                    (0.0, 0.0)
                }
            }
            Demand::Retreat { velocity } => {
                let along = h.dot(&velocity);
                let across = h.x * velocity.y - h.y * velocity.x;
                if along >= 0.0 {
                    (along, g.heading * fastmath::atan2(across, along))
                } else {
                    // Backward: turn the tail (−h) onto the velocity.
                    (along, g.heading * fastmath::atan2(-across, -along))
                }
            }
            Demand::Pose(target) => {
                let e = target.position() - pose.position();
                let dist = norm(e);
                if dist > g.position_tolerance {
                    let speed = approach_speed(dist, g.position, s.max_speed, s.max_accel);
                    let along = h.dot(&e) / dist;
                    let across = (h.x * e.y - h.y * e.x) / dist;
                    let err = fastmath::atan2(across, along);
                    ((speed * along).max(0.0), g.heading * err)
                } else {
                    (0.0, g.heading * fastmath::wrap(target.theta - pose.theta))
                }
            }
        };
        let (v0, w0) = match self.last {
            BodyCommand::Wheeled { v, omega, .. } => (v, omega),
            BodyCommand::Legged { .. } => (0.0, 0.0),
        };
        let (v, w) = wheeled_step(lim, (v0, w0), (v_t, w_t), dt);
        let (v, w) = if lim.admits((v0, w0), (v, w), dt) {
            (v, w)
        } else {
            (v0, w0) // rounding beyond tolerance: the previous command is always admissible
        };
        let hb = 0.5 * s.wheel_track;
        let wmax = s.max_wheel_speed;
        BodyCommand::Wheeled {
            v,
            omega: w,
            left: (v - w * hb).clamp(-wmax, wmax),
            right: (v + w * hb).clamp(-wmax, wmax),
        }
    }

    fn legged(&self, lim: &LeggedLimits, pose: Pose, demand: Demand, dt: f32) -> BodyCommand {
        let s = lim.spec();
        let g = &self.gains;
        let (sin, cos) = fastmath::sin_cos(pose.theta);
        // World vector to body frame.
        let to_body = |u: Vec2| Vec2::new(cos * u.x + sin * u.y, -sin * u.x + cos * u.y);
        let (body_v, w_t) = match demand {
            Demand::HoldStill => (Vec2::zeros(), 0.0),
            Demand::Retreat { velocity } => (to_body(velocity), 0.0),
            Demand::Velocity { velocity, heading } => {
                let b = to_body(velocity);
                let face = match heading {
                    Some(theta) => Some(theta),
                    None if norm(velocity) > 1e-3 => Some(fastmath::atan2(velocity.y, velocity.x)),
                    None => None,
                };
                let w = face.map_or(0.0, |t| g.heading * fastmath::wrap(t - pose.theta));
                (b, w)
            }
            Demand::Pose(target) => {
                let e = target.position() - pose.position();
                let dist = norm(e);
                let b = if dist > g.position_tolerance {
                    let speed = approach_speed(dist, g.position, s.max_vx, s.max_ax.min(s.max_ay));
                    to_body(e) * (speed / dist)
                } else {
                    Vec2::zeros()
                };
                (b, g.heading * fastmath::wrap(target.theta - pose.theta))
            }
        };
        // Scale the planar part uniformly into the box, so the direction of travel is kept.
        let mut scale = 1.0f32;
        if body_v.x.abs() > s.max_vx {
            scale = scale.min(s.max_vx / body_v.x.abs());
        }
        if body_v.y.abs() > s.max_vy {
            scale = scale.min(s.max_vy / body_v.y.abs());
        }
        let target = (body_v.x * scale, body_v.y * scale, w_t);
        let prev = match self.last {
            BodyCommand::Legged { vx, vy, omega } => (vx, vy, omega),
            BodyCommand::Wheeled { .. } => (0.0, 0.0, 0.0),
        };
        let step = |t: f32, x0: f32, max: f32, acc: f32| {
            let d = acc * dt;
            clampf(clampf(t, x0 - d, x0 + d), -max, max)
        };
        let next = (
            step(target.0, prev.0, s.max_vx, s.max_ax),
            step(target.1, prev.1, s.max_vy, s.max_ay),
            step(target.2, prev.2, s.max_turn_rate, s.max_angular_accel),
        );
        let (vx, vy, omega) = if lim.admits(prev, next, dt) {
            next
        } else {
            prev
        };
        BodyCommand::Legged { vx, vy, omega }
    }
}

/// The body at rest.
fn still(limits: &BodyLimits) -> BodyCommand {
    match limits {
        BodyLimits::Wheeled(_) => BodyCommand::Wheeled {
            v: 0.0,
            omega: 0.0,
            left: 0.0,
            right: 0.0,
        },
        BodyLimits::Legged(_) => BodyCommand::Legged {
            vx: 0.0,
            vy: 0.0,
            omega: 0.0,
        },
    }
}

fn demand_is_finite(d: &Demand) -> bool {
    match *d {
        Demand::Velocity { velocity, heading } => {
            velocity.x.is_finite() && velocity.y.is_finite() && heading.is_none_or(f32::is_finite)
        }
        Demand::Retreat { velocity } => velocity.x.is_finite() && velocity.y.is_finite(),
        Demand::Pose(p) => p.is_finite(),
        Demand::HoldStill => true,
    }
}

/// `x` limited to [lo, hi] (lo wins if they cross); never panics, a NaN `x` gives `lo`.
fn clampf(x: f32, lo: f32, hi: f32) -> f32 {
    x.max(lo).min(hi.max(lo))
}

/// Speed toward a point `dist` away: proportional, capped, and slow enough to stop on it.
fn approach_speed(dist: f32, gain: f32, max: f32, decel: f32) -> f32 {
    (gain * dist)
        .min(max)
        .min(fastmath::sqrt(2.0 * decel * dist))
}

/// One step of a differential drive from (v0, ω0) toward (v*, ω*): inside the speed and turn-rate
/// box, the acceleration box around the previous command, and the wheel-speed diamond
/// |v| + |ω|·track/2 ≤ max wheel speed. Turning has priority over speed (the heading is what keeps
/// the robot on its field), but never at a cost the deceleration limit cannot pay. Given a
/// previous command inside all three, the result is inside all three (up to rounding).
fn wheeled_step(lim: &WheeledLimits, prev: (f32, f32), target: (f32, f32), dt: f32) -> (f32, f32) {
    let s = lim.spec();
    let (v0, w0) = prev;
    let hb = 0.5 * s.wheel_track;
    let wmax = s.max_wheel_speed;
    let dv = s.max_accel * dt;
    let dw = s.max_angular_accel * dt;
    // The reachable intervals (both contain the previous values).
    let v_lo = (v0 - dv).max(-s.max_speed);
    let v_hi = (v0 + dv).min(s.max_speed);
    let w_lo = (w0 - dw).max(-s.max_turn_rate);
    let w_hi = (w0 + dw).min(s.max_turn_rate);
    if !(v_lo <= v_hi && w_lo <= w_hi) {
        return prev;
    }
    // The smallest |v| reachable bounds the turn rate the wheels allow.
    let v_min_abs = if v_lo > 0.0 {
        v_lo
    } else if v_hi < 0.0 {
        -v_hi
    } else {
        0.0
    };
    let w_wheels = ((wmax - v_min_abs) / hb).max(0.0);
    let w = clampf(target.1, w_lo.max(-w_wheels), w_hi.min(w_wheels));
    let v_wheels = (wmax - w.abs() * hb).max(0.0);
    let v = clampf(target.0, v_lo.max(-v_wheels), v_hi.min(v_wheels));
    (v, w)
}

#[cfg(test)]
mod tests {
    //! The promise: whatever the inputs, every command respects the body's limits; NaN and
    //! infinity never reach a command; hold-still comes to rest within the deceleration limits.

    use super::super::limits::{LeggedSpec, WheeledSpec};
    use super::*;
    use proptest::prelude::*;

    fn wheeled() -> BodyLimits {
        BodyLimits::Wheeled(WheeledLimits::new_checked(WheeledSpec::PIONEER).unwrap())
    }

    fn legged() -> BodyLimits {
        BodyLimits::Legged(LeggedLimits::new_checked(LeggedSpec::AIBO).unwrap())
    }

    /// Any f32, the awkward ones often.
    fn any_f32() -> impl Strategy<Value = f32> {
        prop_oneof![
            3 => -20.0f32..20.0,
            1 => Just(f32::NAN),
            1 => Just(f32::INFINITY),
            1 => Just(f32::NEG_INFINITY),
            1 => any::<f32>(),
        ]
    }

    fn any_demand() -> impl Strategy<Value = Demand> {
        prop_oneof![
            (any_f32(), any_f32(), proptest::option::of(any_f32())).prop_map(|(x, y, h)| {
                Demand::Velocity {
                    velocity: Vec2::new(x, y),
                    heading: h,
                }
            }),
            (any_f32(), any_f32(), any_f32())
                .prop_map(|(x, y, t)| Demand::Pose(Pose::new(x, y, t))),
            Just(Demand::HoldStill),
        ]
    }

    fn admits(limits: &BodyLimits, prev: BodyCommand, next: BodyCommand, dt: f32) -> bool {
        match (limits, prev, next) {
            (
                BodyLimits::Wheeled(l),
                p,
                BodyCommand::Wheeled {
                    v,
                    omega,
                    left,
                    right,
                },
            ) => {
                let (v0, _, w0) = p.body_velocity();
                let s = l.spec();
                l.admits((v0, w0), (v, omega), dt)
                    && left.abs() <= s.max_wheel_speed
                    && right.abs() <= s.max_wheel_speed
            }
            (BodyLimits::Legged(l), p, BodyCommand::Legged { vx, vy, omega }) => {
                l.admits(p.body_velocity(), (vx, vy, omega), dt)
            }
            _ => false,
        }
    }

    proptest! {
        /// A random sequence of demands, poses and time steps, finite or not: every command
        /// respects the limits relative to the one before, and a non-finite input gives a command
        /// no faster than the previous one (braking).
        #[test]
        fn commands_always_within_limits(
            is_wheeled in any::<bool>(),
            steps in proptest::collection::vec(
                (any_demand(), any_f32(), any_f32(), any_f32(), -20_000i64..300_000), 1..40),
        ) {
            let limits = if is_wheeled { wheeled() } else { legged() };
            let mut ctl = BodyController::new(limits);
            for (demand, x, y, theta, dt_us) in steps {
                let prev = ctl.last();
                let pose = Pose::new(x, y, theta);
                let cmd = ctl.command(pose, demand, Duration::from_micros(dt_us));
                let dt = (dt_us as f32 * 1e-6).clamp(0.0, Gains::default().max_dt);
                let (a, b, c) = cmd.body_velocity();
                prop_assert!(a.is_finite() && b.is_finite() && c.is_finite());
                prop_assert!(admits(&limits, prev, cmd, dt), "{prev:?} -> {cmd:?} in {dt}");
                if !(pose.is_finite() && demand_is_finite(&demand)) {
                    let (p0, q0, r0) = prev.body_velocity();
                    prop_assert!(a.abs() <= p0.abs() && b.abs() <= q0.abs() && c.abs() <= r0.abs());
                }
            }
        }
    }

    #[test]
    fn hold_still_decelerates_within_limits_and_stops() {
        for limits in [wheeled(), legged()] {
            let mut ctl = BodyController::new(limits);
            let dt = Duration::from_millis(20);
            let pose = Pose::new(0.0, 0.0, 0.0);
            let go = Demand::Velocity {
                velocity: Vec2::new(1.0, 0.3),
                heading: None,
            };
            for _ in 0..200 {
                ctl.command(pose, go, dt);
            }
            assert!(!ctl.last().is_still());
            let mut steps = 0;
            while !ctl.last().is_still() {
                let prev = ctl.last();
                let cmd = ctl.command(pose, Demand::HoldStill, dt);
                assert!(admits(&limits, prev, cmd, 0.02));
                steps += 1;
                assert!(steps < 200, "never came to rest");
            }
            // Speed 0.75 m/s at 0.8 m/s² (wheeled) or 0.25 m/s at 0.5 m/s² (legged): well under 1 s.
            assert!(steps <= 50, "{steps} steps to rest");
            // And stays at rest.
            assert!(ctl.command(pose, Demand::HoldStill, dt).is_still());
        }
    }

    #[test]
    fn wheeled_turns_onto_a_velocity_and_tracks_it() {
        let mut ctl = BodyController::new(wheeled());
        let dt = Duration::from_millis(20);
        let mut pose = Pose::new(0.0, 0.0, 0.0);
        let demand = Demand::Velocity {
            velocity: Vec2::new(0.0, 0.5),
            heading: None,
        };
        for _ in 0..300 {
            let (v, _, w) = ctl.command(pose, demand, dt).body_velocity();
            pose.x += v * libm::cosf(pose.theta) * 0.02;
            pose.y += v * libm::sinf(pose.theta) * 0.02;
            pose.theta = fastmath::wrap(pose.theta + w * 0.02);
        }
        assert!(
            (pose.theta - core::f32::consts::FRAC_PI_2).abs() < 0.01,
            "{pose:?}"
        );
        let (v, _, _) = ctl.last().body_velocity();
        assert!((v - 0.5).abs() < 0.01);
    }

    #[test]
    fn go_to_pose_arrives_for_both_bodies() {
        for limits in [wheeled(), legged()] {
            let mut ctl = BodyController::new(limits);
            let target = Pose::new(1.0, -0.5, 2.0);
            let mut pose = Pose::new(0.0, 0.0, 0.0);
            for _ in 0..2000 {
                let (vx, vy, w) = ctl
                    .command(pose, Demand::Pose(target), Duration::from_millis(20))
                    .body_velocity();
                let (s, c) = (libm::sinf(pose.theta), libm::cosf(pose.theta));
                pose.x += (c * vx - s * vy) * 0.02;
                pose.y += (s * vx + c * vy) * 0.02;
                pose.theta = fastmath::wrap(pose.theta + w * 0.02);
            }
            assert!(
                (pose.position() - target.position()).norm() < 0.05,
                "{pose:?}"
            );
            assert!(
                fastmath::wrap(pose.theta - target.theta).abs() < 0.02,
                "{pose:?}"
            );
            assert!(ctl.last().body_velocity().0.abs() < 1e-3);
        }
    }

    #[test]
    fn legged_steps_sideways() {
        let mut ctl = BodyController::new(legged());
        let demand = Demand::Velocity {
            velocity: Vec2::new(0.0, 0.1),
            heading: Some(0.0),
        };
        for _ in 0..100 {
            ctl.command(Pose::new(0.0, 0.0, 0.0), demand, Duration::from_millis(20));
        }
        let (vx, vy, w) = ctl.last().body_velocity();
        assert!(vx.abs() < 1e-6 && (vy - 0.1).abs() < 1e-5 && w.abs() < 1e-6);
    }
}
