//! The particle filter of Section 2.2, through its public API: the motion model's moments, the
//! measurement models (landmarks, teammates as uncertain moving landmarks, range-only rings),
//! recovery from a kidnapping, the validity q(t), the belief summary on the wire, and that no
//! input, however extreme, yields a NaN.

use firmware_core::geometry::{Pose, Vec2};
use firmware_core::localization::{
    Bounds, CalibrationConfig, Covariance2, FilterConfig, Landmark, LandmarkMap, MotionNoise,
    ParticleFilter, TeammateBelief, UpdateError,
};
use firmware_core::rng::Rng;
use firmware_core::sensors::{MarkerKind, OdometryDelta, Sighting, SightingTarget};
use firmware_core::time::{Duration, Instant};
use proptest::prelude::*;
use protocol::{Alpha, Link, Message, RobotId, Slot, TeamKey};

fn map() -> LandmarkMap {
    let mut map = LandmarkMap::new();
    let spots = [
        (-4.0, -4.0),
        (4.0, -4.0),
        (4.0, 4.0),
        (-4.0, 4.0),
        (0.0, 5.0),
        (5.0, 0.0),
        (-1.0, -5.0),
        (-5.0, 1.0),
    ];
    for (id, (x, y)) in spots.into_iter().enumerate() {
        map.add(Landmark {
            id: id as u8,
            position: Vec2::new(x, y),
            sigma_m: 0.0,
        })
        .unwrap();
    }
    map
}

fn config() -> FilterConfig {
    FilterConfig {
        bounds: Bounds::new(-6.0, -6.0, 6.0, 6.0),
        ..FilterConfig::DEFAULT
    }
}

/// A noisy range-bearing sighting of `target` from `pose`.
fn sight(
    pose: Pose,
    target: Vec2,
    rng: &mut Rng,
    what: SightingTarget,
    kind: MarkerKind,
) -> Sighting {
    let (dx, dy) = (target.x - pose.x, target.y - pose.y);
    let range = (dx * dx + dy * dy).sqrt() + 0.03 * rng.normal();
    let bearing = dy.atan2(dx) - pose.theta + 0.02 * rng.normal();
    Sighting {
        target: what,
        kind,
        range_m: range.max(0.0),
        bearing_rad: Some(bearing),
    }
}

fn error(filter: &ParticleFilter<256>, truth: Pose) -> f32 {
    let e = filter.estimate().pose;
    ((e.x - truth.x).powi(2) + (e.y - truth.y).powi(2)).sqrt()
}

/// Moves `truth` by a body-frame step.
fn step(truth: Pose, d: &OdometryDelta) -> Pose {
    let (s, c) = truth.theta.sin_cos();
    Pose::new(
        truth.x + c * d.dx - s * d.dy,
        truth.y + s * d.dx + c * d.dy,
        truth.theta + d.dtheta,
    )
}

/// Drives a circle for `steps` 10 Hz steps, sighting every landmark within 7 m each step.
fn drive(
    filter: &mut ParticleFilter<256>,
    truth: &mut Pose,
    now: &mut Instant,
    steps: usize,
    rng: &mut Rng,
    map: &LandmarkMap,
) {
    let d = OdometryDelta {
        dx: 0.05,
        dy: 0.0,
        dtheta: 0.02,
    };
    for _ in 0..steps {
        *now += Duration::from_millis(100);
        *truth = step(*truth, &d);
        filter.predict(&d).unwrap();
        for l in map.landmarks() {
            if (l.position - truth.position()).norm() < 7.0 {
                let s = sight(
                    *truth,
                    l.position,
                    rng,
                    SightingTarget::Landmark(l.id),
                    MarkerKind::Landmark,
                );
                filter.update_landmark(&s, map, *now).unwrap();
            }
        }
        filter.resample_if_needed();
    }
}

