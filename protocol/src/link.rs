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

/// The MAC keys of the key epochs: the team key, and the authenticator of one epoch (the
/// robot's own, once it knows the team's clock), derived once. A frame of another epoch (a
/// neighbour's, in the few slots around a boundary while clocks differ) is verified with a key
/// derived for it alone: its cost, one derivation, is bounded by the epoch window
/// ([`Link::set_clock`]) and paid only near boundaries, which is cheaper in RAM than a second
/// cached authenticator.
#[derive(Debug, Clone)]
struct EpochKeys {
    team: TeamKey,
    cached: (u32, Authenticator),
}

impl EpochKeys {
    fn new(team: &TeamKey) -> Self {
        Self {
            team: team.clone(),
            cached: (0, Authenticator::for_epoch(team, 0)),
        }
    }

    /// `f` with the authenticator of `epoch`. `own` is the robot's own epoch if it knows it:
    /// that one is cached; any other is derived for the call alone. Without an own epoch, the
    /// epoch asked for is cached.
    fn with<R>(&mut self, epoch: u32, own: Option<u32>, f: impl FnOnce(&Authenticator) -> R) -> R {
        if self.cached.0 != epoch {
            if own.is_none_or(|own| own == epoch) {
                self.cached = (epoch, Authenticator::for_epoch(&self.team, epoch));
            } else {
                return with_derived(&self.team, epoch, f);
            }
        }
        f(&self.cached.1)
    }
}

/// `f` with a key derived for one call: out of line, so that the second authenticator is on the
/// stack only in the few slots around an epoch boundary, not in every step's frame.
#[cold]
#[inline(never)]
fn with_derived<R>(team: &TeamKey, epoch: u32, f: impl FnOnce(&Authenticator) -> R) -> R {
    f(&Authenticator::for_epoch(team, epoch))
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
        let own = self.clock.map(Slot::epoch);
        let sender = self.sender;
        let len = self.keys.with(slot.epoch(), own, |auth| {
            encode_frame(auth, sender, stamp, message, out).map(<[u8]>::len)
        })?;
        self.last_sent = Some(stamp);
        Ok(&out[..len])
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
        let frame = self.keys.with(epoch, own, |auth| received.verify(auth))?;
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
