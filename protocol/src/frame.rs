//! Framing: version, header, postcard body, truncated MAC and CRC, COBS-encoded, 0x00-delimited.
//!
//! ```text
//! raw  = version:1 | sender:1 | seq:4 (LE) | body:1..=18 (postcard Message) | mac:4 | crc:2 (LE)
//! mac  = AES-128-CMAC(team key, version | sender | seq | body), first 4 bytes
//! crc  = CRC-16/IBM-3740 (CCITT-FALSE) of version .. mac
//! wire = COBS(raw) | 0x00
//! ```
//!
//! Decoding checks, in order and each before the next is attempted: the COBS framing and length,
//! the version, the CRC (random corruption), the MAC (strangers), and only then parses the body.
//! Once a frame has passed those checks no step can panic; nothing before them can either.

use crate::auth::{Authenticator, TAG_LEN};
use crate::error::Error;
use crate::message::Message;
use crate::units::RobotId;

/// The version byte this build speaks.
pub const PROTOCOL_VERSION: u8 = 1;

/// The radio payload every wire frame must fit: nRF24L01+ and Crazyflie CRTP class.
pub const RADIO_PAYLOAD_LEN: usize = 32;

/// Bytes of header: version, sender and sequence number.
pub const HEADER_LEN: usize = 1 + 1 + 4;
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
    /// The sender's sequence number.
    pub seq: u32,
    /// What it says.
    pub message: Message,
}

/// Encodes `message` from `sender` with sequence number `seq` into `out`, delimiter included.
///
/// Returns the wire bytes, a prefix of `out`. Callers normally use [`crate::Link::encode`],
/// which owns the sequence numbers.
///
/// # Errors
/// [`Error::EncodeBufferTooSmall`] if `out` is shorter than the frame ([`MAX_FRAME_LEN`] always
/// suffices).
pub fn encode_frame<'o>(
    auth: &Authenticator,
    sender: RobotId,
    seq: u32,
    message: &Message,
    out: &'o mut [u8],
) -> Result<&'o [u8], Error> {
    let mut raw = [0u8; MAX_RAW_LEN];
    let (header, rest) = raw.split_at_mut(HEADER_LEN);
    header[0] = PROTOCOL_VERSION;
    header[1] = sender.0;
    header[2..].copy_from_slice(&seq.to_le_bytes());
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

/// Decodes and authenticates one wire frame (with or without its 0x00 delimiter).
///
/// This checks everything but freshness; [`crate::Link::accept`] adds the replay window.
///
/// # Errors
/// The first check that fails, in the order of the module docs.
pub fn decode_frame(auth: &Authenticator, wire: &[u8]) -> Result<Frame, Error> {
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
    let raw = raw.get(..report.frame_size()).ok_or(Error::DecodeCobs)?;
    if raw.len() < RAW_OVERHEAD + 1 {
        return Err(Error::DecodeTooShort);
    }
    let version = raw[0];
    if version != PROTOCOL_VERSION {
        return Err(Error::DecodeVersion(version));
    }
    let (checked, crc) = raw.split_at(raw.len() - CRC_LEN);
    if CRC.checksum(checked).to_le_bytes() != crc {
        return Err(Error::DecodeCrc);
    }
    let (signed, tag) = checked.split_at(checked.len() - TAG_LEN);
    if !auth.verify(signed, tag) {
        return Err(Error::DecodeAuth);
    }
    let (header, body) = signed.split_at(HEADER_LEN);
    let sender = RobotId(header[1]);
    let seq = u32::from_le_bytes([header[2], header[3], header[4], header[5]]);
    let (message, trailing) =
        postcard::take_from_bytes::<Message>(body).map_err(|_| Error::DecodeBody)?;
    if !trailing.is_empty() {
        return Err(Error::DecodeBody);
    }
    Ok(Frame {
        sender,
        seq,
        message,
    })
}
