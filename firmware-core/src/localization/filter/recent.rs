//! Counting recent sightings of one target, for the errors that repeat from one sighting to the
//! next: a teammate's belief (eq. 4, [`FilterConfig::teammate_error_time_s`]) and a camera's
//! reading of one landmark or marker ([`SensorNoise::correlation_time_s`]).
//!
//! k sightings within a correlation time τ, each with an error of variance σ² that they share
//! in part, are worth much less than k independent ones. The table counts, per target, the
//! recent sightings with the hyperbolic weight `τ / (τ + Δt)` of a sighting Δt seconds old; the
//! filter widens each sighting by that count n (this sighting included): for sightings every
//! δ ≪ τ, n tends to 1 + τ/δ, and the k sightings of τ seconds add up to about one.
//!
//! [`FilterConfig::teammate_error_time_s`]: crate::localization::FilterConfig::teammate_error_time_s
//! [`SensorNoise::correlation_time_s`]: crate::localization::SensorNoise::correlation_time_s

use crate::time::Instant;

/// How many targets' recent sightings the filter counts, teammates' beliefs
/// ([`FilterConfig::teammate_error_time_s`]) and the camera's targets
/// ([`SensorNoise::correlation_time_s`]) together (4 bytes each, and 4 for the time of the
/// count): a camera's view holds a few landmarks or teammates at a time, and an entry whose
/// count has decayed the most gives way to a new target.
///
/// [`FilterConfig::teammate_error_time_s`]: crate::localization::FilterConfig::teammate_error_time_s
/// [`SensorNoise::correlation_time_s`]: crate::localization::SensorNoise::correlation_time_s
pub const RECENT_TARGETS: usize = 6;

/// One target's recent sightings: their weighted count, in 1/[`Self::UNIT`]ths (up to 256).
/// The decay rounds to the nearest unit, so while other targets are sighted every δ seconds, a
/// count stops decaying once it is below about τ / (2·UNIT·δ): a target seen again after a long
/// absence counts 1.08 rather than 1 at 4 sightings a second with τ = 10 s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Use {
    /// The target's key; `u16::MAX` for an empty entry.
    key: u16,
    count: u16,
}

impl Use {
    const EMPTY: Self = Self {
        key: u16::MAX,
        count: 0,
    };
    const UNIT: f32 = 256.0;
}

/// The recent sightings of up to `K` targets, as of `at_ms` (milliseconds of the filter's clock,
/// wrapping: differences are right for sightings within 24 days).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Recent<const K: usize> {
    uses: [Use; K],
    at_ms: u32,
}

impl<const K: usize> Recent<K> {
    /// No sightings counted.
    pub(super) const EMPTY: Self = Self {
        uses: [Use::EMPTY; K],
        at_ms: 0,
    };

    /// Counts a sighting of target `key` at `now` and returns the weighted count of its recent
    /// sightings, this one included (at least 1). Every count decays by `τ / (τ + Δt)` over
    /// the Δt since the table's last sighting, τ given by `tau(key)` for each entry; a target
    /// without an entry takes an empty one, else the one with the smallest count.
    pub(super) fn count(&mut self, key: u16, now: Instant, tau: impl Fn(u16) -> f32) -> f32 {
        let now_ms = (now.micros() / 1000) as u32;
        let elapsed_ms = now_ms.wrapping_sub(self.at_ms) as i32;
        if elapsed_ms > 0 {
            let dt = elapsed_ms as f32 * 1e-3;
            for u in self.uses.iter_mut().filter(|u| u.key != u16::MAX) {
                let t = tau(u.key);
                let decay = if t > 0.0 { t / (t + dt) } else { 0.0 };
                u.count = (f32::from(u.count) * decay + 0.5) as u16;
            }
        }
        self.at_ms = now_ms;
        let slot = self
            .uses
            .iter()
            .position(|u| u.key == key)
            .or_else(|| self.uses.iter().position(|u| u.key == u16::MAX))
            .unwrap_or_else(|| {
                let mut smallest = 0;
                for (k, u) in self.uses.iter().enumerate() {
                    if u.count < self.uses[smallest].count {
                        smallest = k;
                    }
                }
                smallest
            });
        let Some(entry) = self.uses.get_mut(slot) else {
            return 1.0;
        };
        let prior = if entry.key == key {
            f32::from(entry.count) / Use::UNIT
        } else {
            0.0
        };
        let count = prior + 1.0;
        *entry = Use {
            key,
            count: (count * Use::UNIT).min(f32::from(u16::MAX)) as u16,
        };
        count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// k sightings of one target in quick succession are together worth about one: the count
    /// grows by one a sighting, decays with time, and each target has its own.
    #[test]
    fn recent_sightings_are_counted_per_target() {
        let mut r = Recent::<3>::EMPTY;
        let tau = |_| 10.0;
        let at = |s: i64| Instant::from_micros(s * 1_000_000);
        assert_eq!(r.count(3, at(0), tau), 1.0);
        assert_eq!(r.count(3, at(0), tau), 2.0);
        // 10 s later the two count half: 1 + 1.
        assert!((r.count(3, at(10), tau) - 2.0).abs() < 1e-6);
        // Another target starts from 1; so do more than the table's 3 of them, taking
        // the entry with the smallest count (not target 3's, the largest).
        assert_eq!(r.count(4, at(10), tau), 1.0);
        for key in 5..5 + 3 {
            assert_eq!(r.count(key, at(10), tau), 1.0);
        }
        assert!((r.count(3, at(10), tau) - 3.0).abs() < 0.05);
    }

    /// Each entry decays with its own correlation time; a zero one forgets at once.
    #[test]
    fn each_target_decays_with_its_own_time() {
        let mut r = Recent::<RECENT_TARGETS>::EMPTY;
        let tau = |key: u16| if key < 100 { 10.0 } else { 0.0 };
        let at = |s: i64| Instant::from_micros(s * 1_000_000);
        assert_eq!(r.count(1, at(0), tau), 1.0);
        assert_eq!(r.count(200, at(0), tau), 1.0);
        assert!((r.count(1, at(10), tau) - 1.5).abs() < 0.01);
        assert_eq!(r.count(200, at(10), tau), 1.0);
    }
}
