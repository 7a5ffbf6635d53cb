//! Resampling (low-variance) and augmented-MCL recovery, with recovery particles drawn from the
//! last sighting (sensor resetting).

use super::{Particle, ParticleFilter};
use crate::fastmath;
use crate::geometry::Vec2;

/// What [`ParticleFilter::resample_if_needed`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ResampleOutcome {
    /// Whether the particles were resampled.
    pub resampled: bool,
    /// How many of them were replaced by random ones (augmented-MCL recovery).
    pub injected: usize,
}

/// Where a sighting puts the robot, kept to draw recovery particles from it (sensor resetting).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct SightingGeometry {
    pub(super) target: Vec2,
    /// σ of the target's position, isotropic bound (largest eigenvalue).
    pub(super) target_sigma: f32,
    pub(super) range: f32,
    pub(super) range_sigma: f32,
    /// Bearing and its σ, for range-and-bearing sightings.
    pub(super) bearing: Option<(f32, f32)>,
}

impl<const N: usize> ParticleFilter<N> {
    /// A recovery particle: from the last sighting if there is one since the robot last moved
    /// (sensor resetting, Lenser and Veloso's fix for the few-particle filters of legged
    /// robots), else uniform in the bounds. From a range-and-bearing sighting: a world
    /// direction φ of the line of sight uniform in [-π, π), the position `target - r·u(φ)` and
    /// the heading `φ - bearing`, each with its noise; from a range-only one, the position on
    /// the ring and a uniform heading. A draw that falls outside the bounds is replaced by a
    /// uniform one.
    fn recovery_particle(&mut self, weight: f32) -> Particle {
        let Some(g) = self.last_geometry else {
            return self.random_particle(weight);
        };
        let phi = self
            .rng
            .uniform_in(-core::f32::consts::PI, core::f32::consts::PI);
        let (s, c) = fastmath::sin_cos(phi);
        let r = g.range + g.range_sigma * fastmath::normal(&mut self.rng);
        let x = g.target.x - r * c + g.target_sigma * fastmath::normal(&mut self.rng);
        let y = g.target.y - r * s + g.target_sigma * fastmath::normal(&mut self.rng);
        if !self.config.bounds.contains(Vec2::new(x, y)) {
            return self.random_particle(weight);
        }
        let theta = match g.bearing {
            Some((b, sb)) => phi - b + sb * fastmath::normal(&mut self.rng),
            None => self
                .rng
                .uniform_in(-core::f32::consts::PI, core::f32::consts::PI),
        };
        Particle::at(x, y, theta, weight)
    }

    pub(super) fn random_particle(&mut self, weight: f32) -> Particle {
        let b = self.config.bounds;
        let x = self.rng.uniform_in(b.min_x, b.max_x);
        let y = self.rng.uniform_in(b.min_y, b.max_y);
        let theta = self
            .rng
            .uniform_in(-core::f32::consts::PI, core::f32::consts::PI);
        Particle::at(x, y, theta, weight)
    }

