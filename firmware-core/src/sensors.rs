//! What the sensors report, as the core consumes it. Devices (the `hal` traits) produce these;
//! localization and avoidance read them. Values are validated where they enter the core: a
//! reading with a NaN or infinity is dropped there, never propagated.

use crate::config::MAX_SCAN_BEAMS;
use protocol::RobotId;

/// Relative motion since the previous odometry reading, in the robot's frame at that reading:
/// `dx` forward, `dy` to the left (legged robots step sideways; wheeled ones report 0), `dtheta`
/// counter-clockwise.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OdometryDelta {
    /// Forward, metres.
    pub dx: f32,
    /// Left, metres.
    pub dy: f32,
    /// Rotation, radians.
    pub dtheta: f32,
}

impl OdometryDelta {
    /// No motion.
    pub const ZERO: Self = Self {
        dx: 0.0,
        dy: 0.0,
        dtheta: 0.0,
    };

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.dx.is_finite() && self.dy.is_finite() && self.dtheta.is_finite()
    }
}

/// The kinds of marker a camera recognises (Section 2.2 of the paper).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MarkerKind {
    /// A static landmark of the map: range and bearing.
    Landmark,
    /// A sequenced-colour marker on an independent robot: seen far away, range only.
    SequencedColour,
    /// A single-colour marker on an independent robot: range and bearing, short range only.
    SingleColour,
}

/// What a sighting is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SightingTarget {
    /// Static landmark number `id` of the localization map.
    Landmark(u8),
    /// A teammate's marker: teammates' markers differ, so the camera knows whose it is.
    Robot(RobotId),
}

/// One camera sighting, in the observer's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    /// What was seen.
    pub target: SightingTarget,
    /// Which kind of marker.
    pub kind: MarkerKind,
    /// Range to it, metres.
    pub range_m: f32,
    /// Bearing to it, radians counter-clockwise from the observer's heading, where the marker
    /// kind gives one (`None` for sequenced-colour markers).
    pub bearing_rad: Option<f32>,
}

impl Sighting {
    /// Whether the reading is usable: finite, non-negative range, finite bearing if any.
    pub fn is_valid(&self) -> bool {
        self.range_m.is_finite()
            && self.range_m >= 0.0
            && self.bearing_rad.is_none_or(|b| b.is_finite())
    }
}

/// One range-sensor scan (a laser rangefinder's beams), in the sensor's frame, which is the
/// robot's: beam `k` points at `angle_min + k * angle_increment`.
#[derive(Debug, Clone, PartialEq)]
pub struct RangeScan {
    /// Angle of the first beam, radians.
    pub angle_min: f32,
    /// Angle between beams, radians.
    pub angle_increment: f32,
    /// Longest range the sensor reports; a return at or beyond it means "nothing there".
    pub max_range: f32,
    /// Ranges, metres. Non-finite entries are treated as "nothing there".
    pub ranges: heapless::Vec<f32, MAX_SCAN_BEAMS>,
}

impl RangeScan {
    /// An empty scan.
    pub const fn new(angle_min: f32, angle_increment: f32, max_range: f32) -> Self {
        Self {
            angle_min,
            angle_increment,
            max_range,
            ranges: heapless::Vec::new(),
        }
    }
}

/// A touch: the body's bumper ring (or the base's stall detector) felt contact since the previous
/// reading, at this bearing in the robot's frame (radians counter-clockwise from its heading, the
/// middle of the pressed segment). The contact normal, pointing away from what was touched, is
/// the opposite bearing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Bearing of the touch, radians, robot frame.
    pub bearing_rad: f32,
}

impl Contact {
    /// Whether the reading is usable: a finite bearing.
    pub fn is_valid(&self) -> bool {
        self.bearing_rad.is_finite()
    }
}