#[test]
fn kidnapped_robot_recovers_through_random_particles() {
    let map = map();
    let mut rng = Rng::new(5);
    let mut truth = Pose::new(-2.0, -1.0, 0.3);
    let mut filter = ParticleFilter::<256>::new_checked(config(), 1).unwrap();
    filter.init_pose(truth, 0.1, 0.05).unwrap();
    let mut now = Instant::ZERO;
    drive(&mut filter, &mut truth, &mut now, 100, &mut rng, &map);
    assert!(
        error(&filter, truth) < 0.1,
        "localized before: {}",
        error(&filter, truth)
    );
    let q_before = filter.validity(now);

    // Carried off without its knowledge: 5 m away, turned by 2 rad.
    truth = Pose::new(truth.x + 3.0, truth.y + 4.0, truth.theta + 2.0);
    let mut without_recovery = ParticleFilter::<256>::new_checked(
        FilterConfig {
            recovery_alpha_slow: 0.0,
            ..config()
        },
        1,
    )
    .unwrap();
    without_recovery
        .init_pose(filter.estimate().pose, 0.05, 0.02)
        .unwrap();
    let mut truth2 = truth;
    let mut now2 = now;

    drive(&mut filter, &mut truth, &mut now, 10, &mut rng, &map);
    let q_lost = filter.validity(now);
    assert!(
        q_lost < q_before,
        "q should fall when lost: {q_lost} vs {q_before}"
    );
    drive(&mut filter, &mut truth, &mut now, 290, &mut rng, &map);
    assert!(
        error(&filter, truth) < 0.15,
        "recovered: {}",
        error(&filter, truth)
    );
    assert!(filter.validity(now) > 0.5);

    // The same kidnapping without augmented MCL stays lost: the recovery is what did it.
    drive(
        &mut without_recovery,
        &mut truth2,
        &mut now2,
        300,
        &mut rng,
        &map,
    );
    assert!(
        error(&without_recovery, truth2) > 1.0,
        "without recovery: {}",
        error(&without_recovery, truth2)
    );
}

#[test]
fn global_localization_from_uniform_start() {
    let map = map();
    let mut rng = Rng::new(9);
    let mut truth = Pose::new(1.0, 2.0, -1.0);
    let mut filter = ParticleFilter::<256>::new_checked(config(), 3).unwrap();
    filter.init_uniform();
    let mut now = Instant::ZERO;
    drive(&mut filter, &mut truth, &mut now, 300, &mut rng, &map);
    assert!(error(&filter, truth) < 0.15, "{}", error(&filter, truth));
}

