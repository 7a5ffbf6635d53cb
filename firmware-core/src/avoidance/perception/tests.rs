//! The perception's promises: posts become circles at their centres, walls segments, every return
//! is covered, a mask is (to the extractor) a copy with those beams at the sensor's range, and
//! opens no way behind a teammate; passages are measured.

use super::beams::Beams;
use super::passage::sort_words;
use crate::avoidance::Obstacles;
use crate::config::MAX_SCAN_BEAMS;
use crate::geometry::Vec2;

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
    // A teammate in the gap, its beams masked, is not what narrows it: the same passage. One
    // well in front of it hides it: then the gap is not reported (another robot sees it).
    for x in [1.5f32, 2.5, 3.0] {
        let mate = (Vec2::new(x, 0.5), 0.2);
        let scan = cast(pose, &[(Vec2::new(2.5, -0.3), 0.3), mate], &walls, 6.0);
        let mask = mask_of(&scan, pose, &[mate]);
        match detect_narrow_passage_masked(&scan, &mask, pose, 0.0, 1.5, 4.0) {
            Some(q) => assert!(
                (q.width - 1.0).abs() < 0.1 && (q.centre.y - 0.5).abs() < 0.1,
                "{x}: {q:?}"
            ),
            None => assert!(x < 2.0, "{x}: the passage round a teammate in it is seen"),
        }
    }
}

#[test]
fn a_wall_across_with_a_slit_is_a_blocked_way_and_a_gap_is_not() {
    // Corridor walls at y = ±2; across it at x = 3, a wall with a 0.3 m slit at y = 1.
    let pose = Pose::new(0.0, 0.0, 0.0);
    let mut walls = [
        (Vec2::new(-1.0, 2.0), Vec2::new(8.0, 2.0)),
        (Vec2::new(-1.0, -2.0), Vec2::new(8.0, -2.0)),
        (Vec2::new(3.0, -2.0), Vec2::new(3.0, 0.85)),
        (Vec2::new(3.0, 1.15), Vec2::new(3.0, 2.0)),
    ];
    let line = |d: f32| Vec2::new(d, 0.0);
    let widths = Widths {
        min: 3.8,
        floor: 0.7,
    };
    let ahead = |scan: &RangeScan| {
        detect_way_ahead_masked(scan, &BeamMask::NONE, pose, 0.0, widths, 4.0, &line)
    };
    let way = ahead(&cast(pose, &[], &walls, 6.0));
    let blocked = way.blocked.expect("blocked");
    assert!((blocked.centre.x - 3.0).abs() < 0.4, "{blocked:?}");
    assert_eq!(way.narrow, None);
    // A 1.5 m gap instead of the slit: a narrow passage, not a blocked way.
    walls[2].1 = Vec2::new(3.0, -0.3);
    walls[3].0 = Vec2::new(3.0, 1.2);
    let way = ahead(&cast(pose, &[], &walls, 6.0));
    assert_eq!(way.blocked, None);
    let p = way.narrow.expect("narrow");
    assert!(
        (p.width - 1.5).abs() < 0.15 && (p.centre.y - 0.45).abs() < 0.15,
        "{p:?}"
    );
    // The open corridor is neither.
    let way = detect_way_ahead_masked(
        &cast(pose, &[], &walls[..2], 6.0),
        &BeamMask::NONE,
        pose,
        0.0,
        widths,
        4.0,
        &line,
    );
    assert_eq!(way, WayAhead::default());
}

#[test]
fn a_wall_cut_by_the_look_ahead_is_no_gap() {
    // A wall across the corridor's south part (the way is north of it) at the far edge of the
    // look-ahead: range noise puts a few of its returns inside the window, most beyond. The
    // room between the returns inside is not a gap (the beams end just behind it, on the wall):
    // the only way is the north one, or none is reported yet. Several depths about the edge.
    let pose = Pose::new(0.0, 0.0, 0.0);
    let (lookahead, slices) = (4.0f32, 12.0f32);
    for i in 0..12 {
        let x = lookahead + lookahead / slices + 0.005 * (i as f32 - 6.0);
        let walls = [
            (Vec2::new(-1.0, 2.33), Vec2::new(12.0, 2.33)),
            (Vec2::new(-1.0, -2.33), Vec2::new(12.0, -2.33)),
            (Vec2::new(x, -2.33), Vec2::new(x, 0.97)),
        ];
        let mut scan = cast(pose, &[], &walls, 8.0);
        for (k, r) in scan.ranges.iter_mut().enumerate() {
            // A few returns short, most long: the few that fall inside are far apart.
            *r += if k % 31 == 0 { -0.04 } else { 0.04 };
        }
        if let Some(p) = detect_narrow_passage(&scan, pose, 0.0, 3.0, lookahead) {
            assert!(p.centre.y > 0.97 && p.centre.y < 2.33, "wall at {x}: {p:?}");
        }
    }
}

