//! The QEMU board's devices: ports of the on-chip [`crate::world`].
//!
//! The mps2-an386 has no radio, camera, encoders or motors, so each device trait of
//! `firmware_core::hal` is implemented by a port, plain data that the world fills between control
//! steps (what the sensors see, the frames the others sent) and empties after (the drive command,
//! the frames this robot sent). During the step the firmware reads and writes the ports through the
//! same traits a real board implements with `firmware_core::drivers` (see the README's real-board
//! section). Ports never fail: fault injection is hal-mock's job on the host.

use core::convert::Infallible;
use firmware_core::config::{MAX_FRAMES_PER_STEP, MAX_SCAN_BEAMS, MAX_SIGHTINGS};
use firmware_core::controller::{MAX_TX_PER_STEP, RadioPayload};
use firmware_core::hal::{Camera, Drive, Odometer, Radio, RangeSensor};
use firmware_core::motion::BodyCommand;
use firmware_core::sensors::{OdometryDelta, RangeScan, Sighting};
use protocol::RADIO_PAYLOAD_LEN;

/// A radio port: frames the world delivered, frames the robot sent.
#[derive(Debug, Default)]
pub struct RadioPort {
    /// Delivered to this robot, oldest first.
    pub inbox: heapless::Deque<RadioPayload, MAX_FRAMES_PER_STEP>,
    /// Sent by this robot since the world last took them.
    pub outbox: heapless::Vec<RadioPayload, MAX_TX_PER_STEP>,
}

impl Radio for RadioPort {
    type Error = Infallible;

    fn transmit(&mut self, frame: &[u8]) -> Result<(), Infallible> {
        if let Some(p) = RadioPayload::new(frame) {
            // A full outbox loses the frame, as a radio's full FIFO does.
            let _ = self.outbox.push(p);
        }
        Ok(())
    }

    fn receive(&mut self, buf: &mut [u8; RADIO_PAYLOAD_LEN]) -> Result<Option<usize>, Infallible> {
        let Some(p) = self.inbox.pop_front() else {
            return Ok(None);
        };
        let bytes = p.as_bytes();
        buf[..bytes.len()].copy_from_slice(bytes);
        Ok(Some(bytes.len()))
    }
}

/// An odometer port: the motion the world measured since the last read.
#[derive(Debug, Default)]
pub struct OdometerPort {
    /// Measured motion not yet read.
    pub pending: OdometryDelta,
}

impl Odometer for OdometerPort {
    type Error = Infallible;

    fn read(&mut self) -> Result<OdometryDelta, Infallible> {
        Ok(core::mem::take(&mut self.pending))
    }
}

/// A camera port: the newest frame's sightings, until read.
#[derive(Debug, Default)]
pub struct CameraPort {
    /// The newest frame not yet read.
    pub frame: Option<heapless::Vec<Sighting, MAX_SIGHTINGS>>,
}

impl Camera for CameraPort {
    type Error = Infallible;

    fn read(
        &mut self,
        out: &mut heapless::Vec<Sighting, MAX_SIGHTINGS>,
    ) -> Result<bool, Infallible> {
        out.clear();
        match self.frame.take() {
            Some(frame) => {
                *out = frame;
                Ok(true)
            }
            None => Ok(false),
        }
    }
}

/// A laser port: the newest scan, until read, in whole millimetres (as laser rangefinders
/// report them; half the RAM of the `f32` ranges the firmware reads).
#[derive(Debug, Default)]
pub struct RangePort {
    angle_min: f32,
    angle_increment: f32,
    max_range: f32,
    ranges_mm: heapless::Vec<u16, MAX_SCAN_BEAMS>,
    fresh: bool,
}

/// A return the port cannot hold (NaN, negative, beyond 65.5 m): read back as NaN.
const NO_RETURN: u16 = u16::MAX;

impl RangePort {
    /// Takes a new scan (rounded to millimetres).
    pub fn load(&mut self, scan: &RangeScan) {
        self.angle_min = scan.angle_min;
        self.angle_increment = scan.angle_increment;
        self.max_range = scan.max_range;
        self.ranges_mm.clear();
        for &r in &scan.ranges {
            let mm = r * 1000.0 + 0.5;
            let code = if mm >= 0.0 && mm < NO_RETURN as f32 {
                mm as u16
            } else {
                NO_RETURN
            };
            let _ = self.ranges_mm.push(code);
        }
        self.fresh = true;
    }
}

impl RangeSensor for RangePort {
    type Error = Infallible;

    fn read(&mut self, out: &mut RangeScan) -> Result<bool, Infallible> {
        if !self.fresh {
            return Ok(false);
        }
        self.fresh = false;
        *out = RangeScan::new(self.angle_min, self.angle_increment, self.max_range);
        for &mm in &self.ranges_mm {
            let r = if mm == NO_RETURN {
                f32::NAN
            } else {
                mm as f32 * 1e-3
            };
            let _ = out.ranges.push(r);
        }
        Ok(true)
    }
}

/// A drive port: the last command, for the world to apply.
#[derive(Debug, Default)]
pub struct DrivePort {
    /// The last command.
    pub command: Option<BodyCommand>,
}

impl Drive for DrivePort {
    type Error = Infallible;

    fn command(&mut self, command: &BodyCommand) -> Result<(), Infallible> {
        self.command = Some(*command);
        Ok(())
    }
}

/// The robot's range sensor: the laser port, or, in the laser-less image (without this crate's
/// `laser` feature), none.
#[cfg(feature = "laser")]
pub type RangeDevice = RangePort;
/// The robot's range sensor: the laser port, or, in the laser-less image (without this crate's
/// `laser` feature), none.
#[cfg(not(feature = "laser"))]
pub type RangeDevice = firmware_core::hal::NotFitted;

/// The Runner of one robot on this board's ports, with `N` particles.
pub type PortRunner<const N: usize> =
    firmware_core::hal::Runner<RadioPort, OdometerPort, CameraPort, RangeDevice, DrivePort, N>;