/// One predict from a point belief: the particles' sample moments are the model's.
#[test]
fn motion_model_moments_match_the_noise_model() {
    let motion = MotionNoise {
        rot_rot: 0.02,
        rot_trans: 0.01,
        trans_trans: 0.03,
        trans_rot: 0.004,
        strafe_trans: 0.005,
        trans_walk: 0.002,
        rot_walk: 0.003,
        turn_walk: 0.01,
    };
    let cfg = FilterConfig { motion, ..config() };
    for (dx, dy, dth) in [
        (0.3f32, 0.0f32, 0.2f32),
        (0.0, 0.25, -0.1),
        (0.2, -0.2, 0.0),
    ] {
        let (t2, r2) = (dx * dx + dy * dy, dth * dth);
        let t = t2.sqrt();
        let var_rot = motion.rot_rot * r2
            + motion.rot_trans * t2
            + motion.rot_walk * t
            + motion.turn_walk * dth.abs();
        let var_along = motion.trans_trans * t2 + motion.trans_rot * r2 + motion.trans_walk * t;
        let var_across = motion.strafe_trans * t2 + motion.trans_rot * r2 + motion.trans_walk * t;
        let (ux, uy) = (dx / t, dy / t);
        let (mut n, mut sa, mut saa, mut sc, mut scc, mut sr, mut srr) =
            (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for seed in 0..40 {
            let mut f = ParticleFilter::<512>::new_checked(cfg, seed).unwrap();
            f.init_pose(Pose::new(0.0, 0.0, 0.0), 0.0, 0.0).unwrap();
            f.predict(&OdometryDelta {
                dx,
                dy,
                dtheta: dth,
            })
            .unwrap();
            for (p, _) in f.particles() {
                let (ex, ey) = ((p.x - dx) as f64, (p.y - dy) as f64);
                let along = ex * ux as f64 + ey * uy as f64;
                let across = -ex * uy as f64 + ey * ux as f64;
                let rot = (p.theta - dth) as f64;
                n += 1.0;
                sa += along;
                saa += along * along;
                sc += across;
                scc += across * across;
                sr += rot;
                srr += rot * rot;
            }
        }
        let check = |name: &str, s: f64, ss: f64, var: f32| {
            let mean = s / n;
            let v = ss / n - mean * mean;
            let sd = (var as f64).sqrt();
            assert!(
                mean.abs() < 4.0 * sd / n.sqrt() + 1e-6,
                "{name}: mean {mean}, σ {sd}"
            );
            assert!(
                (v / var as f64 - 1.0).abs() < 0.03,
                "{name}: variance {v} vs {var}"
            );
        };
        check("along", sa, saa, var_along);
        check("across", sc, scc, var_across);
        check("rotation", sr, srr, var_rot);
    }
}

#[test]
fn zero_motion_adds_no_noise() {
    let mut f = ParticleFilter::<128>::new_checked(config(), 1).unwrap();
    f.init_pose(Pose::new(1.0, 1.0, 1.0), 0.2, 0.1).unwrap();
    let before: Vec<_> = f.particles().collect();
    f.predict(&OdometryDelta::ZERO).unwrap();
    assert_eq!(before, f.particles().collect::<Vec<_>>());
}

#[test]
fn landmark_update_pulls_toward_truth_and_tightens() {
    let map = map();
    let truth = Pose::new(0.0, 0.0, 0.0);
    let mut rng = Rng::new(2);
    let mut f = ParticleFilter::<256>::new_checked(config(), 4).unwrap();
    // The prior is off by 0.3 m in x and 0.2 m in y, with 0.3 m of spread.
    f.init_pose(Pose::new(0.3, -0.2, 0.0), 0.3, 0.05).unwrap();
    let before = f.estimate();
    for l in map.landmarks().iter().filter(|l| l.position.norm() < 6.0) {
        let id = l.id;
        let s = sight(
            truth,
            l.position,
            &mut rng,
            SightingTarget::Landmark(id),
            MarkerKind::Landmark,
        );
        let report = f.update_landmark(&s, &map, Instant::ZERO).unwrap();
        assert!(report.likelihood > 0.0 && report.likelihood <= 1.0);
    }
    let after = f.estimate();
    let dist =
        |e: &firmware_core::localization::Estimate| (e.pose.x.powi(2) + e.pose.y.powi(2)).sqrt();
    assert!(
        dist(&after) < 0.5 * dist(&before),
        "{before:?} -> {after:?}"
    );
    let spread = |e: &firmware_core::localization::Estimate| e.covariance.xx + e.covariance.yy;
    assert!(
        spread(&after) < 0.5 * spread(&before),
        "{before:?} -> {after:?}"
    );
    assert!(f.effective_sample_size() < 256.0);
}

#[test]
fn two_range_only_rings_fix_a_position() {
    // Sequenced-colour markers: range only. Two teammates at known places; the robot's prior is
    // a 0.7 m blob. One ring leaves an arc; the other teammate's ring, seen 100 ms later, cuts
    // it; the robot keeps seeing one or the other while it creeps forward.
    let a = Vec2::new(4.0, 1.0);
    let b = Vec2::new(1.0, 5.0);
    // "The calculated distance is relatively accurate" (Section 2.2): 2 cm + 1 %.
    let mut cfg = config();
    cfg.sequenced_colour.range_sigma_m = 0.02;
    cfg.sequenced_colour.range_sigma_rel = 0.01;
    let mut f = ParticleFilter::<256>::new_checked(cfg, 8).unwrap();
    let mut truth = Pose::new(1.0, 1.0, 0.5);
    f.init_pose(Pose::new(1.5, 0.4, 0.5), 0.7, 0.1).unwrap();
    let belief = |p: Vec2| {
        TeammateBelief::new_checked(p, Covariance2::isotropic(0.0004), 0.9, Instant::ZERO).unwrap()
    };
    let mut rng = Rng::new(1);
    let mut ring = |truth: Pose, target: Vec2, id: u8| Sighting {
        target: SightingTarget::Robot(RobotId(id)),
        kind: MarkerKind::SequencedColour,
        range_m: (target - truth.position()).norm() + 0.01 * rng.normal(),
        bearing_rad: None,
    };
    let d = OdometryDelta {
        dx: 0.01,
        dy: 0.0,
        dtheta: 0.0,
    };
    let s = ring(truth, a, 1);
    f.update_teammate(&s, &belief(a), Instant::ZERO).unwrap();
    let one = f.estimate();
    // One ring: the spread along it stays large.
    assert!(one.covariance.xx + one.covariance.yy > 0.05, "{one:?}");
    for k in 0..20 {
        truth = step(truth, &d);
        f.predict(&d).unwrap();
        let (target, id) = if k % 2 == 0 { (b, 2) } else { (a, 1) };
        let s = ring(truth, target, id);
        f.update_teammate(&s, &belief(target), Instant::ZERO)
            .unwrap();
        f.resample_if_needed();
    }
    let two = f.estimate();
    let e = (two.pose.position() - truth.position()).norm();
    assert!(e < 0.1, "two rings: error {e}, {two:?}");
    assert!(two.covariance.xx + two.covariance.yy < 0.02, "{two:?}");
}

#[test]
fn single_colour_markers_only_count_at_short_range() {
    let mut f = ParticleFilter::<128>::new_checked(config(), 1).unwrap();
    f.init_pose(Pose::new(0.0, 0.0, 0.0), 0.1, 0.05).unwrap();
    let belief =
        TeammateBelief::new_checked(Vec2::new(5.0, 0.0), Covariance2::ZERO, 0.9, Instant::ZERO)
            .unwrap();
    let far = Sighting {
        target: SightingTarget::Robot(RobotId(1)),
        kind: MarkerKind::SingleColour,
        range_m: 5.0,
        bearing_rad: Some(0.0),
    };
    assert_eq!(
        f.update_teammate(&far, &belief, Instant::ZERO),
        Err(UpdateError::OutOfRange)
    );
    let as_landmark = Sighting {
        kind: MarkerKind::Landmark,
        ..far
    };
    assert_eq!(
        f.update_teammate(&as_landmark, &belief, Instant::ZERO),
        Err(UpdateError::WrongKind)
    );
    let stale = Instant::ZERO + Duration::from_secs(60);
    let near = Sighting {
        range_m: 2.0,
        ..far
    };
    assert_eq!(
        f.update_teammate(&near, &belief, stale),
        Err(UpdateError::StaleBelief)
    );
}

fn ess_after_teammate_sighting(sigma_teammate: f32, seed: u64, offset: (f32, f32)) -> f32 {
    let mut f = ParticleFilter::<256>::new_checked(config(), seed).unwrap();
    f.init_pose(Pose::new(offset.0, offset.1, 0.0), 0.4, 0.1)
        .unwrap();
    let belief = TeammateBelief::new_checked(
        Vec2::new(2.0, 0.5),
        Covariance2::isotropic(sigma_teammate * sigma_teammate),
        0.8,
        Instant::ZERO,
    )
    .unwrap();
    let s = Sighting {
        target: SightingTarget::Robot(RobotId(1)),
        kind: MarkerKind::SingleColour,
        range_m: (2.0f32 * 2.0 + 0.25).sqrt(),
        bearing_rad: Some(0.5f32.atan2(2.0)),
    };
    f.update_teammate(&s, &belief, Instant::ZERO)
        .unwrap()
        .effective_sample_size
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Eq. 4: the teammate is an uncertain landmark. A larger teammate covariance gives a
    /// flatter likelihood: the effective sample size after the update never falls.
    #[test]
    fn teammate_uncertainty_widens_the_likelihood(
        s1 in 0.0f32..1.0, extra in 0.05f32..2.0, seed in 0u64..1000,
        ox in -0.5f32..0.5, oy in -0.5f32..0.5,
    ) {
        let tight = ess_after_teammate_sighting(s1, seed, (ox, oy));
        let wide = ess_after_teammate_sighting(s1 + extra, seed, (ox, oy));
        prop_assert!(wide >= tight * 0.999, "σ {s1} -> {}: ESS {tight} -> {wide}", s1 + extra);
    }
}

#[test]
fn an_unknown_teammate_changes_almost_nothing() {
    // σ = 62.9 m (the wire's "unknown"): the sighting carries no information.
    let ess = ess_after_teammate_sighting(62.9, 1, (0.0, 0.0));
    assert!(ess > 0.99 * 256.0, "{ess}");
    let sharp = ess_after_teammate_sighting(0.01, 1, (0.0, 0.0));
    assert!(sharp < 0.5 * 256.0, "{sharp}");
}

#[test]
fn validity_falls_with_a_dead_camera_and_rises_with_sightings() {
    let map = map();
    let mut rng = Rng::new(3);
    let mut truth = Pose::new(0.0, 0.0, 0.0);
    let mut f = ParticleFilter::<256>::new_checked(config(), 2).unwrap();
    f.init_pose(truth, 0.3, 0.1).unwrap();
    let mut now = Instant::ZERO;
    assert!(f.validity(now) < 0.01, "nothing recognised yet");
    drive(&mut f, &mut truth, &mut now, 50, &mut rng, &map);
    let q_seen = f.validity(now);
    assert!(q_seen > 0.5, "{q_seen}");

    // The camera dies; the robot first stands still (its particles do not spread), then moves.
    let mut last = q_seen;
    for k in 0..60 {
        now += Duration::from_millis(500);
        if k >= 30 {
            f.predict(&OdometryDelta {
                dx: 0.05,
                dy: 0.0,
                dtheta: 0.02,
            })
            .unwrap();
        }
        let q = f.validity(now);
        assert!(q <= last + 1e-6, "q rose without sightings: {last} -> {q}");
        assert!(q > 0.0 && q < 1.0);
        last = q;
    }
    assert!(last < 0.3 * q_seen, "{q_seen} -> {last}");

    // Sightings resume.
    drive(&mut f, &mut truth, &mut now, 30, &mut rng, &map);
    assert!(f.validity(now) > 0.5, "{}", f.validity(now));
}

#[test]
fn belief_round_trips_through_the_protocol_without_gaining_confidence() {
    let map = map();
    let mut rng = Rng::new(4);
    let mut truth = Pose::new(-1.0, 0.5, 0.7);
    let mut f = ParticleFilter::<256>::new_checked(config(), 6).unwrap();
    f.init_pose(truth, 0.2, 0.1).unwrap();
    let mut now = Instant::ZERO;
    drive(&mut f, &mut truth, &mut now, 20, &mut rng, &map);

    let summary = f.summary(now);
    let broadcast = summary
        .to_broadcast(Alpha::from_alpha(0.03).unwrap())
        .unwrap();
    let key = TeamKey(*b"localization key");
    let mut tx = Link::<8>::new(&key, RobotId(1));
    let mut rx = Link::<8>::new(&key, RobotId(2));
    let mut buf = [0u8; protocol::MAX_FRAME_LEN];
    let wire = tx
        .encode(Slot(12), &Message::Pose(broadcast), &mut buf)
        .unwrap();
    let Message::Pose(received) = rx.accept(wire).unwrap().message else {
        panic!("not a pose")
    };
    let belief = TeammateBelief::from_broadcast(&received, now);
    let est = f.estimate();
    assert!((belief.position - est.pose.position()).norm() < 0.001);
    assert!(
        belief.covariance.dominates(&est.covariance),
        "{:?} vs {:?}",
        belief.covariance,
        est.covariance
    );
    assert!((belief.validity - f.validity(now)).abs() <= 1.0 / 256.0);
}

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(f32::MAX),
        Just(-f32::MAX),
        Just(f32::MIN_POSITIVE),
        Just(0.0),
        -1e6f32..1e6,
        -10.0f32..10.0,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Whatever the odometer, camera or radio hand in, the filter's outputs stay finite and q
    /// stays inside (0, 1).
    #[test]
    fn no_input_makes_a_nan(
        steps in proptest::collection::vec(
            (any_f32(), any_f32(), any_f32(), any_f32(), any_f32(), any_f32(), any_f32(), 0u8..4),
            1..12,
        ),
    ) {
        let map = map();
        let mut f = ParticleFilter::<64>::new_checked(config(), 1).unwrap();
        f.init_uniform();
        let mut now = Instant::ZERO;
        for (a, b, c, r, br, px, cv, kind) in steps {
            now += Duration::from_millis(50);
            let _ = f.predict(&OdometryDelta { dx: a, dy: b, dtheta: c });
            let _ = f.init_pose(Pose::new(px, a, b), cv.abs(), c);
            let sighting = Sighting {
                target: if kind == 0 { SightingTarget::Landmark(kind) } else { SightingTarget::Robot(RobotId(kind)) },
                kind: [MarkerKind::Landmark, MarkerKind::SingleColour, MarkerKind::SequencedColour, MarkerKind::SingleColour][kind as usize],
                range_m: r,
                bearing_rad: if kind == 2 { None } else { Some(br) },
            };
            let _ = f.update_landmark(&sighting, &map, now);
            if let Ok(belief) = TeammateBelief::new_checked(
                Vec2::new(px, cv), Covariance2 { xx: cv.abs(), xy: 0.0, yy: a.abs() }, 0.5, now,
            ) {
                let _ = f.update_teammate(&sighting, &belief, now);
            }
            // A belief straight from the wire: any codes decode to a valid one.
            let wire_belief = TeammateBelief {
                position: Vec2::new(px, cv),
                covariance: Covariance2 { xx: 3956.0, xy: 0.0, yy: 3956.0 },
                validity: 0.5,
                received_at: now,
            };
            let _ = f.update_teammate(&sighting, &wire_belief, now);
            f.resample_if_needed();
            let e = f.estimate();
            prop_assert!(e.pose.is_finite(), "{e:?}");
            prop_assert!(e.covariance.xx.is_finite() && e.covariance.xy.is_finite() && e.covariance.yy.is_finite());
            let q = f.validity(now);
            prop_assert!(q > 0.0 && q < 1.0, "{q}");
            prop_assert!(f.effective_sample_size() >= 1.0 && f.effective_sample_size() <= 64.0);
            let sum: f32 = f.particles().map(|(_, w)| w).sum();
            prop_assert!((sum - 1.0).abs() < 1e-3, "weights sum {sum}");
            let _ = f.summary(now);
        }
    }
}