/// Beams of `scan` from `pose` that end on one of `discs` (centre, radius): a teammate mask.
fn mask_of(scan: &RangeScan, pose: Pose, discs: &[(Vec2, f32)]) -> BeamMask {
    let mut mask = BeamMask::NONE;
    for (k, &r) in scan.ranges.iter().enumerate() {
        let a = pose.theta + scan.angle_min + k as f32 * scan.angle_increment;
        let hit = pose.position() + Vec2::new(a.cos(), a.sin()) * r;
        if r < scan.max_range && discs.iter().any(|&(c, d)| (hit - c).norm() < d + 0.02) {
            mask.insert(k);
        }
    }
    mask
}

proptest! {
    /// What lies behind a teammate is not seen: a robot in a corridor (walls at y = ±w), among
    /// teammates whose beams are masked and a body that is not (a robot of another team),
    /// never reports a passage centred beyond a wall, whatever it faces and whatever the
    /// formation's width.
    #[test]
    fn a_masked_teammate_opens_no_way_through_the_wall_behind_it(
        half_width in 1.2f32..2.6,
        y in -0.8f32..0.8, theta in -0.5f32..0.5, heading in -0.4f32..0.4,
        mates in proptest::collection::vec((0.5f32..4.0, -1.0f32..1.0, 0.15f32..0.3), 1..5),
        other in (1.0f32..4.0, -1.0f32..1.0),
        width in 1.0f32..4.0,
    ) {
        let pose = Pose::new(0.0, y * half_width, theta);
        let walls = [
            (Vec2::new(-2.0, half_width), Vec2::new(12.0, half_width)),
            (Vec2::new(-2.0, -half_width), Vec2::new(12.0, -half_width)),
        ];
        let mates: Vec<_> = mates
            .iter()
            .map(|&(x, s, r)| (Vec2::new(x, s * (half_width - r - 0.05)), r))
            .collect();
        let mut bodies = mates.clone();
        bodies.push((Vec2::new(other.0, other.1 * (half_width - 0.3)), 0.25));
        let scan = cast(pose, &bodies, &walls, 8.0);
        let mask = mask_of(&scan, pose, &mates);
        let widths = Widths { min: width, floor: 0.7 };
        let line = |d: f32| pose.position() + Vec2::new(d, 0.0);
        let way = detect_way_ahead_masked(&scan, &mask, pose, heading, widths, 4.0, &line);
        if let Some(p) = way.narrow {
            prop_assert!(p.centre.y.abs() < half_width, "{:?}", p);
        }
    }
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
    /// To the obstacle extractor a masked beam reads exactly as a return at the sensor's range:
    /// it gives what it gives for a copy of the scan with those beams set to it. (The passage
    /// detector reads it as free only where the teammate stands:
    /// `a_masked_teammate_opens_no_way_through_the_wall_behind_it`.)
    #[test]
    fn a_mask_is_a_copy_with_max_range(
        x in -2.0f32..2.0, y in -2.0f32..2.0, theta in -3.2f32..3.2,
        circles in proptest::collection::vec((-5.0f32..5.0, -5.0f32..5.0, 0.05f32..0.8), 0..5),
        walls in proptest::collection::vec((-5.0f32..5.0, -5.0f32..5.0, -5.0f32..5.0, -5.0f32..5.0), 0..3),
        masked in proptest::collection::vec(0usize..181, 0..60),
        nan_at in proptest::collection::vec(0usize..181, 0..3),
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
