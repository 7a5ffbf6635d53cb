//! Why the filter refused an input: initialisation, odometry, sightings.

use core::fmt;

/// Why an initialisation was refused (the filter is left as it was).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitError {
    /// The pose or a spread is not finite, a spread is negative, or either is beyond
    /// [`MAX_COORD_M`] / [`MAX_SPREAD`].
    ///
    /// [`MAX_COORD_M`]: crate::localization::MAX_COORD_M
    /// [`MAX_SPREAD`]: crate::localization::MAX_SPREAD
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
    /// The teammate's belief is older than [`crate::localization::FilterConfig::teammate_max_age_s`], or from the future.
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
