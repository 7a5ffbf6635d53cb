//! A laser scan into obstacles: clusters of returns, circles fitted to small ones, split-and-merge
//! segments for the rest; every return covered.

use super::beams::{BeamMask, Beams};
use super::{PerceptionError, pose_ok, scan_ok};
use crate::avoidance::obstacle::{Obstacle, ObstacleSource, Obstacles};
use crate::config::MAX_SCAN_BEAMS;
use crate::geometry::{Pose, Vec2};
use crate::sensors::RangeScan;

/// Parameters of [`extract_obstacles`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtractParams {
    /// Consecutive points farther apart than this (plus `gap_per_metre` per metre of range) are
    /// different obstacles, metres.
    pub cluster_gap: f32,
    /// Extra gap allowed per metre of range: the beams spread, radians-like.
    pub gap_per_metre: f32,
    /// Returns nearer than this are the robot itself or noise, metres.
    pub min_range: f32,
    /// Clusters at most this wide become circles, wider ones segments, metres.
    pub max_circle_diameter: f32,
    /// Largest deviation of points from a segment before it is split, metres.
    pub line_tolerance: f32,
    /// Added to every obstacle's size: range noise and the unseen between beams, metres.
    pub inflate: f32,
}

impl Default for ExtractParams {
    fn default() -> Self {
        Self {
            cluster_gap: 0.10,
            gap_per_metre: 0.035,
            min_range: 0.05,
            max_circle_diameter: 0.8,
            line_tolerance: 0.05,
            inflate: 0.02,
        }
    }
}

/// What [`extract_obstacles`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExtractReport {
    /// Obstacles added to the store.
    pub added: usize,
    /// Obstacles that did not fit (the farthest are dropped first).
    pub dropped: usize,
    /// Beams that were NaN, negative or infinite (treated as no return).
    pub invalid_beams: usize,
}

/// Turns a scan taken at `pose` into obstacles appended to `out` (see the module documentation).
/// Scan obstacles are static and of source [`ObstacleSource::Scan`].
///
/// # Errors
/// [`PerceptionError`] if the scan's geometry, the pose or a parameter is not finite; nothing is
/// added then. Bad beams are not an error: they count as no return.
pub fn extract_obstacles(
    scan: &RangeScan,
    pose: Pose,
    params: &ExtractParams,
    out: &mut Obstacles,
) -> Result<ExtractReport, PerceptionError> {
    extract_obstacles_masked(scan, &BeamMask::NONE, pose, params, out)
}

/// [`extract_obstacles`] with the beams of `mask` read as "nothing there".
///
/// # Errors
/// As [`extract_obstacles`].
pub fn extract_obstacles_masked(
    scan: &RangeScan,
    mask: &BeamMask,
    pose: Pose,
    params: &ExtractParams,
    out: &mut Obstacles,
) -> Result<ExtractReport, PerceptionError> {
    if !scan_ok(scan) {
        return Err(PerceptionError::BadScan);
    }
    if !pose_ok(&pose) {
        return Err(PerceptionError::BadPose);
    }
    let p = params;
    let positive = |v: f32| v.is_finite() && v > 0.0 && v <= 1.0e3;
    let non_neg = |v: f32| v.is_finite() && (0.0..=1.0e3).contains(&v);
    if !(positive(p.cluster_gap)
        && non_neg(p.gap_per_metre)
        && non_neg(p.min_range)
        && positive(p.max_circle_diameter)
        && positive(p.line_tolerance)
        && non_neg(p.inflate))
    {
        return Err(PerceptionError::BadParams);
    }
    let robot = pose.position();
    let mut report = ExtractReport::default();
    let mut cluster: heapless::Vec<Vec2, MAX_SCAN_BEAMS> = heapless::Vec::new();
    let mut last: Option<Vec2> = None;
    let mut beams = Beams::new(scan, mask, pose, p.min_range);
    for beam in beams.by_ref() {
        match beam.range {
            Some(r) => {
                let joins = last.is_some_and(|q| {
                    let gap = p.cluster_gap + p.gap_per_metre * r;
                    crate::geometry::norm2(beam.point - q) <= gap * gap
                });
                if !joins {
                    emit_cluster(&cluster, p, robot, out, &mut report);
                    cluster.clear();
                }
                // Capacity is the most beams a scan holds: this cannot fail.
                let _ = cluster.push(beam.point);
                last = Some(beam.point);
            }
            None => {
                emit_cluster(&cluster, p, robot, out, &mut report);
                cluster.clear();
                last = None;
            }
        }
    }
    emit_cluster(&cluster, p, robot, out, &mut report);
    report.invalid_beams = beams.invalid;
    Ok(report)
}

fn add(o: Obstacle, robot: Vec2, out: &mut Obstacles, report: &mut ExtractReport) {
    match out.push_nearest(o, robot) {
        Ok(()) => report.added += 1,
        Err(_) => report.dropped += 1,
    }
}

