//! The device traits: the few methods the core needs of each device, each with its own error
//! type (smoltcp's `phy::Device`, embassy's driver traits). Implemented by the drivers in
//! [`crate::drivers`] on real hardware and by `hal-mock` on the host.
//!
//! Every method is non-blocking: it returns what is there now. A device that fails returns its
//! error; the runner counts it and carries on without that device for the step.

use crate::config::MAX_SIGHTINGS;
use crate::sensors::{OdometryDelta, RangeScan, Sighting};
use protocol::RADIO_PAYLOAD_LEN;

/// A broadcast radio carrying protocol frames.
pub trait Radio {
    /// What can go wrong.
    type Error: core::fmt::Debug;

    /// Sends one wire frame (at most [`RADIO_PAYLOAD_LEN`] bytes) to every teammate in range.
    ///
    /// # Errors
    /// The device's error; the frame is lost.
    fn transmit(&mut self, frame: &[u8]) -> Result<(), Self::Error>;

    /// The next received frame, copied into `buf`: its length, or `None` when nothing is waiting.
    ///
    /// # Errors
    /// The device's error.
    fn receive(&mut self, buf: &mut [u8; RADIO_PAYLOAD_LEN]) -> Result<Option<usize>, Self::Error>;
}

/// Wheel or leg odometry.
pub trait Odometer {
    /// What can go wrong.
    type Error: core::fmt::Debug;

    /// The motion since the previous call.
    ///
    /// # Errors
    /// The device's error; the motion since the previous call is then unknown.
    fn read(&mut self) -> Result<OdometryDelta, Self::Error>;
}

/// A camera that recognises markers.
pub trait Camera {
    /// What can go wrong.
    type Error: core::fmt::Debug;

    /// The sightings of the newest camera frame since the previous call, into `out` (cleared
    /// first). Returns whether a new frame arrived; `false` leaves `out` empty.
    ///
    /// # Errors
    /// The device's error.
    fn read(
        &mut self,
        out: &mut heapless::Vec<Sighting, MAX_SIGHTINGS>,
    ) -> Result<bool, Self::Error>;
}

/// A range sensor (a laser rangefinder).
pub trait RangeSensor {
    /// What can go wrong.
    type Error: core::fmt::Debug;

    /// The newest scan since the previous call, into `out`. Returns whether there was one.
    ///
    /// # Errors
    /// The device's error.
    fn read(&mut self, out: &mut RangeScan) -> Result<bool, Self::Error>;
}
