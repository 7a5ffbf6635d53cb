//! A robot's end of the team's authenticated link: its own sequence numbers going out, replay
//! windows and counters coming in.

use crate::auth::{Authenticator, ReplayWindow, TeamKey};
use crate::error::Error;
use crate::frame::{Frame, decode_frame, encode_frame};
use crate::message::Message;
use crate::units::RobotId;

/// Counts of received frames by outcome. Every frame lands in exactly one counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RxStats {
    /// Accepted and handed on.
    pub accepted: u32,
    /// Broken in transit: bad COBS, length or CRC.
    pub corrupted: u32,
    /// Another protocol version.
    pub wrong_version: u32,
    /// Failed the MAC: strangers and forgeries.
    pub forged: u32,
    /// Authentic but not fresh.
    pub replayed: u32,
    /// Authentic but undecodable, or from a sender this link cannot track.
    pub malformed: u32,
}

impl RxStats {
    /// Every frame received, whatever became of it.
    pub fn total(&self) -> u32 {
        self.accepted.saturating_add(self.rejected())
    }

    /// Every frame dropped.
    pub fn rejected(&self) -> u32 {
        self.corrupted
            .saturating_add(self.wrong_version)
            .saturating_add(self.forged)
            .saturating_add(self.replayed)
            .saturating_add(self.malformed)
    }

    fn count(&mut self, outcome: &Result<Frame, Error>) {
        let counter = match outcome {
            Ok(_) => &mut self.accepted,
            Err(Error::DecodeVersion(_)) => &mut self.wrong_version,
            Err(Error::DecodeAuth) => &mut self.forged,
            Err(Error::DecodeReplay) => &mut self.replayed,
            Err(Error::DecodeBody | Error::DecodeUnknownSender | Error::DecodeUnassignedSender) => {
                &mut self.malformed
            }
            Err(_) => &mut self.corrupted,
        };
        *counter = counter.saturating_add(1);
    }
}

/// One robot's link: it sends as `sender` and accepts frames from ids below `SENDERS`.
///
/// Replay protection: each sender's sequence numbers must be fresh for its [`ReplayWindow`].
/// Frames from [`RobotId::UNASSIGNED`] may only carry a [`Message::SlotClaim`]; they have no window
/// (many robots share that id), and the firmware ignores claims whose slot is stale.
#[derive(Debug, Clone)]
pub struct Link<const SENDERS: usize> {
    auth: Authenticator,
    sender: RobotId,
    next_seq: u32,
    windows: [ReplayWindow; SENDERS],
    stats: RxStats,
}

impl<const SENDERS: usize> Link<SENDERS> {
    /// A link under `key`, sending as `sender`, starting at sequence number `first_seq`.
    ///
    /// A robot that reboots must not reuse sequence numbers its teammates have seen: start from a
    /// persisted counter, or from a value above any used before (the firmware uses its boot
    /// slot number scaled up; see the firmware docs).
    pub fn new(key: &TeamKey, sender: RobotId, first_seq: u32) -> Self {
        Self {
            auth: Authenticator::new(key),
            sender,
            next_seq: first_seq,
            windows: [ReplayWindow::new(); SENDERS],
            stats: RxStats::default(),
        }
    }

    /// The id this link sends as.
    pub fn sender(&self) -> RobotId {
        self.sender
    }

    /// Sends as `id` from now on (after a successful slot claim).
    pub fn set_sender(&mut self, id: RobotId) {
        self.sender = id;
    }

    /// The sequence number the next frame will carry.
    pub fn next_seq(&self) -> u32 {
        self.next_seq
    }

    /// Moves the next sequence number up to `floor` if it is below (never down): a robot that
    /// rebooted derives a floor above any number it used before (see `SPEC.md`, Replay).
    pub fn raise_seq(&mut self, floor: u32) {
        self.next_seq = self.next_seq.max(floor);
    }

    /// The receive counters.
    pub fn stats(&self) -> &RxStats {
        &self.stats
    }

    /// The shared authenticator (for tools that decode without a replay window).
    pub fn authenticator(&self) -> &Authenticator {
        &self.auth
    }

    /// Encodes `message` as the next frame into `out` (at least [`crate::MAX_FRAME_LEN`] bytes).
    ///
    /// # Errors
    /// [`Error::EncodeBufferTooSmall`], or [`Error::EncodeSequenceExhausted`] once 2³² - 1 frames
    /// have been sent under this key.
    pub fn encode<'o>(&mut self, message: &Message, out: &'o mut [u8]) -> Result<&'o [u8], Error> {
        if self.next_seq == u32::MAX {
            return Err(Error::EncodeSequenceExhausted);
        }
        let wire = encode_frame(&self.auth, self.sender, self.next_seq, message, out)?;
        self.next_seq += 1;
        Ok(wire)
    }

    /// Decodes, authenticates and checks the freshness of one wire frame; counts the outcome.
    ///
    /// # Errors
    /// Why the frame was dropped. A dropped frame changes nothing but the counters.
    pub fn accept(&mut self, wire: &[u8]) -> Result<Frame, Error> {
        let outcome = self.check(wire);
        self.stats.count(&outcome);
        outcome
    }

    fn check(&mut self, wire: &[u8]) -> Result<Frame, Error> {
        let frame = decode_frame(&self.auth, wire)?;
        if frame.sender == RobotId::UNASSIGNED {
            return match frame.message {
                Message::SlotClaim(_) => Ok(frame),
                _ => Err(Error::DecodeUnassignedSender),
            };
        }
        let window = self
            .windows
            .get_mut(frame.sender.index())
            .ok_or(Error::DecodeUnknownSender)?;
        if !window.is_fresh(frame.seq) {
            return Err(Error::DecodeReplay);
        }
        window.mark(frame.seq);
        Ok(frame)
    }
}
