//! Rules 2 and 3: whether the straight relative path to the goal enters an obstacle's cycle, or
//! clears it.

use super::Work;
use crate::avoidance::obstacle::{Obstacle, Shape};
use crate::geometry::Vec2;
use crate::geometry::{point_segment_distance2, segment_segment_distance2};

/// The straight relative path p + rel·t, t ∈ [0, horizon], against one obstacle's core.
pub(super) struct PathTest {
    /// Squared least distance from the path to the core.
    miss2: f32,
    /// rel · (q − p): positive when the path starts toward the core point.
    toward: f32,
    /// |rel| · d, to turn `toward` into a cosine without a division.
    scale: f32,
}

impl PathTest {
    /// `speed` is |rel|, which the caller often knows already.
    pub(super) fn new(
        p: Vec2,
        rel: Vec2,
        speed: f32,
        horizon: f32,
        w: &Work,
        o: &Obstacle,
    ) -> Self {
        let end = p + rel * horizon.max(0.0);
        let miss2 = match o.shape() {
            Shape::Circle { centre, .. } => point_segment_distance2(centre, p, end),
            Shape::Segment { a, b, .. } => segment_segment_distance2(p, end, a, b),
        };
        Self {
            miss2,
            toward: rel.dot(&(w.q - p)),
            scale: speed * w.d,
        }
    }

    /// Whether the path enters the cycle and actually approaches the obstacle.
    pub(super) fn enters(&self, r: f32, d: f32) -> bool {
        let closer = (d - 1e-4).max(0.0);
        self.miss2 < r * r && self.miss2 < closer * closer && self.toward > 0.0
    }

    /// Whether the path clears the cycle with margin (rule 3): it passes at `reach` (r·(1 + h),
    /// or less where the goal is nearer) or more, or leads away from the core by more than
    /// 90° + δ (`sin_delta` = sin δ).
    pub(super) fn clears(&self, reach: f32, sin_delta: f32) -> bool {
        self.miss2 >= reach * reach || self.toward <= -sin_delta * self.scale
    }
}
