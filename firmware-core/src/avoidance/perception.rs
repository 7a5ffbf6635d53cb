//! Perception for independent robots: a laser scan into obstacles, and the narrow-passage
//! detector behind the corridor event "narrow passage ahead: switch to line" (Fig. 11 of the
//! paper).
//!
//! # Scan to obstacles ([`extract_obstacles`])
//! Beams with a return (finite, above `min_range`, below the sensor's `max_range`) become points in
//! the world. Consecutive points closer than `cluster_gap + gap_per_metre · range` form a cluster;
//! a beam without a return ends one. A cluster no wider than `max_circle_diameter` becomes a
//! circle: centred where a least-squares circle fit puts it (a laser sees only a post's near side,
//! whose mean lies in front of its centre), or on the points' mean where no plausible circle fits,
//! with the radius reaching its farthest point plus `inflate`. A wider cluster is split by iterative end-point fit (split and merge) into segments,
//! each as thick as its points' largest deviation from it plus `inflate`. Either way **every point
//! of the scan lies inside an extracted obstacle**, so the avoider's clearance to the obstacles is a
//! clearance to what the laser saw. All in static memory (one cluster's points on the stack,
//! [`MAX_SCAN_BEAMS`] at most); if the store fills, the nearest obstacles are kept.
//!
//! # Narrow passages ([`detect_narrow_passage`])
//! The free width ahead is measured in a corridor along the direction of travel, `lookahead` long
//! and 2·`min_width` to each side, cut into slices. In each slice the returns (of that slice and its
//! neighbours, so a slice is as thick as a robot) split the lateral range into free intervals.
//! An interval between two returns is free space the robot could aim for unless the laser saw a
//! surface at its middle (two returns off one wall), even where an obstacle nearer by shadows it;
//! an interval between the outermost return and the window's edge counts only if the laser saw
//! through its middle (what lies behind a wall is unknown, not free). The slice's free width is
//! its widest such interval; a slice with none (a wall across the way) is not a passage. If the
//! narrowest slice's free width is below `min_width`, that is the passage: its centre and width. A
//! gap that opens onto the window's edge is measured up to the edge, so a single wall with open
//! space beside it never reads as narrow. Give the team's direction of travel as `heading`, not the
//! heading of the moment of a robot that is swerving round something: a look-ahead that points
//! into a wall sees no way through there.

use super::obstacle::{Obstacle, ObstacleSource, Obstacles};
use crate::config::MAX_SCAN_BEAMS;
use crate::geometry::{Pose, Vec2};
use crate::sensors::RangeScan;
use core::fmt;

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

/// Why a scan could not be used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PerceptionError {
    /// The scan's geometry (first angle, increment, maximum range) was not finite, or the
    /// increment or range not positive.
    BadScan,
    /// The pose was not finite.
    BadPose,
    /// A parameter was not finite or not positive.
    BadParams,
}

impl fmt::Display for PerceptionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            PerceptionError::BadScan => "range scan geometry not finite or not positive",
            PerceptionError::BadPose => "pose not finite",
            PerceptionError::BadParams => "perception parameter not finite or not positive",
        })
    }
}

impl core::error::Error for PerceptionError {}

fn scan_ok(scan: &RangeScan) -> bool {
    scan.angle_min.is_finite()
        && scan.angle_increment.is_finite()
        && scan.angle_increment > 0.0
        && scan.max_range.is_finite()
        && scan.max_range > 0.0
        && scan.max_range <= super::geom::MAX_SIZE_M
}

fn pose_ok(pose: &Pose) -> bool {
    pose.is_finite() && super::geom::vec_within(pose.position(), super::geom::MAX_COORD_M)
}

/// Words of a [`BeamMask`]: one bit a beam.
const MASK_WORDS: usize = MAX_SCAN_BEAMS.div_ceil(32);

