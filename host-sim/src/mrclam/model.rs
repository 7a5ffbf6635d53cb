//! The filter configuration the replay runs: MRCLAM's robots and cameras as measured against
//! Vicon (`host-sim mrclam --residuals`), turned into a [`FilterConfig`] by stated rules.

use super::residuals::{Camera, Residuals};
use firmware_core::localization::{
    Bounds, CalibrationConfig, FilterConfig, MotionNoise, SensorNoise,
};

/// What the noise model is built from: each value a measurement of `host-sim mrclam
/// --residuals` over the first half of dataset 6 (the half choices are made on), rounded to two
/// significant digits. [`Measured::from_residuals`] is the rule from the command's output to
/// these values, and a test checks that they agree.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// Odometry heading variance per radian turned, rad²/rad: `walk_calibrated.turn_walk`.
    pub turn_walk: f32,
    /// Odometry heading variance per metre driven, rad²/m: `walk_calibrated.rot_walk`.
    pub rot_walk: f32,
    /// Odometry along-track variance per metre driven, m²/m: `walk_calibrated.trans_walk`.
    pub trans_walk: f32,
    /// The same three of the raw commands (`walk_raw`), for a filter that does not calibrate
    /// its odometry: (turn, rot, trans).
    pub raw_walk: (f32, f32, f32),
    /// The independent robots' cameras on landmarks, each camera's range scale removed (they
    /// learn it): `independent_cameras`.
    pub landmark: CameraModel,
    /// The cameras on teammates' markers, the range scale kept (dependent robots see no
    /// landmark to learn it from): `teammate_markers`.
    pub teammate: CameraModel,
    /// The fastest commanded speed of any robot, m/s: `top_speed_m_s`.
    pub top_speed_m_s: f32,
    /// What the independent robots' odometry loses between landmark sightings, metres:
    /// `independent_gap_drift_m`.
    pub gap_drift_m: f32,
}

/// One kind of sighting, measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// σ_range = a + b·r + c·r²: (a m, b, c /m).
    pub range_sigma: (f32, f32, f32),
    /// Bearing σ, rad.
    pub bearing_sigma_rad: f32,
    /// The correlation of one target's residuals: (share ρ, time τ s).
    pub correlation: (f32, f32),
    /// The share of sightings that are outliers (squared Mahalanobis residual over χ²₂ at 0.999).
    pub outlier_share: f32,
    /// The median true range, m.
    pub median_range_m: f32,
    /// The widest bearing seen, rad.
    pub half_fov_rad: f32,
}

/// Rounds to two significant digits.
fn round2(x: f64) -> f32 {
    if x == 0.0 || !x.is_finite() {
        return 0.0;
    }
    let e = 10f64.powf(x.abs().log10().floor() - 1.0);
    ((x / e).round() * e) as f32
}

impl CameraModel {
    fn from_camera(c: &Camera, scaled: bool) -> Self {
        let (a, b, q) = if scaled {
            c.range_sigma_scaled
        } else {
            c.range_sigma_unscaled
        };
        Self {
            range_sigma: (round2(a), round2(b), round2(q)),
            bearing_sigma_rad: round2(c.bearing_sigma_rad),
            correlation: (round2(c.correlation_fit.0), round2(c.correlation_fit.1)),
            outlier_share: round2(c.outlier_share),
            median_range_m: round2(c.median_range_m),
            half_fov_rad: round2(c.half_fov_rad),
        }
    }

    /// σ_range at range `r`.
    fn range_sigma_at(&self, r: f32) -> f32 {
        let (a, b, c) = self.range_sigma;
        a + (b + c * r) * r
    }

