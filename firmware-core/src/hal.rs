//! The device traits, and the [`Runner`] that connects them to the [`Controller`]: the few methods the core needs of each device, each with its own error
//! type (smoltcp's `phy::Device`, embassy's driver traits). Implemented by the drivers in
//! [`crate::drivers`] on real hardware and by `hal-mock` on the host.
//!
//! Every method is non-blocking: it returns what is there now. A device that fails returns its
//! error; the runner counts it and carries on without that device for the step.

use crate::config::{MAX_FRAMES_PER_STEP, MAX_SIGHTINGS};
use crate::controller::{ConfigError, Controller, ControllerConfig, Inputs, Outputs, RadioPayload};
use crate::inplace::init_fields;
use crate::motion::BodyCommand;
use crate::sensors::{Contact, OdometryDelta, RangeScan, Sighting};
use crate::time::Instant;
use core::mem::MaybeUninit;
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

/// The body's actuators.
pub trait Drive {
    /// What can go wrong.
    type Error: core::fmt::Debug;

    /// Applies a command (already within the body's limits).
    ///
    /// # Errors
    /// The device's error; the body keeps its previous command or stops, as the hardware does.
    fn command(&mut self, command: &BodyCommand) -> Result<(), Self::Error>;

    /// A touch felt since the previous call, if any: the bumpers a mobile base reports with its
    /// motor state (a Pioneer's base sends its bumper segments and stall flags in every status
    /// packet, beside the odometry). Bases without bumpers keep the default, which never feels
    /// one.
    ///
    /// # Errors
    /// The device's error (no contact is known for the step).
    fn contact(&mut self) -> Result<Option<Contact>, Self::Error> {
        Ok(None)
    }
}

/// A device the robot does not have (a dependent robot's laser): never has a reading.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NotFitted;

impl RangeSensor for NotFitted {
    type Error = core::convert::Infallible;
    fn read(&mut self, _: &mut RangeScan) -> Result<bool, Self::Error> {
        Ok(false)
    }
}

impl Camera for NotFitted {
    type Error = core::convert::Infallible;
    fn read(
        &mut self,
        out: &mut heapless::Vec<Sighting, MAX_SIGHTINGS>,
    ) -> Result<bool, Self::Error> {
        out.clear();
        Ok(false)
    }
}

/// Device errors the runner has counted. A failing device degrades the robot, never stops it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DeviceStats {
    /// Odometer reads that failed (the step runs without prediction).
    pub odometer_errors: u32,
    /// Camera reads that failed (no sightings: q falls).
    pub camera_errors: u32,
    /// Range-sensor reads that failed (no scan obstacles this step).
    pub range_errors: u32,
    /// Radio receives that failed.
    pub radio_receive_errors: u32,
    /// Radio transmits that failed (the frame is lost).
    pub radio_transmit_errors: u32,
    /// Drive commands that failed.
    pub drive_errors: u32,
}

/// Connects the devices to a [`Controller`]: each [`Runner::poll`] reads every device, steps the
/// Controller, and writes the drive command and the frames.
#[derive(Debug)]
pub struct Runner<R, O, C, S, D, const N: usize> {
    /// The firmware.
    pub controller: Controller<N>,
    /// The radio.
    pub radio: R,
    /// The odometer.
    pub odometer: O,
    /// The camera.
    pub camera: C,
    /// The range sensor ([`NotFitted`] if none; built without the `laser` feature, a scan it
    /// gives is refused and counted, [`ControllerStats::scans_refused`]).
    ///
    /// [`ControllerStats::scans_refused`]: crate::controller::ControllerStats::scans_refused
    pub range: S,
    /// The drive.
    pub drive: D,
    stats: DeviceStats,
    sightings: heapless::Vec<Sighting, MAX_SIGHTINGS>,
    scan: RangeScan,
    frames: heapless::Vec<RadioPayload, MAX_FRAMES_PER_STEP>,
}

