//! The particle filter (eqs. 1 to 4 of the paper): static storage, f32, a seeded PRNG of its own.

use super::belief::{BeliefSummary, Covariance2, TeammateBelief};
use super::map::{Bounds, LandmarkMap};
use crate::fastmath;
use crate::geometry::{Pose, Vec2};
use crate::inplace::{init_array, init_fields};
use crate::rng::Rng;
use crate::sensors::{MarkerKind, OdometryDelta, Sighting, SightingTarget};
use crate::time::Instant;
use core::fmt;
use core::mem::MaybeUninit;
use protocol::RobotId;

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
    /// Bearing standard deviation, radians.
    pub bearing_sigma_rad: f32,
    /// Longest range at which this kind of sighting is trusted, metres; longer ones are
    /// rejected ([`UpdateError::OutOfRange`]).
    pub max_range_m: f32,
}

impl SensorNoise {
    fn is_valid(&self) -> bool {
        finite_nonneg(&[
            self.range_sigma_m,
            self.range_sigma_rel,
            self.bearing_sigma_rad,
        ]) && self.range_sigma_m > 0.0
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
    pub teammate_max_age_s: f32,
    /// The correlation time τ of a teammate's belief error, seconds; 0 (the default) turns the
    /// correction off.
    ///
    /// Eq. 4 treats every sighting as independent evidence, but a teammate's error is not
    /// independent from one sighting to the next: its belief is off by much the same offset for
    /// tens of seconds (on MRCLAM, the broadcasting robots' error autocorrelation is 0.74 to
    /// 0.81 at 10 s, 0.44 to 0.61 at 20 s). k sightings of one teammate within that time, each
    /// with its covariance Σ, would together be trusted as Σ/k when they are worth Σ. So the
    /// filter counts, per teammate, its recent sightings with the hyperbolic weight
    /// `τ / (τ + Δt)` of a sighting Δt seconds old, and multiplies the teammate's covariance
    /// (belief and drift; not the sensor's own noise, which is independent) by that count n,
    /// this sighting included: for sightings every δ ≪ τ, n tends to 1 + τ/δ, and the k sightings
    /// of τ seconds add up to about one Σ. Two robots that see each other can no longer talk
    /// each other into a shared, confident error (circular evidence), and a teammate's belief
    /// can no longer make this filter more confident than that teammate. Counts are kept for
    /// [`RECENT_TEAMMATES`] teammates; a sighting of another one takes the entry with the
    /// smallest count.
    pub teammate_error_time_s: f32,
    /// The σ, metres, that [`ParticleFilter::summary`] adds in quadrature to the particles'
    /// position covariance. A particle set's spread understates the filter's error (finitely
    /// many particles, and errors the models leave out, such as an odometry scale error or a
    /// camera's range bias): teammates that use the broadcast as a landmark (eq. 4) must not
    /// trust it more than the error it really has. The range-scale learning counts it too (see
    /// [`ParticleFilter::range_scale`]).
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
    /// (the MRCLAM robots: +3 % and +5 %), which no pose can explain and which biases the pose.
    /// See [`ParticleFilter::range_scale`].
    pub range_scale_rate: f32,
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
            bearing_sigma_rad: 0.05,
            max_range_m: 10.0,
        },
        single_colour: SensorNoise {
            range_sigma_m: 0.05,
            range_sigma_rel: 0.03,
            bearing_sigma_rad: 0.05,
            max_range_m: 3.0,
        },
        sequenced_colour: SensorNoise {
            range_sigma_m: 0.05,
            range_sigma_rel: 0.03,
            bearing_sigma_rad: 1.0,
            max_range_m: 10.0,
        },
        likelihood_floor: 0.01,
        resample_threshold: 0.5,
        recovery_alpha_slow: 0.001,
        recovery_alpha_fast: 0.1,
        recovery_trigger: 0.5,
        bounds: Bounds::new(-10.0, -10.0, 10.0, 10.0),
        teammate_speed_m_s: 0.5,
        teammate_max_age_s: 5.0,
        teammate_error_time_s: 0.0,
        summary_sigma_floor_m: 0.05,
        validity_sigma_m: 0.2,
        validity_horizon_s: 10.0,
        validity_likelihood_rate: 0.1,
        range_scale_rate: 0.0,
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
        Ok(())
    }
}

fn finite_nonneg(values: &[f32]) -> bool {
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
        })
    }
}

impl core::error::Error for ConfigError {}

/// Why an initialisation was refused (the filter is left as it was).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitError {
    /// The pose or a spread is not finite, a spread is negative, or either is beyond
    /// [`MAX_COORD_M`] / [`MAX_SPREAD`].
    Invalid,
}

impl fmt::Display for InitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("initial pose or spread is not finite, or a spread is negative")
    }
}

impl core::error::Error for InitError {}

/// Why an odometry step was refused (the filter is left as it was).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PredictError {
    /// A component is NaN or infinite.
    NonFinite,
    /// More than [`MAX_STEP_M`] or [`MAX_STEP_RAD`] in one step: a broken odometer.
    TooLarge,
}

impl fmt::Display for PredictError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            PredictError::NonFinite => "odometry is not finite",
            PredictError::TooLarge => "odometry step is implausibly large",
        })
    }
}

impl core::error::Error for PredictError {}

/// The longest translation one odometry step may report, metres.
pub const MAX_STEP_M: f32 = 10.0;
/// The largest rotation one odometry step may report, radians.
pub const MAX_STEP_RAD: f32 = 2.0 * core::f32::consts::PI;

/// Why a sighting was not used (the filter is left as it was).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UpdateError {
    /// Range or bearing not finite, or a negative range.
    InvalidSighting,
    /// The sighting's kind does not fit its target (a robot seen as a static landmark, or the
    /// reverse).
    WrongKind,
    /// No landmark with this id in the map.
    UnknownLandmark,
    /// No belief of this teammate is known.
    UnknownTeammate,
    /// Beyond the marker kind's trusted range.
    OutOfRange,
    /// The teammate's belief is older than [`FilterConfig::teammate_max_age_s`], or from the future.
    StaleBelief,
}

