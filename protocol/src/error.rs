//! One flat error enum for the whole crate, `Encode*` and `Decode*` by direction (as postcard's).

use core::fmt;

/// Why a frame could not be encoded, or why a received frame was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Error {
    /// The caller's output buffer is smaller than the frame.
    EncodeBufferTooSmall,
    /// A value has no code in its wire type (see [`crate::units`]).
    EncodeOutOfRange(&'static str),
    /// The slot is before the slot of a frame already sent: receivers would take it for a
    /// replay. The sender's clock was set back; it sends again once its clock has passed.
    EncodeClockBehind,
    /// The sender has sent [`crate::auth::FRAMES_PER_SLOT`] frames in this slot already.
    EncodeSlotFull,
    /// Nothing but delimiters.
    DecodeEmpty,
    /// Longer than [`crate::MAX_FRAME_LEN`].
    DecodeTooLong,
    /// Not valid COBS.
    DecodeCobs,
    /// Too short to hold a header, a body and the checks.
    DecodeTooShort,
    /// The CRC does not match: corrupted in transit.
    DecodeCrc,
    /// A protocol version this build does not speak.
    DecodeVersion(u8),
    /// The MAC does not match: a stranger, a forgery, or the wrong team key.
    DecodeAuth,
    /// Authentic, but the body is not a valid message (a peer's bug, or a newer message kind).
    DecodeBody,
    /// Authentic, but seen before, or too old for the replay window.
    DecodeReplay,
    /// Stamped in a key epoch more than one away from the receiver's: not verified.
    DecodeEpoch,
    /// Authentic, but its index is beyond [`crate::auth::FRAMES_PER_SLOT`].
    DecodeStamp,
    /// The sender id is beyond this receiver's table of senders.
    DecodeUnknownSender,
    /// A robot without an id may only claim one.
    DecodeUnassignedSender,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::EncodeBufferTooSmall => f.write_str("output buffer too small for the frame"),
            Error::EncodeOutOfRange(q) => write!(f, "{q} is out of range for the wire format"),
            Error::EncodeClockBehind => {
                f.write_str("slot before a frame already sent: the clock was set back")
            }
            Error::EncodeSlotFull => f.write_str("too many frames in one slot"),
            Error::DecodeEmpty => f.write_str("empty frame"),
            Error::DecodeTooLong => f.write_str("frame longer than 32 bytes"),
            Error::DecodeCobs => f.write_str("invalid COBS encoding"),
            Error::DecodeTooShort => f.write_str("frame too short"),
            Error::DecodeCrc => f.write_str("CRC mismatch: corrupted frame"),
            Error::DecodeVersion(v) => write!(f, "unsupported protocol version {v}"),
            Error::DecodeAuth => f.write_str("authentication failed"),
            Error::DecodeBody => f.write_str("authentic frame with an invalid body"),
            Error::DecodeReplay => f.write_str("replayed or stale frame"),
            Error::DecodeEpoch => f.write_str("frame from a key epoch far from the receiver's"),
            Error::DecodeStamp => f.write_str("authentic frame with an invalid index"),
            Error::DecodeUnknownSender => f.write_str("sender id beyond the sender table"),
            Error::DecodeUnassignedSender => {
                f.write_str("unassigned sender sent more than a slot claim")
            }
        }
    }
}

impl core::error::Error for Error {}

impl From<crate::units::OutOfRange> for Error {
    fn from(e: crate::units::OutOfRange) -> Self {
        Error::EncodeOutOfRange(e.quantity)
    }
}