/// Drives the circle of [`drive`] with a camera that reads every range `scale` times too
/// long, and returns the position RMSE over the last half of the steps.
fn drive_with_range_scale(filter: &mut ParticleFilter<256>, scale: f32, steps: usize) -> f32 {
    let map = map();
    let mut rng = Rng::new(11);
    let mut truth = Pose::new(0.0, -2.0, 0.0);
    let mut now = Instant::ZERO;
    filter.init_pose(truth, 0.05, 0.02).unwrap();
    let d = OdometryDelta {
        dx: 0.05,
        dy: 0.0,
        dtheta: 0.02,
    };
    let (mut sum2, mut n) = (0.0f32, 0usize);
    for k in 0..steps {
        now += Duration::from_millis(100);
        truth = step(truth, &d);
        filter.predict(&d).unwrap();
        for l in map.landmarks() {
            if (l.position - truth.position()).norm() < 7.0 {
                let mut s = sight(
                    truth,
                    l.position,
                    &mut rng,
                    SightingTarget::Landmark(l.id),
                    MarkerKind::Landmark,
                );
                s.range_m *= scale;
                filter.update_landmark(&s, &map, now).unwrap();
            }
        }
        filter.resample_if_needed();
        if k >= steps / 2 {
            sum2 += error(filter, truth).powi(2);
            n += 1;
        }
    }
    (sum2 / n as f32).sqrt()
}