impl fmt::Display for UpdateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            UpdateError::InvalidSighting => "sighting range or bearing is not finite",
            UpdateError::WrongKind => "marker kind does not fit the sighting's target",
            UpdateError::UnknownLandmark => "no landmark with this id in the map",
            UpdateError::UnknownTeammate => "no belief of this teammate",
            UpdateError::OutOfRange => "sighting beyond the marker kind's trusted range",
            UpdateError::StaleBelief => "teammate belief too old",
        })
    }
}

impl core::error::Error for UpdateError {}

/// What one measurement update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateReport {
    /// The sighting's likelihood averaged over the prior particle weights, in
    /// [floor, 1]: about ½ for a well-localized filter and a correct sighting, near the floor
    /// when the sighting contradicts every particle.
    pub likelihood: f32,
    /// The effective sample size after the update, in [1, N].
    pub effective_sample_size: f32,
}

/// What [`ParticleFilter::resample_if_needed`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ResampleOutcome {
    /// Whether the particles were resampled.
    pub resampled: bool,
    /// How many of them were replaced by random ones (augmented-MCL recovery).
    pub injected: usize,
}

/// The filter's belief, summarized: weighted mean and spread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Mean position and circular-mean heading.
    pub pose: Pose,
    /// Position covariance, m².
    pub covariance: Covariance2,
    /// Mean resultant length of the headings, in [0, 1]: 1 when all agree.
    pub heading_concentration: f32,
}

/// The likelihood of a squared Mahalanobis distance d²: a Student-t kernel with ν = 3,
/// `(1 + d²/(2ν))^(-ν)`, floored. Near the mode it is the Gaussian `exp(-d²/2)` (the
/// kernel tends to it as ν grows; at d = 1 the two differ by 3 %); beyond 3σ its tail is
/// polynomial, so a belief that is wrong by several σ still feels a pull toward the sighting
/// where a Gaussian would flatten every particle to the floor alike; the floor caps what a
/// misread can cost. One division and two multiplies: no exponential per particle.
/// A NaN or negative d² gets the floor.
#[inline]
fn robust_likelihood(d2: f32, floor: f32) -> f32 {
    if d2 >= 0.0 {
        let x = 1.0 / (1.0 + d2 * (1.0 / 6.0));
        fastmath::max(x * x * x, floor)
    } else {
        floor
    }
}

/// One hypothesis: a pose, its heading's sine and cosine (so that no update needs a trig call),
/// and its weight. Weights sum to 1 after every update.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Particle {
    x: f32,
    y: f32,
    theta: f32,
    sin: f32,
    cos: f32,
    weight: f32,
}

impl Particle {
    const ORIGIN: Self = Self {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
        sin: 0.0,
        cos: 1.0,
        weight: 0.0,
    };

    fn at(x: f32, y: f32, theta: f32, weight: f32) -> Self {
        let theta = fastmath::wrap(theta);
        let (sin, cos) = fastmath::sin_cos(theta);
        Self {
            x,
            y,
            theta,
            sin,
            cos,
            weight,
        }
    }
}

/// Fewest particles: below this a 15 m × 8 m room cannot be covered for recovery.
pub const MIN_PARTICLES: usize = 64;
/// Most particles: RAM (24 bytes a particle plus 2 of scratch) and the control-step budget.
pub const MAX_PARTICLES: usize = 512;

/// A particle filter of `N` particles (64 to 512, checked at compile time) for one robot's
/// planar pose: Section 2.2 of the paper.
///
/// - Belief (eq. 1): `N` weighted particles, initialised at a known pose with a spread
///   ([`Self::init_pose`]) or uniformly in the bounds ([`Self::init_uniform`]).
/// - Motion update (eq. 2): [`Self::predict`] samples each particle through the odometry
///   noise model ([`MotionNoise`]).
/// - Measurement update (eq. 3): [`Self::update_landmark`] for static landmarks (range and
///   bearing, or range only).
/// - Teammates as moving landmarks (eq. 4): [`Self::update_teammate`] with the teammate's
///   broadcast belief. Integrating eq. 4 over the teammate's position r with a Gaussian
///   Bel⁽ʲ⁾(r) and a linearized measurement gives a Gaussian likelihood whose covariance is the
///   sensor's plus the teammate's position covariance projected through the measurement
///   Jacobian: an uncertain teammate flattens the weights instead of pulling hard.
/// - Low-variance (systematic) resampling when the effective sample size falls below
///   [`FilterConfig::resample_threshold`]·N, and augmented-MCL recovery
///   ([`Self::resample_if_needed`]).
/// - Landmark-recognition validity q(t) of Definition 1: [`Self::validity`].
///
/// Weights stay in linear f32, renormalized to sum 1 after every update. Each likelihood is at
/// least the floor, so the sum after an update is at least floor > 0: no underflow to 0/0, and
/// no NaN (non-finite inputs are refused at entry, and the fast exponential maps NaN to 0).
#[derive(Debug, Clone)]
pub struct ParticleFilter<const N: usize> {
    particles: [Particle; N],
    counts: [u16; N],
    rng: Rng,
    config: FilterConfig,
    w_slow: f32,
    w_fast: f32,
    likelihood_ema: f32,
    last_sighting: Option<Instant>,
    /// The last sighting's geometry, until the robot moves: recovery draws particles from it.
    last_geometry: Option<SightingGeometry>,
    ess: f32,
    /// The camera's range scale as estimated so far (see [`Self::range_scale`]).
    range_scale: f32,
    /// Recent sightings of teammates, counted (see [`FilterConfig::teammate_error_time_s`]),
    /// as of `recent_at_ms` (milliseconds of the filter's clock, wrapping).
    recent: [TeammateUse; RECENT_TEAMMATES],
    recent_at_ms: u32,
}