    /// The likelihood floor this sensor's outliers call for. A sighting is an outlier with
    /// probability ε, spread evenly over the ranges to `max_range` and the field of view, and
    /// otherwise follows the filter's kernel `k(d²) = (1 + d²/6)⁻³`, whose integral over the
    /// (range, bearing) plane is `3π σ_r σ_b`. The mixture's likelihood, over its value at
    /// d = 0, is `k(d²) + floor` with `floor = ε / (1 - ε) · 3π σ_r σ_b / (max_range · fov)`,
    /// σ_r at the median range: the filter's `max(k, floor)` is that mixture to within a
    /// factor 2.
    fn likelihood_floor(&self, max_range: f32) -> f32 {
        let e = self.outlier_share;
        let sigma_r = self.range_sigma_at(self.median_range_m);
        e / (1.0 - e) * 3.0 * core::f32::consts::PI * sigma_r * self.bearing_sigma_rad
            / (max_range * 2.0 * self.half_fov_rad)
    }

    fn sensor(&self, max_range_m: f32) -> SensorNoise {
        SensorNoise {
            range_sigma_m: self.range_sigma.0.max(MIN_RANGE_SIGMA_M),
            range_sigma_rel: self.range_sigma.1,
            range_sigma_quad: self.range_sigma.2,
            bearing_sigma_rad: self.bearing_sigma_rad,
            max_range_m,
            correlated_share: self.correlation.0,
            correlation_time_s: self.correlation.1,
        }
    }
}

/// The smallest range σ the model uses, metres: a positive floor where the fit's intercept is 0.
const MIN_RANGE_SIGMA_M: f32 = 0.001;

/// The longest range trusted, metres: beyond the farthest sighting in the dataset (8 m).
const MAX_RANGE_M: f32 = 10.0;

impl Measured {
    /// The values from the residuals, by the rules each field names.
    pub fn from_residuals(r: &Residuals) -> Self {
        Self {
            turn_walk: round2(r.walk_calibrated.turn_walk),
            rot_walk: round2(r.walk_calibrated.rot_walk),
            trans_walk: round2(r.walk_calibrated.trans_walk),
            raw_walk: (
                round2(r.walk_raw.turn_walk),
                round2(r.walk_raw.rot_walk),
                round2(r.walk_raw.trans_walk),
            ),
            landmark: CameraModel::from_camera(&r.independent_cameras, true),
            teammate: CameraModel::from_camera(&r.teammate_markers, false),
            top_speed_m_s: round2(r.top_speed_m_s),
            gap_drift_m: round2(r.independent_gap_drift_m),
        }
    }
}

/// `host-sim mrclam --residuals`, first half of dataset 6 (see [`Measured`]).
pub const MEASURED: Measured = Measured {
    turn_walk: 0.006,
    rot_walk: 0.0068,
    trans_walk: 0.0055,
    raw_walk: (0.0085, 0.01, 0.0083),
    landmark: CameraModel {
        range_sigma: (0.0084, 0.0, 0.0014),
        bearing_sigma_rad: 0.011,
        correlation: (0.65, 8.1),
        outlier_share: 0.043,
        median_range_m: 3.9,
        half_fov_rad: 0.57,
    },
    teammate: CameraModel {
        range_sigma: (0.069, 0.026, 0.0011),
        bearing_sigma_rad: 0.0076,
        correlation: (0.82, 5.9),
        outlier_share: 0.042,
        median_range_m: 2.5,
        half_fov_rad: 0.59,
    },
    top_speed_m_s: 0.086,
    gap_drift_m: 0.14,
};

/// How the replay's filters learn their odometry factors with `--odometry learned`
/// ([`firmware_core::localization::OdometryCalibration`]; off by default, since it scores worse
/// than the odometry as reported on the held-out second half):
///
/// - the prior σ of the distance and turn scales is 0.1, odometry "good to about 10 %" as
///   `FilterConfig::DEFAULT` assumes (Vicon puts MRCLAM's robots at 0.92 to 0.98);
/// - the heading drift is not learned (`--odometry learned-with-drift` learns it, with a
///   prior of 0.1 rad/m; `host-sim/expected/mrclam.json` compares the three);
/// - each factor may wander by 1 % per 100 m driven (10⁻⁴ of its prior variance per metre): a stated
///   assumption that wheels and floors change slowly, which keeps the learning from freezing.
pub const CALIBRATION: CalibrationConfig = CalibrationConfig {
    prior_sigma: [0.1, 0.1, 0.0],
    wander_per_m: 1e-4,
};

