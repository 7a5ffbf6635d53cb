//! A robot's end of the team's authenticated link: the stamps and epoch keys of its frames going
//! out, replay windows and counters coming in.

use crate::auth::{Authenticator, FRAMES_PER_SLOT, ReplayWindow, Stamp, TeamKey};
use crate::error::Error;
use crate::frame::{Frame, Received, encode_frame};
use crate::message::Message;
use crate::units::{RobotId, Slot};

/// Counts of received frames by outcome. Every frame lands in exactly one counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RxStats {
    /// Accepted and handed on.
    pub accepted: u32,
    /// Broken in transit: bad COBS, length or CRC.
    pub corrupted: u32,
    /// Another protocol version.
    pub wrong_version: u32,
    /// Stamped in a key epoch more than one away from this receiver's (not authenticated: a
    /// stranger, or a sender whose clock is far off).
    pub out_of_epoch: u32,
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
            .saturating_add(self.out_of_epoch)
            .saturating_add(self.forged)
            .saturating_add(self.replayed)
            .saturating_add(self.malformed)
    }

    fn count(&mut self, outcome: &Result<Frame, Error>) {
        let counter = match outcome {
            Ok(_) => &mut self.accepted,
            Err(Error::DecodeVersion(_)) => &mut self.wrong_version,
            Err(Error::DecodeEpoch) => &mut self.out_of_epoch,
            Err(Error::DecodeAuth) => &mut self.forged,
            Err(Error::DecodeReplay) => &mut self.replayed,
            Err(
                Error::DecodeBody
                | Error::DecodeStamp
                | Error::DecodeUnknownSender
                | Error::DecodeUnassignedSender,
            ) => &mut self.malformed,
            Err(_) => &mut self.corrupted,
        };
        *counter = counter.saturating_add(1);
    }
}

/// The keys of two epochs: the receiver's own and one other (a neighbour's, near an epoch's
/// boundary). Epochs 0 and 1 at boot; any other is derived once, when first needed.
#[derive(Debug, Clone)]
struct EpochKeys {
    team: TeamKey,
    cached: [(u32, Authenticator); 2],
    /// The entry to replace next, unless it holds the epoch to keep.
    next: usize,
}

impl EpochKeys {
    fn new(team: &TeamKey) -> Self {
        Self {
            team: team.clone(),
            cached: [
                (0, Authenticator::for_epoch(team, 0)),
                (1, Authenticator::for_epoch(team, 1)),
            ],
            next: 0,
        }
    }

    /// The authenticator of `epoch`, derived if it is not cached; `keep` is an epoch whose entry
    /// must not be replaced (the receiver's own).
    fn get(&mut self, epoch: u32, keep: Option<u32>) -> &Authenticator {
        let [a, b] = &self.cached;
        let k = if a.0 == epoch {
            0
        } else if b.0 == epoch {
            1
        } else {
            let k = if Some(self.cached_epoch(self.next)) == keep {
                1 - self.next
            } else {
                self.next
            };
            if let Some(entry) = self.cached.get_mut(k) {
                *entry = (epoch, Authenticator::for_epoch(&self.team, epoch));
            }
            self.next = 1 - k;
            k
        };
        let [a, b] = &self.cached;
        if k == 0 { &a.1 } else { &b.1 }
    }

    fn cached_epoch(&self, k: usize) -> u32 {
        let [a, b] = &self.cached;
        if k == 0 { a.0 } else { b.0 }
    }
}

/// One robot's link: it sends as `sender` and accepts frames from ids below `SENDERS`.
///
/// Outgoing frames are stamped (slot, index) and authenticated under the key of the slot's epoch.
/// Incoming frames are verified under the key of their stamp's epoch, which must be within one of
/// the receiver's own once it knows the team's clock ([`Link::set_clock`]), and must be fresh for
/// their sender's [`ReplayWindow`]. Frames from [`RobotId::UNASSIGNED`] may only carry a
/// [`Message::SlotClaim`]; they have no window (many robots share that id), and the firmware
/// ignores claims whose slot is stale.
#[derive(Debug, Clone)]
pub struct Link<const SENDERS: usize> {
    keys: EpochKeys,
    sender: RobotId,
    last_sent: Option<Stamp>,
    clock: Option<Slot>,
    windows: [ReplayWindow; SENDERS],
    stats: RxStats,
}

impl<const SENDERS: usize> Link<SENDERS> {
    /// A link under the team's `key`, sending as `sender`.
    pub fn new(key: &TeamKey, sender: RobotId) -> Self {
        Self {
            keys: EpochKeys::new(key),
            sender,
            last_sent: None,
            clock: None,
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

    /// The stamp of the last frame sent, if any.
    pub fn last_sent(&self) -> Option<Stamp> {
        self.last_sent
    }

    /// The receiver's own team slot, once it knows the team's clock: frames stamped more than one
    /// key epoch away are then dropped before their MAC is checked (no key is derived for them).
    /// `None` (a robot that has not heard its team yet) accepts any epoch.
    pub fn set_clock(&mut self, slot: Option<Slot>) {
        self.clock = slot;
    }

    /// The receive counters.
    pub fn stats(&self) -> &RxStats {
        &self.stats
    }

    /// Encodes `message` as the next frame of slot `slot` into `out` (at least
    /// [`crate::MAX_FRAME_LEN`] bytes).
    ///
    /// # Errors
    /// [`Error::EncodeBufferTooSmall`]; [`Error::EncodeClockBehind`] if `slot` is before the
    /// slot of a frame already sent (the robot's clock was set back: its teammates would take the
    /// frame for a replay); [`Error::EncodeSlotFull`] after [`FRAMES_PER_SLOT`] frames in one slot.
    pub fn encode<'o>(
        &mut self,
        slot: Slot,
        message: &Message,
        out: &'o mut [u8],
    ) -> Result<&'o [u8], Error> {
        let index = match self.last_sent {
            Some(last) if slot < last.slot => return Err(Error::EncodeClockBehind),
            Some(last) if slot == last.slot => last.index.saturating_add(1),
            _ => 0,
        };
        if index >= FRAMES_PER_SLOT {
            return Err(Error::EncodeSlotFull);
        }
        let stamp = Stamp { slot, index };
        let keep = self.clock.map(Slot::epoch);
        let auth = self.keys.get(slot.epoch(), keep);
        let wire = encode_frame(auth, self.sender, stamp, message, out)?;
        self.last_sent = Some(stamp);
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
        let received = Received::parse(wire)?;
        let epoch = received.stamp().slot.epoch();
        let own = self.clock.map(Slot::epoch);
        if own.is_some_and(|own| epoch.abs_diff(own) > 1) {
            return Err(Error::DecodeEpoch);
        }
        let frame = received.verify(self.keys.get(epoch, own))?;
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
        if !window.is_fresh(frame.stamp) {
            return Err(Error::DecodeReplay);
        }
        window.mark(frame.stamp);
        Ok(frame)
    }
}
