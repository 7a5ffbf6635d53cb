//! Planar geometry: vectors, poses, and the firmware's one copy of each planar helper (norms
//! through [`crate::fastmath::sqrt`], segment projection and distances, signed angles). SI units,
//! θ counter-clockwise from +x (REP-103). Angles wrap with [`crate::fastmath::wrap`].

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

/// The z component of a × b.
#[inline]
pub fn cross(a: Vec2, b: Vec2) -> f32 {
    a.x * b.y - a.y * b.x
}

/// |v| ([`crate::fastmath::sqrt`]: one `VSQRT.F32` on a Cortex-M4F, where nalgebra's `norm`
/// calls `libm`'s integer `sqrtf`). The firmware's one vector norm: clippy refuses `.norm()`.
#[inline]
pub fn norm(v: Vec2) -> f32 {
    crate::fastmath::sqrt(v.x * v.x + v.y * v.y)
}

/// v·v.
#[inline]
pub fn norm2(v: Vec2) -> f32 {
    v.x * v.x + v.y * v.y
}

/// Where the point of segment [a, b] nearest to p lies: t in [0, 1] with the point a + t·(b − a);
/// `None` for a degenerate segment (its length squared below `f32::MIN_POSITIVE`). The one
/// segment projection of the firmware.
#[inline]
pub fn segment_parameter(p: Vec2, a: Vec2, b: Vec2) -> Option<f32> {
    let ab = b - a;
    let len2 = norm2(ab);
    if len2 <= f32::MIN_POSITIVE {
        return None;
    }
    Some(((p - a).dot(&ab) / len2).clamp(0.0, 1.0))
}

/// The point of segment [a, b] nearest to p (a degenerate segment is its point).
pub fn closest_on_segment(p: Vec2, a: Vec2, b: Vec2) -> Vec2 {
    segment_parameter(p, a, b).map_or(a, |t| a + (b - a) * t)
}

/// Squared distance from p to segment [a, b] (no square root).
pub fn point_segment_distance2(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    norm2(p - closest_on_segment(p, a, b))
}

/// Whether the segments [p0, p1] and [q0, q1] properly cross (touching counts).
fn segments_intersect(p0: Vec2, p1: Vec2, q0: Vec2, q1: Vec2) -> bool {
    let d1 = cross(p1 - p0, q0 - p0);
    let d2 = cross(p1 - p0, q1 - p0);
    let d3 = cross(q1 - q0, p0 - q0);
    let d4 = cross(q1 - q0, p1 - q0);
    ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
}

/// Squared distance between the segments [p0, p1] and [q0, q1]: zero if they cross, else the least
/// of the four endpoint-to-segment distances (the minimum of a distance between two segments that do not
/// cross is always attained at an endpoint of one of them).
pub fn segment_segment_distance2(p0: Vec2, p1: Vec2, q0: Vec2, q1: Vec2) -> f32 {
    if segments_intersect(p0, p1, q0, q1) {
        return 0.0;
    }
    let a = point_segment_distance2(p0, q0, q1);
    let b = point_segment_distance2(p1, q0, q1);
    let c = point_segment_distance2(q0, p0, p1);
    let d = point_segment_distance2(q1, p0, p1);
    a.min(b).min(c).min(d)
}

/// The signed angle from `reference` to `v`, radians in [-π, π] (one [`crate::fastmath::atan2`]).
#[inline]
pub fn angle_between(reference: Vec2, v: Vec2) -> f32 {
    crate::fastmath::atan2(cross(reference, v), reference.dot(&v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn segment_distances() {
        let a = Vec2::new(0.0, 0.0);
        let b = Vec2::new(2.0, 0.0);
        assert_relative_eq!(point_segment_distance2(Vec2::new(1.0, 1.0), a, b), 1.0);
        assert_relative_eq!(point_segment_distance2(Vec2::new(3.0, 0.0), a, b), 1.0);
        assert_relative_eq!(point_segment_distance2(Vec2::new(-1.0, -1.0), a, b), 2.0);
        // Crossing segments.
        let d = segment_segment_distance2(a, b, Vec2::new(1.0, -1.0), Vec2::new(1.0, 1.0));
        assert_eq!(d, 0.0);
        // Parallel at distance 0.5.
        let d = segment_segment_distance2(a, b, Vec2::new(0.5, 0.5), Vec2::new(1.5, 0.5));
        assert_relative_eq!(d, 0.25);
        // Degenerate segment.
        assert_relative_eq!(point_segment_distance2(Vec2::new(0.0, 3.0), a, a), 9.0);
    }

    #[test]
    fn signed_angle() {
        let x = Vec2::new(1.0, 0.0);
        assert_relative_eq!(
            angle_between(x, Vec2::new(0.0, 2.0)),
            core::f32::consts::FRAC_PI_2
        );
        assert_relative_eq!(
            angle_between(x, Vec2::new(0.0, -2.0)),
            -core::f32::consts::FRAC_PI_2
        );
    }
}
