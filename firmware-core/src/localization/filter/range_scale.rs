//! Learning the camera's range scale online from static landmarks.

use super::ParticleFilter;
use crate::fastmath;
use crate::geometry::Vec2;

impl<const N: usize> ParticleFilter<N> {
    /// The camera's range scale the filter has learned (1 until it has learned anything, and
    /// always with [`FilterConfig::range_scale_rate`] = 0): every sighting's range is divided
    /// by it before the measurement update.
    ///
    /// It is learned from static landmarks only, whose positions are known: before each
    /// landmark update, when the filter is confident (position spread, with
    /// [`FilterConfig::summary_sigma_floor_m`] added in quadrature, under 5 % of the distance to
    /// the landmark, and the landmark at least 1 m away), the ratio of the measured
    /// range to the range from the mean position is folded into a running mean at the
    /// configured rate, and the scale is kept within [0.8, 1.25]. A ratio outside
    /// [0.5, 2] is a misread and is not learned. The prior estimate is used, not the
    /// updated one, so that a sighting cannot confirm itself; the bias the range error leaves in
    /// the mean position shrinks as the scale converges, since bearings, unbiased, pin it.
    ///
    /// Why the floor: a mean position off by e along the line of sight makes the ratio off by
    /// e/d, and the particles' spread understates e. Without the floor, landmarks 1 to 2 m away
    /// taught the scale the position error (on MRCLAM, robot 1 learned 1.04 to 1.06 against a
    /// true 1.03); with it, a filter that admits an error of σ learns only from landmarks
    /// beyond σ / 5 % (3 m for the replay's 0.15 m).
    ///
    /// [`FilterConfig::range_scale_rate`]: crate::localization::FilterConfig::range_scale_rate
    /// [`FilterConfig::summary_sigma_floor_m`]: crate::localization::FilterConfig::summary_sigma_floor_m
    pub fn range_scale(&self) -> f32 {
        self.range_scale
    }

    pub(super) fn learn_range_scale(&mut self, measured: f32, landmark: Vec2) {
        const MIN_DISTANCE_M: f32 = 1.0;
        const MAX_RELATIVE_SPREAD: f32 = 0.05;
        let rate = self.config.range_scale_rate;
        if rate <= 0.0 {
            return;
        }
        let (mut mx, mut my, mut m2) = (0.0f32, 0.0f32, 0.0f32);
        for p in &self.particles {
            mx += p.weight * p.x;
            my += p.weight * p.y;
            m2 += p.weight * (p.x * p.x + p.y * p.y);
        }
        let var = fastmath::max(m2 - (mx * mx + my * my), 0.0);
        let (dx, dy) = (landmark.x - mx, landmark.y - my);
        let d = fastmath::sqrt(dx * dx + dy * dy);
        // The spread understates the error (see `summary_sigma_floor_m`): the floor is added.
        let floor = self.config.summary_sigma_floor_m;
        let spread_limit = MAX_RELATIVE_SPREAD * d;
        if d < MIN_DISTANCE_M || var + floor * floor > spread_limit * spread_limit {
            return;
        }
        let ratio = measured / d;
        if !(0.5..=2.0).contains(&ratio) {
            return;
        }
        self.range_scale = (self.range_scale + rate * (ratio - self.range_scale)).clamp(0.8, 1.25);
    }
}
