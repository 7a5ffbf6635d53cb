//! Scripted devices: a list of expected calls with canned answers, checked as they happen, and a
//! `done()` that fails the test if any expectation was not met.
//!
//! Each mock is a cheap handle on shared state (as embedded-hal-mock's are): clone it, give one
//! clone to the code under test, keep the other to call `done()` on.
//!
//! ```
//! use firmware_core::hal::Odometer;
//! use firmware_core::sensors::OdometryDelta;
//! use hal_mock::scripted::{MockError, ScriptedOdometer};
//!
//! let step = OdometryDelta { dx: 0.1, dy: 0.0, dtheta: 0.0 };
//! let mut odometer = ScriptedOdometer::new([Ok(step), Err(MockError("encoder unplugged"))]);
//! let mut device = odometer.clone();
//! assert_eq!(device.read(), Ok(step));
//! assert!(device.read().is_err());
//! odometer.done();
//! ```

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};

use firmware_core::config::MAX_SIGHTINGS;
use firmware_core::hal::{Camera, Drive, Odometer, Radio, RangeSensor};
use firmware_core::motion::BodyCommand;
use firmware_core::sensors::{OdometryDelta, RangeScan, Sighting};
use protocol::RADIO_PAYLOAD_LEN;

/// The error every scripted device returns when told to: names what failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MockError(pub &'static str);

impl std::fmt::Display for MockError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "mock device error: {}", self.0)
    }
}

impl std::error::Error for MockError {}

impl embedded_io::Error for MockError {
    fn kind(&self) -> embedded_io::ErrorKind {
        embedded_io::ErrorKind::Other
    }
}

/// A queue of expectations shared by every clone of a mock.
#[derive(Debug)]
struct Script<E> {
    name: &'static str,
    queue: Arc<Mutex<VecDeque<E>>>,
}

impl<E> Clone for Script<E> {
    fn clone(&self) -> Self {
        Self {
            name: self.name,
            queue: Arc::clone(&self.queue),
        }
    }
}

impl<E: std::fmt::Debug> Script<E> {
    fn new(name: &'static str, expectations: impl IntoIterator<Item = E>) -> Self {
        Self {
            name,
            queue: Arc::new(Mutex::new(expectations.into_iter().collect())),
        }
    }

    fn lock(&self) -> MutexGuard<'_, VecDeque<E>> {
        // A test that panicked while holding the lock has already failed; keep its queue.
        self.queue.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn next(&self, call: &str) -> E {
        self.lock().pop_front().unwrap_or_else(|| {
            panic!(
                "{}: unexpected call {call}: the script is finished",
                self.name
            )
        })
    }

    fn push(&self, expectation: E) {
        self.lock().push_back(expectation);
    }

    fn done(&self) {
        let left = self.lock();
        assert!(
            left.is_empty(),
            "{}: {} expectation(s) not met: {:?}",
            self.name,
            left.len(),
            *left
        );
    }
}

/// One expected radio call.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RadioExpectation {
    /// `transmit` of a frame; `check` decides whether the frame is the expected one.
    Transmit(FrameCheck),
    /// `transmit`, answered with an error.
    TransmitError(MockError),
    /// `receive`, answered with this frame (`None`: nothing waiting).
    Receive(Option<Vec<u8>>),
    /// `receive`, answered with an error.
    ReceiveError(MockError),
}

/// What a scripted `transmit` accepts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FrameCheck {
    /// Exactly these bytes.
    Exactly(Vec<u8>),
    /// Any frame; it is recorded for the test to inspect ([`ScriptedRadio::transmitted`]).
    Any,
}

/// A scripted radio.
#[derive(Debug, Clone)]
pub struct ScriptedRadio {
    script: Script<RadioExpectation>,
    sent: Arc<Mutex<Vec<Vec<u8>>>>,
}

impl ScriptedRadio {
    /// A radio expecting these calls, in order.
    pub fn new(expectations: impl IntoIterator<Item = RadioExpectation>) -> Self {
        Self {
            script: Script::new("ScriptedRadio", expectations),
            sent: Arc::default(),
        }
    }

