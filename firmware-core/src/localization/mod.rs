//! Collaborative navigation (Section 2.2): a compact particle filter (eq. 1, eq. 2, eq. 3),
//! teammates as moving landmarks (eq. 4), measurement models, and landmark-recognition validity
//! q(t).
//!
//! One [`ParticleFilter`] per robot, `N` particles in static storage (64 to 512, checked at
//! compile time; 24 bytes each). Per control step the Controller calls:
//!
//! 1. [`ParticleFilter::predict`] with the step's odometry (eq. 2);
//! 2. [`ParticleFilter::update`] once per sighting (at most [`crate::config::MAX_SIGHTINGS`]):
//!    static landmarks by the [`LandmarkMap`] (eq. 3), teammates' markers by the
//!    [`TeammateBelief`] last received from them (eq. 4);
//! 3. [`ParticleFilter::resample_if_needed`];
//! 4. [`ParticleFilter::estimate`], [`ParticleFilter::validity`] or, for its own slot,
//!    [`ParticleFilter::summary`] and [`BeliefSummary::to_broadcast`].
//!
//! On receiving a teammate's [`protocol::PoseBroadcast`] it keeps
//! [`TeammateBelief::from_broadcast`] for when that teammate's marker is sighted.
//!
//! ```
//! use firmware_core::geometry::{Pose, Vec2};
//! use firmware_core::localization::{
//!     FilterConfig, Landmark, LandmarkMap, ParticleFilter, TeammateBelief,
//! };
//! use firmware_core::sensors::{MarkerKind, OdometryDelta, Sighting, SightingTarget};
//! use firmware_core::time::{Duration, Instant};
//! use protocol::{Alpha, RobotId, Slot};
//!
//! let mut map = LandmarkMap::new();
//! map.add(Landmark { id: 0, position: Vec2::new(3.0, 0.0), sigma_m: 0.0 })?;
//! let mut filter = ParticleFilter::<128>::new_checked(FilterConfig::DEFAULT, 7)?;
//! filter.init_pose(Pose::new(0.0, 0.0, 0.0), 0.1, 0.05)?;
//!
//! // Beliefs received from teammates, by id (the Controller stores these per robot).
//! let mut teammates: [Option<TeammateBelief>; 4] = [None; 4];
//!
//! let mut now = Instant::ZERO;
//! for step in 0..50 {
//!     now += Duration::from_millis(100);
//!     filter.predict(&OdometryDelta { dx: 0.02, dy: 0.0, dtheta: 0.0 })?;
//!     let sightings = [Sighting {
//!         target: SightingTarget::Landmark(0),
//!         kind: MarkerKind::Landmark,
//!         range_m: 3.0 - 0.02 * (step + 1) as f32,
//!         bearing_rad: Some(0.0),
//!     }];
//!     for s in &sightings {
//!         // A misread or an unknown teammate is refused and changes nothing.
//!         let _ = filter.update(s, &map, |id: RobotId| teammates.get(id.index()).copied().flatten(), now);
//!     }
//!     filter.resample_if_needed();
//! }
//! let estimate = filter.estimate();
//! assert!((estimate.pose.x - 1.0).abs() < 0.1, "{estimate:?}");
//! let q = filter.validity(now);
//! assert!(q > 0.0 && q < 1.0);
//!
//! // In its own slot, the robot broadcasts its belief; a teammate turns it back into a landmark.
//! let broadcast = filter.summary(now).to_broadcast(Alpha::ZERO)?;
//! teammates[1] = Some(TeammateBelief::from_broadcast(&broadcast, now));
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```
//!
//! The particle count is checked at compile time:
//!
//! ```compile_fail
//! let filter = firmware_core::localization::ParticleFilter::<32>::new(1); // fewer than 64
//! ```
//!
//! What is not supported: maps other than point landmarks (no occupancy grid or laser scan
//! matching: a [`crate::sensors::RangeScan`] is for obstacle avoidance), heading from a
//! teammate's broadcast (only its position is a landmark), and sightings of a teammate that
//! report the observer to the teammate (each robot uses only what it sees itself).

mod belief;
mod calibration;
mod config;
mod filter;
mod map;
mod particle_count;

pub use belief::{BeliefError, BeliefSummary, Covariance2, TeammateBelief, quantize_covariance};
pub use calibration::{
    CalibrationConfig, DRIFT_LIMIT, Fix, FixOutcome, GATE, OdometryCalibration, OdometryFactors,
    SCALE_RANGE,
};
pub use config::{ConfigError, FilterConfig, MotionNoise, SensorNoise};
pub use filter::{
    Estimate, InitError, MAX_COORD_M, MAX_PARTICLES, MAX_SPREAD, MAX_STEP_M, MAX_STEP_RAD,
    MIN_PARTICLES, ParticleFilter, PredictError, RECENT_TARGETS, ResampleOutcome, UpdateError,
    UpdateReport,
};
pub use map::{Bounds, Landmark, LandmarkMap, MapError};
pub use particle_count::{ParticleCount, UnsupportedCount, WithParticles};
