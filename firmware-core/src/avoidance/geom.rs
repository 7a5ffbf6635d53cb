//! Small planar helpers shared by the avoidance layer: f32 only, one square root at most each.

use crate::geometry::Vec2;

/// Largest coordinate magnitude the avoidance layer accepts, metres. Bounding inputs keeps every
/// square (V = x̃² + ỹ² and the like) far from f32 overflow.
pub const MAX_COORD_M: f32 = 1.0e4;

/// Largest speed magnitude the avoidance layer accepts, m/s.
pub const MAX_SPEED_M_S: f32 = 100.0;

/// Largest obstacle size (radius, half width) the avoidance layer accepts, metres.
pub const MAX_SIZE_M: f32 = 1.0e3;

/// The z component of a × b.
#[inline]
pub fn cross(a: Vec2, b: Vec2) -> f32 {
    a.x * b.y - a.y * b.x
}

/// |v| ([`crate::fastmath::sqrt`]: one `VSQRT.F32` on a Cortex-M4F).
#[inline]
pub fn norm(v: Vec2) -> f32 {
    crate::fastmath::sqrt(v.x * v.x + v.y * v.y)
}

/// v·v.
#[inline]
pub fn norm2(v: Vec2) -> f32 {
    v.x * v.x + v.y * v.y
}

/// Whether both components are finite and within ±`bound`.
#[inline]
pub fn vec_within(v: Vec2, bound: f32) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.x.abs() <= bound && v.y.abs() <= bound
}

/// The point of segment [a, b] nearest to p (a degenerate segment is its point).
pub fn closest_on_segment(p: Vec2, a: Vec2, b: Vec2) -> Vec2 {
    let ab = b - a;
    let len2 = norm2(ab);
    if len2 <= f32::MIN_POSITIVE {
        return a;
    }
    let t = ((p - a).dot(&ab) / len2).clamp(0.0, 1.0);
    a + ab * t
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
