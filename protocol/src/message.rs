//! The messages a hetform team exchanges. See `SPEC.md` for the byte layout of each.
//!
//! Stability: enum variants are encoded by declaration order (postcard), so variants are only
//! ever appended, and fields are never reordered within a protocol version.
//!
//! No message carries its slot: every frame's header does (see [`crate::frame`]), so a receiver
//! knows the slot of whatever it accepts.

use crate::units::{
    Alpha, Angle, Coord, Correlation, Gain, Length, OutOfRange, Period, Radius, RobotId, Sigma,
    Speed, TopSpeed, Validity,
};
use serde::{Deserialize, Serialize};

/// What every message of a team is: one of these, postcard-encoded as the frame's body.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Message {
    /// A robot's pose, broadcast in its own slot while it holds still (Section 3).
    Pose(PoseBroadcast),
    /// Switch the team to a formation at a given period.
    Formation(FormationCommand),
    /// Part of the explicit offsets of a [`Shape::Custom`] formation.
    FormationOffsets(FormationOffsets),
    /// Something the whole team must react to (the corridor run's passage, a halt).
    Event(EventKind),
    /// A dependent robot, which carries no label, claims a free slot id.
    SlotClaim(SlotClaim),
    /// Liveness, and where a robot is and how fast it moves (teammates avoid it as a moving obstacle).
    Heartbeat(Heartbeat),
    /// Where a teammate's laser saw another robot: a position fix for that robot's filter.
    Placement(Placement),
}

impl Message {
    /// The worst-case postcard size of any message body, in bytes.
    pub const MAX_BODY_LEN: usize = max(
        max(
            max(PoseBroadcast::MAX_BODY_LEN, FormationCommand::MAX_BODY_LEN),
            max(FormationOffsets::MAX_BODY_LEN, EVENT_MAX_BODY_LEN),
        ),
        max(
            max(SlotClaim::MAX_BODY_LEN, Heartbeat::MAX_BODY_LEN),
            Placement::MAX_BODY_LEN,
        ),
    );

    /// A short name of the message kind, for logs and counters.
    pub const fn kind(&self) -> &'static str {
        match self {
            Message::Pose(_) => "pose",
            Message::Formation(_) => "formation",
            Message::FormationOffsets(_) => "formation-offsets",
            Message::Event(_) => "event",
            Message::SlotClaim(_) => "slot-claim",
            Message::Heartbeat(_) => "heartbeat",
            Message::Placement(_) => "placement",
        }
    }
}

const fn max(a: usize, b: usize) -> usize {
    if a > b { a } else { b }
}

// Worst-case wire sizes of the field types (see `units`), used by the `MAX_BODY_LEN` consts below.
const TAG: usize = 1; // enum discriminant < 128: one varint byte
const COORD: usize = 3;
const LENGTH: usize = 3;
const ANGLE: usize = 2;
const SPEED: usize = 2;
const BYTE: usize = 1;
const GAIN: usize = 2;
const FIX32: usize = 4;

/// Worst-case body size of a [`Message::Event`], discriminants included.
pub const EVENT_MAX_BODY_LEN: usize = TAG + TAG + 2 * COORD + LENGTH;

/// The compact uncertainty of a broadcast position: what a teammate needs to use this robot as a
/// moving landmark (eq. 4 of the paper), the 2×2 position covariance as σx, σy and ρ.
///
/// Heading uncertainty is not sent: a sighting of this robot's marker constrains the observer
/// through this robot's position only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PoseUncertainty {
    /// Standard deviation of x.
    pub sigma_x: Sigma,
    /// Standard deviation of y.
    pub sigma_y: Sigma,
    /// Correlation of x and y.
    pub rho: Correlation,
}

impl PoseUncertainty {
    /// "I do not know where I am."
    pub const UNKNOWN: Self = Self {
        sigma_x: Sigma::UNKNOWN,
        sigma_y: Sigma::UNKNOWN,
        rho: Correlation::ZERO,
    };