/// How many teammates' recent sightings the filter counts for
/// [`FilterConfig::teammate_error_time_s`] (4 bytes each, and 4 for the time of the count).
pub const RECENT_TEAMMATES: usize = 3;

/// A teammate's recent sightings: their weighted count, in 1/64ths (up to 1024: a teammate
/// sighted 10 times a second with τ = 100 s). The decay rounds to the nearest 1/64th, so while
/// other teammates are sighted every δ seconds, a count stops decaying once it is below about
/// τ / (128 δ): a teammate seen again after a long absence counts 1.3 rather than 1 at 4
/// sightings a second with τ = 10 s, widening its first sighting by that much.
#[derive(Debug, Clone, Copy, PartialEq)]
struct TeammateUse {
    /// The teammate's id; `u8::MAX` for an empty entry.
    id: u8,
    count: u16,
}

impl TeammateUse {
    const EMPTY: Self = Self {
        id: u8::MAX,
        count: 0,
    };
    const UNIT: f32 = 64.0;
}

/// Whether a sighting's target is where the map says (a static landmark: the range scale can be
/// learned from it) or itself uncertain (a teammate).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    Known,
    Uncertain,
}

/// Where a sighting puts the robot, kept to draw recovery particles from it (sensor resetting).
#[derive(Debug, Clone, Copy, PartialEq)]
struct SightingGeometry {
    target: Vec2,
    /// σ of the target's position, isotropic bound (largest eigenvalue).
    target_sigma: f32,
    range: f32,
    range_sigma: f32,
    /// Bearing and its σ, for range-and-bearing sightings.
    bearing: Option<(f32, f32)>,
}

/// The likelihood a localized filter expects of a sighting (see [`UpdateReport::likelihood`]):
/// the recovery averages start here, so a filter that starts lost (uniform) or wrongly sure
/// injects at once.
const EXPECTED_LIKELIHOOD: f32 = 0.5;

/// Largest |x|, |y| an initial pose or a teammate's position may have, metres (the wire's
/// coordinates stop at ±1048.575 m): keeps every sum in the filter far from f32 overflow.
pub const MAX_COORD_M: f32 = 10_000.0;
/// Largest initial spread, metres or radians.
pub const MAX_SPREAD: f32 = 1_000.0;

impl<const N: usize> ParticleFilter<N> {
    const SIZE_OK: () = assert!(
        N >= MIN_PARTICLES && N <= MAX_PARTICLES,
        "a ParticleFilter has 64 to 512 particles"
    );

    /// A filter with [`FilterConfig::DEFAULT`], every particle at the origin, heading +x, with
    /// equal weights: call [`Self::init_pose`] or [`Self::init_uniform`] before use. `const`, so
    /// a filter can live in a `static`.
    pub const fn new(seed: u64) -> Self {
        let () = Self::SIZE_OK;
        let mut particles = [Particle::ORIGIN; N];
        let mut i = 0;
        while i < N {
            particles[i].weight = 1.0 / N as f32;
            i += 1;
        }
        Self {
            particles,
            counts: [0; N],
            rng: Rng::new(seed),
            config: FilterConfig::DEFAULT,
            w_slow: EXPECTED_LIKELIHOOD,
            w_fast: EXPECTED_LIKELIHOOD,
            likelihood_ema: 0.0,
            last_sighting: None,
            last_geometry: None,
            ess: N as f32,
            range_scale: 1.0,
            recent: [TeammateUse::EMPTY; RECENT_TEAMMATES],
            recent_at_ms: 0,
        }
    }

    /// A filter with `config`, seeded with `seed`, particles as in [`Self::new`].
    ///
    /// # Errors
    /// [`ConfigError`] if the configuration is out of range.
    pub fn new_checked(config: FilterConfig, seed: u64) -> Result<Self, ConfigError> {
        crate::inplace::build(|slot| Self::init_in(slot, config, seed))
    }

    /// [`Self::new_checked`] built in `slot` (no copy of the filter on the stack: see
    /// `crate::inplace`); returns the filter in the slot.
    ///
    /// # Errors
    /// [`ConfigError`] if the configuration is out of range; the slot is left uninitialised.
    pub fn init_in(
        slot: &mut MaybeUninit<Self>,
        config: FilterConfig,
        seed: u64,
    ) -> Result<&mut Self, ConfigError> {
        let () = Self::SIZE_OK;
        config.validate()?;
        // The state of `new`, field by field.
        Ok(init_fields!(slot; Self {
            particles => |place| init_array(place, |_| Particle {
                weight: 1.0 / N as f32,
                ..Particle::ORIGIN
            });
            counts => |place| init_array(place, |_| 0);
            rng = Rng::new(seed);
            config = config;
            w_slow = EXPECTED_LIKELIHOOD;
            w_fast = EXPECTED_LIKELIHOOD;
            likelihood_ema = 0.0;
            last_sighting = None;
            last_geometry = None;
            ess = N as f32;
            range_scale = 1.0;
            recent = [TeammateUse::EMPTY; RECENT_TEAMMATES];
            recent_at_ms = 0;
        }))
    }

    /// The configuration.
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// Known start (eq. 1 with a Gaussian): particles drawn around `pose` with standard
    /// deviations `sigma_xy_m` on each axis and `sigma_theta_rad` on the heading.
    ///
    /// # Errors
    /// [`InitError::Invalid`] for a non-finite pose or a negative or non-finite spread.
    pub fn init_pose(
        &mut self,
        pose: Pose,
        sigma_xy_m: f32,
        sigma_theta_rad: f32,
    ) -> Result<(), InitError> {
        if !(pose.is_finite()
            && pose.x.abs() <= MAX_COORD_M
            && pose.y.abs() <= MAX_COORD_M
            && finite_nonneg(&[sigma_xy_m, sigma_theta_rad])
            && sigma_xy_m <= MAX_SPREAD
            && sigma_theta_rad <= MAX_SPREAD)
        {
            return Err(InitError::Invalid);
        }
        let w = 1.0 / N as f32;
        for p in self.particles.iter_mut() {
            let x = pose.x + sigma_xy_m * self.rng.normal();
            let y = pose.y + sigma_xy_m * self.rng.normal();
            let theta = pose.theta + sigma_theta_rad * self.rng.normal();
            *p = Particle::at(x, y, theta, w);
        }
        self.reset_statistics();
        Ok(())
    }

