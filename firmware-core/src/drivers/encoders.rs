//! Wheel encoders to odometry: hardware counter readings in, relative motion out.

use crate::sensors::OdometryDelta;

/// The geometry of a wheeled robot's encoders.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderConfig {
    /// Wheel radius, metres.
    pub wheel_radius_m: f32,
    /// Encoder counts per wheel revolution (after quadrature decoding).
    pub counts_per_rev: u32,
    /// Distance between the wheels' contact points, metres.
    pub track_m: f32,
    /// Width of the hardware counters in bits (16 for most timer peripherals, up to 32).
    pub counter_bits: u8,
}

impl EncoderConfig {
    fn is_valid(&self) -> bool {
        self.wheel_radius_m.is_finite()
            && self.wheel_radius_m > 0.0
            && self.track_m.is_finite()
            && self.track_m > 0.0
            && self.counts_per_rev > 0
            && (2..=32).contains(&self.counter_bits)
    }
}

/// Turns successive raw counter readings of the two wheels into [`OdometryDelta`]s.
///
/// Counters may wrap: the difference of two readings is taken modulo 2^`counter_bits` and read
/// as signed, so it is right as long as a wheel turns less than half the counter range between
/// two readings (at 16 bits and 4096 counts a revolution: 8 revolutions).
#[derive(Debug, Clone)]
pub struct WheelOdometry {
    config: EncoderConfig,
    metres_per_count: f32,
    last: Option<(u32, u32)>,
}

impl WheelOdometry {
    /// Returns `None` for a non-positive radius, track or count, or counters outside 2 to 32 bits.
    pub fn new(config: EncoderConfig) -> Option<Self> {
        config.is_valid().then(|| Self {
            config,
            metres_per_count: core::f32::consts::TAU * config.wheel_radius_m
                / config.counts_per_rev as f32,
            last: None,
        })
    }

    fn counts_since(&self, old: u32, new: u32) -> i32 {
        let bits = self.config.counter_bits as u32;
        let mask = if bits == 32 {
            u32::MAX
        } else {
            (1u32 << bits) - 1
        };
        let diff = new.wrapping_sub(old) & mask;
        // Sign-extend from `bits`.
        let shift = 32 - bits;
        ((diff << shift) as i32) >> shift
    }

    /// The motion since the previous reading (zero for the first), in the robot's frame at the
    /// previous reading. The arc is integrated exactly for a constant-curvature segment.
    pub fn update(&mut self, left_count: u32, right_count: u32) -> OdometryDelta {
        let Some((l0, r0)) = self.last.replace((left_count, right_count)) else {
            return OdometryDelta::ZERO;
        };
        let dl = self.counts_since(l0, left_count) as f32 * self.metres_per_count;
        let dr = self.counts_since(r0, right_count) as f32 * self.metres_per_count;
        let ds = 0.5 * (dl + dr);
        let dtheta = (dr - dl) / self.config.track_m;
        // Chord of the arc: length ds·sinc(dθ/2), direction dθ/2.
        let half = 0.5 * dtheta;
        let (sin, cos) = crate::fastmath::sin_cos(half);
        let chord = if f32::abs(half) < 1e-4 {
            ds * (1.0 - half * half / 6.0)
        } else {
            ds * sin / half
        };
        OdometryDelta {
            dx: chord * cos,
            dy: chord * sin,
            dtheta,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CFG: EncoderConfig = EncoderConfig {
        wheel_radius_m: 0.05,
        counts_per_rev: 1000,
        track_m: 0.3,
        counter_bits: 16,
    };

    #[test]
    fn straight_line_and_wraparound() {
        let mut odo = WheelOdometry::new(CFG).unwrap();
        assert_eq!(odo.update(65_000, 65_000), OdometryDelta::ZERO);
        // 1036 counts forward across the 16-bit wrap on both wheels.
        let d = odo.update(500, 500);
        let expected = 1036.0 * core::f32::consts::TAU * 0.05 / 1000.0;
        assert!((d.dx - expected).abs() < 1e-5, "{d:?}");
        assert!(d.dy.abs() < 1e-6 && d.dtheta.abs() < 1e-6);
    }

    #[test]
    fn turning_in_place_and_a_quarter_circle_arc() {
        let mut odo = WheelOdometry::new(CFG).unwrap();
        odo.update(0, 0);
        let d = odo.update(u32::from(u16::MAX) - 99, 100); // left -100, right +100
        let arc = 100.0 * core::f32::consts::TAU * 0.05 / 1000.0;
        assert!((d.dtheta - 2.0 * arc / 0.3).abs() < 1e-5);
        assert!(d.dx.abs() < 1e-6 && d.dy.abs() < 1e-6);

        // Left wheel on a circle of radius R - b/2, right on R + b/2: a quarter turn ends at (R, R).
        let r = 1.0f32;
        let quarter = core::f32::consts::FRAC_PI_2;
        let counts = |radius: f32| {
            (radius * quarter / (core::f32::consts::TAU * 0.05 / 1000.0)).round() as u32
        };
        let mut odo = WheelOdometry::new(EncoderConfig {
            counter_bits: 32,
            ..CFG
        })
        .unwrap();
        odo.update(0, 0);
        let d = odo.update(counts(r - 0.15), counts(r + 0.15));
        assert!((d.dx - r).abs() < 2e-3 && (d.dy - r).abs() < 2e-3, "{d:?}");
        assert!((d.dtheta - quarter).abs() < 1e-3);
    }

    #[test]
    fn rejects_bad_geometry() {
        assert!(
            WheelOdometry::new(EncoderConfig {
                track_m: 0.0,
                ..CFG
            })
            .is_none()
        );
        assert!(
            WheelOdometry::new(EncoderConfig {
                wheel_radius_m: f32::NAN,
                ..CFG
            })
            .is_none()
        );
        assert!(
            WheelOdometry::new(EncoderConfig {
                counter_bits: 33,
                ..CFG
            })
            .is_none()
        );
    }
}
