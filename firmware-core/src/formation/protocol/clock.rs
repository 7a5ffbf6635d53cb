//! The team's slot clock: which slot and period it is, when a slot starts, and whether a
//! teammate's slot is plausible by it.

use super::*;

impl Protocol {
    /// Whether this robot's slot clock follows the team's (it has heard a teammate's pose).
    pub fn is_synced(&self) -> bool {
        self.synced
    }

    /// The team slot at `now` by this robot's clock.
    // Called from eight places a step, each inlining its 64-bit division: one copy saves ~1 KB of flash.
    #[inline(never)]
    pub fn slot_at(&self, now: Instant) -> u32 {
        let t = self.cfg.slot_length.micros().max(1);
        let n = (now.micros().saturating_sub(self.clock_base.micros())).div_euclid(t);
        (self.slot_base as i64)
            .saturating_add(n)
            .clamp(0, u32::MAX as i64) as u32
    }

    // As slot_at: a few calls a step, one copy.
    #[inline(never)]
    pub(super) fn slot_start(&self, slot: u32) -> Instant {
        let t = self.cfg.slot_length.micros();
        let k = slot as i64 - self.slot_base as i64;
        Instant::from_micros(self.clock_base.micros().saturating_add(k.saturating_mul(t)))
    }

    pub(super) fn period_of(&self, slot: u32) -> u32 {
        slot / self.cfg.period_slots as u32
    }

    pub(super) fn plausible(&self, theirs: u32, mine: u32) -> bool {
        !self.synced || theirs.abs_diff(mine) <= self.cfg.resync_window
    }
}
