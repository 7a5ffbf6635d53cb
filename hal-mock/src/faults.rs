//! Seeded fault injection around any device (smoltcp's `FaultInjector`): the same seed gives the
//! same faults, so a failing run replays exactly.
//!
//! - [`FaultyRadio`]: received frames dropped (independently or in Gilbert-Elliott bursts),
//!   corrupted (a random bit flipped), delayed (held back for some receive calls), duplicated.
//! - [`FaultySensor`] settings for the camera and odometer wrappers: dropping out (the device
//!   errors), noise, a multiplicative bias (the paper's Aibo, whose estimates were always too
//!   large), and stuck (the device repeats its last answer).

use firmware_core::config::MAX_SIGHTINGS;
use firmware_core::hal::{Camera, Odometer, Radio};
use firmware_core::rng::Rng;
use firmware_core::sensors::{OdometryDelta, Sighting};
use protocol::RADIO_PAYLOAD_LEN;

/// Two-state bursty loss (Gilbert-Elliott): in the bad state every frame is lost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BurstLoss {
    /// Probability per frame of going from good to bad.
    pub enter: f32,
    /// Probability per frame of going from bad to good (mean burst length is 1 / `leave`).
    pub leave: f32,
}

/// What a [`FaultyRadio`] does to received frames. Probabilities are per frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkFaults {
    /// Lost, independently.
    pub drop: f32,
    /// One bit flipped.
    pub corrupt: f32,
    /// Delivered twice.
    pub duplicate: f32,
    /// Held back for 1 to `max_delay` later receive calls.
    pub delay: f32,
    /// The longest hold-back, in receive calls.
    pub max_delay: u32,
    /// Bursty loss on top of `drop`.
    pub burst: Option<BurstLoss>,
}

/// What a [`FaultyRadio`] has done, by fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkFaultCounts {
    /// Frames lost (independent and burst).
    pub dropped: u32,
    /// Frames with a bit flipped.
    pub corrupted: u32,
    /// Frames delivered twice.
    pub duplicated: u32,
    /// Frames held back.
    pub delayed: u32,
}

/// A radio whose received frames suffer [`LinkFaults`].
#[derive(Debug, Clone)]
pub struct FaultyRadio<R> {
    inner: R,
    faults: LinkFaults,
    rng: Rng,
    in_burst: bool,
    /// (receive calls left, frame)
    held: Vec<(u32, Vec<u8>)>,
    counts: LinkFaultCounts,
}

impl<R: Radio> FaultyRadio<R> {
    /// Wraps `inner`.
    pub fn new(inner: R, faults: LinkFaults, seed: u64) -> Self {
        Self {
            inner,
            faults,
            rng: Rng::new(seed),
            in_burst: false,
            held: Vec::new(),
            counts: LinkFaultCounts::default(),
        }
    }

    /// What has been done so far.
    pub fn counts(&self) -> LinkFaultCounts {
        self.counts
    }

    /// Changes the faults from now on (a loss burst starting mid-run).
    pub fn set_faults(&mut self, faults: LinkFaults) {
        self.faults = faults;
    }

    /// The wrapped device.
    pub fn inner_mut(&mut self) -> &mut R {
        &mut self.inner
    }

    fn chance(&mut self, p: f32) -> bool {
        p > 0.0 && self.rng.uniform() < p
    }

    fn lost(&mut self) -> bool {
        if let Some(b) = self.faults.burst {
            self.in_burst = if self.in_burst {
                !self.chance(b.leave)
            } else {
                self.chance(b.enter)
            };
        }
        let drop = self.faults.drop;
        self.in_burst || self.chance(drop)
    }

    fn due_held_frame(&mut self) -> Option<Vec<u8>> {
        for h in &mut self.held {
            h.0 = h.0.saturating_sub(1);
        }
        let due = self.held.iter().position(|h| h.0 == 0)?;
        Some(self.held.remove(due).1)
    }
}

impl<R: Radio> Radio for FaultyRadio<R> {
    type Error = R::Error;

    fn transmit(&mut self, frame: &[u8]) -> Result<(), R::Error> {
        self.inner.transmit(frame)
    }

