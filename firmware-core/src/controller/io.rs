//! What crosses the Controller's boundary: the inputs of a step, its outputs and events, a radio
//! payload, and the Controller's own counters.

use crate::geometry::Pose;
use crate::motion::BodyCommand;
use crate::sensors::{Contact, OdometryDelta, RangeScan, Sighting};
use crate::time::Instant;
use protocol::{RADIO_PAYLOAD_LEN, RobotId};

use super::MAX_TX_PER_STEP;

/// One radio payload: up to 32 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RadioPayload {
    len: u8,
    bytes: [u8; RADIO_PAYLOAD_LEN],
}

impl RadioPayload {
    /// An empty payload.
    pub const EMPTY: Self = Self {
        len: 0,
        bytes: [0; RADIO_PAYLOAD_LEN],
    };

    /// A payload holding `bytes`, or `None` if they do not fit 32 bytes.
    pub fn new(bytes: &[u8]) -> Option<Self> {
        let mut p = Self::EMPTY;
        p.bytes.get_mut(..bytes.len())?.copy_from_slice(bytes);
        p.len = bytes.len() as u8;
        Some(p)
    }

    /// The bytes.
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes.get(..self.len as usize).unwrap_or(&[])
    }
}

/// What the devices delivered since the previous step. `None` means "no reading": the device
/// failed or had nothing new; the Controller carries on without it.
#[derive(Debug, Clone, Copy, Default)]
pub struct Inputs<'a> {
    /// Motion since the previous step.
    pub odometry: Option<OdometryDelta>,
    /// A new camera frame's sightings (possibly none seen).
    pub sightings: Option<&'a [Sighting]>,
    /// A new range scan. Without the `laser` feature it is refused and counted
    /// ([`ControllerStats::scans_refused`]).
    pub scan: Option<&'a RangeScan>,
    /// Radio payloads received.
    pub frames: &'a [RadioPayload],
    /// With [`Localization::External`](super::Localization::External): the tracker's pose.
    pub external_pose: Option<Pose>,
    /// A touch felt since the previous step (bumpers): see [`crate::hal::Drive::contact`].
    pub contact: Option<Contact>,
}

/// What happened in a step that the application may want to know.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepEvents {
    /// A formation switch took effect.
    pub switched: bool,
    /// This robot saw a narrow passage ahead and told the team.
    pub passage_ahead: bool,
    /// This robot was the last through the passage and told the team.
    pub passage_cleared: bool,
    /// No way ahead is wide enough for one robot (this robot's laser shows it, or a teammate
    /// said so): the route stops and the team holds its formation. Once.
    pub dead_end: bool,
    /// The avoider cannot make progress toward the target.
    pub stuck: bool,
    /// An obstacle's limit cycle governs the motion (Section 2.3).
    pub avoiding: bool,
    /// The robot's belief is lost (its sightings disagree with it, or it is spread wider than
    /// its camera sees; see `controller/lost.rs`): it broadcasts no pose and goes looking toward
    /// where it last saw a landmark or a teammate, until the belief is found again.
    pub lost: bool,
    // Avoidance and contact (the `avoid` events).
    /// The avoider made no progress for its `stuck_window` and starts an escape (a new sense of
    /// rotation, backing off, or yielding to a teammate with priority): once per stall.
    pub stalled: bool,
    /// The avoider tried every escape without progress, or the target lies inside a static
    /// obstacle: it holds still until the target moves. Once per target.
    pub unreachable: bool,
    /// With `unreachable`: the target lies inside a static obstacle's safety circle (else the
    /// escapes ran out).
    pub goal_blocked: bool,
    /// The bumpers felt a contact this step (a new one: not one it is already backing off from).
    pub contact: bool,
    /// A second contact with the same body (teammate, map obstacle, or place) within
    /// [`ContactPolicy::repeat_window`](super::ContactPolicy::repeat_window).
    pub repeated_contact: bool,
    /// Backing off did not clear the contact, or contacts with one body keep coming: the robot
    /// is pinned against it and stops pushing (it holds still until the contact clears).
    pub pinned: bool,
    /// The robot has no laser scan and hears no teammate: it cannot see what it would avoid, so
    /// it stops. Reported once each time it stays so for
    /// [`ControllerConfig::blind_after`](super::ControllerConfig::blind_after).
    pub blind: bool,
}

/// What the step asks of the devices.
#[derive(Debug, Clone)]
pub struct Outputs {
    /// The body command, within the body's limits.
    pub command: BodyCommand,
    /// Frames to transmit, in order.
    pub transmit: heapless::Vec<RadioPayload, MAX_TX_PER_STEP>,
    /// This robot's own slot: it holds still.
    pub hold_still: bool,
    /// The physical target it drives to, if it has one.
    pub target: Option<Pose>,
    /// Its pose estimate.
    pub estimate: Pose,
    /// Its landmark-recognition validity q.
    pub validity: f32,
    /// Its id on the radio (changes once a dependent robot's claim succeeds).
    pub id: RobotId,
    /// Events of this step.
    pub events: StepEvents,
    /// Call `step` again at the latest at this time.
    pub next_step_at: Instant,
}

/// The Controller's own counters; the link's receive counters are in [`Controller::rx_stats`](super::Controller::rx_stats).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ControllerStats {
    /// Steps taken.
    pub steps: u32,
    /// Steps without odometry.
    pub odometry_missing: u32,
    /// Odometry readings the filter refused (non-finite or implausible).
    pub odometry_refused: u32,
    /// Sightings used by the filter.
    pub sightings_used: u32,
    /// Sightings refused (unknown teammate, out of range, misread).
    pub sightings_refused: u32,
    /// Frames sent.
    pub frames_sent: u32,
    /// Messages that could not be encoded (a value out of the wire's range).
    pub encode_errors: u32,
    /// Messages not sent because the clock was set back behind a frame already sent.
    pub unsent_clock_behind: u32,
    /// Messages not sent because the slot's frames were used up.
    pub unsent_slot_full: u32,
    /// Accepted frames dropped because the step's inbox was full.
    pub inbox_full: u32,
    /// Steps in which the avoider reported stuck.
    pub stuck_steps: u32,
    /// Stalls: no progress for the avoider's `stuck_window` (each starts an escape).
    pub stalls: u32,
    /// Targets given up as unreachable.
    pub unreachable: u32,
    /// Contacts felt by the bumpers.
    pub contacts: u32,
    /// Second contacts with the same body within the repeat window.
    pub repeated_contacts: u32,
    /// Times the robot found itself pinned.
    pub pinned: u32,
    /// Steps held still for want of a laser and the radio.
    pub blind_steps: u32,
    /// Placements of teammates sent (see the `placement` module).
    pub placements_sent: u32,
    /// Placements of this robot taken as position fixes.
    pub placements_used: u32,
    /// Scans refused: handed in to a build without the `laser` feature (always 0 with it).
    pub scans_refused: u32,
}

impl ControllerStats {
    /// Counts a message the link would not send, by reason.
    pub(super) fn count_unsent(&mut self, e: protocol::Error) {
        let counter = match e {
            protocol::Error::EncodeClockBehind => &mut self.unsent_clock_behind,
            protocol::Error::EncodeSlotFull => &mut self.unsent_slot_full,
            _ => &mut self.encode_errors,
        };
        *counter = counter.saturating_add(1);
    }
}
