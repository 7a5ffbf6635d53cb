//! How the filter behaves: the odometry and sensor noise models and every other tunable
//! ([`FilterConfig`]), checked by [`FilterConfig::validate`].

use super::calibration::CalibrationConfig;
use super::map::Bounds;
use core::fmt;

/// Odometry noise (the motion model of eq. 2): Thrun's α₁..α₄ (*Probabilistic Robotics*,
/// `sample_motion_model_odometry`), with a sideways term for legged robots (AMCL's omni model)
/// and an optional random-walk term.
///
/// For one odometry step of translation t = |(dx, dy)| and rotation r = |dθ|, the variances are
///
/// ```text
/// σ²_rot    = rot_rot·r²    + rot_trans·t²  + rot_walk·t + turn_walk·r
/// σ²_along  = trans_trans·t² + trans_rot·r² + trans_walk·t
/// σ²_across = strafe_trans·t² + trans_rot·r² + trans_walk·t
/// ```
///
/// "along" is the direction of the step's translation, "across" perpendicular to it (a wheeled
/// robot slipping sideways, a legged one mis-stepping). The squared terms are Thrun's: their
/// total over a path depends on how finely it is cut into steps. The `*_walk` terms are variance
/// per metre travelled (or radian turned) and do not, so they are the ones to use when the control
/// rate varies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionNoise {
    /// α₁: heading variance per squared radian turned.
    pub rot_rot: f32,
    /// α₂: heading variance (rad²) per squared metre travelled.
    pub rot_trans: f32,
    /// α₃: along-track variance per squared metre travelled.
    pub trans_trans: f32,
    /// α₄: along- and cross-track variance (m²) per squared radian turned.
    pub trans_rot: f32,
    /// Cross-track variance per squared metre travelled (AMCL's α₅).
    pub strafe_trans: f32,
    /// Along- and cross-track variance per metre travelled, m²/m.
    pub trans_walk: f32,
    /// Heading variance per metre travelled, rad²/m.
    pub rot_walk: f32,
    /// Heading variance per radian turned, rad²/rad.
    pub turn_walk: f32,
}

/// The noise of one kind of sighting: σ_range = `range_sigma_m + range_sigma_rel · range`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    /// Range standard deviation at zero range, metres.
    pub range_sigma_m: f32,
    /// Range standard deviation growth per metre of range.
    pub range_sigma_rel: f32,
    /// Range standard deviation growth per square metre of range (a camera that ranges by a
    /// marker's apparent size: its range error grows with the square of the range).
    pub range_sigma_quad: f32,
    /// Bearing standard deviation, radians.
    pub bearing_sigma_rad: f32,
    /// Longest range at which this kind of sighting is trusted, metres; longer ones are
    /// rejected ([`UpdateError::OutOfRange`]).
    ///
    /// [`UpdateError::OutOfRange`]: crate::localization::UpdateError::OutOfRange
    pub max_range_m: f32,
    /// The correlation time τ of this sensor's error for one target, seconds; 0 turns the
    /// correction off. A camera misreads a landmark the same way for as long as it sees it from
    /// about the same place: the share [`Self::correlated_share`] of its variance repeats from
    /// one sighting to the next, with a correlation `ρ τ / (τ + Δt)` between sightings Δt apart.
    /// Each sighting's variance is widened by `(1 - ρ) + ρ n`, n the count of recent sightings
    /// of this target (the same count as [`FilterConfig::teammate_error_time_s`]'s): k sightings
    /// in quick succession then carry the information of one shared error plus k independent
    /// ones, not k independent ones (eq. 3 and eq. 4 assume independent sightings).
    pub correlation_time_s: f32,
    /// ρ: the share of the variance that repeats, in [0, 1].
    pub correlated_share: f32,
}

impl SensorNoise {
    fn is_valid(&self) -> bool {
        finite_nonneg(&[
            self.range_sigma_m,
            self.range_sigma_rel,
            self.range_sigma_quad,
            self.bearing_sigma_rad,
            self.correlation_time_s,
        ]) && self.range_sigma_m > 0.0
            && (0.0..=1.0).contains(&self.correlated_share)
            && self.bearing_sigma_rad > 0.0
            && self.max_range_m > 0.0
            && !self.max_range_m.is_nan()
    }
}

