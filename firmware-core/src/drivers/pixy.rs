//! A Pixy (CMUcam5) class smart camera on a UART: colour blobs in, marker sightings out.
//!
//! The camera finds blobs of trained colours itself and streams them in its serial block format
//! (little-endian 16-bit words):
//!
//! ```text
//! frame  = 0xaa55 block+            (a frame starts with two sync words: 0xaa55 then the block's sync)
//! block  = sync checksum signature x y width height [angle]
//! sync   = 0xaa55 (single-colour block) | 0xaa56 (colour-code block, which adds the angle word)
//! checksum = wrapping 16-bit sum of the words after it
//! ```
//!
//! Colour-code blocks are sequences of colour stripes: exactly the paper's *sequenced-colour
//! markers*, recognisable far away; plain blocks are its *single-colour markers*. A
//! [`CameraCalibration`] maps each trained signature to the robot (or landmark) that carries it
//! and turns a blob into range (pinhole model from the marker's known height) and bearing.

use crate::config::MAX_SIGHTINGS;
use crate::sensors::{MarkerKind, Sighting, SightingTarget};

const SYNC: u16 = 0xaa55;
const SYNC_CC: u16 = 0xaa56;

/// One blob as the camera reports it, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Blob {
    /// The trained signature (1-7), or for a colour code its octal stripe sequence.
    pub signature: u16,
    /// A colour-code (sequenced-colour) block.
    pub colour_code: bool,
    /// Centre, pixels from the left.
    pub x: u16,
    /// Centre, pixels from the top.
    pub y: u16,
    /// Width, pixels.
    pub width: u16,
    /// Height, pixels.
    pub height: u16,
    /// Colour codes only: the code's angle in the image, degrees.
    pub angle: i16,
}

/// What the parser found in a byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParseEvent {
    /// A new camera frame starts: the previous frame's blobs are complete.
    FrameStart,
    /// A blob with a correct checksum.
    Blob(Blob),
    /// A block whose checksum failed: dropped.
    ChecksumError,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Looking for two sync words in a row, byte by byte (the stream may start mid-word).
    Hunt,
    /// Reading a block's words; `colour_code` says how many.
    Block { colour_code: bool, len: u8 },
    /// After a block: the next block's sync, or the end of the frame.
    AfterBlock,
    /// After a sync that may start a new frame: a second sync, or the next block's checksum.
    AfterSync,
}

/// A byte-at-a-time parser of the camera's block stream: no allocation, resynchronises after
/// garbage or a lost byte.
#[derive(Debug, Clone)]
pub struct BlobParser {
    state: State,
    /// Bytes of a word in progress (words are little-endian pairs).
    low: Option<u8>,
    /// Hunt: the last two words seen, as a sliding window of bytes.
    window: u32,
    words: [u16; 7],
}

impl Default for BlobParser {
    fn default() -> Self {
        Self::new()
    }
}

impl BlobParser {
    /// A parser hunting for the first frame.
    pub const fn new() -> Self {
        Self {
            state: State::Hunt,
            low: None,
            window: 0,
            words: [0; 7],
        }
    }

    /// Feeds one byte.
    pub fn feed(&mut self, byte: u8) -> Option<ParseEvent> {
        if self.state == State::Hunt {
            // Slide over bytes, so that a stream starting on an odd byte still syncs.
            self.window = (self.window << 8) | byte as u32;
            let first = (self.window >> 16) as u16;
            let second = self.window as u16;
            let le = |w: u16| w.swap_bytes(); // the window holds bytes in arrival order
            if le(first) == SYNC && (le(second) == SYNC || le(second) == SYNC_CC) {
                self.state = State::Block {
                    colour_code: le(second) == SYNC_CC,
                    len: 0,
                };
                self.window = 0;
                self.low = None;
                return Some(ParseEvent::FrameStart);
            }
            return None;
        }
        let Some(low) = self.low.take() else {
            self.low = Some(byte);
            return None;
        };
        self.word(u16::from_le_bytes([low, byte]))
    }