    /// Unknown start (global localization): particles uniform in the bounds, headings uniform.
    pub fn init_uniform(&mut self) {
        let w = 1.0 / N as f32;
        for i in 0..N {
            self.particles[i] = self.random_particle(w);
        }
        self.reset_statistics();
    }

    fn reset_statistics(&mut self) {
        self.w_slow = EXPECTED_LIKELIHOOD;
        self.w_fast = EXPECTED_LIKELIHOOD;
        self.likelihood_ema = 0.0;
        self.last_sighting = None;
        self.last_geometry = None;
        self.ess = N as f32;
        self.recent = [TeammateUse::EMPTY; RECENT_TEAMMATES];
        self.recent_at_ms = 0;
    }

    /// A recovery particle: from the last sighting if there is one since the robot last moved
    /// (sensor resetting, Lenser and Veloso's fix for the few-particle filters of legged
    /// robots), else uniform in the bounds. From a range-and-bearing sighting: a world
    /// direction φ of the line of sight uniform in [-π, π), the position `target - r·u(φ)` and
    /// the heading `φ - bearing`, each with its noise; from a range-only one, the position on
    /// the ring and a uniform heading. A draw that falls outside the bounds is replaced by a
    /// uniform one.
    fn recovery_particle(&mut self, weight: f32) -> Particle {
        let Some(g) = self.last_geometry else {
            return self.random_particle(weight);
        };
        let phi = self
            .rng
            .uniform_in(-core::f32::consts::PI, core::f32::consts::PI);
        let (s, c) = fastmath::sin_cos(phi);
        let r = g.range + g.range_sigma * fastmath::normal(&mut self.rng);
        let x = g.target.x - r * c + g.target_sigma * fastmath::normal(&mut self.rng);
        let y = g.target.y - r * s + g.target_sigma * fastmath::normal(&mut self.rng);
        if !self.config.bounds.contains(Vec2::new(x, y)) {
            return self.random_particle(weight);
        }
        let theta = match g.bearing {
            Some((b, sb)) => phi - b + sb * fastmath::normal(&mut self.rng),
            None => self
                .rng
                .uniform_in(-core::f32::consts::PI, core::f32::consts::PI),
        };
        Particle::at(x, y, theta, weight)
    }

    fn random_particle(&mut self, weight: f32) -> Particle {
        let b = self.config.bounds;
        let x = self.rng.uniform_in(b.min_x, b.max_x);
        let y = self.rng.uniform_in(b.min_y, b.max_y);
        let theta = self
            .rng
            .uniform_in(-core::f32::consts::PI, core::f32::consts::PI);
        Particle::at(x, y, theta, weight)
    }

    /// Motion update (eq. 2): moves every particle by `odometry`, given in the robot's frame at
    /// the previous reading, with noise drawn from [`FilterConfig::motion`].
    ///
    /// Cost per particle: three draws of one PRNG word each, a body-to-world rotation and a
    /// polynomial sine/cosine of the new heading (no libm call). Zero motion adds no noise and
    /// leaves the particles untouched.
    ///
    /// # Errors
    /// [`PredictError`] for non-finite or implausibly large steps.
    pub fn predict(&mut self, odometry: &OdometryDelta) -> Result<(), PredictError> {
        if !odometry.is_finite() {
            return Err(PredictError::NonFinite);
        }
        let (dx, dy, dtheta) = (odometry.dx, odometry.dy, odometry.dtheta);
        let t2 = dx * dx + dy * dy;
        if t2 > MAX_STEP_M * MAX_STEP_M || dtheta.abs() > MAX_STEP_RAD {
            return Err(PredictError::TooLarge);
        }
        if t2 == 0.0 && dtheta == 0.0 {
            return Ok(());
        }
        self.last_geometry = None;
        let t = fastmath::sqrt(t2);
        let r2 = dtheta * dtheta;
        let m = &self.config.motion;
        let sigma_rot = fastmath::sqrt(
            m.rot_rot * r2 + m.rot_trans * t2 + m.rot_walk * t + m.turn_walk * dtheta.abs(),
        );
        let sigma_along = fastmath::sqrt(m.trans_trans * t2 + m.trans_rot * r2 + m.trans_walk * t);
        let sigma_across =
            fastmath::sqrt(m.strafe_trans * t2 + m.trans_rot * r2 + m.trans_walk * t);
        // Unit vector of the step in the body frame; +x when turning in place.
        let (ux, uy) = if t > 1e-9 {
            (dx / t, dy / t)
        } else {
            (1.0, 0.0)
        };
        // The along/across noise, expressed in the body frame.
        let (ax, ay) = (ux * sigma_along, uy * sigma_along);
        let (cx, cy) = (-uy * sigma_across, ux * sigma_across);
        // The generator in a local, so that its state stays in registers through the loop.
        let mut rng = self.rng.clone();
        for p in self.particles.iter_mut() {
            let n_along = fastmath::normal(&mut rng);
            let n_across = fastmath::normal(&mut rng);
            let n_rot = fastmath::normal(&mut rng);
            let bx = dx + ax * n_along + cx * n_across;
            let by = dy + ay * n_along + cy * n_across;
            p.x += p.cos * bx - p.sin * by;
            p.y += p.sin * bx + p.cos * by;
            p.theta = fastmath::wrap(p.theta + dtheta + sigma_rot * n_rot);
            let (s, c) = fastmath::sin_cos_inline(p.theta);
            p.sin = s;
            p.cos = c;
        }
        self.rng = rng;
        Ok(())
    }

