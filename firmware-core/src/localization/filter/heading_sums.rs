//! The weighted sums of the headings' sines and cosines, kept from the pass that last changed
//! the particles (the motion update, the renormalization after a sighting), so that their
//! readers (the mean heading, each range-and-bearing update, the estimate) need no pass of
//! their own. Accumulated in particle order from zero, as a pass of their own would, so every
//! reader gets the same bits either way.

use super::{Particle, ParticleFilter};

/// Σ w·sin θ and Σ w·cos θ over the particles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct HeadingSums {
    pub(super) s: f32,
    pub(super) c: f32,
}

impl HeadingSums {
    pub(super) const ZERO: Self = Self { s: 0.0, c: 0.0 };

    /// Bit for bit (NaN weights, which tests feed in, make NaN sums).
    fn same_bits(&self, other: &Self) -> bool {
        self.s.to_bits() == other.s.to_bits() && self.c.to_bits() == other.c.to_bits()
    }

    #[inline(always)]
    pub(super) fn add(&mut self, p: &Particle) {
        self.s += p.weight * p.sin;
        self.c += p.weight * p.cos;
    }
}

impl<const N: usize> ParticleFilter<N> {
    /// The sums: kept ones if the particles have not changed since, else a pass. Out of line:
    /// one copy of the pass for its three readers.
    #[inline(never)]
    pub(super) fn heading_sums(&self) -> HeadingSums {
        if let Some(sums) = self.heading_sums {
            // Whatever changes the particles must drop or refresh the kept sums.
            debug_assert!(
                sums.same_bits(&self.heading_sums_pass()),
                "stale heading sums"
            );
            return sums;
        }
        self.heading_sums_pass()
    }

    fn heading_sums_pass(&self) -> HeadingSums {
        let mut sums = HeadingSums::ZERO;
        for p in &self.particles {
            sums.add(p);
        }
        sums
    }
}