    fn word(&mut self, w: u16) -> Option<ParseEvent> {
        match self.state {
            State::Hunt => None,
            State::AfterBlock => {
                self.state = match w {
                    SYNC => State::AfterSync,
                    SYNC_CC => State::Block {
                        colour_code: true,
                        len: 0,
                    },
                    _ => State::Hunt, // end of data (0x0000) or lost sync
                };
                None
            }
            State::AfterSync => match w {
                SYNC | SYNC_CC => {
                    self.state = State::Block {
                        colour_code: w == SYNC_CC,
                        len: 0,
                    };
                    Some(ParseEvent::FrameStart)
                }
                checksum => {
                    self.words[0] = checksum;
                    self.state = State::Block {
                        colour_code: false,
                        len: 1,
                    };
                    None
                }
            },
            State::Block { colour_code, len } => {
                let slot = self.words.get_mut(len as usize)?;
                *slot = w;
                let len = len + 1;
                let needed = if colour_code { 7 } else { 6 };
                if len < needed {
                    self.state = State::Block { colour_code, len };
                    return None;
                }
                self.state = State::AfterBlock;
                let data = &self.words[1..needed as usize];
                let sum = data.iter().fold(0u16, |s, &w| s.wrapping_add(w));
                if sum != self.words[0] {
                    return Some(ParseEvent::ChecksumError);
                }
                Some(ParseEvent::Blob(Blob {
                    signature: self.words[1],
                    colour_code,
                    x: self.words[2],
                    y: self.words[3],
                    width: self.words[4],
                    height: self.words[5],
                    angle: if colour_code { self.words[6] as i16 } else { 0 },
                }))
            }
        }
    }
}

/// One trained signature and what it marks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerSignature {
    /// The camera's signature number (or colour code).
    pub signature: u16,
    /// A colour-code (sequenced-colour) block rather than a plain one.
    pub colour_code: bool,
    /// Whose marker it is.
    pub target: SightingTarget,
    /// Physical height of the marker, metres (for range from apparent size).
    pub height_m: f32,
}

/// Turns blobs into sightings: the camera's optics and the table of trained markers.
#[derive(Debug, Clone)]
pub struct CameraCalibration {
    /// Image width, pixels (320 for a Pixy).
    pub image_width_px: u16,
    /// Horizontal field of view, radians (75° for a Pixy).
    pub horizontal_fov_rad: f32,
    /// Longest range at which single-colour markers are recognised reliably, metres.
    pub single_colour_max_range_m: f32,
    /// Longest range for sequenced-colour markers, metres.
    pub sequenced_max_range_m: f32,
    /// The trained markers.
    pub markers: heapless::Vec<MarkerSignature, 8>,
    focal_px: f32,
}

impl CameraCalibration {
    /// Returns `None` for a zero width or a field of view outside (0, π).
    pub fn new(
        image_width_px: u16,
        horizontal_fov_rad: f32,
        single_colour_max_range_m: f32,
        sequenced_max_range_m: f32,
        markers: heapless::Vec<MarkerSignature, 8>,
    ) -> Option<Self> {
        let fov_ok = horizontal_fov_rad > 0.0 && horizontal_fov_rad < core::f32::consts::PI;
        if image_width_px == 0 || !fov_ok {
            return None;
        }
        let (sin, cos) = crate::fastmath::sin_cos(0.5 * horizontal_fov_rad);
        let focal_px = 0.5 * image_width_px as f32 * cos / sin; // over tan(fov/2)
        Some(Self {
            image_width_px,
            horizontal_fov_rad,
            single_colour_max_range_m,
            sequenced_max_range_m,
            markers,
            focal_px,
        })
    }

    /// The focal length in pixels implied by the width and field of view.
    pub fn focal_px(&self) -> f32 {
        self.focal_px
    }
}

/// The sighting a blob stands for: `None` for an untrained signature, a degenerate blob, or a
/// marker beyond the range at which its kind is recognised.
///
/// Range is `focal · height / height_px` (pinhole); bearing `atan((centre - x) / focal)`,
/// positive to the left. Sequenced-colour markers give range only, as in the paper.
pub fn blob_to_sighting(calibration: &CameraCalibration, blob: &Blob) -> Option<Sighting> {
    let marker = calibration
        .markers
        .iter()
        .find(|m| m.signature == blob.signature && m.colour_code == blob.colour_code)?;
    if blob.height == 0 || blob.x > calibration.image_width_px {
        return None;
    }
    let f = calibration.focal_px;
    let range_m = f * marker.height_m / blob.height as f32;
    let centre = 0.5 * calibration.image_width_px as f32;
    let (kind, max_range) = match (marker.target, blob.colour_code) {
        (SightingTarget::Landmark(_), _) => {
            (MarkerKind::Landmark, calibration.sequenced_max_range_m)
        }
        (SightingTarget::Robot(_), true) => (
            MarkerKind::SequencedColour,
            calibration.sequenced_max_range_m,
        ),
        (SightingTarget::Robot(_), false) => (
            MarkerKind::SingleColour,
            calibration.single_colour_max_range_m,
        ),
    };
    let bearing = crate::fastmath::atan2(centre - blob.x as f32, f); // f > 0: atan of the ratio
    let sighting = Sighting {
        target: marker.target,
        kind,
        range_m,
        bearing_rad: (kind != MarkerKind::SequencedColour).then_some(bearing),
    };
    (sighting.is_valid() && range_m <= max_range).then_some(sighting)
}

