//! Counting a teammate's recent sightings, for the teammate error time of eq. 4
//! ([`crate::localization::FilterConfig::teammate_error_time_s`]).

use super::ParticleFilter;
use crate::time::Instant;

/// How many teammates' recent sightings the filter counts for
/// [`FilterConfig::teammate_error_time_s`] (4 bytes each, and 4 for the time of the count).
///
/// [`FilterConfig::teammate_error_time_s`]: crate::localization::FilterConfig::teammate_error_time_s
pub const RECENT_TEAMMATES: usize = 3;

/// A teammate's recent sightings: their weighted count, in 1/64ths (up to 1024: a teammate
/// sighted 10 times a second with τ = 100 s). The decay rounds to the nearest 1/64th, so while
/// other teammates are sighted every δ seconds, a count stops decaying once it is below about
/// τ / (128 δ): a teammate seen again after a long absence counts 1.3 rather than 1 at 4
/// sightings a second with τ = 10 s, widening its first sighting by that much.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct TeammateUse {
    /// The teammate's id; `u8::MAX` for an empty entry.
    id: u8,
    count: u16,
}

impl TeammateUse {
    pub(super) const EMPTY: Self = Self {
        id: u8::MAX,
        count: 0,
    };
    const UNIT: f32 = 64.0;
}

impl<const N: usize> ParticleFilter<N> {
    /// Counts a sighting of teammate `id` at `now` and returns the weighted count of its recent
    /// sightings, this one included (at least 1): see [`FilterConfig::teammate_error_time_s`].
    /// Every count decays by `τ / (τ + Δt)` over the Δt since the last teammate sighting; a
    /// teammate without an entry takes an empty one, else the one with the smallest count.
    pub(super) fn count_teammate_use(&mut self, id: u8, now: Instant, tau: f32) -> f32 {
        // Milliseconds, wrapping: the difference is right for sightings within 24 days.
        let now_ms = (now.micros() / 1000) as u32;
        let elapsed_ms = now_ms.wrapping_sub(self.recent_at_ms) as i32;
        if elapsed_ms > 0 {
            let decay = tau / (tau + elapsed_ms as f32 * 1e-3);
            for u in self.recent.iter_mut() {
                u.count = (f32::from(u.count) * decay + 0.5) as u16;
            }
        }
        self.recent_at_ms = now_ms;
        let slot = self
            .recent
            .iter()
            .position(|u| u.id == id)
            .or_else(|| self.recent.iter().position(|u| u.id == u8::MAX))
            .unwrap_or_else(|| {
                let mut smallest = 0;
                for (k, u) in self.recent.iter().enumerate() {
                    if u.count < self.recent[smallest].count {
                        smallest = k;
                    }
                }
                smallest
            });
        let Some(entry) = self.recent.get_mut(slot) else {
            return 1.0;
        };
        let prior = if entry.id == id {
            f32::from(entry.count) / TeammateUse::UNIT
        } else {
            0.0
        };
        let count = prior + 1.0;
        *entry = TeammateUse {
            id,
            count: (count * TeammateUse::UNIT).min(f32::from(u16::MAX)) as u16,
        };
        count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With a teammate error time, k sightings of one teammate in quick succession are together
    /// worth about one of its beliefs: the count grows by one a sighting, decays with time, and
    /// each teammate has its own.
    #[test]
    fn recent_teammate_sightings_are_counted_per_teammate() {
        let mut f = ParticleFilter::<64>::new(1);
        let tau = 10.0;
        let at = |s: i64| Instant::from_micros(s * 1_000_000);
        assert_eq!(f.count_teammate_use(3, at(0), tau), 1.0);
        assert_eq!(f.count_teammate_use(3, at(0), tau), 2.0);
        // 10 s later the two count half: 1 + 1.
        assert!((f.count_teammate_use(3, at(10), tau) - 2.0).abs() < 1e-6);
        // Another teammate starts from 1; so do more than RECENT_TEAMMATES of them, taking
        // the entry with the smallest count (not teammate 3's, the largest).
        assert_eq!(f.count_teammate_use(4, at(10), tau), 1.0);
        for id in 5..5 + RECENT_TEAMMATES as u8 {
            assert_eq!(f.count_teammate_use(id, at(10), tau), 1.0);
        }
        assert!((f.count_teammate_use(3, at(10), tau) - 3.0).abs() < 0.05);
        // A new start forgets.
        f.init_uniform();
        assert_eq!(f.count_teammate_use(4, at(12), tau), 1.0);
    }
}
