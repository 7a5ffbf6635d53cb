//! A travel route: the polyline the formation's centre follows, up to
//! [`MAX_WAYPOINTS`] waypoints. Only the independent robots hold one
//! ([`crate::formation::Protocol::start_route`]); the dependent robots follow them through the
//! protocol.

use core::fmt;

use crate::config::MAX_WAYPOINTS;
use crate::geometry::{Vec2, norm, norm2, segment_parameter};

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

/// The route point nearest a given point: its arc length and its segment's unit direction.
struct Nearest {
    arc_length: f32,
    direction: Vec2,
}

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
        let length = points.windows(2).map(|w| norm(w[1] - w[0])).sum();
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
            let len = norm(seg);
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
    /// NaN point or a route without length).
    pub fn project(&self, p: Vec2) -> f32 {
        self.nearest(p).map_or(0.0, |n| n.arc_length)
    }

    /// The unit direction of the route's segment nearest `p` (the first of equally near ones);
    /// `None` for a NaN point or a route without length.
    pub fn direction_near(&self, p: Vec2) -> Option<Vec2> {
        self.nearest(p).map(|n| n.direction)
    }

    /// The route point nearest `p`, over the segments of non-zero length.
    fn nearest(&self, p: Vec2) -> Option<Nearest> {
        let mut best: Option<(f32, Nearest)> = None;
        let mut start = 0.0;
        for w in self.points.windows(2) {
            let (a, b) = (w[0], w[1]);
            let Some(t) = segment_parameter(p, a, b) else {
                continue;
            };
            let len = norm(b - a);
            let d = norm2(a + (b - a) * t - p);
            if best.as_ref().is_none_or(|(bd, _)| d < *bd) && !d.is_nan() {
                let nearest = Nearest {
                    arc_length: start + t * len,
                    direction: (b - a) / len,
                };
                best = Some((d, nearest));
            }
            start += len;
        }
        best.map(|(_, n)| n)
    }

    /// Direction of travel at arc length `s`, radians (the last segment's past the end); `None`
    /// for a route of one point or only zero-length segments.
    pub fn heading_at(&self, s: f32) -> Option<f32> {
        let mut left = if s.is_nan() { 0.0 } else { s.max(0.0) };
        let mut last = None;
        for w in self.points.windows(2) {
            let seg = w[1] - w[0];
            let len = norm(seg);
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
