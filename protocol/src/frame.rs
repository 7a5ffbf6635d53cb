//! Framing: version, header, postcard body, truncated MAC and CRC, COBS-encoded, 0x00-delimited.
//!
//! ```text
//! raw  = version:1 | sender:1 | slot:4 (LE) | index:1 | body:1..=16 (postcard Message) | mac:4 | crc:2 (LE)
//! mac  = AES-128-CMAC(K_epoch, version | sender | slot | index | body), first 4 bytes,
//!        K_epoch = epoch_key(team key, slot / 2¹⁶)
//! crc  = CRC-16/IBM-3740 (CCITT-FALSE) of version .. mac
//! wire = COBS(raw) | 0x00
//! ```
//!
//! Decoding is two steps. [`Received::parse`] checks the COBS framing and length, the version and
//! the CRC (random corruption), and reads the header; the receiver then picks the key of the
//! header's epoch and [`Received::verify`] checks the MAC (strangers), the stamp's index and only
//! then parses the body. Once a frame has passed those checks no step can panic; nothing before
//! them can either.

use crate::auth::{Authenticator, FRAMES_PER_SLOT, Stamp, TAG_LEN};
use crate::error::Error;
use crate::message::Message;
use crate::units::{RobotId, Slot};

/// The version byte this build speaks.
pub const PROTOCOL_VERSION: u8 = 2;

/// The radio payload every wire frame must fit: nRF24L01+ and Crazyflie CRTP class.
pub const RADIO_PAYLOAD_LEN: usize = 32;

/// Bytes of header: version, sender, slot and index.
pub const HEADER_LEN: usize = 1 + 1 + 4 + 1;
/// Bytes of CRC.
pub const CRC_LEN: usize = 2;
/// Raw (pre-COBS) bytes that are not body.
pub const RAW_OVERHEAD: usize = HEADER_LEN + TAG_LEN + CRC_LEN;
/// Longest raw (pre-COBS) frame.
pub const MAX_RAW_LEN: usize = RAW_OVERHEAD + Message::MAX_BODY_LEN;

/// The wire length of a frame whose body is `body_len` bytes: COBS adds one byte per 254 (one,
/// here), and the 0x00 delimiter one more.
pub const fn wire_len(body_len: usize) -> usize {
    let raw = RAW_OVERHEAD + body_len;
    raw + raw.div_ceil(254) + 1
}

/// Longest wire frame, delimiter included.
pub const MAX_FRAME_LEN: usize = wire_len(Message::MAX_BODY_LEN);

const _: () = assert!(
    MAX_FRAME_LEN <= RADIO_PAYLOAD_LEN,
    "a frame must fit the radio payload"
);

const CRC: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// A decoded, authenticated frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// Who sent it.
    pub sender: RobotId,
    /// The slot it was sent in, and its index among the sender's frames of that slot.
    pub stamp: Stamp,
    /// What it says.
    pub message: Message,
}

/// Encodes `message` from `sender` with `stamp` into `out`, delimiter included, authenticated
/// by `auth`, which must hold the key of the stamp's epoch.
///
/// Returns the wire bytes, a prefix of `out`. Callers normally use [`crate::Link::encode`],
/// which owns the stamps and the epoch keys.
///
/// # Errors
/// [`Error::EncodeBufferTooSmall`] if `out` is shorter than the frame ([`MAX_FRAME_LEN`] always
/// suffices); [`Error::EncodeSlotFull`] for an index of [`FRAMES_PER_SLOT`] or more.
pub fn encode_frame<'o>(
    auth: &Authenticator,
    sender: RobotId,
    stamp: Stamp,
    message: &Message,
    out: &'o mut [u8],
) -> Result<&'o [u8], Error> {
    if stamp.index >= FRAMES_PER_SLOT {
        return Err(Error::EncodeSlotFull);
    }
    let mut raw = [0u8; MAX_RAW_LEN];
    let (header, rest) = raw.split_at_mut(HEADER_LEN);
    header[0] = PROTOCOL_VERSION;
    header[1] = sender.0;
    header[2..6].copy_from_slice(&stamp.slot.0.to_le_bytes());
    header[6] = stamp.index;
    // Every message's worst case fits (MAX_BODY_LEN, checked by tests), so this cannot fail.
    let body_len = postcard::to_slice(message, &mut rest[..Message::MAX_BODY_LEN])
        .map_err(|_| Error::EncodeBufferTooSmall)?
        .len();
    let signed = HEADER_LEN + body_len;
    let tag = auth.tag(&raw[..signed]);
    raw[signed..signed + TAG_LEN].copy_from_slice(&tag);
    let checked = signed + TAG_LEN;
    let crc = CRC.checksum(&raw[..checked]);
    raw[checked..checked + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    let raw_len = checked + CRC_LEN;

    let encoded =
        cobs::try_encode(&raw[..raw_len], out).map_err(|_| Error::EncodeBufferTooSmall)?;
    let delimiter = out.get_mut(encoded).ok_or(Error::EncodeBufferTooSmall)?;
    *delimiter = 0;
    Ok(&out[..encoded + 1])
}

