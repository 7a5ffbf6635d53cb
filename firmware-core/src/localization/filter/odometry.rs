//! The filter's side of the odometry self-calibration: fixes handed to
//! [`OdometryCalibration`] after sightings.

use super::ParticleFilter;
use crate::fastmath;
use crate::localization::Covariance2;
use crate::localization::calibration::{Fix, OdometryCalibration, OdometryFactors};

impl<const N: usize> ParticleFilter<N> {
    /// The odometry factors learned so far ([`OdometryFactors::IDENTITY`] with calibration
    /// off, [`crate::localization::CalibrationConfig::OFF`]).
    pub fn odometry_factors(&self) -> OdometryFactors {
        self.calibration.factors()
    }

    /// The odometry calibration's state: factors, their σ, segments learned and rejected.
    pub fn calibration(&self) -> &OdometryCalibration {
        &self.calibration
    }

    /// After a sighting: the posterior as a fix for the calibration, if it wants one.
    ///
    /// A fix is no better than the target it came from: its position covariance is the
    /// particles' plus [`crate::localization::FilterConfig::summary_sigma_floor_m`] squared (the
    /// error a particle set's spread does not show, as a broadcast adds it) plus the target's
    /// own covariance `target` (a landmark's σ², a teammate's broadcast belief). Repeated
    /// sightings of one teammate narrow the particles below that teammate's own uncertainty
    /// (eq. 4 counts each as independent), but the shared error does not average away; the
    /// heading, read off a bearing to a target `range` metres away, is no better than the
    /// target's spread across that line, the mean of its covariance's axes over `range`².
    pub(super) fn take_fix(&mut self, weight: f32, target: &Covariance2, range: f32) {
        if !self.calibration.wants_fix(&self.config.calibration) {
            return;
        }
        let e = self.estimate();
        let floor = self.config.summary_sigma_floor_m;
        let f2 = floor * floor;
        let across = 0.5 * (target.xx + target.yy) / fastmath::max(range * range, 1e-6);
        self.calibration.fix(
            Fix {
                pose: e.pose,
                position: [
                    e.covariance.xx + f2 + target.xx,
                    e.covariance.xy + target.xy,
                    e.covariance.yy + f2 + target.yy,
                ],
                // The wrapped-normal variance for a mean resultant length R: 2(1 - R) for small
                // spreads (-2 ln R exactly).
                heading_var: 2.0 * (1.0 - e.heading_concentration) + across,
                weight,
            },
            &self.config.calibration,
        );
    }
}
