//! The landmark-recognition validity q(t) of Definition 1, and the belief summary a robot
//! broadcasts.

use super::{Estimate, ParticleFilter};
use crate::fastmath;
use crate::localization::belief::BeliefSummary;
use crate::time::Instant;

impl<const N: usize> ParticleFilter<N> {
    /// Whether recent sightings agree with the belief: ℓ, the running mean of their
    /// likelihoods (the consistency factor of [`ParticleFilter::validity`]), in [0, 1]; about ½
    /// for a localized filter, near the likelihood floor for a kidnapped one, 0 before any
    /// sighting.
    pub fn sighting_consistency(&self) -> f32 {
        self.likelihood_ema.clamp(0.0, 1.0)
    }

    /// The landmark-recognition validity q(t) of Definition 1, strictly inside (0, 1):
    ///
    /// ```text
    /// q = q_min + (q_max - q_min) · S · R · L
    /// S = σ₀² / (σ₀² + σ²)                 spread: σ² the mean of the position variances
    /// R = 1 / (1 + (a/τ)²)                 recency: a the time since the last sighting
    /// L = ℓ (1 + ℓ₀) / (ℓ + ℓ₀), ℓ₀ = 0.1   consistency: ℓ the running mean likelihood
    /// ```
    ///
    /// q_min = 0.5/256 and q_max = 255.5/256 are the extreme codes of the wire's `Validity`.
    /// Why three factors: Definition 1 asks for the *reliability and accuracy* of landmark
    /// recognition. Accuracy is how tight the belief is (S; σ₀ is
    /// [`FilterConfig::validity_sigma_m`]). Reliability is whether landmarks are being seen at
    /// all (R; a dead camera drives it to 0 even if the robot stands still and its particles
    /// do not spread; τ is [`FilterConfig::validity_horizon_s`]) and whether what is seen agrees
    /// with the belief (L; ℓ is about ½ for a localized filter, the likelihood floor for a
    /// kidnapped one). Each factor is in [0, 1], and near 1 only when its cause is good. Before
    /// any sighting R = 0, so q = q_min: nothing has been recognised yet.
    ///
    /// [`FilterConfig::validity_sigma_m`]: crate::localization::FilterConfig::validity_sigma_m
    /// [`FilterConfig::validity_horizon_s`]: crate::localization::FilterConfig::validity_horizon_s
    pub fn validity(&self, now: Instant) -> f32 {
        self.validity_with(&self.estimate(), now)
    }

    fn validity_with(&self, estimate: &Estimate, now: Instant) -> f32 {
        const Q_MIN: f32 = 0.5 / 256.0;
        const Q_MAX: f32 = 255.5 / 256.0;
        const L0: f32 = 0.1;
        let c = &self.config;
        let var = 0.5 * (estimate.covariance.xx + estimate.covariance.yy);
        let s0 = c.validity_sigma_m * c.validity_sigma_m;
        let spread = s0 / (s0 + fastmath::max(var, 0.0));
        let recency = match self.last_sighting {
            Some(t) if now >= t => {
                let a = (now - t).secs_f32() / c.validity_horizon_s;
                1.0 / (1.0 + a * a)
            }
            Some(_) => 1.0, // a sighting "after" now: the caller's clock went back; no penalty
            None => 0.0,
        };
        let l = self.likelihood_ema.clamp(0.0, 1.0);
        let consistency = l * (1.0 + L0) / (l + L0);
        let q = Q_MIN + (Q_MAX - Q_MIN) * (spread * recency * consistency);
        if q.is_finite() {
            q.clamp(Q_MIN, Q_MAX)
        } else {
            Q_MIN
        }
    }

    /// The belief summary for the pose broadcast: mean pose, q, and the position covariance
    /// widened by [`FilterConfig::summary_sigma_floor_m`] and quantized so that teammates never
    /// trust it more than this filter does.
    ///
    /// [`FilterConfig::summary_sigma_floor_m`]: crate::localization::FilterConfig::summary_sigma_floor_m
    pub fn summary(&self, now: Instant) -> BeliefSummary {
        let estimate = self.estimate();
        let q = self.validity_with(&estimate, now);
        let floor = self.config.summary_sigma_floor_m;
        let mut covariance = estimate.covariance;
        covariance.xx += floor * floor;
        covariance.yy += floor * floor;
        BeliefSummary::new(estimate.pose, covariance, q)
    }
}