    /// Measurement update (eq. 3) with a static landmark of `map`: range and bearing, or range
    /// only when the sighting has no bearing.
    ///
    /// # Errors
    /// [`UpdateError`]: an invalid sighting, a kind other than [`MarkerKind::Landmark`], an id
    /// not in the map, or a range beyond [`FilterConfig::landmark`]'s maximum.
    pub fn update_landmark(
        &mut self,
        sighting: &Sighting,
        map: &LandmarkMap,
        now: Instant,
    ) -> Result<UpdateReport, UpdateError> {
        if !sighting.is_valid() {
            return Err(UpdateError::InvalidSighting);
        }
        let (SightingTarget::Landmark(id), MarkerKind::Landmark) = (sighting.target, sighting.kind)
        else {
            return Err(UpdateError::WrongKind);
        };
        let landmark = map.get(id).ok_or(UpdateError::UnknownLandmark)?;
        let noise = self.config.landmark;
        let cov = Covariance2::isotropic(landmark.sigma_m * landmark.sigma_m);
        self.update_point(
            sighting,
            landmark.position,
            cov,
            &noise,
            sighting.bearing_rad,
            Target::Known,
            now,
        )
    }

    /// Measurement update with a teammate's marker (eq. 4): the teammate is a landmark at its
    /// broadcast position whose covariance, widened by how far it may have moved since
    /// ([`FilterConfig::teammate_speed_m_s`] times the belief's age) and, with
    /// [`FilterConfig::teammate_error_time_s`], multiplied by the count of this teammate's
    /// recent sightings, widens the likelihood.
    /// Single-colour markers give range and bearing; sequenced-colour markers range only.
    ///
    /// Range only: one sighting constrains the robot to a ring around the teammate; a second
    /// ring, from another teammate's marker in the same step or a little later, intersects it,
    /// and the particles keep the first ring meanwhile (resampling waits for the effective
    /// sample size to fall), so the two together fix a position.
    ///
    /// # Errors
    /// [`UpdateError`]: an invalid sighting, a [`MarkerKind::Landmark`] kind or landmark target,
    /// a range beyond the marker kind's maximum, or a stale belief.
    pub fn update_teammate(
        &mut self,
        sighting: &Sighting,
        belief: &TeammateBelief,
        now: Instant,
    ) -> Result<UpdateReport, UpdateError> {
        if !sighting.is_valid() {
            return Err(UpdateError::InvalidSighting);
        }
        if !matches!(sighting.target, SightingTarget::Robot(_)) {
            return Err(UpdateError::WrongKind);
        }
        let (noise, bearing) = match sighting.kind {
            MarkerKind::Landmark => return Err(UpdateError::WrongKind),
            MarkerKind::SingleColour => (self.config.single_colour, sighting.bearing_rad),
            MarkerKind::SequencedColour => (self.config.sequenced_colour, None),
        };
        if now < belief.received_at {
            return Err(UpdateError::StaleBelief);
        }
        let age = (now - belief.received_at).secs_f32();
        if age > self.config.teammate_max_age_s {
            return Err(UpdateError::StaleBelief);
        }
        if !(belief.position.x.abs() <= MAX_COORD_M
            && belief.position.y.abs() <= MAX_COORD_M
            && belief.covariance.is_valid())
        {
            return Err(UpdateError::InvalidSighting);
        }
        let drift = self.config.teammate_speed_m_s * age;
        let mut cov = belief.covariance;
        cov.xx += drift * drift;
        cov.yy += drift * drift;
        let tau = self.config.teammate_error_time_s;
        if tau > 0.0
            && let SightingTarget::Robot(id) = sighting.target
        {
            let n = self.count_teammate_use(id.0, now, tau);
            cov.xx *= n;
            cov.xy *= n;
            cov.yy *= n;
        }
        self.update_point(
            sighting,
            belief.position,
            cov,
            &noise,
            bearing,
            Target::Uncertain,
            now,
        )
    }

    /// Counts a sighting of teammate `id` at `now` and returns the weighted count of its recent
    /// sightings, this one included (at least 1): see [`FilterConfig::teammate_error_time_s`].
    /// Every count decays by `τ / (τ + Δt)` over the Δt since the last teammate sighting; a
    /// teammate without an entry takes an empty one, else the one with the smallest count.
    fn count_teammate_use(&mut self, id: u8, now: Instant, tau: f32) -> f32 {
        // Milliseconds, wrapping: the difference is right for sightings within 24 days.
        let now_ms = (now.micros() / 1000) as u32;
        let elapsed_ms = now_ms.wrapping_sub(self.recent_at_ms) as i32;
        if elapsed_ms > 0 {
            let decay = tau / (tau + elapsed_ms as f32 * 1e-3);
            for u in self.recent.iter_mut() {
                u.count = (f32::from(u.count) * decay + 0.5) as u16;
            }
        }
        self.recent_at_ms = now_ms;
        let slot = self
            .recent
            .iter()
            .position(|u| u.id == id)
            .or_else(|| self.recent.iter().position(|u| u.id == u8::MAX))
            .unwrap_or_else(|| {
                let mut smallest = 0;
                for (k, u) in self.recent.iter().enumerate() {
                    if u.count < self.recent[smallest].count {
                        smallest = k;
                    }
                }
                smallest
            });
        let Some(entry) = self.recent.get_mut(slot) else {
            return 1.0;
        };
        let prior = if entry.id == id {
            f32::from(entry.count) / TeammateUse::UNIT
        } else {
            0.0
        };
        let count = prior + 1.0;
        *entry = TeammateUse {
            id,
            count: (count * TeammateUse::UNIT).min(f32::from(u16::MAX)) as u16,
        };
        count
    }

    /// Dispatches a sighting: static landmarks to [`Self::update_landmark`], teammates'
    /// markers to [`Self::update_teammate`] with the belief `teammate` gives for their id.
    ///
    /// # Errors
    /// As those two, and [`UpdateError::UnknownTeammate`] when `teammate` has no belief.
    pub fn update(
        &mut self,
        sighting: &Sighting,
        map: &LandmarkMap,
        teammate: impl FnOnce(RobotId) -> Option<TeammateBelief>,
        now: Instant,
    ) -> Result<UpdateReport, UpdateError> {
        match sighting.target {
            SightingTarget::Landmark(_) => self.update_landmark(sighting, map, now),
            SightingTarget::Robot(id) => {
                let belief = teammate(id).ok_or(UpdateError::UnknownTeammate)?;
                self.update_teammate(sighting, &belief, now)
            }
        }
    }

