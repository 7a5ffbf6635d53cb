//! The particle filter (eq. 1, eq. 2, eq. 3 and eq. 4 of the paper): static storage, f32, a
//! seeded PRNG of its own.

mod errors;
mod heading_sums;
mod odometry;
mod predict;
mod range_scale;
mod recent;
mod recovery;
mod update;
mod validity;

pub use errors::{InitError, MAX_STEP_M, MAX_STEP_RAD, PredictError, UpdateError};
pub use recent::RECENT_TARGETS;
pub use recovery::ResampleOutcome;
pub use update::UpdateReport;

use super::belief::Covariance2;
use super::calibration::OdometryCalibration;
use super::config::{ConfigError, FilterConfig, finite_nonneg};
use crate::fastmath;
use crate::geometry::Pose;
use crate::inplace::{init_array, init_fields};
use crate::rng::Rng;
use crate::time::Instant;
use core::mem::MaybeUninit;
use heading_sums::HeadingSums;
use recent::Recent;
use recovery::SightingGeometry;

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
/// Most particles: RAM (24 bytes a particle) and the control-step budget.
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
///
/// [`MotionNoise`]: crate::localization::MotionNoise
#[derive(Debug, Clone)]
pub struct ParticleFilter<const N: usize> {
    particles: [Particle; N],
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
    /// Recent sightings, counted per target, for the errors that repeat from one sighting to
    /// the next: a teammate's belief ([`FilterConfig::teammate_error_time_s`]) and the camera's
    /// reading of one target ([`SensorNoise::correlation_time_s`]).
    ///
    /// [`SensorNoise::correlation_time_s`]: crate::localization::SensorNoise::correlation_time_s
    recent: Recent<RECENT_TARGETS>,
    /// The odometry's learned factors (see [`Self::odometry_factors`]).
    calibration: OdometryCalibration,
    /// The heading sums of the particles as they are, if the pass that last changed them kept
    /// them; `None` after any other change.
    heading_sums: Option<HeadingSums>,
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
            rng: Rng::new(seed),
            config: FilterConfig::DEFAULT,
            w_slow: EXPECTED_LIKELIHOOD,
            w_fast: EXPECTED_LIKELIHOOD,
            likelihood_ema: 0.0,
            last_sighting: None,
            last_geometry: None,
            ess: N as f32,
            range_scale: 1.0,
            recent: Recent::EMPTY,
            calibration: OdometryCalibration::new(FilterConfig::DEFAULT.calibration),
            heading_sums: None,
        }
    }

    /// A filter with `config`, seeded with `seed`, particles as in [`Self::new`].
    ///
    /// # Errors
    /// [`ConfigError`] if the configuration is out of range.
    pub fn new_checked(config: FilterConfig, seed: u64) -> Result<Self, ConfigError> {
        crate::inplace::build(|slot| Self::init_in(slot, &config, seed))
    }

    /// [`Self::new_checked`] built in `slot` (no copy of the filter on the stack: see
    /// `crate::inplace`), the configuration copied from `config` into it (nor of that);
    /// returns the filter in the slot.
    ///
    /// # Errors
    /// [`ConfigError`] if the configuration is out of range; the slot is left uninitialised.
    pub fn init_in<'a>(
        slot: &'a mut MaybeUninit<Self>,
        config: &FilterConfig,
        seed: u64,
    ) -> Result<&'a mut Self, ConfigError> {
        let () = Self::SIZE_OK;
        config.validate()?;
        // The state of `new`, field by field.
        Ok(init_fields!(slot; Self {
            particles => |place| init_array(place, |_| Particle {
                weight: 1.0 / N as f32,
                ..Particle::ORIGIN
            });
            rng = Rng::new(seed);
            config = *config;
            w_slow = EXPECTED_LIKELIHOOD;
            w_fast = EXPECTED_LIKELIHOOD;
            likelihood_ema = 0.0;
            last_sighting = None;
            last_geometry = None;
            ess = N as f32;
            range_scale = 1.0;
            recent = Recent::EMPTY;
            calibration = OdometryCalibration::new(config.calibration);
            heading_sums = None;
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

    /// Unknown start (global localization; eq. 1 with a uniform belief): particles uniform in
    /// the bounds, headings uniform.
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
        self.recent = Recent::EMPTY;
        self.calibration.restart();
        self.heading_sums = None;
    }

    /// The effective sample size 1/Σw², in [1, N]: N for equal weights.
    pub fn effective_sample_size(&self) -> f32 {
        self.ess
    }

    /// The circular mean of the particles' headings: the heading of [`Self::estimate`], in one
    /// pass over the particles instead of two.
    pub fn mean_heading(&self) -> f32 {
        let HeadingSums { s, c } = self.heading_sums();
        fastmath::atan2(s, c)
    }

    /// The weighted mean pose (circular mean of the headings) and the position covariance.
    pub fn estimate(&self) -> Estimate {
        let HeadingSums { s, c } = self.heading_sums();
        let (mut mx, mut my) = (0.0f32, 0.0f32);
        for p in &self.particles {
            mx += p.weight * p.x;
            my += p.weight * p.y;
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

    #[test]
    fn ram_is_24_bytes_a_particle_plus_a_fixed_part() {
        assert_eq!(size_of::<Particle>(), 24);
        let fixed = size_of::<ParticleFilter<64>>() - 64 * 24;
        assert_eq!(size_of::<ParticleFilter<512>>(), 512 * 24 + fixed);
        // The fixed part: the configuration, the odometry calibration, the recent-sighting
        // tables and the recovery state, under half a KiB whatever N.
        assert!(fixed < 512, "{fixed}");
    }
}