    /// From a position covariance `[[xx, xy], [xy, yy]]` in m². σ rounds up, never down.
    ///
    /// # Errors
    /// [`OutOfRange`] for negative variances or NaN.
    pub fn from_covariance(xx: f32, xy: f32, yy: f32) -> Result<Self, OutOfRange> {
        if xx.is_nan() || yy.is_nan() || xx < 0.0 || yy < 0.0 {
            return Err(OutOfRange {
                quantity: "covariance",
            });
        }
        let (sx, sy) = (libm::sqrtf(xx), libm::sqrtf(yy));
        let denom = sx * sy;
        let rho = if denom > 0.0 && denom.is_finite() {
            xy / denom
        } else {
            0.0
        };
        Ok(Self {
            sigma_x: Sigma::from_m(sx)?,
            sigma_y: Sigma::from_m(sy)?,
            rho: Correlation::from_rho(if rho.is_finite() { rho } else { 0.0 })?,
        })
    }

    /// The covariance `(xx, xy, yy)` in m² that the codes stand for.
    pub fn covariance(&self) -> (f32, f32, f32) {
        let (sx, sy) = (self.sigma_x.m(), self.sigma_y.m());
        (sx * sx, self.rho.rho() * sx * sy, sy * sy)
    }
}

/// A robot's pose, broadcast in its own slot (the paper's x_r, with what turns it into x̄_r).
///
/// Receivers apply the operator of Definition 2 themselves, x̄ = (1 + α e^(-q)) x, from the
/// physical estimate, q and α carried here; the physical pose is also what a teammate needs to
/// use this robot as a moving landmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PoseBroadcast {
    /// Estimated x.
    pub x: Coord,
    /// Estimated y.
    pub y: Coord,
    /// Estimated heading.
    pub theta: Angle,
    /// Landmark-recognition validity q (Definition 1).
    pub validity: Validity,
    /// The sender's heterogeneous factor α (Definition 2).
    pub alpha: Alpha,
    /// Uncertainty of (x, y).
    pub uncertainty: PoseUncertainty,
}

impl PoseBroadcast {
    /// Worst-case body size, discriminant included.
    pub const MAX_BODY_LEN: usize = TAG + 2 * COORD + ANGLE + 2 * BYTE + 3 * BYTE;
}

/// The named shapes of Definition 3, generated by the firmware for the team's size and a scale.
///
/// On the wire a shape is its declaration index (postcard); the snake-case names are for
/// text formats such as the simulator's scenario files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// Side by side, perpendicular to the heading.
    Line,
    /// One behind another, along the heading.
    Column,
    /// Evenly on a circle.
    Circle,
    /// On the perimeter of a rectangle.
    Rectangle,
    /// On the perimeter of a diamond (a square turned 45°).
    Diamond,
    /// On the perimeter of a triangle.
    Triangle,
    /// A V pointing along the heading.
    Wedge,
    /// A square grid.
    Grid,
    /// Explicit offsets, sent in [`FormationOffsets`] messages with the same formation id.
    Custom,
}

impl Shape {
    /// Every shape a [`FormationCommand`] names by itself: all but [`Shape::Custom`], which needs
    /// its offsets. The one list of them (tests, generators and the fuzzer draw from it).
    pub const NAMED: [Shape; 8] = [
        Shape::Line,
        Shape::Column,
        Shape::Circle,
        Shape::Rectangle,
        Shape::Diamond,
        Shape::Triangle,
        Shape::Wedge,
        Shape::Grid,
    ];
}

/// Switch the team to a formation, all at once at `effective_period`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FormationCommand {
    /// Formation id: repeats of a command (sent several times against loss) carry the same id.
    pub id: u8,
    /// Which shape.
    pub shape: Shape,
    /// The shape's scale: the spacing between neighbours (ignored for [`Shape::Custom`]).
    pub scale: Length,
    /// Orientation of the formation's frame (its +x is the direction of travel).
    pub heading: Angle,
    /// The feedback gain ε of eq. 10.
    pub gain: Gain,
    /// The first period in which the new formation is in force.
    pub effective_period: Period,
    /// How many robots the formation has places for.
    pub members: u8,
}

impl FormationCommand {
    /// Worst-case body size, discriminant included.
    pub const MAX_BODY_LEN: usize = TAG + BYTE + TAG + LENGTH + ANGLE + GAIN + FIX32 + BYTE;
}

/// One formation position f_i, relative to the formation's centre, in the formation's frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Offset {
    /// Along the formation's heading.
    pub x: Coord,
    /// To the left of it.
    pub y: Coord,
}

