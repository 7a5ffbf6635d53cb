//! The bodies' limits: what a command may ask of a wheeled or legged robot.

use core::fmt;

/// A wheeled differential-drive body as specified (unvalidated; see [`WheeledLimits::new_checked`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheeledSpec {
    /// Largest forward (and backward) speed, m/s.
    pub max_speed: f32,
    /// Largest turn rate, rad/s.
    pub max_turn_rate: f32,
    /// Largest linear acceleration (and deceleration), m/s².
    pub max_accel: f32,
    /// Largest angular acceleration, rad/s².
    pub max_angular_accel: f32,
    /// Distance between the wheels, metres.
    pub wheel_track: f32,
    /// Largest speed of either wheel's rim, m/s.
    pub max_wheel_speed: f32,
}

impl WheeledSpec {
    /// A Pioneer-3DX-class robot at indoor settings (approximate, for simulation).
    pub const PIONEER: Self = Self {
        max_speed: 0.75,
        max_turn_rate: 2.5,
        max_accel: 0.8,
        max_angular_accel: 5.0,
        wheel_track: 0.33,
        max_wheel_speed: 0.9,
    };
}

/// A legged body that can step sideways (unvalidated; see [`LeggedLimits::new_checked`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeggedSpec {
    /// Largest forward (and backward) speed, m/s.
    pub max_vx: f32,
    /// Largest sideways speed, m/s.
    pub max_vy: f32,
    /// Largest turn rate, rad/s.
    pub max_turn_rate: f32,
    /// Largest forward acceleration, m/s².
    pub max_ax: f32,
    /// Largest sideways acceleration, m/s².
    pub max_ay: f32,
    /// Largest angular acceleration, rad/s².
    pub max_angular_accel: f32,
}

impl LeggedSpec {
    /// An Aibo-class quadruped (approximate, for simulation).
    pub const AIBO: Self = Self {
        max_vx: 0.25,
        max_vy: 0.12,
        max_turn_rate: 1.2,
        max_ax: 0.5,
        max_ay: 0.3,
        max_angular_accel: 3.0,
    };
}

/// Why a body's limits were refused: the first offending field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LimitsError {
    /// The field.
    pub field: &'static str,
}

impl fmt::Display for LimitsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "body limit `{}` must be positive and finite", self.field)
    }
}

impl core::error::Error for LimitsError {}

/// Upper bound on any limit: keeps products with a time step far from overflow.
const MAX_LIMIT: f32 = 1.0e3;

// Boot-time code called for every field: one copy, not one inlined into each call.
#[inline(never)]
fn positive(v: f32, field: &'static str) -> Result<f32, LimitsError> {
    if v.is_finite() && v > 0.0 && v <= MAX_LIMIT {
        Ok(v)
    } else {
        Err(LimitsError { field })
    }
}

/// Tolerance of [`WheeledLimits::admits`] and [`LeggedLimits::admits`] on acceleration steps,
/// relative to the step allowed: f32 rounding of `prev + a·dt` (a few ulps), nothing physical.
pub const ACCEL_TOLERANCE: f32 = 1.0e-5;

/// Validated limits of a wheeled differential-drive body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheeledLimits {
    spec: WheeledSpec,
}

impl WheeledLimits {
    /// Validates a spec: every field positive, finite and at most 1000.
    ///
    /// # Errors
    /// [`LimitsError`] naming the first bad field.
    pub fn new_checked(spec: WheeledSpec) -> Result<Self, LimitsError> {
        positive(spec.max_speed, "max_speed")?;
        positive(spec.max_turn_rate, "max_turn_rate")?;
        positive(spec.max_accel, "max_accel")?;
        positive(spec.max_angular_accel, "max_angular_accel")?;
        positive(spec.wheel_track, "wheel_track")?;
        positive(spec.max_wheel_speed, "max_wheel_speed")?;
        Ok(Self { spec })
    }

    /// The validated spec.
    pub fn spec(&self) -> &WheeledSpec {
        &self.spec
    }

