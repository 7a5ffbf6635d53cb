//! The particle counts a program may choose at run time, and the one place that turns the
//! choice into the const generic `N` of [`crate::controller::Controller`] and
//! [`super::ParticleFilter`].
//!
//! A robot's image is built for one `N` ([`crate::config::PARTICLES`]). Host programs (the
//! simulator, the replay of recorded data) choose among these counts per run or per robot;
//! [`ParticleCount::run`] is their only dispatch.

use core::fmt;

/// A particle count a run-time choice may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ParticleCount {
    /// 64 particles.
    P64,
    /// 128 particles (what the firmware ships).
    P128,
    /// 256 particles.
    P256,
    /// 512 particles.
    P512,
}

/// Work generic over the particle count, run for a count chosen at run time by
/// [`ParticleCount::run`].
pub trait WithParticles {
    /// What the work gives.
    type Output;
    /// Does the work with `N` particles.
    fn run<const N: usize>(self) -> Self::Output;
}

/// A particle count that is not one of [`ParticleCount::ALL`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnsupportedCount(pub usize);

impl fmt::Display for UnsupportedCount {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} particles: use 64, 128, 256 or 512", self.0)
    }
}

impl core::error::Error for UnsupportedCount {}

impl ParticleCount {
    /// Every count, smallest first.
    pub const ALL: [ParticleCount; 4] = [Self::P64, Self::P128, Self::P256, Self::P512];

    /// The count of `n` particles.
    ///
    /// # Errors
    /// [`UnsupportedCount`] for any other number.
    pub const fn new(n: usize) -> Result<Self, UnsupportedCount> {
        match n {
            64 => Ok(Self::P64),
            128 => Ok(Self::P128),
            256 => Ok(Self::P256),
            512 => Ok(Self::P512),
            n => Err(UnsupportedCount(n)),
        }
    }

    /// The number of particles.
    pub const fn get(self) -> usize {
        match self {
            Self::P64 => 64,
            Self::P128 => 128,
            Self::P256 => 256,
            Self::P512 => 512,
        }
    }

    /// Runs `work` with this many particles as its const generic.
    pub fn run<W: WithParticles>(self, work: W) -> W::Output {
        match self {
            Self::P64 => work.run::<64>(),
            Self::P128 => work.run::<128>(),
            Self::P256 => work.run::<256>(),
            Self::P512 => work.run::<512>(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Count;
    impl WithParticles for Count {
        type Output = usize;
        fn run<const N: usize>(self) -> usize {
            N
        }
    }

    #[test]
    fn each_count_runs_as_its_own_const_generic() {
        for c in ParticleCount::ALL {
            assert_eq!(ParticleCount::new(c.get()), Ok(c));
            assert_eq!(c.run(Count), c.get());
        }
        assert_eq!(ParticleCount::new(100), Err(UnsupportedCount(100)));
        assert!(ParticleCount::new(0).is_err());
    }

    #[test]
    fn the_shipped_count_is_a_choice() {
        assert!(ParticleCount::new(crate::config::PARTICLES).is_ok());
    }
}
