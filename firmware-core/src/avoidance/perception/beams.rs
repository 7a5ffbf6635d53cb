//! A scan's beams as world points (one rotation recurrence a scan), and the mask that marks some
//! beams as a teammate's.

use crate::config::MAX_SCAN_BEAMS;
use crate::geometry::{Pose, Vec2};
use crate::sensors::RangeScan;

/// Words of a [`BeamMask`]: one bit a beam.
const MASK_WORDS: usize = MAX_SCAN_BEAMS.div_ceil(32);

/// Beams of a scan that are a teammate's: the Controller marks its teammates' returns this way
/// (a teammate is avoided as a moving obstacle, by its heartbeat, and must not narrow a
/// passage). The obstacle extractor reads a masked beam as "nothing there" (as if at the
/// sensor's `max_range`); the passage detector as free where the teammate stands and a shadow
/// behind it. One bit a beam, 24 bytes, instead of a masked copy of the scan (724 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BeamMask {
    words: [u32; MASK_WORDS],
}

impl BeamMask {
    /// No beam masked.
    pub const NONE: Self = Self {
        words: [0; MASK_WORDS],
    };

    /// Masks beam `k` (beams beyond [`MAX_SCAN_BEAMS`] are never read: ignored).
    pub fn insert(&mut self, k: usize) {
        if let Some(w) = self.words.get_mut(k / 32) {
            *w |= 1 << (k % 32);
        }
    }

    /// Whether beam `k` is masked.
    pub fn contains(&self, k: usize) -> bool {
        self.words
            .get(k / 32)
            .is_some_and(|w| w & (1 << (k % 32)) != 0)
    }

    /// Unmasks every beam.
    pub fn clear(&mut self) {
        *self = Self::NONE;
    }

    /// Whether no beam is masked.
    pub fn is_empty(&self) -> bool {
        self.words.iter().all(|&w| w == 0)
    }

    /// Beam `k`'s range in `scan` as perception reads it: `max_range` if masked.
    pub(super) fn range(&self, scan: &RangeScan, k: usize) -> Option<f32> {
        let r = *scan.ranges.get(k)?;
        Some(if self.contains(k) { scan.max_range } else { r })
    }
}

/// The world points of the beams with a return, with their beam index, via a rotation recurrence
/// (one `sinf`/`cosf` pair per scan, not per beam).
pub(super) struct Beams<'a> {
    scan: &'a RangeScan,
    mask: &'a BeamMask,
    origin: Vec2,
    /// Direction of the next beam, world frame.
    dir: Vec2,
    step: (f32, f32),
    k: usize,
    min_range: f32,
    pub(super) invalid: usize,
}

impl<'a> Beams<'a> {
    pub(super) fn new(scan: &'a RangeScan, mask: &'a BeamMask, pose: Pose, min_range: f32) -> Self {
        let (s0, c0) = crate::fastmath::sin_cos(pose.theta + scan.angle_min);
        let (si, ci) = crate::fastmath::sin_cos(scan.angle_increment);
        Self {
            scan,
            mask,
            origin: pose.position(),
            dir: Vec2::new(c0, s0),
            step: (ci, si),
            k: 0,
            min_range,
            invalid: 0,
        }
    }
}

/// One beam: index, range if it returned, world point if it returned.
pub(super) struct Beam {
    pub(super) range: Option<f32>,
    pub(super) point: Vec2,
}

impl Iterator for Beams<'_> {
    type Item = Beam;
    // Inlined into its loops: the recurrence's state then stays in registers.
    #[inline(always)]
    fn next(&mut self) -> Option<Beam> {
        let r = self.mask.range(self.scan, self.k)?;
        self.k += 1;
        let dir = self.dir;
        let (c, s) = self.step;
        self.dir = Vec2::new(c * dir.x - s * dir.y, s * dir.x + c * dir.y);
        let finite = r.is_finite();
        if !(finite && r >= 0.0) {
            self.invalid += 1;
        }
        let hit = finite && r >= self.min_range && r < self.scan.max_range;
        let t = if hit { r } else { 0.0 };
        // Component by component: nalgebra's `dir * t` is a loop through memory at opt-level s.
        Some(Beam {
            range: hit.then_some(r),
            point: Vec2::new(self.origin.x + dir.x * t, self.origin.y + dir.y * t),
        })
    }
}