    /// Appends an expectation.
    pub fn expect(&self, expectation: RadioExpectation) {
        self.script.push(expectation);
    }

    /// Every frame transmitted so far.
    pub fn transmitted(&self) -> Vec<Vec<u8>> {
        self.sent.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// Panics unless every expectation was met.
    pub fn done(&self) {
        self.script.done();
    }
}

impl Radio for ScriptedRadio {
    type Error = MockError;

    fn transmit(&mut self, frame: &[u8]) -> Result<(), MockError> {
        match self.script.next("transmit") {
            RadioExpectation::Transmit(FrameCheck::Exactly(expected)) => {
                assert_eq!(
                    frame,
                    expected.as_slice(),
                    "ScriptedRadio: transmitted frame differs"
                );
            }
            RadioExpectation::Transmit(FrameCheck::Any) => {}
            RadioExpectation::TransmitError(e) => return Err(e),
            other => panic!("ScriptedRadio: transmit called, expected {other:?}"),
        }
        self.sent
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(frame.to_vec());
        Ok(())
    }

    fn receive(&mut self, buf: &mut [u8; RADIO_PAYLOAD_LEN]) -> Result<Option<usize>, MockError> {
        match self.script.next("receive") {
            RadioExpectation::Receive(None) => Ok(None),
            RadioExpectation::Receive(Some(frame)) => {
                assert!(
                    frame.len() <= RADIO_PAYLOAD_LEN,
                    "ScriptedRadio: scripted frame too long"
                );
                buf[..frame.len()].copy_from_slice(&frame);
                Ok(Some(frame.len()))
            }
            RadioExpectation::ReceiveError(e) => Err(e),
            other => panic!("ScriptedRadio: receive called, expected {other:?}"),
        }
    }
}

/// A scripted odometer: each `read` returns the next scripted answer.
#[derive(Debug, Clone)]
pub struct ScriptedOdometer {
    script: Script<Result<OdometryDelta, MockError>>,
}

impl ScriptedOdometer {
    /// An odometer answering these, in order.
    pub fn new(answers: impl IntoIterator<Item = Result<OdometryDelta, MockError>>) -> Self {
        Self {
            script: Script::new("ScriptedOdometer", answers),
        }
    }

    /// Panics unless every answer was read.
    pub fn done(&self) {
        self.script.done();
    }
}

impl Odometer for ScriptedOdometer {
    type Error = MockError;

    fn read(&mut self) -> Result<OdometryDelta, MockError> {
        self.script.next("read")
    }
}

/// A scripted camera: each `read` returns the next frame (`None`: no new frame) or error.
#[derive(Debug, Clone)]
pub struct ScriptedCamera {
    script: Script<Result<Option<Vec<Sighting>>, MockError>>,
}

impl ScriptedCamera {
    /// A camera answering these, in order.
    pub fn new(
        answers: impl IntoIterator<Item = Result<Option<Vec<Sighting>>, MockError>>,
    ) -> Self {
        Self {
            script: Script::new("ScriptedCamera", answers),
        }
    }

    /// Panics unless every answer was read.
    pub fn done(&self) {
        self.script.done();
    }
}

impl Camera for ScriptedCamera {
    type Error = MockError;

    fn read(
        &mut self,
        out: &mut heapless::Vec<Sighting, MAX_SIGHTINGS>,
    ) -> Result<bool, MockError> {
        out.clear();
        match self.script.next("read")? {
            None => Ok(false),
            Some(frame) => {
                for s in frame.into_iter().take(MAX_SIGHTINGS) {
                    let _ = out.push(s);
                }
                Ok(true)
            }
        }
    }
}

/// A scripted range sensor.
#[derive(Debug, Clone)]
pub struct ScriptedRangeSensor {
    script: Script<Result<Option<RangeScan>, MockError>>,
}

impl ScriptedRangeSensor {
    /// A sensor answering these, in order.
    pub fn new(answers: impl IntoIterator<Item = Result<Option<RangeScan>, MockError>>) -> Self {
        Self {
            script: Script::new("ScriptedRangeSensor", answers),
        }
    }

