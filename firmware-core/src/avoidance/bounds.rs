//! The bounds the avoidance layer holds its inputs to, so that no square it forms overflows f32.

use crate::geometry::Vec2;

/// Largest coordinate magnitude the avoidance layer accepts, metres. Bounding inputs keeps every
/// square (V = x̃² + ỹ² and the like) far from f32 overflow.
pub const MAX_COORD_M: f32 = 1.0e4;

/// Largest speed magnitude the avoidance layer accepts, m/s.
pub const MAX_SPEED_M_S: f32 = 100.0;

/// Largest obstacle size (radius, half width) the avoidance layer accepts, metres.
pub const MAX_SIZE_M: f32 = 1.0e3;

/// Whether both components are finite and within ±`bound`.
#[inline]
pub fn vec_within(v: Vec2, bound: f32) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.x.abs() <= bound && v.y.abs() <= bound
}
