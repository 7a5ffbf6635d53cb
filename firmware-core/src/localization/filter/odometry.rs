//! The filter's side of the odometry self-calibration: fixes handed to
//! [`OdometryCalibration`] after sightings.

use super::ParticleFilter;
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

    /// After a sighting: the posterior as a fix for the calibration, if it wants one. The
    /// position covariance has [`crate::localization::FilterConfig::summary_sigma_floor_m`]
    /// added, as a broadcast does: the particles' spread understates the error.
    pub(super) fn take_fix(&mut self, weight: f32) {
        if !self.calibration.wants_fix(&self.config.calibration) {
            return;
        }
        let e = self.estimate();
        let floor = self.config.summary_sigma_floor_m;
        let f2 = floor * floor;
        self.calibration.fix(
            Fix {
                pose: e.pose,
                position: [e.covariance.xx + f2, e.covariance.xy, e.covariance.yy + f2],
                // The wrapped-normal variance for a mean resultant length R: 2(1 - R) for small
                // spreads (-2 ln R exactly).
                heading_var: 2.0 * (1.0 - e.heading_concentration),
                weight,
            },
            &self.config.calibration,
        );
    }
}