/// How the filter behaves: every tunable, with [`FilterConfig::DEFAULT`] as a starting point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterConfig {
    /// Odometry noise.
    pub motion: MotionNoise,
    /// Static landmarks (range and bearing).
    pub landmark: SensorNoise,
    /// Single-colour markers on a teammate: range and bearing, short range.
    pub single_colour: SensorNoise,
    /// Sequenced-colour markers on a teammate: range only (the bearing noise is unused), long range.
    pub sequenced_colour: SensorNoise,
    /// The outlier floor of every likelihood, in (0, 1): a sighting's likelihood of a particle
    /// is `max(k(d²), floor)`, d the Mahalanobis distance and k a heavy-tailed kernel equal to
    /// 1 at d = 0 (a Student-t, ν = 3). A misread costs a good particle at most this factor
    /// against the others, so one cannot kill the filter.
    pub likelihood_floor: f32,
    /// Resample when the effective sample size falls below this fraction of N, in (0, 1].
    pub resample_threshold: f32,
    /// Augmented MCL: rate of the long-term average likelihood (AMCL's `recovery_alpha_slow`);
    /// 0 turns recovery off.
    pub recovery_alpha_slow: f32,
    /// Rate of the short-term average (AMCL's `recovery_alpha_fast`), above the slow rate.
    pub recovery_alpha_fast: f32,
    /// Recovery injects only when the injection fraction `1 - w_fast/w_slow` exceeds this, in
    /// (0, 1], and then resamples even if the effective sample size is still high (a collapse to
    /// the floor flattens the weights rather than concentrating them).
    pub recovery_trigger: f32,
    /// Where the robot can be: uniform initialisation and recovery particles are drawn here.
    pub bounds: Bounds,
    /// A bound on teammates' speed, m/s: a belief `age` seconds old is widened by
    /// `(speed · age)²` on both axes, since the teammate may have moved since it broadcast.
    pub teammate_speed_m_s: f32,
    /// Teammate beliefs older than this are refused ([`UpdateError::StaleBelief`]), seconds.
    ///
    /// [`UpdateError::StaleBelief`]: crate::localization::UpdateError::StaleBelief
    pub teammate_max_age_s: f32,
    /// The correlation time τ of a teammate's belief error, seconds; 0 turns the correction off.
    ///
    /// Eq. 4 treats every sighting as independent evidence, but a teammate's error is not
    /// independent from one sighting to the next: its belief is off by much the same offset
    /// until it gets a fix of its own. k sightings of one teammate within that time, each
    /// with its covariance Σ, would together be trusted as Σ/k when they are worth Σ. So the
    /// filter counts, per teammate, its recent sightings with the hyperbolic weight
    /// `τ / (τ + Δt)` of a sighting Δt seconds old, and multiplies the teammate's covariance
    /// (belief and drift; not the sensor's own noise, which is independent) by that count n,
    /// this sighting included: for sightings every δ ≪ τ, n tends to 1 + τ/δ, and the k sightings
    /// of τ seconds add up to about one Σ. Two robots that see each other can no longer talk
    /// each other into a shared, confident error (circular evidence), and a teammate's belief
    /// can no longer make this filter more confident than that teammate. Counts are kept for
    /// [`RECENT_TARGETS`] targets, teammates and the camera's targets
    /// ([`SensorNoise::correlation_time_s`]) in one table; a sighting of another one takes the
    /// entry with the smallest count.
    ///
    /// The default is a measurement: how long the broadcast errors of MRCLAM's independent
    /// robots persist against Vicon, the model `ρ τ / (τ + Δt)` fitted to their
    /// autocorrelation, rounded to whole seconds (`host-sim mrclam` writes it, as
    /// `teammate_error_time` in `host-sim/expected/mrclam.json`, and a test compares the two).
    ///
    /// [`RECENT_TARGETS`]: crate::localization::RECENT_TARGETS
    pub teammate_error_time_s: f32,
    /// The σ, metres, that [`ParticleFilter::summary`] adds in quadrature to the particles'
    /// position covariance. A particle set's spread understates the filter's error (finitely
    /// many particles, and errors the models leave out, such as an odometry scale error or a
    /// camera's range bias): teammates that use the broadcast as a landmark (eq. 4) must not
    /// trust it more than the error it really has. The range-scale learning counts it too (see
    /// [`ParticleFilter::range_scale`]).
    ///
    /// [`ParticleFilter::summary`]: crate::localization::ParticleFilter::summary
    /// [`ParticleFilter::range_scale`]: crate::localization::ParticleFilter::range_scale
    pub summary_sigma_floor_m: f32,
    /// Validity: the position standard deviation σ₀ at which the spread factor is ½, metres.
    pub validity_sigma_m: f32,
    /// Validity: the time without sightings τ at which the recency factor is ½, seconds.
    pub validity_horizon_s: f32,
    /// Validity: the rate of the filter's running mean of sighting likelihoods, in (0, 1].
    pub validity_likelihood_rate: f32,
    /// Range-scale self-calibration: the rate, in [0, 1), of the filter's running estimate of
    /// its camera's range scale (measured range over true range); 0 turns it off. A camera that
    /// infers range from a marker's apparent size reads every range a few percent long or short
    /// (as the MRCLAM robots' do: `host-sim mrclam --residuals` prints theirs), which no pose can
    /// explain and which biases the pose.
    /// See [`ParticleFilter::range_scale`].
    ///
    /// [`ParticleFilter::range_scale`]: crate::localization::ParticleFilter::range_scale
    pub range_scale_rate: f32,
    /// Odometry self-calibration: how the distance scale, turn scale and heading drift are
    /// learned ([`CalibrationConfig::OFF`] by default). See [`crate::localization::OdometryCalibration`].
    pub calibration: CalibrationConfig,
}