fn emit_cluster(
    pts: &[Vec2],
    p: &ExtractParams,
    robot: Vec2,
    out: &mut Obstacles,
    report: &mut ExtractReport,
) {
    let (Some(&first), Some(&last)) = (pts.first(), pts.last()) else {
        return;
    };
    // Width: the larger of the end-to-end chord and the farthest point from the first.
    let mut width2 = crate::geometry::norm2(last - first);
    for &q in pts {
        // fastmath::max: no fmaxf call per point (a NaN distance keeps the running value).
        width2 = crate::fastmath::max(crate::geometry::norm2(q - first), width2);
    }
    if width2 <= p.max_circle_diameter * p.max_circle_diameter {
        emit_circle(pts, p, robot, out, report);
        return;
    }
    // Split and merge with an explicit, bounded stack of index ranges.
    let mut stack: heapless::Vec<(usize, usize), 32> = heapless::Vec::new();
    let _ = stack.push((0, pts.len() - 1));
    while let Some((i, j)) = stack.pop() {
        let (Some(&a), Some(&b)) = (pts.get(i), pts.get(j)) else {
            continue;
        };
        // Squared deviations: one square root per segment, not per point.
        let mut worst = (i, 0.0f32);
        for (k, &q) in pts.iter().enumerate().take(j + 1).skip(i) {
            let dev2 = crate::geometry::point_segment_distance2(q, a, b);
            if dev2 > worst.1 {
                worst = (k, dev2);
            }
        }
        let tol2 = p.line_tolerance * p.line_tolerance;
        let split = worst.1 > tol2 && j > i + 1 && worst.0 > i && worst.0 < j;
        if split && stack.len() + 2 <= stack.capacity() {
            let _ = stack.push((worst.0, j));
            let _ = stack.push((i, worst.0));
            continue;
        }
        // A segment covering every point of [i, j] (thick enough if the stack ran out).
        let deviation = crate::fastmath::sqrt(worst.1);
        match Obstacle::segment(ObstacleSource::Scan, a, b, deviation + p.inflate) {
            Ok(o) => add(o, robot, out, report),
            Err(_) => report.dropped += 1,
        }
    }
}

fn emit_circle(
    pts: &[Vec2],
    p: &ExtractParams,
    robot: Vec2,
    out: &mut Obstacles,
    report: &mut ExtractReport,
) {
    let mut sum = Vec2::zeros();
    for &q in pts {
        sum += q;
    }
    let mean = sum / pts.len() as f32;
    let centre = fit_circle_centre(pts, mean, robot, 0.5 * p.max_circle_diameter).unwrap_or(mean);
    let mut radius2 = 0.0f32;
    for &q in pts {
        radius2 = crate::fastmath::max(crate::geometry::norm2(q - centre), radius2);
    }
    let radius = crate::fastmath::sqrt(radius2) + p.inflate.max(1e-3);
    match Obstacle::circle(ObstacleSource::Scan, centre, radius) {
        Ok(o) => add(o, robot, out, report),
        Err(_) => report.dropped += 1,
    }
}

/// The centre of the least-squares circle through the points (the algebraic fit of Kåsa, in
/// coordinates centred on their mean for conditioning), if it is plausible for a post seen from
/// `robot`: at least three points not on a line, a radius up to `max_radius`, and the centre
/// behind the points as the robot sees them. A laser sees only the near side of a post; the mean of
/// those points lies in front of its centre, the fit does not.
fn fit_circle_centre(pts: &[Vec2], mean: Vec2, robot: Vec2, max_radius: f32) -> Option<Vec2> {
    if pts.len() < 3 {
        return None;
    }
    let (mut suu, mut svv, mut suv) = (0.0f32, 0.0f32, 0.0f32);
    let (mut suuu, mut svvv, mut suvv, mut suuv) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    for &q in pts {
        let (u, v) = (q.x - mean.x, q.y - mean.y);
        let (uu, vv) = (u * u, v * v);
        suu += uu;
        svv += vv;
        suv += u * v;
        suuu += uu * u;
        svvv += vv * v;
        suvv += u * vv;
        suuv += uu * v;
    }
    let det = suu * svv - suv * suv;
    // Nearly collinear points (a flat piece of wall): no circle.
    if det.is_nan() || det <= 1e-3 * (suu + svv) * (suu + svv) {
        return None;
    }
    let (bu, bv) = (-(suuu + suvv), -(suuv + svvv));
    let d = (bu * svv - bv * suv) / det;
    let e = (suu * bv - suv * bu) / det;
    let f = -(suu + svv) / pts.len() as f32;
    let r2 = 0.25 * (d * d + e * e) - f;
    let centre = mean + Vec2::new(-0.5 * d, -0.5 * e);
    let plausible = r2.is_finite()
        && r2 > 0.0
        && r2 <= max_radius * max_radius
        && (centre - mean).dot(&(mean - robot)) > 0.0;
    plausible.then_some(centre)
}