    /// The update against a point landmark at `target` with position covariance `cov`.
    #[allow(clippy::too_many_arguments)]
    fn update_point(
        &mut self,
        sighting: &Sighting,
        target: Vec2,
        cov: Covariance2,
        noise: &SensorNoise,
        bearing: Option<f32>,
        kind: Target,
        now: Instant,
    ) -> Result<UpdateReport, UpdateError> {
        // Every sighting comes through the one camera: its range scale applies to all. The
        // scale learns from this sighting first, if it may, and the update uses what it learned.
        if sighting.range_m / self.range_scale > noise.max_range_m {
            return Err(UpdateError::OutOfRange);
        }
        if kind == Target::Known {
            self.learn_range_scale(sighting.range_m, target);
        }
        let range = sighting.range_m / self.range_scale;
        let sigma_r = noise.range_sigma_m + noise.range_sigma_rel * range;
        let var_r = sigma_r * sigma_r;
        let (tx, ty) = (target.x, target.y);
        let report = match bearing {
            Some(b) => {
                // In the sighting's frame (along the line of sight, and across it), the sensor
                // covariance is diag(σr², (r σb)²); the landmark's covariance rotates into that
                // frame through the measurement Jacobian. The rotation is taken at the mean
                // heading, once per sighting (exact when the landmark covariance is isotropic,
                // as for static landmarks and age-dominated teammate beliefs).
                let (sb, cb) = fastmath::sin_cos(b);
                let (ms, mc) = self.mean_heading_sin_cos();
                let (ux, uy) = (cb * mc - sb * ms, sb * mc + cb * ms);
                let along = cov.xx * ux * ux + 2.0 * cov.xy * ux * uy + cov.yy * uy * uy;
                let across = cov.xx * uy * uy - 2.0 * cov.xy * ux * uy + cov.yy * ux * ux;
                let cross = (cov.yy - cov.xx) * ux * uy + cov.xy * (ux * ux - uy * uy);
                let sigma_b = range * noise.bearing_sigma_rad;
                let s11 = var_r + along;
                let s22 = sigma_b * sigma_b + across;
                let s12 = cross;
                let det = fastmath::max(s11 * s22 - s12 * s12, 1e-12);
                let (i11, i12, i22) = (s22 / det, -s12 / det, s11 / det);
                self.reweigh(|p| {
                    // The sighting's direction in the world, from this particle's heading.
                    let vx = cb * p.cos - sb * p.sin;
                    let vy = sb * p.cos + cb * p.sin;
                    // Where the landmark is, less where this particle sees it.
                    let ex = tx - p.x - range * vx;
                    let ey = ty - p.y - range * vy;
                    let a = ex * vx + ey * vy;
                    let c = ey * vx - ex * vy;
                    i11 * a * a + 2.0 * i12 * a * c + i22 * c * c
                })
            }
            None => {
                // Range only: innovation r - |target - p|, variance σr² + uᵀ Σ u with u the
                // particle's line of sight (per particle: on a ring every direction occurs).
                self.reweigh(|p| {
                    let ex = tx - p.x;
                    let ey = ty - p.y;
                    let d2 = fastmath::max(ex * ex + ey * ey, 1e-6);
                    let innovation = range - fastmath::sqrt(d2);
                    let q = cov.xx * ex * ex + 2.0 * cov.xy * ex * ey + cov.yy * ey * ey;
                    innovation * innovation * d2 / (var_r * d2 + q)
                })
            }
        };
        self.last_sighting = Some(now);
        self.last_geometry = Some(SightingGeometry {
            target,
            target_sigma: fastmath::sqrt(fastmath::max(cov.max_eigenvalue(), 0.0)),
            range,
            range_sigma: sigma_r,
            bearing: bearing.map(|b| (b, noise.bearing_sigma_rad)),
        });
        Ok(report)
    }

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
    pub fn range_scale(&self) -> f32 {
        self.range_scale
    }