/// A camera that reads ranges 5 % long (the MRCLAM robots' do, 3 to 5 %): with
/// `range_scale_rate` the filter learns the scale from the landmarks to within 1 %, and
/// localizes better for it; an unbiased camera's learned scale stays 1; without the rate the
/// scale is never touched.
#[test]
fn a_cameras_range_scale_is_learned_from_landmarks() {
    let learning = FilterConfig {
        range_scale_rate: 0.01,
        ..config()
    };
    let mut learned = ParticleFilter::<256>::new_checked(learning, 5).unwrap();
    let rmse_learned = drive_with_range_scale(&mut learned, 1.05, 1200);
    let mut fixed = ParticleFilter::<256>::new_checked(config(), 5).unwrap();
    let rmse_fixed = drive_with_range_scale(&mut fixed, 1.05, 1200);
    eprintln!(
        "5 % long ranges: learned scale {:.4}, RMSE {rmse_learned:.4} m learned, {rmse_fixed:.4} m fixed",
        learned.range_scale()
    );
    assert!(
        (learned.range_scale() - 1.05).abs() < 0.01,
        "{}",
        learned.range_scale()
    );
    assert_eq!(fixed.range_scale(), 1.0);
    assert!(
        rmse_learned < 0.8 * rmse_fixed,
        "{rmse_learned} vs {rmse_fixed}"
    );

    let mut unbiased = ParticleFilter::<256>::new_checked(learning, 6).unwrap();
    drive_with_range_scale(&mut unbiased, 1.0, 1200);
    assert!(
        (unbiased.range_scale() - 1.0).abs() < 0.01,
        "{}",
        unbiased.range_scale()
    );

    for bad in [-0.1, 1.0, f32::NAN] {
        let c = FilterConfig {
            range_scale_rate: bad,
            ..config()
        };
        assert!(ParticleFilter::<64>::new_checked(c, 1).is_err(), "{bad}");
    }
}

