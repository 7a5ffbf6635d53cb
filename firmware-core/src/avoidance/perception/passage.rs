//! The narrow-passage detector: the free width ahead along the direction of travel.

use super::beams::{BeamMask, Beams};
use super::extract::ExtractParams;
use super::{pose_ok, scan_ok};
use crate::config::MAX_SCAN_BEAMS;
use crate::geometry::{Pose, Vec2};
use crate::sensors::RangeScan;

/// A narrow passage ahead: a slice of the way ahead whose widest usable interval is below the
/// width asked for, and seen free (not only hidden behind something nearer).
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

/// [`detect_narrow_passage`] with the beams of `mask` read as a teammate's: no return, free
/// where the teammate stands, and room behind it for the width of the way, though not seen.
#[must_use]
pub fn detect_narrow_passage_masked(
    scan: &RangeScan,
    mask: &BeamMask,
    pose: Pose,
    heading: f32,
    min_width: f32,
    lookahead: f32,
) -> Option<Passage> {
    let widths = Widths {
        min: min_width,
        floor: 0.0,
    };
    let line = |_: f32| Vec2::zeros();
    detect_way_ahead_masked(scan, mask, pose, heading, widths, lookahead, &line).narrow
}

/// The widths [`detect_way_ahead_masked`] compares the free ways with, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Widths {
    /// A way narrower than this is a narrow passage (the formation's width plus clearance).
    pub min: f32,
    /// A way narrower than this is no way at all (the narrowest formation: one body and its
    /// margins); 0 counts every usable interval as a way.
    pub floor: f32,
}

/// What the laser shows of the way ahead: the narrowest passage below `min` if it is at least
/// `floor` wide, and the nearest place where no usable interval is `floor` wide.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WayAhead {
    /// The narrowest passage ahead, as [`detect_narrow_passage`] gives it.
    pub narrow: Option<Passage>,
    /// The nearest slice of the look-ahead with returns whose widest usable interval is below
    /// the floor, and where the way is seen closed (`centre` on the line of travel, `width` its
    /// widest interval, 0 for none): the way is blocked there.
    pub blocked: Option<Passage>,
}