    fn learn_range_scale(&mut self, measured: f32, landmark: Vec2) {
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

    /// Multiplies every weight by the robust likelihood of its squared Mahalanobis distance
    /// (see [`FilterConfig::likelihood_floor`]) and renormalizes; updates the recovery and
    /// validity averages.
    fn reweigh(&mut self, mahalanobis2: impl Fn(&Particle) -> f32) -> UpdateReport {
        let floor = self.config.likelihood_floor;
        let mut sum = 0.0f32;
        for p in self.particles.iter_mut() {
            let l = robust_likelihood(mahalanobis2(p), floor);
            p.weight *= l;
            sum += p.weight;
        }
        // Weights summed to 1 before, so the sum is the weighted mean likelihood.
        let likelihood = sum;
        self.normalize(sum);
        let c = &self.config;
        if c.recovery_alpha_slow > 0.0 {
            self.w_slow += c.recovery_alpha_slow * (likelihood - self.w_slow);
            self.w_fast += c.recovery_alpha_fast * (likelihood - self.w_fast);
        }
        self.likelihood_ema += c.validity_likelihood_rate * (likelihood - self.likelihood_ema);
        UpdateReport {
            likelihood,
            effective_sample_size: self.ess,
        }
    }

    /// Scales weights to sum 1 and recomputes the effective sample size. A sum that is not
    /// positive and finite (impossible with validated inputs) resets the weights to uniform.
    fn normalize(&mut self, sum: f32) {
        if !(sum > 1e-30 && sum.is_finite()) {
            let w = 1.0 / N as f32;
            for p in self.particles.iter_mut() {
                p.weight = w;
            }
            self.ess = N as f32;
            return;
        }
        let inv = 1.0 / sum;
        let mut sq = 0.0f32;
        for p in self.particles.iter_mut() {
            p.weight *= inv;
            sq += p.weight * p.weight;
        }
        self.ess = if sq > 0.0 {
            (1.0 / sq).clamp(1.0, N as f32)
        } else {
            N as f32
        };
    }

    fn mean_heading_sin_cos(&self) -> (f32, f32) {
        let (mut s, mut c) = (0.0f32, 0.0f32);
        for p in &self.particles {
            s += p.weight * p.sin;
            c += p.weight * p.cos;
        }
        let norm2 = s * s + c * c;
        if norm2 > 1e-12 {
            let inv = 1.0 / fastmath::sqrt(norm2);
            (s * inv, c * inv)
        } else {
            (0.0, 1.0)
        }
    }

    /// The effective sample size 1/Σw², in [1, N]: N for equal weights.
    pub fn effective_sample_size(&self) -> f32 {
        self.ess
    }

    /// Whether recent sightings agree with the belief: ℓ, the running mean of their
    /// likelihoods (the consistency factor of [`ParticleFilter::validity`]), in [0, 1]; about ½
    /// for a localized filter, near the likelihood floor for a kidnapped one, 0 before any
    /// sighting.
    pub fn sighting_consistency(&self) -> f32 {
        self.likelihood_ema.clamp(0.0, 1.0)
    }

    /// The fraction of particles augmented MCL would replace now: `max(0, 1 - w_fast/w_slow)`.
    pub fn recovery_fraction(&self) -> f32 {
        if self.config.recovery_alpha_slow > 0.0 && self.w_slow > 0.0 {
            (1.0 - self.w_fast / self.w_slow).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// Resamples if the effective sample size is below the threshold, or if recovery wants to
    /// inject more than [`FilterConfig::recovery_trigger`] of the particles.
    ///
    /// Low-variance (systematic) resampling, in place: one random offset, N evenly spaced
    /// pointers into the cumulative weights, so a particle of weight w gets ⌊Nw⌋ or ⌈Nw⌉
    /// copies. Then, if the recovery fraction exceeds [`FilterConfig::recovery_trigger`],
    /// augmented MCL replaces `round(N · recovery_fraction)` random particles by
    /// particles drawn from the last sighting where there is one (see below), else uniformly in
    /// the bounds, and restarts the short-term average from the long-term one, so that the
    /// filter does not keep injecting while it reconverges. (AMCL resets both averages to 0,
    /// after which it cannot detect a collapse until the slow one has grown back; restarting
    /// only the fast one lets a filter that is still lost try again some 1/α_fast updates
    /// later. Both averages start at ½, what a localized filter expects, so a filter that starts
    /// lost or wrongly sure injects at once.)
    ///
    /// Recovery particles from a sighting: a range-and-bearing sighting of a known point puts
    /// the robot on a circle around it with its heading tied to the direction (a 1-D family),
    /// a range-only one on a ring; drawing there rather than in the whole 3-D pose space is
    /// what lets 64 to 512 particles find a kidnapped robot (sensor resetting localization,
    /// Lenser and Veloso 2000, made for the AIBO's few-particle filter).
    pub fn resample_if_needed(&mut self) -> ResampleOutcome {
        let inject = self.recovery_fraction();
        let low_ess = self.ess < self.config.resample_threshold * N as f32;
        if !(low_ess || inject > self.config.recovery_trigger) {
            return ResampleOutcome::default();
        }
        self.resample_systematic();
        let w = 1.0 / N as f32;
        // Only a collapse injects: AMCL injects a fraction p at every resampling, but with a
        // few hundred particles the small p of ordinary likelihood noise replaces good
        // particles by hypotheses the prior had rightly excluded (a ring's mirror point).
        let count = if inject > self.config.recovery_trigger {
            ((inject * N as f32 + self.rng.uniform()) as usize).min(N)
        } else {
            0
        };
        for _ in 0..count {
            let i = self.rng.below(N as u32) as usize;
            let particle = self.recovery_particle(w);
            if let Some(slot) = self.particles.get_mut(i) {
                *slot = particle;
            }
        }
        if count > 0 {
            // Start the short-term average afresh from the long-term one: no further injection
            // until the likelihood collapses again, but if the filter is still lost it will,
            // about 1/recovery_alpha_fast updates later.
            self.w_fast = self.w_slow;
        }
        self.ess = N as f32;
        ResampleOutcome {
            resampled: true,
            injected: count,
        }
    }

    /// Systematic resampling in place: count each particle's copies, then copy the particles
    /// with more than one into the slots of those with none. O(N), 2N bytes of scratch.
    fn resample_systematic(&mut self) {
        let step = 1.0 / N as f32;
        let mut pointer = self.rng.uniform() * step;
        let mut cumulative = self.particles[0].weight;
        let mut i = 0usize;
        self.counts = [0; N];
        for _ in 0..N {
            while pointer > cumulative && i + 1 < N {
                i += 1;
                cumulative += self.particles[i].weight;
            }
            self.counts[i] = self.counts[i].saturating_add(1);
            pointer += step;
        }
        let mut hole = 0usize;
        for src in 0..N {
            let copies = self.counts[src];
            for _ in 1..copies {
                while hole < N && self.counts[hole] != 0 {
                    hole += 1;
                }
                if hole >= N {
                    break;
                }
                self.particles[hole] = self.particles[src];
                self.counts[hole] = 1; // filled
                hole += 1;
            }
        }
        let w = 1.0 / N as f32;
        for p in self.particles.iter_mut() {
            p.weight = w;
        }
    }

    /// The circular mean of the particles' headings: the heading of [`Self::estimate`], in one
    /// pass over the particles instead of two.
    pub fn mean_heading(&self) -> f32 {
        let (mut s, mut c) = (0.0f32, 0.0f32);
        for p in &self.particles {
            s += p.weight * p.sin;
            c += p.weight * p.cos;
        }
        fastmath::atan2(s, c)
    }

    /// The weighted mean pose (circular mean of the headings) and the position covariance.
    pub fn estimate(&self) -> Estimate {
        let (mut mx, mut my, mut s, mut c) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for p in &self.particles {
            mx += p.weight * p.x;
            my += p.weight * p.y;
            s += p.weight * p.sin;
            c += p.weight * p.cos;
        }
        let (mut xx, mut xy, mut yy) = (0.0f32, 0.0f32, 0.0f32);
        for p in &self.particles {
            let (ex, ey) = (p.x - mx, p.y - my);
            xx += p.weight * ex * ex;
            xy += p.weight * ex * ey;
            yy += p.weight * ey * ey;
        }
        let concentration = fastmath::min(fastmath::sqrt(s * s + c * c), 1.0);
        Estimate {
            pose: Pose::new(mx, my, fastmath::atan2(s, c)),
            covariance: Covariance2 {
                xx: fastmath::max(xx, 0.0),
                xy,
                yy: fastmath::max(yy, 0.0),
            },
            heading_concentration: concentration,
        }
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
    pub fn summary(&self, now: Instant) -> BeliefSummary {
        let estimate = self.estimate();
        let q = self.validity_with(&estimate, now);
        let floor = self.config.summary_sigma_floor_m;
        let mut covariance = estimate.covariance;
        covariance.xx += floor * floor;
        covariance.yy += floor * floor;
        BeliefSummary::new(estimate.pose, covariance, q)
    }

    /// When the last sighting was used, if any.
    pub fn last_sighting(&self) -> Option<Instant> {
        self.last_sighting
    }

    /// Each particle's (pose, weight), for tests and plots.
    pub fn particles(&self) -> impl Iterator<Item = (Pose, f32)> + '_ {
        self.particles
            .iter()
            .map(|p| (Pose::new(p.x, p.y, p.theta), p.weight))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Systematic resampling gives a particle of weight w either ⌊Nw⌋ or ⌈Nw⌉ copies (one
        /// more or fewer at float rounding), and keeps N particles of equal weight.
        #[test]
        fn systematic_resampling_copies_by_weight(
            raw in proptest::collection::vec(0.0f32..1.0, 64), seed in 0u64..1000,
        ) {
            let mut f = ParticleFilter::<64>::new(seed);
            let total: f32 = raw.iter().sum::<f32>() + 1e-3;
            for (i, p) in f.particles.iter_mut().enumerate() {
                p.x = i as f32;
                p.weight = (raw[i] + 1e-3 / 64.0) / total;
            }
            let weights: Vec<f32> = f.particles.iter().map(|p| p.weight).collect();
            f.resample_systematic();
            let mut copies = [0usize; 64];
            for p in &f.particles {
                copies[p.x as usize] += 1;
                prop_assert!((p.weight - 1.0 / 64.0).abs() < 1e-9);
            }
            prop_assert_eq!(copies.iter().sum::<usize>(), 64);
            for (i, w) in weights.iter().enumerate() {
                let expected = w * 64.0;
                let c = copies[i] as f32;
                prop_assert!(c >= expected.floor() - 1.0 && c <= expected.ceil() + 1.0,
                    "particle {i}: weight {w}, {c} copies");
            }
        }
    }

    #[test]
    fn ram_is_26_bytes_a_particle_plus_a_fixed_part() {
        assert_eq!(size_of::<Particle>(), 24);
        let fixed = size_of::<ParticleFilter<64>>() - 64 * 26;
        assert_eq!(size_of::<ParticleFilter<512>>(), 512 * 26 + fixed);
        assert!(fixed < 256, "{fixed}");
    }

    /// With a teammate error time, k sightings of one teammate in quick succession are together
    /// worth about one of its beliefs: the count grows by one a sighting, decays with time, and
    /// each teammate has its own.
    #[test]
    fn recent_teammate_sightings_are_counted_per_teammate() {
        let mut f = ParticleFilter::<64>::new(1);
        let tau = 10.0;
        let at = |s: i64| Instant::from_micros(s * 1_000_000);
        assert_eq!(f.count_teammate_use(3, at(0), tau), 1.0);
        assert_eq!(f.count_teammate_use(3, at(0), tau), 2.0);
        // 10 s later the two count half: 1 + 1.
        assert!((f.count_teammate_use(3, at(10), tau) - 2.0).abs() < 1e-6);
        // Another teammate starts from 1; so do more than RECENT_TEAMMATES of them, taking
        // the entry with the smallest count (not teammate 3's, the largest).
        assert_eq!(f.count_teammate_use(4, at(10), tau), 1.0);
        for id in 5..5 + RECENT_TEAMMATES as u8 {
            assert_eq!(f.count_teammate_use(id, at(10), tau), 1.0);
        }
        assert!((f.count_teammate_use(3, at(10), tau) - 3.0).abs() < 0.05);
        // A new start forgets.
        f.init_uniform();
        assert_eq!(f.count_teammate_use(4, at(12), tau), 1.0);
    }

    #[test]
    fn weights_stay_normalized_and_ess_in_range() {
        let mut f = ParticleFilter::<128>::new(3);
        f.init_uniform();
        let map = {
            let mut m = LandmarkMap::new();
            m.add(super::super::Landmark {
                id: 1,
                position: Vec2::new(1.0, 2.0),
                sigma_m: 0.0,
            })
            .unwrap();
            m
        };
        let s = Sighting {
            target: SightingTarget::Landmark(1),
            kind: MarkerKind::Landmark,
            range_m: 2.0,
            bearing_rad: Some(0.3),
        };
        for _ in 0..50 {
            let r = f.update_landmark(&s, &map, Instant::ZERO).unwrap();
            let sum: f32 = f.particles.iter().map(|p| p.weight).sum();
            assert!((sum - 1.0).abs() < 1e-4, "{sum}");
            assert!(r.effective_sample_size >= 1.0 && r.effective_sample_size <= 128.0);
            assert!(r.likelihood >= f.config.likelihood_floor * 0.999 && r.likelihood <= 1.0);
        }
    }
}
