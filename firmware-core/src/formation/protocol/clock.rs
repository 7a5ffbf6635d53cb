//! The team's slot clock: which slot and period it is, when a slot starts, and how it follows
//! its teammates' broadcasts, within bounds.
//!
//! **Following.** A pose broadcast carries its slot (the frame's stamp) and is sent `settle`
//! after that slot began, so slot s began no later than (receipt - settle). Latency only ever
//! makes a frame look late, so the clock moves *forward* to a broadcast that shows the sender
//! ahead, ignores one that looks late by less than `settle` (latency), and moves back to one
//! later than that (this clock runs ahead). A robot that has heard no broadcast adopts the first.
//!
//! **Bounds.** Drift between honest clocks that follow each other every period stays far inside
//! `resync_window` slots. A broadcast farther off than that is no drift: either this clock
//! jumped, or the sender's did. One teammate cannot tell which, so a jump is followed only when
//! two *different* teammates show the same offset (within the window) within `silence_limit`
//! slots of each other; until then the broadcast is dropped and counted. A single teammate whose
//! clock is wild, repeating its frames as often as it likes, moves no one's clock.

use super::*;

/// A jump one teammate has shown, waiting for a second to agree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Jump {
    /// Their slot minus ours.
    offset: i64,
    /// Who showed it.
    from: usize,
    /// Our slot then.
    seen_at: u32,
}

/// What [`SlotClock::follow`] made of a broadcast's slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Follow {
    /// Within the window (or the first broadcast heard): applied, the clock perhaps moved.
    InWindow {
        /// The clock was moved.
        resynced: bool,
    },
    /// Beyond the window, but a second teammate agreed: the clock jumped to it.
    Jumped,
    /// Beyond the window and not (yet) confirmed by another teammate: dropped.
    Refused,
}

/// This robot's slot clock.
#[derive(Debug, Clone)]
pub(super) struct SlotClock {
    slot_length: Duration,
    settle: Duration,
    window: u32,
    agree_within: u32,
    base: Instant,
    slot_base: u32,
    synced: bool,
    jump: Option<Jump>,
}

impl SlotClock {
    pub(super) fn new(cfg: &ProtocolConfig) -> Self {
        Self {
            slot_length: cfg.slot_length,
            settle: cfg.settle,
            window: cfg.resync_window,
            agree_within: cfg.silence_limit,
            base: cfg.epoch,
            slot_base: 0,
            synced: false,
            jump: None,
        }
    }

    /// The team slot at `now`.
    // Called from several places a step, each inlining its 64-bit division: one copy saves flash.
    #[inline(never)]
    pub(super) fn slot_at(&self, now: Instant) -> u32 {
        let t = self.slot_length.micros().max(1);
        let n = (now.micros().saturating_sub(self.base.micros())).div_euclid(t);
        (self.slot_base as i64)
            .saturating_add(n)
            .clamp(0, u32::MAX as i64) as u32
    }

    /// When `slot` starts.
    // As slot_at: a few calls a step, one copy.
    #[inline(never)]
    pub(super) fn slot_start(&self, slot: u32) -> Instant {
        let t = self.slot_length.micros();
        let k = slot as i64 - self.slot_base as i64;
        Instant::from_micros(self.base.micros().saturating_add(k.saturating_mul(t)))
    }

    /// Whether a teammate's slot `theirs` is within the window of ours (always, unsynced).
    pub(super) fn plausible(&self, theirs: u32, mine: u32) -> bool {
        !self.synced || theirs.abs_diff(mine) <= self.window
    }

    /// Whether the clock follows the team (it has heard a broadcast).
    pub(super) fn is_synced(&self) -> bool {
        self.synced
    }

    /// A pose broadcast of slot `theirs` from teammate `from`, received at `now`: follow it,
    /// within the bounds of the module doc.
    pub(super) fn follow(&mut self, now: Instant, from: usize, theirs: u32) -> Follow {
        let mine = self.slot_at(now);
        if self.plausible(theirs, mine) {
            return Follow::InWindow {
                resynced: self.resync(now, theirs),
            };
        }
        let offset = theirs as i64 - mine as i64;
        let agreed = self.jump.is_some_and(|j| {
            j.from != from
                && (j.offset - offset).unsigned_abs() <= self.window as u64
                && mine.abs_diff(j.seen_at) <= self.agree_within
        });
        if agreed {
            self.jump = None;
            self.set(now, theirs);
            Follow::Jumped
        } else {
            self.jump = Some(Jump {
                offset,
                from,
                seen_at: mine,
            });
            Follow::Refused
        }
    }

    /// The fine resynchronisation within the window; whether the clock moved.
    fn resync(&mut self, now: Instant, theirs: u32) -> bool {
        let observed = now - self.settle;
        // Saturating (Instant's subtraction): at the ends of time the two are i64s apart.
        let error = (observed - self.slot_start(theirs)).micros();
        let moved = !self.synced || error < 0 || error > self.settle.micros();
        if moved {
            self.set(now, theirs);
        }
        self.synced = true;
        moved
    }

    fn set(&mut self, now: Instant, theirs: u32) {
        self.base = now - self.settle;
        self.slot_base = theirs;
        self.synced = true;
    }
}

impl Protocol {
    /// Whether this robot's slot clock follows the team's (it has heard a teammate's pose).
    pub fn is_synced(&self) -> bool {
        self.clock.is_synced()
    }

    /// The team slot at `now` by this robot's clock.
    pub fn slot_at(&self, now: Instant) -> u32 {
        self.clock.slot_at(now)
    }

    pub(super) fn slot_start(&self, slot: u32) -> Instant {
        self.clock.slot_start(slot)
    }

    pub(super) fn period_of(&self, slot: u32) -> u32 {
        slot / self.cfg.period_slots as u32
    }

    pub(super) fn plausible(&self, theirs: u32, mine: u32) -> bool {
        self.clock.plausible(theirs, mine)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_broadcast_at_the_ends_of_time_moves_the_clock_without_overflow() {
        let cfg = ProtocolConfig::new(RobotId(0), Role::Independent, Body::Wheeled);
        for now in [i64::MIN, i64::MIN + 1, -1, 0, i64::MAX - 1, i64::MAX] {
            for theirs in [0, 1, 1 << 16, u32::MAX - 1, u32::MAX] {
                let now = Instant::from_micros(now);
                let mut clock = SlotClock::new(&cfg);
                // The first broadcast heard is adopted, the second (the same slot, later by
                // more than the settle time) moves the clock again.
                assert_eq!(
                    clock.follow(now, 1, theirs),
                    Follow::InWindow { resynced: true }
                );
                assert!(clock.is_synced());
                let _ = clock.follow(now + Duration::from_secs(1), 2, theirs);
                assert!(clock.is_synced());
            }
        }
    }
}