/// The true odometry of the calibration tests: 7 % short, turning 6 % more than reported.
const TRUE_DISTANCE_SCALE: f32 = 0.93;
const TRUE_TURN_SCALE: f32 = 1.06;

/// Drives `steps` 10 Hz steps of a loop (about 1.7 m in radius, turning faster and slower by
/// turns, so it stays in the map), reporting odometry that the true motion scales by the
/// factors above; sights every landmark within 7 m each step.
fn drive_biased(
    filter: &mut ParticleFilter<256>,
    truth: &mut Pose,
    now: &mut Instant,
    steps: usize,
    rng: &mut Rng,
    map: &LandmarkMap,
) {
    for i in 0..steps {
        let turn = if (i / 60) % 2 == 0 { 0.035 } else { 0.015 };
        let reported = OdometryDelta {
            dx: 0.05,
            dy: 0.0,
            dtheta: turn,
        };
        *now += Duration::from_millis(100);
        *truth = step(
            *truth,
            &OdometryDelta {
                dx: TRUE_DISTANCE_SCALE * reported.dx,
                dy: 0.0,
                dtheta: TRUE_TURN_SCALE * reported.dtheta,
            },
        );
        filter.predict(&reported).unwrap();
        for l in map.landmarks() {
            if (l.position - truth.position()).norm() < 7.0 {
                let s = sight(
                    *truth,
                    l.position,
                    rng,
                    SightingTarget::Landmark(l.id),
                    MarkerKind::Landmark,
                );
                let _ = filter.update_landmark(&s, map, *now);
            }
        }
        filter.resample_if_needed();
    }
}

fn calibrating() -> FilterConfig {
    FilterConfig {
        calibration: CalibrationConfig::SCALES,
        ..config()
    }
}

/// The odometry factors are learned from landmark fixes, over several seeds.
#[test]
fn odometry_factors_are_learned_from_landmark_fixes() {
    let map = map();
    for seed in 1..=4 {
        let mut rng = Rng::new(seed);
        let mut truth = Pose::new(-2.0, -1.0, 0.3);
        let mut filter = ParticleFilter::<256>::new_checked(calibrating(), seed).unwrap();
        filter.init_pose(truth, 0.1, 0.05).unwrap();
        let mut now = Instant::ZERO;
        drive_biased(&mut filter, &mut truth, &mut now, 1500, &mut rng, &map);
        let f = filter.odometry_factors();
        assert!(
            (f.distance_scale - TRUE_DISTANCE_SCALE).abs() < 0.02
                && (f.turn_scale - TRUE_TURN_SCALE).abs() < 0.02,
            "seed {seed}: {f:?}"
        );
        assert_eq!(f.drift_rad_per_m, 0.0, "not learned with SCALES");
        assert!(error(&filter, truth) < 0.15, "{}", error(&filter, truth));
    }
}

