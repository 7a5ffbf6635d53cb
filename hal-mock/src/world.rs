//! Devices as ports of a simulated world: between control steps the world writes what each
//! robot's sensors see into its ports and takes what its radio sent; during the step the robot's
//! firmware reads and writes the ports through the ordinary device traits.
//!
//! Ports are plain data and `Send`: a simulator can hand each robot's ports to a different
//! thread, step every robot in parallel, and exchange frames afterwards, deterministically.
//! A port whose `failed` flag is set answers every call with [`PortError`], as a dead device.

use std::collections::VecDeque;

use firmware_core::config::MAX_SIGHTINGS;
use firmware_core::hal::{Camera, Drive, Odometer, Radio, RangeSensor};
use firmware_core::motion::BodyCommand;
use firmware_core::sensors::{OdometryDelta, RangeScan, Sighting};
use protocol::RADIO_PAYLOAD_LEN;

/// The error of a port whose device the world has failed (a dead camera, an unplugged radio).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PortError;

impl std::fmt::Display for PortError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("device failed (simulated)")
    }
}

impl std::error::Error for PortError {}

/// A radio port: frames the world delivered, frames the robot sent.
#[derive(Debug, Clone, Default)]
pub struct RadioPort {
    /// Delivered to this robot, oldest first.
    pub inbox: VecDeque<Vec<u8>>,
    /// Sent by this robot since the world last drained it.
    pub outbox: Vec<Vec<u8>>,
    /// The radio is dead.
    pub failed: bool,
}

impl Radio for RadioPort {
    type Error = PortError;

    fn transmit(&mut self, frame: &[u8]) -> Result<(), PortError> {
        if self.failed {
            return Err(PortError);
        }
        self.outbox.push(frame.to_vec());
        Ok(())
    }

    fn receive(&mut self, buf: &mut [u8; RADIO_PAYLOAD_LEN]) -> Result<Option<usize>, PortError> {
        if self.failed {
            return Err(PortError);
        }
        while let Some(frame) = self.inbox.pop_front() {
            // The radio's payload is 32 bytes: a longer frame never arrives whole.
            if frame.len() <= RADIO_PAYLOAD_LEN {
                buf[..frame.len()].copy_from_slice(&frame);
                return Ok(Some(frame.len()));
            }
        }
        Ok(None)
    }
}

/// An odometer port: the world adds each physics step's measured motion; a read takes the sum.
#[derive(Debug, Clone, Copy, Default)]
pub struct OdometerPort {
    /// Motion measured since the last read, in the robot's frame at that read.
    pub pending: OdometryDelta,
    /// The odometer is dead.
    pub failed: bool,
}

impl OdometerPort {
    /// Composes one more measured increment (in the frame of the pose after `pending`) onto `pending`.
    pub fn accumulate(&mut self, step: OdometryDelta) {
        let p = self.pending;
        let (s, c) = p.dtheta.sin_cos();
        self.pending = OdometryDelta {
            dx: p.dx + c * step.dx - s * step.dy,
            dy: p.dy + s * step.dx + c * step.dy,
            dtheta: p.dtheta + step.dtheta,
        };
    }
}

impl Odometer for OdometerPort {
    type Error = PortError;

    fn read(&mut self) -> Result<OdometryDelta, PortError> {
        if self.failed {
            // The motion during the outage is lost, as it is with a real dead encoder.
            self.pending = OdometryDelta::ZERO;
            return Err(PortError);
        }
        Ok(std::mem::take(&mut self.pending))
    }
}

/// A camera port: the newest frame the world rendered, until it is read.
#[derive(Debug, Clone, Default)]
pub struct CameraPort {
    /// The newest frame not yet read.
    pub frame: Option<Vec<Sighting>>,
    /// The camera is dead (or dark).
    pub failed: bool,
}

impl Camera for CameraPort {
    type Error = PortError;

    fn read(
        &mut self,
        out: &mut heapless::Vec<Sighting, MAX_SIGHTINGS>,
    ) -> Result<bool, PortError> {
        out.clear();
        if self.failed {
            self.frame = None;
            return Err(PortError);
        }
        let Some(frame) = self.frame.take() else {
            return Ok(false);
        };
        for s in frame.into_iter().take(MAX_SIGHTINGS) {
            let _ = out.push(s);
        }
        Ok(true)
    }
}

/// A range-sensor port.
#[derive(Debug, Clone, Default)]
pub struct RangePort {
    /// The newest scan not yet read.
    pub scan: Option<RangeScan>,
    /// The sensor is dead.
    pub failed: bool,
}

impl RangeSensor for RangePort {
    type Error = PortError;

    fn read(&mut self, out: &mut RangeScan) -> Result<bool, PortError> {
        if self.failed {
            self.scan = None;
            return Err(PortError);
        }
        match self.scan.take() {
            Some(scan) => {
                *out = scan;
                Ok(true)
            }
            None => Ok(false),
        }
    }
}

/// A drive port: the last command, for the world to apply, and the bumpers the world presses.
#[derive(Debug, Clone, Copy, Default)]
pub struct DrivePort {
    /// The last command received.
    pub command: Option<BodyCommand>,
    /// A touch the world felt since the firmware last read the bumpers (latched until read).
    pub contact: Option<firmware_core::sensors::Contact>,
    /// The drive is dead: commands fail and the body stops.
    pub failed: bool,
}

impl Drive for DrivePort {
    type Error = PortError;

    fn command(&mut self, command: &BodyCommand) -> Result<(), PortError> {
        if self.failed {
            self.command = None;
            return Err(PortError);
        }
        self.command = Some(*command);
        Ok(())
    }

    fn contact(&mut self) -> Result<Option<firmware_core::sensors::Contact>, PortError> {
        if self.failed {
            self.contact = None;
            return Err(PortError);
        }
        Ok(self.contact.take())
    }
}