impl FilterConfig {
    /// Defaults for a small indoor robot with a camera: a few centimetres of range noise, a few
    /// degrees of bearing noise, odometry good to about 10 %.
    pub const DEFAULT: Self = Self {
        motion: MotionNoise {
            rot_rot: 0.01,
            rot_trans: 0.01,
            trans_trans: 0.01,
            trans_rot: 0.0001,
            strafe_trans: 0.002,
            trans_walk: 0.0005,
            rot_walk: 0.001,
            turn_walk: 0.005,
        },
        landmark: SensorNoise {
            range_sigma_m: 0.05,
            range_sigma_rel: 0.03,
            range_sigma_quad: 0.0,
            bearing_sigma_rad: 0.05,
            max_range_m: 10.0,
            correlation_time_s: 0.0,
            correlated_share: 0.0,
        },
        single_colour: SensorNoise {
            range_sigma_m: 0.05,
            range_sigma_rel: 0.03,
            range_sigma_quad: 0.0,
            bearing_sigma_rad: 0.05,
            max_range_m: 3.0,
            correlation_time_s: 0.0,
            correlated_share: 0.0,
        },
        sequenced_colour: SensorNoise {
            range_sigma_m: 0.05,
            range_sigma_rel: 0.03,
            range_sigma_quad: 0.0,
            bearing_sigma_rad: 1.0,
            max_range_m: 10.0,
            correlation_time_s: 0.0,
            correlated_share: 0.0,
        },
        likelihood_floor: 0.01,
        resample_threshold: 0.5,
        recovery_alpha_slow: 0.001,
        recovery_alpha_fast: 0.1,
        recovery_trigger: 0.5,
        bounds: Bounds::new(-10.0, -10.0, 10.0, 10.0),
        teammate_speed_m_s: 0.5,
        teammate_max_age_s: 5.0,
        teammate_error_time_s: 9.0,
        summary_sigma_floor_m: 0.05,
        validity_sigma_m: 0.2,
        validity_horizon_s: 10.0,
        validity_likelihood_rate: 0.1,
        range_scale_rate: 0.0,
        calibration: CalibrationConfig::OFF,
    };