/// A kidnapping (the robot carried across the map and turned 2 rad, without its odometry knowing)
/// does not corrupt the learned factors: the recovery's jump is not read as a bias.
#[test]
fn a_kidnapping_does_not_corrupt_the_odometry_factors() {
    let map = map();
    for seed in 1..=4 {
        let mut rng = Rng::new(10 + seed);
        let mut truth = Pose::new(-2.0, -1.0, 0.3);
        let mut filter = ParticleFilter::<256>::new_checked(calibrating(), seed).unwrap();
        filter.init_pose(truth, 0.1, 0.05).unwrap();
        let mut now = Instant::ZERO;
        drive_biased(&mut filter, &mut truth, &mut now, 1500, &mut rng, &map);
        let before = filter.odometry_factors();
        let carried = Pose::new(2.0, -1.5, truth.theta + 2.0);
        assert!((carried.position() - truth.position()).norm() > 2.0);
        truth = carried;
        drive_biased(&mut filter, &mut truth, &mut now, 600, &mut rng, &map);
        assert!(
            error(&filter, truth) < 0.15,
            "recovered: {}",
            error(&filter, truth)
        );
        let after = filter.odometry_factors();
        assert!(
            (after.distance_scale - before.distance_scale).abs() < 0.01
                && (after.turn_scale - before.turn_scale).abs() < 0.01,
            "seed {seed}: {before:?} -> {after:?}"
        );
        assert!(
            (after.turn_scale - TRUE_TURN_SCALE).abs() < 0.02,
            "seed {seed}: {after:?}"
        );
    }
}