/// Beams of a scan to read as "nothing there" (as if at the sensor's `max_range`): the
/// Controller hides its teammates' returns this way (a teammate is avoided as a moving obstacle,
/// by its heartbeat, and must not narrow a passage). One bit a beam, 24 bytes, instead of a
/// masked copy of the scan (724 bytes).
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
    fn range(&self, scan: &RangeScan, k: usize) -> Option<f32> {
        let r = *scan.ranges.get(k)?;
        Some(if self.contains(k) { scan.max_range } else { r })
    }
}

/// The world points of the beams with a return, with their beam index, via a rotation recurrence
/// (one `sinf`/`cosf` pair per scan, not per beam).
struct Beams<'a> {
    scan: &'a RangeScan,
    mask: &'a BeamMask,
    origin: Vec2,
    /// Direction of the next beam, world frame.
    dir: Vec2,
    step: (f32, f32),
    k: usize,
    min_range: f32,
    invalid: usize,
}

impl<'a> Beams<'a> {
    fn new(scan: &'a RangeScan, mask: &'a BeamMask, pose: Pose, min_range: f32) -> Self {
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
struct Beam {
    range: Option<f32>,
    point: Vec2,
}

impl Iterator for Beams<'_> {
    type Item = Beam;
    fn next(&mut self) -> Option<Beam> {
        let r = self.mask.range(self.scan, self.k)?;
        self.k += 1;
        let dir = self.dir;
        let (c, s) = self.step;
        self.dir = Vec2::new(c * dir.x - s * dir.y, s * dir.x + c * dir.y);
        if !r.is_finite() || r < 0.0 {
            self.invalid += 1;
        }
        let hit = r.is_finite() && r >= self.min_range && r < self.scan.max_range;
        Some(Beam {
            range: hit.then_some(r),
            point: self.origin + dir * if hit { r } else { 0.0 },
        })
    }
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
                    super::geom::norm2(beam.point - q) <= gap * gap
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
    let mut width2 = super::geom::norm2(last - first);
    for &q in pts {
        // fastmath::max: no fmaxf call per point (a NaN distance keeps the running value).
        width2 = crate::fastmath::max(super::geom::norm2(q - first), width2);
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
            let dev2 = super::geom::point_segment_distance2(q, a, b);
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
        radius2 = crate::fastmath::max(super::geom::norm2(q - centre), radius2);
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

/// A narrow passage ahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Passage {
    /// The middle of the free gap, world frame, metres.
    pub centre: Vec2,
    /// The free width, metres (robot radii not subtracted).
    pub width: f32,
    /// How far ahead along the direction of travel, metres.
    pub distance: f32,
}

/// Slices of the look-ahead corridor.
const SLICES: usize = 12;

/// The narrowest free width ahead of a robot at `pose` travelling along `heading` (radians,
/// world), if it is below `min_width` within `lookahead` metres (see the module documentation).
/// `None` when the way ahead is at least `min_width` wide, and for unusable inputs (a bad scan,
/// pose, heading, or a non-positive width or look-ahead). The Controller raises "narrow passage
/// ahead: switch to line" on `Some` for its formation's width.
///
/// ```
/// use firmware_core::avoidance::perception::detect_narrow_passage;
/// use firmware_core::geometry::Pose;
/// use firmware_core::sensors::RangeScan;
///
/// // A corridor 2 m wide seen from its middle, walls at y = ±1 (beams over ±90°, 1° apart).
/// let mut scan = RangeScan::new(-core::f32::consts::FRAC_PI_2, 1f32.to_radians(), 6.0);
/// for k in 0..181 {
///     let a = scan.angle_min + k as f32 * scan.angle_increment;
///     let to_wall = if a.sin().abs() > 1e-3 { 1.0 / a.sin().abs() } else { 6.0 };
///     scan.ranges.push(to_wall.min(6.0)).unwrap();
/// }
/// let pose = Pose::new(0.0, 0.0, 0.0);
/// // A 1.5 m formation fits; a 2.5 m one does not.
/// assert_eq!(detect_narrow_passage(&scan, pose, 0.0, 1.5, 3.0), None);
/// let p = detect_narrow_passage(&scan, pose, 0.0, 2.5, 3.0).unwrap();
/// assert!((p.width - 2.0).abs() < 0.05 && p.centre.y.abs() < 0.05);
/// ```
#[must_use]
pub fn detect_narrow_passage(
    scan: &RangeScan,
    pose: Pose,
    heading: f32,
    min_width: f32,
    lookahead: f32,
) -> Option<Passage> {
    detect_narrow_passage_masked(scan, &BeamMask::NONE, pose, heading, min_width, lookahead)
}

/// [`detect_narrow_passage`] with the beams of `mask` read as "nothing there" (seen free up to
/// the sensor's range).
#[must_use]
pub fn detect_narrow_passage_masked(
    scan: &RangeScan,
    mask: &BeamMask,
    pose: Pose,
    heading: f32,
    min_width: f32,
    lookahead: f32,
) -> Option<Passage> {
    let ok = |v: f32| v.is_finite() && v > 0.0 && v <= 1.0e3;
    if !(scan_ok(scan) && pose_ok(&pose) && heading.is_finite() && ok(min_width) && ok(lookahead)) {
        return None;
    }
    let robot = pose.position();
    let (sin, cos) = crate::fastmath::sin_cos(heading);
    let h = Vec2::new(cos, sin);
    let half = 2.0 * min_width;
    let slice_len = lookahead / SLICES as f32;
    // Every return inside the window as one sortable word: lateral offset in millimetres times 16,
    // plus its slice (at most 12): sorting the words sorts by offset. 4 bytes a return.
    let mut pts: heapless::Vec<i32, MAX_SCAN_BEAMS> = heapless::Vec::new();
    for beam in Beams::new(scan, mask, pose, ExtractParams::default().min_range) {
        if beam.range.is_none() {
            continue;
        }
        let d = beam.point - robot;
        let along = h.dot(&d);
        let across = super::geom::cross(h, d);
        if along < 0.0 || along >= lookahead + slice_len || across.abs() > half {
            continue;
        }
        let slice = ((along / slice_len) as i32).clamp(0, SLICES as i32);
        // |across| ≤ 2 km (min_width ≤ 1 km): at most 2·10⁶ mm, times 16 well inside i32.
        let _ = pts.push((crate::fastmath::round(across * 1000.0) as i32) * 16 + slice);
    }
    sort_words(&mut pts);
    // One pass over the returns in lateral order: each return bounds the free intervals of its
    // own slice and its two neighbours.
    #[derive(Clone, Copy)]
    struct SliceState {
        left_edge: f32,
        any: bool,
        widest: Option<(f32, f32)>, // (width, lateral centre)
    }
    let mut slices = [SliceState {
        left_edge: -half,
        any: false,
        widest: None,
    }; SLICES];
    let lateral = Vec2::new(-h.y, h.x);
    let consider = |st: &mut SliceState, slice: usize, hi: f32, edge: bool| {
        let (lo, width) = (st.left_edge, hi - st.left_edge);
        if width <= 0.0 || st.widest.is_some_and(|(w, _)| width <= w) {
            return;
        }
        let mid = 0.5 * (lo + hi);
        let at = robot + h * ((slice as f32 + 0.5) * slice_len) + lateral * mid;
        // Between two returns, free unless the laser saw a surface there (a hidden gap, in the
        // shadow of something nearer, is room the team may use). Beyond the outermost return,
        // free only where seen free: what lies behind a wall is unknown, not room.
        let usable = match seen(scan, mask, pose, at) {
            Seen::Free => true,
            Seen::Hidden => !edge,
            Seen::Occupied => false,
        };
        if usable {
            st.widest = Some((width, mid));
        }
    };
    for &key in pts.iter() {
        let (s, c) = (
            key.rem_euclid(16) as usize,
            key.div_euclid(16) as f32 * 1.0e-3,
        );
        for t in s.saturating_sub(1)..(s + 2).min(SLICES) {
            if let Some(st) = slices.get_mut(t) {
                consider(st, t, c, !st.any);
                st.any = true;
                st.left_edge = c;
            }
        }
    }
    let mut best: Option<Passage> = None;
    for (slice, st) in slices.iter_mut().enumerate() {
        if !st.any {
            continue;
        }
        consider(st, slice, half, true);
        // No usable interval: nothing known to pass through (a wall across the way, or all
        // hidden). Not a passage; the avoider deals with a blocked way.
        let Some((width, mid)) = st.widest else {
            continue;
        };
        let mid_along = (slice as f32 + 0.5) * slice_len;
        if width < min_width && best.is_none_or(|b| width < b.width) {
            best = Some(Passage {
                centre: robot + h * mid_along + lateral * mid,
                width,
                distance: mid_along,
            });
        }
    }
    best
}

/// What the laser knows of a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Seen {
    /// The beam toward it went beyond it.
    Free,
    /// The beam toward it ended there (within the beam's footprint): the point is on a surface.
    Occupied,
    /// The beam toward it ended short of it, or none points there: unknown.
    Hidden,
}

/// What the beam toward `at` says of it.
fn seen(scan: &RangeScan, mask: &BeamMask, pose: Pose, at: Vec2) -> Seen {
    let d = at - pose.position();
    let dist = super::geom::norm(d);
    let bearing =
        crate::geometry::wrap_angle(crate::fastmath::atan2(d.y, d.x) - pose.theta - scan.angle_min);
    let bearing = if bearing < 0.0 {
        bearing + core::f32::consts::TAU
    } else {
        bearing
    };
    let k = crate::fastmath::round(bearing / scan.angle_increment);
    if !(k >= 0.0 && (k as usize) < scan.ranges.len()) {
        return Seen::Hidden; // outside the field of view
    }
    // A surface seen at a grazing angle spreads over the gap between two beams.
    let footprint = 0.05f32.max(2.0 * dist * scan.angle_increment);
    match mask.range(scan, k as usize) {
        Some(r) if r.is_finite() && r >= scan.max_range => Seen::Free,
        Some(r) if r.is_finite() && r > dist + footprint => Seen::Free,
        Some(r) if r.is_finite() && r >= dist - footprint => Seen::Occupied,
        _ => Seen::Hidden,
    }
}

/// Sorts the passage detector's words ascending: a Shell sort (Ciura's gaps), in place. At most
/// [`MAX_SCAN_BEAMS`] words, and beams come in angular order, mostly near their place already;
/// core's `sort_unstable` is no faster here and costs some 8 KB of flash on a Cortex-M4F.
fn sort_words(v: &mut [i32]) {
    for gap in [57, 23, 10, 4, 1] {
        for i in gap..v.len() {
            let x = v[i];
            let mut j = i;
            while j >= gap && v[j - gap] > x {
                v[j] = v[j - gap];
                j -= gap;
            }
            v[j] = x;
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn words_sort_like_core() {
        let mut rng = crate::rng::Rng::new(5);
        for n in [0usize, 1, 2, 7, 58, 181] {
            for _ in 0..20 {
                let mut v: heapless::Vec<i32, 181> = (0..n)
                    .map(|_| rng.next_u32() as i32 >> (rng.below(24) + 4))
                    .collect();
                let mut want = v.clone();
                want.sort_unstable();
                sort_words(&mut v);
                assert_eq!(v, want);
            }
        }
    }

    use super::*;
    use crate::avoidance::Shape;
    use proptest::prelude::*;

    /// A 181-beam scan over ±90° of circles (centre, radius) and segments (a, b), by ray casting.
    fn cast(pose: Pose, circles: &[(Vec2, f32)], walls: &[(Vec2, Vec2)], max: f32) -> RangeScan {
        let inc = 1f32.to_radians();
        let mut scan = RangeScan::new(-core::f32::consts::FRAC_PI_2, inc, max);
        for k in 0..181 {
            let a = pose.theta - core::f32::consts::FRAC_PI_2 + k as f32 * inc;
            let dir = Vec2::new(a.cos(), a.sin());
            let o = pose.position();
            let mut best = max;
            for &(c, r) in circles {
                let m = o - c;
                let b = m.dot(&dir);
                let disc = b * b - (m.norm_squared() - r * r);
                if disc >= 0.0 {
                    let t = -b - disc.sqrt();
                    if t > 0.0 {
                        best = best.min(t);
                    }
                }
            }
            for &(p, q) in walls {
                let e = q - p;
                let den = dir.x * e.y - dir.y * e.x;
                if den.abs() > 1e-9 {
                    let ap = p - o;
                    let t = (ap.x * e.y - ap.y * e.x) / den;
                    let u = (ap.x * dir.y - ap.y * dir.x) / den;
                    if t > 0.0 && (0.0..=1.0).contains(&u) {
                        best = best.min(t);
                    }
                }
            }
            scan.ranges.push(best).unwrap();
        }
        scan
    }

    fn covered(p: Vec2, obs: &Obstacles) -> bool {
        obs.as_slice().iter().any(|o| o.surface_distance(p) <= 1e-4)
    }

    #[test]
    fn a_post_becomes_a_circle_and_a_wall_a_segment() {
        let pose = Pose::new(0.0, 0.0, 0.0);
        let scan = cast(
            pose,
            &[(Vec2::new(2.0, 0.5), 0.2)],
            &[(Vec2::new(-1.0, -1.0), Vec2::new(4.0, -1.0))],
            4.0,
        );
        let mut out = Obstacles::new();
        let rep = extract_obstacles(&scan, pose, &ExtractParams::default(), &mut out).unwrap();
        assert_eq!(rep.dropped, 0);
        let circles: Vec<_> = out
            .as_slice()
            .iter()
            .filter_map(|o| match o.shape() {
                Shape::Circle { centre, radius } => Some((centre, radius)),
                _ => None,
            })
            .collect();
        let segments = out
            .as_slice()
            .iter()
            .filter(|o| matches!(o.shape(), Shape::Segment { .. }))
            .count();
        // The post: one circle near it, about its size. (At grazing incidence the wall's far end
        // may break off into small circles of its own: the beams spread there.)
        let near_post: Vec<_> = circles
            .iter()
            .filter(|(c, _)| (c - Vec2::new(2.0, 0.5)).norm() < 0.5)
            .collect();
        assert_eq!(near_post.len(), 1, "{out:?}");
        assert!((near_post[0].0 - Vec2::new(2.0, 0.5)).norm() < 0.25);
        assert!(near_post[0].1 < 0.35);
        for (c, _) in &circles {
            assert!(c.y > 0.0 || (c.y + 1.0).abs() < 0.05, "{out:?}");
        }
        // A straight wall seen from one side: one segment.
        assert_eq!(segments, 1, "{out:?}");
    }

    #[test]
    fn posts_are_fitted_at_their_centre() {
        // Seen from the side at 2.5 m, a 0.35 m post shows a short arc: the fit finds the centre
        // the mean of the arc would miss by about half the radius.
        for (x, y, r) in [(2.5f32, 0.0f32, 0.35f32), (1.5, -1.0, 0.2), (0.0, 2.0, 0.3)] {
            let pose = Pose::new(0.0, 0.0, 0.3);
            let scan = cast(pose, &[(Vec2::new(x, y), r)], &[], 4.0);
            let mut out = Obstacles::new();
            extract_obstacles(&scan, pose, &ExtractParams::default(), &mut out).unwrap();
            assert_eq!(out.len(), 1, "{out:?}");
            let Shape::Circle { centre, radius } = out.as_slice()[0].shape() else {
                panic!("{out:?}")
            };
            assert!(
                (centre - Vec2::new(x, y)).norm() < 0.03,
                "{centre:?} for {x},{y},{r}"
            );
            assert!((radius - r).abs() < 0.05, "{radius} for {r}");
        }
    }

    #[test]
    fn bad_scans_are_refused_and_bad_beams_ignored() {
        let pose = Pose::new(0.0, 0.0, 0.0);
        let mut out = Obstacles::new();
        let mut scan = RangeScan::new(0.0, f32::NAN, 4.0);
        assert_eq!(
            extract_obstacles(&scan, pose, &ExtractParams::default(), &mut out),
            Err(PerceptionError::BadScan)
        );
        scan.angle_increment = 0.01;
        for r in [f32::NAN, f32::INFINITY, -1.0, 1.0, 1.0, f32::NEG_INFINITY] {
            scan.ranges.push(r).unwrap();
        }
        let rep = extract_obstacles(&scan, pose, &ExtractParams::default(), &mut out).unwrap();
        assert_eq!(rep.invalid_beams, 4);
        assert_eq!(rep.added, 1);
        let bad_pose = Pose::new(f32::NAN, 0.0, 0.0);
        assert_eq!(
            extract_obstacles(&scan, bad_pose, &ExtractParams::default(), &mut out),
            Err(PerceptionError::BadPose)
        );
        assert_eq!(detect_narrow_passage(&scan, bad_pose, 0.0, 1.0, 3.0), None);
    }

    #[test]
    fn narrow_gap_between_an_obstacle_and_a_wall() {
        // Corridor walls at y = ±1; an obstacle of radius 0.3 at (2.5, −0.3): the free ways are
        // [−1, −0.6] (0.4 m) and [0, 1] (1.0 m) wide.
        let pose = Pose::new(0.0, 0.0, 0.0);
        let walls = [
            (Vec2::new(-1.0, 1.0), Vec2::new(8.0, 1.0)),
            (Vec2::new(-1.0, -1.0), Vec2::new(8.0, -1.0)),
        ];
        let scan = cast(pose, &[(Vec2::new(2.5, -0.3), 0.3)], &walls, 6.0);
        let p = detect_narrow_passage(&scan, pose, 0.0, 1.5, 4.0).expect("narrow");
        assert!((p.width - 1.0).abs() < 0.1, "{p:?}");
        assert!((p.centre.y - 0.5).abs() < 0.1, "{p:?}");
        assert!((p.distance - 2.5).abs() < 0.5, "{p:?}");
        // The corridor itself is 2 m wide: a 1.5 m formation fits where there is no obstacle.
        let clear = cast(pose, &[], &walls, 6.0);
        assert_eq!(detect_narrow_passage(&clear, pose, 0.0, 1.5, 4.0), None);
        // A single wall beside open space is not a passage.
        let one = cast(pose, &[], &walls[..1], 6.0);
        assert_eq!(detect_narrow_passage(&one, pose, 0.0, 1.5, 4.0), None);
        // An obstacle in the open is not a passage either: there is room beside it.
        let open = cast(pose, &[(Vec2::new(2.5, 0.0), 0.3)], &[], 6.0);
        assert_eq!(detect_narrow_passage(&open, pose, 0.0, 1.5, 4.0), None);
    }

    #[test]
    fn beam_mask_sets_and_clears() {
        let mut m = BeamMask::NONE;
        assert!(m.is_empty());
        for k in [0usize, 31, 32, 180] {
            assert!(!m.contains(k));
            m.insert(k);
            assert!(m.contains(k));
        }
        assert!(!m.contains(1) && !m.contains(33) && !m.contains(179));
        // Beyond the largest scan: ignored, never masked.
        m.insert(MAX_SCAN_BEAMS + 100);
        assert!(!m.contains(MAX_SCAN_BEAMS + 100));
        m.clear();
        assert!(m.is_empty() && !m.contains(180));
    }

    proptest! {
        /// A masked beam reads exactly as a return at the sensor's range: both perception
        /// functions give what they give for a copy of the scan with those beams set to it.
        #[test]
        fn a_mask_is_a_copy_with_max_range(
            x in -2.0f32..2.0, y in -2.0f32..2.0, theta in -3.2f32..3.2,
            circles in proptest::collection::vec((-5.0f32..5.0, -5.0f32..5.0, 0.05f32..0.8), 0..5),
            walls in proptest::collection::vec((-5.0f32..5.0, -5.0f32..5.0, -5.0f32..5.0, -5.0f32..5.0), 0..3),
            masked in proptest::collection::vec(0usize..181, 0..60),
            nan_at in proptest::collection::vec(0usize..181, 0..3),
            heading in -3.2f32..3.2, width in 0.5f32..3.0,
        ) {
            let pose = Pose::new(x, y, theta);
            let circles: Vec<_> = circles.iter().map(|&(a, b, r)| (Vec2::new(a, b), r)).collect();
            let walls: Vec<_> = walls.iter().map(|&(a, b, c, d)| (Vec2::new(a, b), Vec2::new(c, d))).collect();
            let mut scan = cast(pose, &circles, &walls, 4.0);
            for &k in &nan_at { scan.ranges[k] = f32::NAN; }
            let mut mask = BeamMask::NONE;
            let mut copy = scan.clone();
            for &k in &masked {
                // As the Controller masks: returns only.
                if scan.ranges[k].is_finite() && scan.ranges[k] < scan.max_range {
                    mask.insert(k);
                    copy.ranges[k] = copy.max_range;
                }
            }
            let params = ExtractParams::default();
            let (mut a, mut b) = (Obstacles::new(), Obstacles::new());
            let ra = extract_obstacles_masked(&scan, &mask, pose, &params, &mut a);
            let rb = extract_obstacles(&copy, pose, &params, &mut b);
            prop_assert_eq!(ra, rb);
            prop_assert_eq!(format!("{a:?}"), format!("{b:?}"));
            prop_assert_eq!(
                detect_narrow_passage_masked(&scan, &mask, pose, heading, width, 3.0),
                detect_narrow_passage(&copy, pose, heading, width, 3.0)
            );
        }

        /// Every return of the scan lies inside an extracted obstacle (when nothing is dropped),
        /// whatever the scene and the pose; NaN beams change nothing.
        #[test]
        fn every_return_is_covered(
            x in -3.0f32..3.0, y in -3.0f32..3.0, theta in -3.2f32..3.2,
            circles in proptest::collection::vec((-5.0f32..5.0, -5.0f32..5.0, 0.05f32..0.8), 0..5),
            walls in proptest::collection::vec((-5.0f32..5.0, -5.0f32..5.0, -5.0f32..5.0, -5.0f32..5.0), 0..3),
            nan_at in proptest::collection::vec(0usize..181, 0..5),
        ) {
            let pose = Pose::new(x, y, theta);
            let circles: Vec<_> = circles.iter().map(|&(a, b, r)| (Vec2::new(a, b), r)).collect();
            let walls: Vec<_> = walls.iter().map(|&(a, b, c, d)| (Vec2::new(a, b), Vec2::new(c, d))).collect();
            let mut scan = cast(pose, &circles, &walls, 4.0);
            for &k in &nan_at { scan.ranges[k] = f32::NAN; }
            let mut out = Obstacles::new();
            let rep = extract_obstacles(&scan, pose, &ExtractParams::default(), &mut out).unwrap();
            prop_assume!(rep.dropped == 0);
            for (p, _) in Beams::new(&scan, &BeamMask::NONE, pose, ExtractParams::default().min_range)
                .filter_map(|b| b.range.map(|r| (b.point, r)))
            {
                prop_assert!(covered(p, &out), "point {p:?} not covered by {out:?}");
            }
        }
    }
}
