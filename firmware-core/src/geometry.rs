//! Planar geometry: vectors, poses, angles. SI units, θ counter-clockwise from +x (REP-103).

/// A 2-D vector in metres (or m/s), nalgebra's, so that matrix code composes with it.
pub type Vec2 = nalgebra::Vector2<f32>;

/// A planar pose: position in metres, heading in radians.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// x, metres.
    pub x: f32,
    /// y, metres.
    pub y: f32,
    /// Heading, radians, counter-clockwise from +x.
    pub theta: f32,
}

impl Pose {
    /// A pose.
    pub const fn new(x: f32, y: f32, theta: f32) -> Self {
        Self { x, y, theta }
    }

    /// The position.
    pub fn position(&self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }

    /// A point given in this pose's frame, in the world frame.
    pub fn transform_point(&self, local: Vec2) -> Vec2 {
        let (s, c) = crate::fastmath::sin_cos(self.theta);
        Vec2::new(
            self.x + c * local.x - s * local.y,
            self.y + s * local.x + c * local.y,
        )
    }
}

/// Wraps an angle into [-π, π).
pub fn wrap_angle(a: f32) -> f32 {
    use core::f32::consts::{PI, TAU};
    if (-PI..PI).contains(&a) {
        return a;
    }
    a - TAU * libm::floorf((a + PI) / TAU)
}