/// The heading of `theta` relative to `mean`, wrapped to (-π, π].
fn heading_offset(theta: f32, mean: f32) -> f64 {
    let d = (theta - mean) as f64;
    d.sin().atan2(d.cos())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Eq. 1, a known start: Bel_0 is N particles of equal weight 1/N drawn from the Gaussian
    /// around the pose; their sample moments are the stated mean and spread.
    #[test]
    fn eq_1_a_known_start_is_the_stated_gaussian(
        x in -4.0f32..4.0, y in -4.0f32..4.0, theta in -3.1f32..3.1,
        sigma_xy in 0.01f32..1.0, sigma_theta in 0.01f32..0.4, seed in any::<u64>(),
    ) {
        const N: usize = 512;
        const FILTERS: u64 = 8;
        let (mut n, mut s, mut ss, mut sh, mut shh) = (0.0f64, [0.0f64; 2], [0.0f64; 2], 0.0, 0.0);
        for k in 0..FILTERS {
            let mut f = ParticleFilter::<N>::new_checked(config(), seed.wrapping_add(k)).unwrap();
            f.init_pose(Pose::new(x, y, theta), sigma_xy, sigma_theta).unwrap();
            for (p, w) in f.particles() {
                prop_assert_eq!(w, 1.0 / N as f32, "Bel_0 weighs every particle alike");
                for (i, e) in [(p.x - x) as f64, (p.y - y) as f64].into_iter().enumerate() {
                    s[i] += e;
                    ss[i] += e * e;
                }
                let h = heading_offset(p.theta, theta);
                sh += h;
                shh += h * h;
                n += 1.0;
            }
        }
        // Sample mean within 5 standard errors; sample variance within 5 of its standard
        // errors (√(2/n) relative, for a Gaussian).
        let check = |name: &str, s: f64, ss: f64, sigma: f32| -> Result<(), TestCaseError> {
            let sigma = sigma as f64;
            let mean = s / n;
            let var = ss / n - mean * mean;
            prop_assert!(
                mean.abs() < 5.0 * sigma / n.sqrt(),
                "{}: mean {} σ {}", name, mean, sigma
            );
            prop_assert!((var / (sigma * sigma) - 1.0).abs() < 5.0 * (2.0 / n).sqrt(),
                "{}: variance {} vs {}", name, var, sigma * sigma);
            Ok(())
        };
        check("x", s[0], ss[0], sigma_xy)?;
        check("y", s[1], ss[1], sigma_xy)?;
        check("heading", sh, shh, sigma_theta)?;
    }

    /// Eq. 1, an unknown start: Bel_0 is uniform over the bounds and over the heading: equal
    /// weights, every particle inside, and the uniform distribution's moments.
    #[test]
    fn eq_1_an_unknown_start_is_uniform_in_the_bounds(
        x0 in -5.0f32..0.0, y0 in -5.0f32..0.0, w in 0.5f32..8.0, h in 0.5f32..8.0,
        seed in any::<u64>(),
    ) {
        const N: usize = 512;
        let cfg = FilterConfig { bounds: Bounds::new(x0, y0, x0 + w, y0 + h), ..config() };
        let mut f = ParticleFilter::<N>::new_checked(cfg, seed).unwrap();
        f.init_uniform();
        let (mut sx, mut sxx, mut sy, mut syy, mut c, mut s) = (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0);
        for (p, weight) in f.particles() {
            prop_assert_eq!(weight, 1.0 / N as f32);
            prop_assert!(p.x >= x0 && p.x <= x0 + w && p.y >= y0 && p.y <= y0 + h, "{:?}", p);
            // Moments of the unit uniform u = (x - x0)/w: mean ½, variance 1/12.
            let (u, v) = (((p.x - x0) / w) as f64, ((p.y - y0) / h) as f64);
            sx += u;
            sxx += u * u;
            sy += v;
            syy += v * v;
            c += (p.theta as f64).cos();
            s += (p.theta as f64).sin();
        }
        let n = N as f64;
        for (name, s1, s2) in [("x", sx, sxx), ("y", sy, syy)] {
            let mean = s1 / n;
            let var = s2 / n - mean * mean;
            // σ of the mean: √(1/12/n); of the variance: √(1/180/n) (fourth moment of U(0,1)).
            let (sd_mean, sd_var) = ((1.0 / 12.0 / n).sqrt(), (1.0 / 180.0 / n).sqrt());
            prop_assert!((mean - 0.5).abs() < 5.0 * sd_mean, "{} mean {}", name, mean);
            prop_assert!((var - 1.0 / 12.0).abs() < 5.0 * sd_var, "{} var {}", name, var);
        }
        // Uniform headings: the mean resultant length is O(1/√n).
        let r = (c * c + s * s).sqrt() / n;
        prop_assert!(r < 4.0 / n.sqrt(), "headings not uniform: resultant {}", r);
    }

    /// Eq. 3, Bel(l) ← β P(s|l) Bel(l): the update multiplies each particle's weight by a
    /// likelihood P(s|l) that depends on that particle alone and renormalises (β). With a
    /// range-only sighting of an exactly known landmark, P(s|l) = β⁻¹ w'/w (β⁻¹ is the
    /// reported mean likelihood) must lie in [floor, 1] and fall as the particle's range
    /// residual | |m - l| - r | grows, whatever the prior weights were.
    #[test]
    fn eq_3_the_update_multiplies_each_weight_by_its_likelihood(
        px in -2.0f32..2.0, py in -2.0f32..2.0, spread in 0.1f32..1.0, seed in any::<u64>(),
        prior_range in 2.0f32..6.0, range in 2.0f32..6.0,
    ) {
        let map = map();
        // Range-scale learning off: the sighting's range is used as read.
        let cfg = FilterConfig { range_scale_rate: 0.0, ..config() };
        let mut f = ParticleFilter::<256>::new_checked(cfg, seed).unwrap();
        f.init_pose(Pose::new(px, py, 0.0), spread, 0.1).unwrap();
        let range_only = |id: u8, r: f32| Sighting {
            target: SightingTarget::Landmark(id),
            kind: MarkerKind::Landmark,
            range_m: r,
            bearing_rad: None,
        };
        // A first sighting makes the prior weights unequal.
        f.update_landmark(&range_only(4, prior_range), &map, Instant::ZERO).unwrap();
        let prior: Vec<(Pose, f32)> = f.particles().collect();
        let report = f
            .update_landmark(&range_only(5, range), &map, Instant::from_millis(10))
            .unwrap();
        let posterior: Vec<(Pose, f32)> = f.particles().collect();
        let sum: f32 = posterior.iter().map(|(_, w)| w).sum();
        prop_assert!((sum - 1.0).abs() < 1e-4, "β normalises: {}", sum);
        let m = map.get(5).unwrap().position;
        let mut by_residual: Vec<(f32, f32)> = prior
            .iter()
            .zip(&posterior)
            .map(|((p, w0), (q, w1))| {
                assert_eq!(p, q, "the measurement update does not move particles");
                let residual = ((m - p.position()).norm() - range).abs();
                (residual, report.likelihood * w1 / w0)
            })
            .collect();
        by_residual.sort_by(|a, b| a.0.total_cmp(&b.0));
        let floor = cfg.likelihood_floor;
        for pair in by_residual.windows(2) {
            let ((r0, l0), (r1, l1)) = (pair[0], pair[1]);
            prop_assert!(l1 <= l0 * (1.0 + 1e-3) + 1e-7,
                "P(s|l) rose with the residual: {} at {} -> {} at {}", l0, r0, l1, r1);
        }
        for &(r, l) in &by_residual {
            prop_assert!(
                l >= floor * (1.0 - 1e-3) && l <= 1.0 + 1e-3,
                "P(s|l) = {} at residual {}", l, r
            );
        }
    }
}