    /// Whether going from (v0, ω0) to (v, ω) in `dt` seconds respects every limit: speed, turn
    /// rate, both wheels' speeds (|v ± ω·track/2| ≤ max wheel speed), and both accelerations
    /// (within [`ACCEL_TOLERANCE`] of rounding).
    pub fn admits(&self, prev: (f32, f32), next: (f32, f32), dt: f32) -> bool {
        let s = &self.spec;
        let (v0, w0) = prev;
        let (v, w) = next;
        let hb = 0.5 * s.wheel_track;
        let dv = s.max_accel * dt;
        let dw = s.max_angular_accel * dt;
        v.is_finite()
            && w.is_finite()
            && v.abs() <= s.max_speed
            && w.abs() <= s.max_turn_rate
            && (v - w * hb).abs() <= s.max_wheel_speed * (1.0 + ACCEL_TOLERANCE)
            && (v + w * hb).abs() <= s.max_wheel_speed * (1.0 + ACCEL_TOLERANCE)
            && (v - v0).abs() <= dv * (1.0 + ACCEL_TOLERANCE) + f32::EPSILON * v0.abs()
            && (w - w0).abs() <= dw * (1.0 + ACCEL_TOLERANCE) + f32::EPSILON * w0.abs()
    }
}

/// Validated limits of a legged body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeggedLimits {
    spec: LeggedSpec,
}

impl LeggedLimits {
    /// Validates a spec: every field positive, finite and at most 1000.
    ///
    /// # Errors
    /// [`LimitsError`] naming the first bad field.
    pub fn new_checked(spec: LeggedSpec) -> Result<Self, LimitsError> {
        positive(spec.max_vx, "max_vx")?;
        positive(spec.max_vy, "max_vy")?;
        positive(spec.max_turn_rate, "max_turn_rate")?;
        positive(spec.max_ax, "max_ax")?;
        positive(spec.max_ay, "max_ay")?;
        positive(spec.max_angular_accel, "max_angular_accel")?;
        Ok(Self { spec })
    }

    /// The validated spec.
    pub fn spec(&self) -> &LeggedSpec {
        &self.spec
    }

    /// Whether going from `prev` to `next` (each (vx, vy, ω), body frame) in `dt` seconds respects
    /// every limit (accelerations within [`ACCEL_TOLERANCE`] of rounding).
    pub fn admits(&self, prev: (f32, f32, f32), next: (f32, f32, f32), dt: f32) -> bool {
        let s = &self.spec;
        let ok = |x: f32, x0: f32, max: f32, acc: f32| {
            x.is_finite()
                && x.abs() <= max
                && (x - x0).abs() <= acc * dt * (1.0 + ACCEL_TOLERANCE) + f32::EPSILON * x0.abs()
        };
        ok(next.0, prev.0, s.max_vx, s.max_ax)
            && ok(next.1, prev.1, s.max_vy, s.max_ay)
            && ok(next.2, prev.2, s.max_turn_rate, s.max_angular_accel)
    }
}

/// The limits of one robot's body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BodyLimits {
    /// Differential drive.
    Wheeled(WheeledLimits),
    /// Legged.
    Legged(LeggedLimits),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_validate() {
        assert!(WheeledLimits::new_checked(WheeledSpec::PIONEER).is_ok());
        assert!(LeggedLimits::new_checked(LeggedSpec::AIBO).is_ok());
        let bad = WheeledSpec {
            wheel_track: f32::NAN,
            ..WheeledSpec::PIONEER
        };
        assert_eq!(
            WheeledLimits::new_checked(bad),
            Err(LimitsError {
                field: "wheel_track"
            })
        );
        let bad = LeggedSpec {
            max_vy: 0.0,
            ..LeggedSpec::AIBO
        };
        assert_eq!(
            LeggedLimits::new_checked(bad),
            Err(LimitsError { field: "max_vy" })
        );
    }
}
