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

pub use auth::{
    Authenticator, EPOCH_KEY_LABEL, FRAMES_PER_SLOT, REPLAY_WINDOW, ReplayWindow, Stamp, TAG_LEN,
    TeamKey, epoch_key,
};
pub use error::Error;
pub use frame::{
    Frame, MAX_FRAME_LEN, PROTOCOL_VERSION, RADIO_PAYLOAD_LEN, Received, decode_frame,
    encode_frame, wire_len,
};
pub use link::{Link, RxStats};
pub use message::{
    Body, EVENT_MAX_BODY_LEN, EventKind, FormationCommand, FormationOffsets, Heartbeat, Message,
    OFFSETS_PER_MESSAGE, Offset, Placement, PoseBroadcast, PoseUncertainty, Role, Shape, SlotClaim,
};
pub use stream::{Feed, FrameAccumulator};
pub use units::{
    Alpha, Angle, Coord, Correlation, EPOCH_SLOTS, Gain, Length, OutOfRange, Period, Radius,
    RobotId, Sigma, Slot, Speed, TopSpeed, Validity,
};