/// A camera error: the serial link failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixyError<E> {
    /// The UART reported an error.
    Serial(E),
}

impl<E: core::fmt::Debug> core::fmt::Display for PixyError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let PixyError::Serial(e) = self;
        write!(f, "camera serial link: {e:?}")
    }
}

impl<E: core::fmt::Debug> core::error::Error for PixyError<E> {}

/// The camera on a UART: reads what has arrived, without blocking, and keeps the sightings of
/// the last complete frame.
#[derive(Debug)]
pub struct PixyCamera<S> {
    serial: S,
    parser: BlobParser,
    calibration: CameraCalibration,
    partial: heapless::Vec<Sighting, MAX_SIGHTINGS>,
    complete: heapless::Vec<Sighting, MAX_SIGHTINGS>,
    in_frame: bool,
    fresh: bool,
    checksum_errors: u32,
}

impl<S: embedded_io::Read + embedded_io::ReadReady> PixyCamera<S> {
    /// A camera on `serial`.
    pub fn new(serial: S, calibration: CameraCalibration) -> Self {
        Self {
            serial,
            parser: BlobParser::new(),
            calibration,
            partial: heapless::Vec::new(),
            complete: heapless::Vec::new(),
            in_frame: false,
            fresh: false,
            checksum_errors: 0,
        }
    }

    /// Reads every byte that has arrived; returns the sightings of a frame completed since the
    /// last call, if one was (a frame is complete when the next one starts).
    ///
    /// # Errors
    /// [`PixyError::Serial`] if the UART fails; the parser keeps its state.
    pub fn poll(&mut self) -> Result<Option<&[Sighting]>, PixyError<S::Error>> {
        let mut buf = [0u8; 64];
        while self.serial.read_ready().map_err(PixyError::Serial)? {
            let n = self.serial.read(&mut buf).map_err(PixyError::Serial)?;
            if n == 0 {
                break;
            }
            for &byte in buf.get(..n).unwrap_or(&[]) {
                match self.parser.feed(byte) {
                    Some(ParseEvent::FrameStart) => {
                        if self.in_frame {
                            core::mem::swap(&mut self.partial, &mut self.complete);
                            self.fresh = true;
                        }
                        self.partial.clear();
                        self.in_frame = true;
                    }
                    Some(ParseEvent::Blob(blob)) => {
                        if let Some(s) = blob_to_sighting(&self.calibration, &blob) {
                            // More markers than the step takes: keep the first (largest) blobs.
                            let _ = self.partial.push(s);
                        }
                    }
                    Some(ParseEvent::ChecksumError) => {
                        self.checksum_errors = self.checksum_errors.saturating_add(1)
                    }
                    None => {}
                }
            }
        }
        Ok(core::mem::take(&mut self.fresh).then_some(self.complete.as_slice()))
    }

    /// Blocks dropped for a bad checksum.
    pub fn checksum_errors(&self) -> u32 {
        self.checksum_errors
    }

    /// The serial port back.
    pub fn release(self) -> S {
        self.serial
    }
}

impl<S: embedded_io::Read + embedded_io::ReadReady> crate::hal::Camera for PixyCamera<S> {
    type Error = PixyError<S::Error>;

    fn read(
        &mut self,
        out: &mut heapless::Vec<Sighting, MAX_SIGHTINGS>,
    ) -> Result<bool, Self::Error> {
        out.clear();
        match self.poll()? {
            Some(sightings) => {
                // Both vectors hold at most MAX_SIGHTINGS.
                let _ = out.extend_from_slice(sightings);
                Ok(true)
            }
            None => Ok(false),
        }
    }
}