    /// Panics unless every answer was read.
    pub fn done(&self) {
        self.script.done();
    }
}

impl RangeSensor for ScriptedRangeSensor {
    type Error = MockError;

    fn read(&mut self, out: &mut RangeScan) -> Result<bool, MockError> {
        match self.script.next("read")? {
            None => Ok(false),
            Some(scan) => {
                *out = scan;
                Ok(true)
            }
        }
    }
}

/// One expected serial call.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SerialExpectation {
    /// These bytes arrive; `read` hands them out (over as many calls as the caller's buffer needs).
    Read(Vec<u8>),
    /// A `read` fails.
    ReadError(MockError),
    /// The firmware writes exactly these bytes (over any number of `write` calls).
    Write(Vec<u8>),
}

/// A scripted `embedded-io` serial port (a UART).
#[derive(Debug, Clone)]
pub struct ScriptedSerial {
    script: Script<SerialExpectation>,
}

impl ScriptedSerial {
    /// A port expecting these, in order.
    pub fn new(expectations: impl IntoIterator<Item = SerialExpectation>) -> Self {
        Self {
            script: Script::new("ScriptedSerial", expectations),
        }
    }

    /// Panics unless every expectation was met.
    pub fn done(&self) {
        self.script.done();
    }
}

impl embedded_io::ErrorType for ScriptedSerial {
    type Error = MockError;
}

impl embedded_io::ReadReady for ScriptedSerial {
    fn read_ready(&mut self) -> Result<bool, MockError> {
        Ok(matches!(
            self.script.lock().front(),
            Some(SerialExpectation::Read(_) | SerialExpectation::ReadError(_))
        ))
    }
}

impl embedded_io::Read for ScriptedSerial {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, MockError> {
        let mut queue = self.script.lock();
        match queue.front_mut() {
            Some(SerialExpectation::Read(bytes)) => {
                let n = bytes.len().min(buf.len());
                buf[..n].copy_from_slice(&bytes[..n]);
                bytes.drain(..n);
                if bytes.is_empty() {
                    queue.pop_front();
                }
                Ok(n)
            }
            Some(SerialExpectation::ReadError(e)) => {
                let e = *e;
                queue.pop_front();
                Err(e)
            }
            other => panic!("ScriptedSerial: read called, expected {other:?}"),
        }
    }
}

impl embedded_io::Write for ScriptedSerial {
    fn write(&mut self, buf: &[u8]) -> Result<usize, MockError> {
        let mut queue = self.script.lock();
        match queue.front_mut() {
            Some(SerialExpectation::Write(expected)) => {
                let n = expected.len().min(buf.len());
                assert_eq!(
                    &buf[..n],
                    &expected[..n],
                    "ScriptedSerial: written bytes differ"
                );
                expected.drain(..n);
                if expected.is_empty() {
                    queue.pop_front();
                }
                Ok(n)
            }
            other => panic!("ScriptedSerial: write called, expected {other:?}"),
        }
    }

    fn flush(&mut self) -> Result<(), MockError> {
        Ok(())
    }
}

/// A scripted drive: records every command; each call is answered by the next scripted result
/// (`Ok` once the script is exhausted, so a test can script only the failures it cares about).
#[derive(Debug, Clone)]
pub struct ScriptedDrive {
    answers: Script<Result<(), MockError>>,
    commands: Arc<Mutex<Vec<BodyCommand>>>,
}

impl ScriptedDrive {
    /// A drive answering these, then `Ok`.
    pub fn new(answers: impl IntoIterator<Item = Result<(), MockError>>) -> Self {
        Self {
            answers: Script::new("ScriptedDrive", answers),
            commands: Arc::default(),
        }
    }

    /// Every command received so far.
    pub fn commands(&self) -> Vec<BodyCommand> {
        self.commands
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Panics unless every scripted answer was given.
    pub fn done(&self) {
        self.answers.done();
    }
}

impl Drive for ScriptedDrive {
    type Error = MockError;

    fn command(&mut self, command: &BodyCommand) -> Result<(), MockError> {
        self.commands
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(*command);
        self.answers.lock().pop_front().unwrap_or(Ok(()))
    }
}