/// How many offsets one [`FormationOffsets`] message carries.
pub const OFFSETS_PER_MESSAGE: usize = 2;

/// Offsets `first ..` of the custom formation `id`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FormationOffsets {
    /// The formation id of the [`FormationCommand`] these belong to.
    pub id: u8,
    /// Index of the first offset here.
    pub first: u8,
    /// Up to [`OFFSETS_PER_MESSAGE`] offsets.
    pub offsets: heapless::Vec<Offset, OFFSETS_PER_MESSAGE>,
}

impl FormationOffsets {
    /// Worst-case body size, discriminant included.
    pub const MAX_BODY_LEN: usize = TAG + BYTE + BYTE + 1 + OFFSETS_PER_MESSAGE * 2 * COORD;
}

/// What happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EventKind {
    /// An independent robot's range sensor sees a passage too narrow for the formation ahead.
    NarrowPassageAhead {
        /// Passage centre, x.
        x: Coord,
        /// Passage centre, y.
        y: Coord,
        /// Free width.
        width: Length,
    },
    /// The last robot is through the passage: re-form.
    PassageCleared,
    /// An obstacle blocks the way ahead.
    ObstacleAhead {
        /// Obstacle centre, x.
        x: Coord,
        /// Obstacle centre, y.
        y: Coord,
    },
    /// The team's goal is reached.
    GoalReached,
    /// Stop moving (an operator's or a robot's emergency stop).
    Halt,
    /// Resume after a halt.
    Resume,
}

/// What a robot is, as far as its teammates need to know.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Role {
    /// Localizes on its own and carries markers.
    Independent,
    /// Localizes from odometry and sightings of the independent robots.
    Dependent,
}

/// The body a robot moves with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Body {
    /// Differential drive (Pioneer-like).
    Wheeled,
    /// Legged, slower, can step sideways (Aibo-like).
    Legged,
}

/// A dependent robot claims slot id `wanted`, sent from [`RobotId::UNASSIGNED`].
///
/// Two robots claiming the same id are told apart by `nonce`: the lower one keeps it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SlotClaim {
    /// Random, drawn once at boot.
    #[serde(with = "postcard::fixint::le")]
    pub nonce: u32,
    /// The id it wants.
    pub wanted: RobotId,
    /// Its role.
    pub role: Role,
    /// Its body.
    pub body: Body,
}

impl SlotClaim {
    /// Worst-case body size, discriminant included.
    pub const MAX_BODY_LEN: usize = TAG + FIX32 + BYTE + TAG + TAG;
}

/// Liveness, position and velocity, and what a teammate needs to avoid this robot: sent outside
/// its own slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Heartbeat {
    /// Estimated x.
    pub x: Coord,
    /// Estimated y.
    pub y: Coord,
    /// Velocity, x.
    pub vx: Speed,
    /// Velocity, y.
    pub vy: Speed,
    /// Role.
    pub role: Role,
    /// Body.
    pub body: Body,
    /// The body's radius.
    pub radius: Radius,
    /// The body's top speed over ground.
    pub top_speed: TopSpeed,
    /// The standard deviation of (x, y) along its worst axis; [`Sigma::UNKNOWN`] if unknown.
    pub sigma: Sigma,
}

impl Heartbeat {
    /// Worst-case body size, discriminant included.
    pub const MAX_BODY_LEN: usize = TAG + 2 * COORD + 2 * SPEED + TAG + TAG + 3 * BYTE;
}

/// Where the sender's range sensor saw another robot of the team, in world coordinates: the
/// centre of the laser cluster the sender attributed to it, and how sure the sender is of that
/// place (its own uncertainty and the cluster's). The robot placed takes it as a position fix;
/// it is what a robot that carries no markers has in place of eq. 4's sighting by a teammate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Placement {
    /// The robot seen.
    pub robot: RobotId,
    /// Where it was seen, x.
    pub x: Coord,
    /// Where it was seen, y.
    pub y: Coord,
    /// The standard deviation of (x, y) along its worst axis.
    pub sigma: Sigma,
}

impl Placement {
    /// Worst-case body size, discriminant included.
    pub const MAX_BODY_LEN: usize = TAG + BYTE + 2 * COORD + BYTE;
}
