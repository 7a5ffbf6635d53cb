//! What the filter localizes against: the static landmarks, and the area the robot can be in.

use crate::config::MAX_LANDMARKS;
use crate::geometry::Vec2;
use core::fmt;

/// One static landmark: its id (what the camera reads) and surveyed position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landmark {
    /// The id a [`crate::sensors::SightingTarget::Landmark`] sighting names.
    pub id: u8,
    /// Position, metres.
    pub position: Vec2,
    /// Standard deviation of the surveyed position, metres (the same on both axes).
    pub sigma_m: f32,
}

/// Why a landmark was not added to a [`LandmarkMap`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapError {
    /// The map already holds [`MAX_LANDMARKS`] landmarks.
    Full,
    /// A landmark with this id is already in the map.
    DuplicateId,
    /// The position is not finite, or the σ is negative or not finite.
    Invalid,
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MapError::Full => "the landmark map is full",
            MapError::DuplicateId => "a landmark with this id is already in the map",
            MapError::Invalid => "landmark position or sigma is not finite",
        })
    }
}

impl core::error::Error for MapError {}

/// The static landmarks of the map, up to [`MAX_LANDMARKS`].
#[derive(Debug, Clone, Default)]
pub struct LandmarkMap {
    landmarks: heapless::Vec<Landmark, MAX_LANDMARKS>,
}

impl LandmarkMap {
    /// An empty map.
    pub const fn new() -> Self {
        Self {
            landmarks: heapless::Vec::new(),
        }
    }

    /// Adds a landmark.
    ///
    /// # Errors
    /// [`MapError`]: full, duplicate id, or a non-finite value.
    pub fn add(&mut self, landmark: Landmark) -> Result<(), MapError> {
        if !(landmark.position.x.is_finite()
            && landmark.position.y.is_finite()
            && landmark.sigma_m.is_finite()
            && landmark.sigma_m >= 0.0)
        {
            return Err(MapError::Invalid);
        }
        if self.get(landmark.id).is_some() {
            return Err(MapError::DuplicateId);
        }
        self.landmarks.push(landmark).map_err(|_| MapError::Full)
    }

    /// The landmark with this id.
    pub fn get(&self, id: u8) -> Option<&Landmark> {
        self.landmarks.iter().find(|l| l.id == id)
    }

    /// Every landmark.
    pub fn landmarks(&self) -> &[Landmark] {
        &self.landmarks
    }
}

/// An axis-aligned rectangle, metres: where the robot can be. Uniform initialisation and the
/// recovery's random particles are drawn in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Smallest x.
    pub min_x: f32,
    /// Smallest y.
    pub min_y: f32,
    /// Largest x.
    pub max_x: f32,
    /// Largest y.
    pub max_y: f32,
}

impl Bounds {
    /// A rectangle from its corners (unchecked; the filter's configuration check validates it).
    pub const fn new(min_x: f32, min_y: f32, max_x: f32, max_y: f32) -> Self {
        Self {
            min_x,
            min_y,
            max_x,
            max_y,
        }
    }

    /// Whether the corners are finite and the rectangle is not empty.
    pub fn is_valid(&self) -> bool {
        self.min_x.is_finite()
            && self.min_y.is_finite()
            && self.max_x.is_finite()
            && self.max_y.is_finite()
            && self.max_x > self.min_x
            && self.max_y > self.min_y
    }

    /// Whether a point lies inside (boundary included).
    pub fn contains(&self, p: Vec2) -> bool {
        (self.min_x..=self.max_x).contains(&p.x) && (self.min_y..=self.max_y).contains(&p.y)
    }
}