/// A frame that passed its framing, version and CRC checks, not yet authenticated: its header
/// says which epoch's key to verify it with.
#[derive(Debug, Clone)]
pub struct Received {
    raw: [u8; MAX_FRAME_LEN],
    len: u8,
}

impl Received {
    /// Undoes the COBS framing (with or without the 0x00 delimiter) and checks the length, the
    /// version and the CRC.
    ///
    /// # Errors
    /// The first check that fails, in the order of the module docs.
    pub fn parse(wire: &[u8]) -> Result<Self, Error> {
        let wire = wire.strip_suffix(&[0]).unwrap_or(wire);
        if wire.is_empty() {
            return Err(Error::DecodeEmpty);
        }
        if wire.len() + 1 > MAX_FRAME_LEN {
            return Err(Error::DecodeTooLong);
        }
        let mut raw = [0u8; MAX_FRAME_LEN];
        let report = cobs::decode(wire, &mut raw).map_err(|_| Error::DecodeCobs)?;
        if report.parsed_size() != wire.len() {
            return Err(Error::DecodeCobs); // a 0x00 inside the frame
        }
        let len = report.frame_size();
        let frame = raw.get(..len).ok_or(Error::DecodeCobs)?;
        if frame.len() < RAW_OVERHEAD + 1 {
            return Err(Error::DecodeTooShort);
        }
        let version = frame[0];
        if version != PROTOCOL_VERSION {
            return Err(Error::DecodeVersion(version));
        }
        let (checked, crc) = frame.split_at(frame.len() - CRC_LEN);
        if CRC.checksum(checked).to_le_bytes() != crc {
            return Err(Error::DecodeCrc);
        }
        Ok(Self {
            raw,
            len: len as u8, // at most MAX_FRAME_LEN
        })
    }

    fn bytes(&self) -> &[u8] {
        self.raw.get(..self.len as usize).unwrap_or(&[])
    }

    /// The sender id the header claims (not yet authenticated).
    pub fn sender(&self) -> RobotId {
        RobotId(
            self.bytes()
                .get(1)
                .copied()
                .unwrap_or(RobotId::UNASSIGNED.0),
        )
    }

    /// The stamp the header claims (not yet authenticated).
    pub fn stamp(&self) -> Stamp {
        let b = self.bytes();
        let byte = |i: usize| b.get(i).copied().unwrap_or(0);
        Stamp {
            slot: Slot(u32::from_le_bytes([byte(2), byte(3), byte(4), byte(5)])),
            index: byte(6),
        }
    }

    /// Checks the MAC with `auth` (the key of [`Self::stamp`]'s epoch), the stamp, and decodes
    /// the body.
    ///
    /// # Errors
    /// [`Error::DecodeAuth`], [`Error::DecodeStamp`] or [`Error::DecodeBody`], in that order.
    pub fn verify(&self, auth: &Authenticator) -> Result<Frame, Error> {
        let frame = self.bytes();
        let checked = frame
            .get(..frame.len() - CRC_LEN)
            .ok_or(Error::DecodeTooShort)?;
        let (signed, tag) = checked.split_at(checked.len() - TAG_LEN);
        if !auth.verify(signed, tag) {
            return Err(Error::DecodeAuth);
        }
        let stamp = self.stamp();
        if stamp.index >= FRAMES_PER_SLOT {
            return Err(Error::DecodeStamp);
        }
        let body = signed.get(HEADER_LEN..).ok_or(Error::DecodeTooShort)?;
        let (message, trailing) =
            postcard::take_from_bytes::<Message>(body).map_err(|_| Error::DecodeBody)?;
        if !trailing.is_empty() {
            return Err(Error::DecodeBody);
        }
        Ok(Frame {
            sender: self.sender(),
            stamp,
            message,
        })
    }
}

/// Decodes and authenticates one wire frame with `auth`, which must hold the key of the frame's
/// epoch (tools and tests; a robot uses [`crate::Link::accept`], which picks the key and adds the
/// replay window).
///
/// # Errors
/// The first check that fails, in the order of the module docs.
pub fn decode_frame(auth: &Authenticator, wire: &[u8]) -> Result<Frame, Error> {
    Received::parse(wire)?.verify(auth)
}
