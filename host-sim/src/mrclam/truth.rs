//! Vicon ground truth, interpolated.

use crate::world::geometry::wrap;

/// Ground truth at `t` (µs), interpolated linearly (the heading along the shorter way round);
/// `None` in a gap over 0.5 s between samples, or outside the record.
pub fn truth_at(gt: &[(i64, f64, f64, f64)], t: i64) -> Option<(f64, f64, f64)> {
    let i = gt.partition_point(|r| r.0 <= t);
    let (a, b) = (gt.get(i.checked_sub(1)?)?, gt.get(i).or(gt.last())?);
    if a.0 == t {
        return Some((a.1, a.2, a.3));
    }
    if b.0 <= a.0 || b.0 - a.0 > MAX_GAP_US {
        return None;
    }
    let s = (t - a.0) as f64 / (b.0 - a.0) as f64;
    Some((
        a.1 + s * (b.1 - a.1),
        a.2 + s * (b.2 - a.2),
        a.3 + s * wrap(b.3 - a.3),
    ))
}

/// The longest interval between two ground-truth samples that is interpolated, µs.
pub const MAX_GAP_US: i64 = 500_000;