    /// The fraction of particles augmented MCL would replace now: `max(0, 1 - w_fast/w_slow)`.
    pub fn recovery_fraction(&self) -> f32 {
        if self.config.recovery_alpha_slow > 0.0 && self.w_slow > 0.0 {
            (1.0 - self.w_fast / self.w_slow).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// Resamples if the effective sample size is below the threshold, or if recovery wants to
    /// inject more than [`FilterConfig::recovery_trigger`] of the particles.
    ///
    /// Low-variance (systematic) resampling, in place: one random offset, N evenly spaced
    /// pointers into the cumulative weights, so a particle of weight w gets ⌊Nw⌋ or ⌈Nw⌉
    /// copies. Then, if the recovery fraction exceeds [`FilterConfig::recovery_trigger`],
    /// augmented MCL replaces `round(N · recovery_fraction)` random particles by
    /// particles drawn from the last sighting where there is one (see below), else uniformly in
    /// the bounds, and restarts the short-term average from the long-term one, so that the
    /// filter does not keep injecting while it reconverges. (AMCL resets both averages to 0,
    /// after which it cannot detect a collapse until the slow one has grown back; restarting
    /// only the fast one lets a filter that is still lost try again some 1/α_fast updates
    /// later. Both averages start at ½, what a localized filter expects, so a filter that starts
    /// lost or wrongly sure injects at once.)
    ///
    /// Recovery particles from a sighting: a range-and-bearing sighting of a known point puts
    /// the robot on a circle around it with its heading tied to the direction (a 1-D family),
    /// a range-only one on a ring; drawing there rather than in the whole 3-D pose space is
    /// what lets 64 to 512 particles find a kidnapped robot (sensor resetting localization,
    /// Lenser and Veloso 2000, made for the AIBO's few-particle filter).
    ///
    /// [`FilterConfig::recovery_trigger`]: crate::localization::FilterConfig::recovery_trigger
    pub fn resample_if_needed(&mut self) -> ResampleOutcome {
        let inject = self.recovery_fraction();
        let low_ess = self.ess < self.config.resample_threshold * N as f32;
        if !(low_ess || inject > self.config.recovery_trigger) {
            return ResampleOutcome::default();
        }
        self.resample_systematic();
        self.heading_sums = None;
        let w = 1.0 / N as f32;
        // Only a collapse injects: AMCL injects a fraction p at every resampling, but with a
        // few hundred particles the small p of ordinary likelihood noise replaces good
        // particles by hypotheses the prior had rightly excluded (a ring's mirror point).
        let count = if inject > self.config.recovery_trigger {
            ((inject * N as f32 + self.rng.uniform()) as usize).min(N)
        } else {
            0
        };
        for _ in 0..count {
            let i = self.rng.below(N as u32) as usize;
            let particle = self.recovery_particle(w);
            if let Some(slot) = self.particles.get_mut(i) {
                *slot = particle;
            }
        }
        if count > 0 {
            // Start the short-term average afresh from the long-term one: no further injection
            // until the likelihood collapses again, but if the filter is still lost it will,
            // about 1/recovery_alpha_fast updates later.
            self.w_fast = self.w_slow;
            // The belief jumped: the odometry calibration must not read the jump as a bias.
            self.calibration.restart();
        }
        self.ess = N as f32;
        ResampleOutcome {
            resampled: true,
            injected: count,
        }
    }

    /// Systematic resampling in place, no scratch, two passes. The first walks the cumulative
    /// weights once and counts each particle's copies; those with none are holes, those with
    /// more owe the extra copies. Both kinds are chained through their weight fields (as the
    /// bits of the f32: a hole holds the hole before it; an owing particle its count and the
    /// owing particle before it), and a particle with one copy gets its final weight 1/N. The
    /// second follows both chains from the last, copying into each hole the next copy owed.
    ///
    /// There are exactly as many holes as extra copies, so pairing them from the last is
    /// pairing them from the first: each particle's extra copies, particle by particle, into the
    /// holes in order, what the reference (a table of counts, in the tests) does.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // the reference's NaN behaviour, below
    fn resample_systematic(&mut self) {
        /// The end of a chain: no particle has this index.
        const END: u32 = 0xffff;
        const { assert!(N < END as usize, "a particle's index fits a chain's link") };
        let step = 1.0 / N as f32;
        let mut pointer = self.rng.uniform() * step;
        // The pointers past the other particles' sum all fall on the last one.
        let Some(last) = self.particles.last_mut() else {
            return;
        };
        last.weight = f32::INFINITY;
        let mut cumulative = 0.0f32;
        let mut left = N as u32; // pointers not yet placed
        let mut last_hole = END;
        let mut last_owing = END;
        for (i, p) in self.particles.iter_mut().enumerate() {
            cumulative += p.weight;
            let mut copies = 0u32;
            // `!(>)`, not `<=`: a pointer stops at a NaN sum, as the reference's advance does.
            while left > copies && !(pointer > cumulative) {
                copies += 1;
                pointer += step;
            }
            left -= copies;
            p.weight = match copies {
                0 => f32::from_bits(core::mem::replace(&mut last_hole, i as u32)),
                1 => step,
                _ => f32::from_bits(copies | core::mem::replace(&mut last_owing, i as u32) << 16),
            };
        }
        let mut hole = last_hole as usize;
        let mut owing = last_owing as usize;
        while let Some(p) = self.particles.get_mut(owing) {
            let chain = p.weight.to_bits();
            p.weight = step;
            let from = *p;
            owing = (chain >> 16) as usize;
            let mut extra = (chain & END) - 1;
            while extra > 0 {
                let Some(slot) = self.particles.get_mut(hole) else {
                    break;
                };
                hole = slot.weight.to_bits() as usize;
                *slot = from;
                extra -= 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The resampling as it was with a separate table of counts: the reference that the
    /// in-place one (counts in the weights) must match particle for particle.
    fn resample_with_counts<const N: usize>(f: &mut ParticleFilter<N>) {
        let step = 1.0 / N as f32;
        let mut pointer = f.rng.uniform() * step;
        let mut cumulative = f.particles[0].weight;
        let mut i = 0usize;
        let mut counts = [0u16; N];
        for _ in 0..N {
            while pointer > cumulative && i + 1 < N {
                i += 1;
                cumulative += f.particles[i].weight;
            }
            counts[i] += 1;
            pointer += step;
        }
        let mut hole = 0usize;
        for src in 0..N {
            for _ in 1..counts[src] {
                while hole < N && counts[hole] != 0 {
                    hole += 1;
                }
                if hole >= N {
                    break;
                }
                f.particles[hole] = f.particles[src];
                counts[hole] = 1;
                hole += 1;
            }
        }
        for p in f.particles.iter_mut() {
            p.weight = 1.0 / N as f32;
        }
    }

    proptest! {
        /// Counting the copies in the weights resamples exactly as a table of counts does,
        /// whatever the weights: zeros and one dominant particle, sums off 1 either way (the
        /// last pointers past the sum, or the last particles past the pointers), and a NaN.
        #[test]
        fn resampling_in_place_matches_the_table_of_counts(
            raw in proptest::collection::vec(prop_oneof![Just(0.0f32), 0.0f32..1.0, Just(50.0)], 64),
            scale in prop_oneof![Just(1.0f32), 0.25f32..4.0],
            nan_at in proptest::option::weighted(0.1, 0usize..64),
            seed in 0u64..1000,
        ) {
            let mut f = ParticleFilter::<64>::new(seed);
            let total: f32 = raw.iter().sum::<f32>() + 1e-3;
            for (i, p) in f.particles.iter_mut().enumerate() {
                p.x = i as f32;
                p.weight = (raw[i] + 1e-3 / 64.0) / total * scale;
            }
            if let Some(i) = nan_at {
                f.particles[i].weight = f32::NAN;
            }
            let mut reference = f.clone();
            f.resample_systematic();
            resample_with_counts(&mut reference);
            prop_assert_eq!(f.particles, reference.particles);
        }

        /// Systematic resampling gives a particle of weight w either ⌊Nw⌋ or ⌈Nw⌉ copies (one
        /// more or fewer at float rounding), and keeps N particles of equal weight.
        #[test]
        fn systematic_resampling_copies_by_weight(
            raw in proptest::collection::vec(0.0f32..1.0, 64), seed in 0u64..1000,
        ) {
            let mut f = ParticleFilter::<64>::new(seed);
            let total: f32 = raw.iter().sum::<f32>() + 1e-3;
            for (i, p) in f.particles.iter_mut().enumerate() {
                p.x = i as f32;
                p.weight = (raw[i] + 1e-3 / 64.0) / total;
            }
            let weights: Vec<f32> = f.particles.iter().map(|p| p.weight).collect();
            f.resample_systematic();
            let mut copies = [0usize; 64];
            for p in &f.particles {
                copies[p.x as usize] += 1;
                prop_assert!((p.weight - 1.0 / 64.0).abs() < 1e-9);
            }
            prop_assert_eq!(copies.iter().sum::<usize>(), 64);
            for (i, w) in weights.iter().enumerate() {
                let expected = w * 64.0;
                let c = copies[i] as f32;
                prop_assert!(c >= expected.floor() - 1.0 && c <= expected.ceil() + 1.0,
                    "particle {i}: weight {w}, {c} copies");
            }
        }
    }
}