/// [`detect_narrow_passage_masked`] that also says where the way ahead is blocked: no usable
/// interval of a slice is `widths.floor` wide, and the beam toward the way's point `way_at(d)`
/// at that distance `d` ahead (the route's, for a team on one) ends within a slice of it. A narrowest way below the floor is
/// no passage. Empty for unusable inputs, as [`detect_narrow_passage`].
#[must_use]
pub fn detect_way_ahead_masked(
    scan: &RangeScan,
    mask: &BeamMask,
    pose: Pose,
    heading: f32,
    widths: Widths,
    lookahead: f32,
    way_at: &dyn Fn(f32) -> Vec2,
) -> WayAhead {
    let min_width = widths.min;
    let ok = |v: f32| v.is_finite() && v > 0.0 && v <= 1.0e3;
    let floor_ok = widths.floor.is_finite() && widths.floor >= 0.0;
    if !(scan_ok(scan)
        && pose_ok(&pose)
        && heading.is_finite()
        && ok(min_width)
        && floor_ok
        && ok(lookahead))
    {
        return WayAhead::default();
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
        let across = crate::geometry::cross(h, d);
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
        widest: Option<(f32, f32, bool)>, // (width, lateral centre, seen free)
    }
    let mut slices = [SliceState {
        left_edge: -half,
        any: false,
        widest: None,
    }; SLICES];
    let lateral = Vec2::new(-h.y, h.x);
    let consider = |st: &mut SliceState, slice: usize, hi: f32, edge: bool| {
        let (lo, width) = (st.left_edge, hi - st.left_edge);
        if width <= 0.0 || st.widest.is_some_and(|(w, _, _)| width <= w) {
            return;
        }
        let mid = 0.5 * (lo + hi);
        let at = robot + h * ((slice as f32 + 0.5) * slice_len) + lateral * mid;
        // Between two returns, free unless the laser saw a surface there (a hidden gap, in the
        // shadow of something nearer, is room the team may use). Beyond the outermost return,
        // free only where seen free: what lies behind a wall is unknown, not room. In a
        // teammate's shadow, room either way: the teammate moves with the team.
        let (usable, seen_free) = match seen(scan, mask, pose, at, slice_len) {
            Seen::Free => (true, true),
            Seen::Hidden => (!edge, false),
            Seen::Shadow => (true, false),
            Seen::Occupied => (false, false),
        };
        if usable {
            st.widest = Some((width, mid, seen_free));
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
    // The way is closed at a point when the beam toward it ends there, within a slice of it:
    // not beyond (seen open), nor well short of it (hidden by something nearer, such as a
    // teammate whose beams the mask missed: nothing known of the way).
    let closes = |at: Vec2| {
        beam_toward(scan, mask, pose, at)
            .is_some_and(|(r, dist, _)| r < scan.max_range && (r - dist).abs() <= slice_len)
    };
    let mut way = WayAhead::default();
    let mut narrowest: Option<Passage> = None;
    for (slice, st) in slices.iter_mut().enumerate() {
        if !st.any {
            continue;
        }
        consider(st, slice, half, true);
        let mid_along = (slice as f32 + 0.5) * slice_len;
        // No usable interval at least the floor wide: nothing known to pass through (a wall
        // across the way, or all hidden). Not a passage: the way is blocked here.
        let (width, mid, _) = st.widest.unwrap_or((0.0, 0.0, false));
        let at = Passage {
            centre: robot + h * mid_along + lateral * mid,
            width,
            distance: mid_along,
        };
        // Blocked: no usable interval the floor wide, and the way closed there (a slice whose
        // returns are few, of walls at a grazing angle, has no usable interval either, but the
        // way through it is seen open).
        let centre = robot + h * mid_along;
        if widths.floor > 0.0
            && (st.widest.is_none() || width < widths.floor)
            && way.blocked.is_none()
            && closes(way_at(mid_along))
        {
            way.blocked = Some(Passage { centre, ..at });
        }
        // Hidden room counts for the width of the way, but only room seen free is a place to
        // steer to: in a teammate's shadow on a wall, the "gap" between the wall's returns lies
        // behind the wall. A slice whose widest way is hidden is not reported (another robot
        // may see it).
        if st.widest.is_some_and(|(_, _, seen_free)| seen_free)
            && width < min_width
            && narrowest.is_none_or(|b| width < b.width)
        {
            narrowest = Some(at);
        }
    }
    // The narrowest way below the floor is no passage (a wall seen through a teammate's shadow,
    // or a dead end): then none is reported.
    way.narrow = narrowest.filter(|p| p.width >= widths.floor);
    way
}

/// What the laser knows of a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Seen {
    /// The beam toward it went beyond it, and beyond the returns that bound its slice.
    Free,
    /// The beam toward it ended there (within the beam's footprint) or just behind it, within
    /// the returns' reach: the point is on, or bounded by, a surface.
    Occupied,
    /// The beam toward it ended short of it, or none points there: unknown.
    Hidden,
    /// A teammate's beam (masked) passes it, well behind the teammate: unknown, but the teammate
    /// moves with the team, so what it hides is room for the width of the way (never a narrowing
    /// or a dead end of its making), though not a place seen free.
    Shadow,
}

/// The range of the beam toward `at` as perception reads it (masked: the sensor's range), the
/// distance to `at`, and the beam's index; `None` outside the field of view or for a beam
/// without a valid range.
fn beam_toward(
    scan: &RangeScan,
    mask: &BeamMask,
    pose: Pose,
    at: Vec2,
) -> Option<(f32, f32, usize)> {
    let d = at - pose.position();
    let dist = crate::geometry::norm(d);
    let bearing =
        crate::fastmath::wrap(crate::fastmath::atan2(d.y, d.x) - pose.theta - scan.angle_min);
    let bearing = if bearing < 0.0 {
        bearing + core::f32::consts::TAU
    } else {
        bearing
    };
    let k = crate::fastmath::round(bearing / scan.angle_increment);
    if !(k >= 0.0 && (k as usize) < scan.ranges.len()) {
        return None;
    }
    mask.range(scan, k as usize)
        .filter(|r| r.is_finite())
        .map(|r| (r, dist, k as usize))
}

/// What the beam toward `at`, a point at the depth of a slice `slice_len` deep, says of it. A
/// slice's intervals are bounded by returns up to a slice beyond it, so the point is seen free
/// only if the beam went past those too: a surface within that reach behind the point is what
/// bounds the interval (the far side of an obstacle the look-ahead cuts through, say), not room.
fn seen(scan: &RangeScan, mask: &BeamMask, pose: Pose, at: Vec2, slice_len: f32) -> Seen {
    // Outside the field of view, or no valid range: unknown.
    let Some((r, dist, k)) = beam_toward(scan, mask, pose, at) else {
        return Seen::Hidden;
    };
    // A surface seen at a grazing angle spreads over the gap between two beams.
    let footprint = 0.05f32.max(2.0 * dist * scan.angle_increment);
    // A teammate's beam: the teammate is no obstacle where it stands (within a slice of its
    // near side), but what lies behind it is not seen.
    if mask.contains(k)
        && scan
            .ranges
            .get(k)
            .is_some_and(|&t| t + slice_len < dist - footprint)
    {
        return Seen::Shadow;
    }
    if r >= scan.max_range || r > dist + footprint + 1.5 * slice_len {
        Seen::Free
    } else if r >= dist - footprint {
        Seen::Occupied
    } else {
        Seen::Hidden
    }
}

/// Sorts the passage detector's words ascending: a Shell sort (Ciura's gaps), in place. At most
/// [`MAX_SCAN_BEAMS`] words, and beams come in angular order, mostly near their place already;
/// core's `sort_unstable` is no faster here and brings its pattern-defeating quicksort into flash
/// (see the flash figure of `firmware-mcu/expected/budget.json`).
pub(super) fn sort_words(v: &mut [i32]) {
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