    fn receive(&mut self, buf: &mut [u8; RADIO_PAYLOAD_LEN]) -> Result<Option<usize>, R::Error> {
        if let Some(frame) = self.due_held_frame() {
            buf[..frame.len()].copy_from_slice(&frame);
            return Ok(Some(frame.len()));
        }
        loop {
            let Some(len) = self.inner.receive(buf)? else {
                return Ok(None);
            };
            if self.lost() {
                self.counts.dropped += 1;
                continue;
            }
            if self.chance(self.faults.corrupt) && len > 0 {
                let bit = self.rng.below(len as u32 * 8) as usize;
                buf[bit / 8] ^= 1 << (bit % 8);
                self.counts.corrupted += 1;
            }
            if self.chance(self.faults.delay) && self.faults.max_delay > 0 {
                let wait = 1 + self.rng.below(self.faults.max_delay);
                self.held.push((wait, buf[..len].to_vec()));
                self.counts.delayed += 1;
                continue;
            }
            if self.chance(self.faults.duplicate) {
                self.held.push((1, buf[..len].to_vec()));
                self.counts.duplicated += 1;
            }
            return Ok(Some(len));
        }
    }
}

/// What a faulty sensor does. Probabilities are per read.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorFaults {
    /// The read fails (the device dropped out for this read).
    pub dropout: f32,
    /// Gaussian noise: a standard deviation relative to the reading (0.05 = 5 %).
    pub relative_noise: f32,
    /// Multiplicative bias: the reading times `1 + bias` (0.2: always 20 % too large).
    pub bias: f32,
    /// The device is stuck: it repeats its last good answer.
    pub stuck: bool,
    /// The device is dead: every read fails.
    pub dead: bool,
}

/// The error of a read the fault injector failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultError<E> {
    /// Injected: the device dropped out or is dead.
    Injected,
    /// The wrapped device's own error.
    Device(E),
}

/// A camera or odometer with [`SensorFaults`].
#[derive(Debug, Clone)]
pub struct FaultySensor<D, T> {
    inner: D,
    faults: SensorFaults,
    rng: Rng,
    last: Option<T>,
}

impl<D, T: Clone> FaultySensor<D, T> {
    /// Wraps `inner`.
    pub fn new(inner: D, faults: SensorFaults, seed: u64) -> Self {
        Self {
            inner,
            faults,
            rng: Rng::new(seed),
            last: None,
        }
    }

    /// Changes the faults from now on (a camera going dark at time t).
    pub fn set_faults(&mut self, faults: SensorFaults) {
        self.faults = faults;
    }

    /// The current faults.
    pub fn faults(&self) -> SensorFaults {
        self.faults
    }

    /// The wrapped device.
    pub fn inner_mut(&mut self) -> &mut D {
        &mut self.inner
    }

    fn distort(&mut self, v: f32) -> f32 {
        let noise = self.faults.relative_noise * self.rng.normal();
        v * (1.0 + self.faults.bias) * (1.0 + noise)
    }

    fn injected_failure(&mut self) -> bool {
        self.faults.dead || (self.faults.dropout > 0.0 && self.rng.uniform() < self.faults.dropout)
    }
}

impl<D: Odometer> Odometer for FaultySensor<D, OdometryDelta> {
    type Error = FaultError<D::Error>;

    fn read(&mut self) -> Result<OdometryDelta, Self::Error> {
        let truth = self.inner.read().map_err(FaultError::Device)?;
        if self.injected_failure() {
            return Err(FaultError::Injected);
        }
        if let (true, Some(last)) = (self.faults.stuck, self.last) {
            return Ok(last);
        }
        let d = OdometryDelta {
            dx: self.distort(truth.dx),
            dy: self.distort(truth.dy),
            dtheta: self.distort(truth.dtheta),
        };
        self.last = Some(d);
        Ok(d)
    }
}

impl<D: Camera> Camera for FaultySensor<D, heapless::Vec<Sighting, MAX_SIGHTINGS>> {
    type Error = FaultError<D::Error>;

    fn read(
        &mut self,
        out: &mut heapless::Vec<Sighting, MAX_SIGHTINGS>,
    ) -> Result<bool, Self::Error> {
        let fresh = self.inner.read(out).map_err(FaultError::Device)?;
        if self.injected_failure() {
            out.clear();
            return Err(FaultError::Injected);
        }
        if let (true, Some(last)) = (self.faults.stuck, &self.last) {
            out.clone_from(last);
            return Ok(true);
        }
        if fresh {
            for s in out.iter_mut() {
                s.range_m = self.distort(s.range_m).max(0.0);
                if let Some(b) = s.bearing_rad.as_mut() {
                    *b += self.faults.relative_noise * self.rng.normal();
                }
            }
            self.last = Some(out.clone());
        }
        Ok(fresh)
    }
}