    /// Checks every field.
    ///
    /// # Errors
    /// [`ConfigError`], naming the first group of fields that is out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let m = &self.motion;
        if !finite_nonneg(&[
            m.rot_rot,
            m.rot_trans,
            m.trans_trans,
            m.trans_rot,
            m.strafe_trans,
            m.trans_walk,
            m.rot_walk,
            m.turn_walk,
        ]) {
            return Err(ConfigError::Motion);
        }
        if !(self.landmark.is_valid()
            && self.single_colour.is_valid()
            && self.sequenced_colour.is_valid())
        {
            return Err(ConfigError::Sensor);
        }
        if !(self.likelihood_floor > 0.0 && self.likelihood_floor < 1.0) {
            return Err(ConfigError::Likelihood);
        }
        if !(self.resample_threshold > 0.0 && self.resample_threshold <= 1.0) {
            return Err(ConfigError::Resampling);
        }
        let (slow, fast) = (self.recovery_alpha_slow, self.recovery_alpha_fast);
        if !((0.0..1.0).contains(&slow)
            && fast > slow
            && fast <= 1.0
            && self.recovery_trigger > 0.0
            && self.recovery_trigger <= 1.0)
        {
            return Err(ConfigError::Recovery);
        }
        if !self.bounds.is_valid() {
            return Err(ConfigError::Bounds);
        }
        if !(finite_nonneg(&[
            self.teammate_speed_m_s,
            self.summary_sigma_floor_m,
            self.teammate_error_time_s,
        ]) && self.teammate_max_age_s > 0.0)
        {
            return Err(ConfigError::Teammate);
        }
        if !(self.validity_sigma_m > 0.0
            && self.validity_sigma_m.is_finite()
            && self.validity_horizon_s > 0.0
            && self.validity_horizon_s.is_finite()
            && self.validity_likelihood_rate > 0.0
            && self.validity_likelihood_rate <= 1.0)
        {
            return Err(ConfigError::Validity);
        }
        if !(0.0..1.0).contains(&self.range_scale_rate) {
            return Err(ConfigError::RangeScale);
        }
        if !self.calibration.is_valid() {
            return Err(ConfigError::Calibration);
        }
        if self.calibration.is_requested() && !self.calibration.is_on() {
            return Err(ConfigError::CalibrationNotBuilt);
        }
        Ok(())
    }
}

pub(super) fn finite_nonneg(values: &[f32]) -> bool {
    values.iter().all(|v| v.is_finite() && *v >= 0.0)
}

/// Which part of a [`FilterConfig`] is out of range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigError {
    /// A motion-noise coefficient is negative or not finite.
    Motion,
    /// A sensor σ is not positive and finite, or a maximum range not positive.
    Sensor,
    /// The likelihood floor is not in (0, 1).
    Likelihood,
    /// The resampling threshold is not in (0, 1].
    Resampling,
    /// The recovery rates are not 0 ≤ slow < fast ≤ 1, or the trigger not in (0, 1].
    Recovery,
    /// The bounds are empty or not finite.
    Bounds,
    /// The teammate speed bound, the teammate error time or the summary's σ floor is negative
    /// or not finite, or the maximum age not positive.
    Teammate,
    /// A validity parameter is not positive and finite (the rate not in (0, 1]).
    Validity,
    /// The range-scale rate is not in [0, 1).
    RangeScale,
    /// A calibration prior or wander is negative or not finite.
    Calibration,
    /// The calibration is asked for, but firmware-core was built without it.
    CalibrationNotBuilt,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ConfigError::Motion => "motion noise coefficients must be finite and non-negative",
            ConfigError::Sensor => "sensor sigmas and maximum ranges must be positive and finite",
            ConfigError::Likelihood => "the likelihood floor must be in (0, 1)",
            ConfigError::Resampling => "the resampling threshold must be in (0, 1]",
            ConfigError::Recovery => "recovery rates must satisfy 0 <= slow < fast <= 1",
            ConfigError::Bounds => "the bounds must be finite and non-empty",
            ConfigError::Teammate => {
                "teammate speed bound, error time, maximum age or summary sigma floor out of range"
            }
            ConfigError::Validity => "validity parameters must be positive and finite",
            ConfigError::RangeScale => "the range-scale rate must be in [0, 1)",
            ConfigError::Calibration => {
                "odometry calibration priors and wander must be finite and non-negative"
            }
            ConfigError::CalibrationNotBuilt => {
                "odometry calibration asked for, but firmware-core was built without its \
                 `odometry-calibration` feature"
            }
        })
    }
}

impl core::error::Error for ConfigError {}

#[cfg(test)]
mod tests {
    use super::*;

    /// A config that asks for odometry calibration is honoured where the feature is built and
    /// refused, not ignored, where it is not (`cargo test --no-default-features` runs the
    /// second case).
    #[test]
    fn a_calibration_request_is_honoured_only_where_built() {
        let config = FilterConfig {
            calibration: CalibrationConfig::SCALES,
            ..FilterConfig::DEFAULT
        };
        if cfg!(feature = "odometry-calibration") {
            assert_eq!(config.validate(), Ok(()));
            assert!(config.calibration.is_on());
        } else {
            assert_eq!(config.validate(), Err(ConfigError::CalibrationNotBuilt));
            assert!(!config.calibration.is_on());
        }
        assert_eq!(FilterConfig::DEFAULT.validate(), Ok(()));
    }
}
