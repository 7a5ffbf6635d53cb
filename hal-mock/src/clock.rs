//! A clock that only moves when told to (embassy's `MockDriver::advance`).

use firmware_core::time::{Duration, Instant};

/// A mock clock starting at zero.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MockClock {
    now: Instant,
}

impl MockClock {
    /// A clock at `start`.
    pub fn starting_at(start: Instant) -> Self {
        Self { now: start }
    }

    /// Now.
    pub fn now(&self) -> Instant {
        self.now
    }

    /// Moves time forward by `d` and returns the new now.
    pub fn advance(&mut self, d: Duration) -> Instant {
        self.now += d;
        self.now
    }
}
