//! A travel route: the polyline the formation's centre follows, up to
//! [`MAX_WAYPOINTS`] waypoints. Only the independent robots hold one
//! ([`crate::formation::Protocol::start_route`]); the dependent robots follow them through the
//! protocol.

use core::fmt;

use crate::config::MAX_WAYPOINTS;
use crate::geometry::Vec2;

/// Why a route could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RouteError {
    /// No waypoints.
    Empty,
    /// More than [`MAX_WAYPOINTS`] waypoints.
    TooMany,
    /// A waypoint is NaN or infinite.
    NonFinite,
}

impl fmt::Display for RouteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => write!(f, "a route needs at least one waypoint"),
            Self::TooMany => write!(f, "more than MAX_WAYPOINTS = {MAX_WAYPOINTS} waypoints"),
            Self::NonFinite => write!(f, "a waypoint is NaN or infinite"),
        }
    }
}

impl core::error::Error for RouteError {}

/// A polyline through waypoints, parametrised by arc length.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    points: heapless::Vec<Vec2, MAX_WAYPOINTS>,
    length: f32,
}

impl Route {
    /// The route through `waypoints`, in order.
    ///
    /// # Errors
    /// [`RouteError`] for no, too many or non-finite waypoints.
    pub fn new(waypoints: &[Vec2]) -> Result<Self, RouteError> {
        if waypoints.is_empty() {
            return Err(RouteError::Empty);
        }
        let points = heapless::Vec::from_slice(waypoints).map_err(|_| RouteError::TooMany)?;
        if points.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Err(RouteError::NonFinite);
        }
        let length = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        Ok(Self { points, length })
    }

    /// The waypoints.
    pub fn waypoints(&self) -> &[Vec2] {
        &self.points
    }

    /// Total length, metres.
    pub fn length(&self) -> f32 {
        self.length
    }

    /// The point at arc length `s` (clamped to the route; NaN gives the start).
    pub fn at(&self, s: f32) -> Vec2 {
        let mut left = if s.is_nan() { 0.0 } else { s.max(0.0) };
        for w in self.points.windows(2) {
            let seg = w[1] - w[0];
            let len = seg.norm();
            if left <= len {
                return if len > 0.0 {
                    w[0] + seg * (left / len)
                } else {
                    w[0]
                };
            }
            left -= len;
        }
        self.points.last().copied().unwrap_or_else(Vec2::zeros)
    }

    /// The arc length of the route point nearest `p` (the first of equally near ones; 0 for a
    /// NaN point).
    pub fn project(&self, p: Vec2) -> f32 {
        let mut best = (f32::INFINITY, 0.0);
        let mut start = 0.0;
        for w in self.points.windows(2) {
            let seg = w[1] - w[0];
            let len2 = seg.norm_squared();
            let t = if len2 > 0.0 {
                ((p - w[0]).dot(&seg) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = (w[0] + seg * t - p).norm_squared();
            if d < best.0 {
                best = (d, start + t * crate::fastmath::sqrt(len2));
            }
            start += crate::fastmath::sqrt(len2);
        }
        best.1
    }

    /// Direction of travel at arc length `s`, radians (the last segment's past the end); `None`
    /// for a route of one point or only zero-length segments.
    pub fn heading_at(&self, s: f32) -> Option<f32> {
        let mut left = if s.is_nan() { 0.0 } else { s.max(0.0) };
        let mut last = None;
        for w in self.points.windows(2) {
            let seg = w[1] - w[0];
            let len = seg.norm();
            if len > 0.0 {
                last = Some(crate::fastmath::atan2(seg.y, seg.x));
                if left <= len {
                    return last;
                }
            }
            left -= len;
        }
        last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_length_parametrisation() {
        let r = Route::new(&[
            Vec2::new(0.0, 0.0),
            Vec2::new(10.0, 0.0),
            Vec2::new(10.0, 5.0),
        ])
        .unwrap();
        assert_eq!(r.length(), 15.0);
        assert_eq!(r.at(-1.0), Vec2::new(0.0, 0.0));
        assert_eq!(r.at(4.0), Vec2::new(4.0, 0.0));
        assert_eq!(r.at(12.0), Vec2::new(10.0, 2.0));
        assert_eq!(r.at(100.0), Vec2::new(10.0, 5.0));
        assert_eq!(r.at(f32::NAN), Vec2::new(0.0, 0.0));
        assert_eq!(r.project(Vec2::new(3.0, 1.0)), 3.0);
        assert_eq!(r.project(Vec2::new(12.0, 3.0)), 13.0);
        assert_eq!(r.project(Vec2::new(-5.0, 0.0)), 0.0);
        assert_eq!(r.heading_at(1.0), Some(0.0));
        assert_eq!(r.heading_at(14.0), Some(core::f32::consts::FRAC_PI_2));
        assert_eq!(Route::new(&[Vec2::zeros()]).unwrap().heading_at(0.0), None);
        assert_eq!(Route::new(&[]), Err(RouteError::Empty));
        assert_eq!(
            Route::new(&[Vec2::new(f32::NAN, 0.0)]),
            Err(RouteError::NonFinite)
        );
        assert_eq!(
            Route::new(&[Vec2::zeros(); MAX_WAYPOINTS + 1]),
            Err(RouteError::TooMany)
        );
    }
}