impl<R, O, C, S, D, const N: usize> Runner<R, O, C, S, D, N>
where
    R: Radio,
    O: Odometer,
    C: Camera,
    S: RangeSensor,
    D: Drive,
{
    /// A runner of `controller` on these devices.
    pub fn new(
        controller: Controller<N>,
        radio: R,
        odometer: O,
        camera: C,
        range: S,
        drive: D,
    ) -> Self {
        Self {
            controller,
            radio,
            odometer,
            camera,
            range,
            drive,
            stats: DeviceStats::default(),
            sightings: heapless::Vec::new(),
            scan: RangeScan::new(0.0, 0.0, 0.0),
            frames: heapless::Vec::new(),
        }
    }

    /// A runner of a Controller configured by `config` on these devices, built in `slot`
    /// (typically a `static`): [`Controller::init_in`] for the Runner, so that a
    /// microcontroller's boot needs no stack for a copy of either. Returns the Runner in the
    /// slot.
    ///
    /// # Errors
    /// As [`Controller::new`]; the slot is left uninitialised.
    pub fn init_in(
        slot: &mut MaybeUninit<Self>,
        config: ControllerConfig,
        radio: R,
        odometer: O,
        camera: C,
        range: S,
        drive: D,
    ) -> Result<&mut Self, ConfigError> {
        Ok(init_fields!(slot; Self {
            controller => |place| Controller::init_in(place, config)?;
            radio = radio;
            odometer = odometer;
            camera = camera;
            range = range;
            drive = drive;
            stats = DeviceStats::default();
            sightings = heapless::Vec::new();
            scan = RangeScan::new(0.0, 0.0, 0.0);
            frames = heapless::Vec::new();
        }))
    }

    /// The device errors counted so far.
    pub fn stats(&self) -> &DeviceStats {
        &self.stats
    }

    /// One control step at `now`. Returns the Controller's outputs (call again by
    /// `next_step_at`).
    pub fn poll(&mut self, now: Instant) -> Outputs {
        self.poll_tracked(now, None)
    }

    /// [`Runner::poll`] for a robot whose pose comes from an external tracker (motion capture,
    /// UWB: [`crate::controller::Localization::External`]): `pose` is the tracker's reading.
    pub fn poll_tracked(&mut self, now: Instant, pose: Option<crate::geometry::Pose>) -> Outputs {
        let count = |c: &mut u32| *c = c.saturating_add(1);
        let odometry = match self.odometer.read() {
            Ok(d) => Some(d),
            Err(_) => {
                count(&mut self.stats.odometer_errors);
                None
            }
        };
        let fresh_camera = match self.camera.read(&mut self.sightings) {
            Ok(fresh) => fresh,
            Err(_) => {
                count(&mut self.stats.camera_errors);
                false
            }
        };
        let fresh_scan = match self.range.read(&mut self.scan) {
            Ok(fresh) => fresh,
            Err(_) => {
                count(&mut self.stats.range_errors);
                false
            }
        };
        self.frames.clear();
        while !self.frames.is_full() {
            let mut buf = [0u8; RADIO_PAYLOAD_LEN];
            match self.radio.receive(&mut buf) {
                Ok(Some(n)) => {
                    if let Some(p) = buf.get(..n).and_then(RadioPayload::new) {
                        let _ = self.frames.push(p);
                    }
                }
                Ok(None) => break,
                Err(_) => {
                    count(&mut self.stats.radio_receive_errors);
                    break;
                }
            }
        }
        let contact = match self.drive.contact() {
            Ok(c) => c,
            Err(_) => {
                count(&mut self.stats.drive_errors);
                None
            }
        };
        let inputs = Inputs {
            contact,
            odometry,
            sightings: fresh_camera.then_some(self.sightings.as_slice()),
            scan: fresh_scan.then_some(&self.scan),
            frames: &self.frames,
            external_pose: pose,
        };
        let out = self.controller.step(now, &inputs);
        if self.drive.command(&out.command).is_err() {
            count(&mut self.stats.drive_errors);
        }
        for frame in &out.transmit {
            if self.radio.transmit(frame.as_bytes()).is_err() {
                count(&mut self.stats.radio_transmit_errors);
            }
        }
        out
    }
}
