#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
#![doc = include_str!("../README.md")]

pub mod auth;
pub mod error;
pub mod frame;
pub mod link;
pub mod message;
pub mod stream;
pub mod units;

pub use auth::{Authenticator, REPLAY_WINDOW, ReplayWindow, TAG_LEN, TeamKey};
pub use error::Error;
pub use frame::{
    Frame, MAX_FRAME_LEN, PROTOCOL_VERSION, RADIO_PAYLOAD_LEN, decode_frame, encode_frame, wire_len,
};
pub use link::{Link, RxStats};
pub use message::{
    Body, EventKind, FormationCommand, FormationOffsets, Heartbeat, Message, OFFSETS_PER_MESSAGE,
    Offset, PoseBroadcast, PoseUncertainty, Role, Shape, SlotClaim, TeamEvent,
};
pub use stream::{Feed, FrameAccumulator};
pub use units::{
    Alpha, Angle, Coord, Correlation, Gain, Length, OutOfRange, Period, RobotId, Sigma, Slot,
    Speed, Validity,
};