/// [`CALIBRATION`] with the heading drift learned too.
pub const CALIBRATION_WITH_DRIFT: CalibrationConfig = CalibrationConfig {
    prior_sigma: [0.1, 0.1, 0.1],
    wander_per_m: 1e-4,
};

/// The filter configuration used on MRCLAM, for both roles and every particle count, from
/// [`MEASURED`]:
///
/// - **Motion** (eq. 2): the odometry's walk coefficients, measured over 10 s windows with
///   each robot's Vicon factors removed (what is left once the filter has learned them,
///   [`CALIBRATION`]; the raw commands' with `calibration` off); no squared (Thrun) terms, so
///   the noise does not depend on the predict rate.
/// - **Landmarks** (eq. 3): the independent robots' range σ `a + b r + c r²` and bearing σ,
///   each the 68 % quantile of the residuals' magnitude (σ for a Gaussian, not inflated by the
///   tails), with each camera's range scale removed, since the filter learns it
///   ([`FilterConfig::range_scale_rate`]); the residuals' correlation between sightings of one
///   landmark, `ρ τ / (τ + Δt)`, as the sensor's correlation time and share.
/// - **Teammates' markers** (eq. 4): the same for sightings of teammates, the range scale kept,
///   for the dependent robots cannot learn it.
/// - **Outliers**: the tails are left to the robust kernel; the likelihood floor is the larger
///   of the two kinds' outlier mixtures (see `CameraModel::likelihood_floor`).
/// - **Teammates move** at up to the fastest commanded speed between their broadcasts.
/// - **A broadcast's σ floor** ([`FilterConfig::summary_sigma_floor_m`]) is what the
///   independent robots' odometry loses between landmark sightings: the error their particles'
///   spread does not show and a teammate must not trust away.
/// - **Recovery** injects only on a deep collapse (the short-term likelihood under a tenth of
///   the long-term): a behaviour, not a noise value; AMCL's milder trigger replaced good
///   particles of dependent robots after a few poor sightings.
pub fn filter_config(bounds: Bounds, calibration: CalibrationConfig) -> FilterConfig {
    filter_config_from(&MEASURED, bounds, calibration)
}

/// [`filter_config`] from any measurements.
pub fn filter_config_from(
    m: &Measured,
    bounds: Bounds,
    calibration: CalibrationConfig,
) -> FilterConfig {
    let (turn_walk, rot_walk, trans_walk) = if calibration.is_on() {
        (m.turn_walk, m.rot_walk, m.trans_walk)
    } else {
        m.raw_walk
    };
    let landmark = m.landmark.sensor(MAX_RANGE_M);
    let teammate = m.teammate.sensor(MAX_RANGE_M);
    FilterConfig {
        motion: MotionNoise {
            rot_rot: 0.0,
            rot_trans: 0.0,
            trans_trans: 0.0,
            trans_rot: 0.0,
            strafe_trans: 0.0,
            trans_walk,
            rot_walk,
            turn_walk,
        },
        landmark,
        single_colour: teammate,
        sequenced_colour: teammate,
        likelihood_floor: m
            .landmark
            .likelihood_floor(MAX_RANGE_M)
            .max(m.teammate.likelihood_floor(MAX_RANGE_M)),
        teammate_speed_m_s: m.top_speed_m_s,
        summary_sigma_floor_m: m.gap_drift_m,
        calibration,
        recovery_alpha_slow: 0.001,
        recovery_trigger: 0.9,
        bounds,
        ..FilterConfig::DEFAULT
    }
}
